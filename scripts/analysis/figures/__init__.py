"""Figures of one mission run, as PNG files.

Coordinates are metres in the world frame (x east, y north, origin at the base corner of the
area); times are sim seconds. The ``draw_*`` functions are pure functions of arrays and dicts
(a seed for anything random) that write one PNG each and return its path (``draw_rrt_tree``
also the number of tree edges drawn); ``write_figures`` loads a run directory's files
(``load_run``) and writes all four into it, one module each:

- ``fig1_map_paths.png`` (``map_paths``): the paper's Fig. 1, the final shared map with every
  drone's flown path, the true trunk outlines (detected or missed by the map), the persons, the
  cells.
- ``fig2_rrt_tree.png`` (``rrt_tree``): the paper's Fig. 2, an RRT* tree (``agents.planning``)
  on one slice of the final map, inflated as the agents inflate it, with the path it found.
- ``coverage_time.png`` (``coverage_time``): the ground seen against sim time, per drone and by
  all together (``coverage_history.npz``, written by the world).
- ``rescue_path.png`` (``rescue_path``): each rescue drone's flown track from dispatch to its
  arrival over the person, against the exact optimal path (``scripts.analysis.optimal``) on the
  true trunks.

A figure whose data the run lacks (no person served, no coverage history) is still written,
with a note saying so, so that every run directory holds the same four files. What the figures
share is in ``plotting``; what they read from a run directory, in ``run``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from scripts.analysis.figures.coverage_time import coverage_time_figure, draw_coverage_time
from scripts.analysis.figures.map_paths import detected_trunks, draw_map_paths, map_paths_figure
from scripts.analysis.figures.plotting import polyline_length
from scripts.analysis.figures.rescue_path import (
    RescueLeg,
    draw_rescue_path,
    rescue_leg,
    rescue_legs,
    rescue_path_figure,
)
from scripts.analysis.figures.rrt_tree import (
    SlicePlan,
    draw_rrt_tree,
    plan_on_slice,
    rrt_tree_figure,
    tree_edges,
)
from scripts.analysis.figures.run import RunFiles, load_run

FIGURES = ("fig1_map_paths.png", "fig2_rrt_tree.png", "coverage_time.png", "rescue_path.png")


def write_figures(run_dir: Path, report: dict[str, Any], seed: int = 0) -> list[Path]:
    """Write the four figures (``FIGURES``) into ``run_dir`` from its files and the mission
    report (``report.json``); ``seed`` seeds the RRT* of Fig. 2. Fig. 2 plans with the
    default ``PlanningConfig`` but the run's inflation (the run directory keeps no other
    planning setting). Returns the figures' paths, in ``FIGURES`` order."""
    run_dir = Path(run_dir)
    run = load_run(run_dir)
    fig1, fig2, coverage, rescue = (run_dir / name for name in FIGURES)
    return [map_paths_figure(run, fig1), rrt_tree_figure(report, run, fig2, seed),
            coverage_time_figure(report, run, coverage), rescue_path_figure(report, run, rescue)]


__all__ = ["FIGURES", "RescueLeg", "RunFiles", "SlicePlan", "detected_trunks",
           "draw_coverage_time", "draw_map_paths", "draw_rescue_path", "draw_rrt_tree",
           "load_run", "map_paths_figure", "plan_on_slice", "polyline_length", "rescue_leg",
           "rescue_legs", "tree_edges", "write_figures"]
