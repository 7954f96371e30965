"""Straightening a path through goals that need only be passed near, not touched.

A scout's path runs through its cells' centres, one planned leg after the other, so it bends at
every centre, even where a straight line passing close by is free; each bend is a corner the
follower slows down for. ``straighten_through`` removes such bends: it is ``shortcut`` (line of
sight, greedy from each kept point to the furthest later one) with one more condition, that every
goal on a skipped stretch stays within its radius of the straight segment. The point of the
segment nearest such a goal becomes the goal's new vertex, so the goal stays a vertex of the path
and the segment stays straight. Positions are (x, y) [m; world].
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from agents.budget import Budget, unbounded
from common.occupancy import BlockedGrid

Point = tuple[float, float]


def foot(a: Point, b: Point, p: Point) -> tuple[float, Point]:
    """The parameter t in [0, 1] and the point of segment a-b nearest to ``p``."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    n2 = dx * dx + dy * dy
    t = 0.0 if n2 == 0.0 else min(1.0, max(0.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / n2))
    return t, (a[0] + t * dx, a[1] + t * dy)


def _feet(a: Point, b: Point, goals: Sequence[tuple[Point, float]]) -> list[Point] | None:
    """Each goal's nearest point on a-b, in order along it; None if a goal is further than its
    radius from the segment or the goals would be passed out of order."""
    out, last = [], -1.0
    for g, radius in goals:
        t, p = foot(a, b, g)
        if t < last or math.dist(p, g) > radius + 1e-12:
            return None
        out.append(p)
        last = t
    return out


def straighten_through(grid: BlockedGrid, path: Sequence[Point],
                       goals: Mapping[int, tuple[Point, float]], budget: Budget | None = None
                       ) -> tuple[list[Point], dict[int, int]]:
    """``path`` with bends removed where a free straight segment passes near enough each goal
    it skips, and the new vertex of every goal. ``goals`` maps a vertex of ``path`` to the goal
    it stands for and how near [m] the path must pass it (0 pins the vertex); the result maps
    each such vertex to its vertex in the new path. The ends are kept. A new segment is only
    taken when ``grid`` shows it free; the original ones are assumed free. Each segment tried
    counts on ``budget``."""
    budget = budget or unbounded()
    n = len(path)
    if n <= 2:
        return list(path), {r: r for r in goals}
    out: list[Point] = [path[0]]
    rows: dict[int, int] = {0: 0} if 0 in goals else {}
    i = 0
    while i < n - 1:
        j, feet = i + 1, []
        for k in range(n - 1, i + 1, -1):
            budget.tick("straightening")
            if not grid.segment_free(*path[i], *path[k]):
                continue
            skipped = [goals[r] for r in range(i + 1, k) if r in goals]
            found = _feet(path[i], path[k], skipped)
            if found is not None:
                j, feet = k, found
                break
        for r, p in zip((r for r in range(i + 1, j) if r in goals), feet):
            if p != out[-1]:
                out.append(p)
            rows[r] = len(out) - 1
        out.append(path[j])
        if j in goals:
            rows[j] = len(out) - 1
        i = j
    return out, rows
