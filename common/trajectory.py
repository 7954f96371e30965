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
