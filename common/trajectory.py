"""Moving references for the controller: a straight leg flown with a trapezoidal speed profile.

Pure functions of time [s since the leg began]; positions in the world frame [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from common.control import Setpoint


def trapezoid(distance: float, vmax: float, amax: float, t: float) -> tuple[float, float, float]:
    """Along-track (position [m], speed [m/s], acceleration [m/s^2]) at time ``t`` of a rest-to-
    rest move over ``distance`` with speed limit ``vmax`` and acceleration limit ``amax``."""
    if distance <= 0.0:
        return 0.0, 0.0, 0.0
    t_acc = vmax / amax
    if amax * t_acc**2 > distance:  # never reaches vmax: triangular profile
        t_acc = math.sqrt(distance / amax)
        vmax = amax * t_acc
    t_cruise = (distance - amax * t_acc**2) / vmax
    t_total = 2 * t_acc + t_cruise
    t = min(max(t, 0.0), t_total)
    if t < t_acc:
        return 0.5 * amax * t * t, amax * t, amax
    if t < t_acc + t_cruise:
        return 0.5 * amax * t_acc**2 + vmax * (t - t_acc), vmax, 0.0
    rest = t_total - t
    return distance - 0.5 * amax * rest * rest, amax * rest, (-amax if rest > 0 else 0.0)


def trapezoid_duration(distance: float, vmax: float, amax: float) -> float:
    """Total time [s] of the move of ``trapezoid``."""
    if distance <= 0.0:
        return 0.0
    t_acc = vmax / amax
    if amax * t_acc**2 > distance:
        return 2 * math.sqrt(distance / amax)
    return 2 * t_acc + (distance - amax * t_acc**2) / vmax


@dataclass(frozen=True)
class Leg:
    """A straight move from ``start`` to ``end`` [m; world] at most ``speed`` [m/s] and
    ``accel`` [m/s^2], holding heading ``yaw`` [rad]."""

    start: tuple[float, float, float]
    end: tuple[float, float, float]
    speed: float
    accel: float
    yaw: float = 0.0

    @cached_property
    def length(self) -> float:
        return math.dist(self.end, self.start)

    @cached_property
    def duration(self) -> float:
        return trapezoid_duration(self.length, self.speed, self.accel)

    @cached_property
    def _direction(self) -> np.ndarray:
        return (np.asarray(self.end, float) - self.start) / self.length

    def at(self, t: float) -> Setpoint:
        """The reference ``t`` seconds after the leg began (holds ``end`` afterwards)."""
        start = np.asarray(self.start, float)
        if self.length == 0.0:
            return Setpoint(start, yaw=self.yaw)
        s, v, a = trapezoid(self.length, self.speed, self.accel, t)
        u = self._direction
        return Setpoint(start + s * u, v * u, a * u, self.yaw)


STOP_DECEL_MPS2 = 1.0  # how hard a drone whose commands stop coming brakes along its way


def stop_distance(speed: float, decel: float = STOP_DECEL_MPS2) -> float:
    """How far [m] a drone at ``speed`` [m/s] goes while braking at ``decel`` [m/s^2]."""
    return speed * speed / (2.0 * decel)


@dataclass(frozen=True)
class Braking:
    """The reference of a drone braking to rest along its way: from ``start`` (the reference
    of sim time ``t0`` [s]) through the vertices ``ahead`` (rows x, y, z [m; world]) at
    ``decel`` [m/s^2], to rest at its stopping distance or at the way's end, whichever comes
    first. What the world flies while a drone's commands do not come (``world.failsafe``)."""

    start: Setpoint
    ahead: np.ndarray
    t0: float
    decel: float = STOP_DECEL_MPS2

    @cached_property
    def way(self) -> np.ndarray:
        return np.vstack([np.asarray(self.start.position, float).reshape(1, 3),
                          np.asarray(self.ahead, float).reshape(-1, 3)])

    @cached_property
    def _along(self) -> np.ndarray:
        seg = np.linalg.norm(np.diff(self.way, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(seg)])

    @cached_property
    def speed(self) -> float:
        """The speed [m/s] it starts braking from."""
        return float(np.linalg.norm(self.start.velocity))

    @cached_property
    def length(self) -> float:
        """How far [m] along the way it comes to rest."""
        return min(stop_distance(self.speed, self.decel), float(self._along[-1]))

    @cached_property
    def duration(self) -> float:
        """Sim seconds from ``t0`` until it is at rest."""
        v, a, s = self.speed, self.decel, self.length
        if v <= 0.0:
            return 0.0
        return (v - math.sqrt(max(v * v - 2.0 * a * s, 0.0))) / a

    @cached_property
    def rest(self) -> np.ndarray:
        """Where it comes to rest [m; world]."""
        return self._point(self.length)[0]

    def _point(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """The point ``s`` [m] along the way and the way's direction there."""
        k = int(np.clip(np.searchsorted(self._along, s, side="right") - 1, 0,
                        max(len(self.way) - 2, 0)))
        if len(self.way) < 2 or self._along[k + 1] <= self._along[k]:
            return self.way[min(k, len(self.way) - 1)].copy(), np.zeros(3)
        u = (self.way[k + 1] - self.way[k]) / (self._along[k + 1] - self._along[k])
        return self.way[k] + (s - self._along[k]) * u, u

    def at(self, t: float) -> Setpoint:
        """The reference at sim time ``t`` [s] (at rest, held, from ``t0 + duration`` on)."""
        tau = min(max(t - self.t0, 0.0), self.duration)
        if tau >= self.duration:
            return Setpoint(self.rest.copy(), yaw=self.start.yaw)
        s = self.speed * tau - 0.5 * self.decel * tau * tau
        point, u = self._point(s)
        v = self.speed - self.decel * tau
        return Setpoint(point, v * u, -self.decel * u, self.start.yaw)
