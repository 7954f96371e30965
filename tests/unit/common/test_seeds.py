"""The mission's random streams (``common.seeds``): one per purpose and per drone, so reseeding
or drawing from one leaves every other as it was."""

from __future__ import annotations

import numpy as np
import pytest

from common.config import ConfigError, load_config
from common.layout import BASE_XY
from common.seeds import forest_rng, planner_rng, sensor_rng
from world.forest import generate_forest, mission_forest

DRAWS = 64


def draws(rng: np.random.Generator) -> np.ndarray:
    return rng.random(DRAWS)


def test_the_planners_seed_changes_the_planners_alone() -> None:
    a = load_config(None, {"seed": 7})
    b = load_config(None, {"seed": 7, "planning.seed": 12345})
    fa, fb = mission_forest(a), mission_forest(b)
    assert np.array_equal(fa.trees, fb.trees) and np.array_equal(fa.persons, fb.persons)
    assert len(fa.trees) == a.forest.trees and len(fa.persons) == a.forest.persons == 1
    for d in a.all_drone_ids:
        assert np.array_equal(draws(sensor_rng(a, d)), draws(sensor_rng(b, d))), d
        assert not np.array_equal(draws(planner_rng(a, d)), draws(planner_rng(b, d))), d


def test_planning_seed_minus_one_is_the_missions_seed_and_reproducible() -> None:
    by_default = load_config(None, {"seed": 7})
    explicit = load_config(None, {"seed": 7, "planning.seed": 7})
    assert by_default.planning.seed == -1
    assert np.array_equal(draws(planner_rng(by_default, "d2")), draws(planner_rng(explicit, "d2")))
    other = load_config(None, {"seed": 8, "planning.seed": 7})  # pinned: the mission's moves on
    assert np.array_equal(draws(planner_rng(other, "d2")), draws(planner_rng(explicit, "d2")))
    assert not np.array_equal(draws(sensor_rng(other, "d2")), draws(sensor_rng(explicit, "d2")))


def test_a_drones_sensor_stream_does_not_depend_on_another_drones_draws() -> None:
    cfg = load_config(None, {"seed": 3})
    alone = draws(sensor_rng(cfg, "d1"))
    d1, d2 = sensor_rng(cfg, "d1"), sensor_rng(cfg, "d2")
    d2.normal(size=1000)  # d2 scans a lot first
    interleaved = []
    for _ in range(DRAWS):
        interleaved.append(d1.random())
        d2.random(7)
    assert np.array_equal(alone, np.array(interleaved))


def test_every_stream_differs_from_every_other() -> None:
    cfg = load_config(None, {"seed": 3, "drones": 3, "rescuers": 1})
    streams = [forest_rng(cfg)] + [
        f(cfg, d) for f in (sensor_rng, planner_rng) for d in cfg.all_drone_ids]
    firsts = {tuple(draws(s)) for s in streams}
    assert len(firsts) == len(streams) == 9


def test_a_rescue_drones_streams_do_not_move_when_a_scout_is_added() -> None:
    three, four = (load_config(None, {"seed": 3, "drones": n}) for n in (3, 4))
    for f in (sensor_rng, planner_rng):
        assert np.array_equal(draws(f(three, "r1")), draws(f(four, "r1")))
        assert np.array_equal(draws(f(three, "d3")), draws(f(four, "d3")))


def test_a_drone_the_mission_does_not_fly_has_no_stream() -> None:
    with pytest.raises(ValueError, match="'d9' is not a drone of this mission"):
        sensor_rng(load_config(), "d9")


def test_different_mission_seeds_give_different_forests() -> None:
    forests = [mission_forest(load_config(None, {"seed": s})) for s in (0, 1, 2)]
    for i, a in enumerate(forests):
        for b in forests[i + 1:]:
            assert not np.array_equal(a.trees, b.trees)
            assert not np.array_equal(a.persons, b.persons)
    again = mission_forest(load_config(None, {"seed": 1}))
    assert np.array_equal(again.trees, forests[1].trees)
    assert np.array_equal(again.persons, forests[1].persons)


@pytest.mark.parametrize("seed", [0, 1, 7, 2**32 - 1])
def test_each_seeds_forest_is_the_one_it_was_before_the_streams_were_split(seed: int) -> None:
    """From the first child of ``default_rng(seed)``, as when the world's streams were two."""
    cfg = load_config(None, {"seed": seed})
    before = generate_forest(cfg.forest, BASE_XY, np.random.default_rng(seed).spawn(2)[0])
    now = mission_forest(cfg)
    assert np.array_equal(now.trees, before.trees) and np.array_equal(now.persons, before.persons)


@pytest.mark.parametrize(("value", "message"), [
    (-2, "planning.seed: -2 is outside the allowed range -1..4294967295"),
    (1.5, "planning.seed: expected an integer, got 1.5"),
])
def test_a_bad_planning_seed_names_the_field(value: float, message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace(".", r"\.")):
        load_config(None, {"planning.seed": value})
