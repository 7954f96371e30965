"""Sensor models of the world: the lidar's rays and ranges, the person detector's cone.

Pure functions of a state snapshot, the configuration and an rng; the ray casting itself is
``world.physics.Physics.cast_rays``. Frames as in ``common.frames`` (heading = levelled body).
"""

from __future__ import annotations

import math

import numpy as np

from common.config import SensorConfig
from common.frames import heading_to_world, world_to_heading

# rays start outside the drone's own collision shape and its broadphase box: a beam that
# starts inside the box is tested against the drone's own mesh (a fifth of a scan's cost)
RAY_START_M = 0.12


def lidar_angles(cfg: SensorConfig) -> tuple[float, float]:
    """(angle of beam 0, step between beams) [rad, heading frame]."""
    fov = math.radians(cfg.lidar_fov_deg)
    if cfg.lidar_fov_deg >= 360.0:
        return 0.0, fov / cfg.lidar_beams
    return -fov / 2, fov / max(cfg.lidar_beams - 1, 1)


def lidar_rays(position: np.ndarray, yaw: float,
               cfg: SensorConfig) -> tuple[np.ndarray, np.ndarray]:
    """Start and end points (rows x, y, z) [m; world] of the lidar's beams."""
    a0, step = lidar_angles(cfg)
    angles = a0 + step * np.arange(cfg.lidar_beams)
    unit = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(len(angles))])
    starts = heading_to_world(unit * RAY_START_M, position, yaw)
    ends = heading_to_world(unit * cfg.lidar_range_m, position, yaw)
    return starts, ends


def lidar_ranges(fractions: np.ndarray, cfg: SensorConfig,
                 rng: np.random.Generator) -> np.ndarray:
    """Measured ranges [m] from the hit fractions of ``lidar_rays``: noisy where a beam hit,
    exactly ``lidar_range_m`` where it did not."""
    span = cfg.lidar_range_m - RAY_START_M
    ranges = RAY_START_M + fractions * span
    hit = fractions < 1.0
    noise = rng.normal(0.0, cfg.lidar_noise_m, len(ranges)) if cfg.lidar_noise_m else 0.0
    noisy = np.clip(ranges + noise, 0.0, np.nextafter(cfg.lidar_range_m, 0.0))
    return np.where(hit, noisy, cfg.lidar_range_m).astype(np.float32)


def in_detector_view(position: np.ndarray, targets: np.ndarray, cfg: SensorConfig) -> np.ndarray:
    """Mask of the targets (rows x, y, z [m; world]) inside the downward cone (ignoring what
    may stand in between: see the world's line-of-sight check)."""
    if len(targets) == 0:
        return np.zeros(0, dtype=bool)
    rel = np.asarray(targets, float) - position
    below = -rel[:, 2]
    horizontal = np.hypot(rel[:, 0], rel[:, 1])
    within_cone = horizontal <= below * math.tan(math.radians(cfg.detector_half_angle_deg))
    return (below > 0) & within_cone & (np.linalg.norm(rel, axis=1) <= cfg.detector_range_m)


def sighting_offset(position: np.ndarray, yaw: float, target: np.ndarray, cfg: SensorConfig,
                    rng: np.random.Generator) -> tuple[float, float, float]:
    """The detector's noisy measurement of ``target`` [m; world] in the heading frame."""
    rel = world_to_heading(np.asarray(target, float)[None, :], position, yaw)[0]
    if cfg.detector_noise_m:
        rel = rel + rng.normal(0.0, cfg.detector_noise_m, 3)
    return float(rel[0]), float(rel[1]), float(rel[2])
