"""Start-up cost of each process kind: the wall time to import its ``__main__`` module in a fresh
interpreter, the modules that brings in, and which heavy libraries among them.

With ``--base TREE`` the same is measured on another checkout (e.g. a ``git worktree`` of the
commit before a change) in alternating runs, A then B, so that the machine's drift cancels:

    python scripts/bench_startup.py --runs 15 --base /tmp/base [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
KINDS = ("world", "agents", "coordinator")
HEAVY = ("pybullet", "scipy", "networkx", "matplotlib", "zenoh", "agents", "coordinator", "world")
PROBE = """
import json, sys, time
t0 = time.perf_counter()
import {kind}.__main__
dt = time.perf_counter() - t0
heavy = sorted({{m.split('.')[0] for m in sys.modules}} & set({heavy!r}))
print(json.dumps({{"import_s": dt, "modules": len(sys.modules), "heavy": heavy}}))
"""


def probe(tree: Path, kind: str) -> dict:
    """One fresh interpreter importing ``kind``'s entry module from ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, "-c", PROBE.format(kind=kind, heavy=HEAVY)],
                         cwd=tree, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10, help="runs per tree and kind (default 10)")
    ap.add_argument("--base", type=Path, help="another checkout to compare against (A)")
    ap.add_argument("--kinds", default=",".join(KINDS), help="process kinds, comma-separated")
    ap.add_argument("--json", type=Path, help="write the results here too")
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error("--runs must be at least 1")
    trees = {"base": args.base.resolve()} if args.base else {}
    trees["this"] = ROOT
    for tree in trees.values():
        if not (tree / "world" / "__main__.py").is_file():
            ap.error(f"--base {tree}: no world/__main__.py there")
    kinds = args.kinds.split(",")
    times: dict[str, dict[str, list[float]]] = {t: {k: [] for k in kinds} for t in trees}
    last: dict[str, dict[str, dict]] = {t: {} for t in trees}
    for run in range(args.runs):
        for kind in kinds:
            for name, tree in trees.items():  # alternating: A, B, A, B
                result = probe(tree, kind)
                times[name][kind].append(result["import_s"])
                last[name][kind] = result
        print(f"run {run + 1}/{args.runs} done", file=sys.stderr)
    rows = {}
    print(f"{'tree':6} {'process':12} {'import median [ms]':>19} {'min':>7} {'modules':>8}  heavy")
    for name in trees:
        for kind in kinds:
            ts = times[name][kind]
            info = last[name][kind]
            rows[f"{name}/{kind}"] = {"median_s": statistics.median(ts), "min_s": min(ts),
                                      "runs": ts, "modules": info["modules"],
                                      "heavy": info["heavy"]}
            print(f"{name:6} {kind:12} {1000 * statistics.median(ts):19.0f} "
                  f"{1000 * min(ts):7.0f} {info['modules']:8d}  {' '.join(info['heavy'])}")
    if args.base:
        for kind in kinds:
            ratio = rows[f"this/{kind}"]["median_s"] / rows[f"base/{kind}"]["median_s"]
            print(f"{kind}: this / base = {ratio:.2f}")
    if args.json:
        args.json.write_text(json.dumps({"trees": {k: str(v) for k, v in trees.items()},
                                         "results": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
