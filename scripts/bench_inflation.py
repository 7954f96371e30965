"""What an agent's inflated map costs: rebuilt from the whole map, or updated where it changed.

    python -m scripts.bench_inflation RUN_DIR [RUN_DIR ...] [--kept-only] [--json OUT]

Replays the map updates of each run's recording (``recording.mcap``) into a replica, as an
agent's ``MapLink`` does, and after every update that changed an occupied cell builds the two
grids it flies by both ways, alternating which goes first: ``blocked_grids`` on the whole map
(before issue 19's cut) and ``common.inflation.Inflation`` (after). Prints the thread CPU time
per update of each and the ratio, and checks that both give the same grids. ``--kept-only``
times the kept grids alone (to compare two trees' ``Inflation``, A/B) and writes a digest of
every update's grids, the same in both trees when they give the same grids.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import statistics
import sys
import time
from pathlib import Path

from common.codec import decode
from common.config import load_config
from common.grid import GridGeometry
from common.inflation import Inflation
from common.messages import MapUpdate
from common.occupancy import blocked_grids
from common.replica import MapReplica
from coordinator.recording import read_recording


def replay(run_dir: Path, kept_only: bool = False) -> dict[str, float | int | str]:
    """CPU ms per rebuild of each way over one run's map updates."""
    cfg = load_config(run_dir / "mission.json")
    geometry = GridGeometry(cfg.forest.width_m, cfg.forest.height_m, cfg.map.resolution_m)
    inflations = (cfg.planning.inflation_m, cfg.planning.inflation_m + cfg.planning.slack_m)
    replica, inflation = MapReplica(geometry), Inflation(geometry, inflations)
    whole: list[float] = []
    kept: list[float] = []
    digest = hashlib.sha256()
    for k, msg in enumerate(m for m in read_recording(run_dir / "recording.mcap").messages
                            if m.key.endswith("/map/update")):
        if not replica.apply(decode(MapUpdate, msg.payload)):
            continue
        states = replica.states
        ways = ("kept",) if kept_only else ("whole", "kept") if k % 2 else ("kept", "whole")
        got = {}
        for way in ways:
            t0 = time.thread_time()
            got[way] = (blocked_grids(geometry, states, inflations) if way == "whole"
                        else inflation.update(states))
            (whole if way == "whole" else kept).append(time.thread_time() - t0)
        for grid in got["kept"]:
            digest.update(grid.flags + grid.steps)
        if not kept_only and got["whole"] != got["kept"]:
            raise SystemExit(f"{run_dir}: the grids differ after update {k}")
    row: dict[str, float | int | str] = {"updates": len(kept),
                                         "kept_ms": 1e3 * statistics.fmean(kept),
                                         "digest": digest.hexdigest()[:16]}
    if not kept_only:
        row["whole_ms"] = 1e3 * statistics.fmean(whole)
        row["ratio"] = statistics.fmean(kept) / statistics.fmean(whole)
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--kept-only", action="store_true",
                        help="time the kept grids alone (no whole-map rebuild, no check)")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    rows = {}
    for run in args.runs:
        rows[str(run)] = row = replay(run, args.kept_only)
        whole = "" if args.kept_only else (f"whole map {row['whole_ms']:.2f} ms, ")
        ratio = "" if args.kept_only else f": {row['ratio']:.3f}x"
        print(f"{run}: {row['updates']} rebuilds, {whole}kept {row['kept_ms']:.2f} ms of CPU "
              f"each{ratio}, grids {row['digest']}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
