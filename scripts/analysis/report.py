"""The mission report of a run directory: ``report.json``, the figures and ``summary.md``.

The launcher writes them when a mission ends (``write_report``, then
``write_figures_and_summary``; ``write_aborted_report`` for one cut short). Run by itself on a
finished run directory it writes them again from the files there, keeping the wall time of
the ``report.json`` it replaces (its ``timing``'s ``TIMING``; the launcher's report of a
mission cut short stays one):

    python -m scripts.analysis.report RUN_DIR

Exit status: 0 written; 1 the run lacks a file the evaluation needs; 2 not a run directory.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from common.files import write_json
from common.messages import MissionPhase
from common.process import EXIT_FAILED, EXIT_OK, EXIT_USAGE
from coordinator.recorder import RECORDING
from coordinator.recording import read_recording
from scripts.analysis.degradation import degradation, launcher_times, verdict
from scripts.analysis.determinism import with_determinism
from scripts.analysis.evaluation import evaluate_run
from scripts.analysis.figures import write_figures
from scripts.analysis.mission_log import read_log
from scripts.analysis.summary import write_summary

REPORT = "report.json"
NEEDED = ("ground_truth.json", "world_results.json", "coordinator_results.json", "map.npz")
TIMING = ("wall_time_s", "real_time_factor")  # of ``timing``: what the run's files do not hold


def write_aborted_report(run_dir: Path, reason: str, wall_s: float,
                         who: str = "launcher") -> dict[str, Any]:
    """``report.json`` of a mission cut short: the outcome, why, what degraded it before
    (``scripts.analysis.degradation``), what made it non-deterministic
    (``scripts.analysis.determinism``), how far it got as the recording shows it (the
    world's ground truth files may be missing) and ``timing``: the wall time ``wall_s`` and
    that of the launcher's events."""
    report: dict[str, Any] = {"outcome": MissionPhase.ABORTED.value, "reason": reason}
    recording = run_dir / RECORDING
    log = None
    if recording.exists():
        try:
            log = read_log(read_recording(recording))
        except ValueError:  # no mission configuration in it
            log = None
    section, reasons = degradation(run_dir, _results(run_dir / "coordinator_results.json"),
                                   _results(run_dir / "world_results.json"), log)
    report.update(verdict=verdict(report["outcome"], reasons, section), degraded=reasons)
    report = with_determinism(report, run_dir)
    if log is not None:
        if log.status is not None:
            st = log.status
            report.update(sim_time_s=round(st.sim_time, 3), phase_reached=st.phase,
                          coverage={"cells_total": st.cells_total,
                                    "cells_scanned": st.cells_scanned,
                                    "cells_unreachable": st.cells_unreachable},
                          persons_found=st.persons_found, persons_served=st.persons_served)
        report["events"] = [{"sim_time_s": round(e.sim_time, 3), "kind": e.kind,
                             "drone": e.drone_id, "detail": e.detail} for e in log.events]
    report["degradation"] = section
    report["timing"] = {"wall_time_s": round(wall_s, 2), "launcher": launcher_times(run_dir)}
    write_json(run_dir / REPORT, report)
    print(f"{who}: mission aborted: {reason}; report in {run_dir / REPORT}",
          file=sys.stderr, flush=True)
    return report


def _results(path: Path) -> dict[str, Any] | None:
    """A results file of the run (None when it is missing or does not parse)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def write_figures_and_summary(run_dir: Path, report: dict[str, Any],
                              who: str = "launcher") -> None:
    """The run's PNG figures and ``summary.md`` (see ``scripts.analysis.figures``); then,
    for a degraded mission, a warning on standard error (``warn_degraded``)."""
    figures = write_figures(run_dir, report)
    views = write_views(run_dir, who)
    summary = write_summary(run_dir, report, figures, views)
    print(f"{who}: {len(figures)} figures and {summary}", flush=True)
    warn_degraded(report, who)


def write_views(run_dir: Path, who: str = "launcher") -> list[Path]:
    """``foxglove.mcap`` (the 3D scene for Foxglove) and ``mission.mp4`` (the animation from
    above) from the run's recording; none without one. A view that cannot be made is said on
    standard error and left out: it never fails the run."""
    if not (Path(run_dir) / RECORDING).exists():
        return []
    from scripts.view3d.animate import write_animation
    from scripts.view3d.export import export
    out: list[Path] = []
    try:
        t0 = time.process_time()
        mcap, counts = export(run_dir)
        print(f"{who}: {sum(counts.values())} Foxglove messages on {len(counts)} topics in "
              f"{mcap} ({time.process_time() - t0:.1f} s CPU)", flush=True)
        out.append(mcap)
        t0 = time.process_time()
        animation = write_animation(run_dir)
        print(f"{who}: {animation.frames} frames ({animation.speedup:g}x) in {animation.path} "
              f"({time.process_time() - t0:.1f} s CPU)", flush=True)
        out.append(animation.path)
    except (OSError, ValueError, RuntimeError) as exc:
        print(f"{who}: warning: no 3D view or animation: {exc}", file=sys.stderr, flush=True)
    return out


def warn_degraded(report: dict[str, Any], who: str = "launcher") -> None:
    """For a report with anything ``degraded``: the line ``<who>: warning: mission <verdict>``
    and each fact indented below it, on standard error."""
    reasons = report.get("degraded") or []
    if not reasons:
        return
    what = report.get("verdict") or f"degraded: {len(reasons)} problems"
    print(f"{who}: warning: mission {what}", file=sys.stderr, flush=True)
    for reason in reasons:
        print(f"    {reason}", file=sys.stderr, flush=True)


def write_report(run_dir: Path, wall_s: float | None, who: str = "launcher",
                 timing: dict[str, Any] | None = None) -> dict[str, Any] | None:
    """Judge the run against the ground truth; write ``report.json`` (None, said on standard
    error, when a file the evaluation needs is missing). ``timing`` replaces the wall time
    and real-time factor of the report's ``timing`` by those of an earlier report of the
    same run."""
    try:
        report = evaluate_run(run_dir, wall_s)
    except FileNotFoundError as exc:
        print(f"{who}: no evaluation: {exc.filename} is missing", file=sys.stderr)
        return None
    for key, value in (timing or {}).items():
        if key in report["timing"]:
            report["timing"][key] = value
    write_json(run_dir / REPORT, report)
    m = report["map"]
    line = (f"{who}: map recall {m['recall']:.3f}, precision {m['precision']:.3f}, "
            f"collisions {report['collisions']}")
    if "coverage" in report:
        c = report["coverage"]
        when = report.get("coverage_time_s")
        line += f", coverage {100 * c['area_fraction']:.1f} % of the reachable area " + (
            f"in {when:.2f} s sim" if when is not None else
            f"({c.get('cells_scanned')} of {c.get('cells_total')} cells scanned)")
        if "real_time_factor" in report["timing"]:
            line += f" ({report['timing']['real_time_factor']:.1f}x real time)"
    print(f"{line}; report in {run_dir / REPORT}")
    return report


def _previous(run_dir: Path) -> dict[str, Any]:
    """The run's current ``report.json`` ({} when there is none or it does not parse)."""
    try:
        old = json.loads((run_dir / REPORT).read_text())
    except (OSError, ValueError):
        return {}
    return old if isinstance(old, dict) else {}


def rewrite(run_dir: Path) -> int:
    """Write the report, figures and summary of a finished run again; the exit status."""
    old = _previous(run_dir)
    timing = old.get("timing")
    times: dict[str, Any] = timing if isinstance(timing, dict) else {}
    wall = times.get("wall_time_s")
    wall_s = float(wall) if isinstance(wall, int | float) else None
    if old.get("outcome") == MissionPhase.ABORTED.value and "map" not in old:
        # the launcher's report of a mission cut short (a coordinator that ended the mission
        # aborted itself left every file: its report is made again in full)
        write_aborted_report(run_dir, str(old.get("reason", "")), wall_s or 0.0, who="report")
        return EXIT_OK
    report = write_report(run_dir, wall_s, who="report",
                          timing={k: times[k] for k in TIMING if k in times})
    if report is None:
        return EXIT_FAILED
    write_figures_and_summary(run_dir, report, who="report")
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m scripts.analysis.report",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", type=Path, help="a finished run directory")
    args = parser.parse_args(argv)
    run_dir: Path = args.run_dir
    if not run_dir.is_dir():
        print(f"report: error: {run_dir}: no such directory", file=sys.stderr)
        return EXIT_USAGE
    missing = [name for name in NEEDED if not (run_dir / name).is_file()]
    if missing:
        print(f"report: error: {run_dir} is not a finished run directory: no "
              f"{', '.join(missing)}", file=sys.stderr)
        return EXIT_USAGE
    return rewrite(run_dir)


if __name__ == "__main__":
    sys.exit(main())
