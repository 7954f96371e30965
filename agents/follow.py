"""Path following with a look-ahead (the paper's III.D.3), pure and frame by frame.

At each control frame the drone looks at the path's vertices within ``lookahead_m`` of it and
flies towards the one furthest along the path (or, if none is that close, towards the next
vertex; never past a sharp corner it has not reached: the shortcut would not be checked), at the
cruise speed, slowing down so that it can stop at the end and take each corner
no faster than its angle allows, with the change of velocity per frame limited by the
acceleration. Altitude is held at ``altitude`` [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agents.control import Setpoint

CORNER_DRIFT_M = 0.05  # how far the drone may drift outwards while turning at a corner
CORNER_HORIZON = 16  # vertices ahead whose corners limit the speed
SHARP_CORNER = 0.5  # sine of the turn (30 degrees) from which a corner is not cut
CORNER_REACHED_M = 0.15  # a sharp corner counts as rounded this near


def densify_marked(path: list[tuple[float, float]],
                   spacing: float) -> tuple[np.ndarray, list[int]]:
    """Vertices (rows x, y) at most ``spacing`` [m] apart along ``path``, and the row of each of
    ``path``'s own vertices among them."""
    out = [np.asarray(path[0], float)]
    marks = [0]
    for a, b in zip(path, path[1:]):
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = max(1, math.ceil(np.linalg.norm(b - a) / spacing))
        out.extend(a + (b - a) * (k / n) for k in range(1, n + 1))
        marks.append(len(out) - 1)
    return np.array(out), marks


def densify(path: list[tuple[float, float]], spacing: float) -> np.ndarray:
    """Vertices (rows x, y) at most ``spacing`` [m] apart along ``path``."""
    return densify_marked(path, spacing)[0]


def corner_factors(path: np.ndarray) -> np.ndarray:
    """Per vertex, the sine of the turn there (0 = straight on, 1 = a right angle or sharper):
    the share of the speed that must be cancelled sideways. The ends count as straight."""
    out = np.zeros(len(path))
    if len(path) < 3:
        return out
    d = np.diff(path, axis=0)
    n = np.linalg.norm(d, axis=1)
    n[n == 0] = 1.0
    u = d / n[:, None]
    cos = np.einsum("ij,ij->i", u[:-1], u[1:])
    out[1:-1] = np.where(cos > 0, np.sqrt(np.clip(1 - cos**2, 0.0, 1.0)), 1.0)
    return out


def corner_speed(factor: np.ndarray, speed: float, accel: float) -> np.ndarray:
    """The speed [m/s] a corner of sine ``factor`` is taken at: the sideways velocity
    ``v * factor``, cancelled at ``accel``, drifts at most ``CORNER_DRIFT_M`` outwards."""
    sideways = math.sqrt(2 * accel * CORNER_DRIFT_M)
    return np.minimum(speed, sideways / np.maximum(factor, 1e-9))


@dataclass(frozen=True)
class Follower:
    """Progress along a densified path: the current target vertex and the last velocity
    command [m/s; world, horizontal]."""

    path: np.ndarray
    target: int = 0
    velocity: tuple[float, float] = (0.0, 0.0)
    corners: np.ndarray | None = None  # ``corner_factors(path)``, computed once
    near: int = 0  # the vertex nearest the drone (it only moves on)

    def __post_init__(self) -> None:
        if self.corners is None:
            object.__setattr__(self, "corners", corner_factors(self.path))

    def corner_limit(self, xy: np.ndarray, speed: float, accel: float) -> float:
        """The highest speed [m/s] from which every corner within the horizon ahead of the
        drone (from its nearest vertex on, so also a corner the look-ahead target has already
        rounded) can be slowed down for, each to its ``corner_speed``."""
        end = min(len(self.path), self.near + CORNER_HORIZON)
        c = self.corners[self.near:end]  # type: ignore[index]
        if not len(c) or c.max() <= 0.0:
            return speed
        seg = np.linalg.norm(np.diff(self.path[self.near:end], axis=0), axis=1)
        dist = np.concatenate([[0.0], np.cumsum(seg)]) + float(
            np.linalg.norm(self.path[self.near] - xy))
        v_corner = corner_speed(c, speed, accel)
        # brake with half the acceleration: the other half turns the velocity meanwhile
        return float(np.min(np.sqrt(v_corner**2 + accel * dist)))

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
    corners = f.corners if f.corners is not None else corner_factors(f.path)
    for k in f.target + np.flatnonzero(corners[f.target:target] > SHARP_CORNER):
        if np.linalg.norm(f.path[k] - xy) > CORNER_REACHED_M:
            target = int(k)  # fly to a sharp corner itself: cutting it is not checked
            break
    window = f.path[f.near:target + 1]
    near = f.near + int(np.argmin(np.linalg.norm(window - xy, axis=1))) if len(window) else f.near
    f = Follower(f.path, target, f.velocity, f.corners, near)
    to_target = f.path[target] - xy
    distance = float(np.linalg.norm(to_target))
    v_want = np.zeros(2)
    if distance > 1e-6:
        cap = min(speed, math.sqrt(2 * accel * f.remaining(xy)), f.corner_limit(xy, speed, accel))
        v_want = to_target / distance * cap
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
    return sp, Follower(f.path, target, (float(v[0]), float(v[1])), f.corners, near)
