"""How steadily does the paced mode (``--realtime``) fly? One drone scans a 6 m x 6 m forest
paced to the wall clock, by this checkout and by another, in alternating runs, alone or beside
busy loops:

    python scripts/bench_paced.py --base /tmp/base --runs 2 --hogs 0 2

Per run: the drone's angular rate [rad/s] over every recorded state (median, 95th percentile,
largest), its hard contacts, the frames the world flew without the frame's own command
(``late_frames``; absent before it was counted) and the mission's sim time.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import uuid
from pathlib import Path

import numpy as np

from common.codec import decode
from common.messages import DroneState
from coordinator.recording import read_recording
from scripts.busy import busy_loops

ROOT = Path(__file__).resolve().parent.parent
MISSION = ("--no-dashboard", "--no-figures", "--drones", "1", "--set", "forest.width_m=6",
           "--set", "forest.height_m=6", "--set", "forest.trees=4", "--set", "forest.persons=0",
           "--set", "rescuers=0", "--realtime", "1")


def fly(tree: Path, run_dir: Path) -> dict[str, float | int | str | None]:
    """The paced mission flown by checkout ``tree`` into ``run_dir``: what it measured."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    subprocess.run([sys.executable, "-P", "-m", "scripts.launch", *MISSION, "--mission",
                    f"p{uuid.uuid4().hex[:10]}", "--run-dir", str(run_dir)], cwd=tree, env=env,
                   check=True, capture_output=True, timeout=600)
    report = json.loads((run_dir / "report.json").read_text())
    world = json.loads((run_dir / "world_results.json").read_text())
    rates = np.array([np.linalg.norm(decode(DroneState, m.payload).angular_velocity)
                      for m in read_recording(run_dir / "recording.mcap").messages
                      if m.key.endswith("/drone/d1/state")])
    return {"outcome": report["outcome"], "contacts": report["collisions"],
            "rate_p50": round(float(np.median(rates)), 2),
            "rate_p95": round(float(np.percentile(rates, 95)), 2),
            "rate_max": round(float(rates.max()), 2),
            "late_frames": world.get("late_frames"), "sim_time_s": report["sim_time_s"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, help="the other checkout (A); this one is B")
    ap.add_argument("--runs", type=int, default=2, help="runs of each checkout per load")
    ap.add_argument("--hogs", type=int, nargs="+", default=[0], help="busy loops beside it")
    ap.add_argument("--json", type=Path, help="write every run's figures here")
    args = ap.parse_args(argv)
    trees = [("A", args.base)] if args.base else []
    trees.append(("B", ROOT))
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_paced") as tmp:
        for n in args.hogs:
            for run in range(args.runs):
                for name, tree in trees:
                    with busy_loops(n):
                        row = {"tree": name, "hogs": n, "run": run,
                               **fly(tree, Path(tmp) / f"{name}{n}-{run}")}
                    rows.append(row)
                    print(json.dumps(row), flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
