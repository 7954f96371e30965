"""RRT* (Karaman & Frazzoli, 2011) on a blocked-cell grid, as in the paper's Section III.D.

``plan(grid, start, goal, rng, params, clock)`` is a pure function of its arguments: the blocked
grid (``common.occupancy``), start and goal (x, y) [m; world], a numpy Generator, the planning
configuration and a clock (seconds, for the time budget). It returns a ``Plan`` or None. A
``budget`` (``agents.budget``) bounds each slice's iterations and CPU time on its own clock.

The tree and its spatial indexes are ``agents.tree.Tree``; the path found is straightened by
``agents.smoothing``. The loop works on Python floats (numpy scalars are several times slower in
scalar code) and asks for the nearest nodes of a slice's samples in one query.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Generator
from dataclasses import dataclass, field

import numpy as np

from agents.budget import CHECK_EVERY, Budget, unbounded
from agents.smoothing import refine, shortcut
from agents.tree import Point, Tree
from common.config import PlanningConfig
from common.geometry import path_length
from common.occupancy import BlockedGrid

GAMMA_SCALE = 2.0 * math.sqrt(1.5)  # gamma_RRT* > 2 (1 + 1/d)^(1/d) (area / pi)^(1/d), d = 2
K_SCALE = 2 * math.e  # the near set keeps at most K_SCALE log(n) nodes (k_RRT* > e (1 + 1/d))
REFINE_ROUNDS = 60  # partial shortcuts of the final path
SLICE_ITERATIONS = 256  # samples drawn between pauses (and clock checks)
DRAW_LIMIT = 10  # samples drawn per iteration at most (then the free space is too small)


@dataclass(frozen=True)
class Plan:
    """A collision-free path from start to goal [m; world], its length, and how it was found."""

    path: list[Point]
    length: float
    iterations: int
    nodes: int
    first_solution_iteration: int
    tree: Tree = field(repr=False, compare=False)


def _second(pair: tuple[int, float]) -> float:
    return pair[1]


def _semi_axes(start: Point, goal: Point, best: float) -> tuple[float, float]:
    """Semi-axes [m] of the ellipse of points through which a path shorter than ``best``
    could pass (foci at start and goal)."""
    c_min = math.dist(start, goal)
    return best / 2, math.sqrt(max(best * best - c_min * c_min, 0.0)) / 2


def _ellipse_area(start: Point, goal: Point, best: float) -> float:
    """Area [m^2] of that ellipse."""
    a, b = _semi_axes(start, goal, best)
    return math.pi * a * b


def _informed(u: np.ndarray, v: np.ndarray, start: Point, goal: Point,
              best: float) -> tuple[np.ndarray, np.ndarray]:
    """Uniform samples of the ellipse of points through which a path shorter than ``best``
    could pass (Gammell et al., Informed RRT*), from two arrays of uniform numbers."""
    a, b = _semi_axes(start, goal, best)
    r, theta = np.sqrt(u), 2 * math.pi * v
    ex, ey = a * r * np.cos(theta), b * r * np.sin(theta)
    angle = math.atan2(goal[1] - start[1], goal[0] - start[0])
    c, s = math.cos(angle), math.sin(angle)
    return ((start[0] + goal[0]) / 2 + c * ex - s * ey, (start[1] + goal[1]) / 2 + s * ex + c * ey)


def plan(grid: BlockedGrid, start: Point, goal: Point, rng: np.random.Generator,
         params: PlanningConfig, clock: Callable[[], float],
         budget: Budget | None = None) -> Plan | None:
    """RRT* from ``start`` to ``goal`` inside ``grid``'s window; None if no path was found
    within the iteration and time budget (or if start or goal is blocked)."""
    steps = plan_in_slices(grid, start, goal, rng, params, clock, budget)
    while True:
        try:
            next(steps)
        except StopIteration as done:
            return done.value


def plan_in_slices(grid: BlockedGrid, start: Point, goal: Point, rng: np.random.Generator,
                   params: PlanningConfig, clock: Callable[[], float],
                   budget: Budget | None = None) -> Generator[None, None, Plan | None]:
    """``plan`` as a generator that pauses every ``SLICE_ITERATIONS`` samples drawn, so that
    a control loop can plan between its frames; its return value is the plan. Every
    ``CHECK_EVERY`` samples count on ``budget`` (``agents.budget.Overrun`` past its bounds)."""
    if grid.blocked(*start) or grid.blocked(*goal):
        return None
    budget = budget or unbounded()
    t0 = clock()
    deadline = t0 + params.time_budget_s
    x0, y0, x1, y1 = grid.bounds
    width, height = x1 - x0, y1 - y0
    gamma = GAMMA_SCALE * math.sqrt(width * height / math.pi)
    step = params.step_m
    goal_bias, check_every = params.goal_bias, params.goal_check_every
    tree = Tree(cell_m=step)
    tree.add(start[0], start[1], -1, 0.0)
    xs, ys, costs = tree.xs, tree.ys, tree.cost
    blocked, segment_free = grid.blocked, grid.segment_free
    gx, gy = goal
    links = GoalLinks(goal, step, grid)
    links.add(0, *start)
    best_cost, best_parent, first_iteration = math.inf, -1, -1
    improve_until = math.inf
    sx0, sy0 = start

    def draw() -> tuple[list[float], list[float], list[bool], int, list[float], list[int]]:
        """The next ``SLICE_ITERATIONS`` samples: uniform, or the goal (``goal_bias``), or
        once a path is known uniform in the ellipse where a shorter one could run; whether
        each is the goal; and their nearest nodes now (``Tree.nearest_many``)."""
        u, v, w = rng.random((SLICE_ITERATIONS, 3)).T
        if best_cost < math.inf:
            px, py = _informed(u, v, start, goal, best_cost)
        else:
            px, py = x0 + u * width, y0 + v * height
        to_goal = w < goal_bias
        px, py = np.where(to_goal, gx, px).tolist(), np.where(to_goal, gy, py).tolist()
        return px, py, to_goal.tolist(), *tree.nearest_many(px, py)

    px, py, to_goal, n0, near_d, near_i = draw()
    drawn_with = best_cost  # the ellipse the informed samples of this batch come from
    k = 0
    it = 0  # iterations: samples from free space (and the current ellipse)
    draws_left = DRAW_LIMIT * params.max_iterations
    next_check = 1  # the first goal check: at the first node added
    while it < params.max_iterations:
        if k == SLICE_ITERATIONS:
            yield
            now = clock()
            draws_left -= SLICE_ITERATIONS
            if now > deadline or now > improve_until or draws_left <= 0:
                break
            px, py, to_goal, n0, near_d, near_i = draw()
            drawn_with, k = best_cost, 0
            if best_cost < math.inf:  # the samples fill the informed ellipse: its area counts
                gamma = GAMMA_SCALE * math.sqrt(min(width * height, _ellipse_area(
                    start, goal, best_cost)) / math.pi)
        j, k = k, k + 1
        if k % CHECK_EVERY == 0:
            budget.tick("RRT*", CHECK_EVERY)
        sx, sy = px[j], py[j]
        if not to_goal[j] and (blocked(sx, sy) or (best_cost < drawn_with and math.hypot(
                sx - sx0, sy - sy0) + math.hypot(sx - gx, sy - gy) > best_cost)):
            continue  # rejected: not an iteration
        it += 1
        n = tree.nearest_after(sx, sy, n0, near_i[j], near_d[j])
        nx_, ny_ = xs[n], ys[n]
        d = math.hypot(sx - nx_, sy - ny_)
        if d < 1e-9:
            continue
        if d > step:
            sx, sy = nx_ + (sx - nx_) * step / d, ny_ + (sy - ny_) * step / d
            d = math.hypot(sx - nx_, sy - ny_)
        if blocked(sx, sy) or not segment_free(nx_, ny_, sx, sy):
            continue
        size = len(xs)
        radius = min(step, gamma * math.sqrt(math.log(size + 1) / (size + 1)))
        near = tree.near_with_distances(sx, sy, radius)
        if len(near) > (k_max := math.ceil(K_SCALE * math.log(size + 1))):
            near = heapq.nsmallest(k_max, near, key=_second)  # bounded work per iteration
        # the cheapest parent among the near set that sees the new point (nearest as fallback)
        parent, cost = n, costs[n] + d
        options = [(c, m) for m, dm in near if (c := costs[m] + dm) < cost]
        if options:
            options.sort()
            for c, m in options:
                if segment_free(xs[m], ys[m], sx, sy):
                    parent, cost = m, c
                    break
        new = tree.add(sx, sy, parent, cost)
        links.add(new, sx, sy)
        for m, dm in near:  # rewire: neighbours that become cheaper through the new node
            if m == parent:
                continue
            c = cost + dm
            if c < costs[m] - 1e-9 and (m == n or segment_free(sx, sy, xs[m], ys[m])):
                tree.reparent(m, new, c)
        if it >= next_check:  # (the goal's connection changes only when a node is added)
            next_check = it + check_every
            c, m = links.best(costs)
            if m >= 0 and c < best_cost:
                best_cost, best_parent = c, m
                if first_iteration < 0:
                    first_iteration = it
                    improve_until = clock() + params.improve_s
                    if params.improve_s <= 0:
                        break
    if best_parent < 0:
        c, m = links.best(costs)
        if m < 0:
            return None
        best_parent, first_iteration = m, it
    path = [*tree.path_to(best_parent), (gx, gy)]
    if params.shortcut:
        path = refine(grid, shortcut(grid, path, budget), rng, REFINE_ROUNDS, budget)
    return Plan(path, path_length(path), it, len(tree.xs), first_iteration, tree)


@dataclass
class GoalLinks:
    """The tree's nodes within three steps of the goal, each checked once for a free segment
    to it (that never changes), so that trying to connect the goal costs little however
    often it is tried and however large the tree grows."""

    goal: Point
    step: float
    grid: BlockedGrid
    unchecked: list[tuple[float, int, float, float]] = field(default_factory=list)
    seeing: list[tuple[float, int]] = field(default_factory=list)  # (distance, node)

    def add(self, node: int, x: float, y: float) -> None:
        d = math.hypot(x - self.goal[0], y - self.goal[1])
        if d <= 3 * self.step:
            self.unchecked.append((d, node, x, y))

    def best(self, cost: list[float]) -> tuple[float, int]:
        """The cheapest (cost via node, node) that sees the goal, among the nodes within one
        step of it if any of them does, else within three; (inf, -1) if none does."""
        gx, gy = self.goal
        free = self.grid.segment_free
        self.seeing += [(d, m) for d, m, x, y in self.unchecked if free(x, y, gx, gy)]
        self.unchecked.clear()
        close = [(d, m) for d, m in self.seeing if d <= self.step] or self.seeing
        return min(((cost[m] + d, m) for d, m in close), default=(math.inf, -1))
