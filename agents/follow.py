"""Path following with a look-ahead (the paper's III.D.3), pure and frame by frame.

At each control frame the drone looks at the path's vertices within ``lookahead_m`` of it and
flies towards the one furthest along the path (or, if none is that close, towards the next
vertex), at the cruise speed, slowing down so that it can stop at the end, with the change of
velocity per frame limited by the acceleration. Altitude is held at ``altitude`` [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agents.control import Setpoint


def densify(path: list[tuple[float, float]], spacing: float) -> np.ndarray:
    """Vertices (rows x, y) at most ``spacing`` [m] apart along ``path``."""
    out = [np.asarray(path[0], float)]
    for a, b in zip(path, path[1:]):
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = max(1, math.ceil(np.linalg.norm(b - a) / spacing))
        out.extend(a + (b - a) * (k / n) for k in range(1, n + 1))
    return np.array(out)


@dataclass(frozen=True)
class Follower:
    """Progress along a densified path: the current target vertex and the last velocity
    command [m/s; world, horizontal]."""

    path: np.ndarray
    target: int = 0
    velocity: tuple[float, float] = (0.0, 0.0)

    @property
    def goal(self) -> np.ndarray:
        return self.path[-1]

    def remaining(self, xy: np.ndarray) -> float:
        """Distance [m] left: to the target vertex, then along the path to its end."""
        tail = np.linalg.norm(np.diff(self.path[self.target:], axis=0), axis=1).sum()
        return float(np.linalg.norm(self.path[self.target] - xy) + tail)


def follow_step(f: Follower, xy: np.ndarray, altitude: float, speed: float, accel: float,
                lookahead: float, dt: float) -> tuple[Setpoint, Follower]:
    """The setpoint for this frame and the follower's next state; ``xy`` is the drone's
    horizontal position [m; world]."""
    ahead = f.path[f.target:]
    near = np.flatnonzero(np.linalg.norm(ahead - xy, axis=1) <= lookahead)
    target = f.target + (int(near[-1]) if len(near) else 0)
    f = Follower(f.path, target, f.velocity)
    to_target = f.path[target] - xy
    distance = float(np.linalg.norm(to_target))
    v_want = np.zeros(2)
    if distance > 1e-6:
        v_want = to_target / distance * min(speed, math.sqrt(2 * accel * f.remaining(xy)))
    change = v_want - np.asarray(f.velocity)
    limit = accel * dt
    n = float(np.linalg.norm(change))
    if n > limit:
        change *= limit / n
    v = np.asarray(f.velocity) + change
    if target == len(f.path) - 1 and distance < 0.05:
        v = np.zeros(2)  # at the end: hold it
        sp = Setpoint(np.array([*f.path[-1], altitude]))
    else:
        sp = Setpoint(np.array([xy[0] + v[0] * dt, xy[1] + v[1] * dt, altitude]),
                      np.array([v[0], v[1], 0.0]))
    return sp, Follower(f.path, target, (float(v[0]), float(v[1])))
