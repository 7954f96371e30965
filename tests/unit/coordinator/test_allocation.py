"""The paper's multi-drone BFS: what it claims, and what it leaves open (measured); and the
makespan-balanced allocator that replaces it."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from coordinator.balanced import (
    _Order,
    balanced_tours,
    makespan,
    makespan_lower_bound,
    tour_cost,
    tour_turns,
)
from coordinator.bfs import bfs_multi_drones


@given(cols=st.integers(1, 15), rows=st.integers(1, 15), drones=st.integers(1, 6))
def test_every_cell_is_given_to_exactly_one_drone_with_close_counts(cols, rows, drones) -> None:
    plan = bfs_multi_drones((cols, rows), drones)
    assert list(plan) == [f"Drone {i + 1}" for i in range(drones)]
    cells = [c for path in plan.values() for c in path]
    assert len(cells) == len(set(cells)) == cols * rows
    assert set(cells) == {(x, y) for x in range(cols) for y in range(rows)}
    counts = [len(p) for p in plan.values()]
    assert max(counts) - min(counts) <= 1  # the spread of the paper's "similar cell counts"


def test_consecutive_cells_of_one_drone_are_often_not_neighbours() -> None:
    """The paper leaves this open; measured on its 10 x 10 grid with 3 drones."""
    plan = bfs_multi_drones((10, 10), 3)
    steps = [(a, b) for path in plan.values() for a, b in zip(path, path[1:])]
    adjacent = sum(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in steps)
    share = adjacent / len(steps)
    assert share < 0.5  # most hops of a drone jump across the grid (0.10 measured)
    print(f"share of a drone's consecutive cells that are neighbours: {share:.2f}")


# --- The makespan-balanced allocator -----------------------------------------------------------

CELL_M = 3.0
CORNER = (1.0, 1.0)  # [m, world]: where the drones launch, clustered
GRID = frozenset((c, r) for c in range(10) for r in range(10))
GRID_GRAPH = nx.grid_2d_graph(10, 10)  # 4-neighbours; nodes (column, row)


def clustered(n: int) -> dict[str, tuple[float, float]]:
    return {f"Drone {i + 1}": CORNER for i in range(n)}


def assert_partition(tours, cells) -> None:
    flown = [c for tour in tours.values() for c in tour]
    assert len(flown) == len(set(flown)) and set(flown) == set(cells)


def is_connected(cells) -> bool:
    return not cells or nx.is_connected(GRID_GRAPH.subgraph(cells))


def assert_contiguous(tours, cells=None) -> None:
    """Every region in one piece; with ``cells``, in one piece per connected part of them."""
    parts = nx.connected_components(GRID_GRAPH.subgraph(cells)) if cells else [GRID]
    for part in parts:
        assert all(is_connected(set(tour) & part) for tour in tours.values())


def neighbour_share(tours) -> float:
    """Share of a drone's consecutive cells that are 4-neighbours, over all drones."""
    steps = [(a, b) for tour in tours.values() for a, b in zip(tour, tour[1:])]
    return sum(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in steps) / len(steps)


def lower_bound(cells, starts, cell_m=CELL_M) -> float:
    return makespan_lower_bound(cells, starts, cell_m)


def leftovers_with_holes(seed: int, share: float = 0.15) -> set:
    """The 10 x 10 grid minus random holes, cut down to its largest connected part."""
    rng = np.random.default_rng(seed)
    open_cells = {c for c in GRID if rng.random() > share}
    return set(max(nx.connected_components(GRID_GRAPH.subgraph(open_cells)), key=len))


def test_tour_cost_counts_legs_and_quarter_turns() -> None:
    start = (1.5, 1.5)  # the centre of cell (0, 0)
    assert tour_cost([], start, CELL_M) == 0.0
    assert tour_cost([(0, 0), (1, 0), (1, 1)], start, CELL_M) == pytest.approx(6.0 + 1.5)
    assert tour_cost([(0, 0), (1, 0), (1, 1)], start, CELL_M, turn_cost_m=0.0) == 6.0
    assert tour_turns([(0, 0), (1, 0), (1, 1), (0, 1)], start, CELL_M) == pytest.approx(2.0)
    assert makespan({"a": [], "b": [(0, 0), (1, 0)]}, {"a": start, "b": start}, CELL_M) == 3.0


def test_bad_inputs_are_refused_and_small_inputs_handled() -> None:
    with pytest.raises(ValueError):
        balanced_tours(GRID, {}, CELL_M)
    with pytest.raises(ValueError):
        balanced_tours(GRID, clustered(2), 0.0)
    assert balanced_tours([], clustered(2), CELL_M) == {"Drone 1": [], "Drone 2": []}
    tours = balanced_tours([(0, 0), (9, 0)], clustered(4), CELL_M)  # two cells 27 m apart
    assert_partition(tours, [(0, 0), (9, 0)])
    assert sorted(map(len, tours.values())) == [0, 0, 1, 1]


@pytest.mark.parametrize("drones", [1, 2, 3, 4, 5])
def test_rectangle_is_split_into_contiguous_serpentines(drones) -> None:
    tours = balanced_tours(GRID, clustered(drones), CELL_M)
    assert list(tours) == list(clustered(drones))
    assert_partition(tours, GRID)
    assert_contiguous(tours)
    assert all(tours.values())
    assert neighbour_share(tours) > 0.95  # 1.00 measured: no jumps inside a region
    assert tours == balanced_tours(GRID, clustered(drones), CELL_M)  # deterministic


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("drones", [1, 2, 3, 4, 5])
def test_grid_with_holes_is_split_into_contiguous_regions(seed, drones) -> None:
    cells = leftovers_with_holes(seed)
    tours = balanced_tours(cells, clustered(drones), CELL_M)
    assert_partition(tours, cells)
    assert_contiguous(tours)


@pytest.mark.parametrize("drones", [1, 2, 3, 5])
def test_disconnected_leftovers_are_all_given_out(drones) -> None:
    cells = {(c, r) for c, r in GRID if c < 3 or (c > 6 and r > 4) or (r == 0 and c > 4)}
    assert not is_connected(cells)
    starts = {f"Drone {i + 1}": (3.0 * i + 4.0, 15.0) for i in range(drones)}
    tours = balanced_tours(cells, starts, CELL_M)
    assert_partition(tours, cells)
    assert_contiguous(tours, cells)


@settings(max_examples=40, deadline=None)
@given(cols=st.integers(1, 7), rows=st.integers(1, 7), drones=st.integers(1, 5),
       holes=st.sets(st.tuples(st.integers(0, 6), st.integers(0, 6)), max_size=15),
       spread=st.booleans())
def test_any_cells_are_partitioned_and_kept_contiguous(cols, rows, drones, holes, spread) -> None:
    cells = {(c, r) for c in range(cols) for r in range(rows)} - holes
    starts = {f"d{i}": ((7.0 * i) % 21 + 1.0, (11.0 * i) % 21 + 1.0) if spread else CORNER
              for i in range(drones)}
    tours = balanced_tours(cells, starts, CELL_M)
    assert_partition(tours, cells)
    assert_contiguous(tours, cells)


@pytest.mark.parametrize("done", [0, 4, 11, 18, 25])
@pytest.mark.parametrize("leaving", ["Drone 1", "Drone 2", "Drone 3"])
def test_leftovers_are_re_split_when_a_drone_leaves(done, leaving) -> None:
    """Each drone of a 3-drone plan has flown ``done`` cells; two carry on from there. What is
    left falls into 1-3 components; within each, every region stays in one piece, and the
    makespan stays within 1.5x the bound (1.09-1.28x measured; the bound ignores the hops
    between components; keeping only each region's largest piece overall scored 1.65-1.71x)."""
    tours = balanced_tours(GRID, clustered(3), CELL_M)
    left = {c for tour in tours.values() for c in tour[done:]}
    here = {d: ((t[done - 1][0] + 0.5) * CELL_M, (t[done - 1][1] + 0.5) * CELL_M) if done
            else CORNER for d, t in tours.items() if d != leaving}
    again = balanced_tours(left, here, CELL_M)
    assert set(again) == set(here)
    assert_partition(again, left)
    assert_contiguous(again, left)
    assert makespan(again, here, CELL_M) <= 1.5 * lower_bound(left, here)


def test_clustered_start_is_near_the_bound_and_beats_the_papers_bfs() -> None:
    """10 x 10 cells of 3 m, 3 drones at (1, 1) m. The bound below is 100.9 m, so 1.25x allows
    126.1 m: the paper's BFS (503.6 m measured) fails it, and so does cutting the same
    serpentine into equal cell counts (133.3 m: the last drone pays the whole transit)."""
    starts = clustered(3)
    bound = lower_bound(GRID, starts)
    ours = makespan(balanced_tours(GRID, starts, CELL_M), starts, CELL_M)
    bfs = makespan(bfs_multi_drones((10, 10), 3), starts, CELL_M)
    sweep = [(c if r % 2 == 0 else 9 - c, r) for r in range(10) for c in range(10)]
    equal = makespan({d: sweep[34 * i:34 * (i + 1)] for i, d in enumerate(starts)}, starts,
                     CELL_M)
    assert ours <= 1.25 * bound < min(bfs, equal)  # 111.0 m measured: 1.10x
    print(f"bound {bound:.1f} m, ours {ours:.1f} m, equal counts {equal:.1f} m, BFS {bfs:.1f} m")


@pytest.mark.parametrize("drones", [1, 2, 3, 5])
def test_clustered_start_beats_the_papers_bfs_for_any_swarm_size(drones) -> None:
    starts = clustered(drones)
    tours = balanced_tours(GRID, starts, CELL_M)
    ours = makespan(tours, starts, CELL_M)
    bfs = makespan(bfs_multi_drones((10, 10), drones), starts, CELL_M)
    assert ours < 0.5 * bfs  # 0.41x, 0.26x, 0.22x, 0.26x measured
    assert ours <= 1.35 * lower_bound(GRID, starts)  # 1.09x, 1.09x, 1.10x, 1.15x measured
    turns = {d: round(tour_turns(t, starts[d], CELL_M), 1) for d, t in tours.items()}
    print(f"{drones} drones: ours {ours:.1f} m, BFS {bfs:.1f} m, turns {turns}")


def test_from_one_corner_the_flight_out_is_part_of_the_scan() -> None:
    """Ten drones at the corner of 20 x 20 cells (the ten-scout scenario's): cut from one
    serpentine, the far drones' regions cost them the flight out over the near ones' (165.8 m,
    1.31x the bound); flown out along corridors of their own (the comb), 150.4 m, 1.19x."""
    grid = {(c, r) for c in range(20) for r in range(20)}
    starts = {f"d{i + 1}": (1.0 + 0.6 * (i % 4), 1.0 + 0.6 * (i // 4)) for i in range(10)}
    tours = balanced_tours(grid, starts, CELL_M)
    assert_partition(tours, grid)
    assert all(nx.is_connected(nx.grid_2d_graph(20, 20).subgraph(t)) for t in tours.values())
    assert makespan(tours, starts, CELL_M) <= 1.25 * lower_bound(grid, starts)


def test_far_apart_starts_each_take_the_cells_near_them() -> None:
    """Drones at three corners of the 30 m x 30 m area: 114.7 m measured, 1.15x the bound."""
    starts = {"sw": (1.0, 1.0), "se": (29.0, 1.0), "ne": (29.0, 29.0)}
    tours = balanced_tours(GRID, starts, CELL_M)
    assert_partition(tours, GRID)
    assert_contiguous(tours)
    assert all(tours.values())
    assert makespan(tours, starts, CELL_M) <= 1.25 * lower_bound(GRID, starts)
    for drone in ("se", "ne"):  # the corner drones start at their corner cells
        first = tours[drone][0]
        assert np.hypot(*np.subtract(starts[drone], ((first[0] + 0.5) * 3, (first[1] + 0.5) * 3))) \
            < CELL_M


@given(st.integers(0, 2**32 - 1))
def test_one_stretch_s_cost_from_each_start_is_that_entry_of_all_of_them(seed: int) -> None:
    rng = np.random.default_rng(seed)
    order = _Order.of([tuple(c) for c in rng.integers(0, 12, (int(rng.integers(1, 30)), 2))],
                      CELL_M)
    starts, tc = rng.uniform(-5, 40, (int(rng.integers(1, 5)), 2)), float(rng.uniform(0, 3))
    i = int(rng.integers(0, len(order.centres)))
    every = np.array([order.stretch_costs(s, i, tc) for s in starts])  # (starts, j - i)
    for j in range(i, len(order.centres)):  # the same floats, bit for bit
        assert list(order.stretch_cost_from(starts, i, j, tc)) == list(every[:, j - i])


def best_makespan(cells, starts, cell_m=CELL_M) -> float:
    """The least makespan over every split of ``cells`` among ``starts`` and every order of
    each share (brute force: a handful of cells)."""
    from itertools import permutations, product
    drones, cells = list(starts), sorted(cells)
    best = np.inf
    for owners in product(range(len(drones)), repeat=len(cells)):
        worst = 0.0
        for k, d in enumerate(drones):
            share = [c for c, o in zip(cells, owners) if o == k]
            worst = max(worst, min(tour_cost(list(p), starts[d], cell_m)
                                   for p in permutations(share)) if share else 0.0)
            if worst >= best:
                break
        best = min(best, worst)
    return float(best)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
@example(767)  # the best split leaves a drone idle (CI found it)
def test_no_split_beats_the_lower_bound(seed: int) -> None:
    rng = np.random.default_rng(seed)
    cells = {tuple(int(v) for v in c) for c in rng.integers(0, 12, (int(rng.integers(1, 6)), 2))}
    starts = {f"d{k}": tuple(rng.uniform(-3, 20, 2)) for k in range(int(rng.integers(1, 4)))}
    assert lower_bound(cells, starts) <= best_makespan(cells, starts) + 1e-9


def test_the_bound_holds_when_the_best_split_leaves_a_drone_idle() -> None:
    """Two cells beside one drone and a second drone far away: the near drone scanning both
    beats any split that makes the far one fly, so the mean of two tours is no bound."""
    cells = {(6, 7), (8, 9)}
    starts = {"near": (17.7, 15.4), "far": (0.4, 16.5)}
    best = best_makespan(cells, starts)
    assert lower_bound(cells, starts) <= best
    assert best == pytest.approx(makespan({"near": [(6, 7), (8, 9)], "far": []}, starts, CELL_M))


def test_the_bound_counts_the_transit_to_far_cells() -> None:
    """Two drones at the corner, one cell near it and three in a row about 30 m away: someone
    flies out to the farthest (36.5 m), and that is the best split's makespan too, while the
    mean of the tours says only 19 m."""
    starts = clustered(2)
    cells = {(0, 0), (10, 0), (11, 0), (12, 0)}
    farthest = np.hypot(12.5 * CELL_M - CORNER[0], 0.5 * CELL_M - CORNER[1])
    assert lower_bound(cells, starts) == pytest.approx(farthest)
    assert best_makespan(cells, starts) == pytest.approx(farthest)
