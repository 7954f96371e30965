"""Benchmark the RRT* planner on forest problems, side by side with OMPL's RRT* and BIT*.

    scripts/bench_planner.py [--problems FILE] [--planners ours,ompl-rrtstar,ompl-bitstar]
                             [--budgets 0.5,2] [--seeds 3] [--json OUT] [--figure PNG]

Every planner plans on the same inflated occupancy grid (``common.occupancy``, built from the
problem's circles). A path counts as solved only if it is valid against the exact circles:
inside the frame, from start to goal, every point at least radius + inflation from every trunk.
Per kind: solved, median time to the first solution, and path length over the optimum at the
first solution and after each budget (total planning time). ``--figure`` also draws the paper's
Fig. 3: our time to the first solution against the planned area.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from agents.planning import plan
from common.config import ForestConfig, load_config
from common.grid import GridGeometry
from common.occupancy import BlockedGrid, blocked_from_circles
from world.forest import generate_forest

ROOT = Path(__file__).resolve().parent.parent

DEFAULT_PROBLEMS = ROOT / "tests" / "data" / "planning" / "forest_problems.json"  # in the clone
VALIDITY_STEP_M = 0.01


def valid(path: list, problem: dict) -> bool:
    """Is ``path`` valid against the exact inflated circles of ``problem``?"""
    if not path or math.dist(path[0], problem["start_m"]) > 1e-6 or math.dist(
            path[-1], problem["goal_m"]) > 1e-6:
        return False
    trees = np.asarray(problem["trees"], float).reshape(-1, 3)
    keep_out = trees[:, 2] + problem["inflation_m"]
    for a, b in itertools.pairwise(path):
        n = max(2, int(math.dist(a, b) / VALIDITY_STEP_M) + 1)
        pts = np.linspace(a, b, n)
        if (pts < 0).any() or (pts[:, 0] > problem["width_m"]).any() or (
                pts[:, 1] > problem["height_m"]).any():
            return False
        if len(trees):
            d = np.hypot(pts[:, None, 0] - trees[:, 0], pts[:, None, 1] - trees[:, 1])
            if (d < keep_out - 1e-9).any():
                return False
    return True


def run_ours(grid: BlockedGrid, problem: dict, seed: int, budget: float | None):
    """(seconds, path) of our planner: the first solution, or the best within ``budget``."""
    params = load_config().planning
    if budget is not None:
        params = dataclasses.replace(params, improve_s=budget, time_budget_s=budget)
    else:  # stop at the first solution, whatever the configured improvement time
        params = dataclasses.replace(params, improve_s=0.0)
    t0 = time.perf_counter()
    result = plan(grid, tuple(problem["start_m"]), tuple(problem["goal_m"]),
                  np.random.default_rng(seed), params, time.perf_counter)
    return time.perf_counter() - t0, (result.path if result else None)


def run_ompl(name: str, grid: BlockedGrid, problem: dict, seed: int, budget: float | None):
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed + 1)
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, 0.0)
    bounds.setHigh(0, problem["width_m"])
    bounds.setLow(1, 0.0)
    bounds.setHigh(1, problem["height_m"])
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(lambda s: not grid.blocked(s[0], s[1]))
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(0.5 * grid.res / space.getMaximumExtent())
    start, goal = space.allocState(), space.allocState()
    start[0], start[1] = problem["start_m"]
    goal[0], goal[1] = problem["goal_m"]
    ss.setStartAndGoalStates(start, goal)
    objective = ob.PathLengthOptimizationObjective(si)
    if budget is None:
        objective.setCostThreshold(ob.Cost(math.inf))  # stop at the first solution
    ss.setOptimizationObjective(objective)
    planner = og.RRTstar(si) if name == "ompl-rrtstar" else og.BITstar(si)
    if name == "ompl-rrtstar":
        planner.setRange(4.0)
    ss.setPlanner(planner)
    ss.setup()
    t0 = time.perf_counter()
    solved = ss.solve(budget if budget is not None else 2.0)
    elapsed = time.perf_counter() - t0
    if not solved or not ss.haveExactSolutionPath():
        return elapsed, None
    p = ss.getSolutionPath()
    return elapsed, [(p.getState(i)[0], p.getState(i)[1]) for i in range(p.getStateCount())]


def measure(problems: list[dict], planners: list[str], budgets: list[float], seeds: int):
    results: dict[str, dict[str, dict]] = {}
    for pi, problem in enumerate(problems):
        geometry = GridGeometry(problem["width_m"], problem["height_m"],
                                problem["grid_resolution_m"])
        grid = blocked_from_circles(geometry, np.asarray(problem["trees"]),
                                    problem["inflation_m"])
        for name in planners:
            row = results.setdefault(name, {}).setdefault(problem["name"], {
                "solved": 0, "total": 0, "first_ms": [], "ratio_first": [],
                **{f"ratio_{b:g}s": [] for b in budgets}})
            for seed in range(seeds):
                if name == "ours":
                    def runner(b, s=seed, g=grid, p=problem):
                        return run_ours(g, p, s, b)
                else:
                    def runner(b, s=seed, g=grid, p=problem, n=name):
                        return run_ompl(n, g, p, s, b)
                seconds, path = runner(None)
                row["total"] += 1
                if path is None or not valid(path, problem):
                    continue
                row["solved"] += 1
                row["first_ms"].append(1e3 * seconds)
                row["ratio_first"].append(length(path) / problem["optimal_length_m"])
                for b in budgets:
                    _, better = runner(b)
                    if better is not None and valid(better, problem):
                        row[f"ratio_{b:g}s"].append(length(better) / problem["optimal_length_m"])
        print(f"  problem {pi + 1}/{len(problems)} ({problem['name']}) done", file=sys.stderr,
              flush=True)
    return summarise(results, budgets)


def length(path: list) -> float:
    return sum(math.dist(a, b) for a, b in itertools.pairwise(path))


def summarise(results: dict, budgets: list[float]) -> dict:
    def med(values: list[float]) -> float | None:
        return round(statistics.median(values), 4) if values else None

    out: dict = {}
    for name, kinds in results.items():
        for kind, row in kinds.items():
            out.setdefault(name, {})[kind] = {
                "solved": row["solved"], "total": row["total"],
                "first_ms_median": med(row["first_ms"]),
                "ratio_first_median": med(row["ratio_first"]),
                **{f"ratio_{b:g}s_median": med(row[f"ratio_{b:g}s"]) for b in budgets}}
    return out


def area_figure(path: Path, seeds: int) -> list[tuple[float, float]]:
    """Fig. 3: our median time to the first solution against the area, on square forests of
    the paper's density, corner to corner."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    density = 200 / 900.0
    points = []
    for side in (10, 20, 30, 45, 60, 80, 100):  # m
        cfg = ForestConfig(width_m=side, height_m=side, trees=round(density * side * side),
                           launch_clearance_m=1.5, persons=0)
        times = []
        for seed in range(seeds):
            forest = generate_forest(cfg, (1.0, 1.0), np.random.default_rng(seed))
            geometry = GridGeometry(side, side, 0.1)
            grid = blocked_from_circles(geometry, forest.trees, 0.25)
            problem = {"start_m": [1.0, 1.0], "goal_m": [side - 1.0, side - 1.0]}
            if grid.blocked(side - 1.0, side - 1.0):
                continue
            seconds, found = run_ours(grid, problem, seed, None)
            if found:
                times.append(1e3 * seconds)
        if times:
            points.append((side * side, statistics.median(times)))
    fig, ax = plt.subplots(figsize=(6, 4))
    xs, ys = zip(*points)
    ax.plot(xs, ys, "o-", label="RRT*, time to first solution (median)")
    slope = np.polyfit(xs, ys, 1)
    ax.plot(xs, np.polyval(slope, xs), "--", color="grey",
            label=f"linear fit: {slope[0] * 1000:.2f} ms per 1000 m²")
    ax.set_xlabel("planned area [m²]")
    ax.set_ylabel("planning time [ms]")
    ax.set_title("Planning time against area (the paper's Fig. 3)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return points


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--problems", type=Path, default=DEFAULT_PROBLEMS,
                        help=f"the problem set (default {DEFAULT_PROBLEMS.relative_to(ROOT)})")
    parser.add_argument("--planners", default="ours,ompl-rrtstar,ompl-bitstar")
    parser.add_argument("--budgets", default="0.5,2")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--figure", type=Path, default=None)
    args = parser.parse_args(argv)
    problems = json.loads(args.problems.read_text())["problems"]
    budgets = [float(b) for b in args.budgets.split(",") if b]
    planners = [p for p in args.planners.split(",") if p]
    summary = measure(problems, planners, budgets, args.seeds)
    cols = ["solved", "first_ms_median", "ratio_first_median",
            *[f"ratio_{b:g}s_median" for b in budgets]]
    print("| planner | kind | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 2) + "|")
    for name, kinds in summary.items():
        for kind, row in sorted(kinds.items()):
            cells = [f"{row['solved']}/{row['total']}"] + [str(row[c]) for c in cols[1:]]
            print(f"| {name} | {kind} | " + " | ".join(cells) + " |")
    if args.figure:
        points = area_figure(args.figure, args.seeds)
        print("area m², first-solution ms: " + ", ".join(f"{a:.0f}: {t:.1f}" for a, t in points))
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
