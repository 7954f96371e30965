"""The mission's random streams: one per purpose, and per drone, so that reseeding one stream or
drawing more or fewer numbers from it shifts no other.

=======================  ===========================================  ===============  ===========
stream                   feeds                                        seed             spawn key
=======================  ===========================================  ===============  ===========
``forest_rng(cfg)``      ``world.forest``: trunk positions and radii, ``seed``           (0,)
                         then where the persons lie
``sensor_rng(cfg, d)``   ``world.perception``: drone d's lidar range  ``seed``           (1, r, n)
                         noise and detector noise
``planner_rng(cfg, d)``  ``agents``: drone d's planner (RRT* samples, ``planning.seed``  (2, r, n)
                         path refining)
=======================  ===========================================  ===============  ===========

Each is a ``numpy.random.Generator`` on ``SeedSequence(seed, spawn_key=key)``. ``seed`` is the
mission's ``seed``; for the planners ``planning.seed`` unless it is -1. In a drone's key ``r`` is
0 for the scouts (``d1``, ``d2``, ...) and 1 for the rescue drones (``r1``, ...), ``n`` the
drone's number from 0, so adding a scout changes no other drone's streams. The forest's key is
that of ``default_rng(seed).spawn(...)[0]``, the stream it always came from: each seed's forest
is the one it has been. Nothing else in a mission draws random numbers.
"""

from __future__ import annotations

import numpy as np

from common.config import MissionConfig

FOREST, SENSORS, PLANNER = 0, 1, 2  # the purposes, first in the spawn keys
SCOUT, RESCUER = 0, 1  # the roles, second in a drone's spawn keys


def stream(seed: int, *key: int) -> np.random.Generator:
    """The generator of ``seed`` with spawn key ``key``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


def drone_key(cfg: MissionConfig, drone_id: str) -> tuple[int, int]:
    """(role, number from 0) of ``drone_id``; ``ValueError`` if the mission has no such drone."""
    for role, ids in ((SCOUT, cfg.drone_ids), (RESCUER, cfg.rescuer_ids)):
        if drone_id in ids:
            return role, ids.index(drone_id)
    raise ValueError(f"{drone_id!r} is not a drone of this mission "
                     f"({', '.join(cfg.all_drone_ids)})")


def forest_rng(cfg: MissionConfig) -> np.random.Generator:
    """The forest's stream: its trunks, then its persons."""
    return stream(cfg.seed, FOREST)


def sensor_rng(cfg: MissionConfig, drone_id: str) -> np.random.Generator:
    """The sensor noise of ``drone_id``."""
    return stream(cfg.seed, SENSORS, *drone_key(cfg, drone_id))


def planner_rng(cfg: MissionConfig, drone_id: str) -> np.random.Generator:
    """The planner's stream of ``drone_id``, from ``planning.seed`` (-1: the mission's)."""
    seed = cfg.planning.seed if cfg.planning.seed >= 0 else cfg.seed
    return stream(seed, PLANNER, *drone_key(cfg, drone_id))
