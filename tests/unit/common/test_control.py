"""The cascaded controller, flown against real PyBullet physics without the bus."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from common.config import ControlConfig, DroneParams
from common.control import Kinematics, PidState, Setpoint, control_step, mix
from common.drone import mixer_matrix
from common.frames import quat_matrix
from world.physics import Physics

PARAMS = DroneParams()
GAINS = ControlConfig()
DT = 1 / 48


def fly(setpoint: Callable[[float], Setpoint], seconds: float,
        start: tuple[float, float, float] = (0.0, 0.0, PARAMS.height_m / 2)):
    """Fly one drone for ``seconds``; return times, positions, tilts [rad] and commands."""
    rows = []
    with Physics(PARAMS, 240, [start]) as physics:
        pid = PidState()
        for k in range(round(seconds / DT)):
            s = physics.state(0)
            kin = Kinematics.from_state(s.position, s.orientation, s.velocity, s.angular_velocity)
            rpm, pid = control_step(PARAMS, GAINS, kin, setpoint(k * DT), pid, DT)
            tilt = math.acos(max(-1.0, min(1.0, kin.rotation[2, 2])))
            rows.append((k * DT, kin.position, tilt, rpm))
            physics.set_rpm(0, rpm)
            physics.step(5)
    t, pos, tilt, rpm = zip(*rows)
    return np.array(t), np.array(pos), np.array(tilt), np.array(rpm)


def test_steady_hover_command_is_the_theoretical_hover_speed() -> None:
    hover = math.sqrt(PARAMS.mass_kg * PARAMS.gravity / (4 * PARAMS.kf))
    assert hover == pytest.approx(14468, abs=1)
    t, pos, _, rpm = fly(lambda _t: Setpoint(np.array([0.0, 0.0, 1.0])), 8.0)
    steady = rpm[t > 6.0]
    assert np.all(np.abs(steady / hover - 1.0) < 0.005)
    assert np.linalg.norm(pos[-1] - [0, 0, 1]) < 0.01


def test_a_far_single_setpoint_from_the_ground_is_flown_without_flipping() -> None:
    """gym-pybullet-drones' DSLPIDControl flips 0.7 s after this command; ours must not."""
    goal = np.array([5.0, 5.0, 2.0])
    _, pos, tilt, rpm = fly(lambda _t: Setpoint(goal), 12.0)
    assert tilt.max() < math.radians(GAINS.max_tilt_deg + 5)
    assert pos[:, 2].min() > 0.0
    assert np.all((rpm >= 0) & (rpm <= PARAMS.max_rpm + 1e-6))
    assert np.linalg.norm(pos[-1] - goal) < 0.05


def test_velocity_feed_forward_keeps_a_moving_setpoint_tight() -> None:
    speed = 1.0

    def along_x(t: float) -> Setpoint:
        x = speed * max(0.0, t - 3.0)
        return Setpoint(np.array([x, 0.0, 1.0]), np.array([speed if t > 3 else 0.0, 0, 0]))

    t, pos, _, _ = fly(along_x, 10.0, start=(0.0, 0.0, 1.0))
    cruising = (t > 5.0)
    err = pos[cruising, 0] - speed * (t[cruising] - 3.0)
    assert np.sqrt(np.mean(err**2)) < 0.03


@given(torque=st.tuples(*[st.floats(-1e-2, 1e-2)] * 3), thrust=st.floats(0.0, 2.0))
def test_mixing_saturates_within_limits_and_keeps_roll_pitch_direction(torque, thrust) -> None:
    rpm = mix(PARAMS, thrust, np.array(torque))
    assert np.all(rpm >= 0) and np.all(rpm <= PARAMS.max_rpm * (1 + 1e-9))
    got = mixer_matrix(PARAMS) @ rpm**2
    want = np.array(torque[:2])
    if np.linalg.norm(want) > 1e-6:
        assert got[1:3] @ want >= -1e-12  # never pushes roll/pitch the wrong way


def test_mixing_is_exact_inside_the_limits() -> None:
    want = np.array([0.3, 1e-5, -2e-5, 3e-7])
    rpm = mix(PARAMS, want[0], want[1:])
    assert mixer_matrix(PARAMS) @ rpm**2 == pytest.approx(want, rel=1e-9, abs=1e-12)


def test_control_step_is_a_pure_function() -> None:
    kin = Kinematics(np.array([0.1, 0.2, 0.9]), np.array([0.1, 0.0, -0.1]),
                     quat_matrix((0.02, -0.01, 0.1, math.sqrt(1 - 0.0105))), np.zeros(3))
    sp = Setpoint(np.array([1.0, 1.0, 1.0]))
    a = control_step(PARAMS, GAINS, kin, sp, PidState(), DT)
    b = control_step(PARAMS, GAINS, kin, sp, PidState(), DT)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    assert np.array_equal(sp.position, [1.0, 1.0, 1.0])
