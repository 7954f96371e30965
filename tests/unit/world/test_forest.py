from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from common.config import ConfigError, ForestConfig, load_config
from common.layout import BASE_XY
from world.forest import generate_forest


def forest(seed: int, cfg: ForestConfig | None = None):
    return generate_forest(cfg or load_config().forest, BASE_XY, np.random.default_rng(seed))


def test_the_same_seed_gives_the_same_forest_and_another_seed_another() -> None:
    a, b, c = forest(3), forest(3), forest(4)
    assert np.array_equal(a.trees, b.trees) and np.array_equal(a.persons, b.persons)
    assert not np.array_equal(a.trees, c.trees)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_forests_keep_their_spacing_clearances_and_persons_clear_of_trunks(seed: int) -> None:
    cfg = load_config().forest
    f = forest(seed, cfg)
    assert len(f.trees) == cfg.trees and len(f.persons) == cfg.persons
    x, y, r = f.trees.T
    assert np.all((x - r >= 0) & (x + r <= cfg.width_m) & (y - r >= 0) & (y + r <= cfg.height_m))
    assert np.all((r >= cfg.radius_min_m) & (r <= cfg.radius_max_m))
    gap = np.hypot(x[:, None] - x, y[:, None] - y) - r[:, None] - r
    np.fill_diagonal(gap, np.inf)
    assert gap.min() >= cfg.min_spacing_m - 1e-9
    assert np.all(np.hypot(x - BASE_XY[0], y - BASE_XY[1]) - r >= cfg.launch_clearance_m)
    for px, py in f.persons:
        assert np.min(np.hypot(x - px, y - py) - r) >= cfg.person_clearance_m


def test_an_impossible_forest_names_the_field() -> None:
    cfg = ForestConfig(width_m=5, height_m=5, trees=500)
    with pytest.raises(ConfigError, match=r"forest\.trees"):
        forest(0, cfg)


def test_a_person_can_be_placed_and_ringed_by_trunks_no_drone_fits_between() -> None:
    cfg = load_config(None, {"forest.person_x_m": 9.0, "forest.person_y_m": 7.0,
                             "forest.enclose_first_person": True, "forest.width_m": 15.0,
                             "forest.height_m": 15.0, "forest.trees": 40}).forest
    ringed = forest(3, cfg)
    assert ringed.persons[0].tolist() == [9.0, 7.0] and len(ringed.trees) > 40
    d = np.hypot(*(ringed.trees[:, :2] - [9.0, 7.0]).T)
    ring = ringed.trees[np.isclose(d, 2.0)]
    angles = np.sort(np.arctan2(ring[:, 1] - 7.0, ring[:, 0] - 9.0))
    gaps = 2.0 * np.diff(np.concatenate([angles, angles[:1] + 2 * np.pi])) - 2 * ring[0, 2]
    assert gaps.max() < 2 * 0.25 + 0.01  # closed to a drone inflated by 0.25 m
    others = ringed.trees[~np.isclose(d, 2.0)]
    assert (np.hypot(*(others[:, :2] - [9.0, 7.0]).T) - others[:, 2] > 2.2).all()
