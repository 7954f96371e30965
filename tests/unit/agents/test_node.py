"""The agent node on a real (loopback) bus with no world: its wall time is the clock it is
given, and it asks its flight, whichever it is, what to do with a task."""

from __future__ import annotations

import logging
import threading
import time

import numpy as np
import pytest

from agents.node import AgentNode, Outcome, Presence
from agents.validation import FRAME_SLACK
from common.config import load_config
from common.messages import COORDINATOR, WORLD, DroneState, Task
from common.ticks import TICK_FRAMES, closes_window, tick_of

CFG = load_config()
DT = CFG.sim.steps_per_frame / CFG.sim.physics_hz


class Ticks:
    """A wall clock that moves only when told, or by ``step`` [s] at every reading."""

    def __init__(self, step: float = 0.0) -> None:
        self.now, self.step = 100.0, step

    def __call__(self) -> float:
        self.now += self.step
        return self.now


def state(frame: int) -> DroneState:
    return DroneState(WORLD, "d1", frame, frame * DT, (5.0, 5.0, 3.0), (0.0, 0.0, 0.0, 1.0),
                      (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), False)


def scan_task(assignment: int) -> Task:
    return Task(COORDINATOR, "d1", assignment, "scan", 3.0,
                np.array([(4.5, 4.5)], "<f4").tobytes(), np.array([0], "<u4").tobytes())


def test_how_far_ahead_a_state_may_be_grows_with_the_given_clock(make_bus) -> None:
    clock = Ticks()
    node = AgentNode(CFG, make_bus("agent-d1"), "d1", None, clock=clock)
    far = state(FRAME_SLACK + 10)
    assert node.state_problem(far) == f"frame {far.frame} is far ahead of frame -1"
    clock.now += 1.0  # a wall second: the world may have run on by up to MAX_RTF sim seconds
    assert node.state_problem(far) is None


def linked(bus) -> None:
    deadline = time.monotonic() + 5.0
    while not bus.linked():
        assert time.monotonic() < deadline, "the sessions never linked"
        time.sleep(0.01)


def test_the_world_gone_ends_the_run_after_the_grace_by_the_given_clock(make_bus, caplog
                                                                       ) -> None:
    cfg = load_config(None, {"sim.startup_timeout_s": 1.0})  # (no coordinator comes)
    node = AgentNode(cfg, make_bus("agent-d1"), "d1", None, clock=Ticks(step=0.3))
    other = make_bus("coordinator")  # linked to a peer: not cut off, the world is gone
    linked(node.bus)
    node.inbox.put(Presence(WORLD, False))
    with caplog.at_level(logging.ERROR, logger="agents.loop"):
        assert node.run(threading.Event()) is Outcome.WORLD_LOST
    assert "the world process is gone" in caplog.text
    del other


def test_cut_off_from_every_peer_the_agent_waits_for_the_world_as_for_its_states(
        make_bus, caplog) -> None:
    """Alone (a network cut), a world whose token went may come back: the run ends only when
    no state came for ``flight.world_timeout_s``."""
    cfg = load_config(None, {"sim.startup_timeout_s": 1.0, "flight.world_timeout_s": 2.0})
    node = AgentNode(cfg, make_bus("agent-d1"), "d1", None, clock=Ticks(step=0.3))
    node.inbox.put(Presence(WORLD, False))
    with caplog.at_level(logging.ERROR, logger="agents.loop"):
        assert node.run(threading.Event()) is Outcome.WORLD_LOST
    assert "the world process is gone" not in caplog.text
    assert "no state from the world" in caplog.text


def test_a_frozen_clock_never_runs_out_of_grace(make_bus) -> None:
    node = AgentNode(CFG, make_bus("agent-d1"), "d1", None, clock=Ticks())
    node.inbox.put(Presence(WORLD, False))
    stop = threading.Event()
    timer = threading.Timer(0.5, stop.set)
    timer.start()
    assert node.run(stop) is Outcome.STOPPED
    assert node.world_gone_at == 100.0


@pytest.mark.parametrize(("target", "dropped"), [((5.0, 5.0, 2.0), 1), (None, 0)])
def test_a_goto_flight_refuses_a_task_and_a_task_flight_takes_it(make_bus, target,
                                                                 dropped: int) -> None:
    node = AgentNode(CFG, make_bus("agent-d1"), "d1", target)
    node.take_task(scan_task(1))
    node.take_task(scan_task(1))  # stale for a task flight: ignored, not dropped
    assert node.bus.dropped["task"] == 2 * dropped
    node.step(state(0))
    assert node.flight.assignment == (0 if target else 1)


def test_an_agent_catching_up_past_a_window_closes_it_with_its_status(make_bus) -> None:
    """An agent back from a cut answers the newest state and skips the frames between: its
    status at that frame closes the tick windows it skipped (three hosts, a 3 s cut: the
    coordinator waited for the skipped window's status, the agents for its tick, for ever)."""
    node = AgentNode(CFG, make_bus("agent-d1"), "d1", None, clock=Ticks())
    for frame in range(TICK_FRAMES):
        node.step(state(frame))
    assert node.outbox.last_status is not None
    assert node.outbox.last_status.frame == TICK_FRAMES - 1  # a window's last frame
    node.step(state(TICK_FRAMES + 1))
    assert node.outbox.last_status.frame == TICK_FRAMES - 1  # no window closed since
    back = 5 * TICK_FRAMES + 2  # three windows skipped, none closing at this frame
    node.step(state(back))
    assert (node.outbox.last_status.since, node.outbox.last_status.frame) == (TICK_FRAMES,
                                                                             back)
    assert [closes_window(f, f) for f in range(2 * TICK_FRAMES)] == [
        (f + 1) % TICK_FRAMES == 0 for f in range(2 * TICK_FRAMES)]


def test_an_agent_caught_up_to_a_tick_s_frame_first_acts_on_a_frame_before_it(make_bus) -> None:
    """Back from a cut with the newest state at a tick's frame, past windows it skipped, an
    agent acts on the newest frame before it that waits for no tick: its status closes the
    windows the tick hears (three hosts, a 3 s cut, the world ahead of everyone: the agent
    waited for that tick, the coordinator for the skipped windows' status, the world for the
    agent's command, for ever)."""
    node = AgentNode(CFG, make_bus("agent-d1"), "d1", None, clock=Ticks())
    node.coordinator_present = True  # it follows the coordinator's ticks
    for frame in range(TICK_FRAMES):
        node.step(state(frame))
    back = 8 * TICK_FRAMES  # a tick's frame; the tick hears frames the agent skipped
    assert tick_of(back) is not None and node.outbox.owes_status(back)
    for frame in range(TICK_FRAMES, back + 1):
        node.inputs.add(state(frame))
    acted = node.next_state(0.0)
    assert acted is not None and acted.frame == back - 1
    node.step(acted)
    assert node.outbox.last_status is not None
    assert (node.outbox.last_status.since, node.outbox.last_status.frame) == (TICK_FRAMES,
                                                                             back - 1)
    assert not node.outbox.owes_status(back)
    assert node.next_state(0.0) is None  # and now it waits for the tick
    assert node.inputs.newest() == back
