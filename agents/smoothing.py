"""Straightening a planned polyline on a blocked-cell grid: greedy line-of-sight shortcuts and
partial shortcutting (Geraerts & Overmars). Every segment kept or added is ``segment_free``, so
a path only gets shorter and keeps the grid's clearance."""

from __future__ import annotations

import bisect
import itertools
import math

import numpy as np

from agents.budget import Budget, unbounded
from agents.tree import Point
from common.occupancy import BlockedGrid

SHORTCUT_LOOKAHEAD = 10  # hidden path points in a row that end a shortcut's search


def shortcut(grid: BlockedGrid, path: list[Point], budget: Budget | None = None) -> list[Point]:
    """Greedy line-of-sight straightening: from each kept point, jump to the furthest later
    point that it sees directly, looking ahead until ``SHORTCUT_LOOKAHEAD`` points in a row are
    hidden (seeing all points would cost a check per pair of points). Each check counts on
    ``budget``."""
    if len(path) <= 2:
        return list(path)
    budget = budget or unbounded()
    free = grid.segment_free
    out = [path[0]]
    i, last = 0, len(path) - 1
    while i < last:
        (ax, ay), j, misses, k = path[i], i + 1, 0, i + 2
        while k <= last and misses < SHORTCUT_LOOKAHEAD:
            budget.tick("shortcut")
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
           rounds: int, budget: Budget | None = None) -> list[Point]:
    """Partial shortcutting (Geraerts & Overmars): join two random points of the path by a
    straight segment when it is free, ``rounds`` times; the path only gets shorter. Each
    round counts on ``budget``."""
    budget = budget or unbounded()
    path = list(path)
    cumulative: list[float] = []
    for u, v in rng.random((rounds, 2)).tolist():
        if len(path) < 3:
            break
        budget.tick("refine")
        if not cumulative:  # arc lengths, after each change of the path
            cumulative = list(itertools.accumulate(
                (math.dist(a, b) for a, b in itertools.pairwise(path)), initial=0.0))
        t1, t2 = sorted((u * cumulative[-1], v * cumulative[-1]))
        i, p1 = _point_at(path, cumulative, t1)
        j, p2 = _point_at(path, cumulative, t2)
        if j > i and grid.segment_free(*p1, *p2):
            path = [*path[:i + 1], p1, p2, *path[j + 1:]]
            cumulative = []
    return shortcut(grid, path, budget)
