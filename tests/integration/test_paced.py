"""The paced mode (``--realtime``): a world and an agent, each with its own Zenoh session, flying a
real PyBullet drone to the wall clock."""

from __future__ import annotations

import numpy as np

from common.config import load_config
from tests.integration.harness import fly_agents


def test_a_paced_drone_flies_each_frame_on_its_own_command_and_stays_level(make_bus,
                                                                            mission) -> None:
    """The world waits for a frame's command until the frame's slot of wall time is over: a
    prompt agent's command is flown at the frame it answers, as in lockstep. (Flown a frame
    late, the controller's attitude loop rang: 10 rad/s half the time, rotors at their
    limits, and a hard landing now and then.)"""
    cfg = load_config(None, {"name": mission, "drones": 1, "sim.lockstep": False,
                             "sim.realtime_factor": 2.0, "sim.max_sim_time_s": 9.0})
    target = (4.0, 3.0, 2.0)
    flight = fly_agents(cfg, make_bus, {"d1": target})
    states = flight.observer.of("d1")
    assert min(np.linalg.norm(np.subtract(s.position, target)) for s in states) < 0.1
    rates = np.array([np.linalg.norm(s.angular_velocity) for s in states])
    assert len(rates) > 300
    assert np.median(rates) < 0.5, f"median angular rate {np.median(rates):.2f} rad/s"
    # an unloaded machine answers nearly every frame in its slot (a loaded one: flown on the
    # reference of the one before, on the state of now)
    assert flight.world.late_frames < len(rates) // 2
