"""Quadrotor geometry and the paper's Section II rotor model, shared by the world and the agents.

X configuration, body frame x forward, y left, z up. Rotor i sits at ``rotor_positions()[i]``;
its lift is F_i = kf * w_i^2 along body z and its drag torque about body z is
M_i = km * w_i^2 with sign ``SPIN[i]`` (diagonal rotors turn the same way). w is in RPM.
"""

from __future__ import annotations

import numpy as np

from common.config import DroneParams

# reaction torque sign about body z of rotors 0..3 (front-right, back-right, back-left, front-left)
SPIN = np.array([-1.0, 1.0, -1.0, 1.0])
_CORNERS = np.array([[1.0, -1.0], [-1.0, -1.0], [-1.0, 1.0], [1.0, 1.0]]) / np.sqrt(2.0)


def rotor_positions(params: DroneParams) -> np.ndarray:
    """(4, 3) rotor hub positions [m; body frame]."""
    xy = _CORNERS * params.arm_m
    return np.column_stack([xy, np.zeros(4)])


def mixer_matrix(params: DroneParams) -> np.ndarray:
    """M with [thrust N, tau_x, tau_y, tau_z N m] = M @ w^2 (w in RPM, body frame)."""
    pos = rotor_positions(params)
    kf, km = params.kf, params.km
    return np.vstack([
        np.full(4, kf),
        kf * pos[:, 1],  # r x F with F along +z: tau_x = y F
        -kf * pos[:, 0],  # tau_y = -x F
        km * SPIN,
    ])


def body_wrench(params: DroneParams, rpm: np.ndarray) -> np.ndarray:
    """[thrust, tau_x, tau_y, tau_z] in the body frame for rotor speeds ``rpm``."""
    wrench: np.ndarray = mixer_matrix(params) @ (np.asarray(rpm, dtype=float) ** 2)
    return wrench
