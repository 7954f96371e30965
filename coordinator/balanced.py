"""The makespan-balanced cell allocation, the ``balanced`` allocator (the default): contiguous
regions flown as serpentines, split to minimise the makespan (the costliest tour) from wherever
the drones are, for any set of cells left to scan.

Cell (c, r) is flown through its centre ((c + 0.5) * cell_m, (r + 0.5) * cell_m) [m, world frame:
x east, y north]. A tour's cost [m] is its flown length (start -> first centre -> ... -> last
centre) plus ``turn_cost_m`` per 90 degrees of heading change along it; the makespan of an
allocation is its costliest tour.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass

import networkx as nx
import numpy as np
from scipy.optimize import linear_sum_assignment

Cell = tuple[int, int]  # (column, row) of the coverage grid
Point = tuple[float, float]  # (x, y) [m, world]

_QUARTER = np.pi / 2
COMB_REACH_CELLS = 2.0  # a comb is tried when every drone starts this near one corner cell


def _turn_cost(cell_m: float, turn_cost_m: float | None) -> float:
    """The turn penalty [m per 90 degrees]: half a cell unless given."""
    return 0.5 * cell_m if turn_cost_m is None else float(turn_cost_m)


def _centres(cells: Sequence[Cell], cell_m: float) -> np.ndarray:
    """Cell centres (k, 2) [m, world]."""
    return (np.asarray(cells, dtype=float).reshape(-1, 2) + 0.5) * cell_m


def _angle(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Unsigned heading change [rad] from direction u to direction v (rows; 0 if either is 0)."""
    cross = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    return np.abs(np.arctan2(cross, np.einsum("...i,...i->...", u, v)))


def _legs(tour: Sequence[Cell], start: Point, cell_m: float) -> np.ndarray:
    """The flight's legs (k, 2) [m]: start -> first centre, then centre to centre."""
    return np.diff(np.vstack([np.asarray(start, dtype=float), _centres(tour, cell_m)]), axis=0)


def _turns(legs: np.ndarray) -> float:
    return float(_angle(legs[:-1], legs[1:]).sum() / _QUARTER)


def tour_turns(tour: Sequence[Cell], start: Point, cell_m: float) -> float:
    """Heading change along the flight start -> cell centres of ``tour``, in 90-degree turns
    (a serpentine's row change counts 2; the start's own heading is free)."""
    return _turns(_legs(tour, start, cell_m))


def tour_cost(tour: Sequence[Cell], start: Point, cell_m: float, *,
              turn_cost_m: float | None = None) -> float:
    """Cost [m] of flying ``tour`` in order from ``start`` (x, y) [m, world]: straight legs
    between cell centres plus ``turn_cost_m`` (default 0.5 * cell_m) per 90-degree turn."""
    if not tour:
        return 0.0
    legs = _legs(tour, start, cell_m)
    return float(np.hypot(legs[:, 0], legs[:, 1]).sum()) \
        + _turn_cost(cell_m, turn_cost_m) * _turns(legs)


def makespan(tours: Mapping[str, Sequence[Cell]], starts: Mapping[str, Point], cell_m: float,
             *, turn_cost_m: float | None = None) -> float:
    """The costliest tour [m] of an allocation (drone id -> tour) flown from ``starts``."""
    return max((tour_cost(t, starts[d], cell_m, turn_cost_m=turn_cost_m)
                for d, t in tours.items()), default=0.0)


def makespan_lower_bound(cells: Collection[Cell], starts: Mapping[str, Point],
                         cell_m: float) -> float:
    """A makespan [m] no allocation can beat, drones left idle or not; the larger of two
    bounds, turns left out of both:

    - the mean: if k drones fly, their tours fly at least n - k cell-to-cell legs of ``cell_m``
      each plus k transits from k distinct starts to k distinct first cells (the cheapest such
      choice), so the costliest flies at least their mean; the least of that over k = 1..N;
    - the far cells (transit counted): take the m cells at least r from every start. A drone
      that scans k of them flies r to the first and ``cell_m`` at least from each to the next
      (centres are that far apart), so r + (k - 1) ``cell_m``; some drone scans ceil(m / N)
      of them. The bound is the largest such figure over r (each cell's distance)."""
    centres = (np.array(sorted(cells), dtype=float) + 0.5) * cell_m
    at = np.array(list(starts.values()), dtype=float)
    if not len(centres):
        return 0.0
    transit = np.hypot(*(centres[None] - at[:, None]).transpose(2, 0, 1))
    mean = min(((len(centres) - k) * cell_m + _cheapest_transits(transit, k)) / k
               for k in range(1, min(len(at), len(centres)) + 1))
    far = np.sort(transit.min(axis=0))[::-1]  # r of each cell, farthest first
    beyond = np.arange(1, len(far) + 1)  # cells at least that far
    ring = far + (np.ceil(beyond / len(at)) - 1) * cell_m
    return float(max(mean, ring.max()))


def _cheapest_transits(transit: np.ndarray, k: int) -> float:
    """The least sum [m] of ``k`` entries of ``transit`` (starts x cells) in distinct rows and
    columns: the other starts take free stand-in cells."""
    idle = np.zeros((len(transit), len(transit) - k))
    cost = np.hstack([transit, idle])
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].sum())


def _sweep(cells: Collection[Cell], axis: int, descending: bool, forward: bool) -> list[Cell]:
    """Boustrophedon order of ``cells``: lines of constant coordinate ``axis`` (1: rows, 0:
    columns) taken in turn, the first one run ``forward`` (increasing), each next one from its end
    nearer to where the last one ended (holes and gaps are jumped over)."""
    along = 1 - axis
    lines: dict[int, list[Cell]] = {}
    for cell in sorted(cells, key=lambda c: (c[axis], c[along])):
        lines.setdefault(cell[axis], []).append(cell)
    order: list[Cell] = []
    for key in sorted(lines, reverse=descending):
        line = lines[key]
        if order:
            to_first, to_last = (abs(line[e][along] - order[-1][along]) for e in (0, -1))
            forward = to_first < to_last or (to_first == to_last and not forward)  # tie: turn
        order.extend(line if forward else line[::-1])
    return order


def _sweeps(cells: Collection[Cell]) -> list[list[Cell]]:
    """The eight boustrophedon orders of ``cells`` (2 line directions x 4 starting corners)."""
    return [_sweep(cells, axis, desc, fwd)
            for axis in (1, 0) for desc in (False, True) for fwd in (True, False)]


def serpentine(cells: Collection[Cell], start: Point, cell_m: float, *,
               turn_cost_m: float | None = None) -> list[Cell]:
    """The cheapest (by ``tour_cost`` from ``start``) of the boustrophedon orders of ``cells``."""
    if not cells:
        return []
    return min(_sweeps(cells),
               key=lambda t: tour_cost(t, start, cell_m, turn_cost_m=turn_cost_m))


@dataclass(frozen=True)
class _Order:
    """Prefix sums over one cell order, so that the cost of any stretch of it is O(1)."""

    centres: np.ndarray  # (n, 2) [m]
    length: np.ndarray  # (n,) flown length from cell 0 to cell j along the order [m]
    turns: np.ndarray  # (n,) turn [rad] summed over cells 1..j (interior cells of the order)

    @classmethod
    def of(cls, order: Sequence[Cell], cell_m: float) -> _Order:
        p = _centres(order, cell_m)
        legs = np.diff(p, axis=0)
        length = np.concatenate(([0.0], np.cumsum(np.hypot(legs[:, 0], legs[:, 1]))))
        turn = np.zeros(len(p))
        turn[1:-1] = _angle(legs[:-1], legs[1:])
        return cls(p, length, np.cumsum(turn))

    def stretch_costs(self, start: np.ndarray, i: int, tc: float) -> np.ndarray:
        """Cost [m] for a drone at ``start`` of flying cells i..j of the order, for every j >= i,
        entering from whichever end of the stretch is cheaper."""
        p = self.centres
        inside = self.length[i:] - self.length[i] + tc / _QUARTER * np.concatenate(
            ([0.0], self.turns[i:-1] - self.turns[i]))
        to_i, to_j = p[i] - start, p[i:] - start
        fwd = np.hypot(*to_i) + inside
        back = np.hypot(to_j[:, 0], to_j[:, 1]) + inside
        if len(p) > i + 1:
            fwd[1:] += tc / _QUARTER * _angle(to_i, p[i + 1] - p[i])
            back[1:] += tc / _QUARTER * _angle(to_j[1:], p[i:-1] - p[i + 1:])
        return np.minimum(fwd, back)


    def stretch_cost_from(self, starts: np.ndarray, i: int, j: int, tc: float) -> np.ndarray:
        """``stretch_costs(start, i, tc)[j - i]`` for each row of ``starts`` (k, 2) [m]."""
        p = self.centres
        turned = self.turns[j - 1] - self.turns[i] if j > i else 0.0
        inside = self.length[j] - self.length[i] + tc / _QUARTER * turned
        to_i, to_j = p[i] - starts, p[j] - starts
        fwd = np.hypot(to_i[:, 0], to_i[:, 1]) + inside
        back = np.hypot(to_j[:, 0], to_j[:, 1]) + inside
        if j > i:
            fwd += tc / _QUARTER * _angle(to_i, p[i + 1] - p[i])
            back += tc / _QUARTER * _angle(to_j, p[j - 1] - p[j])
        return np.minimum(fwd, back)


def _split(order: _Order, starts: np.ndarray, budget: float, tc: float) -> list[int]:
    """Greedy cut of the order into consecutive stretches, one per start in turn, each as long as
    its cost stays within ``budget`` [m]; the cut indices (len(starts) + 1 of them)."""
    n = len(order.centres)
    cuts = [0]
    for start in starts:
        i = cuts[-1]
        if i < n:
            over = order.stretch_costs(start, i, tc) > budget
            i += int(np.argmax(over)) if over.any() else n - i
        cuts.append(i)
    return cuts


def _balanced_split(order: _Order, starts: np.ndarray, tc: float, tol: float) -> list[int]:
    """Cuts of the order, for starts taken in the given order, with the smallest budget [m]
    (bisection to ``tol``) at which the greedy split covers every cell."""
    lo, hi = 0.0, float(order.stretch_costs(starts[0], 0, tc).max())
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _split(order, starts, mid, tc)[-1] == len(order.centres) \
            else (mid, hi)
    return _split(order, starts, hi, tc)


def _bottleneck_assignment(cost: np.ndarray) -> np.ndarray:
    """Column for each row of a square ``cost`` matrix minimising the largest chosen cost, then
    the sum among those (scipy's linear_sum_assignment on thresholded costs)."""
    values = np.unique(cost)
    lo, hi = 0, len(values) - 1
    while lo < hi:  # smallest threshold under which a perfect assignment exists
        mid = (lo + hi) // 2
        rows, cols = linear_sum_assignment(cost > values[mid])
        lo, hi = (lo, mid) if not (cost[rows, cols] > values[mid]).any() else (mid + 1, hi)
    penalty = cost.sum() + 1.0
    rows, cols = linear_sum_assignment(np.where(cost > values[lo], penalty + cost, cost))
    return cols[np.argsort(rows)]


def _assign_stretches(cells: Sequence[Cell], starts: np.ndarray, cell_m: float,
                      tc: float) -> list[list[Cell]]:
    """One stretch of the order ``cells`` per start (same index), balanced by bisection, matched
    to the starts by bottleneck assignment; re-split in the matched order until it settles."""
    order = _Order.of(cells, cell_m)
    n = len(cells)
    nearest = [int(np.argmin(np.hypot(*(order.centres - s).T))) for s in starts]
    rank = sorted(range(len(starts)), key=lambda k: nearest[k])  # stable: ties by input order
    seen: set[tuple[int, ...]] = set()
    best: tuple[float, list[list[Cell]]] | None = None
    while tuple(rank) not in seen:
        seen.add(tuple(rank))
        cuts = _balanced_split(order, starts[rank], tc, tol=1e-2 * cell_m)
        cost = np.zeros((len(starts), len(starts)))
        for c, (i, j) in enumerate(zip(cuts, cuts[1:])):
            if j > i:
                cost[:, c] = order.stretch_cost_from(starts, i, j - 1, tc)
        col = _bottleneck_assignment(cost)
        spread = float(cost[np.arange(len(starts)), col].max())
        if best is None or spread < best[0]:
            best = (spread, [list(cells[cuts[c]:cuts[c + 1]]) for c in col])
        rank = list(np.argsort(col, kind="stable"))
    assert best is not None and sum(map(len, best[1])) == n
    return best[1]


def _comb(cells: Collection[Cell], at: np.ndarray, cell_m: float, tc: float,
          transposed: bool) -> list[list[Cell]] | None:
    """A split of ``cells`` for drones that all start near one corner cell of their bounding
    box (within ``COMB_REACH_CELLS``), in which the flight out is part of the scan: one tour
    per row of ``at``, or None (drones not so, or too few columns and rows for them).

    Seen from that corner (u away along columns, v along rows; ``transposed`` swaps them),
    drone j flies along row v = N - 1 - j (its corridor, over the nearer strips) to its strip
    of whole columns and scans it from that row up, so the farthest strip has the nearest row.
    The strips' widths (up to 2 U / N + 2 columns) minimise the makespan as if no cell were
    missing (a dynamic programme over where each strip starts)."""
    n = len(at)
    lo, hi = np.min(list(cells), axis=0), np.max(list(cells), axis=0)
    centre = at.mean(axis=0) / cell_m - 0.5
    flip = np.abs(centre - hi) < np.abs(centre - lo)  # the corner near the drones: u, v >= 0
    corner = (np.where(flip, hi, lo) + 0.5) * cell_m
    if np.hypot(*(at - corner).T).max() > COMB_REACH_CELLS * cell_m:
        return None
    if transposed:
        flip = flip[::-1]

    def to_cell(u: int, v: int) -> Cell:
        x, y = (v, u) if transposed else (u, v)
        return (int(hi[0] - x if flip[0] else lo[0] + x), int(hi[1] - y if flip[1] else lo[1] + y))

    width, height = (hi - lo + 1)[::-1] if transposed else hi - lo + 1
    if n > width or n >= height:
        return None
    widest = 2 * width // n + 2

    def region(j: int, u0: int, u1: int) -> list[Cell]:
        row = n - 1 - j
        out = [to_cell(u, row) for u in range(u0)]
        for u in range(u0, u1):
            rows = range(row, height) if (u - u0) % 2 == 0 else range(height - 1, row - 1, -1)
            out += [to_cell(u, v) for v in rows]
        return [c for c in out if c in cells]

    def cost(j: int, u0: int, u1: int) -> float:
        """The tour's cost [m] as if no cell were missing: out to the corridor, along it, up
        and down the strip's columns (a quarter turn into the strip, a U-turn per column)."""
        row = n - 1 - j
        first = (np.array(to_cell(0, row)) + 0.5) * cell_m
        legs = u0 + (u1 - u0) * (height - row) - 1
        return float(np.hypot(*(first - at[j])) + legs * cell_m
                     + tc * ((u0 > 0) + 2 * (u1 - u0 - 1)))

    after: dict[int, tuple[float, list[int]]] = {width: (0.0, [])}
    for j in reversed(range(n)):  # from u0 on, drones j.. fly at best (makespan, their cuts)
        here = {}
        for u0 in range(width - (n - j) + 1):
            options = [(max(cost(j, u0, u1), after[u1][0]), [u1, *after[u1][1]])
                       for u1 in range(u0 + 1, min(width, u0 + widest) + 1) if u1 in after]
            if options:
                here[u0] = min(options)
        after = here
    if 0 not in after:
        return None
    cuts = [0, *after[0][1]]
    return [region(j, cuts[j], cuts[j + 1]) for j in range(n)]  # each in the order to fly it


def _grid_graph(cells: Collection[Cell]) -> nx.Graph:
    """The 4-neighbour graph of ``cells``."""
    graph = nx.Graph()
    graph.add_nodes_from(cells)
    graph.add_edges_from((c, (c[0] + dx, c[1] + dy)) for c in cells
                         for dx, dy in ((1, 0), (0, 1)) if (c[0] + dx, c[1] + dy) in graph)
    return graph


def _components(graph: nx.Graph, region: Collection[Cell]) -> int:
    return nx.number_connected_components(graph.subgraph(region)) if region else 0


class _Regions:
    """Drone id -> set of cells, with each region's serpentine tour and its cost cached."""

    def __init__(self, graph: nx.Graph, starts: Mapping[str, Point], cell_m: float, tc: float):
        self.graph, self.starts, self.cell_m, self.tc = graph, starts, cell_m, tc
        self.cells: dict[str, set[Cell]] = {d: set() for d in starts}
        self.owner: dict[Cell, str] = {}
        self._tours: dict[str, tuple[list[Cell], float]] = {}
        self.part = {c: k for k, comp in enumerate(nx.connected_components(graph)) for c in comp}

    def give(self, drone: str, cells: Collection[Cell]) -> None:
        for cell in cells:
            if cell in self.owner:
                self.cells[self.owner[cell]].discard(cell)
                self._tours.pop(self.owner[cell], None)
            self.owner[cell] = drone
        self.cells[drone] |= set(cells)
        self._tours.pop(drone, None)

    def plan(self, drone: str, cells: Collection[Cell]) -> tuple[list[Cell], float]:
        tour = serpentine(cells, self.starts[drone], self.cell_m, turn_cost_m=self.tc)
        return tour, tour_cost(tour, self.starts[drone], self.cell_m, turn_cost_m=self.tc)

    def tour(self, drone: str) -> tuple[list[Cell], float]:
        if drone not in self._tours:
            self._tours[drone] = self.plan(drone, self.cells[drone])
        return self._tours[drone]

    def makespan(self) -> float:
        return max(self.tour(d)[1] for d in self.cells)

    def neighbours(self, cells: Collection[Cell]) -> list[str]:
        """Drones owning a cell 4-adjacent to ``cells`` (not among them), by id."""
        return sorted({self.owner[n] for c in cells for n in self.graph[c]} - {
            self.owner[c] for c in cells})

    def make_contiguous(self) -> None:
        """Within each connected component of the input, hand every piece of a region but its
        largest to the cheapest region it touches (there is one: the component is connected;
        each hand-over merges two pieces, so this ends)."""
        moved = True
        while moved:
            moved = False
            for drone in sorted(self.cells):
                pieces = sorted(nx.connected_components(self.graph.subgraph(self.cells[drone])),
                                key=lambda p: (-len(p), min(p)))
                kept: set[int] = set()
                for piece in pieces:
                    part = self.part[next(iter(piece))]
                    if part in kept:
                        touching = [d for d in self.neighbours(piece) if d != drone]
                        self.give(min(touching, key=lambda d: (self.tour(d)[1], d)), piece)
                        moved = True
                    kept.add(part)

    def rebalance(self, max_moves: int) -> None:
        """Move single border cells out of the costliest region, to a region that touches the
        cell or has no cells in its component of the input (an idle drone, or one busy in
        another component), while that lowers the larger of the two costs below the old maximum
        and leaves no region in more pieces than input components (the sorted costs fall
        lexicographically, so this ends)."""
        for _ in range(max_moves):
            worst = max(sorted(self.cells), key=lambda d: self.tour(d)[1])
            top = self.tour(worst)[1]
            region = self.cells[worst]
            pieces = _components(self.graph, region)
            parts = {d: {self.part[c] for c in cells} for d, cells in self.cells.items()}
            best: tuple[float, Cell, str, tuple, tuple] | None = None
            for cell in sorted(region):
                inside = sum(self.owner[n] == worst for n in self.graph[cell])
                rest = region - {cell}
                if inside == 4 or _components(self.graph, rest) > pieces:
                    continue
                receivers = set(self.neighbours([cell])) | {
                    d for d in self.cells if self.part[cell] not in parts[d]}
                mine: tuple[list[Cell], float] | None = None
                for other in sorted(receivers - {worst}):
                    theirs = self.plan(other, self.cells[other] | {cell})
                    if theirs[1] >= top - 1e-9 or (best is not None and theirs[1] >= best[0]):
                        continue  # (the score is at least theirs)
                    mine = mine or self.plan(worst, rest)
                    score = max(mine[1], theirs[1])
                    if score < top - 1e-9 and (best is None or score < best[0]):
                        best = (score, cell, other, mine, theirs)
            if best is None:
                return
            _, cell, other, mine, theirs = best
            self.give(other, [cell])
            self._tours[worst], self._tours[other] = mine, theirs


def balanced_tours(cells: Collection[Cell], starts: Mapping[str, Point], cell_m: float, *,
                   turn_cost_m: float | None = None,
                   max_moves: int = 200) -> dict[str, list[Cell]]:
    """Split ``cells`` among the drones at ``starts`` (drone id -> (x, y) [m, world]) to
    minimise the makespan (see ``tour_cost``); drone id -> tour, in the order to fly it.

    Every cell goes to exactly one drone (a drone may get none); within each 4-connected
    component of ``cells``, each drone's share is 4-connected. Deterministic.

    Method: each of the 8 boustrophedon orders of all cells is cut into one consecutive stretch
    per drone with the smallest makespan (bisection), matched to the drones (bottleneck
    assignment); a region's second piece in one component goes to a touching region, and each
    region is re-flown as its cheapest serpentine. When every drone starts at one corner, the
    two combs (``_comb``: each drone's flight out runs along a row of its own, scanned) are
    candidates too. The best of the 8 and the better comb are each polished by moving border
    cells out of the costliest region, and the better of the two is the split.
    """
    if not starts:
        raise ValueError("need at least one drone")
    if cell_m <= 0:
        raise ValueError(f"cell size must be positive, got {cell_m}")
    tc = _turn_cost(cell_m, turn_cost_m)
    if tc < 0:
        raise ValueError(f"turn cost must not be negative, got {tc}")
    cells = set(cells)
    drones = list(starts)
    if not cells:
        return {d: [] for d in drones}
    graph = _grid_graph(cells)
    at = np.array([starts[d] for d in drones], dtype=float).reshape(-1, 2)
    candidates: list[_Regions] = []
    for order in _sweeps(cells):
        regions = _Regions(graph, starts, cell_m, tc)
        for drone, stretch in zip(drones, _assign_stretches(order, at, cell_m, tc)):
            regions.give(drone, stretch)
        regions.make_contiguous()
        if not candidates or regions.makespan() < candidates[0].makespan() - 1e-9:
            candidates[:1] = [regions]
    for transposed in (False, True):
        comb = _comb(cells, at, cell_m, tc, transposed)
        if comb is None:
            continue
        cost = np.array([[tour_cost(t, starts[d], cell_m, turn_cost_m=tc) for t in comb]
                         for d in drones])
        regions = _Regions(graph, starts, cell_m, tc)
        for drone, k in zip(drones, _bottleneck_assignment(cost)):
            regions.give(drone, comb[k])
        regions.make_contiguous()
        if len(candidates) < 2 or regions.makespan() < candidates[1].makespan() - 1e-9:
            candidates[1:] = [regions]
    best = candidates[0]
    for regions in candidates:
        regions.rebalance(max_moves)
        if regions.makespan() < best.makespan() - 1e-9:
            best = regions
    return {d: best.tour(d)[0] for d in drones}
