"""How close do the drones come, to each other and to the trunks? Issue 17's benchmark.

    python scripts/bench_separation.py --seeds 0 1 2 3 4 5 6 7 8 9
    python scripts/bench_separation.py --seeds 0 1 --scenarios default --allocators balanced \\
        --base /tmp/base

Flies each scenario (``default``: the default mission; ``crowded``: ``scenarios/crowded.toml``,
5 scouts, 2 rescue drones, 4 persons) with each allocator for every seed, one mission at a time,
and prints one row per mission: outcome, the separation rule's lowest value and its violations
(physics ticks below 1, ``common.separation``), the least trunk clearance [m], the contacts
between drones and with trunks, and the coverage time [sim s]. With ``--base TREE`` the same
missions (of the ``--base-scenarios``, default: ``default``) are flown by that checkout too,
alternating (A = ``TREE``, B = this one), and the coverage time of B over A is summarised.
``--json FILE`` keeps every row.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from pathlib import Path
from typing import Any

from scripts.bench_determinism import ROOT, fly

SCENARIOS = {"default": (), "crowded": ("--scenario", str(ROOT / "scenarios" / "crowded.toml"))}


def row(report: dict[str, Any]) -> dict[str, Any]:
    """What one mission's report says of its safety (None where a report predates it)."""
    sep = report.get("separation") or {}
    contacts = report.get("contacts") or {}
    return {"outcome": report.get("outcome"), "separation_min": sep.get("minimum"),
            "pair": sep.get("pair"), "at_s": sep.get("sim_time_s"),
            "violations": sep.get("violations"),
            "min_trunk_clearance_m": report.get("min_trunk_clearance_m"),
            "drone_contacts": contacts.get("drone"), "tree_contacts": contacts.get("tree"),
            "collisions": report.get("collisions"),
            "coverage_time_s": report.get("coverage_time_s")}


def missions(args: argparse.Namespace) -> list[tuple[str, str, int]]:
    return [(scenario, allocator, seed) for scenario in args.scenarios
            for allocator in args.allocators for seed in args.seeds]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    parser.add_argument("--scenarios", nargs="+", choices=sorted(SCENARIOS),
                        default=["crowded", "default"])
    parser.add_argument("--allocators", nargs="+", choices=("bfs", "balanced"),
                        default=["bfs", "balanced"])
    parser.add_argument("--base", type=Path, default=None, metavar="TREE",
                        help="another checkout to fly the same missions, alternating")
    parser.add_argument("--base-scenarios", nargs="+", choices=sorted(SCENARIOS),
                        default=["default"], help="the scenarios --base flies too")
    parser.add_argument("--json", type=Path, default=None, metavar="FILE")
    args = parser.parse_args()
    trees = [("B", ROOT)] if args.base is None else [("A", args.base), ("B", ROOT)]
    rows: list[dict[str, Any]] = []
    todo = missions(args)
    with tempfile.TemporaryDirectory(prefix="bench_separation_") as scratch:
        for n, (scenario, allocator, seed) in enumerate(todo, 1):
            for label, tree in trees:
                if label == "A" and scenario not in args.base_scenarios:
                    continue
                run_dir = Path(scratch) / f"{label}-{scenario}-{allocator}-{seed}"
                options = (*SCENARIOS[scenario], "--allocator", allocator)
                _, report = fly(tree, seed, run_dir, *options)
                out = {"tree": label, "scenario": scenario, "allocator": allocator,
                       "seed": seed, **row(report)}
                rows.append(out)
                print(f"[{n}/{len(todo)}] {json.dumps(out)}", flush=True)
    summarise(rows)
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")


def summarise(rows: list[dict[str, Any]]) -> None:
    """Per tree, scenario and allocator: missions, violations, the separation's range, the
    least trunk clearance, contacts; B's coverage time over A's where both flew."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["tree"], r["scenario"], r["allocator"]), []).append(r)
    print("| tree | scenario | allocator | missions | with violations | separation min "
          "(lowest / median) | least trunk clearance [m] | drone contacts | trunk contacts |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (tree, scenario, allocator), group in sorted(groups.items()):
        seps = [r["separation_min"] for r in group if r["separation_min"] is not None]
        clear = [r["min_trunk_clearance_m"] for r in group
                 if r["min_trunk_clearance_m"] is not None]
        print(f"| {tree} | {scenario} | {allocator} | {len(group)} | "
              f"{sum(1 for r in group if r['violations'])} | "
              f"{min(seps, default=float('nan')):.3f} / "
              f"{statistics.median(seps) if seps else float('nan'):.3f} | "
              f"{min(clear, default=float('nan')):.3f} | "
              f"{sum(r['drone_contacts'] or 0 for r in group)} | "
              f"{sum(r['tree_contacts'] or 0 for r in group)} |")
    paired = {(r["scenario"], r["allocator"], r["seed"]): r for r in rows if r["tree"] == "A"}
    ratios = [r["coverage_time_s"] / paired[k]["coverage_time_s"] for r in rows
              if r["tree"] == "B" and (k := (r["scenario"], r["allocator"], r["seed"])) in paired
              and r["coverage_time_s"] and paired[k]["coverage_time_s"]]
    if ratios:
        print(f"coverage time B / A: median {statistics.median(ratios):.3f}, "
              f"max {max(ratios):.3f} over {len(ratios)} missions")


if __name__ == "__main__":
    main()
