"""The paper's Fig. 1 (``fig1_map_paths.png``): the final shared map with every drone's flown
path, the true trunk outlines (detected or missed by the map), the persons and the cells, each
cell tinted with the colour of the drone that scanned it."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.collections import PatchCollection
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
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


CELL_ALPHA = 0.2  # the tint of a scanned cell


def _cells(ax: Axes, cells: Sequence[Sequence[int]], cell_m: float, **style: Any) -> None:
    """Coverage cells (column, row) of ``cell_m`` [m] as one collection of squares."""
    squares = [Rectangle((c * cell_m, r * cell_m), cell_m, cell_m) for c, r in cells]
    if squares:
        ax.add_collection(PatchCollection(squares, **style))


def draw_map_paths(out: Path, states: np.ndarray, resolution_m: float, trees: np.ndarray,
                   persons: np.ndarray, tracks: Mapping[str, np.ndarray], *,
                   cell_m: float | None = None,
                   scanned_by: Mapping[tuple[int, int], str] | None = None,
                   unreachable: Sequence[Sequence[int]] = (),
                   reported: np.ndarray | None = None, rescuers: Sequence[str] = (),
                   title: str = "Shared map and flown paths") -> Path:
    """The paper's Fig. 1: the map ``states`` ((ny, nx) ``Cell`` values, cells of
    ``resolution_m`` [m] from the origin), the true trunk outlines (rows x, y, r [m]; green
    where the map shows the trunk, red dashed where it misses it), the true ``persons`` (rows
    x, y) and the ``reported`` ones, the coverage cells of ``cell_m`` [m], each drone's track
    (rows t, x, y, z; rescue drones dashed) and, tinted in its colour, the cells it scanned
    (``scanned_by``: cell (column, row) -> drone; the legend counts them); the
    ``unreachable`` cells hatched red, and with ``scanned_by`` the cells left unscanned
    hatched grey."""
    states = np.asarray(states)
    trees = np.asarray(trees, float).reshape(-1, 3)
    ny, nx = states.shape
    width, height = nx * resolution_m, ny * resolution_m
    fig, ax = subplots((8, 8))
    draw_map(ax, states, resolution_m)
    colours = {d: COLOURS[k % len(COLOURS)] for k, d in enumerate(sorted(tracks))}
    extra: list[Artist] = []
    if cell_m:
        for drone in sorted({*(scanned_by or {}).values()}):
            cells = [c for c, d in (scanned_by or {}).items() if d == drone]
            _cells(ax, cells, cell_m, fc=colours.get(drone, "0.5"), ec="none",
                   alpha=CELL_ALPHA)
        gone = {(int(c), int(r)) for c, r in unreachable}
        _cells(ax, sorted(gone), cell_m, fc="none", ec="tab:red", hatch="xx", lw=0.0,
               alpha=0.6)
        if gone:
            extra.append(Patch(fc="none", ec="tab:red", hatch="xx", alpha=0.6,
                               label=f"cell unreachable ({len(gone)})"))
        if scanned_by is not None:
            cols, rows = round(width / cell_m), round(height / cell_m)
            left = [(c, r) for r in range(rows) for c in range(cols)
                    if (c, r) not in scanned_by and (c, r) not in gone]
            _cells(ax, left, cell_m, fc="none", ec="0.35", hatch="//", lw=0.0, alpha=0.6)
            if left:
                extra.append(Patch(fc="none", ec="0.35", hatch="//", alpha=0.6,
                                   label=f"cell not scanned ({len(left)})"))
        for v in np.arange(0, width + 1e-9, cell_m):
            ax.axvline(v, color="tab:blue", lw=0.3, alpha=0.5)
        for v in np.arange(0, height + 1e-9, cell_m):
            ax.axhline(v, color="tab:blue", lw=0.3, alpha=0.5)
    seen = detected_trunks(states, resolution_m, trees)
    discs(ax, trees[seen], fc="none", ec="tab:green", lw=0.6)
    discs(ax, trees[~seen], fc="none", ec="tab:red", lw=0.8, ls="--")
    counts = {d: sum(1 for v in (scanned_by or {}).values() if v == d) for d in tracks}
    for drone in sorted(tracks):
        track = np.asarray(tracks[drone], float).reshape(-1, 4)
        label = f"{drone} ({polyline_length(track[:, 1:3]):.0f} m"
        if scanned_by is not None and (counts[drone] or drone not in rescuers):
            label += f", {counts[drone]} cells scanned"
        ax.plot(track[:, 1], track[:, 2], lw=1.2, color=colours[drone],
                ls="--" if drone in rescuers else "-", label=label + ")")
    persons = np.asarray(persons, float).reshape(-1, 2)
    if len(persons):
        ax.plot(persons[:, 0], persons[:, 1], "*", ms=14, color="gold", mec="k", ls="none",
                label="person (true)")
    if reported is not None and len(reported):
        rep = np.asarray(reported, float).reshape(len(reported), -1)
        ax.plot(rep[:, 0], rep[:, 1], "x", ms=8, color="tab:purple", mew=1.5, ls="none",
                label="person (reported)")
    handles, _ = ax.get_legend_handles_labels()
    if cell_m and scanned_by:
        handles.append(Patch(fc="0.5", alpha=CELL_ALPHA,
                             label="cell scanned (tinted: by whom)"))
    handles += extra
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
    if m and run.scanned_by is None:
        title += "\n(no recording: the cells are not attributed to their scouts)"
    reported = [p["position"][:2] for p in m.get("persons", [])]
    unreachable = [json.loads(k) for k in m.get("unreachable", {})]
    return draw_map_paths(out, run.states, run.resolution_m, run.truth["trees"],
                          run.truth["persons"], run.tracks, cell_m=m.get("cell_m"),
                          scanned_by=run.scanned_by if m else None, unreachable=unreachable,
                          reported=np.asarray(reported, float).reshape(-1, 2),
                          rescuers=tuple(m.get("rescuers", {})), title=title)

