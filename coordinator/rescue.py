"""Persons found and their rescue: merging the scouts' reports into persons, and the order in
which the rescue drones serve them. Pure.

Reports of one person come from several frames and several drones with a little noise each;
a report within ``merge_radius_m`` of a known person's estimate is that person (the estimate is
the mean of its reports), else a new person. Persons are served nearest first from where the
rescue drone is: with one drone that puts short trips first, which shortens the total time to
relief (the sum over persons) compared with serving them as found.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np


class PersonStatus(StrEnum):
    FOUND = "found"
    DISPATCHED = "dispatched"
    DELIVERED = "delivered"
    UNREACHABLE = "unreachable"

    @property
    def open(self) -> bool:
        return self in (PersonStatus.FOUND, PersonStatus.DISPATCHED)


@dataclass
class Person:
    """One person as the coordinator knows it; positions [m; world], times [sim s]."""

    id: int
    found_at: float
    found_by: str
    total: np.ndarray  # sum of the reported positions (x, y, z)
    reports: int = 1
    status: PersonStatus = PersonStatus.FOUND
    rescuer: str = ""
    dispatched_at: float | None = None
    delivered_at: float | None = None
    reason: str = ""
    seen_by: set[str] = field(default_factory=set)

    @property
    def position(self) -> np.ndarray:
        return self.total / self.reports

    def record(self) -> dict:
        x, y, z = (round(float(v), 3) for v in self.position)
        return {"id": self.id, "position": [x, y, z], "reports": self.reports,
                "found_at_s": self.found_at, "found_by": self.found_by,
                "seen_by": sorted(self.seen_by), "status": self.status.value,
                "rescuer": self.rescuer, "dispatched_at_s": self.dispatched_at,
                "delivered_at_s": self.delivered_at, "reason": self.reason}


def merge_report(persons: list[Person], position: tuple[float, float, float], drone: str,
                 t: float, radius: float) -> tuple[Person, bool]:
    """The person ``position`` belongs to (horizontally within ``radius`` [m] of its estimate,
    the nearest such), updated; or a new one, appended. True when the person is new."""
    xy = np.asarray(position[:2], float)
    best, best_d = None, math.inf
    for p in persons:
        d = float(np.linalg.norm(p.position[:2] - xy))
        if d <= radius and d < best_d:
            best, best_d = p, d
    if best is not None:
        best.total = best.total + np.asarray(position, float)
        best.reports += 1
        best.seen_by.add(drone)
        return best, False
    new = Person(len(persons) + 1, t, drone, np.asarray(position, float), seen_by={drone})
    persons.append(new)
    return new, True


def next_person(persons: list[Person], here: tuple[float, float]) -> Person | None:
    """The waiting person nearest ``here`` [m; world] (ties: found first), or None."""
    waiting = [p for p in persons if p.status is PersonStatus.FOUND]
    if not waiting:
        return None
    return min(waiting, key=lambda p: (float(np.linalg.norm(p.position[:2] - here)), p.id))
