"""Planning a navigator's legs: from a start point through goals in order, each leg the straight
line when the map shows it free, else the shortest grid path (``agents.shortest``, for any-angle
flights) or RRT* in slices (``agents.planning.plan_in_slices``, retried on bigger slices); a
goal no leg reaches is given up with a reason. With a pass radius, the bends at goals that a
straight line passes near enough are then taken out (``agents.passing``).

``plan_legs`` is a generator that pauses between RRT* slices, so that a control loop can plan
between its frames; what it planned and the CPU time it took go into a ``LegBook``. Its loops
count on the job's ``agents.budget.Budget``, which the control loop begins anew at every step
(``agents.budget.Overrun`` past a bound).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from agents.budget import Budget, unbounded
from agents.passing import straighten_through
from agents.planning import Plan, plan_in_slices
from agents.shortest import shortest_path
from agents.tree import Point, Tree
from common.config import PlanningConfig
from common.geometry import path_length
from common.occupancy import BlockedGrid, nearest_free, shadow_test
from common.shadow import Shadow

log = logging.getLogger(__name__)
PLAN_AHEAD_M = 12.0  # a planning job stops adding legs once the path is this long
STRAIGHT_TRIES = 12  # points per ring tried around a goal for a straight leg to it
STRAIGHTEN_RADIUS_FACTOR = 1.5  # a straightened path passes a goal this many pass radii near


@dataclass(frozen=True)
class Mark:
    """Goal ``goal`` is passed when the drone passes vertex ``row`` of the path; ``reason`` is
    why it was given up instead (empty when it is reached)."""

    goal: int
    row: int
    reason: str = ""


@dataclass
class Legs:
    """What a planning job produced: a polyline from its start and the marks on it (rows are
    vertices of the polyline), and the next goal still to plan."""

    path: list[Point]
    marks: list[Mark]
    next_goal: int


class LegBook(Protocol):
    """Where a planning job records what it did (``agents.navigator.Navigator`` is one)."""

    plans: list[Plan]  # every leg planned, straight ones too
    planning_ms: list[float]  # thread CPU time [ms] of each leg searched for
    attempts: int  # failed attempts at the last leg that failed
    reason: str  # why the last goal given up was


def plan_legs(grid: BlockedGrid, check: BlockedGrid | None, start: Point, goals: Sequence[Point],
              first: int, params: PlanningConfig, rng: np.random.Generator,
              clock: Callable[[], float], pass_radius: float, any_angle: bool,
              book: LegBook, budget: Budget | None = None) -> Generator[None, None, Legs]:
    """Plan legs on ``grid`` from ``start`` through ``goals[first:]`` until ``PLAN_AHEAD_M`` of
    path or the last goal; a goal with no path after ``params.max_attempts`` attempts is given
    up. Any-angle legs are searched on ``check`` (the map paths are checked against) when both
    of their ends are free there: the shortest path hugs the obstacles. ``clock`` [s] bounds
    each RRT* search's time (in sim time: the search's result must not depend on the load);
    ``budget`` bounds each step's iterations and CPU time, and the job's."""
    budget = budget or unbounded()
    path, marks, cur, length = [start], [], start, 0.0
    k = first
    while k < len(goals) and length < PLAN_AHEAD_M:
        budget.tick("legs")
        leg, why = yield from _plan_leg(grid, check, cur, goals[k], k, params, rng, clock,
                                        pass_radius, any_angle, book, budget)
        if leg is None:
            marks.append(Mark(k, len(path) - 1, why))
            book.reason = why
            log.warning("giving up goal %d %s: %s", k, goals[k], why)
        else:
            length += path_length(leg)
            path += leg[1:]
            marks.append(Mark(k, len(path) - 1))
            cur = leg[-1]
        k += 1
    if pass_radius > 0:
        path, marks = straighten(grid, path, marks, goals, pass_radius, budget)
    return Legs(path, marks, k)


def _plan_leg(grid: BlockedGrid, check: BlockedGrid | None, cur: Point, target: Point, k: int,
              params: PlanningConfig, rng: np.random.Generator, clock: Callable[[], float],
              pass_radius: float, any_angle: bool, book: LegBook, budget: Budget
              ) -> Generator[None, None, tuple[list[Point] | None, str]]:
    """One leg from ``cur`` to goal ``k`` at ``target`` (moved to free ground where there is
    such ground near: out of the shadows of what is mapped (``common.shadow``) and
    ``hidden_m`` clear of it, else as much of that as there is; or to a point within
    ``pass_radius`` that ``cur`` sees, out of the shadows if there is one): the path, or None
    and why. (A straight leg to a point in a shadow beats a search: RRT* gave up goals along
    a gap between trunks at the area's edge that a straight line crossed, crowded seed 2.)"""
    p = params
    shadow = Shadow(p.shadow_m, p.inflation_m + p.slack_m) if p.shadow_m > 0 else None
    goal = nearest_free(grid, *target, p.goal_shift_m, p.hidden_m, shadow) \
        or nearest_free(grid, *target, p.goal_shift_m, 0.0, shadow) \
        or nearest_free(grid, *target, p.goal_shift_m, p.hidden_m) \
        or nearest_free(grid, *target, p.goal_shift_m)
    if goal is not None and not grid.segment_free(*cur, *goal):
        goal = straight_goal(grid, cur, target, pass_radius, budget, p.hidden_m, shadow) \
            or straight_goal(grid, cur, target, pass_radius, budget, p.hidden_m) or goal
    if goal is None:
        return None, f"the goal is inside obstacles with no free ground within {p.goal_shift_m} m"
    if grid.segment_free(*cur, *goal):
        book.plans.append(Plan([cur, goal], math.dist(cur, goal), 0, 1, 0, Tree()))
        return [cur, goal], ""
    if any_angle:
        t0 = time.thread_time()
        on = check if check is not None and not check.blocked(*cur) \
            and not check.blocked(*goal) else grid
        leg = shortest_path(on, cur, goal, budget)
        book.planning_ms.append(1e3 * (time.thread_time() - t0))
        if leg is None:
            return None, "no path on the map: enclosed by obstacles"
        length = path_length(leg)
        book.plans.append(Plan(leg, length, 0, len(leg), 0, Tree()))
        log.info("shortest leg to goal %d: %.2f m: %s", k, length,
                 [(round(x, 2), round(y, 2)) for x, y in leg])
        return leg, ""
    pad = p.slice_padding_m
    for attempt in range(1, p.max_attempts + 1):
        box = (min(cur[0], goal[0]) - pad, min(cur[1], goal[1]) - pad,
               max(cur[0], goal[0]) + pad, max(cur[1], goal[1]) + pad)
        result = yield from timed(plan_in_slices(grid.window(*box), cur, goal, rng, p, clock,
                                                 budget), book.planning_ms)
        if result is not None:
            book.plans.append(result)
            log.info("leg to goal %d: %.1f m, %d iterations: %s", k, result.length,
                     result.iterations, [(round(x, 2), round(y, 2)) for x, y in result.path])
            return result.path, ""
        book.attempts = attempt
        log.info("planning to goal %d failed (attempt %d)", k, attempt)
        pad = pad * 2 + p.slice_padding_m  # a bigger slice
    return None, f"no path found within the planning budget ({p.max_attempts} attempts)"


def straighten(grid: BlockedGrid, path: list[Point], marks: list[Mark], goals: Sequence[Point],
               pass_radius: float, budget: Budget | None = None
               ) -> tuple[list[Point], list[Mark]]:
    """``path`` without the bends at goals that a straight line passes near enough: within
    ``STRAIGHTEN_RADIUS_FACTOR`` x ``pass_radius`` [m] of the goal itself (a goal moved off
    blocked ground, or given up, keeps its vertex); the marks moved to the vertices kept."""
    r = STRAIGHTEN_RADIUS_FACTOR * pass_radius
    near = {}
    for m in marks:
        goal, row = goals[m.goal], path[m.row]
        near[m.row] = (goal, r) if not m.reason and math.dist(goal, row) <= r else (row, 0.0)
    straight, rows = straighten_through(grid, path, near, budget)
    return straight, [replace(m, row=rows[m.row]) for m in marks]


def straight_goal(grid: BlockedGrid, cur: Point, goal: Point, pass_radius: float,
                  budget: Budget | None = None, beyond_m: float = 0.0,
                  shadow: Shadow | None = None) -> Point | None:
    """A free point within ``pass_radius`` [m] of ``goal``, at least ``beyond_m`` [m] from
    blocked cells and out of ``shadow``, that ``cur`` sees in a straight line (the first such
    of ``STRAIGHT_TRIES`` on each of two rings around it), or None. Each point tried counts on
    ``budget``."""
    budget = budget or unbounded()
    clear = shadow_test(grid, *goal, pass_radius, shadow)
    for r in (0.5 * pass_radius, pass_radius):
        if r <= 0:
            continue
        angles = np.arange(STRAIGHT_TRIES) * (2 * math.pi / STRAIGHT_TRIES)
        for a in angles:
            budget.tick("straight goal")
            x, y = goal[0] + r * math.cos(a), goal[1] + r * math.sin(a)
            if not grid.blocked(x, y) and grid.room(x, y) >= beyond_m - 1e-9 \
                    and clear(x, y) and grid.segment_free(*cur, x, y):
                return x, y
    return None


def timed(job: Generator[None, None, Plan | None],
          planning_ms: list[float]) -> Generator[None, None, Plan | None]:
    """Run ``job``, appending the thread CPU time [ms] of all its slices to ``planning_ms``."""
    spent = 0.0
    while True:
        t0 = time.thread_time()
        try:
            next(job)
        except StopIteration as done:
            planning_ms.append(1e3 * (spent + time.thread_time() - t0))
            return done.value
        spent += time.thread_time() - t0
        yield
