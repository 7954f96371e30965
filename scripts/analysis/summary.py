"""A short human-readable account of one mission run, as Markdown (``summary.md``).

Pure text from the mission report (``report.json``, schema in the README): every field is
optional, so a ``--goto`` run (no coverage, no persons) or an aborted one still reads well.
Figures are linked by their path relative to the run directory.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

CAPTIONS = {"fig1_map_paths": "Fig. 1: the shared map and every drone's flown path",
            "fig2_rrt_tree": "Fig. 2: an RRT* tree on a slice of the final map",
            "coverage_time": "Ground seen against sim time",
            "rescue_path": "Rescue path against the optimal one"}
NA = "n/a"


def _num(value: object, spec: str = ".2f", unit: str = "") -> str:
    """``value`` formatted with ``spec`` and ``unit``; ``NA`` for a missing or NaN value."""
    if value is None or isinstance(value, bool) or not isinstance(value, int | float):
        return NA
    if isinstance(value, float) and math.isnan(value):
        return NA
    return f"{value:{spec}}{unit}"


def _pct(value: object, digits: int = 1) -> str:
    return _num(value * 100, f".{digits}f", " %") if isinstance(value, int | float) else NA


def _outcome(report: Mapping) -> list[str]:
    if "outcome" not in report and "allocator" not in report:
        return ["**A goto flight**: no scan, so the report holds no mission outcome.", ""]
    outcome = report.get("outcome", "unknown")
    reason = report.get("reason")
    lines = [f"**Outcome: {outcome}**" + (f": {reason}." if reason else ".")]
    if report.get("degraded"):
        lines += ["", f"**Verdict: {report.get('verdict', outcome)}** (see Degradation "
                      "below)."]
    elif "degradation" in report:
        lines += ["", f"**Verdict: {report.get('verdict', outcome)}**: no drone lost, no "
                      "wall-clock bound fired, no process stopped or missing."]
    return [*lines, ""]


def _degradation(report: Mapping) -> list[str]:
    """Every fact that degraded the run, one bullet each (``degraded``)."""
    reasons = report.get("degraded")
    if not reasons:
        return []
    return ["", "## Degradation", "", *(f"- {r}" for r in reasons)]


def _fleet(report: Mapping) -> str:
    drones = report.get("drones", [])
    scouts = [d.get("id", "?") for d in drones if d.get("role") != "rescue"]
    rescue = [d.get("id", "?") for d in drones if d.get("role") == "rescue"]
    parts = [f"{len(scouts)} scout{'s' * (len(scouts) != 1)}"
             + (f" ({', '.join(scouts)})" if scouts else "")]
    if rescue:
        parts.append(f"{len(rescue)} rescue drone{'s' * (len(rescue) != 1)} ({', '.join(rescue)})")
    line = f"- Drones: {', '.join(parts)}"
    return line + (f"; allocator {report['allocator']}" if report.get("allocator") else
                   " (no scan: a goto flight)")


def _timing(report: Mapping) -> Mapping:
    timing = report.get("timing")
    return timing if isinstance(timing, Mapping) else {}


def _time(report: Mapping) -> str:
    line = f"- Time: {_num(report.get('sim_time_s'), '.1f', ' s')} sim"
    timing = _timing(report)
    if timing.get("wall_time_s") is not None:
        line += (f" in {_num(timing.get('wall_time_s'), '.1f', ' s')} wall "
                 f"({_num(timing.get('real_time_factor'), '.2f', 'x')} real time)")
    return line


def _determinism(report: Mapping, shown: int = 3) -> list[str]:
    """One line: deterministic, or not and the first ``shown`` events that made it so."""
    if "deterministic" not in report:
        return []
    if report["deterministic"]:
        return ["- Deterministic: yes (the same configuration and seed give the same report "
                "apart from `timing`)"]
    reasons = report.get("nondeterminism") or []
    parts = [f"{x.get('process', '?')}"
             + (f" at {_num(x.get('sim_time_s'), '.1f', ' s')}"
                if x.get("sim_time_s") is not None else "") + f": {x.get('why', '?')}"
             for x in reasons[:shown]]
    if len(reasons) > shown:
        parts.append(f"{len(reasons) - shown} more in report.json")
    return ["- Deterministic: no" + (f": {'; '.join(parts)}" if parts else "")]


def _coverage(report: Mapping) -> list[str]:
    cover = report.get("coverage")
    if not cover:
        return []
    lines = [f"- Coverage: {_pct(cover.get('area_fraction'), 2)} of the free ground in the "
             f"reachable cells ({_num(cover.get('seen_area_m2'), '.1f')} of "
             f"{_num(cover.get('free_area_m2'), '.1f', ' m²')} seen, overlap "
             f"{_num(cover.get('overlap_area_m2'), '.1f', ' m²')}); cells "
             f"{cover.get('cells_scanned', NA)}/{cover.get('cells_total', NA)} scanned, "
             f"{cover.get('cells_unreachable', 0)} unreachable"]
    for cell, why in (cover.get("unreachable") or {}).items():
        lines.append(f"  - cell {cell} unreachable: {why}")
    line = f"- Coverage time: {_num(report.get('coverage_time_s'), '.1f', ' s')} sim"
    if report.get("lower_bound_s") is not None:
        line += (f" against a lower bound of {_num(report.get('lower_bound_s'), '.1f', ' s')}"
                 f" ({_num(report.get('coverage_over_lower_bound'), '.2f', 'x')})")
    return [*lines, line]


def _separation(report: Mapping) -> list[str]:
    """The separation between drones and the clearance to trunks, where the report has them."""
    sep = report.get("separation")
    lines = []
    if sep and sep.get("minimum") is not None:
        broke = sep["violations"]
        lines.append(f"- Separation: lowest {sep['minimum']:.2f} (1 or more keeps the rule), "
                     f"{sep['pair'][0]} and {sep['pair'][1]} at {sep['sim_time_s']:.2f} s; "
                     f"{broke} of {sep['ticks']} physics ticks below 1"
                     + (" **(the rule was broken)**" if broke else ""))
    elif sep:
        lines.append("- Separation: never two drones airborne at once")
    if report.get("min_trunk_clearance_m") is not None:
        lines.append(f"- Closest to a trunk's skin: {report['min_trunk_clearance_m']:.3f} m "
                     "(from a drone's centre)")
    return lines


def _health(report: Mapping) -> list[str]:
    lines = []
    if "collisions" in report:
        hit = [f"{d.get('id')}: {d.get('collisions')}" for d in report.get("drones", [])
               if d.get("collisions")]
        lines.append(f"- Collisions: {report['collisions']}" + (f" ({', '.join(hit)})"
                                                                if hit else ""))
    lines += _separation(report)
    m = report.get("map")
    if m:
        lines.append(f"- Map: recall {_num(m.get('recall'), '.3f')}, precision "
                     f"{_num(m.get('precision'), '.3f')} ({m.get('occupied_cells', NA)} "
                     f"occupied cells, {m.get('trunks_hit', NA)} trunks hit by a beam)")
    p = report.get("planning")
    if p:
        cpu = _timing(report).get("planning") or {}
        lines.append(f"- Planning: {p.get('calls', NA)} RRT* calls (median "
                     f"{_num(cpu.get('median_ms'), '.1f', ' ms')}, p95 "
                     f"{_num(cpu.get('p95_ms'), '.1f', ' ms')} CPU), {p.get('legs', NA)} legs, "
                     f"{p.get('replans', NA)} replans, {p.get('unreachable', NA)} waypoints "
                     f"given up")
    bus = _bus(report.get("bus") or {})
    return lines + ([bus] if bus else [])


def _bus(bus: Mapping) -> str:
    """Messages sent, invalid ones dropped (per process and key) and recorded, when known."""
    parts = []
    sent = bus.get("sent")
    if sent:
        parts.append(f"{sum(sum((keys or {}).values()) for keys in sent.values())} messages "
                     f"sent")
    dropped = bus.get("dropped")
    if dropped is not None:
        drops = {f"{proc} {key}": n for proc, keys in dropped.items()
                 for key, n in (keys or {}).items() if n}
        parts.append("no invalid message dropped" if not drops else
                     f"{sum(drops.values())} invalid messages dropped ("
                     + ", ".join(f"{k}: {n}" for k, n in sorted(drops.items())) + ")")
    recorded = bus.get("recorded")
    if recorded:
        parts.append(f"{recorded.get('messages', NA)} recorded in "
                     f"{recorded.get('file', 'the recording')}")
    for name, why in (bus.get("missing") or {}).items():
        parts.append(f"no counts of {name} ({why})")
    return f"- Bus: {', '.join(parts)}" if parts else ""


def _persons(report: Mapping) -> list[str]:
    persons = report.get("persons")
    if not persons:
        return []
    served = sum(p.get("status") == "delivered" for p in persons)
    lines = ["", "## Persons", "",
             f"{sum(p.get('status') != 'not found' for p in persons)} of {len(persons)} found, "
             f"{served} served.", "",
             "| person | status | found | position error | rescue | flown | optimal | "
             "flown / optimal | package from person |",
             "|---|---|---|---|---|---|---|---|---|"]
    for p in persons:
        found = (f"{_num(p.get('found_at_s'), '.1f', ' s')} by {p.get('found_by')}"
                 if p.get("found_at_s") is not None else NA)
        rescue = (f"{p.get('rescuer')}: {_num(p.get('dispatched_at_s'), '.1f')} → "
                  f"{_num(p.get('delivered_at_s'), '.1f', ' s')}"
                  if p.get("rescuer") else NA)
        status = p.get("status", NA) + (f" ({p['reason']})" if p.get("reason") else "")
        package = _num(p.get("package_distance_m"), ".2f", " m")
        if p.get("package_landed") is False:
            package += " (not landed)"
        lines.append(f"| {p.get('id', '?')} | {status} | {found} | "
                     f"{_num(p.get('position_error_m'), '.3f', ' m')} | {rescue} | "
                     f"{_num(p.get('rescue_path_m'), '.2f', ' m')} | "
                     f"{_num(p.get('optimal_path_m'), '.2f', ' m')} | "
                     f"{_num(p.get('flown_over_optimal'), '.4f')} | {package} |")
    if report.get("rescue_order"):
        lines += ["", "Rescue order: " + ", ".join(str(i) for i in report["rescue_order"])]
    return lines


def _drones(report: Mapping) -> list[str]:
    drones = report.get("drones")
    if not drones:
        return []
    lines = ["", "## Drones", "",
             "| drone | role | flown | cells scanned | collisions | closest to a trunk |",
             "|---|---|---|---|---|---|"]
    for d in drones:
        cells = d.get("cells_scanned")
        lines.append(f"| {d.get('id', '?')} | {d.get('role', NA)} | "
                     f"{_num(d.get('distance_m'), '.1f', ' m')} | "
                     f"{cells if cells is not None else NA} | {d.get('collisions', NA)} | "
                     f"{_num(d.get('min_clearance_m'), '.3f', ' m')} |")
    return lines


def _figures(figures: Sequence[str]) -> list[str]:
    if not figures:
        return []
    lines = ["", "## Figures"]
    for name in figures:
        caption = CAPTIONS.get(Path(name).stem, Path(name).stem)
        lines += ["", f"![{caption}]({name})"]
    return lines


VIEWS = {"mission.mp4": "the mission from above, from its recording",
         "foxglove.mcap": "the 3D scene: open it in Foxglove with docs/foxglove_layout.json"}


def _views(views: Sequence[str]) -> list[str]:
    if not views:
        return []
    return ["", "## Replay", "", *(f"- [{name}]({name}): {VIEWS.get(Path(name).name, '')}"
                                   for name in views)]


def render_summary(report: Mapping, figures: Sequence[str] = (),
                   title: str = "Mission summary", views: Sequence[str] = ()) -> str:
    """The summary's Markdown text: outcome and reason, the verdict, drones and allocator, sim
    and wall time, coverage against the lower bound, collisions, map quality, planning, bus
    drops, whether the run is deterministic, what degraded the mission, persons with rescue
    paths against the optimum, the drones, then ``figures`` (paths relative to the summary)
    as images and ``views`` (the animation, the Foxglove file) as links. Wall and CPU times
    come from the report's ``timing``."""
    lines = [f"# {title}", "", *_outcome(report), _fleet(report), _time(report),
             *_coverage(report), *_health(report), *_determinism(report),
             *_degradation(report), *_persons(report),
             *_drones(report), *_views(views), *_figures(figures)]
    return "\n".join(lines) + "\n"


def write_summary(run_dir: Path, report: dict, figures: list[Path],
                  views: Sequence[Path] = ()) -> Path:
    """Write ``summary.md`` into ``run_dir`` from the mission report, linking ``figures`` and
    ``views`` by their paths relative to ``run_dir``; returns its path."""
    run_dir = Path(run_dir)

    def links(paths: Sequence[Path]) -> list[str]:
        return [Path(os.path.relpath(Path(f).resolve(), run_dir.resolve())).as_posix()
                for f in paths]

    out = run_dir / "summary.md"
    out.write_text(render_summary(report, links(figures),
                                  f"Mission summary: {run_dir.resolve().name}", links(views)))
    return out
