"""The ground seen by the detectors: footprint, trunks, line of sight, overlap, summaries."""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.config import SensorConfig
from world.coverage import GroundCoverage
from world.forest import Forest
from world.sensors import in_detector_view

SENSORS = SensorConfig(detector_half_angle_deg=45.0, detector_range_m=8.0)
RES = 0.25


def coverage(trees=(), width=30.0, height=30.0, res=RES, ids=("d1", "d2"),
             tree_height=8.0, sensors=SENSORS) -> GroundCoverage:
    forest = Forest(width, height, np.array(trees, float).reshape(-1, 3), np.zeros((0, 2)),
                    tree_height)
    return GroundCoverage(forest, sensors, res, ids)


def cell_of(cov: GroundCoverage, x: float, y: float) -> tuple[int, int]:
    return int(y // cov.resolution), int(x // cov.resolution)


def test_over_open_ground_a_drone_sees_a_disc_of_radius_h_tan_half_angle() -> None:
    for h, half_angle in ((2.5, 45.0), (4.0, 30.0)):
        sensors = SensorConfig(detector_half_angle_deg=half_angle, detector_range_m=8.0)
        cov = coverage(sensors=sensors)
        cov.update(0, (15.1, 14.9, h))
        r = h * math.tan(math.radians(half_angle))
        seen = cov.results()["seen_area_m2"]
        assert abs(seen - math.pi * r * r) < 0.03 * math.pi * r * r
        iy, ix = np.nonzero(cov.seen_mask())
        distance = np.hypot(cov.xc[ix] - 15.1, cov.yc[iy] - 14.9)
        assert distance.max() <= r + 1e-9  # nothing outside the cone


def test_over_open_ground_the_footprint_is_exactly_in_detector_view() -> None:
    rng = np.random.default_rng(3)
    for half_angle, reach in ((45.0, 8.0), (30.0, 3.0), (70.0, 5.0)):
        sensors = SensorConfig(detector_half_angle_deg=half_angle, detector_range_m=reach)
        cov = coverage(width=12.0, height=12.0, sensors=sensors)
        gx, gy = np.meshgrid(cov.xc, cov.yc)  # (ny, nx), like the raster
        ground = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
        for x, y, z in zip(rng.uniform(-1, 13, 20), rng.uniform(-1, 13, 20),
                           rng.uniform(0.1, 6.0, 20)):
            jj, ii = cov.visible((x, y, z))
            mask = np.zeros((cov.ny, cov.nx), dtype=bool)
            mask[jj, ii] = True
            expected = in_detector_view(np.array([x, y, z]), ground, sensors)
            assert np.array_equal(mask.ravel(), expected)


def test_the_detector_range_limits_the_footprint() -> None:
    sensors = SensorConfig(detector_half_angle_deg=60.0, detector_range_m=5.0)
    cov = coverage(sensors=sensors)
    cov.update(0, (15.0, 15.0, 4.0))  # cone radius 6.9 m, but the range allows only 3 m
    assert abs(cov.results()["seen_area_m2"] - math.pi * 9.0) < 0.03 * math.pi * 9.0
    cov.update(1, (5.0, 5.0, 6.0))  # the ground is out of range
    assert not cov.seen_mask(1).any()


def test_nothing_is_seen_from_on_or_below_the_ground() -> None:
    cov = coverage()
    assert cov.update(0, (15.0, 15.0, 0.0)) == 0
    assert cov.update(0, (15.0, 15.0, -1.0)) == 0
    assert not cov.seen_mask().any()


def test_points_under_a_trunk_never_count() -> None:
    trunk = (15.0, 15.0, 0.4)
    cov = coverage([trunk])
    under = np.hypot(cov.xc[None, :] - 15.0, cov.yc[:, None] - 15.0) <= 0.4
    assert under.sum() > 5
    assert not cov.free[under].any() and cov.free[~under].all()
    for x, y in ((15.0, 15.0), (15.5, 15.0), (14.0, 16.0)):  # right above and beside it
        cov.update(0, (x, y, 9.0 if (x, y) == (15.0, 15.0) else 3.0))
    assert cov.seen_mask().any()
    assert not cov.seen_mask()[under].any()
    free_area = cov.results()["free_area_m2"]
    assert free_area == pytest.approx((cov.nx * cov.ny - under.sum()) * RES * RES)


def test_a_trunk_between_the_drone_and_a_point_hides_it() -> None:
    trunk = (16.0, 15.0, 0.3)
    cov = coverage([trunk])
    cov.update(0, (15.0, 15.0, 2.5))  # footprint radius 2.5 m, the trunk 1 m east
    seen = cov.seen_mask()
    behind = cell_of(cov, 17.1, 15.1)  # right behind the trunk as seen from the drone
    beside = cell_of(cov, 16.1, 16.1)  # beside the trunk, as far from the drone
    in_front = cell_of(cov, 15.6, 15.1)  # between the drone and the trunk
    assert not seen[behind]
    assert seen[beside] and seen[in_front]
    # the shadow is the wedge behind the trunk: check it against a plain geometric test
    iy, ix = np.nonzero(cov.free & (np.hypot(cov.xc[None, :] - 15.0,
                                             cov.yc[:, None] - 15.0) <= 2.5))
    px, py = cov.xc[ix] - 15.0, cov.yc[iy] - 15.0
    bearing = np.arctan2(py, px)
    half_width = math.asin(0.3 / 1.0)
    shadowed = (np.abs(bearing) < half_width - 0.01) & (np.hypot(px, py) > 1.3)
    lit = (np.abs(bearing) > half_width + 0.01) | (np.hypot(px, py) < 0.69)
    assert not seen[iy[shadowed], ix[shadowed]].any()
    assert seen[iy[lit], ix[lit]].all()


def test_a_drone_above_the_crowns_sees_over_a_trunk_near_its_footprint_edge() -> None:
    # from 6 m up with 4 m trunks the ray to a point 4 m away only passes under the crowns in
    # its last two thirds: a trunk 0.8 m from the drone is passed above, one 3.5 m away is not
    sensors = SensorConfig(detector_half_angle_deg=45.0, detector_range_m=10.0)
    cov = coverage([(15.8, 15.0, 0.3), (15.0, 18.5, 0.3)], tree_height=4.0, sensors=sensors)
    cov.update(0, (15.0, 15.0, 6.0))
    seen = cov.seen_mask()
    assert seen[cell_of(cov, 19.1, 15.1)]  # behind the near trunk
    assert not seen[cell_of(cov, 15.1, 19.1)]  # behind the far trunk


def test_two_drones_over_the_same_spot_overlap_far_apart_they_do_not() -> None:
    cov = coverage()
    cov.update(0, (10.0, 10.0, 2.0))
    cov.update(1, (10.0, 10.0, 2.0))
    res = cov.results()
    assert res["overlap_area_m2"] == res["seen_area_m2"] > 0
    assert res["drones"]["d1"]["seen_area_m2"] == res["drones"]["d2"]["seen_area_m2"]
    far = coverage()
    far.update(0, (5.0, 5.0, 2.0))
    far.update(1, (20.0, 20.0, 2.0))
    res = far.results()
    assert res["overlap_area_m2"] == 0.0
    assert res["seen_area_m2"] == pytest.approx(
        res["drones"]["d1"]["seen_area_m2"] + res["drones"]["d2"]["seen_area_m2"])


def test_a_straight_pass_sweeps_a_band_of_width_twice_the_altitude() -> None:
    h = 2.0
    cov = coverage(width=40.0, height=10.0, ids=("d1",))
    for x in np.arange(2.0, 38.01, 0.2):  # 1 m/s at 5 Hz would be 0.2 m apart
        cov.update(0, (x, 5.0, h))
    seen = cov.seen_mask()
    middle = seen[:, cov.nx // 4: 3 * cov.nx // 4]  # away from the pass's round ends
    widths = middle.sum(axis=0) * RES
    assert np.all(np.abs(widths - 2 * h) <= RES + 1e-9)
    length = 36.0 + 2 * h  # the band plus its two half-disc ends
    expected = 36.0 * 2 * h + math.pi * h * h
    assert abs(cov.results()["seen_area_m2"] - expected) < 0.03 * expected
    assert seen.sum(axis=1).max() * RES <= length + RES


def test_results_agree_with_the_mask() -> None:
    cov = coverage([(12.0, 12.0, 0.3), (13.0, 11.0, 0.2)], ids=("a", "b", "c"))
    cov.update(0, (12.5, 12.5, 2.0))
    cov.update(2, (13.5, 12.0, 3.0))
    res = cov.results()
    cell = RES * RES
    m = cov.seen_by
    bits = np.array([[bin(int(v)).count("1") for v in row] for row in m])
    assert res["resolution_m"] == RES
    assert res["free_area_m2"] == pytest.approx(cov.free.sum() * cell)
    assert res["seen_area_m2"] == pytest.approx((bits > 0).sum() * cell)
    assert res["overlap_area_m2"] == pytest.approx((bits > 1).sum() * cell)
    assert 0 < res["overlap_area_m2"] < res["seen_area_m2"]
    assert res["seen_fraction"] == pytest.approx(res["seen_area_m2"] / res["free_area_m2"],
                                                 abs=1e-6)
    assert res["drones"]["b"]["seen_area_m2"] == 0.0
    for name, i in (("a", 0), ("c", 2)):
        own = ((m >> np.uint64(i)) & np.uint64(1)).astype(bool)
        assert res["drones"][name]["seen_area_m2"] == pytest.approx(own.sum() * cell)
    assert not (m[~cov.free]).any()


def test_the_highest_drone_index_uses_the_top_bit() -> None:
    cov = coverage(ids=tuple(f"d{i}" for i in range(64)))
    cov.update(63, (5.0, 5.0, 2.0))
    cov.update(0, (5.0, 5.0, 2.0))
    res = cov.results()
    assert res["drones"]["d63"]["seen_area_m2"] == res["drones"]["d0"]["seen_area_m2"] > 0
    assert res["overlap_area_m2"] == res["seen_area_m2"]
    with pytest.raises(ValueError):
        cov.update(64, (5.0, 5.0, 2.0))


def test_save_round_trips(tmp_path) -> None:
    cov = coverage([(12.0, 12.0, 0.3)])
    cov.update(0, (12.5, 12.5, 2.0))
    cov.update(1, (13.5, 12.0, 3.0))
    path = tmp_path / "coverage.npz"
    cov.save(path)
    cov.save(path)  # overwrites in place
    assert sorted(p.name for p in tmp_path.iterdir()) == ["coverage.npz"]
    with np.load(path) as data:
        assert data["seen_by"].dtype == np.uint64
        assert np.array_equal(data["seen_by"], cov.seen_by)
        assert data["free"].dtype == bool and np.array_equal(data["free"], cov.free)
        assert float(data["resolution"]) == RES
        assert (float(data["width"]), float(data["height"])) == (30.0, 30.0)
        assert list(data["drone_ids"]) == ["d1", "d2"]
        assert data["seen_by"].shape == (cov.ny, cov.nx) == (120, 120)


def two_drones_observed(frames: int):
    """A world's perception of two drones over ``frames`` control frames (no trees, no
    persons): d1 flies along x at 1 m/s from (5, 5, 2), d2 hovers at (20, 20, 2). Returns the
    perception and the frame period [s]."""
    from common.config import load_config
    from world.perception import Perception
    from world.physics import BodyState, Physics

    cfg = load_config(None, {"drones": 2, "forest.persons": 0})
    forest = Forest(30.0, 30.0, np.zeros((0, 3)), np.zeros((0, 2)), 8.0)
    dt = 1.0 / cfg.sim.frame_hz
    with Physics(cfg.drone, cfg.sim.physics_hz, [(5.0, 5.0, 0.1), (20.0, 20.0, 0.1)]) as phys:
        perception = Perception(cfg, phys, forest, list(cfg.drone_ids), np.random.default_rng(0))
        for frame in range(frames):
            t = frame * dt
            states = [BodyState((5.0 + t, 5.0, 2.0), (0, 0, 0, 1), (1, 0, 0), (0, 0, 0)),
                      BodyState((20.0, 20.0, 2.0), (0, 0, 0, 1), (0, 0, 0), (0, 0, 0))]
            perception.observe(frame, t, states)
    return perception, dt


def test_perception_records_coverage_distance_and_trajectories(tmp_path) -> None:
    frames = 96  # 2 s at 48 Hz
    perception, dt = two_drones_observed(frames)
    runs = sum((f + i) % perception.detect_every == 0 for f in range(frames) for i in range(2))
    assert perception.coverage.updates == runs  # no persons, yet the detector ran
    res = perception.results()
    assert res["drones"]["d1"]["distance_m"] == pytest.approx((frames - 1) * dt, abs=1e-3)
    assert res["drones"]["d2"]["distance_m"] == 0.0
    cover = res["ground_coverage"]
    assert cover["drones"]["d1"]["seen_area_m2"] > cover["drones"]["d2"]["seen_area_m2"] > 0
    assert cover["overlap_area_m2"] == 0.0
    perception.save_arrays(tmp_path)
    with np.load(tmp_path / "trajectories.npz") as data:
        assert sorted(data.files) == ["d1", "d2"]
        track = data["d1"]
    assert track.shape[1] == 4
    assert np.allclose(np.diff(track[:-1, 0]), 0.25)  # 4 Hz, plus the last state
    assert track[-1, 0] == pytest.approx((frames - 1) * dt)
    assert np.allclose(track[:, 1], 5.0 + track[:, 0]) and np.all(track[:, 3] == 2.0)
    with np.load(tmp_path / "coverage.npz") as data:
        assert np.array_equal(data["seen_by"], perception.coverage.seen_by)
