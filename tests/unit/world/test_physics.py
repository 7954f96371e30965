"""PyBullet against the paper's Section II Newton-Euler equations, integrated in numpy."""

from __future__ import annotations

import itertools

import numpy as np
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from common.config import DroneParams
from common.drone import body_wrench
from world.physics import Physics

FRAME_S = 1 / 48


def rotor_sequence(params: DroneParams, t: float) -> np.ndarray:
    """A non-trivial rotor-speed schedule [RPM], held constant over each control frame."""
    k = np.floor(t / FRAME_S) * FRAME_S
    phase = np.array([0.0, 1.3, 2.1, 4.0])
    freq = np.array([1.0, 1.7, 0.6, 2.3])
    return params.hover_rpm * (1.0 + 0.006 * np.sin(2 * np.pi * freq * k + phase) + 0.004)


def newton_euler(params: DroneParams, t: float, y: np.ndarray) -> np.ndarray:
    """d/dt of [p (3), v (3), q xyzw (4), omega_body (3)] under rotor thrust and drag torque."""
    v, q, w = y[3:6], y[6:10], y[10:13]
    r = Rotation.from_quat(q).as_matrix()
    thrust, *torque = body_wrench(params, rotor_sequence(params, t))
    acc = r @ np.array([0.0, 0.0, thrust]) / params.mass_kg - np.array([0, 0, params.gravity])
    inertia = np.array([params.ixx, params.iyy, params.izz])
    w_dot = (np.asarray(torque) - np.cross(w, inertia * w)) / inertia
    x, y_, z, s = q
    q_dot = 0.5 * np.array([s * w[0] + y_ * w[2] - z * w[1], s * w[1] + z * w[0] - x * w[2],
                            s * w[2] + x * w[1] - y_ * w[0], -x * w[0] - y_ * w[1] - z * w[2]])
    return np.concatenate([v, acc, q_dot, w_dot])


def test_pybullet_follows_the_newton_euler_equations_for_one_second() -> None:
    params = DroneParams()
    start = (0.0, 0.0, 2.0)  # in the air: no ground contact
    with Physics(params, 240, [start]) as physics:
        for frame in range(48):
            physics.set_rpm(0, rotor_sequence(params, frame * FRAME_S + 1e-9))
            physics.step(5)
        final = physics.state(0)
    y0 = np.array([*start, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0], dtype=float)
    breaks = np.arange(49) * FRAME_S
    y = y0
    for a, b in itertools.pairwise(breaks):  # integrate frame by frame: the input jumps
        sol = solve_ivp(lambda t, s: newton_euler(params, t, s), (a, b), y,
                        t_eval=[b], rtol=1e-10, atol=1e-12, args=(), first_step=1e-4)
        y = sol.y[:, -1]
        y[6:10] /= np.linalg.norm(y[6:10])
    moved = np.linalg.norm(np.subtract(final.position, start))
    angle = (Rotation.from_quat(final.orientation) * Rotation.from_quat(y[6:10]).inv()).magnitude()
    tilt = Rotation.from_quat(y[6:10]).magnitude()
    assert moved > 0.05 and tilt > 0.05  # the schedule really moves and turns the drone
    # tolerance: PyBullet integrates semi-implicitly at 240 Hz; 1 cm and 0.01 rad after 1 s
    assert np.linalg.norm(np.subtract(final.position, y[:3])) < 0.01
    assert angle < 0.01
