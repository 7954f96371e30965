from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from common.config import MapConfig
from common.grid import Cell, GridGeometry
from coordinator.mapping import OccupancyGrid, trace_beams

GEOMETRY = GridGeometry(20.0, 20.0, 0.1)


def sweep_of_trunk(origin, trunk, n=90, rng=None):
    """Beam ends of a sweep from ``origin`` that sees one trunk (x, y, r): hits on its skin,
    max-range ends elsewhere."""
    ox, oy = origin
    angles = np.linspace(-np.pi, np.pi, n, endpoint=False)
    d = np.column_stack([np.cos(angles), np.sin(angles)])
    rel = np.array(trunk[:2]) - origin
    b = d @ rel
    c = rel @ rel - trunk[2] ** 2
    disc = b * b - c
    t = np.where(disc >= 0, b - np.sqrt(np.maximum(disc, 0)), 8.0)
    hit = (disc >= 0) & (t > 0) & (t < 8.0)
    t = np.where(hit, t, 8.0)
    if rng is not None:
        t = t + np.where(hit, rng.normal(0, 0.01, n), 0)
    return np.column_stack([ox + t * d[:, 0], oy + t * d[:, 1]]), hit


def merged(reports, order) -> OccupancyGrid:
    grid = OccupancyGrid(GEOMETRY, MapConfig())
    for k in order:
        origin, ends, hits = reports[k]
        grid.integrate(*trace_beams(GEOMETRY, origin, ends, hits))
    return grid


@settings(max_examples=20, deadline=None)
@given(st.randoms(use_true_random=False))
def test_the_map_does_not_depend_on_the_order_of_reports(random) -> None:
    rng = np.random.default_rng(random.randint(0, 10**6))
    reports = []
    for _ in range(6):
        origin = rng.uniform(2, 18, 2)
        ends, hits = sweep_of_trunk(origin, (10.0, 10.0, 0.3), rng=rng)
        reports.append((origin, ends, hits))
    order = list(range(len(reports)))
    shuffled = order[:]
    random.shuffle(shuffled)
    a, b = merged(reports, order), merged(reports, shuffled)
    assert np.array_equal(a.hits, b.hits) and np.array_equal(a.misses, b.misses)
    assert np.array_equal(a.states(), b.states())


def test_two_drones_seeing_one_trunk_give_one_obstacle() -> None:
    rng = np.random.default_rng(1)
    trunk = (10.0, 10.0, 0.3)
    reports = [(np.array(o), *sweep_of_trunk(np.array(o), trunk, n=360, rng=rng))
               for o in ((6.0, 10.0), (13.0, 12.0)) for _ in range(3)]
    states = merged(reports, range(len(reports))).states().reshape(GEOMETRY.shape)
    labels, count = ndimage.label(states == Cell.OCCUPIED, structure=np.ones((3, 3)))
    assert count == 1
    centres = GEOMETRY.centers(np.flatnonzero(labels.ravel()))
    assert np.all(np.abs(np.hypot(*(centres - trunk[:2]).T) - trunk[2]) < 0.2)


def test_cells_along_a_beam_become_free_and_the_hit_cell_occupied() -> None:
    grid = OccupancyGrid(GEOMETRY, MapConfig())
    for _ in range(2):
        grid.integrate(*trace_beams(GEOMETRY, (2.0, 2.05), np.array([[6.0, 2.05]]), [True]))
    states = grid.states()
    along = GEOMETRY.index_of(np.column_stack([np.arange(2.0, 5.9, 0.1), np.full(39, 2.05)]))
    assert np.all(states[along] == Cell.FREE)
    assert states[GEOMETRY.index_of([[6.0, 2.05]])[0]] == Cell.OCCUPIED
    assert np.count_nonzero(states == Cell.UNKNOWN) == GEOMETRY.size - len(along) - 2


def test_beams_leaving_the_area_only_touch_cells_inside_it() -> None:
    hit, passed = trace_beams(GEOMETRY, (1.0, 1.0), np.array([[-5.0, 1.0], [25.0, 25.0]]),
                              [True, False])
    assert len(hit) == 0 and np.all((passed >= 0) & (passed < GEOMETRY.size))
