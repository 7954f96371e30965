"""A copy of the shared map kept from the coordinator's updates and snapshots: the one replica
that agents, the dashboard and the post-mission log all use. Pure numpy.

Updates apply in sequence; one that arrives ahead of a gap waits until the gap is filled, by the
missing update or by a snapshot. A reader that cannot wait for a snapshot (a viewer) may
``skip_gap`` instead. Whatever does not fit this map raises ``ValueError`` and changes nothing.
"""

from __future__ import annotations

import zlib

import numpy as np

from common.grid import Cell, GridGeometry
from common.messages import MapSnapshot, MapUpdate


class MapReplica:
    """Cell states (``Cell`` values, flat, row-major over ``geometry``) and the sequence number of
    the last update applied."""

    def __init__(self, geometry: GridGeometry) -> None:
        self.geometry = geometry
        self.states = np.full(geometry.size, Cell.UNKNOWN, np.uint8)
        self.seq = 0
        self.gaps_skipped = 0
        self._pending: dict[int, MapUpdate] = {}

    @property
    def grid(self) -> np.ndarray:
        """The states as a (ny, nx) view."""
        return self.states.reshape(self.geometry.shape)

    @property
    def needs_snapshot(self) -> bool:
        """True when updates were missed (joined late, or restarted)."""
        return bool(self._pending) and min(self._pending) > self.seq + 1

    def check(self, update: MapUpdate) -> None:
        """Raise ``ValueError`` when ``update`` names a cell outside this map."""
        cells = update.cell_array
        size = self.geometry.size
        if len(cells) > size or (len(cells) and int(cells.max()) >= size):
            raise ValueError(f"map update {update.seq} names cells outside the {size} of this "
                             "map")

    def apply(self, update: MapUpdate) -> bool:
        """Apply ``update`` (and any waiting behind it) if it is the next in sequence; keep it
        for later if it is ahead. Return True when a cell became or stopped being occupied
        (what the inflated map depends on)."""
        self.check(update)
        if update.seq <= self.seq:
            return False
        self._pending[update.seq] = update
        changed = False
        while self.seq + 1 in self._pending:
            changed |= self._write(self._pending.pop(self.seq + 1))
        return changed

    def skip_gap(self) -> bool:
        """Apply every waiting update in order as if none were missing (for a viewer with no
        snapshot at hand). Return True when an occupied cell changed."""
        changed = False
        for seq in sorted(self._pending):
            self.gaps_skipped += seq > self.seq + 1
            changed |= self._write(self._pending.pop(seq))
        return changed

    def load(self, snapshot: MapSnapshot) -> None:
        """Replace the map with ``snapshot`` (unless it is older than what is held) and apply
        the updates that came after it."""
        if (snapshot.ny, snapshot.nx) != self.geometry.shape:
            raise ValueError(f"snapshot of {snapshot.ny} x {snapshot.nx} cells, expected "
                             f"{self.geometry.shape}")
        states = snapshot_states(snapshot, self.geometry.size)
        if snapshot.seq >= self.seq:
            self.states = states
            self.seq = snapshot.seq
        for seq in [s for s in self._pending if s <= self.seq]:
            del self._pending[seq]
        while self.seq + 1 in self._pending:
            self._write(self._pending.pop(self.seq + 1))

    def _write(self, update: MapUpdate) -> bool:
        cells, new = update.cell_array, update.state_array
        old = self.states[cells]
        self.states[cells] = new
        self.seq = update.seq
        return bool(np.any((old == Cell.OCCUPIED) != (new == Cell.OCCUPIED)))


def snapshot_states(snapshot: MapSnapshot, size: int) -> np.ndarray:
    """The ``size`` cell states a snapshot holds, inflated no further than ``size`` bytes (a
    zip bomb costs nothing); ``ValueError`` when they are not ``size`` valid states."""
    try:
        raw = zlib.decompressobj().decompress(snapshot.states, size + 1)
    except zlib.error as exc:
        raise ValueError(f"snapshot states: {exc}") from None
    states = np.frombuffer(raw, np.uint8)
    if states.size != size:
        raise ValueError(f"snapshot of {states.size} states, expected {size}")
    if states.size and int(states.max()) > Cell.OCCUPIED:
        raise ValueError("snapshot states are not cell states")
    return states.copy()
