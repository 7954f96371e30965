"""The world node on a clock of the test's own: its wall-clock bounds pass without waiting."""

from __future__ import annotations

import threading

from common.config import load_config
from common.keys import AGENT_ROLE
from common.layout import launch_positions
from common.messages import COORDINATOR, WORLD, DroneState, RotorCommand, Tick
from common.ticks import LEAD_FRAMES, TICK_FRAMES
from world.node import WorldNode
from world.physics import Physics

DT = 1 / 48  # one control frame [sim s]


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


def test_a_tick_stamped_for_frame_k_is_acted_on_at_k_not_before(make_bus, mission) -> None:
    """The coordinator's final tick arrives before frame 0: the world flies every frame up to
    the one it is stamped with and stops there."""
    cfg = load_config(None, {"name": mission, "drones": 1, "rescuers": 0,
                             "sim.startup_timeout_s": 1.0})
    coordinator = make_bus(COORDINATOR)
    token = coordinator.declare_token(COORDINATOR, COORDINATOR)
    ticks = coordinator.publisher(coordinator.keys.mission_tick)
    with Physics(cfg.drone, cfg.sim.physics_hz, launch_positions(cfg)[:1]) as physics:
        world = WorldNode(cfg, make_bus(WORLD), physics, cfg.drone_ids, coordinator=True)
        world.wait_for_agents(threading.Event())  # no agent comes; the coordinator does
        assert world.coordinator.present
        last = LEAD_FRAMES + TICK_FRAMES
        for frame, phase in ((LEAD_FRAMES, "scanning"), (last, "complete")):
            ticks.put(Tick(COORDINATOR, frame, (frame - LEAD_FRAMES) * DT, phase, 0, (), ()))
        for _ in range(2 * last):
            world.step()
            if world.frame < last:
                assert not world.mission_over
    assert world.frame == last and world.mission_over
    token.undeclare()


def test_a_release_with_the_command_of_frame_k_drops_the_package_at_k(make_bus,
                                                                     mission) -> None:
    cfg = load_config(None, {"name": mission, "drones": 1, "rescuers": 0})
    agent = make_bus("agent-d1")
    cmds = agent.publisher(agent.keys.drone_cmd("d1"))
    agent.subscribe(agent.keys.drone_state("d1"), DroneState, lambda _k, s: cmds.put(
        RotorCommand("d1", s.frame, (0.0,) * 4, s.frame == 10)))
    token = agent.declare_token(AGENT_ROLE, "d1")
    with Physics(cfg.drone, cfg.sim.physics_hz, launch_positions(cfg)[:1]) as physics:
        world = WorldNode(cfg, make_bus(WORLD), physics, cfg.drone_ids)
        assert world.wait_for_agents(threading.Event())
        for _ in range(20):
            world.step()
        assert world.silences == 0
        (package,) = world.packages
        assert package.drone == "d1" and package.dropped_at == 10 * DT
    token.undeclare()
