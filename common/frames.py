"""Frame transforms between the world ("initial") frame and a drone's body and heading frames.

Body: the drone's own axes (x forward, y left, z up), orientation quaternion (x, y, z, w) body ->
world. Heading: the body frame levelled, i.e. rotated about world z by the drone's yaw only; the
stabilised lidar and the person detector report in it. Points are rows (x, y, z) [m].
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Vector = Sequence[float] | np.ndarray  # a position (x, y, z) or a quaternion (x, y, z, w)


def quat_matrix(q: Vector) -> np.ndarray:
    """Rotation matrix of the unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def yaw_of(q: Vector) -> float:
    """Heading [rad] of the body x axis, from world x towards world y."""
    x, y, z, w = (float(v) for v in q)
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _yaw_matrix(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def body_to_world(points: np.ndarray, position: Vector, orientation: Vector) -> np.ndarray:
    out: np.ndarray = (np.asarray(points, float) @ quat_matrix(orientation).T
                       + np.asarray(position, float))
    return out


def world_to_body(points: np.ndarray, position: Vector, orientation: Vector) -> np.ndarray:
    out: np.ndarray = ((np.asarray(points, float) - np.asarray(position, float))
                       @ quat_matrix(orientation))
    return out


def heading_to_world(points: np.ndarray, position: Vector, yaw: float) -> np.ndarray:
    out: np.ndarray = np.asarray(points, float) @ _yaw_matrix(yaw).T + np.asarray(position, float)
    return out


def world_to_heading(points: np.ndarray, position: Vector, yaw: float) -> np.ndarray:
    out: np.ndarray = (np.asarray(points, float) - np.asarray(position, float)) @ _yaw_matrix(yaw)
    return out


def beam_ends(ranges: np.ndarray, angle_min: float, angle_step: float) -> np.ndarray:
    """End points (rows x, y, z) [m; heading frame] of horizontal beams of ``ranges``."""
    angles = angle_min + angle_step * np.arange(len(ranges))
    r = np.asarray(ranges, float)
    return np.column_stack([r * np.cos(angles), r * np.sin(angles), np.zeros(len(r))])
