"""Coverage against time (``coverage_time.png``): the ground seen against sim time, per drone
and by all together (``coverage_history.npz``, written by the world)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from scripts.analysis.figures.plotting import COLOURS, note, save, subplots
from scripts.analysis.figures.run import RunFiles


def draw_coverage_time(out: Path, t: np.ndarray, seen_all_m2: np.ndarray,
                       seen_m2: Mapping[str, np.ndarray], *, free_area_m2: float | None = None,
                       coverage_time_s: float | None = None,
                       lower_bound_s: float | None = None) -> Path:
    """The ground seen [m^2] against sim time ``t`` [s]: by all drones together and by each
    (``seen_m2``: drone id -> area per time); with ``free_area_m2`` a second axis shows the
    fraction of the free ground; the coverage time and its lower bound [s] as vertical lines;
    the legend below the axes, clear of every curve."""
    t = np.asarray(t, float)
    fig, ax = subplots((8, 5))
    if not len(t):
        note(ax, "no coverage history in this run")
    else:
        ax.plot(t, seen_all_m2, color="k", lw=2.0, label="all drones")
        for k, drone in enumerate(sorted(seen_m2)):
            ax.plot(t, seen_m2[drone], color=COLOURS[k % len(COLOURS)], lw=1.2, label=drone)
    if free_area_m2:
        ax.axhline(free_area_m2, color="0.4", ls=":", lw=1.0,
                   label=f"free ground {free_area_m2:.0f} m²")
        area = free_area_m2

        def to_share(seen: Any) -> Any:  # matplotlib hands arrays or scalars [m^2]
            return 100 * seen / area

        def to_area(share: Any) -> Any:  # [%]
            return share * area / 100

        ax.secondary_yaxis("right", functions=(to_share, to_area)) \
            .set_ylabel("of the free ground [%]")
    for when, style, label in ((coverage_time_s, "--", "coverage time"),
                               (lower_bound_s, "-.", "lower bound")):
        if when:
            ax.axvline(when, color="tab:gray", ls=style, lw=1.0, label=f"{label} {when:.1f} s")
    ax.set_xlabel("sim time [s]")
    ax.set_ylabel("ground seen [m²]")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.set_title("Ground seen by the detectors")
    handles = ax.get_legend_handles_labels()[0]
    if handles:  # below the axes: inside, it would hide a curve
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=min(4, len(handles)),
                  fontsize=8, frameon=False)
    return save(fig, out)


def coverage_time_figure(report: dict[str, Any], run: RunFiles, out: Path) -> Path:
    """Coverage against time of a loaded run, with the report's coverage time and bound."""
    h = run.history
    return draw_coverage_time(out, h.get("t", np.zeros(0)), h.get("all", np.zeros(0)),
                              {d: v for d, v in h.items() if d not in ("t", "all")},
                              free_area_m2=run.free_area_m2,
                              coverage_time_s=report.get("coverage_time_s"),
                              lower_bound_s=report.get("lower_bound_s"))
