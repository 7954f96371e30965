"""A world and agents, each with its own Zenoh session, flying real PyBullet drones in lockstep."""

from __future__ import annotations

import threading
import time

import numpy as np

from agents.node import AgentNode, Outcome
from common.config import load_config
from common.layout import launch_positions
from common.messages import EventKind
from tests.integration.harness import Observer, fly_agents, start_thread
from world.node import WorldNode
from world.physics import Physics


def test_a_drone_flies_from_the_ground_to_5_5_2_and_holds_there(make_bus, mission) -> None:
    cfg = load_config(None, {"name": mission, "drones": 1, "sim.max_sim_time_s": 30.0,
                             "sim.cmd_timeout_s": 5.0})
    target = np.array([5.0, 5.0, 2.0])
    flight = fly_agents(cfg, make_bus, {"d1": tuple(target)})
    assert flight.outcomes["d1"] is Outcome.ARRIVED
    assert flight.world.silences == 0
    states = flight.observer.of("d1")
    t = np.array([s.sim_time for s in states])
    dist = np.array([np.linalg.norm(np.subtract(s.position, target)) for s in states])
    first = int(np.argmax(dist <= 0.1))
    assert dist[first] <= 0.1, "never within 0.1 m of the target"
    held = (t >= t[first]) & (t <= t[first] + 2.0)
    assert t[held][-1] - t[first] >= 2.0 - 1e-9 and np.all(dist[held] <= 0.1)
    assert states[-1].position[2] < cfg.drone.height_m  # and it landed afterwards


def test_lockstep_is_deterministic(make_bus, mission) -> None:
    finals = []
    for run in range(2):
        cfg = load_config(None, {"name": f"{mission}r{run}", "sim.max_sim_time_s": 6.0,
                                 "sim.cmd_timeout_s": 5.0, "drones": 2})
        flight = fly_agents(cfg, make_bus, {"d1": (2.0, 2.0, 1.0), "d2": (3.0, 1.0, 1.5)})
        finals.append(flight.final)
        assert flight.world.frame == 288 and flight.world.silences == 0
    assert finals[0] == finals[1]
    assert finals[0][0].position != finals[0][1].position


def test_a_silent_agent_stalls_the_world_once_its_drone_lands_and_it_is_taken_back(
        make_bus, mission) -> None:
    cfg = load_config(None, {"name": mission, "drones": 1, "sim.cmd_timeout_s": 0.5,
                             "flight.hold_s": 60.0})
    target = (1.0, 1.0, 1.5)
    rest = cfg.drone.height_m / 2
    observer = Observer(make_bus("observer"))
    world_bus = make_bus("world")
    agent = AgentNode(cfg, make_bus("agent-d1"), "d1", target)
    stop, resume = threading.Event(), threading.Event()

    def flaky() -> None:
        """Answers until 6 s of sim time, then keeps its session and token but stays silent
        until ``resume``, then answers again."""
        while not stop.is_set():
            state = agent.next_state(0.05)
            if state is not None and (state.sim_time < 6.0 or resume.is_set()):
                agent.step(state)

    thread, _ = start_thread(flaky)
    with Physics(cfg.drone, cfg.sim.physics_hz, launch_positions(cfg)[:cfg.drones]) as physics:
        world = WorldNode(cfg, world_bus, physics, cfg.drone_ids)
        assert world.wait_for_agents(stop)
        link = world.links["d1"]
        deadline = time.monotonic() + 60
        while world.sim_time < 40.0 and time.monotonic() < deadline:
            world.step()
            if link.failsafe is not None and link.failsafe.landed:
                resume.set()
            if resume.is_set() and not link.responsive:
                time.sleep(0.001)  # the world does not wait for a silent agent: let it answer
        final = physics.state(0)
    stop.set()
    thread.join(5)
    assert world.sim_time >= 40.0
    assert world.silences == 1  # waited out the bound once, not at every frame
    kinds = [k for k, _ in observer.kinds()]
    for kind in (EventKind.AGENT_SILENT, EventKind.FAILSAFE, EventKind.FAILSAFE_LANDED,
                 EventKind.AGENT_BACK):
        assert kind.value in kinds
    states = observer.of("d1")
    failsafe = [s for s in states if s.failsafe]
    assert failsafe and failsafe[-1].position[2] < rest + 0.01  # it landed under the failsafe
    descent = max(-s.velocity[2] for s in failsafe)
    assert descent < cfg.sim.failsafe_descent_mps + 0.15  # slowly, motors never cut in the air
    assert not states[-1].failsafe
    assert np.linalg.norm(np.subtract(final.position, target)) < 0.1
