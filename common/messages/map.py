"""Messages of the shared map: what a lidar sweep showed (agent -> coordinator) and the map
the coordinator builds from them, as updates and whole snapshots."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from common.messages.fields import (
    COORDINATOR,
    Vec3,
    array_of,
    check_finite,
    check_frame,
    check_sender,
    check_time,
)


@dataclass(frozen=True, slots=True)
class ObstacleReport:
    """What one lidar sweep showed, in the world frame: the sensor ``origin`` [m] and, per beam,
    its end point (x, y float32 pairs [m], in ``ends``) and whether it hit something there
    (``hits``, one byte per beam, 1 = hit). Free space lies along every beam before its end."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = "sender"

    sender: str
    frame: int
    sim_time: float
    origin: Vec3
    ends: bytes
    hits: bytes

    @property
    def end_array(self) -> np.ndarray:
        return array_of(self.ends, "<f4", "ends", width=2)

    @property
    def hit_array(self) -> np.ndarray:
        return array_of(self.hits, "u1", "hits").astype(bool)

    def check(self) -> None:
        check_frame(self.frame)
        check_time(self.sim_time)
        ends = self.end_array
        check_finite(ends, "ends")
        if len(ends) != len(self.hits):
            raise ValueError(f"{len(ends)} beam ends but {len(self.hits)} hit flags")


@dataclass(frozen=True, slots=True)
class MapUpdate:
    """Cells of the shared map whose state changed: flat indices (``cells``, uint32) and their
    new ``common.grid.Cell`` states (``states``, uint8). ``seq`` counts updates from 1; an update
    applies on top of snapshot or update ``seq - 1``."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = ""

    sender: str
    seq: int
    sim_time: float
    cells: bytes
    states: bytes

    @property
    def cell_array(self) -> np.ndarray:
        return array_of(self.cells, "<u4", "cells")

    @property
    def state_array(self) -> np.ndarray:
        return array_of(self.states, "u1", "states")

    def check(self) -> None:
        check_sender(self.sender, COORDINATOR)
        check_time(self.sim_time)
        if self.seq < 1:
            raise ValueError(f"seq {self.seq} < 1")
        if len(self.cell_array) != len(self.states):
            raise ValueError("cells and states differ in length")
        if self.states and max(self.states) > 2:
            raise ValueError("unknown cell state")


@dataclass(frozen=True, slots=True)
class MapSnapshot:
    """The whole shared map after update ``seq``: a ``ny`` x ``nx`` grid of ``resolution`` [m]
    cells, row-major uint8 ``common.grid.Cell`` states, zlib-compressed in ``states``."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = ""

    sender: str
    seq: int
    nx: int
    ny: int
    resolution: float
    states: bytes

    def check(self) -> None:
        check_sender(self.sender, COORDINATOR)
        if self.seq < 0 or not 0 < self.nx <= 100_000 or not 0 < self.ny <= 100_000:
            raise ValueError("bad seq or grid size")
