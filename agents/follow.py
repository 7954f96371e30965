"""Path following with a look-ahead (the paper's III.D.3), pure and frame by frame.

At each control frame the drone flies towards the furthest vertex of the path within
``lookahead_m`` of it (and not much further along the path, so that a loop of the path is never
skipped) whose chord from the drone strays at most ``CUT_M`` from the path, or no further than
the drone itself is from it: a corner is cut only that little (the sharper, the nearer to it the
cut starts), and a drone that drifted off the path heads back to it, never further away. It
flies at the cruise speed, slowing down so that it can stop at the end and take each corner no
faster than its angle allows, with the change of velocity per frame limited by the acceleration
(and fed forward to the controller, so that the drone turns when the command does). Altitude is
held at ``altitude`` [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agents.budget import Budget, unbounded
from common.control import Setpoint
from common.geometry import path_length

CUT_M = 0.1  # how far the chord flown may stray from the path where it cuts a corner
CORNER_DRIFT_M = 0.1  # how far the drone may drift outwards while turning at a corner
CORNER_HORIZON = 16  # vertices ahead whose corners limit the speed
BRAKE_SHARE = 0.5  # of the acceleration, to slow down for a corner (the rest turns meanwhile)
ALONG_LOOKAHEADS = 1.5  # a target is at most this many look-aheads along the path ahead
CHORD_STEP_M = 0.05  # a chord's distance from the path is checked at points this far apart


def densify_marked(path: list[tuple[float, float]],
                   spacing: float) -> tuple[np.ndarray, list[int]]:
    """Vertices (rows x, y) at most ``spacing`` [m] apart along ``path``, and the row of each of
    ``path``'s own vertices among them."""
    out = [np.asarray(path[0], float)]
    marks = [0]
    for p, q in zip(path, path[1:]):
        a, b = np.asarray(p, float), np.asarray(q, float)
        n = max(1, math.ceil(np.linalg.norm(b - a) / spacing))
        out.extend(a + (b - a) * (k / n) for k in range(1, n + 1))
        marks.append(len(out) - 1)
    return np.array(out), marks


def densify(path: list[tuple[float, float]], spacing: float) -> np.ndarray:
    """Vertices (rows x, y) at most ``spacing`` [m] apart along ``path``."""
    return densify_marked(path, spacing)[0]


def corner_angles(path: np.ndarray) -> np.ndarray:
    """Per vertex, the angle [rad] the path turns by there (0 = straight on, pi = back); the
    ends count as straight."""
    out = np.zeros(len(path))
    if len(path) < 3:
        return out
    d = np.diff(path, axis=0)
    n = np.linalg.norm(d, axis=1)
    n[n == 0] = 1.0
    u = d / n[:, None]
    cos = np.einsum("ij,ij->i", u[:-1], u[1:])
    out[1:-1] = np.arccos(np.clip(cos, -1.0, 1.0))
    return out


def corner_speed(angle: np.ndarray, speed: float, accel: float) -> np.ndarray:
    """The speed [m/s] a corner turning by ``angle`` [rad] is taken at: the share of the
    velocity that must be cancelled sideways (the sine of the turn, all of it from a right
    angle on), cancelled at ``accel``, drifts at most ``CORNER_DRIFT_M`` outwards."""
    factor = np.where(angle < math.pi / 2, np.sin(angle), 1.0)
    sideways = math.sqrt(2 * accel * CORNER_DRIFT_M)
    return np.minimum(speed, sideways / np.maximum(factor, 1e-9))


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Per point (rows x, y), the distance [m] to the polyline ``line`` (rows x, y)."""
    if len(line) == 1:
        return np.linalg.norm(points - line[0], axis=1)
    a, ab = line[:-1], np.diff(line, axis=0)
    length2 = np.einsum("ij,ij->i", ab, ab)
    length2[length2 == 0] = 1.0
    ap = points[:, None, :] - a[None]
    s = np.clip(np.einsum("pij,ij->pi", ap, ab) / length2, 0.0, 1.0)
    foot = a[None] + s[..., None] * ab[None]
    return np.min(np.linalg.norm(points[:, None, :] - foot, axis=2), axis=1)


@dataclass(frozen=True)
class Follower:
    """Progress along a densified path: the current target vertex and the last velocity
    command [m/s; world, horizontal]."""

    path: np.ndarray
    target: int = 0
    velocity: tuple[float, float] = (0.0, 0.0)
    corners: np.ndarray | None = None  # ``corner_angles(path)``, computed once
    near: int = 0  # the vertex nearest the drone (it only moves on)
    along: np.ndarray | None = None  # per vertex, the length [m] of the path up to it

    def __post_init__(self) -> None:
        if self.corners is None:
            object.__setattr__(self, "corners", corner_angles(self.path))
        if self.along is None:
            seg = np.linalg.norm(np.diff(self.path, axis=0), axis=1)
            object.__setattr__(self, "along", np.concatenate([[0.0], np.cumsum(seg)]))

    def corner_limit(self, xy: np.ndarray, speed: float, accel: float,
                     lookahead: float = 0.0) -> float:
        """The highest speed [m/s] from which every corner within the horizon ahead of the
        drone (from its nearest vertex on, so also one the target has already rounded) can be
        slowed down for, each to its ``corner_speed``, at ``BRAKE_SHARE`` of ``accel``. Each
        corner is that fast where its cut may start (within half the ``lookahead``), and is
        counted as near as the drone is to it in a straight line (a cut path is shorter)."""
        end = min(len(self.path), self.near + CORNER_HORIZON)
        c = self.corners[self.near:end]  # type: ignore[index]
        if not len(c) or c.max() <= 0.0:
            return speed
        early = np.minimum(CUT_M / np.maximum(np.cos(c / 2), 1e-3), 0.5 * lookahead)
        dist = np.linalg.norm(self.path[self.near:end] - xy, axis=1)
        dist = np.maximum(dist - np.where(c > 0, early, 0.0), 0.0)
        v_corner = corner_speed(c, speed, accel)
        return float(np.min(np.sqrt(v_corner**2 + 2 * BRAKE_SHARE * accel * dist)))

    @property
    def goal(self) -> np.ndarray:
        return self.path[-1]

    def remaining(self, xy: np.ndarray) -> float:
        """Distance [m] left: to the target vertex, then along the path to its end."""
        tail = path_length(self.path[self.target:])
        return float(np.linalg.norm(self.path[self.target] - xy) + tail)


def pick_target(f: Follower, xy: np.ndarray, lookahead: float,
                budget: Budget | None = None) -> int:
    """The furthest vertex from ``f.target`` on, within ``lookahead`` of ``xy`` and at most
    ``ALONG_LOOKAHEADS`` look-aheads along the path past the drone's nearest vertex, whose chord
    from ``xy`` keeps within ``CUT_M`` of the path or within the drone's own distance from it;
    ``f.target`` if there is none. Each vertex tried counts on ``budget``."""
    budget = budget or unbounded()
    along = f.along
    assert along is not None
    reach = along[f.near] + ALONG_LOOKAHEADS * lookahead
    within = np.flatnonzero((np.linalg.norm(f.path[f.target:] - xy, axis=1) <= lookahead)
                            & (along[f.target:] <= reach))
    first = max(min(f.near, f.target) - 1, 0)
    for j in (f.target + within[::-1]).tolist():
        if j == f.target:
            break
        budget.tick("following")
        chord = f.path[j] - xy
        n = max(2, math.ceil(float(np.linalg.norm(chord)) / CHORD_STEP_M) + 1)
        points = xy + np.linspace(0.0, 1.0, n)[:, None] * chord
        off = _distance_to_polyline(points, f.path[first:j + 2])
        if off[1:].max() <= max(CUT_M, off[0]) + 1e-9:
            return j
    return f.target


def follow_step(f: Follower, xy: np.ndarray, altitude: float, speed: float, accel: float,
                lookahead: float, dt: float, budget: Budget | None = None
                ) -> tuple[Setpoint, Follower]:
    """The setpoint for this frame and the follower's next state; ``xy`` is the drone's
    horizontal position [m; world]. The search for the target counts on ``budget``, whose CPU
    time is checked at the end."""
    target = pick_target(f, xy, lookahead, budget)
    window = f.path[f.near:target + 1]
    near = f.near + int(np.argmin(np.linalg.norm(window - xy, axis=1))) if len(window) else f.near
    f = Follower(f.path, target, f.velocity, f.corners, near, f.along)
    to_target = f.path[target] - xy
    distance = float(np.linalg.norm(to_target))
    v_want = np.zeros(2)
    if distance > 1e-6:
        cap = min(speed, math.sqrt(2 * accel * f.remaining(xy)),
                  f.corner_limit(xy, speed, accel, lookahead))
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
        a = change / dt  # fed forward: the drone accelerates with the command, not after it
        sp = Setpoint(np.array([xy[0] + v[0] * dt, xy[1] + v[1] * dt, altitude]),
                      np.array([v[0], v[1], 0.0]), np.array([a[0], a[1], 0.0]))
    if budget is not None:
        budget.check("following")
    return sp, Follower(f.path, target, (float(v[0]), float(v[1])), f.corners, near, f.along)
