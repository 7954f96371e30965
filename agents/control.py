"""Cascaded flight controller: position -> velocity -> thrust and attitude -> torques -> rotors.

A pure function of its arguments (``control_step``): no clock, no bus, numpy only. Frames: the
state and setpoint are in the world frame, torques in the body frame, rotor speeds in RPM.

- The position loop turns the position error into a velocity command (plus the path's velocity
  feed-forward), limited to the configured horizontal speed and climb/descent rates.
- The velocity loop (PI, with the path's acceleration feed-forward) asks for an acceleration whose
  horizontal part is limited so that the tilt never exceeds ``max_tilt_deg``.
- That acceleration plus gravity gives the thrust vector: its direction and the yaw setpoint give
  the desired attitude; a geometric attitude controller (Lee et al., 2010) gives body torques.
- The inverse of the paper's mixer matrix gives the rotor speeds. When they saturate, roll and
  pitch keep priority over yaw and both over collective thrust, so attitude authority remains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from common.config import ControlConfig, DroneParams
from common.drone import mixer_matrix

_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True, slots=True)
class Kinematics:
    """Measured state, world frame: position [m], velocity [m/s], rotation matrix body -> world,
    angular velocity [rad/s]."""

    position: np.ndarray
    velocity: np.ndarray
    rotation: np.ndarray
    angular_velocity: np.ndarray

    @staticmethod
    def from_state(position, orientation, velocity, angular_velocity) -> Kinematics:
        """Build from tuples as carried by ``DroneState`` (quaternion x, y, z, w)."""
        return Kinematics(np.asarray(position, float), np.asarray(velocity, float),
                          quat_to_matrix(orientation), np.asarray(angular_velocity, float))


def _zeros() -> np.ndarray:
    return np.zeros(3)


@dataclass(frozen=True, slots=True)
class Setpoint:
    """Where to be [m; world], with feed-forward velocity [m/s] and acceleration [m/s^2] of the
    reference, and the heading [rad, from world x towards y]."""

    position: np.ndarray
    velocity: np.ndarray = field(default_factory=_zeros)
    acceleration: np.ndarray = field(default_factory=_zeros)
    yaw: float = 0.0


@dataclass(frozen=True, slots=True)
class PidState:
    """The controller's memory: the velocity-error integral [m/s * s; world]."""

    vel_integral: tuple[float, float, float] = (0.0, 0.0, 0.0)


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrix of the unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _limit_norm(v: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v * (limit / n) if n > limit else v


def _velocity_command(gains: ControlConfig, state: Kinematics, sp: Setpoint) -> np.ndarray:
    v = sp.velocity + gains.pos_gain * (sp.position - state.position)
    v[:2] = _limit_norm(v[:2], gains.max_speed_mps)
    v[2] = min(max(v[2], -gains.max_descent_mps), gains.max_climb_mps)
    return v


def _acceleration_command(params: DroneParams, gains: ControlConfig, state: Kinematics,
                          sp: Setpoint, pid: PidState, dt: float) -> tuple[np.ndarray, PidState]:
    err = _velocity_command(gains, state, sp) - state.velocity
    integral = np.asarray(pid.vel_integral) + err * dt
    if gains.vel_int_gain > 0:
        integral = _limit_norm(integral, gains.vel_int_limit / gains.vel_int_gain)
    acc = sp.acceleration + gains.vel_gain * err + gains.vel_int_gain * integral
    g = params.gravity
    # keep some thrust always (never a free fall) and within what the rotors can give upright
    acc[2] = min(max(acc[2], -0.7 * g), (params.thrust_to_weight - 1.0) * g * 0.9)
    tilt_room = (g + acc[2]) * math.tan(math.radians(gains.max_tilt_deg))
    acc[:2] = _limit_norm(acc[:2], min(gains.max_accel_mps2, tilt_room))
    return acc, PidState(tuple(float(v) for v in integral))  # type: ignore[arg-type]


def _attitude_torque(params: DroneParams, gains: ControlConfig, state: Kinematics,
                     b3: np.ndarray, yaw: float) -> np.ndarray:
    """Body torques [N m] that turn the body z axis to ``b3`` with heading ``yaw``."""
    b1c = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    b2 = np.cross(b3, b1c)
    n = np.linalg.norm(b2)
    b2 = b2 / n if n > 1e-6 else np.cross(b3, state.rotation[:, 0]) / max(
        np.linalg.norm(np.cross(b3, state.rotation[:, 0])), 1e-9)
    r_des = np.column_stack([np.cross(b2, b3), b2, b3])
    r = state.rotation
    e = 0.5 * (r_des.T @ r - r.T @ r_des)
    e_r = np.array([e[2, 1], e[0, 2], e[1, 0]])
    omega = r.T @ state.angular_velocity  # body rates
    w_att = 2 * math.pi * gains.att_natural_hz
    w_yaw = 2 * math.pi * gains.yaw_natural_hz
    k_r = np.array([w_att**2, w_att**2, w_yaw**2])
    k_w = 2 * gains.att_damping * np.array([w_att, w_att, w_yaw])
    inertia = np.array([params.ixx, params.iyy, params.izz])
    return inertia * (-k_r * e_r - k_w * omega) + np.cross(omega, inertia * omega)


def mix(params: DroneParams, thrust: float, torque: np.ndarray) -> np.ndarray:
    """Rotor speeds [RPM] for collective ``thrust`` [N] and body ``torque`` [N m], saturating
    with priority roll/pitch > yaw > collective thrust."""
    inv = np.linalg.inv(mixer_matrix(params))
    top = params.max_rpm**2
    u_rp = inv[:, 1:3] @ torque[:2]
    u_yaw = inv[:, 3] * torque[2]
    span = float(np.ptp(u_rp))
    if span > top:
        u_rp *= top / span
        u_yaw *= 0.0
    elif np.ptp(u_rp + u_yaw) > top:
        lo, hi = 0.0, 1.0  # largest share of the yaw torque that still fits
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if np.ptp(u_rp + mid * u_yaw) <= top else (lo, mid)
        u_yaw *= lo
    u_att = u_rp + u_yaw
    collective = thrust * inv[0, 0]  # w^2 per rotor for the thrust alone
    collective = min(max(collective, -float(u_att.min())), top - float(u_att.max()))
    return np.sqrt(np.clip(collective + u_att, 0.0, top))


def control_step(params: DroneParams, gains: ControlConfig, state: Kinematics, sp: Setpoint,
                 pid: PidState, dt: float) -> tuple[np.ndarray, PidState]:
    """One control frame of ``dt`` seconds: rotor speeds [RPM] and the controller's next state."""
    acc, pid = _acceleration_command(params, gains, state, sp, pid, dt)
    f = params.mass_kg * (acc + params.gravity * _Z)
    b3 = f / np.linalg.norm(f)
    thrust = float(f @ state.rotation[:, 2])
    torque = _attitude_torque(params, gains, state, b3, sp.yaw)
    return mix(params, max(thrust, 0.0), torque), pid
