"""Where drones rest before take-off: a small grid at the base corner of the area."""

from __future__ import annotations

import math

from common.config import MissionConfig

BASE_XY = (1.0, 1.0)  # m, world frame
SPACING_M = 0.6


def launch_positions(cfg: MissionConfig) -> list[tuple[float, float, float]]:
    """Resting positions [m; world] of the mission's drones, in ``cfg.all_drone_ids`` order
    (scouts first): rows of ceil(sqrt(n)) drones, ``SPACING_M`` apart, from the base point."""
    z = cfg.drone.height_m / 2
    n = len(cfg.all_drone_ids)
    cols = max(1, math.ceil(math.sqrt(n)))
    return [(BASE_XY[0] + SPACING_M * (i % cols), BASE_XY[1] + SPACING_M * (i // cols), z)
            for i in range(n)]
