"""The failsafe the world flies for a silent agent: brake to rest along its way (or hold where
it is), then land slowly, motors off on the ground (and never in the air)."""

from __future__ import annotations

import numpy as np
import pytest

from common.config import load_config
from common.control import Kinematics, PidState, control_step
from common.trajectory import Braking, Leg, stop_distance
from world.failsafe import Failsafe, failsafe_step, on_ground
from world.physics import Physics

CFG = load_config(None, {})
PARAMS, GAINS, SIM, FLIGHT = CFG.drone, CFG.control, CFG.sim, CFG.flight
DT = 1 / SIM.frame_hz
REST = PARAMS.height_m / 2  # the body centre's height resting on the ground [m]
ANCHOR = (1.0, 1.0, 2.0)


def kin(z: float, vz: float = 0.0) -> Kinematics:
    """Level, not turning, at (1, 1, z) [m], climbing at ``vz`` [m/s]."""
    return Kinematics.from_state((1.0, 1.0, z), (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, vz),
                                 (0.0, 0.0, 0.0))


def _state(physics: Physics) -> Kinematics:
    s = physics.state(0)
    return Kinematics.from_state(s.position, s.orientation, s.velocity, s.angular_velocity)


def step(fs: Failsafe, state: Kinematics, t: float) -> np.ndarray:
    return failsafe_step(PARAMS, GAINS, SIM, FLIGHT, fs, state, t, DT)


def test_on_the_ground_the_motors_are_off_and_it_has_landed() -> None:
    fs = Failsafe(np.array([1.0, 1.0, REST]), since=3.0)
    assert on_ground(PARAMS, FLIGHT, kin(REST))
    assert np.all(step(fs, kin(REST), 3.0) == 0.0) and fs.landed


def test_landing_is_final() -> None:
    fs = Failsafe(np.array(ANCHOR), since=0.0, landed=True)
    assert np.all(step(fs, kin(2.0), 1.0) == 0.0)


def test_during_the_hold_it_pushes_back_towards_where_it_was() -> None:
    def thrust(z: float) -> float:
        fs = Failsafe(np.array(ANCHOR), since=5.0)
        return float(np.mean(step(fs, kin(z), 5.0 + SIM.failsafe_hold_s / 2)))

    at = thrust(ANCHOR[2])
    assert at == pytest.approx(PARAMS.hover_rpm, rel=0.02)  # at its anchor: just hover
    assert thrust(ANCHOR[2] - 0.2) > at > thrust(ANCHOR[2] + 0.2)
    assert not on_ground(PARAMS, FLIGHT, kin(ANCHOR[2]))


def test_after_the_hold_it_asks_for_less_than_hover_to_come_down() -> None:
    fs = Failsafe(np.array(ANCHOR), since=0.0)
    rpm = step(fs, kin(ANCHOR[2]), SIM.failsafe_hold_s + 1.0)
    assert 0.0 < float(np.mean(rpm)) < PARAMS.hover_rpm


@pytest.mark.parametrize("z", [0.3, 1.0, 2.0, 5.0])
@pytest.mark.parametrize("vz", [-2.0, 0.0, 2.0])
@pytest.mark.parametrize("held", [0.0, 1.0, 5.0, 30.0])
def test_in_the_air_the_motors_never_stop(z: float, vz: float, held: float) -> None:
    fs = Failsafe(np.array(ANCHOR), since=10.0)
    assert np.all(step(fs, kin(z, vz), 10.0 + held) > 0.0) and not fs.landed


def test_flown_in_pybullet_it_holds_then_descends_slowly_and_switches_off_on_the_ground(
        ) -> None:
    with Physics(PARAMS, SIM.physics_hz, [ANCHOR]) as physics:
        fs = Failsafe(np.array(ANCHOR), since=0.0)
        t, record = 0.0, []
        while t < SIM.failsafe_hold_s + ANCHOR[2] / SIM.failsafe_descent_mps + 5.0:
            s = physics.state(0)
            state = Kinematics.from_state(s.position, s.orientation, s.velocity,
                                          s.angular_velocity)
            rpm = step(fs, state, t)
            record.append((t, *s.position, s.velocity[2], float(rpm.min()), fs.landed))
            physics.set_rpm(0, rpm)
            physics.step(SIM.steps_per_frame)
            t += DT
    times, x, y, z, vz, low, landed = (np.array(c) for c in zip(*record))
    holding = times < SIM.failsafe_hold_s
    assert np.all(np.abs(z[holding] - ANCHOR[2]) < 0.05)  # held where it was
    assert np.all(np.hypot(x - ANCHOR[0], y - ANCHOR[1]) < 0.05)
    assert -vz.min() < SIM.failsafe_descent_mps + 0.15  # came down slowly
    assert landed[-1] and z[-1] < REST + 0.01  # and is down
    first = int(np.argmax(landed))
    assert np.all(low[:first] > 0.0)  # the motors ran until it had touched down
    assert np.all(low[first:] == 0.0)  # and stayed off after
    assert z[first] < REST + FLIGHT.landed_height_m + 0.01


def test_flown_in_pybullet_a_cruising_drone_brakes_to_rest_along_its_way_round_a_corner(
        ) -> None:
    """At 0.7 m/s along x (as fast as a follower takes it, ``agents.follow``), the commands
    stop 0.1 m before a right-angled corner: the world brakes it along its way, round the
    corner, to rest where its reference does, holds there, and never strays from the way."""
    start, speed = (0.0, 0.0, 2.0), 0.7
    leg = Leg(start, (20.0, 0.0, 2.0), speed, 1.0)
    with Physics(PARAMS, SIM.physics_hz, [start]) as physics:
        pid, t = PidState(), 0.0
        while t < leg.duration / 2:  # up to speed
            rpm, pid = control_step(PARAMS, GAINS, _state(physics), leg.at(t), pid, DT)
            physics.set_rpm(0, rpm)
            physics.step(SIM.steps_per_frame)
            t += DT
        last = leg.at(t)
        corner = last.position + [0.1, 0.0, 0.0]
        braking = Braking(last, np.array([corner, corner + [0.0, 3.0, 0.0]]), t)
        fs = Failsafe(braking.rest.copy(), t, pid, braking=braking)
        record = []
        for _ in range(int((braking.duration + 1.0) / DT)):
            state = _state(physics)
            physics.set_rpm(0, step(fs, state, t))
            physics.step(SIM.steps_per_frame)
            t += DT
            record.append(state.position.copy())
    path = np.array(record)
    assert braking.rest[1] - corner[1] == pytest.approx(stop_distance(speed) - 0.1, abs=1e-6)
    off = np.minimum(np.abs(path[:, 1] - corner[1]) + np.maximum(path[:, 0] - corner[0], 0.0),
                     np.abs(path[:, 0] - corner[0]) + np.maximum(corner[1] - path[:, 1], 0.0))
    assert off.max() < 0.1  # on the way: along x up to the corner, then along y
    assert path[:, 1].max() < braking.rest[1] + 0.1  # not past where it was to stop
    assert np.linalg.norm(path[-1] - braking.rest) < 0.05 and not fs.landed  # holding there
