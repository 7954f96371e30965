"""The world node on a clock of the test's own: its wall-clock bounds pass without waiting."""

from __future__ import annotations

import threading

from common.config import load_config
from common.keys import AGENT_ROLE
from common.layout import launch_positions
from common.messages import WORLD
from world.node import WorldNode
from world.physics import Physics


class SteppingClock:
    """Wall time that moves on by ``step`` [s] each time it is read."""

    def __init__(self, step: float) -> None:
        self.now = 0.0
        self.step = step

    def __call__(self) -> float:
        self.now += self.step
        return self.now


def test_the_startup_bound_is_read_on_the_injected_clock(make_bus, mission) -> None:
    cfg = load_config(None, {"name": mission, "drones": 1, "sim.startup_timeout_s": 600.0})
    clock = SteppingClock(400.0)  # two reads pass the 600 s bound
    with Physics(cfg.drone, cfg.sim.physics_hz, launch_positions(cfg)[:1]) as physics:
        world = WorldNode(cfg, make_bus(WORLD), physics, cfg.drone_ids, clock=clock)
        assert not world.wait_for_agents(threading.Event())  # no agent came
    assert clock.now <= 1200.0


def test_an_agent_that_does_not_answer_within_the_bound_is_marked_silent(make_bus,
                                                                         mission) -> None:
    cfg = load_config(None, {"name": mission, "drones": 1, "sim.cmd_timeout_s": 60.0})
    agent = make_bus("agent-d1")
    token = agent.declare_token(AGENT_ROLE, "d1")  # present, but never answers
    clock = SteppingClock(0.0)
    with Physics(cfg.drone, cfg.sim.physics_hz, launch_positions(cfg)[:1]) as physics:
        world = WorldNode(cfg, make_bus(WORLD), physics, cfg.drone_ids, clock=clock)
        assert world.wait_for_agents(threading.Event())
        clock.step = 61.0  # each read of the clock now passes the command bound
        for _ in range(cfg.sim.stale_frames + 2):
            world.step()
        link = world.links["d1"]
        assert not link.responsive and world.silences == 1  # given up on once, not each frame
        assert link.failsafe is not None and link.failsafe.landed  # on the ground: motors off
    token.undeclare()
