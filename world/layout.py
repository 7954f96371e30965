"""Where drones rest before take-off: a row along x near the base corner of the area."""

from __future__ import annotations

from common.config import MissionConfig

BASE_XY = (1.0, 1.0)  # m, world frame
SPACING_M = 0.5


def launch_positions(cfg: MissionConfig) -> list[tuple[float, float, float]]:
    """Resting positions [m; world] of the mission's drones, in ``cfg.drone_ids`` order."""
    z = cfg.drone.height_m / 2
    return [(BASE_XY[0] + SPACING_M * i, BASE_XY[1], z) for i in range(cfg.drones)]
