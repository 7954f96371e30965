"""The RRT* tree and its spatial indexes (``agents.planning`` grows it).

Nodes live in flat lists (position, cost, parent, children) and a numpy array of x + iy, with
a bucket grid and a KD-tree over them; every query is exact. The loop that uses them works on
Python floats (numpy scalars are several times slower in scalar code), so the indexes do too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

Point = tuple[float, float]  # (x, y) [m; world]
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
