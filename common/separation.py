"""The separation rule between drones (issue 17): the body every airborne drone keeps clear.

Two drones both above ``AIRBORNE_M`` are separated while
``(dx² + dy²) / RADIUS_XY_M² + dz² / RADIUS_Z_M² >= 1`` (world frame, metres): an ellipsoid
around each centre, flattened vertically, larger than Crazyswarm's downwash body. Pure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RADIUS_XY_M = 0.5  # horizontal half-axis of the kept-clear body [m]
RADIUS_Z_M = 0.4  # vertical half-axis [m]
AIRBORNE_M = 0.3  # a drone below this height [m] is on (or at) the ground: the rule spares it


def separation_values(positions: np.ndarray) -> np.ndarray:
    """The (n, n) matrix of the rule's value between drones at ``positions`` ((n, 3) [m;
    world]); ``inf`` where either is not airborne and on the diagonal."""
    p = np.asarray(positions, float).reshape(-1, 3)
    d = p[:, None, :] - p[None, :, :]
    value: np.ndarray = ((d[..., 0] ** 2 + d[..., 1] ** 2) / RADIUS_XY_M**2
                         + d[..., 2] ** 2 / RADIUS_Z_M**2)
    up = p[:, 2] > AIRBORNE_M
    value[~(up[:, None] & up[None, :])] = np.inf
    np.fill_diagonal(value, np.inf)
    return value


@dataclass
class SeparationRecord:
    """The rule's value over a mission, observed at every physics tick: its minimum, the pair
    and sim time [s] where it was reached, and how many ticks had some pair below 1."""

    ids: tuple[str, ...]
    minimum: float = np.inf
    pair: tuple[str, str] | None = None
    sim_time_s: float | None = None
    violations: int = 0  # physics ticks with at least one pair below 1
    ticks: int = 0

    def observe(self, t: float, positions: np.ndarray) -> None:
        """One physics tick at sim time ``t`` [s] with the drones at ``positions``."""
        self.ticks += 1
        if len(self.ids) < 2:
            return
        value = separation_values(positions)
        k = int(np.argmin(value))
        low = float(value.flat[k])
        if low < 1.0:
            self.violations += 1
        if low < self.minimum:
            i, j = divmod(k, len(self.ids))
            self.minimum, self.sim_time_s = low, round(t, 4)
            self.pair = (self.ids[min(i, j)], self.ids[max(i, j)])

    def results(self) -> dict[str, object]:
        """The report's ``separation`` (``minimum`` None: never two drones airborne)."""
        finite = bool(np.isfinite(self.minimum))
        return {"minimum": round(self.minimum, 4) if finite else None,
                "pair": list(self.pair) if self.pair else None,
                "sim_time_s": self.sim_time_s, "violations": self.violations,
                "ticks": self.ticks, "radii_m": [RADIUS_XY_M, RADIUS_XY_M, RADIUS_Z_M],
                "airborne_above_m": AIRBORNE_M}
