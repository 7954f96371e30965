"""A drone flown past known trunks builds the shared map: world, agent and coordinator, each
with its own Zenoh session, in lockstep."""

from __future__ import annotations

import numpy as np

from common.config import load_config
from common.grid import Cell
from common.messages import MapUpdate
from common.replica import MapReplica
from tests.integration.harness import fly_agents
from world.forest import Forest

TRUNKS = np.array([[4.5, 2.5, 0.3], [3.0, 5.0, 0.3], [7.0, 5.5, 0.25], [9.5, 7.0, 0.2]])


def test_a_flight_past_trunks_maps_them_occupied_and_the_beams_free(make_bus, mission) -> None:
    cfg = load_config(None, {"name": mission, "drones": 1, "sim.max_sim_time_s": 16.0,
                             "flight.hold_s": 60.0, "sim.cmd_timeout_s": 5.0,
                             "forest.width_m": 12.0, "forest.height_m": 12.0})
    forest = Forest(12.0, 12.0, TRUNKS, np.zeros((0, 2)), 8.0)
    listener = make_bus("listener")
    updates: list[MapUpdate] = []
    listener.subscribe(listener.keys.map_update, MapUpdate, lambda _k, u: updates.append(u))
    flight = fly_agents(cfg, make_bus, {"d1": (8.0, 8.0, 1.5)}, forest=forest,
                        coordinator=True)
    coord = flight.coordinator
    assert coord is not None and coord.reports["d1"] > 50
    assert not flight.world.perception.records["d1"].collisions
    states = coord.grid.states()
    centres = coord.state.map.geometry.centers(np.flatnonzero(states == Cell.OCCUPIED))
    gap = np.hypot(centres[:, 0, None] - TRUNKS[:, 0], centres[:, 1, None] - TRUNKS[:, 1])
    gap -= TRUNKS[:, 2]
    assert np.all(gap.min(axis=1) < 0.2)  # every occupied cell is on a trunk's skin
    for x, y, r in TRUNKS:  # and every trunk is in the map
        assert np.any(np.abs(np.hypot(centres[:, 0] - x, centres[:, 1] - y) - r) < 0.15)
    path = np.column_stack([np.linspace(2.0, 7.5, 40), np.linspace(2.0, 7.5, 40)])
    shared = coord.state.map
    assert np.all(states[shared.geometry.index_of(path)] == Cell.FREE)  # the beams' free space
    agent = flight.agents["d1"]
    # the agent took every update the coordinator's ticks let in before the world stopped
    # (the last ticks' act at frames the world no longer flew)
    assert 1 <= agent.map.seq == agent.inputs.map_seq <= coord.state.map.seq
    shared_then = MapReplica(shared.geometry)
    for update in sorted(updates, key=lambda u: u.seq):
        if update.seq <= agent.map.seq:
            shared_then.apply(update)
    assert shared_then.seq == agent.map.seq
    assert np.array_equal(agent.map.states, shared_then.states)
