"""What the world knows of the processes it waits for: each drone's agent and the coordinator."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from common.control import PidState, Setpoint
from common.messages import Claim, RotorCommand, Tick
from common.trajectory import Braking
from world.failsafe import Failsafe


@dataclass
class Link:
    """What the world knows of one drone's agent."""

    present: bool = False  # its liveliness token is up
    responsive: bool = True  # it answered in time when last waited for
    rpm: np.ndarray = field(default_factory=lambda: np.zeros(4))
    cmd_frame: int = -1  # frame its newest command answered
    fresh: bool = False  # a command for this frame has arrived
    missed: int = 0  # consecutive frames without a fresh command
    failsafe: Failsafe | None = None
    heard: float = -float("inf")  # wall time of its newest command or beat
    release: bool = False  # its command for this frame releases the package
    claim: Claim | None = None  # the column its newest command claims
    failsafe_frame: int = 0  # the frame the world's failsafe engaged at
    braking: Braking | None = None  # its newest command's reference, braking on (or None)
    pid: PidState = field(default_factory=PidState)  # the controller's memory the world flies

    def take(self, cmd: RotorCommand, frame_dt: float) -> None:
        """What the world flies, from ``cmd`` on, while later commands are late or missing."""
        self.pid = PidState(cmd.integral)
        ref = cmd.reference
        self.braking = None if ref is None else Braking(
            Setpoint(np.array(ref[:3]), np.array(ref[3:6]), np.array(ref[6:9]), ref[9]),
            np.asarray(cmd.ahead, float).reshape(-1, 3), cmd.frame * frame_dt)


@dataclass
class CoordinatorLink:
    """What the world knows of the coordinator: whether it waits for its ticks."""

    expected: bool  # the mission has one: its ticks pace the world
    present: bool = False  # its liveliness token is up
    responsive: bool = True  # it ticked or beat in time when last waited for
    heard: float = -float("inf")  # wall time of its newest tick or beat
    ticks: dict[int, Tick] = field(default_factory=dict)  # by the frame they take effect at

    @property
    def synced(self) -> bool:
        return self.expected and self.present and self.responsive
