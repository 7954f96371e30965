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
from functools import cache

import numpy as np

from common.config import ControlConfig, DroneParams
from common.drone import mixer_matrix
from common.frames import Vector, quat_matrix


@dataclass(frozen=True, slots=True)
class Kinematics:
    """Measured state, world frame: position [m], velocity [m/s], rotation matrix body -> world,
    angular velocity [rad/s]."""

    position: np.ndarray
    velocity: np.ndarray
    rotation: np.ndarray
    angular_velocity: np.ndarray

    @staticmethod
    def from_state(position: Vector, orientation: Vector, velocity: Vector,
                   angular_velocity: Vector) -> Kinematics:
        """Build from tuples as carried by ``DroneState`` (quaternion x, y, z, w)."""
        return Kinematics(np.asarray(position, float), np.asarray(velocity, float),
                          quat_matrix(orientation), np.asarray(angular_velocity, float))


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


Vec = tuple[float, float, float]


def _limit_xy(x: float, y: float, limit: float) -> tuple[float, float]:
    n = math.hypot(x, y)
    return (x * limit / n, y * limit / n) if n > limit else (x, y)


def _cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _unit(v: Vec) -> tuple[Vec, float]:
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    return ((v[0] / n, v[1] / n, v[2] / n) if n > 0 else v), n


# The loops below work on plain floats: on 3-vectors numpy's per-call overhead (about 1 us
# per operation, 15 us per np.cross) would be most of the controller's cost at 48 Hz.


def _acceleration_command(params: DroneParams, gains: ControlConfig, state: Kinematics,
                          sp: Setpoint, pid: PidState, dt: float) -> tuple[Vec, PidState]:
    """Acceleration [m/s^2; world] that the thrust must give, and the new integrator."""
    pos, vel = state.position.tolist(), state.velocity.tolist()
    ref, ff_v, ff_a = sp.position.tolist(), sp.velocity.tolist(), sp.acceleration.tolist()
    kp = gains.pos_gain
    cmd = [ff_v[i] + kp * (ref[i] - pos[i]) for i in range(3)]
    cmd[0], cmd[1] = _limit_xy(cmd[0], cmd[1], gains.max_speed_mps)
    cmd[2] = min(max(cmd[2], -gains.max_descent_mps), gains.max_climb_mps)
    err = [cmd[i] - vel[i] for i in range(3)]
    integral = [pid.vel_integral[i] + err[i] * dt for i in range(3)]
    if gains.vel_int_gain > 0:
        limit = gains.vel_int_limit / gains.vel_int_gain
        n = math.sqrt(sum(v * v for v in integral))
        if n > limit:
            integral = [v * limit / n for v in integral]
    kv, ki = gains.vel_gain, gains.vel_int_gain
    acc = [ff_a[i] + kv * err[i] + ki * integral[i] for i in range(3)]
    g = params.gravity
    # keep some thrust always (never a free fall) and within what the rotors can give upright
    acc[2] = min(max(acc[2], -0.7 * g), (params.thrust_to_weight - 1.0) * g * 0.9)
    tilt_room = (g + acc[2]) * math.tan(math.radians(gains.max_tilt_deg))
    acc[0], acc[1] = _limit_xy(acc[0], acc[1], min(gains.max_accel_mps2, tilt_room))
    return (acc[0], acc[1], acc[2]), PidState((integral[0], integral[1], integral[2]))


def _dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _attitude_torque(params: DroneParams, gains: ControlConfig, rot: list[list[float]],
                     omega_world: Vec, b3: Vec, yaw: float) -> Vec:
    """Body torques [N m] that turn the body z axis to ``b3`` with heading ``yaw``;
    ``rot`` is the body -> world rotation matrix as nested lists."""
    c0 = (rot[0][0], rot[1][0], rot[2][0])  # body axes in the world frame
    c1 = (rot[0][1], rot[1][1], rot[2][1])
    c2 = (rot[0][2], rot[1][2], rot[2][2])
    b2, n = _unit(_cross(b3, (math.cos(yaw), math.sin(yaw), 0.0)))
    if n < 1e-6:  # thrust along the heading (never in practice): keep the current heading
        b2, _ = _unit(_cross(b3, c0))
    b1 = _cross(b2, b3)
    # with m = [b1 b2 b3]^T rot, the attitude error is the vee of (m - m^T) / 2 (Lee et al.)
    e_r = (0.5 * (_dot(b3, c1) - _dot(b2, c2)), 0.5 * (_dot(b1, c2) - _dot(b3, c0)),
           0.5 * (_dot(b2, c0) - _dot(b1, c1)))
    w = (_dot(c0, omega_world), _dot(c1, omega_world), _dot(c2, omega_world))  # body rates
    w_att = 2 * math.pi * gains.att_natural_hz
    w_yaw = 2 * math.pi * gains.yaw_natural_hz
    d = 2 * gains.att_damping
    j = (params.ixx, params.iyy, params.izz)
    gyro = _cross(w, (j[0] * w[0], j[1] * w[1], j[2] * w[2]))
    return (j[0] * (-w_att * w_att * e_r[0] - d * w_att * w[0]) + gyro[0],
            j[1] * (-w_att * w_att * e_r[1] - d * w_att * w[1]) + gyro[1],
            j[2] * (-w_yaw * w_yaw * e_r[2] - d * w_yaw * w[2]) + gyro[2])


@cache
def _mixer_inverse(params: DroneParams) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(v) for v in row) for row in np.linalg.inv(mixer_matrix(params)))


def mix(params: DroneParams, thrust: float, torque: np.ndarray | Vec) -> np.ndarray:
    """Rotor speeds [RPM] for collective ``thrust`` [N] and body ``torque`` [N m], saturating
    with priority roll/pitch > yaw > collective thrust."""
    inv = _mixer_inverse(params)
    top = params.max_rpm**2
    tx, ty, tz = (float(v) for v in torque)
    u_rp = [row[1] * tx + row[2] * ty for row in inv]
    u_yaw = [row[3] * tz for row in inv]
    span = max(u_rp) - min(u_rp)
    share = 1.0  # of the yaw torque that fits beside roll and pitch
    if span > top:
        u_rp = [u * top / span for u in u_rp]
        share = 0.0
    elif max(a + b for a, b in zip(u_rp, u_yaw)) - min(a + b for a, b in zip(u_rp, u_yaw)) > top:
        lo, hi = 0.0, 1.0
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            both = [a + mid * b for a, b in zip(u_rp, u_yaw)]
            lo, hi = (mid, hi) if max(both) - min(both) <= top else (lo, mid)
        share = lo
    u_att = [a + share * b for a, b in zip(u_rp, u_yaw)]
    collective = thrust * inv[0][0]  # w^2 per rotor for the thrust alone
    collective = min(max(collective, -min(u_att)), top - max(u_att))
    return np.array([math.sqrt(min(max(u + collective, 0.0), top)) for u in u_att])


def control_step(params: DroneParams, gains: ControlConfig, state: Kinematics, sp: Setpoint,
                 pid: PidState, dt: float) -> tuple[np.ndarray, PidState]:
    """One control frame of ``dt`` seconds: rotor speeds [RPM] and the controller's next state."""
    acc, pid = _acceleration_command(params, gains, state, sp, pid, dt)
    m, g = params.mass_kg, params.gravity
    b3, f_norm = _unit((m * acc[0], m * acc[1], m * (acc[2] + g)))
    rot = state.rotation.tolist()
    thrust = f_norm * (b3[0] * rot[0][2] + b3[1] * rot[1][2] + b3[2] * rot[2][2])
    omega = state.angular_velocity.tolist()
    torque = _attitude_torque(params, gains, rot, (omega[0], omega[1], omega[2]), b3, sp.yaw)
    return mix(params, max(thrust, 0.0), torque), pid


TOUCHDOWN_SPEED = 0.25  # m/s: slower than this, low enough, counts as landed


def touched_down(height: float, speed: float, rest_height: float, margin: float) -> bool:
    """True when the body centre is within ``margin`` [m] of its resting height and the drone
    moves slower than ``TOUCHDOWN_SPEED``."""
    return height <= rest_height + margin and speed < TOUCHDOWN_SPEED
