"""What the world takes from the bus: rotor commands, package releases, mission statuses."""

from __future__ import annotations

import pytest

from common.messages import COORDINATOR, MissionPhase, MissionStatus, RotorCommand
from world.checks import (
    DROP_EVERY_S,
    command_fault,
    command_late,
    reference_fault,
    release_fault,
    status_fault,
)

DT = 1 / 48  # one control frame [sim s]


def cmd(frame: int) -> RotorCommand:
    return RotorCommand("d1", frame, (1.0, 1.0, 1.0, 1.0))


def status(sim_time: float) -> MissionStatus:
    return MissionStatus(COORDINATOR, sim_time, MissionPhase.SCANNING.value, 0, 0, 0, "", b"",
                         (), (), 0, 0)


@pytest.mark.parametrize(("frame", "answered", "reason"), [
    (10, None, "no such drone in this world"),
    (11, 5, "frame 11 is in the future (now 10)"),
    (5, 5, "frame 5 already answered"),
    (3, 5, "frame 3 already answered"),
])
def test_a_command_for_no_drone_the_future_or_an_answered_frame_is_refused(
        frame: int, answered: int | None, reason: str) -> None:
    assert command_fault(cmd(frame), answered, 10) == reason


@pytest.mark.parametrize(("frame", "answered"), [(10, 9), (10, -1), (6, 5), (0, -1)])
def test_a_command_newer_than_the_last_answer_and_not_ahead_is_taken(frame: int,
                                                                      answered: int) -> None:
    assert command_fault(cmd(frame), answered, 10) is None


def test_lockstep_flies_only_an_answer_to_this_frame() -> None:
    assert command_late(cmd(10), 5, 10, lockstep=True) is None
    assert command_late(cmd(9), 5, 10, lockstep=True) == "frame 9 is past (now 10)"


def test_real_time_flies_any_answer_newer_than_the_last() -> None:
    assert command_late(cmd(9), 5, 10, lockstep=False) is None
    assert command_late(cmd(10), 9, 10, lockstep=False) is None
    assert command_late(cmd(5), 5, 10, lockstep=False) == "frame 5 is past (now 10)"


def test_a_release_is_taken_unless_the_drone_dropped_one_lately() -> None:
    frame = 480  # 10 s
    assert release_fault(frame, DT, None) is None
    assert release_fault(frame, DT, 10.0 - DROP_EVERY_S) is None
    assert release_fault(frame, DT, 9.0) == "a package already dropped 1.0 s ago"


def test_a_status_may_be_stamped_up_to_one_frame_ahead_of_the_world() -> None:
    now = 480 * DT
    assert status_fault(status(0.0), 480, DT) is None
    assert status_fault(status(now + DT), 480, DT) is None
    assert status_fault(status(0.5), 23, 5 / 240) is None  # 23 * dt + dt rounds below 0.5
    assert status_fault(status(now + 2 * DT), 480, DT) == (
        f"sim time {now + 2 * DT} is in the future (now {now})")


def test_a_reference_far_from_its_drone_is_refused() -> None:
    ref = (3.0, 4.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    near = RotorCommand("d1", 1, (1.0, 1.0, 1.0, 1.0), reference=ref)
    assert reference_fault(near, (3.0, 4.5, 2.0)) is None
    assert reference_fault(near, (0.0, 0.0, 0.0)) == (
        "reference at (3.00, 4.00, 2.00) is more than 5 m from the drone")
    assert reference_fault(cmd(1), (100.0, 0.0, 0.0)) is None  # (none: on the ground)
