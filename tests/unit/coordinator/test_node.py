"""The coordinator node ticked by hand over real Zenoh sessions, its clock driven by the test."""

from __future__ import annotations

import threading
import time
from pathlib import Path

from common.clock import WORLD_GRACE_S
from common.config import load_config
from common.keys import AGENT_ROLE
from common.messages import WORLD, Beat, MissionPhase
from coordinator.node import (
    RECOVERY_GRACE_S,
    REJOIN_GRACE_S,
    SNAPSHOT_EVERY_S,
    CoordinatorNode,
)


class ManualClock:
    """Wall s that pass only when the test moves them (``step`` s at each reading if given)."""

    def __init__(self, t: float = 1000.0, step: float = 0.0) -> None:
        self.t, self.step = t, step

    def __call__(self) -> float:
        self.t += self.step
        return self.t


def config(mission: str, drones: int = 1):
    return load_config(None, {"name": mission, "drones": drones, "rescuers": 0,
                              "forest.width_m": 12.0, "forest.height_m": 12.0,
                              "sim.startup_timeout_s": 30.0})


def step_until(node: CoordinatorNode, condition, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        node.step(0.01)
    return bool(condition())


def hear_the_world(node: CoordinatorNode, make_bus) -> None:
    """A world beats at frame 0: it listens for ticks, so the node may decide its first."""
    beat = make_bus("world").publisher(node.bus.keys.beat(WORLD))

    def heard() -> bool:
        beat.put(Beat(WORLD, 0))
        return node.hearing.world_frame >= 0

    assert step_until(node, heard)


def test_the_scouts_present_start_once_the_startup_timeout_has_passed_on_its_clock(
        make_bus, mission) -> None:
    clock = ManualClock()
    node = CoordinatorNode(config(mission, drones=2), make_bus("coordinator"), clock=clock)
    agent = make_bus("agent")
    token = agent.declare_token(AGENT_ROLE, "d1")  # d2 never shows up
    hear_the_world(node, make_bus)
    assert step_until(node, lambda: "d1" in node.present)
    node.step(0.0)
    assert node.dispatcher.phase is MissionPhase.WAITING  # d2 may still come
    clock.t += 31.0
    node.step(0.0)
    assert node.dispatcher.phase is MissionPhase.SCANNING
    assert node.dispatcher.tracks["d1"].assignment == 1 and node.dispatcher.tracks["d2"].kind \
        is None
    del token


def test_the_mission_is_journaled_when_it_changes_and_snapshots_follow_the_clock(
        make_bus, mission, tmp_path: Path) -> None:
    clock = ManualClock()
    node = CoordinatorNode(config(mission), make_bus("coordinator"), journal=tmp_path / "j",
                           clock=clock)
    node.step(0.0)
    assert node.journal is not None and node.journal.records == 0  # nothing happened yet
    agent = make_bus("agent")
    token = agent.declare_token(AGENT_ROLE, "d1")
    assert step_until(node, lambda: "d1" in node.present)
    assert node.dispatcher.phase is MissionPhase.WAITING  # the world is not heard yet
    hear_the_world(node, make_bus)
    assert step_until(node, lambda: node.dispatcher.phase is MissionPhase.SCANNING)
    assert node.journal.records == 1  # the mission, once (its first tick started it)
    for _ in range(5):
        node.step(0.0)
    assert node.journal.records == 1  # unchanged: not logged again
    assert node.journal.generation == 1
    clock.t += SNAPSHOT_EVERY_S
    node.step(0.0)
    assert node.journal.generation == 2  # a snapshot, when its clock said so
    del token


def test_a_restarted_coordinator_without_a_world_ends_the_mission_aborted(
        make_bus, mission, tmp_path: Path) -> None:
    cfg = config(mission)
    first = CoordinatorNode(cfg, make_bus("coordinator"), journal=tmp_path / "j",
                            clock=ManualClock())
    agent = make_bus("agent")
    token = agent.declare_token(AGENT_ROLE, "d1")
    hear_the_world(first, make_bus)
    assert step_until(first, lambda: first.dispatcher.phase is MissionPhase.SCANNING)
    token.undeclare()  # the agent dies with the first coordinator
    clock = ManualClock(step=0.05)  # time passes as the node looks at it
    second = CoordinatorNode(cfg, make_bus("coordinator-2"), journal=tmp_path / "j",
                             recover=True, clock=clock)
    assert second.dispatcher.phase is MissionPhase.SCANNING
    started = clock.t
    stop = threading.Event()
    timer = threading.Timer(10.0, stop.set)  # a safety net: the test fails, not hangs
    timer.start()
    try:
        assert second.run(stop) is True  # the world never showed up
    finally:
        timer.cancel()
    assert not stop.is_set()
    assert clock.t - started > RECOVERY_GRACE_S + WORLD_GRACE_S
    assert second.dispatcher.phase is MissionPhase.ABORTED
    assert second.dispatcher.tracks["d1"].lost  # it did not come back either


def test_a_scout_whose_token_went_is_awaited_for_the_rejoin_grace_then_given_up_on(
        make_bus, mission) -> None:
    """A network cut withdraws the tokens of a host's agents: with every scout gone the scan
    waits ``REJOIN_GRACE_S`` of its clock for one to come back; then it is aborted."""
    clock = ManualClock()
    node = CoordinatorNode(config(mission), make_bus("coordinator"), clock=clock)
    agent = make_bus("agent")
    token = agent.declare_token(AGENT_ROLE, "d1")
    hear_the_world(node, make_bus)
    assert step_until(node, lambda: node.dispatcher.phase is MissionPhase.SCANNING)
    d = node.dispatcher
    token.undeclare()
    assert step_until(node, lambda: d.tracks["d1"].lost)
    clock.t += REJOIN_GRACE_S - 1.0
    node.step(0.0)
    assert d.phase is MissionPhase.SCANNING and d.awaited == {"d1"}
    token = agent.declare_token(AGENT_ROLE, "d1")  # the cut heals
    assert step_until(node, lambda: not d.tracks["d1"].lost)
    clock.t += 2 * REJOIN_GRACE_S
    node.step(0.0)
    assert d.phase is MissionPhase.SCANNING  # back in time: nothing given up
    token.undeclare()
    assert step_until(node, lambda: d.tracks["d1"].lost)
    clock.t += REJOIN_GRACE_S + 0.1
    node.step(0.0)
    assert d.phase is MissionPhase.ABORTED and d.detail.startswith("every scout lost")
    assert d.awaited == set()
