"""The airspace on the bus (issue 17): the vertical column a drone claims for a change of
altitude, carried with its rotor commands, and the world's ``Traffic``, every drone's position,
velocity and claim, which each agent decides its own moves by (``agents.airspace``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from common.messages.fields import (
    MAX_FRAME,
    WORLD,
    Vec3,
    check_frame,
    check_name,
    check_sender,
    check_time,
)

# A claim: x, y [m; world] of the column's axis, z_lo <= z_hi [m] the altitudes it spans,
# spread [m] how much wider than a drone's own clear body it is (a lost drone's worst-case
# drift), since: the traffic frame at which it was requested, active: granted and in use.
Claim = tuple[float, float, float, float, float, int, bool]
MAX_ALTITUDE_M = 1000.0
MAX_SPREAD_M = 100.0
MAX_SPEED_MPS = 100.0
MAX_TRAFFIC = 1000  # drones one traffic message may list (a mission has at most 80)
# How an agent's status ``detail`` begins while its drone waits in the airspace: holding for a
# clear column ("... d1 is 0.46 m from the column"), or stopped short of one ("... d2's column")
COLUMN_WAIT = "waiting for a clear column: "
CRUISE_WAIT = "stopped short of "


def check_claim(claim: Claim, field: str) -> None:
    """Raise ``ValueError`` unless ``claim`` is a well-formed column."""
    x, y, z_lo, z_hi, spread, since, _active = claim
    if not (-1.0 <= z_lo <= z_hi <= MAX_ALTITUDE_M):
        raise ValueError(f"{field}: altitudes {z_lo}..{z_hi} not within [-1, "
                         f"{MAX_ALTITUDE_M:g}] in order")
    if not 0.0 <= spread <= MAX_SPREAD_M:
        raise ValueError(f"{field}: spread {spread} outside [0, {MAX_SPREAD_M:g}]")
    if not 0 <= since < MAX_FRAME:
        raise ValueError(f"{field}: since {since} out of range")
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{field}: axis ({x}, {y}) not finite")


@dataclass(frozen=True, slots=True)
class Traffic:
    """Every drone of the world at the start of control frame ``frame`` (one of the ticks'
    frames, ``common.ticks.TICK_FRAMES`` apart), published before the drones' states: true
    position [m] and velocity [m/s] (world frame), the column each claims (None: none) as its
    agent's command of the frame before said, or the world's for a drone it flies itself
    (``lost``: in failsafe, a column over it down to the ground)."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = ""

    sender: str
    frame: int
    sim_time: float
    drone_ids: tuple[str, ...]
    positions: tuple[Vec3, ...]
    velocities: tuple[Vec3, ...]
    claims: tuple[Claim | None, ...]
    lost: tuple[bool, ...]

    def check(self) -> None:
        check_sender(self.sender, WORLD)
        check_frame(self.frame)
        check_time(self.sim_time)
        n = len(self.drone_ids)
        if n > MAX_TRAFFIC:
            raise ValueError(f"{n} drones, more than {MAX_TRAFFIC}")
        if {len(self.positions), len(self.velocities), len(self.claims), len(self.lost)} != {n}:
            raise ValueError("drone_ids, positions, velocities, claims and lost differ in length")
        if len(set(self.drone_ids)) != n:
            raise ValueError("a drone listed twice")
        for d in self.drone_ids:
            check_name(d, "drone_ids")
        for d, v in zip(self.drone_ids, self.velocities):
            if math.hypot(*v) > MAX_SPEED_MPS:
                raise ValueError(f"{d}: speed {math.hypot(*v):.1f} m/s above {MAX_SPEED_MPS:g}")
        for d, claim in zip(self.drone_ids, self.claims):
            if claim is not None:
                check_claim(claim, f"claim of {d}")
                if claim[5] > self.frame:
                    raise ValueError(f"claim of {d}: requested at frame {claim[5]}, after "
                                     f"{self.frame}")

    def index(self, drone_id: str) -> int | None:
        """Where ``drone_id`` is listed, or None."""
        try:
            return self.drone_ids.index(drone_id)
        except ValueError:
            return None
