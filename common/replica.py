"""An agent's copy of the shared map, kept from the coordinator's updates and snapshots."""

from __future__ import annotations

import zlib

import numpy as np

from common.grid import Cell, GridGeometry
from common.messages import MapSnapshot, MapUpdate


class MapReplica:
    """Cell states over ``geometry``; applies updates in sequence, asks for a snapshot on a gap."""

    def __init__(self, geometry: GridGeometry) -> None:
        self.geometry = geometry
        self.states = np.full(geometry.size, Cell.UNKNOWN, np.uint8)
        self.seq = 0
        self._pending: dict[int, MapUpdate] = {}

    @property
    def needs_snapshot(self) -> bool:
        """True when updates were missed (joined late, or restarted)."""
        return bool(self._pending) and min(self._pending) > self.seq + 1

    def apply(self, update: MapUpdate) -> bool:
        """Apply ``update`` (and any waiting behind it) if it is the next in sequence; keep it
        for later if it is ahead. Return True when a cell became or stopped being occupied
        (what the inflated map depends on)."""
        if update.seq <= self.seq:
            return False
        self._pending[update.seq] = update
        changed = False
        while self.seq + 1 in self._pending:
            nxt = self._pending.pop(self.seq + 1)
            cells = nxt.cell_array
            if len(cells) and int(cells.max()) >= self.geometry.size:
                raise ValueError(f"map update {nxt.seq} names cell {int(cells.max())} outside "
                                 f"the {self.geometry.size} cells of this map")
            new = nxt.state_array
            old = self.states[cells]
            changed |= bool(np.any((old == Cell.OCCUPIED) != (new == Cell.OCCUPIED)))
            self.states[cells] = new
            self.seq = nxt.seq
        return changed

    def load(self, snapshot: MapSnapshot) -> None:
        """Replace the map with ``snapshot`` and apply the updates that came after it."""
        if (snapshot.ny, snapshot.nx) != self.geometry.shape:
            raise ValueError(f"snapshot of {snapshot.ny} x {snapshot.nx} cells, expected "
                             f"{self.geometry.shape}")
        states = np.frombuffer(zlib.decompress(snapshot.states), np.uint8)
        if states.size != self.geometry.size or (states.size and states.max() > Cell.OCCUPIED):
            raise ValueError("snapshot states do not fit this map")
        if snapshot.seq >= self.seq:
            self.states = states.copy()
            self.seq = snapshot.seq
        for seq in [s for s in self._pending if s <= self.seq]:
            del self._pending[seq]
        if self._pending:
            self.apply(self._pending.pop(min(self._pending)))
