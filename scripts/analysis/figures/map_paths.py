"""The paper's Fig. 1 (``fig1_map_paths.png``): the final shared map with every drone's flown
path, the true trunk outlines (detected or missed by the map), the persons and the cells."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D
from scipy.spatial import cKDTree

from common.grid import Cell, GridGeometry
from scripts.analysis.figures.plotting import (
    COLOURS,
    discs,
    draw_map,
    frame,
    legend_outside,
    polyline_length,
    save,
    subplots,
)
from scripts.analysis.figures.run import RunFiles


def detected_trunks(states: np.ndarray, resolution_m: float, trees: np.ndarray) -> np.ndarray:
    """Per trunk (rows x, y, r [m]) whether the map shows it: an occupied cell's centre within
    r + one cell of its centre (the recall rule of ``scripts.analysis.evaluation.map_quality``)."""
    trees = np.asarray(trees, float).reshape(-1, 3)
    states = np.asarray(states)
    occupied = np.flatnonzero(states.ravel() == Cell.OCCUPIED)
    if not len(occupied) or not len(trees):
        return np.zeros(len(trees), bool)
    ny, nx = states.shape
    geometry = GridGeometry(nx * resolution_m, ny * resolution_m, resolution_m)
    d, _ = cKDTree(geometry.centers(occupied)).query(trees[:, :2])
    return d <= trees[:, 2] + resolution_m


def draw_map_paths(out: Path, states: np.ndarray, resolution_m: float, trees: np.ndarray,
                   persons: np.ndarray, tracks: Mapping[str, np.ndarray], *,
                   cell_m: float | None = None,
                   tours: Mapping[str, Sequence[Sequence[Sequence[int]]]] | None = None,
                   reported: np.ndarray | None = None, rescuers: Sequence[str] = (),
                   title: str = "Shared map and flown paths") -> Path:
    """The paper's Fig. 1: the map ``states`` ((ny, nx) ``Cell`` values, cells of
    ``resolution_m`` [m] from the origin), the true trunk outlines (rows x, y, r [m]; green
    where the map shows the trunk, red dashed where it misses it), the true ``persons`` (rows
    x, y) and the ``reported`` ones, the coverage cells of ``cell_m`` [m], each drone's track
    (rows t, x, y, z; rescue drones dashed) and the cell centres of its first tour (``tours``:
    per drone a list of tours, each a list of cells (column, row))."""
    states = np.asarray(states)
    trees = np.asarray(trees, float).reshape(-1, 3)
    ny, nx = states.shape
    width, height = nx * resolution_m, ny * resolution_m
    fig, ax = subplots((8, 8))
    draw_map(ax, states, resolution_m)
    seen = detected_trunks(states, resolution_m, trees)
    discs(ax, trees[seen], fc="none", ec="tab:green", lw=0.6)
    discs(ax, trees[~seen], fc="none", ec="tab:red", lw=0.8, ls="--")
    if cell_m:
        for v in np.arange(0, width + 1e-9, cell_m):
            ax.axvline(v, color="tab:blue", lw=0.3, alpha=0.5)
        for v in np.arange(0, height + 1e-9, cell_m):
            ax.axhline(v, color="tab:blue", lw=0.3, alpha=0.5)
    for k, drone in enumerate(sorted(tracks)):
        track = np.asarray(tracks[drone], float).reshape(-1, 4)
        colour = COLOURS[k % len(COLOURS)]
        ax.plot(track[:, 1], track[:, 2], lw=1.2, color=colour,
                ls="--" if drone in rescuers else "-",
                label=f"{drone} ({polyline_length(track[:, 1:3]):.0f} m)")
        for tour in (tours or {}).get(drone, [])[:1]:
            centres = (np.asarray(tour, float).reshape(-1, 2) + 0.5) * (cell_m or 0.0)
            if cell_m and len(centres):
                ax.plot(centres[:, 0], centres[:, 1], "o", ms=2.5, color=colour, alpha=0.6)
    persons = np.asarray(persons, float).reshape(-1, 2)
    if len(persons):
        ax.plot(persons[:, 0], persons[:, 1], "*", ms=14, color="gold", mec="k", ls="none",
                label="person (true)")
    if reported is not None and len(reported):
        rep = np.asarray(reported, float).reshape(len(reported), -1)
        ax.plot(rep[:, 0], rep[:, 1], "x", ms=8, color="tab:purple", mew=1.5, ls="none",
                label="person (reported)")
    handles, _ = ax.get_legend_handles_labels()
    handles += [Line2D([], [], color="tab:green", lw=0.8,
                       label=f"trunk on the map ({int(seen.sum())})")]
    if (~seen).any():
        handles.append(Line2D([], [], color="tab:red", lw=0.8, ls="--",
                              label=f"trunk not on the map ({int((~seen).sum())})"))
    legend_outside(ax, handles)
    frame(ax, (0.0, 0.0, width, height))
    ax.set_title(title)
    return save(fig, out)


def map_paths_figure(run: RunFiles, out: Path) -> Path:
    """Fig. 1 of a loaded run."""
    m = run.mission
    title = f"Shared map and flown paths ({m.get('allocator', 'goto')})"
    if m.get("coverage_time_s"):
        title += f", coverage in {m['coverage_time_s']:.1f} s sim"
    tours = {d: v.get("tours", []) for d, v in m.get("drones", {}).items()}
    reported = [p["position"][:2] for p in m.get("persons", [])]
    return draw_map_paths(out, run.states, run.resolution_m, run.truth["trees"],
                          run.truth["persons"], run.tracks, cell_m=m.get("cell_m"), tours=tours,
                          reported=np.asarray(reported, float).reshape(-1, 2),
                          rescuers=tuple(m.get("rescuers", {})), title=title)

