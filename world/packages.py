"""Relief packages: released under a drone, watched until they lie still on the ground."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from world.physics import Physics

log = logging.getLogger(__name__)

DROP_BELOW_M = 0.1  # a package is released this far under the drone's centre
LANDED_SPEED_MPS = 0.05  # a package slower than this, resting, has landed


@dataclass
class Package:
    """A relief package released by ``drone`` at ``dropped_at`` [sim s]."""

    body: int
    drone: str
    dropped_at: float
    landed_at: float | None = None
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    still_frames: int = 0

    def record(self) -> dict:
        return {"drone": self.drone, "dropped_at_s": round(self.dropped_at, 3),
                "landed_at_s": None if self.landed_at is None else round(self.landed_at, 3),
                "position": [round(v, 3) for v in self.position]}


def release(physics: Physics, index: int, drone: str, t: float) -> Package:
    """Drop drone ``drone``'s (body ``index``) package ``DROP_BELOW_M`` under it at sim time
    ``t`` [s], with the drone's velocity."""
    s = physics.state(index)
    where = (s.position[0], s.position[1], s.position[2] - DROP_BELOW_M)
    body = physics.drop_package(where, s.velocity)
    log.info("package released by %s at %s", drone, np.round(where, 2))
    return Package(body, drone, t)


def watch_packages(physics: Physics, packages: list[Package], t: float) -> None:
    """Follow every package still falling or rolling; one slower than ``LANDED_SPEED_MPS``
    for 5 frames has landed at sim time ``t`` [s]."""
    for k in packages:
        if k.landed_at is not None:
            continue
        b = physics.body_state(k.body)
        k.position = tuple(float(v) for v in b.position)  # type: ignore[assignment]
        slow = float(np.linalg.norm(b.velocity)) < LANDED_SPEED_MPS
        k.still_frames = k.still_frames + 1 if slow else 0
        if k.still_frames >= 5:
            k.landed_at = t
            log.info("package of %s landed at %s", k.drone, np.round(k.position, 2))
