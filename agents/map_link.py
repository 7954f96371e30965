"""The agent's replica of the coordinator's shared map, and the inflated map its flight uses.

A map update is checked when it arrives (it must fit the replica, and its ``seq`` the sim time)
and then held (``agents.inputs``) until a tick lets it in; one the coordinator's updates can no
longer bring (a gap) is made up by a snapshot asked of its queryable. The inflated grids are
updated from the replica (``common.inflation``: only around the cells that changed) at the
first tick after an occupied cell changed: with the map's updates at ``map.update_hz`` (5 Hz),
a trunk's side first seen blocks a path within one update.
(Rebuilding at most every 0.5 s let a scout follow a path 0.03 m past a trunk's side it had
just seen, into it: default mission, seed 6, d2.)
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

from agents.inputs import Inputs
from agents.validation import seq_problem
from common.bus import Bus
from common.config import MissionConfig
from common.grid import GridGeometry
from common.inflation import Inflation
from common.messages import MapSnapshot, MapUpdate
from common.occupancy import BlockedGrid
from common.replica import MapReplica


class MapLink:
    """The replica (``replica``) an agent keeps of the map over ``bus``. Updates wait in
    ``inputs``; ``note`` says when a wall-clock bound decided something (a snapshot asked for),
    and ``waiting`` wraps a wait on the bus (the heartbeat's, while the node runs)."""

    def __init__(self, cfg: MissionConfig, bus: Bus, inputs: Inputs, note: Callable[[str], None],
                 waiting: Callable[[], contextlib.AbstractContextManager[None]]) -> None:
        self.cfg = cfg
        self.bus = bus
        self.inputs = inputs
        self._note = note
        self._waiting = waiting
        self.replica = MapReplica(GridGeometry(cfg.forest.width_m, cfg.forest.height_m,
                                               cfg.map.resolution_m))
        self._dirty = True  # the inflated map must be (re)built from the replica
        inflation = cfg.planning.inflation_m
        self._inflation = Inflation(self.replica.geometry,
                                    (inflation, inflation + cfg.planning.slack_m))

    def file(self, update: MapUpdate, sim_time: float) -> None:
        """Check ``update`` as it arrives (``sim_time``: the newest state's [s]) and hold it
        until due; rejected (``map``) when it does not fit the replica."""
        with self._fitting():
            self.replica.check(update)
            self._check_seq(update.seq, sim_time)
            self.inputs.add(update)

    def apply(self, update: MapUpdate) -> None:
        """Apply an update that is due."""
        if self.replica.apply(update):
            self._dirty = True

    def sync(self, sim_time: float) -> None:
        """When the replica needs a snapshot (an update is missing for good), ask the
        coordinator's queryable for one (1 wall s at most) and load it."""
        if self.replica.needs_snapshot:
            self._note(f"map update {self.replica.seq + 1} missing: asked for a snapshot")
            with self._waiting():
                snapshot = self.bus.query(self.bus.keys.map_snapshot, MapSnapshot, timeout=1.0)
            if snapshot is not None:
                with self._fitting():
                    self._check_seq(snapshot.seq, sim_time)
                    self.replica.load(snapshot)
                    self.inputs.map_taken = max(self.inputs.map_taken, self.replica.seq)
                self._dirty = True

    def inflated(self) -> tuple[BlockedGrid, BlockedGrid] | None:
        """The grids to check paths on and to plan on (inflated by ``planning.inflation_m``,
        and by ``slack_m`` more), when the replica changed since the last; else None."""
        if not self._dirty:
            return None
        self._dirty = False
        check, plan = self._inflation.update(self.replica.states)
        return check, plan

    def _check_seq(self, seq: int, sim_time: float) -> None:
        problem = seq_problem(seq, self.cfg.map.update_hz, sim_time)
        if problem is not None:
            raise ValueError(problem)

    @contextlib.contextmanager
    def _fitting(self) -> Iterator[None]:
        """Reject (``map``) a well-formed message that does not fit the replica."""
        try:
            yield
        except ValueError as exc:
            self.bus.reject("map", self.bus.keys.map_update, str(exc))
