"""What the layouts cost: issue 18's benchmark, the part on one host.

    python -m scripts.bench_hosts [--seed 0] [--runs 3] [--layouts peer secure] [--json FILE]

Flies the default mission ``--runs`` times in each layout (``peer``: loopback peers;
``router``: a plain router; ``secure``: the router over mutual TLS with the mission's access
control list), alternating (peer, secure, peer, secure, ...), and prints each run's real-time
factor, wall time and coverage time, then each layout's median real-time factor over the
peer layout's. Runs on three network namespaces are not part of it yet.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from scripts.bench_determinism import ROOT, fly, real_time_factor


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--runs", type=int, default=3, help="runs per layout (default 3)")
    parser.add_argument("--layouts", nargs="+", choices=("peer", "router", "secure"),
                        default=["peer", "secure"])
    parser.add_argument("--json", type=Path, default=None, metavar="FILE")
    args = parser.parse_args(argv)
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="bench_hosts_") as scratch:
        for run in range(args.runs):
            for layout in args.layouts:
                t0 = time.monotonic()
                _, report = fly(ROOT, args.seed, Path(scratch) / f"{layout}-{run}",
                                "--layout", layout)
                rows.append({"layout": layout, "run": run, "rtf": real_time_factor(report),
                             "wall_s": round(time.monotonic() - t0, 1),
                             "outcome": report.get("outcome"),
                             "coverage_time_s": report.get("coverage_time_s"),
                             "security": (report.get("layout") or {}).get("layout")})
                print(json.dumps(rows[-1]), flush=True)
    medians = {layout: statistics.median(r["rtf"] for r in rows if r["layout"] == layout)
               for layout in args.layouts}
    base = medians.get("peer")
    for layout, rtf in medians.items():
        ratio = f", {rtf / base:.3f} of peer" if base else ""
        print(f"{layout}: median real-time factor {rtf:.2f}{ratio}")
    if args.json is not None:
        args.json.write_text(json.dumps({"runs": rows, "median_rtf": medians}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
