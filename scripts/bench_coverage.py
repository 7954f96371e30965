"""Benchmark of the cooperative scan: whole missions (every process real) for several drone
counts, both allocators and several seeds of the default scenario.

    .venv/bin/python scripts/bench_coverage.py [--drones 1 2 3 5] [--allocators balanced bfs]
        [--seeds 0 1 2] [--out docs/figures] [--figure]

``--allocation-only`` times the two allocators alone (pure; 10 x 10 cells of 3 m, every drone
at the base corner) and exits.

Per run: coverage time [sim s] against the lower bound A_free / (N * W * v) (W: the sweep's
swath, the cell width; v: the cruise speed), wall time, overlap (free area seen by two or more
detectors), collisions, coverage. Writes ``bench_coverage.json`` and, with ``--figure``, the
coverage time against N (``coverage_time.png``) and the paper's Fig. 1 of the first 3-drone
run (``fig1_map_paths.png``) into ``--out``. Needs the ``bench`` extra for figures.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RUNS = Path("/tmp/bench_coverage")


def run_mission(drones: int, allocator: str, seed: int, time_limit: float) -> dict:
    """One mission through ``scripts/run_swarm.sh``; its report plus the launcher's status."""
    run_dir = RUNS / f"n{drones}-{allocator}-s{seed}"
    subprocess.run(["rm", "-rf", str(run_dir)], check=True)
    t0 = time.monotonic()
    proc = subprocess.run(
        [str(ROOT / "scripts" / "run_swarm.sh"), "--no-dashboard", "--drones", str(drones),
         "--allocator", allocator, "--seed", str(seed), "--mission", f"bench-{drones}-{seed}",
         "--set", f"coverage.time_limit_s={time_limit}", "--run-dir", str(run_dir)],
        capture_output=True, text=True, cwd=ROOT)
    wall = time.monotonic() - t0
    report_file = run_dir / "report.json"
    report = json.loads(report_file.read_text()) if report_file.exists() else {}
    cov = report.get("coverage", {})
    return {"drones": drones, "allocator": allocator, "seed": seed, "exit": proc.returncode,
            "outcome": report.get("outcome", "failed"), "wall_s": round(wall, 1),
            "coverage_time_s": report.get("coverage_time_s"),
            "lower_bound_s": report.get("lower_bound_s"),
            "ratio": report.get("coverage_over_lower_bound"),
            "sim_time_s": report.get("sim_time_s"),
            "area_fraction": cov.get("area_fraction"),
            "overlap_fraction": (cov["overlap_area_m2"] / cov["free_area_m2"]
                                 if cov.get("free_area_m2") else None),
            "collisions": report.get("collisions"),
            "min_clearance_m": min((d["min_clearance_m"] for d in report.get("drones", [])
                                    if d["min_clearance_m"] is not None), default=None),
            "run_dir": str(run_dir)}


def summarise(rows: list[dict]) -> list[dict]:
    """Medians per (allocator, drones)."""
    out = []
    for key in sorted({(r["allocator"], r["drones"]) for r in rows}):
        group = [r for r in rows if (r["allocator"], r["drones"]) == key]
        done = [r for r in group if r["coverage_time_s"] is not None]

        def med(field: str, rows: list[dict] = done) -> float | None:
            values = [r[field] for r in rows if r[field] is not None]
            return round(statistics.median(values), 3) if values else None

        out.append({"allocator": key[0], "drones": key[1], "runs": len(group),
                    "complete": sum(r["outcome"] == "complete" for r in group),
                    "coverage_time_s": med("coverage_time_s"), "ratio": med("ratio"),
                    "lower_bound_s": med("lower_bound_s"), "wall_s": med("wall_s", group),
                    "overlap_fraction": med("overlap_fraction"),
                    "min_area_fraction": min((r["area_fraction"] for r in done), default=None),
                    "collisions": sum(r["collisions"] or 0 for r in group),
                    "min_clearance_m": min((r["min_clearance_m"] for r in done
                                            if r["min_clearance_m"] is not None), default=None)})
    return out


def figures(rows: list[dict], summary: list[dict], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from scripts.plot_run import fig1

    fig, ax = plt.subplots(figsize=(6, 4))
    for allocator, marker in (("balanced", "o"), ("bfs", "s")):
        pts = [r for r in rows if r["allocator"] == allocator and r["coverage_time_s"]]
        if pts:
            ax.plot([r["drones"] for r in pts], [r["coverage_time_s"] for r in pts], marker,
                    alpha=0.4, label=f"{allocator} (each run)")
        med = [s for s in summary if s["allocator"] == allocator and s["coverage_time_s"]]
        if med:
            ax.plot([s["drones"] for s in med], [s["coverage_time_s"] for s in med], "-",
                    marker=marker, label=f"{allocator} (median)")
    bound = sorted({(s["drones"], s["lower_bound_s"]) for s in summary if s["lower_bound_s"]})
    if bound:
        ax.plot(*zip(*bound), "k--", label="lower bound (sweep and transit)")
    ax.set_xlabel("scouts N")
    ax.set_ylabel("coverage time [sim s]")
    ax.set_yscale("log")
    ax.set_title("Cooperative scan, 30 m x 30 m, 200 trees")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "coverage_time.png", dpi=120)
    plt.close(fig)
    first = next((r for r in rows if r["drones"] == 3 and r["allocator"] == "balanced"
                  and r["outcome"] == "complete"), None)
    if first is not None:
        fig1(Path(first["run_dir"]), out / "fig1_map_paths.png")


def allocation_times(drones: list[int], repeats: int = 5) -> None:
    """CPU time [ms] of one allocation of the default grid, best of ``repeats``."""
    from coordinator.allocation import allocate

    cells = [(c, r) for c in range(10) for r in range(10)]
    for allocator in ("balanced", "bfs"):
        for n in drones:
            starts = {f"d{i + 1}": (1.0, 1.0) for i in range(n)}
            best = float("inf")
            for _ in range(repeats):
                t0 = time.process_time()
                allocate(allocator, cells, starts, (10, 10), 3.0)
                best = min(best, time.process_time() - t0)
            print(f"{allocator:8s} N={n}: {1e3 * best:.1f} ms CPU per allocation")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--drones", type=int, nargs="+", default=[1, 2, 3, 5])
    parser.add_argument("--allocators", nargs="+", default=["balanced", "bfs"],
                        choices=["balanced", "bfs"])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--time-limit", type=float, default=1500.0, metavar="SIM_S")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "figures")
    parser.add_argument("--figure", action="store_true")
    parser.add_argument("--allocation-only", action="store_true",
                        help="time the allocators alone and exit")
    args = parser.parse_args(argv)
    if args.allocation_only:
        allocation_times(args.drones)
        return 0
    RUNS.mkdir(parents=True, exist_ok=True)
    args.out.mkdir(parents=True, exist_ok=True)
    plan = [(n, a, s) for a in args.allocators for n in args.drones for s in args.seeds]
    rows = []
    for k, (n, a, s) in enumerate(plan, 1):
        row = run_mission(n, a, s, args.time_limit)
        rows.append(row)
        print(f"[{k}/{len(plan)}] {a:8s} N={n} seed {s}: {row['outcome']}, coverage "
              f"{row['coverage_time_s']} s sim (bound {row['lower_bound_s']}), "
              f"{row['wall_s']} s wall, collisions {row['collisions']}", flush=True)
    summary = summarise(rows)
    (args.out / "bench_coverage.json").write_text(
        json.dumps({"runs": rows, "summary": summary}, indent=2))
    for s in summary:
        print(json.dumps(s))
    if args.figure:
        figures(rows, summary, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
