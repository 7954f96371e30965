"""Run one benchmark script on two checkouts in alternating runs (A, B, A, B, ...) and compare
one figure from the JSON each run writes. This VM's speed drifts by up to 1.5x within minutes,
so only figures from the same alternating series compare.

    python scripts/bench_ab.py --base /tmp/base --runs 3 --key lockstep_rtf.peer.4 \\
        -- scripts/bench_sim.py --bare --drones 4 --layouts peer --repeats 1

A is ``--base`` (e.g. a ``git worktree`` of the commit before a change), B this checkout. The
script path is relative to each checkout; ``--json FILE`` is appended to its arguments.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def figure(data: object, key: str) -> float:
    """The number at dotted ``key`` in nested JSON objects (``lockstep_rtf.peer.4``)."""
    for part in key.split("."):
        if not isinstance(data, dict) or part not in data:
            raise KeyError(f"no {part!r} on the way to {key!r}")
        data = data[part]
    if not isinstance(data, int | float):
        raise TypeError(f"{key!r} is {data!r}, not a number")
    return float(data)


def run_once(tree: Path, command: list[str], out: Path) -> dict:
    """The benchmark run in ``tree`` (its own packages first on the path); its JSON."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    script, *args = command
    subprocess.run([sys.executable, str(tree / script), *args, "--json", str(out)],
                   cwd=tree, env=env, check=True, stdout=subprocess.DEVNULL)
    return json.loads(out.read_text())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, required=True, help="the checkout to compare against (A)")
    ap.add_argument("--runs", type=int, default=3, help="runs per checkout (default 3)")
    ap.add_argument("--key", required=True, help="dotted path of the figure in the JSON")
    ap.add_argument("--json", type=Path, help="write every run's figure here")
    ap.add_argument("command", nargs=argparse.REMAINDER, help="-- SCRIPT [ARGS...]")
    args = ap.parse_args(argv)
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        ap.error("give the benchmark after --, e.g. -- scripts/bench_sim.py --bare")
    if args.runs < 1:
        ap.error("--runs must be at least 1")
    trees = {"A": args.base.resolve(), "B": ROOT}
    for name, tree in trees.items():
        if not (tree / command[0]).is_file():
            ap.error(f"{name}: no {command[0]} in {tree}")
    got: dict[str, list[float]] = {"A": [], "B": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.runs):
            for name, tree in trees.items():
                value = figure(run_once(tree, command, Path(tmp) / f"{name}{i}.json"), args.key)
                got[name].append(value)
                print(f"run {i + 1} {name}: {args.key} = {value:.4g}", flush=True)
    med = {k: statistics.median(v) for k, v in got.items()}
    print(f"A {trees['A']}: median {med['A']:.4g} of {got['A']}")
    print(f"B {trees['B']}: median {med['B']:.4g} of {got['B']}")
    print(f"B / A = {med['B'] / med['A']:.3f}")
    if args.json:
        args.json.write_text(json.dumps({"trees": {k: str(v) for k, v in trees.items()},
                                         "key": args.key, "command": command, "runs": got,
                                         "median": med, "ratio": med["B"] / med["A"]},
                                        indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
