"""The shadows of mapped obstacles: unknown ground near them, where goals are not placed."""

from __future__ import annotations

import numpy as np

from common.grid import Cell, GridGeometry
from common.occupancy import blocked_grids, nearest_free, shadow_test
from common.shadow import Shadow, out_of_shadow

RES = 0.1
SHADOW = Shadow(extent_m=0.7, clear_m=0.35)


def _face_seen_from_the_south() -> np.ndarray:
    """A 6 m x 6 m map: the ground south of y = 3 m seen free, an occupied row of cells along
    y = 3.05 m from x = 2.7 to 3.3 m (a trunk's south face), the rest unknown."""
    states = np.full((60, 60), Cell.UNKNOWN, np.uint8)
    states[:30, :] = Cell.FREE
    states[30, 27:34] = Cell.OCCUPIED
    return states


def test_unknown_ground_near_a_mapped_face_is_shadow_and_seen_ground_is_not() -> None:
    clear = out_of_shadow(_face_seen_from_the_south(), RES, slice(0, 60), slice(0, 60), SHADOW)
    assert not clear[33, 30]  # just behind the face: maybe inside the trunk
    assert not clear[30 + 7 + 4, 30]  # 0.7 m behind, and 0.35 m beyond that plus the cell's
    assert clear[30 + 7 + 5, 30]  # ... extent: clear
    assert not clear[27, 30]  # seen, but 0.4 m from unknown ground behind the face
    assert clear[26, 30]  # seen, 0.5 m from it
    assert clear[45, 55]  # unknown, but far from anything mapped


def test_a_map_without_occupied_cells_or_unknown_ground_has_no_shadow() -> None:
    empty = np.full((20, 20), Cell.UNKNOWN, np.uint8)
    assert out_of_shadow(empty, RES, slice(0, 20), slice(0, 20), SHADOW).all()
    seen = np.full((20, 20), Cell.FREE, np.uint8)
    seen[10, 10] = Cell.OCCUPIED
    assert out_of_shadow(seen, RES, slice(0, 20), slice(0, 20), SHADOW).all()


def test_a_window_judges_its_cells_as_the_whole_map_does() -> None:
    states = _face_seen_from_the_south()
    whole = out_of_shadow(states, RES, slice(0, 60), slice(0, 60), SHADOW)
    window = out_of_shadow(states, RES, slice(25, 45), slice(20, 31), SHADOW)
    assert (window == whole[25:45, 20:31]).all()


def test_nearest_free_and_the_shadow_test_keep_goals_out_of_the_shadow() -> None:
    geometry = GridGeometry(6.0, 6.0, RES)
    (grid,) = blocked_grids(geometry, _face_seen_from_the_south(), (0.25,))
    behind = (3.0, 3.6)  # free on the map and out of its reach, but in the face's shadow
    assert not grid.blocked(*behind) and nearest_free(grid, *behind, 1.5) == behind
    moved = nearest_free(grid, *behind, 1.5, 0.0, SHADOW)
    assert moved is not None and moved != behind
    test = shadow_test(grid, *behind, 1.5, SHADOW)
    assert not test(*behind) and test(*moved)
    assert nearest_free(grid, 3.0, 1.5, 1.5, 0.0, SHADOW) == (3.0, 1.5)  # seen, far: kept
    assert nearest_free(grid, *behind, 0.2, 0.0, SHADOW) is None  # no clear ground so near
    no_map = grid.window(0.0, 0.0, 6.0, 6.0)
    assert nearest_free(type(grid)(**{**no_map.__dict__, "states": b""}), *behind, 1.5, 0.0,
                        SHADOW) == behind  # without the map's states there is no shadow
