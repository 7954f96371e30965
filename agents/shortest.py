"""The shortest collision-free path on a blocked-cell grid, deterministic and fast.

``shortest_path(grid, start, goal)`` [m; world frame, x east, y north] in three steps:

1. Cells: Dijkstra (``scipy.sparse.csgraph``) over the free cells, 16-connected (steps to the
   8 neighbours and the 8 knight's moves, each only when every cell its centre-to-centre
   segment touches is free, so consecutive cells see each other). The graph, built with
   numpy, holds only the cells that a cell path no longer than a limit can visit (an ellipse
   around start and goal); limits ``WINDOWS`` are tried in turn, then the whole grid.
2. String pulling: from each kept point, on along the cells while the line of sight
   (``BlockedGrid.segment_free``) reaches.
3. Tightening: each corner slides toward the line between its neighbours as far as both of its
   segments stay free; one that cannot is cut off (replaced by two points on its segments that
   see each other); one whose neighbours see each other is dropped. Passes repeat until one
   gains less than ``TIGHT_TOL_M``; the path then bends close to the blocked cells' corners.

Every segment of the result is ``segment_free``, so the path keeps the grid's clearance; its
length is the grid's, which on ``blocked_from_circles`` grids inflates each disc by up to
~1.4 cells (the grid's conservative margin), so a corridor narrower than that is closed.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from agents.budget import Budget, unbounded
from common.geometry import path_length
from common.occupancy import BlockedGrid

Point = tuple[float, float]
Box = tuple[int, int, int, int]  # first column, first row, end column, end row [cells]

# Cell path length limits tried before the whole grid: factor x |start goal| + slack [m].
WINDOWS = ((1.05, 1.0), (1.5, 5.0))
WINDOW_MARGIN_CELLS = 3.0  # ellipse growth [cells]: the ends are not their cells' centres
TIGHT_PASSES = 60  # at most this many tightening passes
TIGHT_HALVINGS = 6  # a slide tries 1, 1/2, ... 1/32 of the way; a cut 1/2 ... 1/64
TIGHT_TOL_M = 1e-4  # a pass gaining less than this [m] ends the tightening


def _touched(dc: int, dr: int) -> tuple[tuple[int, int], ...]:
    """The cells (d_col, d_row) whose closed squares the segment from the centre of cell
    (0, 0) to the centre of cell (dc, dr) touches (Liang-Barsky clipping, cell units)."""
    out = []
    for c in range(min(0, dc), max(0, dc) + 1):
        for r in range(min(0, dr), max(0, dr) + 1):
            lo, hi = 0.0, 1.0
            for d, a in ((dc, c), (dr, r)):
                if d == 0:
                    hi = hi if a <= 0.5 <= a + 1 else -1.0
                    continue
                t0, t1 = sorted(((a - 0.5) / d, (a + 0.5) / d))
                lo, hi = max(lo, t0), min(hi, t1)
            if lo <= hi:
                out.append((c, r))
    return tuple(out)


def _steps() -> tuple[tuple[int, int, float, tuple[tuple[int, int], ...]], ...]:
    """The 16 steps (d_col, d_row, length in cells, cells touched)."""
    moves = sorted({(sx * a, sy * b) for a, b in ((1, 0), (0, 1), (1, 1), (2, 1), (1, 2))
                    for sx in (1, -1) for sy in (1, -1)})
    return tuple((dc, dr, math.hypot(dc, dr), _touched(dc, dr)) for dc, dr in moves)


STEPS = _steps()


def ellipse_box(a: Point, b: Point, length: float) -> tuple[float, float, float, float]:
    """Bounding box (xmin, ymin, xmax, ymax) [m] of the points p with |pa| + |pb| <= length."""
    cx, cy = (a[0] + b[0]) / 2, (a[1] + b[1]) / 2
    semi_major = length / 2
    semi_minor = math.sqrt(max(semi_major ** 2 - (math.dist(a, b) / 2) ** 2, 0.0))
    theta = math.atan2(b[1] - a[1], b[0] - a[0])
    hx = math.hypot(semi_major * math.cos(theta), semi_minor * math.sin(theta))
    hy = math.hypot(semi_major * math.sin(theta), semi_minor * math.cos(theta))
    return cx - hx, cy - hy, cx + hx, cy + hy


def cell_box(grid: BlockedGrid, box_m: tuple[float, float, float, float]) -> Box:
    """The cells overlapping both ``box_m`` [m] and the grid's bounds."""
    res, (bx0, by0, bx1, by1) = grid.res, grid.bounds
    return (max(0, math.floor(max(box_m[0], bx0) / res)),
            max(0, math.floor(max(box_m[1], by0) / res)),
            min(grid.nx, math.ceil(min(box_m[2], bx1) / res)),
            min(grid.ny, math.ceil(min(box_m[3], by1) / res)))


def unblocked(grid: BlockedGrid, box: Box) -> np.ndarray:
    """Free flags (rows x columns) of the cells in ``box``."""
    c0, r0, c1, r1 = box
    return np.frombuffer(grid.flags, np.uint8).reshape(grid.ny, grid.nx)[r0:r1, c0:c1] == 0


def centres_inside(grid: BlockedGrid, box: Box) -> np.ndarray:
    """Flags (rows x columns) of the cells in ``box`` whose centres lie inside the grid's
    bounds (so that every segment between such centres does too)."""
    c0, r0, c1, r1 = box
    xs = (np.arange(c0, c1) + 0.5) * grid.res
    ys = (np.arange(r0, r1) + 0.5) * grid.res
    bx0, by0, bx1, by1 = grid.bounds
    return ((ys >= by0) & (ys < by1))[:, None] & ((xs >= bx0) & (xs < bx1))[None, :]


def in_ellipse(grid: BlockedGrid, box: Box, a: Point, b: Point, length: float) -> np.ndarray:
    """Flags (rows x columns) of the cells in ``box`` whose centres p have
    |pa| + |pb| <= ``length`` [m]."""
    c0, r0, c1, r1 = box
    xs = (np.arange(c0, c1) + 0.5) * grid.res
    ys = (np.arange(r0, r1)[:, None] + 0.5) * grid.res
    return np.hypot(xs - a[0], ys - a[1]) + np.hypot(xs - b[0], ys - b[1]) <= length


def step_ok(nodes: np.ndarray, free: np.ndarray,
            ends: tuple[tuple[int, int], ...] = ()) -> np.ndarray:
    """Per step of ``STEPS`` and cell (steps x rows x columns): whether the step joins two
    ``nodes`` over ``free`` cells only. Cells ``ends`` (row, column) hold a path's end point,
    which need not be the centre: only their steps to and from the 8 neighbours count."""
    h, w = nodes.shape
    pad_nodes, pad_free = np.zeros((2, h + 4, w + 4), bool)
    pad_nodes[2:-2, 2:-2], pad_free[2:-2, 2:-2] = nodes, free
    ok = np.empty((len(STEPS), h, w), bool)
    for k, (dc, dr, _, cells) in enumerate(STEPS):
        ok[k] = nodes & pad_nodes[2 + dr:2 + dr + h, 2 + dc:2 + dc + w]
        for c, r in cells:
            if (c, r) not in ((0, 0), (dc, dr)):
                ok[k] &= pad_free[2 + r:2 + r + h, 2 + c:2 + c + w]
        if max(abs(dc), abs(dr)) > 1:
            for row, col in ends:
                ok[k, row, col] = False
                if 0 <= row - dr < h and 0 <= col - dc < w:
                    ok[k, row - dr, col - dc] = False
    return ok


def grid_graph(ok: np.ndarray, res: float) -> csr_matrix:
    """Directed graph [edge lengths in m] between the cells (flat row-major indices) with an
    edge per allowed step; one slot per step and cell, disallowed ones of infinite length."""
    k, h, w = ok.shape
    n = h * w
    lengths = np.array([s[2] for s in STEPS]) * res
    data = np.where(np.ascontiguousarray(ok.reshape(k, n).T), lengths, np.inf)  # (n, k)
    shift = np.array([dr * w + dc for dc, dr, _, _ in STEPS], np.int32)
    targets = np.arange(n, dtype=np.int32)[:, None] + shift
    np.clip(targets, 0, n - 1, out=targets)
    indptr = np.arange(0, k * n + 1, k, dtype=np.int32)
    return csr_matrix((data.ravel(), targets.ravel(), indptr), shape=(n, n))


def cell_route(grid: BlockedGrid, start: Point, goal: Point, limit: float) -> list[Point] | None:
    """Start, the centres of the cells of a shortest 16-connected cell path, goal, considering
    only cell paths up to ``limit`` [m] long (``math.inf``: the whole grid); None if none."""
    res = grid.res
    if math.isinf(limit):
        box = cell_box(grid, grid.bounds)
        nodes = centres_inside(grid, box)
    else:
        reach = limit + WINDOW_MARGIN_CELLS * res
        box = cell_box(grid, ellipse_box(start, goal, reach))
        nodes = centres_inside(grid, box) & in_ellipse(grid, box, start, goal, reach)
    free = unblocked(grid, box)
    nodes &= free
    c0, r0, _, _ = box
    w = box[2] - c0
    ends = tuple((math.floor(y / res) - r0, math.floor(x / res) - c0) for x, y in (start, goal))
    for row, col in ends:
        nodes[row, col] = True  # free; its centre may lie outside the bounds (it is not used)
    (sr, sc), (gr, gc) = ends
    source, target = sr * w + sc, gr * w + gc
    dist, pred = dijkstra(grid_graph(step_ok(nodes, free, ends), res), indices=source,
                          return_predecessors=True, limit=limit)
    if not np.isfinite(dist[target]):
        return None
    cells = [target]
    while cells[-1] != source:
        cells.append(int(pred[cells[-1]]))
    rows, cols = np.divmod(np.asarray(cells[-2:0:-1], np.int64), w)
    xs, ys = (cols + c0 + 0.5) * res, (rows + r0 + 0.5) * res
    return [start, *zip(xs.tolist(), ys.tolist()), goal]


def pull(grid: BlockedGrid, points: list[Point], budget: Budget | None = None) -> list[Point]:
    """String pulling: keep a point, go on along the sequence while the kept point sees the
    next one, keep the last seen, and so on. Consecutive points must see each other. Each
    point counts on ``budget``."""
    budget = budget or unbounded()
    out = [points[0]]
    for j in range(1, len(points) - 1):
        budget.tick("string pulling")
        if not grid.segment_free(*out[-1], *points[j + 1]):
            out.append(points[j])
    out.append(points[-1])
    return out


def _toward_line(v: Point, p: Point, n: Point) -> Point:
    """The point of segment p-n nearest to v."""
    dx, dy = n[0] - p[0], n[1] - p[1]
    span = dx * dx + dy * dy
    t = 0.0 if span == 0 else ((v[0] - p[0]) * dx + (v[1] - p[1]) * dy) / span
    t = min(1.0, max(0.0, t))
    return p[0] + t * dx, p[1] + t * dy


def _slide(grid: BlockedGrid, p: Point, v: Point, n: Point) -> Point | None:
    """Corner v moved the furthest of 1, 1/2, ... of the way to segment p-n with both of its
    segments free; None if no such move is."""
    tx, ty = _toward_line(v, p, n)
    f = 1.0
    for _ in range(TIGHT_HALVINGS):
        q = (v[0] + f * (tx - v[0]), v[1] + f * (ty - v[1]))
        if grid.segment_free(*p, *q) and grid.segment_free(*q, *n):
            return q
        f /= 2
    return None


def _cut(grid: BlockedGrid, p: Point, v: Point, n: Point) -> tuple[Point, Point] | None:
    """Corner v cut off: the points 1/2, 1/4, ... of the way from v to p and to n, the first
    pair that sees each other (p-a and b-n are pieces of free segments, checked all the same
    against rounding); None if none."""
    f = 0.5
    for _ in range(TIGHT_HALVINGS):
        a = (v[0] + f * (p[0] - v[0]), v[1] + f * (p[1] - v[1]))
        b = (v[0] + f * (n[0] - v[0]), v[1] + f * (n[1] - v[1]))
        if grid.segment_free(*a, *b):
            if grid.segment_free(*p, *a) and grid.segment_free(*b, *n):
                return a, b
            return None
        f /= 2
    return None


def tighten_pass(grid: BlockedGrid, path: list[Point], budget: Budget | None = None
                 ) -> list[Point]:
    """One pass over the interior corners: drop, slide or cut each (module docstring, 3);
    each corner counts on ``budget``."""
    budget = budget or unbounded()
    path = list(path)
    i = 1
    while i < len(path) - 1:
        budget.tick("tightening")
        p, v, n = path[i - 1], path[i], path[i + 1]
        if grid.segment_free(*p, *n):
            del path[i]
            continue
        moved = _slide(grid, p, v, n)
        if moved is not None:
            path[i] = moved
        else:
            cut = _cut(grid, p, v, n)
            if cut is not None:
                path[i:i + 1] = cut
                i += 1
        i += 1
    return path


def tighten(grid: BlockedGrid, path: list[Point], budget: Budget | None = None
            ) -> list[Point]:
    """Tightening passes until one gains less than ``TIGHT_TOL_M`` (at most ``TIGHT_PASSES``)."""
    length = path_length(path)
    for _ in range(TIGHT_PASSES):
        path = tighten_pass(grid, path, budget)
        shorter = path_length(path)
        if length - shorter < TIGHT_TOL_M:
            break
        length = shorter
    return path


def shortest_path(grid: BlockedGrid, start: Point, goal: Point,
                  budget: Budget | None = None) -> list[Point] | None:
    """A shortest path [m; world] from ``start`` to ``goal`` inside ``grid``'s bounds whose
    every segment is ``grid.segment_free``: [start, corners..., goal]. None if start or goal is
    blocked (or outside the bounds) or the goal cannot be reached. Pure and deterministic; the
    string pulling and tightening count on ``budget``."""
    if grid.blocked(*start) or grid.blocked(*goal):
        return None
    start, goal = (float(start[0]), float(start[1])), (float(goal[0]), float(goal[1]))
    if grid.segment_free(*start, *goal):
        return [start, goal]
    straight = math.dist(start, goal)
    limits = [factor * straight + slack for factor, slack in WINDOWS] + [math.inf]
    for limit in limits:
        points = cell_route(grid, start, goal, limit)
        if points is not None:
            return tighten(grid, pull(grid, points, budget), budget)
    return None
