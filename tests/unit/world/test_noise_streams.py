"""Each drone's sensor noise has its own stream: what one drone scans and sees shifts no other
drone's lidar or detector noise."""

from __future__ import annotations

import numpy as np

from common.config import MissionConfig, load_config
from world.forest import Forest
from world.perception import Perception
from world.physics import Physics

CFG = load_config(None, {"drones": 2, "rescuers": 0, "seed": 4})
AT = [(5.0, 5.0, 3.0), (5.0, 15.0, 3.0)]  # d1 and d2, each 3 m from a trunk, a person below
FOREST = Forest(20.0, 20.0, np.array([[8.0, 5.0, 0.3], [8.0, 15.0, 0.3]]),
                np.array([[5.5, 5.0], [5.5, 15.0]]), 8.0)


def d1_senses(d2_turns: int, cfg: MissionConfig = CFG,
              rngs: np.random.Generator | None = None) -> tuple[np.ndarray, tuple]:
    """d1's lidar ranges and its sighting's offset after ``d2_turns`` scans and sightings of d2."""
    with Physics(cfg.drone, cfg.sim.physics_hz, AT) as physics:
        physics.add_forest(FOREST.trees, FOREST.tree_height_m, FOREST.persons)
        perception = Perception(cfg, physics, FOREST, ["d1", "d2"], rngs)
        d1, d2 = physics.state(0), physics.state(1)
        for _ in range(d2_turns):
            perception._scan(1, 0, 0.0, d2)
            assert len(perception._sightings(1, 0, 0.0, d2)) == 1
        scan = perception._scan(0, 0, 0.0, d1)
        (seen,) = perception._sightings(0, 0, 0.0, d1)
        return scan.range_array, seen.offset


def test_d1s_noise_does_not_depend_on_how_much_d2_sensed() -> None:
    ranges, offset = d1_senses(0)
    hits = ranges < CFG.sensors.lidar_range_m
    assert hits.sum() >= 3  # the trunk ahead: noisy ranges to compare
    for turns in (1, 5):
        again, offset_again = d1_senses(turns)
        assert np.array_equal(ranges, again) and offset == offset_again, turns


def test_d1s_noise_is_its_missions_own() -> None:
    """The comparison above can fail: another mission seed gives d1 other noise."""
    ranges, offset = d1_senses(0)
    other, offset_other = d1_senses(0, load_config(None, {"drones": 2, "rescuers": 0,
                                                          "seed": 5}))
    assert not np.array_equal(ranges, other) and offset != offset_other


def test_one_generator_is_split_into_a_stream_per_drone() -> None:
    ranges, offset = d1_senses(0, rngs=np.random.default_rng(9))
    again, offset_again = d1_senses(4, rngs=np.random.default_rng(9))
    assert np.array_equal(ranges, again) and offset == offset_again
