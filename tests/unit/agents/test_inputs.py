"""The agent's side of the frame-stamping rule: an input stamped for frame k is not acted on
before k and is acted on at k, whatever order it arrived in."""

from __future__ import annotations

import numpy as np

from agents.inputs import Inputs
from common.messages import COORDINATOR, WORLD, DroneState, LidarScan, MapUpdate, Task, Tick
from common.ticks import LEAD_FRAMES, TICK_FRAMES

DT = 1 / 48
E = LEAD_FRAMES + TICK_FRAMES  # a tick's frame


def state(frame: int, sensors: int = 0) -> DroneState:
    return DroneState(WORLD, "d1", frame, frame * DT, (5.0, 5.0, 3.0), (0.0, 0.0, 0.0, 1.0),
                      (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), False, sensors)


def task(frame: int, assignment: int = 1) -> Task:
    return Task(COORDINATOR, "d1", assignment, "hold", 3.0, b"", b"", frame)


def tick(frame: int, tasks: int = 0, map_seq: int = 0) -> Tick:
    return Tick(COORDINATOR, frame, (frame - LEAD_FRAMES) * DT, "scanning", map_seq,
                ("d1",) if tasks else (), (tasks,) if tasks else ())


def update(seq: int) -> MapUpdate:
    return MapUpdate(COORDINATOR, seq, seq * 0.2, np.array([seq], "<u4").tobytes(), b"\x01")


def scan(frame: int) -> LidarScan:
    return LidarScan(WORLD, "d1", frame, frame * DT, 0.0, 0.1, 8.0,
                     np.full(4, 8.0, "<f4").tobytes())


def test_a_task_stamped_for_a_later_frame_waits_for_it_and_is_acted_on_there() -> None:
    inputs = Inputs()
    inputs.add(task(E))  # arrives early, at frame E - 3
    inputs.add(state(E - 3))
    assert inputs.missing(E - 3, synced=True) is None
    assert inputs.take(E - 3, synced=True).tasks == []  # not before its frame
    inputs.add(tick(E, tasks=1))
    inputs.add(state(E))
    due = inputs.take(E, synced=True)
    assert [t.frame for t in due.tasks] == [E] and [t.frame for t in due.ticks] == [E]


def test_a_ticks_frame_waits_for_the_tick_and_every_task_it_counts() -> None:
    inputs = Inputs()
    inputs.add(state(E))
    assert inputs.missing(E, synced=True) == f"tick of frame {E}"
    assert inputs.missing(E, synced=False) is None  # without the coordinator: no wait
    inputs.add(tick(E, tasks=2))
    inputs.add(task(E, assignment=2))
    assert inputs.missing(E, synced=True) == f"1 task(s) of frame {E}"
    inputs.add(task(E, assignment=1))
    assert inputs.missing(E, synced=True) is None
    assert [t.assignment for t in inputs.take(E, synced=True).tasks] == [1, 2]  # in order


def test_map_updates_apply_in_sequence_up_to_the_ticks_and_no_further() -> None:
    inputs = Inputs()
    for seq in (3, 1):  # out of order, and one missing
        inputs.add(update(seq))
    inputs.add(tick(E, map_seq=2))
    inputs.add(state(E))
    assert inputs.missing(E, synced=True) == f"map update 2 (of 2) for frame {E}"
    inputs.add(update(2))
    due = inputs.take(E, synced=True)
    assert [u.seq for u in due.updates] == [1, 2]  # 3 waits for a tick that lets it in
    inputs.add(state(E + 1))
    assert inputs.take(E + 1, synced=True).updates == []
    inputs.add(state(E + 2))
    assert [u.seq for u in inputs.take(E + 2, synced=False).updates] == [3]  # unsynced: at once


def test_a_frame_with_a_scan_waits_for_it() -> None:
    inputs = Inputs()
    inputs.add(state(5, DroneState.SCAN))
    assert inputs.missing(5, synced=False) == "the lidar scan of frame 5"
    inputs.add(scan(5))
    assert inputs.missing(5, synced=False) is None
    assert [s.frame for s in inputs.take(5, synced=False).scans] == [5]


def test_older_unanswered_states_are_dropped_with_the_newest_taken() -> None:
    inputs = Inputs()
    for f in (1, 2, 3):
        inputs.add(state(f))
    assert inputs.newest() == 3
    assert inputs.take(3, synced=False).state.frame == 3
    assert inputs.newest() is None
