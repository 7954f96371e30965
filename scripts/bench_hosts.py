"""What the layouts and the hosts cost: issue 18's benchmark.

    python -m scripts.bench_hosts [--seed 0] [--runs 1] [--json FILE]
        [--cases peer secure hosts hosts-5ms hosts-20ms hosts-rt hosts-5ms-rt hosts-20ms-rt]

Flies the default mission once per case and run, in the order given, run after run:

- ``peer``: every process a loopback peer (the default layout);
- ``secure``: a loopback router over mutual TLS with the mission's access control list;
- ``hosts``: the secure layout on three Linux network namespaces (router and world; the
  coordinator and the recorder; the agents), one launcher per host
  (``scripts.netlab.swarm``; root only);
- ``hosts-<D>ms``: the same with every link to the router delayed by D ms each way
  (``scripts.netlab.relay``); ``-rt``: paced to the wall clock (``--realtime 1``, the scan's
  time limit ``PACED_LIMIT_S``) instead of lockstep.

Prints one JSON line per run (real-time factor: sim s over the launchers' wall s, start-up
included; wall s; coverage time; outcome) and then each case's median real-time factor over
the peer layout's.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
import uuid
from pathlib import Path
from typing import Any

from scripts.bench_determinism import ROOT, fly, real_time_factor
from scripts.netlab.netns import can_make_namespaces, hosts
from scripts.netlab.swarm import fly as fly_hosts

CASES = ("peer", "secure", "hosts", "hosts-5ms", "hosts-20ms", "hosts-rt", "hosts-5ms-rt",
         "hosts-20ms-rt")
PACED_LIMIT_S = 200.0  # sim s a paced case may take (a mission that cannot fly ends there)


def run_case(case: str, seed: int, scratch: Path) -> dict[str, Any]:
    """One flight of ``case``: its row."""
    t0 = time.monotonic()
    if not case.startswith("hosts"):
        _, report = fly(ROOT, seed, scratch, "--layout", case)
        wall = time.monotonic() - t0
        rtf = real_time_factor(report)
    else:
        parts = case.split("-")
        delay = next((float(p[:-2]) for p in parts if p.endswith("ms")), None)
        flags = ["--seed", str(seed), "--mission", f"b{uuid.uuid4().hex[:10]}",
                 *(["--realtime", "1", "--set", f"coverage.time_limit_s={PACED_LIMIT_S:g}"]
                   if "rt" in parts else [])]
        with hosts(3) as machines:
            report = fly_hosts(ROOT, machines, scratch, flags, delay_ms=delay, timeout_s=1800)
        wall = time.monotonic() - t0
        rtf = report["sim_time_s"] / report["launchers_wall_s"]
    return {"case": case, "rtf": round(rtf, 3), "wall_s": round(wall, 1),
            "outcome": report.get("outcome"), "coverage_time_s": report.get("coverage_time_s"),
            "area_fraction": report["coverage"]["area_fraction"],
            "contacts": report.get("collisions"), "sim_time_s": report.get("sim_time_s"),
            "layout": (report.get("layout") or {}).get("layout"),
            "losses": len(report["degradation"]["losses"]),
            "failsafes": len(report["degradation"]["failsafes"]),
            "clearance_m": report.get("min_trunk_clearance_m"),
            "separation": report["separation"]["minimum"], "verdict": report.get("verdict")}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--runs", type=int, default=1, help="runs of every case (default 1)")
    parser.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES))
    parser.add_argument("--json", type=Path, default=None, metavar="FILE")
    args = parser.parse_args(argv)
    if any(c.startswith("hosts") for c in args.cases) and (why := can_make_namespaces()):
        print(f"bench_hosts: error: {why}", file=sys.stderr)
        return 2
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="bench_hosts_") as scratch:
        for run in range(args.runs):
            for case in args.cases:
                rows.append({**run_case(case, args.seed, Path(scratch) / f"{case}-{run}"),
                             "run": run})
                print(json.dumps(rows[-1]), flush=True)
    medians = {c: statistics.median(r["rtf"] for r in rows if r["case"] == c)
               for c in args.cases}
    base = medians.get("peer")
    for case, rtf in medians.items():
        ratio = f", {rtf / base:.3f} of peer" if base else ""
        print(f"{case}: median real-time factor {rtf:.2f}{ratio}")
    if args.json is not None:
        args.json.write_text(json.dumps({"runs": rows, "median_rtf": medians}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
