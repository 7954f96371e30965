"""The balanced allocator at scale (issue 19): its planned makespan against the lower bound,
and its CPU time, for the default forest and the scale scenarios.

    python -m scripts.bench_allocation [--json OUT]

Every drone at its launch position at the base corner, every cell of the area to scan (no
obstacles), the allocator as the coordinator calls it (``coordinator.balanced``). Target: for
20 drones on 33 x 33 cells, within 1.3x the bound (``makespan_lower_bound``, which counts the
transit to each drone's first cell) in under 2 s of CPU.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from common.config import load_config
from common.layout import launch_positions
from coordinator.balanced import balanced_tours, makespan, makespan_lower_bound

ROOT = Path(__file__).resolve().parent.parent
CASES = {"default, 3 scouts": None, "scale10": ROOT / "scenarios" / "scale10.toml",
         "scale20": ROOT / "scenarios" / "scale20.toml"}


def measure(scenario: Path | None) -> dict[str, float]:
    cfg = load_config(scenario)
    cell = cfg.coverage.cell_m
    nx, ny = int(cfg.forest.width_m // cell), int(cfg.forest.height_m // cell)
    cells = {(i, j) for i in range(nx) for j in range(ny)}
    starts = {d: (float(p[0]), float(p[1])) for d, p in zip(cfg.drone_ids, launch_positions(cfg))}
    t0 = time.process_time()
    tours = balanced_tours(cells, starts, cell)
    cpu = time.process_time() - t0
    planned, bound = makespan(tours, starts, cell), makespan_lower_bound(cells, starts, cell)
    return {"drones": len(starts), "cells": len(cells), "makespan_m": round(planned, 1),
            "bound_m": round(bound, 1), "ratio": round(planned / bound, 3),
            "cpu_s": round(cpu, 2)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    rows = {}
    for name, scenario in CASES.items():
        rows[name] = row = measure(scenario)
        print(f"{name}: {row['drones']} drones, {row['cells']} cells: makespan "
              f"{row['makespan_m']} m, bound {row['bound_m']} m, {row['ratio']}x, "
              f"{row['cpu_s']} s CPU", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
