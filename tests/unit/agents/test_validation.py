"""What an agent refuses to believe: every check accepts the plausible and names each reason."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.validation import (
    CLOCK_SLACK_S,
    FRAME_SLACK,
    MAX_TASK_AHEAD,
    coverage_cells,
    scan_problem,
    seq_problem,
    sighting_problem,
    state_problem,
    status_problem,
    task_problem,
)
from common.clock import MAX_RTF
from common.config import load_config
from common.messages import (
    COORDINATOR,
    WORLD,
    DroneState,
    LidarScan,
    MissionStatus,
    PersonSighting,
    Task,
)

CFG = load_config()  # 30 m x 30 m, trees 8 m tall, 48 frames/s, 3 m cells
DT = CFG.sim.steps_per_frame / CFG.sim.physics_hz
CELLS = coverage_cells(CFG)


def state(frame: int = 10, position=(5.0, 5.0, 3.0), sim_time: float | None = None
          ) -> DroneState:
    t = frame * DT if sim_time is None else sim_time
    return DroneState(WORLD, "d1", frame, t, position, (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0),
                      (0.0, 0.0, 0.0), False)


def task(waypoints=((4.5, 4.5), (7.5, 4.5)), cells=(0, 1), altitude: float = 3.0,
         assignment: int = 1) -> Task:
    return Task(COORDINATOR, "d1", assignment, "scan", altitude,
                np.asarray(waypoints, "<f4").reshape(-1, 2).tobytes(),
                np.asarray(cells, "<u4").tobytes())


def scan(beams: int = CFG.sensors.lidar_beams, max_range: float = CFG.sensors.lidar_range_m,
         frame: int = 10) -> LidarScan:
    return LidarScan(WORLD, "d1", frame, frame * DT, -math.pi, 2 * math.pi / beams, max_range,
                     np.full(beams, max_range, "<f4").tobytes())


def test_coverage_cells_count_the_area_in_cells() -> None:
    assert CELLS == 100  # 30 m / 3 m, squared


def test_a_plausible_state_is_accepted() -> None:
    assert state_problem(state(10), CFG, 9, 9, {8, 9}, 0.0) is None
    assert state_problem(state(0), CFG, -1, -1, {}, 0.0) is None  # the first one


@pytest.mark.parametrize(("last", "seen"), [(10, set()), (12, set()), (5, {10})])
def test_a_state_of_a_frame_answered_or_remembered_is_refused(last: int, seen: set) -> None:
    assert state_problem(state(10), CFG, last, last, seen, 0.0) == "frame 10 already seen"


def test_a_state_far_ahead_is_refused_until_the_wall_clock_allows_the_world_so_far() -> None:
    far = 9 + FRAME_SLACK + 1
    assert state_problem(state(9 + FRAME_SLACK), CFG, 9, 9, {}, 0.0) is None
    assert state_problem(state(far), CFG, 9, 9, {}, 0.0) == f"frame {far} is far ahead of frame 9"
    assert state_problem(state(far), CFG, 5, 9, {}, 0.0) == f"frame {far} is far ahead of frame 9"
    assert state_problem(state(far), CFG, 9, 9, {}, -5.0) is not None  # a clock going back
    wall = 1.0 / (MAX_RTF * CFG.sim.frame_hz)  # the wall time the world needs for one frame
    assert state_problem(state(far), CFG, 9, 9, {}, 1.5 * wall) is None


@pytest.mark.parametrize("offset", [DT * 0.51, -DT * 0.51, 1.0])
def test_a_state_whose_sim_time_does_not_match_its_frame_is_refused(offset: float) -> None:
    problem = state_problem(state(10, sim_time=10 * DT + offset), CFG, 9, 9, {}, 0.0)
    assert problem is not None and problem.endswith("does not match frame 10")


def test_a_state_beyond_the_worlds_time_limit_is_refused() -> None:
    frame = math.ceil((CFG.sim.max_sim_time_s + 2 * DT) / DT)
    problem = state_problem(state(frame), CFG, frame - 1, frame - 1, {}, 0.0)
    assert problem is not None and problem.endswith("is beyond the world's limit")


@pytest.mark.parametrize("position", [(-10.0, 5.0, 3.0), (40.0, 40.0, 3.0), (5.0, 5.0, -10.0),
                                      (5.0, 5.0, 80.0)])
def test_a_state_on_the_margins_is_accepted(position) -> None:
    assert state_problem(state(10, position), CFG, 9, 9, {}, 0.0) is None


@pytest.mark.parametrize("position", [(-10.1, 5.0, 3.0), (5.0, 40.1, 3.0), (5.0, 5.0, -10.1),
                                      (5.0, 5.0, 80.1), (math.nan, 5.0, 3.0),
                                      (5.0, 5.0, math.inf)])
def test_a_state_outside_the_area_is_refused(position) -> None:
    assert state_problem(state(10, position), CFG, 9, 9, {}, 0.0) == \
        f"position {position} is outside the area"


def test_a_plausible_task_is_accepted() -> None:
    assert task_problem(task(), CFG, CELLS, 0) is None
    assert task_problem(task(((-1.0, 31.0),), (99,)), CFG, CELLS, 0) is None  # on the margin
    assert task_problem(task((), ()), CFG, CELLS, 0) is None  # nothing to fly
    assert task_problem(task(assignment=MAX_TASK_AHEAD + 7), CFG, CELLS, 7) is None


@pytest.mark.parametrize("waypoint", [(-1.1, 5.0), (5.0, 31.1), (31.1, 5.0), (5.0, -1.1)])
def test_a_task_with_a_waypoint_outside_the_area_is_refused(waypoint) -> None:
    assert task_problem(task(((4.5, 4.5), waypoint)), CFG, CELLS, 0) == \
        "a waypoint lies outside the area"


def test_a_task_out_of_reach_above_is_refused() -> None:
    assert task_problem(task(altitude=81.0), CFG, CELLS, 0) == "altitude 81.0 m is out of reach"
    assert task_problem(task(altitude=80.0), CFG, CELLS, 0) is None


@pytest.mark.parametrize("cells", [(0, 100), (100, 0)])
def test_a_task_naming_a_cell_outside_the_area_is_refused(cells) -> None:
    assert task_problem(task(cells=cells), CFG, CELLS, 0) == "cells outside the 100 coverage cells"


def test_a_task_with_more_cells_than_the_area_is_refused() -> None:
    many = task([(4.5, 4.5)] * (CELLS + 1), [0] * (CELLS + 1))
    assert task_problem(many, CFG, CELLS, 0) == "cells outside the 100 coverage cells"


def test_a_task_far_ahead_of_the_current_one_is_refused() -> None:
    ahead = MAX_TASK_AHEAD + 8
    assert task_problem(task(assignment=ahead), CFG, CELLS, 7) == \
        f"assignment {ahead} is far ahead of 7"


def test_a_scan_of_this_lidar_with_its_state_is_accepted() -> None:
    assert scan_problem(scan(), CFG.sensors, state()) is None


@pytest.mark.parametrize(("beams", "max_range"), [(CFG.sensors.lidar_beams - 1, 8.0),
                                                  (CFG.sensors.lidar_beams, 8.1)])
def test_a_scan_of_another_lidar_is_refused(beams: int, max_range: float) -> None:
    assert scan_problem(scan(beams, max_range), CFG.sensors, state()) == \
        (f"{beams} beams of {max_range} m, not this lidar's {CFG.sensors.lidar_beams} of "
         f"{CFG.sensors.lidar_range_m} m")


def test_a_scan_without_the_state_of_its_frame_is_refused() -> None:
    assert scan_problem(scan(frame=12), CFG.sensors, None) == "no state of frame 12"


def sighting(offset, frame: int = 10) -> PersonSighting:
    return PersonSighting(WORLD, "d1", frame, frame * DT, offset)


def test_a_sighting_within_the_detectors_reach_is_accepted() -> None:
    reach = CFG.sensors.detector_range_m
    assert sighting_problem(sighting((0.0, 0.0, -reach - 0.1)), CFG.sensors, state()) is None


def test_a_sighting_beyond_the_detectors_reach_is_refused() -> None:
    offset = (0.0, 0.0, -CFG.sensors.detector_range_m - 1.0)
    assert sighting_problem(sighting(offset), CFG.sensors, state()) == \
        f"offset {offset} beyond the detector's {CFG.sensors.detector_range_m} m"


def test_a_sighting_without_the_state_of_its_frame_is_refused() -> None:
    assert sighting_problem(sighting((0.0, 0.0, -3.0), 12), CFG.sensors, None) == \
        "no state of frame 12"


def test_a_map_seq_the_coordinator_can_have_sent_by_now_is_accepted() -> None:
    most = int(5.0 * (10.0 + CLOCK_SLACK_S) + 1)
    assert seq_problem(most, 5.0, 10.0) is None
    assert seq_problem(most + 1, 5.0, 10.0) == \
        f"map seq {most + 1} is ahead of the at most {most} sent by 10.00 s"


def mission_status(sim_time: float) -> MissionStatus:
    return MissionStatus(COORDINATOR, sim_time, "scanning", 100, 0, 0, "", bytes(100), (), (),
                         0, 0)


def test_a_mission_status_ahead_of_the_newest_state_is_refused() -> None:
    assert status_problem(mission_status(10.0 + CLOCK_SLACK_S), 10.0, 0.0) is None
    assert status_problem(mission_status(12.5), 10.0, 0.0) == (
        "sim time 12.5 is ahead of ours (10.0)")
    # back from a cut, the agent is behind a mission the world flew on: as far as it can be
    assert status_problem(mission_status(30.0), 10.0, 40.0) is None
    assert status_problem(mission_status(50.0), 10.0, 40.0) is not None
