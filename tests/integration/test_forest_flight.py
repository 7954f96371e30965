"""A drone flies through the default forest from the base to the far corner, planning on the
map that its own lidar builds as it flies (world, coordinator and agent over Zenoh)."""

from __future__ import annotations

import numpy as np

from agents.node import Outcome
from common.config import load_config
from common.layout import BASE_XY
from tests.integration.harness import fly_agents
from world.forest import generate_forest


def test_a_drone_crosses_the_default_forest_without_touching_a_trunk(make_bus, mission) -> None:
    cfg = load_config(None, {"name": mission, "drones": 1, "sim.max_sim_time_s": 120.0,
                             "sim.cmd_timeout_s": 5.0, "flight.time_limit_s": 110.0})
    forest_rng, _ = np.random.default_rng(cfg.seed).spawn(2)
    forest = generate_forest(cfg.forest, BASE_XY, forest_rng)
    far = (28.5, 28.5, 2.0)
    flight = fly_agents(cfg, make_bus, {"d1": far}, forest=forest, coordinator=True,
                        timeout_s=400.0)
    record = flight.world.perception.records["d1"]
    assert flight.outcomes["d1"] is Outcome.ARRIVED, flight.agents["d1"].flight.unreachable
    assert record.collisions == []
    assert record.min_clearance_m >= 0.15  # at least the drone's own radius (with rotors)
    nav = flight.agents["d1"].flight.navigator
    assert nav is not None and nav.plans  # it planned, and it got there
    assert flight.coordinator is not None and flight.coordinator.reports["d1"] > 100
