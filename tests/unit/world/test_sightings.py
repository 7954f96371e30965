"""The person detector in PyBullet: a person in the cone with a clear line of sight is seen,
with the offset in the drone's heading frame; one behind a trunk is not."""

from __future__ import annotations

import numpy as np
import pytest

from common.config import load_config
from world.forest import Forest
from world.perception import Perception
from world.physics import Physics

CFG = load_config(overrides={"drones": 1, "rescuers": 0, "sensors.detector_noise_m": 0.0})
PERSON = (6.62, 10.65)
FOREST = Forest(20.0, 20.0, np.array([[6.3, 10.65, 0.1]]), np.array([PERSON]), 8.0)


def sightings(at: tuple[float, float, float]) -> list:
    with Physics(CFG.drone, 240, [at]) as physics:
        physics.add_forest(FOREST.trees, 8.0, FOREST.persons)
        perception = Perception(CFG, physics, FOREST, ["d1"], np.random.default_rng(0))
        return perception._sightings(0, 0, 0.0, physics.state(0))


def test_a_person_below_is_seen_where_it_lies() -> None:
    (seen,) = sightings((6.9, 10.65, 3.0))
    assert seen.offset == pytest.approx((PERSON[0] - 6.9, 0.0, 0.25 - 3.0), abs=1e-6)


@pytest.mark.parametrize("at", [(5.0, 10.65, 3.0), (6.0, 10.65, 1.0), (12.0, 10.65, 3.0)])
def test_a_person_behind_a_trunk_or_outside_the_cone_is_not_seen(at) -> None:
    assert sightings(at) == []
