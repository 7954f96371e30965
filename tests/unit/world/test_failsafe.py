"""The failsafe the world flies for a silent agent: hold where it is, then land slowly, motors
off on the ground (and never in the air)."""

from __future__ import annotations

import numpy as np
import pytest

from common.config import load_config
from common.control import Kinematics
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
