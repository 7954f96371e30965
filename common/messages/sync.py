"""Messages of the lockstep's synchronisation: the coordinator's tick and every process's
heartbeat (README, "Time and synchronisation")."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from common.keys import valid_name
from common.messages.fields import COORDINATOR, check_frame, check_sender, check_time
from common.messages.mission import MissionPhase

MAX_DRONES = 1000  # drones a tick may count tasks for (a mission has at most 80)


@dataclass(frozen=True, slots=True)
class Tick:
    """The coordinator is done deciding what takes effect at control frame ``frame``: it has
    published every ``Task`` stamped with that frame (``tasks[i]`` of them to drone
    ``drones[i]``; drones not listed got none) and every map update up to ``map_seq``, after
    hearing every live agent's reports of the frames before ``sim_time`` [s]. ``phase`` is the
    mission's from that frame on: a final one stops the world there."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = ""

    sender: str
    frame: int
    sim_time: float
    phase: str
    map_seq: int
    drones: tuple[str, ...]
    tasks: tuple[int, ...]

    def check(self) -> None:
        check_sender(self.sender, COORDINATOR)
        check_frame(self.frame)
        check_time(self.sim_time)
        MissionPhase(self.phase)
        if self.map_seq < 0:
            raise ValueError(f"map_seq {self.map_seq} < 0")
        if len(self.drones) > MAX_DRONES:
            raise ValueError(f"{len(self.drones)} drones, more than {MAX_DRONES}")
        if len(self.drones) != len(self.tasks) or any(not valid_name(d) for d in self.drones):
            raise ValueError("drones and tasks differ in length or hold a bad id")
        if any(n < 1 for n in self.tasks):
            raise ValueError("a drone listed with no task")

    def tasks_for(self, drone_id: str) -> int:
        """How many tasks stamped with ``frame`` the coordinator sent ``drone_id``."""
        return dict(zip(self.drones, self.tasks)).get(drone_id, 0)


@dataclass(frozen=True, slots=True)
class Beat:
    """Process ``sender``'s loop is alive: it made progress, or it waits for an input, since
    its last beat (``common.heartbeat``). ``frame`` is the newest control frame it reached
    (-1 before the first). Beats follow the wall clock: the one message whose timing and count
    differ between two runs of a mission."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = ""

    sender: str
    frame: int

    def check(self) -> None:
        if self.frame != -1:
            check_frame(self.frame)
