"""Same seed, same mission? Fly the default mission several times per seed and count the
distinct results; and what determinism costs in speed, against another checkout.

    python scripts/bench_determinism.py --seeds 0 1 2 --runs 3
    python scripts/bench_determinism.py --seeds --base /tmp/base --rtf-runs 3 --rtf-seed 7
    python scripts/bench_determinism.py --seeds --base /tmp/base --behaviour 0 1 2
    python scripts/bench_determinism.py --seeds --hogs 2

Per seed: the number of distinct report digests (``report.json`` without ``timing``) and of
recording digests (every key's payloads in order, heartbeats left out), the coverage-time
spread [sim s] and whether every run said ``deterministic: true``
(``scripts.analysis.fingerprint``). With ``--base TREE``: the default mission's real-time
factor (``report.json``) of ``TREE`` (A) and of this checkout (B) in alternating runs,
A, B, A, B, ..., and B / A. Runs go through ``python -P -m scripts.launch`` with each
checkout first on ``PYTHONPATH``. With ``--behaviour SEED ...`` and ``--base``: what must not
change, per seed, flown once by each checkout: coverage time and area, map precision and
recall, collisions, the least trunk clearance, each person's status and rescue path. With
``--hogs N``: the ``--rtf-seed`` mission alone and beside N busy loops (same report and
recording digests? drones lost?).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path
from typing import Any

from scripts.analysis.fingerprint import recording_digests, report_digest
from scripts.busy import busy_loops

ROOT = Path(__file__).resolve().parent.parent
FLAGS = ("--no-dashboard", "--no-figures")
KEPT = Path(tempfile.gettempdir()) / "bench_determinism_kept"  # run directories that differed


def fly(tree: Path, seed: int, run_dir: Path, *options: str) -> tuple[str, dict[str, Any]]:
    """The default mission of ``seed`` (with the launcher's ``options``) flown by checkout
    ``tree``: its name and report."""
    mission = f"b{uuid.uuid4().hex[:10]}"
    env = {**os.environ, "PYTHONPATH": str(tree)}
    proc = subprocess.run([sys.executable, "-P", "-m", "scripts.launch", *FLAGS, *options,
                           "--seed", str(seed), "--mission", mission, "--run-dir", str(run_dir)],
                          cwd=tree, env=env, capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        raise RuntimeError(f"seed {seed} in {tree}: exit {proc.returncode}\n{proc.stderr[-2000:]}")
    return mission, json.loads((run_dir / "report.json").read_text())


def real_time_factor(report: dict[str, Any]) -> float:
    """The report's real-time factor, under ``timing`` or (before it) at the top."""
    return float(report.get("timing", report).get("real_time_factor"))


def repeatability(seeds: list[int], runs: int, scratch: Path) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for seed in seeds:
        reports, recordings, times, flags = set(), set(), [], []
        for run in range(runs):
            run_dir = scratch / f"seed{seed}_run{run}"
            t0 = time.monotonic()
            mission, report = fly(ROOT, seed, run_dir)
            digest = report_digest(report, mission)
            kept = KEPT / run_dir.name  # its JSON files, to see what differed if anything did
            kept.mkdir(parents=True, exist_ok=True)
            for f in run_dir.glob("*.json"):
                shutil.copy(f, kept)
            if reports and digest not in reports:
                print(f"seed {seed} run {run + 1}: a report unlike the first (see {KEPT})")
            reports.add(digest)
            recordings.add(json.dumps(recording_digests(run_dir, mission)))
            times.append(report["coverage_time_s"])
            flags.append(report["deterministic"])
            print(f"seed {seed} run {run + 1}/{runs}: coverage {report['coverage_time_s']:.3f} s "
                  f"sim, deterministic {report['deterministic']}, "
                  f"{time.monotonic() - t0:.0f} s wall", flush=True)
        out[str(seed)] = {"runs": runs, "report_digests": len(reports),
                          "recording_digests": len(recordings),
                          "coverage_time_s": times,
                          "coverage_time_spread_s": round(max(times) - min(times), 6),
                          "all_deterministic": all(flags)}
    return out


def beside_hogs(seed: int, hogs: int, scratch: Path) -> dict[str, Any]:
    """The default mission of ``seed`` alone, then beside ``hogs`` busy loops: the same report
    and recording, and no drone lost?"""
    runs: dict[str, dict[str, Any]] = {}
    for label, n in (("alone", 0), (f"beside {hogs} hogs", hogs)):
        run_dir = scratch / f"hogs{n}"
        with busy_loops(n):
            mission, report = fly(ROOT, seed, run_dir)
        runs[label] = {"report": report_digest(report, mission),
                       "recording": recording_digests(run_dir, mission),
                       "outcome": report["outcome"], "coverage_time_s": report["coverage_time_s"],
                       "losses": len(report["degradation"].get("losses", [])),
                       "deterministic": report["deterministic"],
                       "real_time_factor": real_time_factor(report)}
        print(f"{label}: {report['outcome']}, coverage {report['coverage_time_s']:.3f} s, "
              f"{runs[label]['losses']} lost, {runs[label]['real_time_factor']:.2f}x",
              flush=True)
    first, second = runs.values()
    return {"seed": seed, "hogs": hogs, "same_report": first["report"] == second["report"],
            "same_recording": first["recording"] == second["recording"],
            **{k: {f: v for f, v in r.items() if f != "recording"} for k, r in runs.items()}}


def cost(base: Path, seed: int, runs: int, scratch: Path) -> dict[str, Any]:
    rtf: dict[str, list[float]] = {"A": [], "B": []}
    for run in range(runs):
        for name, tree in (("A", base), ("B", ROOT)):
            _, report = fly(tree, seed, scratch / f"rtf_{name}{run}")
            rtf[name].append(real_time_factor(report))
            print(f"rtf run {run + 1}/{runs} {name}: {rtf[name][-1]:.2f}x", flush=True)
    a, b = statistics.median(rtf["A"]), statistics.median(rtf["B"])
    return {"seed": seed, "base": str(base), "rtf": rtf, "median_a": a, "median_b": b,
            "b_over_a": round(b / a, 3)}


def behaviour(report: dict[str, Any]) -> dict[str, Any]:
    """What a change must not make worse, from one report."""
    return {"coverage_time_s": round(report["coverage_time_s"], 3),
            "area_fraction": round(report["coverage"]["area_fraction"], 4),
            "precision": report["map"]["precision"], "recall": report["map"]["recall"],
            "collisions": report["collisions"],
            "min_clearance_m": min((d.get("min_clearance_m", float("inf"))
                                    for d in report["drones"]), default=None),
            "persons": [(p["status"], p.get("rescue_path_m"), p.get("optimal_path_m"))
                        for p in report["persons"]]}


def compare(base: Path, seeds: list[int], scratch: Path) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for seed in seeds:
        for name, tree in (("A", base), ("B", ROOT)):
            _, report = fly(tree, seed, scratch / f"behaviour_{name}{seed}")
            out.setdefault(str(seed), {})[name] = behaviour(report)
            print(f"seed {seed} {name}: {out[str(seed)][name]}", flush=True)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="*", default=[0, 1, 2],
                    help="seeds to fly again and again (none: skip; default 0 1 2)")
    ap.add_argument("--runs", type=int, default=3, help="runs per seed (default 3)")
    ap.add_argument("--base", type=Path, default=None,
                    help="a checkout to compare the real-time factor against (A)")
    ap.add_argument("--rtf-runs", type=int, default=3, help="runs per checkout (default 3)")
    ap.add_argument("--rtf-seed", type=int, default=7, help="seed of the speed runs (default 7)")
    ap.add_argument("--behaviour", type=int, nargs="*", default=[],
                    help="with --base: seeds to compare what must not change on")
    ap.add_argument("--hogs", type=int, default=0, metavar="N",
                    help="fly the --rtf-seed mission alone and beside N busy loops, and compare")
    ap.add_argument("--json", type=Path, default=None, help="write the figures here")
    args = ap.parse_args(argv)
    results: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        if args.seeds:
            results["repeatability"] = repeatability(args.seeds, args.runs, Path(tmp))
        if args.base is not None and args.rtf_runs:
            results["cost"] = cost(args.base.resolve(), args.rtf_seed, args.rtf_runs, Path(tmp))
        if args.hogs:
            results["hogs"] = beside_hogs(args.rtf_seed, args.hogs, Path(tmp))
        if args.base is not None and args.behaviour:
            results["behaviour"] = compare(args.base.resolve(), args.behaviour, Path(tmp))
    print(json.dumps(results, indent=2))
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
