"""What the coordinator knows of each drone: its task (kind, assignment, tour, progress), whether
the drone acknowledged and finished it, where it is headed, and whether it was lost."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from common.messages import COORDINATOR, Task, TaskKind
from coordinator.rescue import Person


@dataclass
class Track:
    """What the coordinator knows of one drone, scout or rescue drone, and of its task."""

    drone_id: str
    altitude: float  # m
    home: tuple[float, float]  # m; world: where it took off, where it lands
    assignment: int = 0
    kind: TaskKind | None = None
    tour: list[int] = field(default_factory=list)  # flat cells of the current scan task
    progress: int = 0  # waypoints of the current task behind the drone
    sent_at: float = -1e9  # sim time [s] the current task was last sent
    acknowledged: bool = False
    finished: bool = False  # the current task is done
    cells_scanned: int = 0
    at: tuple[float, float] | None = None  # where it is headed or was last sent [m; world]
    lost: bool = False  # its agent vanished: it gets nothing more
    person: Person | None = None  # the person a rescue drone is on its way to

    @property
    def remaining(self) -> list[int]:
        return self.tour[self.progress:] if self.kind is TaskKind.SCAN else []

    @property
    def reported(self) -> tuple[bool, int, bool, int]:
        """What a status about its task can change."""
        return self.acknowledged, self.progress, self.finished, self.cells_scanned

    def task(self, points: np.ndarray) -> Task:
        """The message of its current task: fly through ``points`` (rows x, y) [m; world]."""
        assert self.kind is not None
        return Task(COORDINATOR, self.drone_id, self.assignment, self.kind.value, self.altitude,
                    points.astype("<f4").tobytes(), np.asarray(self.tour, "<u4").tobytes())
