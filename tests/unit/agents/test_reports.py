"""What an agent says: statuses when due, scans and sightings in the world frame, its results."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.flight import GotoFlight, PlanningRecord
from agents.reports import (
    MIN_REPORT_ALTITUDE_M,
    STATUS_EVERY,
    agent_results,
    agent_status,
    obstacle_report,
    person_report,
    status_due,
    status_key,
)
from common.config import load_config
from common.messages import WORLD, AgentMode, DroneState, LidarScan, PersonSighting

CFG = load_config()
YAW_90 = (0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4))  # (x, y, z, w): +90 deg


def state(position=(5.0, 6.0, 3.0), orientation=(0.0, 0.0, 0.0, 1.0), frame: int = 48
          ) -> DroneState:
    return DroneState(WORLD, "d1", frame, frame / 48, position, orientation, (0.0, 0.0, 0.0),
                      (0.0, 0.0, 0.0), False)


def test_a_status_is_due_every_few_frames_and_whenever_its_key_changes() -> None:
    key = (1, 2, AgentMode.FLYING, False)
    assert status_due(5, key, None)  # none sent yet
    assert not status_due(5, key, key)
    assert status_due(STATUS_EVERY * 3, key, key)
    for changed in ((2, 2, AgentMode.FLYING, False), (1, 3, AgentMode.FLYING, False),
                    (1, 2, AgentMode.HOLDING, False), (1, 2, AgentMode.FLYING, True)):
        assert status_due(5, changed, key)


def test_a_goto_flights_status_names_its_target_and_no_task() -> None:
    flight = GotoFlight((5.0, 5.0, 2.0), CFG.flight, CFG.control, 0.0125)
    assert status_key(flight) == (0, 0, AgentMode.IDLE, False)
    status = agent_status("d1", state(), flight, 3)
    assert (status.sender, status.frame, status.sim_time) == ("d1", 48, 1.0)
    assert (status.mode, status.target, status.arrived, status.detail) == \
        ("idle", (5.0, 5.0, 2.0), False, "")
    assert (status.assignment, status.progress, status.skipped, status.replans,
            status.dropped) == (0, 0, (), 0, 3)
    status.check()


def scan(ranges, max_range: float = 8.0) -> LidarScan:
    n = len(ranges)
    return LidarScan(WORLD, "d1", 48, 1.0, 0.0, 2 * math.pi / n, max_range,
                     np.asarray(ranges, "<f4").tobytes())


def test_a_scan_becomes_beam_ends_in_the_world_frame_with_hit_flags() -> None:
    report = obstacle_report("d1", scan([2.0, 8.0, 1.0, 8.0]), state(orientation=YAW_90))
    assert report is not None
    ends = np.frombuffer(report.ends, "<f4").reshape(-1, 2)
    # beams at 0, 90, 180, 270 deg from body x; the body faces world +y
    assert np.allclose(ends, [(5.0, 8.0), (-3.0, 6.0), (5.0, 5.0), (13.0, 6.0)], atol=1e-5)
    assert list(report.hits) == [1, 0, 1, 0]
    assert report.origin == (5.0, 6.0, 3.0) and report.frame == 48


def test_no_scan_is_reported_near_the_ground() -> None:
    low = state(position=(5.0, 6.0, MIN_REPORT_ALTITUDE_M - 0.01))
    assert obstacle_report("d1", scan([2.0] * 4), low) is None


def test_a_sighting_becomes_a_world_frame_position() -> None:
    sighting = PersonSighting(WORLD, "d1", 48, 1.0, (1.0, 0.5, -3.0))
    report = person_report("d1", sighting, state(orientation=YAW_90))
    assert report.position == pytest.approx((4.5, 7.0, 0.0))
    assert (report.sender, report.frame, report.sim_time) == ("d1", 48, 1.0)


def test_the_results_hold_the_planning_figures_and_bus_counts_in_report_order() -> None:
    record = PlanningRecord([1.23456, 2.0], 3, 1, 0, [{"assignment": 2}], overruns=1)
    out = agent_results("d1", record, {"scan": 2}, {"k": 5})
    assert list(out) == ["drone_id", "planning_ms", "legs", "replans", "skipped", "overruns",
                         "rescues", "bus_dropped", "bus_sent"]
    assert out["overruns"] == 1
    assert out["planning_ms"] == [1.235, 2.0] and out["legs"] == 3 and out["replans"] == 1
    assert out["rescues"] == [{"assignment": 2}] and out["bus_dropped"] == {"scan": 2}
