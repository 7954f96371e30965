"""The lidar and the detector against real PyBullet geometry."""

from __future__ import annotations

import math

import numpy as np

from common.config import load_config
from common.frames import beam_ends, heading_to_world
from world.physics import Physics
from world.sensors import in_detector_view, lidar_angles, lidar_ranges, lidar_rays

CFG = load_config()


def scan(position, yaw, trees):
    sensors = CFG.sensors
    with Physics(CFG.drone, 240, [position]) as physics:
        physics.add_forest(np.array(trees, float), 8.0, np.zeros((0, 2)))
        starts, ends = lidar_rays(np.array(position), yaw, sensors)
        fractions, _ = physics.cast_rays(starts, ends)
    return lidar_ranges(fractions, sensors, np.random.default_rng(0))


def test_a_drone_yawed_90_degrees_sees_a_known_trunk_where_it_really_is() -> None:
    position, yaw = (5.0, 5.0, 1.0), math.pi / 2
    trunk = (5.0, 8.0, 0.3)  # 3 m north of the drone: straight ahead when yawed 90 degrees
    ranges = scan(position, yaw, [trunk])
    a0, step = lidar_angles(CFG.sensors)
    assert abs(ranges[0] - (3.0 - 0.3)) < 0.05  # beam 0 looks along body x
    hit = ranges < CFG.sensors.lidar_range_m
    world = heading_to_world(beam_ends(ranges, a0, step), position, yaw)[hit]
    distance_to_axis = np.hypot(world[:, 0] - trunk[0], world[:, 1] - trunk[1])
    assert np.all(np.abs(distance_to_axis - trunk[2]) < 0.05)  # every hit on that trunk's skin


def test_beams_that_hit_nothing_report_the_maximum_range() -> None:
    ranges = scan((5.0, 5.0, 1.0), 0.0, [(5.0, 8.0, 0.3)])
    misses = ranges == CFG.sensors.lidar_range_m
    assert misses.sum() > 0.8 * len(ranges)


def test_the_detector_cone_looks_down_and_is_bounded() -> None:
    drone = np.array([0.0, 0.0, 3.0])
    targets = np.array([[0.0, 0.0, 0.1], [2.8, 0.0, 0.1], [3.2, 0.0, 0.1], [0.0, 0.0, 4.0]])
    assert in_detector_view(drone, targets, CFG.sensors).tolist() == [True, True, False, False]


def test_every_trunk_of_a_large_forest_is_in_the_physics() -> None:
    from world.forest import generate_forest

    forest = generate_forest(CFG.forest, (1.0, 1.0), np.random.default_rng(5))
    t = forest.trees
    with Physics(CFG.drone, 240, [(0.0, 0.0, 0.1)]) as physics:
        physics.add_forest(t, forest.tree_height_m, forest.persons)
        starts = np.column_stack([t[:, 0] - t[:, 2] - 0.05, t[:, 1], np.full(len(t), 2.0)])
        ends = np.column_stack([t[:, 0], t[:, 1], np.full(len(t), 2.0)])
        fractions, bodies = physics.cast_rays(starts, ends)
    assert np.all(fractions < 1.0) and set(bodies) <= physics.tree_bodies


def test_beams_start_outside_the_drones_own_box_at_any_tilt() -> None:
    """Else every such beam is tested against the drone's own mesh (a fifth of a scan)."""
    tilt = math.radians(CFG.control.max_tilt_deg)
    with Physics(CFG.drone, 240, [(0.0, 0.0, 1.0)]) as physics:
        for yaw in np.linspace(0.0, math.pi, 7):
            for ax, ay in ((1.0, 0.0), (0.0, 1.0), (0.7071, 0.7071)):
                half = math.sin(tilt / 2)
                physics.place(0, (5.0, 5.0, 2.0), (ax * half, ay * half, 0.0, math.cos(tilt / 2)))
                lo, hi = physics.box(0)
                starts, _ = lidar_rays(np.array(physics.state(0).position), float(yaw),
                                       CFG.sensors)
                inside = np.all((starts >= lo) & (starts <= hi), axis=1)
                assert not inside.any()


def test_a_trunk_just_beyond_the_beams_start_is_seen_at_its_range() -> None:
    skin = 0.2  # m from the drone's centre: 14 cm from its own skin
    ranges = scan((5.0, 5.0, 1.0), 0.0, [(5.0 + skin + 0.3, 5.0, 0.3)])
    assert abs(ranges[0] - skin) < 0.05
