"""The mission's degradation record: every drone lost (its role then, why, the cells it had left
and how they were split anew, when it answered again), every change of role (a scout standing in
for a lost rescue drone, and when it went back to scanning), and how many liveliness tokens of
no identity of the mission were ignored.

The dispatcher keeps one ``Degradation`` (so the coordinator's journal carries it over a
restart); ``Degradation.record()`` is what ``coordinator_results.json`` holds under
``degradation``:

    {"losses": [{"drone", "role": "scout"|"rescue", "lost_at_s", "reason", "cells_left",
                 "resplit": {drone: cells}, "rejoined_at_s": float|None}],
     "role_changes": [{"drone", "from", "to", "at_s", "in_place_of", "back_at_s": float|None}],
     "invalid_presence": int}

Times are sim s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

SCOUT, RESCUE = "scout", "rescue"  # a drone's role at the time

# why a drone was counted lost
TOKEN_WITHDRAWN = "token withdrawn"
SILENT = "silent past the world's bound"
ABSENT_AFTER_RESTART = "absent after the coordinator's restart"
BY_TOKEN = (TOKEN_WITHDRAWN, ABSENT_AFTER_RESTART)  # losses its token's return undoes
AWAITED = (SILENT, TOKEN_WITHDRAWN)  # losses the drone may come back from by itself


@dataclass
class Loss:
    """One drone counted lost: ``resplit`` gives the cells each scout holds after the re-split
    the loss caused (empty when none did)."""

    drone: str
    role: str
    lost_at_s: float
    reason: str
    cells_left: int
    resplit: dict[str, int] = field(default_factory=dict)
    rejoined_at_s: float | None = None

    def record(self) -> dict[str, Any]:
        return {"drone": self.drone, "role": self.role, "lost_at_s": self.lost_at_s,
                "reason": self.reason, "cells_left": self.cells_left,
                "resplit": dict(self.resplit), "rejoined_at_s": self.rejoined_at_s}


@dataclass
class RoleChange:
    """A drone that took a role ``to_role`` over from ``in_place_of`` at ``at_s``, and went
    back to ``from_role`` at ``back_at_s`` (None: not yet)."""

    drone: str
    from_role: str
    to_role: str
    at_s: float
    in_place_of: str
    back_at_s: float | None = None

    def record(self) -> dict[str, Any]:
        return {"drone": self.drone, "from": self.from_role, "to": self.to_role,
                "at_s": self.at_s, "in_place_of": self.in_place_of, "back_at_s": self.back_at_s}


@dataclass
class Degradation:
    """Every loss and change of role so far, in order, and the invalid tokens ignored."""

    losses: list[Loss] = field(default_factory=list)
    role_changes: list[RoleChange] = field(default_factory=list)
    invalid_presence: int = 0

    def open_loss(self, drone: str) -> Loss | None:
        """The loss of ``drone`` it has not come back from (None if there is none)."""
        return next((x for x in reversed(self.losses)
                     if x.drone == drone and x.rejoined_at_s is None), None)

    def open_change(self, drone: str) -> RoleChange | None:
        """The change of role of ``drone`` it has not gone back from (None if none)."""
        return next((x for x in reversed(self.role_changes)
                     if x.drone == drone and x.back_at_s is None), None)

    def last_lost(self, role: str) -> str | None:
        """The drone of ``role`` lost most recently that has not come back (None if none)."""
        return next((x.drone for x in reversed(self.losses)
                     if x.role == role and x.rejoined_at_s is None), None)

    def record(self) -> dict[str, Any]:
        return {"losses": [x.record() for x in self.losses],
                "role_changes": [x.record() for x in self.role_changes],
                "invalid_presence": self.invalid_presence}
