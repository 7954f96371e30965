"""Benchmark of the rescue: from the first sighting to relief delivered, over several seeds of
the default mission (3 scouts, 1 rescue drone, 1 person, 30 m x 30 m, 200 trees), and the
rescue planner alone on the shared forest problems.

    .venv/bin/python scripts/bench_rescue.py [--seeds 0 1 2 3 4] [--reuse DIR] [--fresh]
        [--out FILE]

Per mission: time from the first sighting to delivery [sim s], the reported position's error,
the package's landing distance, the flown rescue path over the exact optimum
(``scripts.analysis.optimal``), the planned path over it, and the rescue drone's planning CPU time.
A run directory ``DIR/n3-balanced-s<seed>`` (as ``bench_coverage.py`` leaves them) or one of
this script's earlier runs is reused (judged again) when it holds a report. The planner part:
``agents.shortest.shortest_path`` on every S1 problem of
``tests/data/planning/forest_problems.json`` (0.1 m grid, 0.25 m inflation).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from agents.shortest import shortest_path
from common.geometry import path_length
from common.grid import GridGeometry
from common.occupancy import blocked_from_circles
from scripts.analysis.evaluation import evaluate_run

ROOT = Path(__file__).resolve().parent.parent

PROBLEMS = ROOT / "tests" / "data" / "planning" / "forest_problems.json"  # shipped in the clone
RUNS = Path("/tmp/bench_rescue")


def mission(seed: int, reuse: Path | None, fresh: bool = False) -> tuple[dict, Path]:
    """The report of the default mission with ``seed``: a run found (under ``reuse`` or this
    script's own directory) is judged again with the current evaluation, else (or if
    ``fresh``) one is run."""
    found = [d for d in ((reuse / f"n3-balanced-s{seed}") if reuse else None, RUNS / f"s{seed}")
             if not fresh and d is not None and (d / "report.json").exists()]
    if found:
        run_dir = found[0]
        old = json.loads((run_dir / "report.json").read_text())
        return evaluate_run(run_dir, (old.get("timing") or {}).get("wall_time_s")), run_dir
    run_dir = RUNS / f"s{seed}"
    subprocess.run(["rm", "-rf", str(run_dir)], check=True)
    subprocess.run([str(ROOT / "scripts" / "run_swarm.sh"), "--no-dashboard", "--seed",
                    str(seed), "--mission", f"benchrescue-{seed}", "--run-dir", str(run_dir)],
                   capture_output=True, text=True, cwd=ROOT)
    return json.loads((run_dir / "report.json").read_text()), run_dir


def mission_rows(seeds: list[int], reuse: Path | None, fresh: bool) -> list[dict]:
    rows = []
    for seed in seeds:
        report, run_dir = mission(seed, reuse, fresh)
        rescuer = json.loads((run_dir / "agent_r1.json").read_text())
        for p in report.get("persons", []):
            row = {"seed": seed, "outcome": report.get("outcome"), "status": p["status"],
                   "position_error_m": p.get("position_error_m"),
                   "sighting_to_delivery_s": (round(p["delivered_at_s"] - p["found_at_s"], 2)
                                              if p.get("delivered_at_s") else None),
                   "package_distance_m": p.get("package_distance_m"),
                   "flown_over_optimal": p.get("flown_over_optimal"),
                   "planned_over_optimal": (round(p["rescue_planned_m"] / p["optimal_path_m"], 4)
                                            if p.get("rescue_planned_m") and
                                            p.get("optimal_path_m") else None),
                   "optimal_path_m": p.get("optimal_path_m"),
                   "rescue_planning_ms": rescuer["planning_ms"]}
            rows.append(row)
            print(json.dumps(row), flush=True)
    return rows


def planner_rows() -> list[dict]:
    """The rescue planner on the shared S1 problems: length over optimal and CPU time."""
    rows = []
    for prob in json.loads(PROBLEMS.read_text())["problems"]:
        if prob["name"] != "S1":
            continue
        geometry = GridGeometry(prob["width_m"], prob["height_m"], prob["grid_resolution_m"])
        grid = blocked_from_circles(geometry, np.asarray(prob["trees"]), prob["inflation_m"])
        start, goal = tuple(prob["start_m"]), tuple(prob["goal_m"])
        times = []
        for _ in range(3):
            t0 = time.process_time()
            path = shortest_path(grid, start, goal)
            times.append(1e3 * (time.process_time() - t0))
        assert path is not None
        rows.append({"seed": prob["seed"], "ratio": path_length(path) / prob["optimal_length_m"],
                     "cpu_ms": min(times)})
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--reuse", type=Path, default=Path("/tmp/bench_coverage"),
                        help="reuse bench_coverage.py's 3-drone runs found here")
    parser.add_argument("--fresh", action="store_true", help="run every mission anew")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "figures" /
                        "bench_rescue.json")
    args = parser.parse_args(argv)
    RUNS.mkdir(parents=True, exist_ok=True)
    planner = planner_rows()
    if planner:
        ratios = [r["ratio"] for r in planner]
        ms = [r["cpu_ms"] for r in planner]
        print(f"planner on S1: length/optimal median {statistics.median(ratios):.4f}, max "
              f"{max(ratios):.4f}; CPU median {statistics.median(ms):.1f} ms, max {max(ms):.1f}")
    rows = mission_rows(args.seeds, args.reuse, args.fresh)
    done = [r for r in rows if r["status"] == "delivered"]

    def med(field: str) -> float | None:
        values = [r[field] for r in done if r[field] is not None]
        return round(statistics.median(values), 4) if values else None

    summary = {"persons": len(rows), "delivered": len(done),
               "sighting_to_delivery_s": med("sighting_to_delivery_s"),
               "position_error_m_max": max((r["position_error_m"] for r in done), default=None),
               "package_distance_m_max": max((r["package_distance_m"] for r in done),
                                             default=None),
               "flown_over_optimal_median": med("flown_over_optimal"),
               "flown_over_optimal_max": max((r["flown_over_optimal"] for r in done),
                                             default=None),
               "planned_over_optimal_median": med("planned_over_optimal"),
               "rescue_planning_ms_max": max((max(r["rescue_planning_ms"], default=0)
                                              for r in done), default=None)}
    print(json.dumps(summary))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"missions": rows, "planner_s1": planner,
                                    "summary": summary}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
