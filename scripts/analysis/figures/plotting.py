"""What every figure of a run shares: the headless backend, colours, the map drawn as cells,
trunk discs, notes, world-frame axes and saving to PNG."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.collections import PatchCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle

Point = tuple[float, float]
Box = tuple[float, float, float, float]  # x_min, y_min, x_max, y_max [m; world]
COLOURS: list[str] = plt.rcParams["axes.prop_cycle"].by_key()["color"]
DPI = 120


def subplots(figsize: tuple[float, float]) -> tuple[Figure, Axes]:
    """A new figure of ``figsize`` inches with one axes."""
    fig, ax = plt.subplots(figsize=figsize)
    return fig, ax


def save(fig: Figure, out: Path) -> Path:
    """Write ``fig`` as a PNG to ``out``, close it and return the path."""
    out = Path(out)
    fig.savefig(out, dpi=DPI, bbox_inches="tight")  # "tight": legends outside the axes
    plt.close(fig)
    return out


def box_figure(box: Box) -> tuple[Figure, Axes]:
    """A figure whose axes fit the box (x_min, y_min, x_max, y_max) [m] at equal aspect."""
    aspect = (box[2] - box[0]) / max(box[3] - box[1], 1e-9)
    return subplots((min(max(7.5 * aspect, 3.0), 10.0), 7.5))


def legend_outside(ax: Axes, handles: Sequence[Artist] | None = None) -> None:
    """The legend to the right of the axes."""
    kwargs: dict[str, Any] = {"handles": handles} if handles is not None else {}
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0.0,
              **kwargs)


def draw_map(ax: Axes, states: np.ndarray, resolution_m: float) -> None:
    """The map's cells: unknown grey, free white, occupied black."""
    ny, nx = states.shape
    shade = np.choose(np.asarray(states, np.intp), [0.85, 1.0, 0.0])
    ax.imshow(shade, origin="lower", extent=(0, nx * resolution_m, 0, ny * resolution_m),
              cmap="gray", vmin=0, vmax=1, interpolation="nearest")


def discs(ax: Axes, trees: np.ndarray, grow: float = 0.0, **style: Any) -> None:
    """Trunk discs (rows x, y, r [m]) grown by ``grow`` [m], as one collection."""
    patches = [Circle((x, y), r + grow) for x, y, r in trees]
    ax.add_collection(PatchCollection(patches, **style))


def note(ax: Axes, text: str) -> None:
    """``text`` boxed in the middle of the axes (a figure without its data says why)."""
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=12,
            bbox={"boxstyle": "round", "fc": "white", "ec": "0.5"})


def frame(ax: Axes, box: Box) -> None:
    """Limits, equal aspect and the world-frame axis labels."""
    ax.set_xlim(box[0], box[2])
    ax.set_ylim(box[1], box[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (world, east)")
    ax.set_ylabel("y [m] (world, north)")


def polyline_length(xy: np.ndarray) -> float:
    """Length [m] of a polyline (rows x, y)."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    return float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0
