"""The rescue path against the optimum (``rescue_path.png``): each rescue drone's flown track
from dispatch to its arrival over the person, against the exact optimal path
(``scripts.analysis.optimal``) on the true trunks."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.patches import Patch

from scripts.analysis.evaluation import ARRIVE_SLACK_M
from scripts.analysis.figures.plotting import (
    COLOURS,
    Box,
    Point,
    box_figure,
    discs,
    frame,
    legend_outside,
    note,
    polyline_length,
    save,
)
from scripts.analysis.figures.run import RunFiles, inflation, served
from scripts.analysis.optimal import OptimalPath, sample, shortest_path


@dataclass(frozen=True)
class RescueLeg:
    """One rescue: ``rescuer``'s ``flown`` track (rows x, y [m; world]) from its dispatch to
    its arrival over person ``person`` (true position ``target``), and the exact optimal path
    from where it was at dispatch (None if there is none)."""

    person: int
    rescuer: str
    target: Point
    flown: np.ndarray
    optimal: OptimalPath | None

    @property
    def flown_m(self) -> float:
        """Flown length [m]: the track plus the straight remainder to the person (as the
        report's ``rescue_path_m``)."""
        rest = math.dist(self.flown[-1], self.target) if len(self.flown) else 0.0
        return polyline_length(self.flown) + rest


def rescue_leg(track: np.ndarray, person: int, rescuer: str, target: Point, aim: Point,
               dispatched_at_s: float, delivered_at_s: float, trees: np.ndarray,
               inflation_m: float, bounds: Box,
               arrive_m: float = 0.5) -> RescueLeg:
    """The rescue of ``person`` as ``scripts.analysis.evaluation.rescue_figures`` measures it: the
    track (rows t, x, y, z) from dispatch until it first comes within ``arrive_m`` of ``aim``
    (where the drone was sent) or the delivery, whichever is first; the optimum from the
    track's sample nearest the dispatch to ``target`` on ``trees`` inflated by ``inflation_m``
    inside ``bounds`` (x_min, y_min, x_max, y_max) [m]."""
    track = np.asarray(track, float).reshape(-1, 4)
    later = track[track[:, 0] >= dispatched_at_s]
    near = np.hypot(later[:, 1] - aim[0], later[:, 2] - aim[1]) <= arrive_m + ARRIVE_SLACK_M
    arrived = float(later[int(np.argmax(near)), 0]) if near.any() else float(track[-1, 0])
    arrived = min(arrived, delivered_at_s)
    flown = later[later[:, 0] <= arrived, 1:3]
    start = track[int(np.argmin(np.abs(track[:, 0] - dispatched_at_s))), 1:3]
    best = shortest_path(np.asarray(trees, float).reshape(-1, 3),
                         (float(start[0]), float(start[1])), target, inflation_m, bounds)
    return RescueLeg(person, rescuer, target, flown, best)


def _view(bounds: Box, parts: Sequence[np.ndarray],
          margin_m: float = 2.0, min_share: float = 0.4) -> Box:
    """The part of ``bounds`` around the points (rows x, y [m]) plus ``margin_m``, each side at
    least ``min_share`` of the longer one (a straight leg still shows its neighbourhood); all of
    ``bounds`` without points."""
    xy = np.concatenate([np.asarray(p, float).reshape(-1, 2) for p in parts]) if parts \
        else np.zeros((0, 2))
    if not len(xy):
        return bounds
    lo, hi = xy.min(axis=0) - margin_m, xy.max(axis=0) + margin_m
    side = min_share * float((hi - lo).max())
    centre = (lo + hi) / 2
    lo, hi = np.minimum(lo, centre - side / 2), np.maximum(hi, centre + side / 2)
    return (max(bounds[0], float(lo[0])), max(bounds[1], float(lo[1])),
            min(bounds[2], float(hi[0])), min(bounds[3], float(hi[1])))


def draw_rescue_path(out: Path, trees: np.ndarray, inflation_m: float,
                     bounds: Box,
                     legs: Sequence[RescueLeg]) -> Path:
    """Each rescue's flown track (and its straight remainder to the person, dotted) against
    the exact optimal path, over the true trunks (rows x, y, r [m]) and their outlines grown by
    ``inflation_m`` [m]; lengths, the trunks and their rings in the legend. With no legs, a
    note: no person was served."""
    trees = np.asarray(trees, float).reshape(-1, 3)
    box = _view(bounds, [p for leg in legs for p in (leg.flown, np.asarray([leg.target]),
                                                      sample(leg.optimal, 0.5) if leg.optimal
                                                      else np.zeros((0, 2)))])
    fig, ax = box_figure(box)
    discs(ax, trees, inflation_m, fc="tab:green", ec="none", alpha=0.15)
    discs(ax, trees, fc="darkgreen", ec="none")
    if not legs:
        note(ax, "no person was served in this run")
    for k, leg in enumerate(legs):
        colour = COLOURS[k % len(COLOURS)]
        label = f"person {leg.person}: {leg.rescuer} flown {leg.flown_m:.2f} m"
        if len(leg.flown):
            ax.plot(leg.flown[:, 0], leg.flown[:, 1], color=colour, lw=1.8, label=label)
            ax.plot(*np.vstack([leg.flown[-1], leg.target]).T, color=colour, lw=1.8, ls=":")
        if leg.optimal is not None:
            line = sample(leg.optimal, 0.05)
            ratio = leg.flown_m / leg.optimal.length_m if leg.optimal.length_m else math.nan
            ax.plot(line[:, 0], line[:, 1], color="k", lw=1.0, ls="--",
                    label=f"optimal {leg.optimal.length_m:.2f} m (flown {ratio:.4f}x)")
        else:
            ax.plot([], [], " ", label="no optimal path")
        ax.plot(*leg.target, "*", ms=16, color="gold", mec="k", ls="none",
                label=f"person {leg.person}")
    handles, _ = ax.get_legend_handles_labels()
    handles += [Patch(fc="darkgreen", ec="none", label="trunk (true)"),
                Patch(fc="tab:green", ec="none", alpha=0.15,
                      label=f"its ring: grown by {inflation_m:.2f} m, the drone's\n"
                            "clearance (no path enters it; Fig. 2\nplans wider still, "
                            "with the planning slack)")]
    legend_outside(ax, handles)
    frame(ax, box)
    ax.set_title(f"Rescue path against the optimum (trunks inflated by {inflation_m:.2f} m)",
                 fontsize=10)
    return save(fig, out)


def rescue_legs(report: dict[str, Any], run: RunFiles) -> list[RescueLeg]:
    """The rescue of every served person of the report, from the run's tracks."""
    grow = inflation(run)
    legs = []
    for p in served(report, run):
        aims = [f["position"][:2] for f in run.mission.get("persons", [])
                if f.get("rescuer") == p["rescuer"]
                and f.get("dispatched_at_s") == p.get("dispatched_at_s")]
        target = (float(p["true_position"][0]), float(p["true_position"][1]))
        aim = (float(aims[0][0]), float(aims[0][1])) if aims else target
        legs.append(rescue_leg(run.tracks[p["rescuer"]], p["id"], p["rescuer"], target, aim,
                               p["dispatched_at_s"], p["delivered_at_s"], run.truth["trees"],
                               grow, run.bounds,
                               float(run.mission.get("rescue_arrive_m", 0.5))))
    return legs


def rescue_path_figure(report: dict[str, Any], run: RunFiles, out: Path) -> Path:
    """The rescue path figure of a loaded run: every served person of the report."""
    return draw_rescue_path(out, run.truth["trees"], inflation(run), run.bounds,
                            rescue_legs(report, run))
