"""The paper's Fig. 2 (``fig2_rrt_tree.png``): an RRT* tree (``agents.planning``) on one slice
of the final map, inflated as the agents inflate it, with the path it found. The slice is set up
as an agent sets up its own (``agents.navigator``), through the agents' public functions."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.colors import ListedColormap
from matplotlib.lines import Line2D

from agents.navigator import START_ESCAPE_M
from agents.planning import Plan, plan
from common.config import PlanningConfig
from common.grid import GridGeometry
from common.occupancy import BlockedGrid, blocked_from_map, nearest_free
from scripts.analysis.figures.plotting import (
    Point,
    box_figure,
    draw_map,
    frame,
    legend_outside,
    note,
    save,
)
from scripts.analysis.figures.run import RunFiles, inflation, served

RRT_ITERATIONS = 2000  # RRT* iterations of the Fig. 2 tree (a fixed count: reproducible)
NO_PERSON_REACH_M = 10.0  # with no person, Fig. 2 plans from the base this far along x and y


@dataclass(frozen=True)
class SlicePlan:
    """RRT* on one slice of the inflated map: ``grid`` (usable only inside its ``bounds``,
    the slice), the start and goal [m; world] as moved to free ground, and the plan (None if
    the planner found no path or an end has no free ground near it)."""

    grid: BlockedGrid
    start: Point | None
    goal: Point | None
    plan: Plan | None


def plan_on_slice(states: np.ndarray, resolution_m: float, start: Point, goal: Point,
                  params: PlanningConfig, seed: int,
                  iterations: int = RRT_ITERATIONS) -> SlicePlan:
    """Plan as an agent would (``agents.navigator``): the map inflated by ``inflation_m +
    slack_m`` (the planning grid of ``agents.node``), the slice the start-goal box grown by
    ``slice_padding_m``, start and goal moved to free ground nearby. Reproducible: the
    generator comes from ``seed`` and the planner runs exactly ``iterations`` iterations
    (a frozen clock, improving after the first solution) instead of a wall-clock budget."""
    states = np.asarray(states)
    ny, nx = states.shape
    geometry = GridGeometry(nx * resolution_m, ny * resolution_m, resolution_m)
    grid = blocked_from_map(geometry, states, params.inflation_m + params.slack_m)
    pad = params.slice_padding_m
    box = (min(start[0], goal[0]) - pad, min(start[1], goal[1]) - pad,
           max(start[0], goal[0]) + pad, max(start[1], goal[1]) + pad)
    window = grid.window(*box)
    s = nearest_free(window, float(start[0]), float(start[1]), START_ESCAPE_M)
    g = nearest_free(window, float(goal[0]), float(goal[1]), params.goal_shift_m)
    if s is None or g is None:
        return SlicePlan(window, s, g, None)
    fixed = dataclasses.replace(params, max_iterations=iterations,
                                improve_s=max(params.improve_s, 1.0))
    result = plan(window, s, g, np.random.default_rng(seed), fixed, lambda: 0.0)
    return SlicePlan(window, s, g, result)


def tree_edges(result: Plan) -> np.ndarray:
    """The tree's edges as segments (n, 2, 2): parent (x, y) to child (x, y) [m; world]."""
    tree = result.tree
    xs, ys = np.asarray(tree.xs), np.asarray(tree.ys)
    child = np.flatnonzero(np.asarray(tree.parent) >= 0)
    parent = np.asarray(tree.parent)[child]
    return np.stack([np.column_stack([xs[parent], ys[parent]]),
                     np.column_stack([xs[child], ys[child]])], axis=1)


def draw_rrt_tree(out: Path, states: np.ndarray, resolution_m: float, start: Point,
                  goal: Point, params: PlanningConfig, seed: int,
                  iterations: int = RRT_ITERATIONS) -> tuple[Path, int]:
    """The paper's Fig. 2: the map slice of ``plan_on_slice`` with its cells, the inflated
    obstacles (the legend says why wider than the rescue figure's: the planning slack), every
    edge of the RRT* tree and the path found. Returns the PNG's path and the
    number of tree edges drawn (0 when no path was found: the planner keeps no tree then)."""
    sp = plan_on_slice(states, resolution_m, start, goal, params, seed, iterations)
    x0, y0, x1, y1 = sp.grid.bounds
    fig, ax = box_figure(sp.grid.bounds)
    draw_map(ax, np.asarray(states), resolution_m)
    flags = np.frombuffer(sp.grid.flags, np.uint8).reshape(sp.grid.ny, sp.grid.nx)
    ax.imshow(np.ma.masked_equal(flags, 0), origin="lower", cmap=ListedColormap(["tab:red"]),
              alpha=0.35, extent=(0, sp.grid.nx * sp.grid.res, 0, sp.grid.ny * sp.grid.res),
              interpolation="nearest")
    edges = 0
    handles = [Line2D([], [], color="tab:red", alpha=0.5, lw=6,
                      label=f"inflated {params.inflation_m + params.slack_m:.2f} m: the "
                            f"drone's {params.inflation_m:.2f} m\nclearance + "
                            f"{params.slack_m:.2f} m planning slack (agents\nplan wider "
                            "than they check; the rescue\nfigure's optimum keeps the "
                            "clearance alone)")]
    if sp.plan is not None:
        segments = tree_edges(sp.plan)
        edges = len(segments)
        ax.add_collection(LineCollection(list(segments), colors="tab:blue", linewidths=0.4,
                                         alpha=0.7))
        handles.append(Line2D([], [], color="tab:blue", lw=0.8,
                              label=f"tree: {sp.plan.nodes} nodes, {edges} edges"))
        path = np.asarray(sp.plan.path)
        handles += ax.plot(path[:, 0], path[:, 1], color="tab:orange", lw=2.2,
                           label=f"path {sp.plan.length:.2f} m")
        title = (f"RRT* on a {x1 - x0:.1f} m x {y1 - y0:.1f} m map slice, "
                 f"{sp.plan.iterations} iterations (seed {seed})")
    else:
        note(ax, "no path found on this slice")
        title = f"RRT* on a {x1 - x0:.1f} m x {y1 - y0:.1f} m map slice (seed {seed})"
    for point, marker, label in ((sp.start, "o", "start"), (sp.goal, "*", "goal")):
        if point is not None:
            handles += ax.plot(*point, marker, ms=11, color="tab:green", mec="k", ls="none",
                               label=label)
    legend_outside(ax, handles)
    frame(ax, sp.grid.bounds)
    ax.set_title(title, fontsize=10)
    return save(fig, out), edges


def rrt_ends(report: dict[str, Any], run: RunFiles) -> tuple[Point, Point]:
    """Fig. 2's start and goal: the first served person's rescue drone at dispatch and the
    person; else the first drone's start (the base) and a point ``NO_PERSON_REACH_M`` further
    along x and y (1 m inside the area)."""
    reached = served(report, run)
    if reached:
        p = reached[0]
        track = run.tracks[p["rescuer"]]
        row = track[int(np.argmin(np.abs(track[:, 0] - p["dispatched_at_s"])))]
        return (float(row[1]), float(row[2])), tuple(p["true_position"][:2])
    first = next((run.tracks[d] for d in sorted(run.tracks) if len(run.tracks[d])), None)
    base = (float(first[0, 1]), float(first[0, 2])) if first is not None else (1.0, 1.0)
    _, _, w, h = run.bounds
    return base, (min(base[0] + NO_PERSON_REACH_M, w - 1.0),
                  min(base[1] + NO_PERSON_REACH_M, h - 1.0))


def rrt_tree_figure(report: dict[str, Any], run: RunFiles, out: Path, seed: int = 0) -> Path:
    """Fig. 2 of a loaded run: the default ``PlanningConfig`` with the run's inflation (the run
    directory keeps no other planning setting), from ``rrt_ends``."""
    params = PlanningConfig(inflation_m=inflation(run))
    start, goal = rrt_ends(report, run)
    return draw_rrt_tree(out, run.states, run.resolution_m, start, goal, params, seed)[0]
