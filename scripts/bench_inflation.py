"""What an agent's inflated map costs: rebuilt from the whole map, or updated where it changed.

    python -m scripts.bench_inflation RUN_DIR [RUN_DIR ...] [--json OUT]

Replays the map updates of each run's recording (``recording.mcap``) into a replica, as an
agent's ``MapLink`` does, and after every update that changed an occupied cell builds the two
grids it flies by both ways, alternating which goes first: ``blocked_grids`` on the whole map
(before issue 19's cut) and ``common.inflation.Inflation`` (after). Prints the thread CPU time
per update of each and the ratio, and checks that both give the same grids.
"""

from __future__ import annotations

import argparse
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


def replay(run_dir: Path) -> dict[str, float]:
    """CPU ms per rebuild of each way over one run's map updates."""
    cfg = load_config(run_dir / "mission.json")
    geometry = GridGeometry(cfg.forest.width_m, cfg.forest.height_m, cfg.map.resolution_m)
    inflations = (cfg.planning.inflation_m, cfg.planning.inflation_m + cfg.planning.slack_m)
    replica, inflation = MapReplica(geometry), Inflation(geometry, inflations)
    whole: list[float] = []
    kept: list[float] = []
    for k, msg in enumerate(m for m in read_recording(run_dir / "recording.mcap").messages
                            if m.key.endswith("/map/update")):
        if not replica.apply(decode(MapUpdate, msg.payload)):
            continue
        states = replica.states
        order = ("whole", "kept") if k % 2 else ("kept", "whole")
        got = {}
        for way in order:
            t0 = time.thread_time()
            got[way] = (blocked_grids(geometry, states, inflations) if way == "whole"
                        else inflation.update(states))
            (whole if way == "whole" else kept).append(time.thread_time() - t0)
        if got["whole"] != got["kept"]:
            raise SystemExit(f"{run_dir}: the grids differ after update {k}")
    return {"updates": len(whole), "whole_ms": 1e3 * statistics.fmean(whole),
            "kept_ms": 1e3 * statistics.fmean(kept),
            "ratio": statistics.fmean(kept) / statistics.fmean(whole)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    rows = {}
    for run in args.runs:
        rows[str(run)] = row = replay(run)
        print(f"{run}: {row['updates']} rebuilds, whole map {row['whole_ms']:.2f} ms, "
              f"kept {row['kept_ms']:.2f} ms of CPU each: {row['ratio']:.3f}x", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
