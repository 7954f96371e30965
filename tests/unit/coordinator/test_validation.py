"""Which received messages may move the coordinator: each check accepts a sound message and
names every reason to drop one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.clock import MAX_RTF
from common.config import load_config
from common.messages import WORLD, AgentStatus, ObstacleReport, PersonReport, WorldEvent
from coordinator.validation import (
    CLOCK_JUMP_S,
    MissionTime,
    obstacles_problem,
    person_problem,
    report_problem,
    sender_problem,
    status_problem,
    time_problem,
    world_event_problem,
)

CFG = load_config(None, {"drones": 2, "rescuers": 1, "forest.width_m": 20.0,
                         "forest.height_m": 10.0})  # scouts d1, d2, rescue drone r1
FRAME_HZ = CFG.sim.frame_hz  # 48
NOW = MissionTime(sim_time=5.0, wall_since_s=0.0)


def at(t: float) -> tuple[int, float]:
    """A frame and its sim time [s]."""
    return round(t * FRAME_HZ), round(t * FRAME_HZ) / FRAME_HZ


def obstacles(sender: str = "d1", t: float = 2.0, origin=(5.0, 5.0, 3.0),
              ends=((6.0, 5.0), (5.0, 7.0))) -> ObstacleReport:
    frame, sim_time = at(t)
    ends = np.asarray(ends, "<f4").reshape(-1, 2)
    return ObstacleReport(sender, frame, sim_time, origin, ends.tobytes(),
                          bytes(len(ends)))


def person(sender: str = "d1", t: float = 2.0, position=(7.0, 4.0, 0.2)) -> PersonReport:
    frame, sim_time = at(t)
    return PersonReport(sender, frame, sim_time, position)


def status(sender: str = "d1", t: float = 2.0) -> AgentStatus:
    frame, sim_time = at(t)
    return AgentStatus(sender, frame, sim_time, "flying", (0.0, 0.0, 3.0), False, "", 1, 0, (),
                       0)


def event(drone: str = "d1", t: float = 2.0) -> WorldEvent:
    frame, sim_time = at(t)
    return WorldEvent(WORLD, frame, sim_time, "agent_silent", drone, "")


def test_the_drones_of_the_mission_are_senders_and_no_others() -> None:
    assert sender_problem(CFG, "d1") is None and sender_problem(CFG, "r1") is None
    assert sender_problem(CFG, "d3") == "no such drone in this mission"
    assert sender_problem(CFG, WORLD) == "no such drone in this mission"


def test_a_time_must_be_its_frames_within_the_limit_and_not_far_ahead() -> None:
    frame, t = at(2.0)
    assert time_problem(CFG.sim, frame, t, NOW) is None
    assert "not that of frame" in time_problem(CFG.sim, frame + 1, t, NOW)
    late = CFG.sim.max_sim_time_s + 1.0
    assert "beyond the mission's" in time_problem(CFG.sim, *at(late), MissionTime(late, 0.0))
    ahead = NOW.sim_time + CLOCK_JUMP_S + 1.0
    assert "far ahead of the mission's 5.00 s" in time_problem(CFG.sim, *at(ahead), NOW)


def test_the_clock_bound_grows_with_the_wall_time_since_the_clock_moved() -> None:
    ahead = NOW.sim_time + CLOCK_JUMP_S + 1.0  # one sim s too far for a clock that just moved
    later = MissionTime(NOW.sim_time, 1.0 / MAX_RTF + 1e-6)
    assert time_problem(CFG.sim, *at(ahead), later) is None
    assert later.reach == pytest.approx(ahead, abs=0.01)
    # a clock that seems to have moved in the future (another boot's) bounds as one just moved
    assert MissionTime(5.0, -100.0).reach == NOW.reach == 5.0 + CLOCK_JUMP_S


def test_a_sound_obstacle_report_may_touch_the_map() -> None:
    assert report_problem(CFG, obstacles()) is None
    assert report_problem(CFG, obstacles(ends=np.zeros((0, 2)))) is None  # no beams
    assert report_problem(CFG, obstacles(origin=(-1.0, 11.0, 0.0),
                                         ends=[(0.0, 10.0)])) is None  # on the margin
    assert obstacles_problem(CFG, obstacles(), NOW, None) is None
    assert obstacles_problem(CFG, obstacles(t=2.0), NOW, 2.0) is None  # as old as the last


@pytest.mark.parametrize("origin", [(-1.1, 5.0, 3.0), (5.0, 11.1, 3.0), (21.5, 5.0, 3.0),
                                    (5.0, 5.0, -0.1), (5.0, 5.0, 1000.5),
                                    (math.nan, 5.0, 3.0), (5.0, math.inf, 3.0)])
def test_an_obstacle_report_from_outside_the_area_is_refused(origin) -> None:
    assert report_problem(CFG, obstacles(origin=origin)) == \
        f"sensor origin {origin} is outside the area"


def test_an_obstacle_report_with_too_many_or_too_long_beams_is_refused() -> None:
    many = np.full((CFG.map.max_report_points + 1, 2), 5.5)
    assert report_problem(CFG, obstacles(ends=many)) == \
        f"{len(many)} beams, more than {CFG.map.max_report_points}"
    far = CFG.sensors.lidar_range_m + 0.6
    assert "beyond the lidar's range" in report_problem(
        CFG, obstacles(ends=[(6.0, 5.0), (5.0 + far, 5.0)]))


def test_an_obstacle_report_is_refused_for_its_sender_time_or_order() -> None:
    assert obstacles_problem(CFG, obstacles("ghost"), NOW, None) == \
        "no such drone in this mission"
    assert "outside the area" in obstacles_problem(
        CFG, obstacles(origin=(50.0, 5.0, 3.0)), NOW, None)
    assert "far ahead" in obstacles_problem(CFG, obstacles(t=30.0), NOW, None)
    assert obstacles_problem(CFG, obstacles(t=2.0), NOW, 3.0) == \
        f"sim time {at(2.0)[1]} is older than this drone's last report"


def test_a_person_report_needs_a_drone_a_place_in_the_area_and_a_sound_time() -> None:
    assert person_problem(CFG, person(), NOW) is None
    assert person_problem(CFG, person(position=(20.9, -0.9, 9.9)), NOW) is None
    assert person_problem(CFG, person("ghost"), NOW) == "no such drone in this mission"
    for where in [(21.1, 4.0, 0.2), (7.0, -1.1, 0.2), (7.0, 4.0, -1.1), (7.0, 4.0, 10.1),
                  (math.nan, 4.0, 0.2)]:
        assert person_problem(CFG, person(position=where), NOW) == \
            f"position {where} is outside the area"
    assert "far ahead" in person_problem(CFG, person(t=30.0), NOW)


def test_a_status_needs_a_drone_of_the_mission_and_a_sound_time() -> None:
    assert status_problem(CFG, status(), NOW) is None
    assert status_problem(CFG, status("r1"), NOW) is None
    assert status_problem(CFG, status("ghost"), NOW) == "no such drone in this mission"
    assert "far ahead" in status_problem(CFG, status(t=30.0), NOW)


def test_a_world_event_is_about_no_drone_or_one_of_the_mission() -> None:
    assert world_event_problem(CFG, event(), NOW) is None
    assert world_event_problem(CFG, event(""), NOW) is None  # the world's own
    assert world_event_problem(CFG, event("ghost"), NOW) == "no drone 'ghost' in this mission"
    assert "far ahead" in world_event_problem(CFG, event(t=30.0), NOW)
    # a world that flew on without the coordinator's ticks: as far ahead as its beats say
    assert world_event_problem(CFG, event(t=30.0), NOW, world_s=29.0) is None
    assert "far ahead" in world_event_problem(CFG, event(t=50.0), NOW, world_s=29.0)
