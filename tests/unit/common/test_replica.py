"""The one map replica: updates in sequence, gaps held or skipped, snapshots, bad input."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from common.grid import Cell, GridGeometry
from common.messages import MapSnapshot, MapUpdate
from common.replica import MapReplica

GEOMETRY = GridGeometry(2.0, 1.0, 0.5)  # 4 x 2 cells


def update(seq: int, cells: list[int], states: list[int]) -> MapUpdate:
    return MapUpdate("coordinator", seq, 1.0, np.asarray(cells, "<u4").tobytes(),
                     np.asarray(states, np.uint8).tobytes())


def snapshot(seq: int, states: list[int], shape: tuple[int, int] = (2, 4)) -> MapSnapshot:
    return MapSnapshot("coordinator", seq, shape[1], shape[0], 0.5,
                       zlib.compress(bytes(states)))


def test_updates_apply_in_sequence_and_say_when_an_occupied_cell_changed() -> None:
    replica = MapReplica(GEOMETRY)
    assert replica.apply(update(1, [0, 1], [Cell.FREE, Cell.FREE])) is False
    assert replica.apply(update(2, [1], [Cell.OCCUPIED])) is True
    assert replica.apply(update(3, [1], [Cell.FREE])) is True
    assert replica.apply(update(3, [2], [Cell.OCCUPIED])) is False  # a duplicate: ignored
    assert replica.seq == 3
    assert replica.grid[0].tolist() == [Cell.FREE, Cell.FREE, Cell.UNKNOWN, Cell.UNKNOWN]


def test_an_update_ahead_of_a_gap_waits_until_the_gap_is_filled() -> None:
    replica = MapReplica(GEOMETRY)
    replica.apply(update(1, [0], [Cell.FREE]))
    assert replica.apply(update(3, [5], [Cell.OCCUPIED])) is False
    assert replica.needs_snapshot and replica.seq == 1 and replica.states[5] == Cell.UNKNOWN
    assert replica.apply(update(2, [4], [Cell.FREE])) is True  # 2 then the waiting 3
    assert not replica.needs_snapshot and replica.seq == 3
    assert replica.grid[1, :2].tolist() == [Cell.FREE, Cell.OCCUPIED]


def test_a_snapshot_fills_a_gap_and_the_updates_after_it_apply() -> None:
    replica = MapReplica(GEOMETRY)
    replica.apply(update(5, [0], [Cell.OCCUPIED]))
    replica.apply(update(6, [1], [Cell.OCCUPIED]))
    assert replica.needs_snapshot
    replica.load(snapshot(4, [Cell.FREE] * 8))
    assert not replica.needs_snapshot and replica.seq == 6
    assert replica.states.tolist() == [Cell.OCCUPIED, Cell.OCCUPIED] + [Cell.FREE] * 6


def test_an_older_snapshot_changes_nothing() -> None:
    replica = MapReplica(GEOMETRY)
    replica.apply(update(1, [0], [Cell.OCCUPIED]))
    replica.load(snapshot(0, [Cell.FREE] * 8))
    assert replica.seq == 1 and replica.states[0] == Cell.OCCUPIED


def test_a_viewer_may_skip_a_gap_and_it_is_counted() -> None:
    replica = MapReplica(GEOMETRY)
    replica.apply(update(1, [0], [Cell.FREE]))
    replica.apply(update(4, [7], [Cell.OCCUPIED]))
    assert replica.skip_gap() is True
    assert replica.seq == 4 and replica.gaps_skipped == 1 and replica.states[7] == Cell.OCCUPIED


@pytest.mark.parametrize("bad", [
    update(1, [8], [Cell.FREE]),  # one past the last cell
    update(1, list(range(9)), [Cell.FREE] * 9),  # more cells than the map has
])
def test_an_update_outside_the_map_raises_and_changes_nothing(bad: MapUpdate) -> None:
    replica = MapReplica(GEOMETRY)
    with pytest.raises(ValueError, match="outside"):
        replica.apply(bad)
    assert replica.seq == 0 and (replica.states == Cell.UNKNOWN).all()


@pytest.mark.parametrize(("bad", "match"), [
    (snapshot(1, [Cell.FREE] * 8, shape=(4, 2)), "expected"),  # another grid
    (snapshot(1, [Cell.FREE] * 7), "7 states"),
    (snapshot(1, [Cell.FREE] * 7 + [9]), "not cell states"),
    (MapSnapshot("coordinator", 1, 4, 2, 0.5, b"not zlib"), "snapshot states"),
    (MapSnapshot("coordinator", 1, 4, 2, 0.5, zlib.compress(bytes(10**7))), "expected 8"),
])
def test_a_snapshot_that_does_not_fit_raises_and_changes_nothing(bad: MapSnapshot,
                                                                 match: str) -> None:
    replica = MapReplica(GEOMETRY)
    replica.apply(update(1, [0], [Cell.OCCUPIED]))
    with pytest.raises(ValueError, match=match):
        replica.load(bad)
    assert replica.seq == 1 and replica.states[0] == Cell.OCCUPIED
