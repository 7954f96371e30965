"""Exact shortest paths through a forest of trunks, for the mission report's ``optimal_path_m``.

Trunks are discs (x, y, r) [m; world frame: x east, y north]. The drone's centre must stay at least
``inflation`` [m] from every trunk surface, i.e. outside the inflated discs of radius
R = r + inflation, and inside ``bounds`` = (x_min, y_min, x_max, y_max) [m] when given (the walls
are a limit, not obstacles to slide along). A shortest path in that free space is a chain of common
tangent segments and arcs of the inflated circles, so its length is found exactly on the tangent
visibility graph: nodes are start, goal and tangent points; edges are the free tangent segments and
the free arcs between neighbouring tangent points of a circle; Dijkstra (networkx) on top.

Exact pruning keeps large forests fast. Given the length U of some valid path, only circles that
a path no longer than U can touch are used (an ellipse with foci start and goal), and only segments
p-q with |start - p| + |p - q| + |q - goal| <= U; the shortest path survives, so the answer stays
exact. U comes from a quick first search on the same graph restricted to tangents between nearby
circles (``REACH_M``) inside such an ellipse, grown until it holds a path. Segments are checked
against the discs near them only (k-d tree), in pieces from one end, so most blocked ones cost one
piece. Whether a path exists at all is decided first, from the overlap graph of the discs and the
walls (``separated``).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import NamedTuple

import networkx as nx
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

TOL_M = 1e-9  # touching a circle or a wall is allowed; entering by more than this is not
STEP_M = 2.0  # segments are checked for blocking in pieces of this length [m], nearest first
PAIR_CHUNK = 200_000  # circle pairs turned into tangents at a time (memory)
REACH_M = 16.0  # the first, quick path uses only tangents between circles this close [m]
START, GOAL = -1, -2  # the "circle" of a segment end at the start or goal

Arc = tuple[float, float, float, float]  # (centre x, centre y, radius, sweep) [m, m, m, rad; ccw +]


class OptimalPath(NamedTuple):
    """A shortest path: its exact length [m], its vertices [m; world] from start to goal, and per
    piece between consecutive vertices None (a straight segment) or the ``Arc`` it follows."""

    length_m: float
    vertices: list[tuple[float, float]]
    arcs: list[Arc | None]


@dataclass(frozen=True)
class _Forest:
    centres: np.ndarray  # (n, 2) [m]
    radii: np.ndarray  # (n,) inflated [m]
    tree: cKDTree
    bounds: tuple[float, float, float, float] | None

    @property
    def r_max(self) -> float:
        return float(self.radii.max()) if len(self.radii) else 0.0


@dataclass
class _Segments:
    """Tangent segments p-q; ``a``/``b`` the circle (or START/GOAL) at p/q, ``ta``/``tb`` the
    tangent angles [rad] on those circles (measured at the centre, ccw from east)."""

    p: np.ndarray
    q: np.ndarray
    a: np.ndarray
    b: np.ndarray
    ta: np.ndarray
    tb: np.ndarray

    def take(self, keep: np.ndarray) -> _Segments:
        return _Segments(self.p[keep], self.q[keep], self.a[keep], self.b[keep], self.ta[keep],
                         self.tb[keep])

    @staticmethod
    def join(parts: list[_Segments]) -> _Segments:
        return _Segments(*(np.concatenate([getattr(s, k) for s in parts])
                           for k in ("p", "q", "a", "b", "ta", "tb")))


def shortest_path(circles: np.ndarray, start: tuple[float, float], goal: tuple[float, float],
                  inflation: float,
                  bounds: tuple[float, float, float, float] | None = None) -> OptimalPath | None:
    """The exact shortest path from ``start`` to ``goal`` [m; world] keeping the drone's centre at
    least ``inflation`` [m] from every trunk (rows x, y, r [m]) and inside ``bounds``
    (x_min, y_min, x_max, y_max) [m]; None when there is none (an end inside an inflated disc or
    outside the bounds, or the ends cut apart by trunks)."""
    c = np.asarray(circles, float).reshape(-1, 3)
    forest = _Forest(c[:, :2].copy(), c[:, 2] + inflation, cKDTree(c[:, :2]), bounds)
    s, g = np.asarray(start, float), np.asarray(goal, float)
    if not (_point_free(forest, s) and _point_free(forest, g)):
        return None
    if separated(forest.centres, forest.radii, s, g, bounds):
        return None
    straight = float(np.hypot(*(g - s)))
    if not _blocked(forest, s[None], g[None], np.array([START]), np.array([GOAL]))[0]:
        return OptimalPath(straight, [_xy(s), _xy(g)], [None])
    first = _grow(forest, s, g, straight, REACH_M) or _grow(forest, s, g, straight, np.inf)
    if first is None:
        return None
    best, _ = _solve(forest, s, g, first.length_m * (1 + 1e-12) + TOL_M, np.inf)
    return best if best is not None and best.length_m <= first.length_m else first


def _grow(forest: _Forest, s: np.ndarray, g: np.ndarray, straight: float,
          reach: float) -> OptimalPath | None:
    """Some path, from graphs with tangents between circles at most ``reach`` [m] apart pruned to
    ever longer bounds [m], or None when even the graph the bound left whole has none."""
    excess = 0.003 * straight + 0.2
    while True:
        found, whole = _solve(forest, s, g, straight + excess, reach)
        if found is not None or whole:
            return found
        excess *= 2.0


def separated(centres: np.ndarray, radii: np.ndarray, start: np.ndarray, goal: np.ndarray,
              bounds: tuple[float, float, float, float] | None = None) -> bool:
    """Whether discs (``centres`` [m], ``radii`` [m]), with the outside of ``bounds``, cut the free
    points ``start`` and ``goal`` [m] apart.

    They do exactly when some cycle of overlapping discs (through the outside, when bounded) winds
    an odd number of times more around one end than the other. A cycle is drawn through the
    centres (the segment between overlapping discs' centres lies in their union; a disc reaches the
    outside through the foot of its centre on the wall it crosses), and its winding difference is
    odd when it crosses the segment start-goal an odd number of times: a parity-labelled graph
    with an odd cycle, found as a node joined to its own copy in the doubled graph."""
    n = len(radii)
    pairs = cKDTree(centres).query_pairs(2 * float(radii.max()), output_type="ndarray") if n \
        else np.zeros((0, 2), int)
    i, k = pairs[:, 0], pairs[:, 1]
    overlap = np.hypot(*(centres[k] - centres[i]).T) < radii[i] + radii[k]
    u, v = i[overlap], k[overlap]
    a, b = centres[u], centres[v]
    if bounds is not None:
        wu, feet = _wall_feet(centres, radii, bounds)
        u, v = np.r_[u, wu], np.r_[v, np.full(len(wu), n)]
        a, b = np.r_[a, centres[wu]], np.r_[b, feet]
    odd = _crosses(a, b, np.asarray(start, float), np.asarray(goal, float))
    size = n + 1
    rows = np.r_[u, u + size]
    cols = np.r_[v + size * odd, v + size * (1 - odd)]
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(2 * size, 2 * size))
    _, label = connected_components(graph, directed=False)
    return bool((label[:size] == label[size:]).any())


def sample(path: OptimalPath, step_m: float) -> np.ndarray:
    """Points [m; world] along ``path`` at most ``step_m`` [m] apart, the vertices included."""
    points = [np.asarray([path.vertices[0]], float)]
    for (p, q), arc in zip(itertools.pairwise(path.vertices), path.arcs):
        if arc is None:
            n = max(1, int(np.ceil(np.hypot(q[0] - p[0], q[1] - p[1]) / step_m)))
            points.append(np.linspace(p, q, n + 1)[1:])
        else:
            cx, cy, r, sweep = arc
            n = max(1, int(np.ceil(r * abs(sweep) / step_m)))
            theta = np.arctan2(p[1] - cy, p[0] - cx) + sweep * np.linspace(0, 1, n + 1)[1:]
            points.append(np.column_stack([cx + r * np.cos(theta), cy + r * np.sin(theta)]))
    return np.concatenate(points)


# --- the graph ----------------------------------------------------------------------------------


def _solve(forest: _Forest, s: np.ndarray, g: np.ndarray, bound: float,
           reach: float) -> tuple[OptimalPath | None, bool]:
    """The shortest path on the graph pruned to paths no longer than ``bound`` [m] and to tangents
    between circles at most ``reach`` [m] apart, and whether the bound pruned nothing."""
    c, r = forest.centres, forest.radii
    near_mask = np.hypot(*(c - s).T) + np.hypot(*(c - g).T) - 2 * r <= bound
    near = np.flatnonzero(near_mask)
    direct = _Segments(s[None], g[None], np.array([START]), np.array([GOAL]), np.zeros(1),
                       np.zeros(1))
    parts = [direct, _point_tangents(forest, s, near, START),
             _point_tangents(forest, g, near, GOAL)]
    if np.isfinite(reach):
        pairs = cKDTree(c[near]).query_pairs(reach, output_type="ndarray").reshape(-1, 2)
        i, k = near[pairs[:, 0]], near[pairs[:, 1]]
    else:
        i, k = np.triu_indices(len(near), 1)
        i, k = near[i], near[k]
    lower = _pair_lower_bound(forest, s, g, i, k)
    whole = bool(near_mask.all()) and bool((lower <= bound).all())
    i, k = i[lower <= bound], k[lower <= bound]
    for lo in range(0, len(i), PAIR_CHUNK):
        segs = _pair_tangents(forest, i[lo:lo + PAIR_CHUNK], k[lo:lo + PAIR_CHUNK])
        short = _via_length(s, g, segs.p, segs.q) <= bound
        whole &= bool(short.all())
        parts.append(segs.take(short))
    segs = _Segments.join(parts)
    segs = segs.take(_inside(forest.bounds, segs.p) & _inside(forest.bounds, segs.q))
    segs = segs.take(~_blocked(forest, segs.p, segs.q, segs.a, segs.b))
    return _dijkstra(forest, s, g, segs), whole


def _dijkstra(forest: _Forest, s: np.ndarray, g: np.ndarray,
              segs: _Segments) -> OptimalPath | None:
    """Dijkstra from start (node 0) to goal (node 1) over the free segments and the free arcs
    between their tangent points."""
    n = len(segs.a)
    node_p = np.where(segs.a == START, 0, np.where(segs.a == GOAL, 1, 2 + np.arange(n)))
    node_q = np.where(segs.b == START, 0, np.where(segs.b == GOAL, 1, 2 + n + np.arange(n)))
    ids, circle = np.r_[node_p, node_q], np.r_[segs.a, segs.b]
    xy, theta = np.r_[segs.p, segs.q], np.r_[segs.ta, segs.tb]
    on = circle >= 0
    u, v, sweep, arc_circle = _arcs(forest, ids[on], circle[on], theta[on])
    arc_length = forest.radii[arc_circle] * sweep
    lengths = np.r_[np.hypot(*(segs.q - segs.p).T), arc_length]
    order = np.argsort(-lengths, kind="stable")  # added longest first: the shortest one stays
    graph = nx.Graph()
    graph.add_nodes_from((0, 1))
    graph.add_weighted_edges_from(zip(np.r_[node_p, u][order].tolist(),
                                      np.r_[node_q, v][order].tolist(), lengths[order].tolist()))
    try:
        length, nodes = nx.single_source_dijkstra(graph, 0, 1, weight="weight")
    except nx.NetworkXNoPath:
        return None
    arcs: dict[tuple[int, int], Arc] = {}
    for j in np.argsort(-arc_length, kind="stable"):
        (cx, cy), rk = forest.centres[arc_circle[j]].tolist(), float(forest.radii[arc_circle[j]])
        arcs[int(u[j]), int(v[j])] = (cx, cy, rk, float(sweep[j]))
        arcs[int(v[j]), int(u[j])] = (cx, cy, rk, -float(sweep[j]))
    where = {0: s, 1: g} | {int(node): xy[j] for j, node in enumerate(ids) if node >= 2}
    return OptimalPath(float(length), [_xy(where[node]) for node in nodes],
                       [arcs.get(edge) for edge in itertools.pairwise(nodes)])


def _arcs(forest: _Forest, ids: np.ndarray, circle: np.ndarray,
          theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Free arcs between cyclically neighbouring tangent points (node ``ids`` on ``circle`` at
    angle ``theta`` [rad]) of each circle: those with no barrier (another disc or a wall cutting
    the circle) between them. As (from node, to node, ccw sweep [rad], circle)."""
    if len(ids) == 0:
        return ids, ids, np.zeros(0), ids
    bar_circle, bar_theta = _barriers(forest, np.unique(circle))
    circle = np.r_[circle, bar_circle]
    theta = np.r_[theta, bar_theta] % (2 * np.pi)
    ids = np.r_[ids, np.full(len(bar_circle), -1)]
    order = np.lexsort((theta, circle))
    circle, theta, ids = circle[order], theta[order], ids[order]
    index = np.arange(len(ids))
    first = np.flatnonzero(np.r_[True, circle[1:] != circle[:-1]])
    group_start = first[np.searchsorted(first, index, side="right") - 1]
    last = np.r_[circle[1:] != circle[:-1], True]
    nxt = np.where(last, group_start, index + 1)
    sweep = theta[nxt] - theta + np.where(last, 2 * np.pi, 0.0)
    keep = (ids >= 0) & (ids[nxt] >= 0) & (nxt != index)
    return ids[keep], ids[nxt[keep]], sweep[keep], circle[keep]


# --- geometry -----------------------------------------------------------------------------------


def _point_tangents(forest: _Forest, point: np.ndarray, which: np.ndarray,
                    end: int) -> _Segments:
    """The two tangent segments from ``point`` [m] to each circle in ``which``, as segments from
    the point (``end``: START or GOAL) to the tangent point."""
    c, r = forest.centres[which], forest.radii[which]
    offset = point - c
    d = np.hypot(*offset.T)
    phi = np.arctan2(offset[:, 1], offset[:, 0])
    beta = np.arccos(np.clip(r / np.maximum(d, TOL_M), -1.0, 1.0))
    theta = np.r_[phi + beta, phi - beta]
    circle = np.r_[which, which]
    q = forest.centres[circle] + forest.radii[circle, None] * _unit(theta)
    p = np.broadcast_to(point, q.shape).copy()
    return _Segments(p, q, np.full(len(q), end), circle, np.zeros(len(q)), theta)


def _pair_tangents(forest: _Forest, i: np.ndarray, k: np.ndarray) -> _Segments:
    """The common tangent segments of circle pairs (``i``, ``k``): two outer ones where neither
    circle contains the other, two inner ones where they do not overlap."""
    ci, ck, ri, rk = forest.centres[i], forest.centres[k], forest.radii[i], forest.radii[k]
    delta = ck - ci
    d = np.hypot(*delta.T)
    phi = np.arctan2(delta[:, 1], delta[:, 0])
    outer = d > np.abs(ri - rk)
    inner = d > ri + rk
    gamma_o = np.arccos(np.clip((ri - rk) / np.maximum(d, TOL_M), -1.0, 1.0))
    gamma_i = np.arccos(np.clip((ri + rk) / np.maximum(d, TOL_M), -1.0, 1.0))
    ta = np.r_[phi + gamma_o, phi - gamma_o, phi + gamma_i, phi - gamma_i]
    tb = ta + np.r_[np.zeros(2 * len(d)), np.full(2 * len(d), np.pi)]
    valid = np.r_[outer, outer, inner, inner]
    a, b = np.r_[i, i, i, i], np.r_[k, k, k, k]
    a, b, ta, tb = a[valid], b[valid], ta[valid], tb[valid]
    p = forest.centres[a] + forest.radii[a, None] * _unit(ta)
    q = forest.centres[b] + forest.radii[b, None] * _unit(tb)
    return _Segments(p, q, a, b, ta, tb)


def _blocked(forest: _Forest, p: np.ndarray, q: np.ndarray, a: np.ndarray,
             b: np.ndarray) -> np.ndarray:
    """Whether each segment p-q [m] enters an inflated disc other than its own end circles ``a``,
    ``b``. Marched from p in pieces of ``STEP_M``: the discs near a piece come from the k-d tree,
    and a segment stops being checked once blocked (in a forest most are, within metres)."""
    blocked = np.zeros(len(p), bool)
    if len(forest.radii) == 0 or len(p) == 0:
        return blocked
    direction = q - p
    length = np.hypot(*direction.T)
    unit = direction / np.maximum(length, TOL_M)[:, None]
    alive = np.arange(len(p))
    start = 0.0
    while alive.size:
        lo = np.minimum(start, length[alive])
        hi = np.minimum(start + STEP_M, length[alive])
        mid = p[alive] + unit[alive] * ((lo + hi) / 2)[:, None]
        near = forest.tree.query_ball_point(mid, (hi - lo) / 2 + forest.r_max)
        counts = np.fromiter(map(len, near), int, len(near))
        disc = np.fromiter(itertools.chain.from_iterable(near), int, int(counts.sum()))
        seg = np.repeat(alive, counts)
        own = (disc == a[seg]) | (disc == b[seg])
        seg, disc = seg[~own], disc[~own]
        gap = _distance_to_segment(forest.centres[disc], p[seg], q[seg]) - forest.radii[disc]
        hit = gap < -TOL_M
        blocked[seg[hit]] = True
        alive = alive[~blocked[alive] & (hi < length[alive])]
        start += STEP_M
    return blocked


def _barriers(forest: _Forest, which: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(circle, angle [rad]) where another inflated disc or a wall cuts the circles ``which``:
    an arc between two tangent points that crosses one passes through a disc or leaves the box."""
    c, r = forest.centres, forest.radii
    near = forest.tree.query_ball_point(c[which], r[which] + forest.r_max)
    counts = np.fromiter(map(len, near), int, len(near))
    i = np.repeat(which, counts)
    k = np.fromiter(itertools.chain.from_iterable(near), int, int(counts.sum()))
    delta = c[k] - c[i]
    d = np.hypot(*delta.T)
    cut = (k != i) & (d < r[i] + r[k]) & (d > np.abs(r[i] - r[k]))
    i, k, d, delta = i[cut], k[cut], d[cut], delta[cut]
    phi = np.arctan2(delta[:, 1], delta[:, 0])
    alpha = np.arccos(np.clip((r[i] ** 2 + d ** 2 - r[k] ** 2) / (2 * r[i] * d), -1.0, 1.0))
    circles, angles = [i, i], [phi + alpha, phi - alpha]
    if forest.bounds is not None:
        x0, y0, x1, y1 = forest.bounds
        cx, cy, rw = c[which, 0], c[which, 1], r[which]
        for wall, centre, to_angle in ((x0, cx, _acos_pair), (x1, cx, _acos_pair),
                                       (y0, cy, _asin_pair), (y1, cy, _asin_pair)):
            v = (wall - centre) / rw
            crossing = np.abs(v) < 1
            circles += [which[crossing]] * 2
            angles += list(to_angle(v[crossing]))
    return np.concatenate(circles), np.concatenate(angles)


def _wall_feet(centres: np.ndarray, radii: np.ndarray,
               bounds: tuple[float, float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Discs reaching outside ``bounds`` and, per such disc and wall, the foot of its centre on
    the wall [m]."""
    x0, y0, x1, y1 = bounds
    x, y = centres[:, 0], centres[:, 1]
    crossing = [x - radii < x0, x + radii > x1, y - radii < y0, y + radii > y1]
    feet = [np.column_stack([np.full_like(x, x0), y]), np.column_stack([np.full_like(x, x1), y]),
            np.column_stack([x, np.full_like(y, y0)]), np.column_stack([x, np.full_like(y, y1)])]
    which = [np.flatnonzero(m) for m in crossing]
    return np.concatenate(which), np.concatenate([f[w] for f, w in zip(feet, which)])


def _crosses(a: np.ndarray, b: np.ndarray, s: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Whether segments a-b cross segment s-g (0/1), a point on the line s-g counting as on its
    left (a consistent tie-break, as if the line were shifted infinitesimally to the right)."""
    u = g - s
    side_a = _cross(u, a - s)
    side_b = _cross(u, b - s)
    differ = (side_a >= 0) != (side_b >= 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        point = a + (b - a) * (side_a / (side_a - side_b))[:, None]
    t = (point - s) @ u / max(float(u @ u), TOL_M)
    return (differ & (t > 0) & (t < 1)).astype(int)


def _pair_lower_bound(forest: _Forest, s: np.ndarray, g: np.ndarray, i: np.ndarray,
                      k: np.ndarray) -> np.ndarray:
    """A lower bound [m] on the length of a path start -> circle i -> circle k -> goal (either
    order) along a common tangent."""
    c, r = forest.centres, forest.radii
    ds, dg = np.hypot(*(c - s).T), np.hypot(*(c - g).T)
    between = np.hypot(*(c[k] - c[i]).T)
    via = between + np.minimum(ds[i] + dg[k], ds[k] + dg[i])
    return via - 2 * (r[i] + r[k])


def _via_length(s: np.ndarray, g: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The length [m] of start -> p -> q -> goal in straight lines, in the better order."""
    pq = np.hypot(*(q - p).T)
    return pq + np.minimum(np.hypot(*(p - s).T) + np.hypot(*(g - q).T),
                           np.hypot(*(q - s).T) + np.hypot(*(g - p).T))


def _distance_to_segment(c: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Distance [m] from each point c to the segment p-q (row by row)."""
    d = q - p
    t = np.clip(np.einsum("ij,ij->i", c - p, d) / np.maximum(np.einsum("ij,ij->i", d, d),
                                                              TOL_M ** 2), 0.0, 1.0)
    return np.hypot(*(p + d * t[:, None] - c).T)


def _point_free(forest: _Forest, point: np.ndarray) -> bool:
    """Whether ``point`` [m] is inside the bounds and outside every inflated disc."""
    if not _inside(forest.bounds, point[None])[0]:
        return False
    if len(forest.radii) == 0:
        return True
    near = forest.tree.query_ball_point(point, forest.r_max)
    return bool(np.all(np.hypot(*(forest.centres[near] - point).T) >= forest.radii[near] - TOL_M))


def _inside(bounds: tuple[float, float, float, float] | None, points: np.ndarray) -> np.ndarray:
    """Whether each point [m] is inside ``bounds`` (within TOL_M); all are when unbounded."""
    if bounds is None:
        return np.ones(len(points), bool)
    x0, y0, x1, y1 = bounds
    x, y = points[:, 0], points[:, 1]
    return (x >= x0 - TOL_M) & (x <= x1 + TOL_M) & (y >= y0 - TOL_M) & (y <= y1 + TOL_M)


def _acos_pair(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two angles [rad] whose cosine is ``v``."""
    return np.arccos(v), -np.arccos(v)


def _asin_pair(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two angles [rad] whose sine is ``v``."""
    return np.arcsin(v), np.pi - np.arcsin(v)


def _unit(theta: np.ndarray) -> np.ndarray:
    """Unit vectors at angles ``theta`` [rad], ccw from east."""
    return np.column_stack([np.cos(theta), np.sin(theta)])


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """z of the 2-D cross product u x v, row by row (u may be one vector)."""
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _xy(point: np.ndarray) -> tuple[float, float]:
    return float(point[0]), float(point[1])
