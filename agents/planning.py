"""RRT* (Karaman & Frazzoli, 2011) on a blocked-cell grid, as in the paper's Section III.D.

``plan(grid, start, goal, rng, params, clock)`` is a pure function of its arguments: the blocked
grid (``common.occupancy``), start and goal (x, y) [m; world], a numpy Generator, the planning
configuration and a clock (seconds, for the time budget). It returns a ``Plan`` or None.

The tree lives in flat lists (position, cost, parent, children) and a numpy array, with a
bucket grid and a KD-tree as spatial indexes (see ``Tree``); networkx only exports it for
figures (``to_graph``). The loop works on Python floats (numpy scalars are several times
slower in scalar code) and asks for the nearest nodes of a slice's samples in one query.
"""

from __future__ import annotations

import bisect
import heapq
import itertools
import math
from collections.abc import Callable, Generator
from dataclasses import dataclass, field

import networkx as nx
import numpy as np
from scipy.spatial import cKDTree

from common.config import PlanningConfig
from common.occupancy import BlockedGrid

Point = tuple[float, float]
GAMMA_SCALE = 2.0 * math.sqrt(1.5)  # gamma_RRT* > 2 (1 + 1/d)^(1/d) (area / pi)^(1/d), d = 2
K_SCALE = 2 * math.e  # the near set keeps at most K_SCALE log(n) nodes (k_RRT* > e (1 + 1/d))
REFINE_ROUNDS = 60  # partial shortcuts of the final path
SHORTCUT_LOOKAHEAD = 10  # hidden path points in a row that end a shortcut's search
SLICE_ITERATIONS = 256  # samples drawn between pauses (and clock checks)
DRAW_LIMIT = 10  # samples drawn per iteration at most (then the free space is too small)
KD_START = 4096  # from this many nodes on, single queries go to the KD-tree
KD_REBUILD = 1024  # ... rebuilt after this many nodes more
KD_TAIL = 256  # batched queries rebuild the KD-tree when more nodes than this (and than a
#                quarter of all) were added since its last build
TAIL_SCAN = 48  # more nodes added since the KD-tree than this are scanned vectorised
BUCKET_KEY = 1 << 32  # bucket (i, j) of the bucket grid has the key i * BUCKET_KEY + j
NEAR_BUCKETS = 64  # a near query that spans more buckets than this scans instead,
NEAR_SCAN = 120  # and so does one whose buckets hold more nodes than this


@dataclass
class Tree:
    """An RRT* tree: node i at (xs[i], ys[i]) with cost-to-come cost[i] [m] from the root.

    Spatial indexes (all exact):

    - near queries: a bucket grid, a spatial hash of square buckets of ``cell_m`` in pure
      Python that visits only the buckets the disc overlaps; where those hold many nodes, a
      vectorised scan of all nodes (or the KD-tree, from ``KD_START`` nodes on);
    - single nearest queries: a vectorised scan of all nodes; from ``KD_START`` nodes on, a
      KD-tree over the nodes as they were at its last rebuild (every ``KD_REBUILD`` nodes) plus
      a scan of the nodes added since;
    - batched nearest queries (the planner's, ``nearest_many`` then ``nearest_after``): one
      query of the KD-tree for many points, each then checked against the nodes added since."""

    xs: list[float] = field(default_factory=list)
    ys: list[float] = field(default_factory=list)
    cost: list[float] = field(default_factory=list)
    parent: list[int] = field(default_factory=list)
    children: list[list[int]] = field(default_factory=list)
    cell_m: float = 3.0  # bucket side [m]; the planner uses its step (the largest near radius)
    _buckets: dict[int, list[int]] = field(default_factory=dict)
    _box: list[int] = field(default_factory=lambda: [0, 0, -1, -1])  # buckets in use: i0 j0 i1 j1
    _z: np.ndarray = field(default_factory=lambda: np.empty(1024, complex))  # x + iy
    _kd: cKDTree | None = None
    _kd_n: int = 0

    def add(self, x: float, y: float, parent: int, cost: float) -> int:
        i = len(self.xs)
        if i == len(self._z):
            self._z = np.concatenate([self._z, np.empty(i, complex)])
        self._z[i] = complex(x, y)
        self.xs.append(x)
        self.ys.append(y)
        self.cost.append(cost)
        self.parent.append(parent)
        self.children.append([])
        if parent >= 0:
            self.children[parent].append(i)
        bi, bj = math.floor(x / self.cell_m), math.floor(y / self.cell_m)
        key = bi * BUCKET_KEY + bj
        bucket = self._buckets.get(key)
        if bucket is None:
            self._buckets[key] = [i]
            box = self._box
            if box[2] < box[0]:
                box[:] = [bi, bj, bi, bj]
            else:
                box[:] = [min(box[0], bi), min(box[1], bj), max(box[2], bi), max(box[3], bj)]
        else:
            bucket.append(i)
        if i + 1 >= KD_START and i + 1 - self._kd_n >= KD_REBUILD:
            z = self._z[:i + 1]
            self._kd = cKDTree(np.column_stack([z.real, z.imag]))
            self._kd_n = i + 1
        return i

    def _dists(self, x: float, y: float, first: int = 0) -> np.ndarray:
        """Distances from (x, y) to the nodes from ``first`` on."""
        return np.abs(self._z[first:len(self.xs)] - complex(x, y))

    def nearest(self, x: float, y: float) -> int:
        """The node closest to (x, y)."""
        if self._kd is None or len(self.xs) < KD_START:  # cheaper than one KD query here
            return int(self._dists(x, y).argmin())
        d, i = self._kd.query((x, y))
        return self.nearest_after(x, y, self._kd_n, int(i), d)

    def nearest_many(self, xs: list[float], ys: list[float]
                     ) -> tuple[int, list[float], list[int]]:
        """For each query point (xs[k], ys[k]), (distance, node) of the nearest node, in one
        vectorised KD-tree query; with the node count they refer to, for ``nearest_after``.
        The KD-tree is rebuilt first once more than ``KD_TAIL`` nodes (or a quarter of them)
        were added since its last build."""
        n = len(self.xs)
        if n - self._kd_n > max(KD_TAIL, n // 4):
            z = self._z[:n]
            self._kd = cKDTree(np.column_stack([z.real, z.imag]))
            self._kd_n = n
        if self._kd is None:
            return 0, [math.inf] * len(xs), [-1] * len(xs)
        d, i = self._kd.query(np.column_stack([xs, ys]))
        return self._kd_n, d.tolist(), i.tolist()

    def nearest_after(self, x: float, y: float, n0: int, best: int, best_d: float) -> int:
        """The node closest to (x, y), given the closest one, ``best`` at ``best_d``, among
        the first ``n0`` nodes (``nearest_many``): only the nodes added since are looked at."""
        n = len(self.xs)
        if n - n0 > TAIL_SCAN:
            dists = self._dists(x, y, n0)
            j = int(dists.argmin())
            return n0 + j if dists[j] < best_d else best
        xs, ys = self.xs, self.ys
        best_d2 = best_d * best_d
        for m in range(n0, n):
            dx, dy = xs[m] - x, ys[m] - y
            d2 = dx * dx + dy * dy
            if d2 < best_d2:
                best, best_d2 = m, d2
        return best

    def near(self, x: float, y: float, radius: float) -> list[int]:
        """Nodes within ``radius`` of (x, y)."""
        return [m for m, _ in self.near_with_distances(x, y, radius)]

    def near_with_distances(self, x: float, y: float, radius: float) -> list[tuple[int, float]]:
        """(node, distance) of the nodes within ``radius`` of (x, y): from the buckets that
        the disc overlaps, or, if they are many or hold many nodes, from a vectorised scan (or
        the KD-tree)."""
        xs, ys = self.xs, self.ys
        cell = self.cell_m
        i0, j0, i1, j1 = self._box
        lo_i = max(math.floor((x - radius) / cell), i0)
        hi_i = min(math.floor((x + radius) / cell), i1)
        lo_j = max(math.floor((y - radius) / cell), j0)
        hi_j = min(math.floor((y + radius) / cell), j1)
        if (hi_i - lo_i + 1) * (hi_j - lo_j + 1) > NEAR_BUCKETS:
            return self._near_by_scan(x, y, radius)
        get = self._buckets.get
        r2 = radius * radius
        out: list[tuple[int, float]] = []
        count = 0
        for i in range(lo_i, hi_i + 1):
            base = i * BUCKET_KEY
            for j in range(lo_j, hi_j + 1):
                bucket = get(base + j)
                if bucket is None:
                    continue
                count += len(bucket)
                if count > NEAR_SCAN:
                    return self._near_by_scan(x, y, radius)
                for m in bucket:
                    dx, dy = xs[m] - x, ys[m] - y
                    d2 = dx * dx + dy * dy
                    if d2 <= r2:
                        out.append((m, math.sqrt(d2)))
        return out

    def _near_by_scan(self, x: float, y: float, radius: float) -> list[tuple[int, float]]:
        xs, ys = self.xs, self.ys
        if self._kd is None or len(xs) < KD_START:
            dists = self._dists(x, y)
            idx = np.flatnonzero(dists <= radius)
            return list(zip(idx.tolist(), dists[idx].tolist()))
        ids = self._kd.query_ball_point((x, y), radius)
        if len(xs) > self._kd_n:
            ids += (np.flatnonzero(self._dists(x, y, self._kd_n) <= radius) + self._kd_n).tolist()
        return [(m, math.hypot(xs[m] - x, ys[m] - y)) for m in ids]

    def reparent(self, n: int, new_parent: int, new_cost: float) -> None:
        old = self.parent[n]
        self.children[old].remove(n)
        self.children[new_parent].append(n)
        self.parent[n] = new_parent
        delta = new_cost - self.cost[n]
        cost, children = self.cost, self.children
        stack = [n]
        while stack:  # the cheaper route carries over to every descendant
            m = stack.pop()
            cost[m] += delta
            stack.extend(children[m])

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
    point that it sees directly, looking ahead until ``SHORTCUT_LOOKAHEAD`` points in a row are
    hidden (seeing all points would cost a check per pair of points)."""
    if len(path) <= 2:
        return list(path)
    free = grid.segment_free
    out = [path[0]]
    i, last = 0, len(path) - 1
    while i < last:
        (ax, ay), j, misses, k = path[i], i + 1, 0, i + 2
        while k <= last and misses < SHORTCUT_LOOKAHEAD:
            if free(ax, ay, *path[k]):
                j, misses = k, 0
            else:
                misses += 1
            k += 1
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
    cumulative: list[float] = []
    for u, v in rng.random((rounds, 2)).tolist():
        if len(path) < 3:
            break
        if not cumulative:  # arc lengths, after each change of the path
            cumulative = list(itertools.accumulate(
                (math.dist(a, b) for a, b in itertools.pairwise(path)), initial=0.0))
        t1, t2 = sorted((u * cumulative[-1], v * cumulative[-1]))
        i, p1 = _point_at(path, cumulative, t1)
        j, p2 = _point_at(path, cumulative, t2)
        if j > i and grid.segment_free(*p1, *p2):
            path = [*path[:i + 1], p1, p2, *path[j + 1:]]
            cumulative = []
    return shortcut(grid, path)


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
    """``plan`` as a generator that pauses every ``SLICE_ITERATIONS`` samples drawn, so that
    a control loop can plan between its frames; its return value is the plan."""
    if grid.blocked(*start) or grid.blocked(*goal):
        return None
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
        path = refine(grid, shortcut(grid, path), rng, REFINE_ROUNDS)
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
