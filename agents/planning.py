"""RRT* (Karaman & Frazzoli, 2011) on a blocked-cell grid, as in the paper's Section III.D.

``plan(grid, start, goal, rng, params, clock)`` is a pure function of its arguments: the blocked
grid (``agents.occupancy``), start and goal (x, y) [m; world], a numpy Generator, the planning
configuration and a clock (seconds, for the time budget). It returns a ``Plan`` or None.

The tree lives in flat lists (position, cost, parent, children) and numpy arrays, with a
KD-tree as spatial index (see ``Tree``); networkx only exports it for figures (``to_graph``).
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Callable, Generator
from dataclasses import dataclass, field

import networkx as nx
import numpy as np
from scipy.spatial import cKDTree

from agents.occupancy import BlockedGrid
from common.config import PlanningConfig

Point = tuple[float, float]
GAMMA_SCALE = 2.0 * math.sqrt(1.5)  # gamma_RRT* > 2 (1 + 1/d)^(1/d) (area / pi)^(1/d), d = 2
REFINE_ROUNDS = 60  # partial shortcuts of the final path
SLICE_ITERATIONS = 256  # iterations between pauses (and clock checks)
KD_START = 4096  # below this many nodes a vectorised scan of all of them is faster
KD_REBUILD = 1024  # nodes added between rebuilds of the KD-tree


@dataclass
class Tree:
    """An RRT* tree: node i at (xs[i], ys[i]) with cost-to-come cost[i] [m] from the root.

    Spatial index: from ``KD_START`` nodes on, a KD-tree over the nodes as they were at its last
    rebuild (every ``KD_REBUILD`` nodes) plus a vectorised scan of the nodes added since; below
    that, the scan alone (measured faster there)."""

    xs: list[float] = field(default_factory=list)
    ys: list[float] = field(default_factory=list)
    cost: list[float] = field(default_factory=list)
    parent: list[int] = field(default_factory=list)
    children: list[list[int]] = field(default_factory=list)
    _ax: np.ndarray = field(default_factory=lambda: np.empty(1024))
    _ay: np.ndarray = field(default_factory=lambda: np.empty(1024))
    _kd: cKDTree | None = None
    _kd_n: int = 0

    def add(self, x: float, y: float, parent: int, cost: float) -> int:
        i = len(self.xs)
        if i == len(self._ax):
            self._ax = np.concatenate([self._ax, np.empty(i)])
            self._ay = np.concatenate([self._ay, np.empty(i)])
        self._ax[i], self._ay[i] = x, y
        self.xs.append(x)
        self.ys.append(y)
        self.cost.append(cost)
        self.parent.append(parent)
        self.children.append([])
        if parent >= 0:
            self.children[parent].append(i)
        if i + 1 >= KD_START and i + 1 - self._kd_n >= KD_REBUILD:
            self._kd = cKDTree(np.column_stack([self._ax[:i + 1], self._ay[:i + 1]]))
            self._kd_n = i + 1
        return i

    def _tail(self, x: float, y: float) -> np.ndarray:
        n, k = len(self.xs), self._kd_n
        return (self._ax[k:n] - x) ** 2 + (self._ay[k:n] - y) ** 2

    def nearest(self, x: float, y: float) -> int:
        """The node closest to (x, y)."""
        best, best_d2 = -1, math.inf
        if self._kd is not None:
            d, i = self._kd.query((x, y))
            best, best_d2 = int(i), d * d
        if len(self.xs) > self._kd_n:
            d2 = self._tail(x, y)
            j = int(np.argmin(d2))
            if d2[j] < best_d2:
                best = self._kd_n + j
        return best

    def near(self, x: float, y: float, radius: float) -> list[int]:
        """Nodes within ``radius`` of (x, y)."""
        out = self._kd.query_ball_point((x, y), radius) if self._kd is not None else []
        if len(self.xs) > self._kd_n:
            out += (np.flatnonzero(self._tail(x, y) <= radius * radius) + self._kd_n).tolist()
        return out

    def reparent(self, n: int, new_parent: int, new_cost: float) -> None:
        old = self.parent[n]
        self.children[old].remove(n)
        self.children[new_parent].append(n)
        self.parent[n] = new_parent
        delta = new_cost - self.cost[n]
        stack = [n]
        while stack:  # the cheaper route carries over to every descendant
            m = stack.pop()
            self.cost[m] += delta
            stack.extend(self.children[m])

    def path_to(self, n: int) -> list[Point]:
        out = []
        while n >= 0:
            out.append((self.xs[n], self.ys[n]))
            n = self.parent[n]
        return out[::-1]

    def to_graph(self) -> nx.DiGraph:
        """The tree as a networkx graph (parent -> child, with ``pos`` and ``cost``)."""
        graph = nx.DiGraph()
        for i, (x, y, c) in enumerate(zip(self.xs, self.ys, self.cost)):
            graph.add_node(i, pos=(x, y), cost=c)
        graph.add_edges_from((p, i) for i, p in enumerate(self.parent) if p >= 0)
        return graph


@dataclass(frozen=True)
class Plan:
    """A collision-free path from start to goal [m; world], its length, and how it was found."""

    path: list[Point]
    length: float
    iterations: int
    nodes: int
    first_solution_iteration: int
    tree: Tree = field(repr=False, compare=False)


def path_length(path: list[Point]) -> float:
    return sum(math.dist(a, b) for a, b in itertools.pairwise(path))


def shortcut(grid: BlockedGrid, path: list[Point]) -> list[Point]:
    """Greedy line-of-sight straightening: from each kept point, jump to the furthest later
    point that it sees directly."""
    if len(path) <= 2:
        return list(path)
    out = [path[0]]
    i = 0
    while i < len(path) - 1:
        j = len(path) - 1
        while j > i + 1 and not grid.segment_free(*path[i], *path[j]):
            j -= 1
        out.append(path[j])
        i = j
    return out


def _point_at(path: list[Point], cumulative: list[float], t: float) -> tuple[int, Point]:
    """The segment index and the point at arc length ``t`` along ``path``."""
    i = max(0, min(bisect.bisect_right(cumulative, t) - 1, len(path) - 2))
    seg = cumulative[i + 1] - cumulative[i]
    f = 0.0 if seg == 0 else (t - cumulative[i]) / seg
    (ax, ay), (bx, by) = path[i], path[i + 1]
    return i, (ax + f * (bx - ax), ay + f * (by - ay))


def refine(grid: BlockedGrid, path: list[Point], rng: np.random.Generator,
           rounds: int) -> list[Point]:
    """Partial shortcutting (Geraerts & Overmars): join two random points of the path by a
    straight segment when it is free, ``rounds`` times; the path only gets shorter."""
    path = list(path)
    for u, v in rng.random((rounds, 2)):
        if len(path) < 3:
            break
        cumulative = list(itertools.accumulate(
            (math.dist(a, b) for a, b in itertools.pairwise(path)), initial=0.0))
        t1, t2 = sorted((u * cumulative[-1], v * cumulative[-1]))
        i, p1 = _point_at(path, cumulative, t1)
        j, p2 = _point_at(path, cumulative, t2)
        if j > i and grid.segment_free(*p1, *p2):
            path = [*path[:i + 1], p1, p2, *path[j + 1:]]
    return shortcut(grid, path)


def _informed(u: float, v: float, start: Point, goal: Point, best: float) -> Point:
    """A uniform sample of the ellipse of points through which a path shorter than ``best``
    could pass (Gammell et al., Informed RRT*), from two uniform numbers."""
    c_min = math.dist(start, goal)
    a = best / 2
    b = math.sqrt(max(best * best - c_min * c_min, 0.0)) / 2
    r, theta = math.sqrt(u), 2 * math.pi * v
    ex, ey = a * r * math.cos(theta), b * r * math.sin(theta)
    angle = math.atan2(goal[1] - start[1], goal[0] - start[0])
    c, s = math.cos(angle), math.sin(angle)
    return ((start[0] + goal[0]) / 2 + c * ex - s * ey, (start[1] + goal[1]) / 2 + s * ex + c * ey)


def plan(grid: BlockedGrid, start: Point, goal: Point, rng: np.random.Generator,
         params: PlanningConfig, clock: Callable[[], float]) -> Plan | None:
    """RRT* from ``start`` to ``goal`` inside ``grid``'s window; None if no path was found
    within the iteration and time budget (or if start or goal is blocked)."""
    steps = plan_in_slices(grid, start, goal, rng, params, clock)
    while True:
        try:
            next(steps)
        except StopIteration as done:
            return done.value


def plan_in_slices(grid: BlockedGrid, start: Point, goal: Point, rng: np.random.Generator,
                   params: PlanningConfig, clock: Callable[[], float]
                   ) -> Generator[None, None, Plan | None]:
    """``plan`` as a generator that pauses every ``SLICE_ITERATIONS`` iterations, so that a
    control loop can plan between its frames; its return value is the plan."""
    if grid.blocked(*start) or grid.blocked(*goal):
        return None
    t0 = clock()
    deadline = t0 + params.time_budget_s
    x0, y0, x1, y1 = grid.bounds
    area = (x1 - x0) * (y1 - y0)
    gamma = GAMMA_SCALE * math.sqrt(area / math.pi)
    step = params.step_m
    tree = Tree()
    tree.add(start[0], start[1], -1, 0.0)
    gx, gy = goal
    best_cost, best_parent, first_iteration = math.inf, -1, -1
    improve_until = math.inf
    batch = SLICE_ITERATIONS
    samples = rng.random((batch, 3))
    k = 0
    it = 0
    for it in range(1, params.max_iterations + 1):
        if k == batch:
            yield
            samples, k = rng.random((batch, 3)), 0
            now = clock()
            if now > deadline or now > improve_until:
                break
        u, v, w = samples[k]
        k += 1
        if w < params.goal_bias:
            sx, sy = gx, gy
        elif best_cost < math.inf:  # only where a shorter path could run
            sx, sy = _informed(u, v, start, goal, best_cost)
        else:
            sx, sy = x0 + u * (x1 - x0), y0 + v * (y1 - y0)
        n = tree.nearest(sx, sy)
        nx_, ny_ = tree.xs[n], tree.ys[n]
        d = math.hypot(sx - nx_, sy - ny_)
        if d < 1e-9:
            continue
        if d > step:
            sx, sy = nx_ + (sx - nx_) * step / d, ny_ + (sy - ny_) * step / d
        if grid.blocked(sx, sy) or not grid.segment_free(nx_, ny_, sx, sy):
            continue
        size = len(tree.xs)
        radius = min(step, gamma * math.sqrt(math.log(size + 1) / (size + 1)))
        near = tree.near(sx, sy, radius)
        # the cheapest parent among the near set that sees the new point (nearest as fallback)
        options = sorted((tree.cost[m] + math.hypot(tree.xs[m] - sx, tree.ys[m] - sy), m)
                         for m in near)
        parent, cost = n, tree.cost[n] + math.hypot(sx - nx_, sy - ny_)
        for c, m in options:
            if c >= cost:
                break
            if m == n or grid.segment_free(tree.xs[m], tree.ys[m], sx, sy):
                parent, cost = m, c
                break
        new = tree.add(sx, sy, parent, cost)
        for m in near:  # rewire: neighbours that become cheaper through the new node
            if m == parent:
                continue
            c = cost + math.hypot(tree.xs[m] - sx, tree.ys[m] - sy)
            if c < tree.cost[m] - 1e-9 and grid.segment_free(sx, sy, tree.xs[m], tree.ys[m]):
                tree.reparent(m, new, c)
        if it % params.goal_check_every == 0 or it == 1:
            c, m = _connect_goal(tree, grid, gx, gy, step)
            if m >= 0 and c < best_cost:
                best_cost, best_parent = c, m
                if first_iteration < 0:
                    first_iteration = it
                    improve_until = clock() + params.improve_s
                    if params.improve_s <= 0:
                        break
    if best_parent < 0:
        c, m = _connect_goal(tree, grid, gx, gy, step)
        if m < 0:
            return None
        best_parent, first_iteration = m, it
    path = [*tree.path_to(best_parent), (gx, gy)]
    if params.shortcut:
        path = refine(grid, shortcut(grid, path), rng, REFINE_ROUNDS)
    return Plan(path, path_length(path), it, len(tree.xs), first_iteration, tree)


def _connect_goal(tree: Tree, grid: BlockedGrid, gx: float, gy: float,
                  step: float) -> tuple[float, int]:
    """The cheapest (cost via node, node) that sees the goal, among nodes near it; else
    (inf, -1). Nodes up to three steps away are tried, cheapest total first."""
    candidates = tree.near(gx, gy, step) or tree.near(gx, gy, 3 * step)
    ranked = sorted((tree.cost[m] + math.hypot(tree.xs[m] - gx, tree.ys[m] - gy), m)
                    for m in candidates)
    for c, m in ranked:
        if grid.segment_free(tree.xs[m], tree.ys[m], gx, gy):
            return c, m
    return math.inf, -1
