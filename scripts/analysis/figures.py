"""Figures of one mission run, as PNG files.

Coordinates are metres in the world frame (x east, y north, origin at the base corner of the
area); times are sim seconds. The ``draw_*`` functions are pure functions of arrays and dicts
(a seed for anything random) that write one PNG each and return its path (``draw_rrt_tree``
also the number of tree edges drawn); ``write_figures`` loads a run directory's files
(``load_run``) and writes all four into it:

- ``fig1_map_paths.png``: the paper's Fig. 1, the final shared map with every drone's flown
  path, the true trunk outlines (detected or missed by the map), the persons, the cells.
- ``fig2_rrt_tree.png``: the paper's Fig. 2, an RRT* tree (``agents.planning``) on one slice
  of the final map, inflated as the agents inflate it, with the path it found.
- ``coverage_time.png``: the ground seen against sim time, per drone and by all together
  (``coverage_history.npz``, written by the world).
- ``rescue_path.png``: each rescue drone's flown track from dispatch to its arrival over the
  person, against the exact optimal path (``scripts.analysis.optimal``) on the true trunks.

A figure whose data the run lacks (no person served, no coverage history) is still written,
with a note saying so, so that every run directory holds the same four files.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.colors import ListedColormap
from matplotlib.lines import Line2D
from matplotlib.patches import Circle
from scipy.spatial import cKDTree

from agents.navigator import START_ESCAPE_M
from agents.planning import Plan, plan
from common.config import PlanningConfig
from common.grid import Cell, GridGeometry
from common.occupancy import BlockedGrid, blocked_from_map, nearest_free
from scripts.analysis.optimal import OptimalPath, sample, shortest_path

Point = tuple[float, float]
COLOURS = plt.rcParams["axes.prop_cycle"].by_key()["color"]
DPI = 120
RRT_ITERATIONS = 2000  # RRT* iterations of the Fig. 2 tree (a fixed count: reproducible)
NO_PERSON_REACH_M = 10.0  # with no person, Fig. 2 plans from the base this far along x and y
ARRIVE_SLACK_M = 0.05  # as scripts.analysis.evaluation: 4 Hz samples show the arrival a little out
FIGURES = ("fig1_map_paths.png", "fig2_rrt_tree.png", "coverage_time.png", "rescue_path.png")


# --- shared pieces -------------------------------------------------------------------------


def _save(fig: plt.Figure, out: Path) -> Path:
    out = Path(out)
    fig.savefig(out, dpi=DPI, bbox_inches="tight")  # "tight": legends outside the axes
    plt.close(fig)
    return out


def _box_figure(box: tuple[float, float, float, float]) -> tuple[plt.Figure, Axes]:
    """A figure whose axes fit the box (x_min, y_min, x_max, y_max) [m] at equal aspect."""
    aspect = (box[2] - box[0]) / max(box[3] - box[1], 1e-9)
    return plt.subplots(figsize=(min(max(7.5 * aspect, 3.0), 10.0), 7.5))


def _legend_outside(ax: Axes, handles: list | None = None) -> None:
    kwargs = {"handles": handles} if handles is not None else {}
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0.0,
              **kwargs)


def _draw_map(ax: Axes, states: np.ndarray, resolution_m: float) -> None:
    """The map's cells: unknown grey, free white, occupied black."""
    ny, nx = states.shape
    shade = np.choose(np.asarray(states, np.intp), [0.85, 1.0, 0.0])
    ax.imshow(shade, origin="lower", extent=(0, nx * resolution_m, 0, ny * resolution_m),
              cmap="gray", vmin=0, vmax=1, interpolation="nearest")


def _discs(ax: Axes, trees: np.ndarray, grow: float = 0.0, **style) -> None:
    """Trunk discs (rows x, y, r [m]) grown by ``grow`` [m], as one collection."""
    patches = [Circle((x, y), r + grow) for x, y, r in trees]
    ax.add_collection(PatchCollection(patches, **style))


def _note(ax: Axes, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=12,
            bbox={"boxstyle": "round", "fc": "white", "ec": "0.5"})


def _frame(ax: Axes, box: tuple[float, float, float, float]) -> None:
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


# --- Fig. 1: map and flown paths -----------------------------------------------------------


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
    fig, ax = plt.subplots(figsize=(8, 8))
    _draw_map(ax, states, resolution_m)
    seen = detected_trunks(states, resolution_m, trees)
    _discs(ax, trees[seen], fc="none", ec="tab:green", lw=0.6)
    _discs(ax, trees[~seen], fc="none", ec="tab:red", lw=0.8, ls="--")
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
    _legend_outside(ax, handles)
    _frame(ax, (0.0, 0.0, width, height))
    ax.set_title(title)
    return _save(fig, out)


# --- Fig. 2: an RRT* tree on a map slice ---------------------------------------------------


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
    obstacles, every edge of the RRT* tree and the path found. Returns the PNG's path and the
    number of tree edges drawn (0 when no path was found: the planner keeps no tree then)."""
    sp = plan_on_slice(states, resolution_m, start, goal, params, seed, iterations)
    x0, y0, x1, y1 = sp.grid.bounds
    fig, ax = _box_figure(sp.grid.bounds)
    _draw_map(ax, np.asarray(states), resolution_m)
    flags = np.frombuffer(sp.grid.flags, np.uint8).reshape(sp.grid.ny, sp.grid.nx)
    ax.imshow(np.ma.masked_equal(flags, 0), origin="lower", cmap=ListedColormap(["tab:red"]),
              alpha=0.35, extent=(0, sp.grid.nx * sp.grid.res, 0, sp.grid.ny * sp.grid.res),
              interpolation="nearest")
    edges = 0
    handles = [Line2D([], [], color="tab:red", alpha=0.5, lw=6,
                      label=f"inflated {params.inflation_m + params.slack_m:.2f} m")]
    if sp.plan is not None:
        segments = tree_edges(sp.plan)
        edges = len(segments)
        ax.add_collection(LineCollection(segments, colors="tab:blue", linewidths=0.4,
                                         alpha=0.7))
        handles.append(Line2D([], [], color="tab:blue", lw=0.8,
                              label=f"tree: {sp.plan.nodes} nodes, {edges} edges"))
        path = np.asarray(sp.plan.path)
        handles += ax.plot(path[:, 0], path[:, 1], color="tab:orange", lw=2.2,
                           label=f"path {sp.plan.length:.2f} m")
        title = (f"RRT* on a {x1 - x0:.1f} m x {y1 - y0:.1f} m map slice, "
                 f"{sp.plan.iterations} iterations (seed {seed})")
    else:
        _note(ax, "no path found on this slice")
        title = f"RRT* on a {x1 - x0:.1f} m x {y1 - y0:.1f} m map slice (seed {seed})"
    for point, marker, label in ((sp.start, "o", "start"), (sp.goal, "*", "goal")):
        if point is not None:
            handles += ax.plot(*point, marker, ms=11, color="tab:green", mec="k", ls="none",
                               label=label)
    _legend_outside(ax, handles)
    _frame(ax, sp.grid.bounds)
    ax.set_title(title, fontsize=10)
    return _save(fig, out), edges


# --- coverage against time -----------------------------------------------------------------


def draw_coverage_time(out: Path, t: np.ndarray, seen_all_m2: np.ndarray,
                       seen_m2: Mapping[str, np.ndarray], *, free_area_m2: float | None = None,
                       coverage_time_s: float | None = None,
                       lower_bound_s: float | None = None) -> Path:
    """The ground seen [m^2] against sim time ``t`` [s]: by all drones together and by each
    (``seen_m2``: drone id -> area per time); with ``free_area_m2`` a second axis shows the
    fraction of the free ground; the coverage time and its lower bound [s] as vertical lines."""
    t = np.asarray(t, float)
    fig, ax = plt.subplots(figsize=(8, 5))
    if not len(t):
        _note(ax, "no coverage history in this run")
    else:
        ax.plot(t, seen_all_m2, color="k", lw=2.0, label="all drones")
        for k, drone in enumerate(sorted(seen_m2)):
            ax.plot(t, seen_m2[drone], color=COLOURS[k % len(COLOURS)], lw=1.2, label=drone)
    if free_area_m2:
        ax.axhline(free_area_m2, color="0.4", ls=":", lw=1.0,
                   label=f"free ground {free_area_m2:.0f} m²")
        ax.secondary_yaxis("right", functions=(lambda a: 100 * a / free_area_m2,
                                               lambda f: f * free_area_m2 / 100)) \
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
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="lower right", fontsize=8)
    return _save(fig, out)


# --- rescue path against the optimum -------------------------------------------------------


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
               inflation_m: float, bounds: tuple[float, float, float, float],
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


def _view(bounds: tuple[float, float, float, float], parts: Sequence[np.ndarray],
          margin_m: float = 2.0, min_share: float = 0.4) -> tuple[float, float, float, float]:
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
                     bounds: tuple[float, float, float, float],
                     legs: Sequence[RescueLeg]) -> Path:
    """Each rescue's flown track (and its straight remainder to the person, dotted) against
    the exact optimal path, over the true trunks (rows x, y, r [m]) and their outlines grown by
    ``inflation_m`` [m]; lengths in the legend. With no legs, a note: no person was served."""
    trees = np.asarray(trees, float).reshape(-1, 3)
    box = _view(bounds, [p for leg in legs for p in (leg.flown, np.asarray([leg.target]),
                                                      sample(leg.optimal, 0.5) if leg.optimal
                                                      else np.zeros((0, 2)))])
    fig, ax = _box_figure(box)
    _discs(ax, trees, inflation_m, fc="tab:green", ec="none", alpha=0.15)
    _discs(ax, trees, fc="darkgreen", ec="none")
    if not legs:
        _note(ax, "no person was served in this run")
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
    if legs:
        _legend_outside(ax)
    _frame(ax, box)
    ax.set_title(f"Rescue path against the optimum (trunks inflated by {inflation_m:.2f} m)",
                 fontsize=10)
    return _save(fig, out)


# --- a run directory -----------------------------------------------------------------------


@dataclass(frozen=True)
class RunFiles:
    """What the figures need from a run directory (see the README's run directory table)."""

    states: np.ndarray  # (ny, nx) Cell values of the final shared map
    resolution_m: float
    truth: dict  # ground_truth.json
    mission: dict  # coordinator_results.json "mission" ({} for a goto run)
    tracks: dict[str, np.ndarray]  # per drone id rows t, x, y, z
    history: dict[str, np.ndarray]  # coverage_history.npz ({} if the run has none)
    free_area_m2: float | None  # free ground of the whole area (coverage.npz)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return (0.0, 0.0, float(self.truth["width_m"]), float(self.truth["height_m"]))


def _npz(path: Path) -> dict[str, np.ndarray]:
    if not path.exists():
        return {}
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def load_run(run_dir: Path) -> RunFiles:
    """Read the map, ground truth, mission record, trajectories and coverage of ``run_dir``."""
    run_dir = Path(run_dir)
    saved = _npz(run_dir / "map.npz")
    ny, nx = (int(v) for v in saved["shape"])
    coord_path = run_dir / "coordinator_results.json"
    coord = json.loads(coord_path.read_text()) if coord_path.exists() else {}
    cover = _npz(run_dir / "coverage.npz")
    free = (float(cover["free"].sum()) * float(cover["resolution"]) ** 2 if cover else None)
    return RunFiles(states=saved["states"].reshape(ny, nx), resolution_m=float(saved["resolution"]),
                    truth=json.loads((run_dir / "ground_truth.json").read_text()),
                    mission=coord.get("mission", {}),
                    tracks=_npz(run_dir / "trajectories.npz"),
                    history=_npz(run_dir / "coverage_history.npz"), free_area_m2=free)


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


def _served(report: dict, run: RunFiles) -> list[dict]:
    """The report's persons a rescue drone reached (a delivery time and a track)."""
    return [p for p in report.get("persons", [])
            if p.get("delivered_at_s") is not None and p.get("dispatched_at_s") is not None
            and len(run.tracks.get(p.get("rescuer"), ()))]


def _rrt_ends(report: dict, run: RunFiles) -> tuple[Point, Point]:
    """Fig. 2's start and goal: the first served person's rescue drone at dispatch and the
    person; else the first drone's start (the base) and a point ``NO_PERSON_REACH_M`` further
    along x and y (1 m inside the area)."""
    served = _served(report, run)
    if served:
        p = served[0]
        track = run.tracks[p["rescuer"]]
        row = track[int(np.argmin(np.abs(track[:, 0] - p["dispatched_at_s"])))]
        return (float(row[1]), float(row[2])), tuple(p["true_position"][:2])
    first = next((run.tracks[d] for d in sorted(run.tracks) if len(run.tracks[d])), None)
    base = (float(first[0, 1]), float(first[0, 2])) if first is not None else (1.0, 1.0)
    _, _, w, h = run.bounds
    return base, (min(base[0] + NO_PERSON_REACH_M, w - 1.0),
                  min(base[1] + NO_PERSON_REACH_M, h - 1.0))


def _inflation(run: RunFiles) -> float:
    """The run's inflation [m] (the mission record's; the default for a goto run)."""
    return float(run.mission.get("inflation_m", PlanningConfig().inflation_m))


def rescue_legs(report: dict, run: RunFiles) -> list[RescueLeg]:
    """The rescue of every served person of the report, from the run's tracks."""
    inflation = _inflation(run)
    legs = []
    for p in _served(report, run):
        aims = [f["position"][:2] for f in run.mission.get("persons", [])
                if f.get("rescuer") == p["rescuer"]
                and f.get("dispatched_at_s") == p.get("dispatched_at_s")]
        target = (float(p["true_position"][0]), float(p["true_position"][1]))
        aim = (float(aims[0][0]), float(aims[0][1])) if aims else target
        legs.append(rescue_leg(run.tracks[p["rescuer"]], p["id"], p["rescuer"], target, aim,
                               p["dispatched_at_s"], p["delivered_at_s"], run.truth["trees"],
                               inflation, run.bounds,
                               float(run.mission.get("rescue_arrive_m", 0.5))))
    return legs


def write_figures(run_dir: Path, report: dict, seed: int = 0) -> list[Path]:
    """Write the four figures (``FIGURES``) into ``run_dir`` from its files and the mission
    report (``report.json``); ``seed`` seeds the RRT* of Fig. 2. Fig. 2 plans with the
    default ``PlanningConfig`` but the run's inflation (the run directory keeps no other
    planning setting). Returns the figures' paths, in ``FIGURES`` order."""
    run_dir = Path(run_dir)
    run = load_run(run_dir)
    fig1, fig2, coverage, rescue = (run_dir / name for name in FIGURES)
    out = [map_paths_figure(run, fig1)]
    params = PlanningConfig(inflation_m=_inflation(run))
    start, goal = _rrt_ends(report, run)
    out.append(draw_rrt_tree(fig2, run.states, run.resolution_m, start, goal, params, seed)[0])
    h = run.history
    out.append(draw_coverage_time(coverage, h.get("t", np.zeros(0)), h.get("all", np.zeros(0)),
                                  {d: v for d, v in h.items() if d not in ("t", "all")},
                                  free_area_m2=run.free_area_m2,
                                  coverage_time_s=report.get("coverage_time_s"),
                                  lower_bound_s=report.get("lower_bound_s")))
    out.append(draw_rescue_path(rescue, run.truth["trees"], _inflation(run), run.bounds,
                                rescue_legs(report, run)))
    return out
