"""Messages about one drone between the world and its agent: its state, the rotor command
that answers it (and may release its relief package) and its sensors' readings."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from common.messages.fields import (
    MAX_RPM,
    WORLD,
    Quat,
    Rpm4,
    Vec3,
    array_of,
    check_finite,
    check_frame,
    check_name,
    check_sender,
    check_time,
)
from common.messages.traffic import Claim, check_claim


@dataclass(frozen=True, slots=True)
class DroneState:
    """One drone's state at the start of control frame ``frame``, all in the world frame.

    position [m], orientation quaternion (x, y, z, w) body -> world, velocity [m/s],
    angular_velocity [rad/s], sim_time [s] since the world started. ``failsafe`` is True while
    the world, not the agent, flies the drone. ``sensors`` says which readings of the same
    frame the world publishes too (``SCAN``, ``SIGHTING``, ``TRAFFIC`` bits): the agent acts
    on the frame once it holds them.
    """

    SCHEMA: ClassVar[int] = 2
    KEY_ID_FIELD: ClassVar[str] = "drone_id"

    sender: str
    drone_id: str
    frame: int
    sim_time: float
    position: Vec3
    orientation: Quat
    velocity: Vec3
    angular_velocity: Vec3
    failsafe: bool
    sensors: int = 0

    SCAN: ClassVar[int] = 1  # a ``LidarScan`` of this frame is published
    SIGHTING: ClassVar[int] = 2  # a ``PersonSighting`` of this frame is published
    TRAFFIC: ClassVar[int] = 4  # the world's ``Traffic`` of this frame is published

    def check(self) -> None:
        check_sender(self.sender, WORLD)
        check_name(self.drone_id, "drone_id")
        check_frame(self.frame)
        check_time(self.sim_time)
        if not 0 <= self.sensors <= self.SCAN | self.SIGHTING | self.TRAFFIC:
            raise ValueError(f"sensors {self.sensors} outside [0, 7]")
        norm = math.sqrt(sum(q * q for q in self.orientation))
        if abs(norm - 1.0) > 1e-3:
            raise ValueError(f"orientation is not a unit quaternion (norm {norm:.4f})")


# a controller reference: position [m], velocity [m/s], acceleration [m/s^2] (world), yaw [rad]
Reference = tuple[float, float, float, float, float, float, float, float, float, float]
MAX_POSITION_M = 1.0e4  # |x|, |y|, |z| of a reference
MAX_AHEAD = 64  # vertices of the way ahead a command may carry
MAX_AHEAD_M = 50.0  # how long [m] that way may be
MAX_REF_SPEED = 50.0  # m/s, of a reference
MAX_INTEGRAL = 1.0e3  # of the controller's integral


@dataclass(frozen=True, slots=True)
class RotorCommand:
    """Rotor speeds [RPM] for rotors 0..3 that answer the state of control frame ``frame``;
    ``release`` drops the drone's relief package at that frame; ``claim`` is the vertical
    column the drone requests or flies in (``common.messages.traffic``; None: none).

    What the world flies when later commands are late or do not come (``world.failsafe``):
    ``reference``, the controller's setpoint the rotor speeds fly to at the next frame, and
    ``integral``, the controller's memory after this frame (``common.control.PidState``); from
    there the drone brakes to rest along ``ahead``, the vertices of its way past the
    reference's position (rows x, y, z [m; world]; ``common.trajectory.Braking``). Sent in
    the paced mode only; None and empty: lockstep, or on the ground with the motors off."""

    SCHEMA: ClassVar[int] = 4
    KEY_ID_FIELD: ClassVar[str] = "sender"

    sender: str
    frame: int
    rpm: Rpm4
    release: bool = False
    claim: Claim | None = None
    reference: Reference | None = None
    integral: Vec3 = (0.0, 0.0, 0.0)
    ahead: tuple[Vec3, ...] = ()

    def check(self) -> None:
        check_frame(self.frame)
        if any(not 0.0 <= w <= MAX_RPM for w in self.rpm):
            raise ValueError(f"rpm {self.rpm} outside [0, {MAX_RPM:g}]")
        if self.claim is not None:
            check_claim(self.claim, "claim")
            if self.claim[5] > self.frame:
                raise ValueError(f"claim requested at frame {self.claim[5]}, after {self.frame}")
        if max(map(abs, self.integral)) > MAX_INTEGRAL:
            raise ValueError(f"integral {self.integral} beyond {MAX_INTEGRAL:g}")
        if self.reference is None:
            if self.ahead:
                raise ValueError("a way ahead without a reference")
            return
        ref = np.asarray(self.reference)
        if np.abs(ref[:3]).max() > MAX_POSITION_M:
            raise ValueError(f"reference position {ref[:3]} beyond {MAX_POSITION_M:g} m")
        if np.linalg.norm(ref[3:6]) > MAX_REF_SPEED:
            raise ValueError(f"reference velocity {ref[3:6]} faster than {MAX_REF_SPEED:g} m/s")
        if np.linalg.norm(ref[6:9]) > 10 * MAX_REF_SPEED:
            raise ValueError(f"reference acceleration {ref[6:9]} beyond {10 * MAX_REF_SPEED:g}")
        if len(self.ahead) > MAX_AHEAD:
            raise ValueError(f"{len(self.ahead)} vertices ahead, more than {MAX_AHEAD}")
        if self.ahead:
            way = np.vstack([ref[:3], np.asarray(self.ahead, float)])
            length = float(np.linalg.norm(np.diff(way, axis=0), axis=1).sum())
            if length > MAX_AHEAD_M:
                raise ValueError(f"the way ahead is {length:.1f} m, longer than {MAX_AHEAD_M:g}")


@dataclass(frozen=True, slots=True)
class LidarScan:
    """One sweep of drone ``drone_id``'s stabilised horizontal lidar at control frame ``frame``.

    Beam i points at ``angle_min + i * angle_step`` [rad] from body x towards body y, in the
    horizontal plane through the drone (the scanner is levelled; its heading follows the body).
    ``ranges`` holds float32 distances [m]; ``max_range`` means the beam hit nothing.
    """

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = "drone_id"

    sender: str
    drone_id: str
    frame: int
    sim_time: float
    angle_min: float
    angle_step: float
    max_range: float
    ranges: bytes

    @property
    def range_array(self) -> np.ndarray:
        return array_of(self.ranges, "<f4", "ranges")

    def check(self) -> None:
        check_sender(self.sender, WORLD)
        check_name(self.drone_id, "drone_id")
        check_frame(self.frame)
        check_time(self.sim_time)
        r = self.range_array
        check_finite(r, "ranges")
        if not 0 < self.max_range <= 1000:
            raise ValueError(f"max_range {self.max_range} outside (0, 1000]")
        if r.size and (r.min() < 0 or r.max() > self.max_range):
            raise ValueError("ranges outside [0, max_range]")


@dataclass(frozen=True, slots=True)
class PersonSighting:
    """A person seen by drone ``drone_id``'s downward detector: the offset from the drone to
    the person [m] in the drone's heading frame (x forward, y left, z up, levelled)."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = "drone_id"

    sender: str
    drone_id: str
    frame: int
    sim_time: float
    offset: Vec3

    def check(self) -> None:
        check_sender(self.sender, WORLD)
        check_name(self.drone_id, "drone_id")
        check_frame(self.frame)
        check_time(self.sim_time)
