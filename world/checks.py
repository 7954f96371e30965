"""What the world takes from the bus: pure checks of rotor commands (and the columns they
claim), package releases and mission statuses against the world's own frame. Each returns why
the message is refused (the reason the node logs as it drops it), or None when it is taken.
The codec has already validated each message on its own; these judge it against the world's
state.

``frame`` is the world's current control frame and ``frame_dt`` [sim s] the length of one, so
the world's sim time is ``frame * frame_dt``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from common.messages import Claim, MissionStatus, RotorCommand

DROP_EVERY_S = 2.0  # at most one package per drone this often
CLAIM_REACH_M = 2.0  # a claimed column's axis lies at most this far from its drone
REFERENCE_REACH_M = 5.0  # a command's reference lies at most this far from its drone [m]


def command_fault(cmd: RotorCommand, answered: int | None, frame: int) -> str | None:
    """Why ``cmd`` is refused before it reaches its drone: ``answered`` is the newest frame its
    agent answered so far (-1 before any; None when the world has no such drone)."""
    if answered is None:
        return "no such drone in this world"
    if cmd.frame > frame:
        return f"frame {cmd.frame} is in the future (now {frame})"
    if cmd.frame <= answered:
        return f"frame {cmd.frame} already answered"
    return None


def claim_fault(claim: Claim | None, position: Sequence[float]) -> str | None:
    """Why a command's column claim is refused: its axis lies more than ``CLAIM_REACH_M`` from
    its drone at ``position`` [m; world] (a drone claims the column it stands or hovers in)."""
    if claim is not None and math.hypot(claim[0] - position[0],
                                        claim[1] - position[1]) > CLAIM_REACH_M:
        return (f"claim: column at ({claim[0]:.2f}, {claim[1]:.2f}) is more than "
                f"{CLAIM_REACH_M:g} m from the drone")
    return None


def reference_fault(cmd: RotorCommand, position: Sequence[float]) -> str | None:
    """Why a command's reference is refused: it lies more than ``REFERENCE_REACH_M`` from its
    drone at ``position`` [m; world] (the world would fly the drone there)."""
    ref = cmd.reference
    if ref is not None and math.dist(ref[:3], position) > REFERENCE_REACH_M:
        return (f"reference at ({ref[0]:.2f}, {ref[1]:.2f}, {ref[2]:.2f}) is more than "
                f"{REFERENCE_REACH_M:g} m from the drone")
    return None


def command_late(cmd: RotorCommand, answered: int, frame: int, lockstep: bool) -> str | None:
    """Why ``cmd``, which passed ``command_fault``, comes too late to fly: lockstep takes only an
    answer to this frame, real time any answer newer than ``answered``."""
    current = cmd.frame == frame if lockstep else cmd.frame > answered
    return None if current else f"frame {cmd.frame} is past (now {frame})"


def release_fault(frame: int, frame_dt: float, last_drop: float | None) -> str | None:
    """Why a package release with the command of ``frame`` is refused: the drone's last
    package was released at ``last_drop`` [sim s] (None: never) less than ``DROP_EVERY_S``
    ago."""
    now = frame * frame_dt
    if last_drop is not None and now - last_drop < DROP_EVERY_S:
        return f"a package already dropped {now - last_drop:.1f} s ago"
    return None


def status_fault(status: MissionStatus, frame: int, frame_dt: float) -> str | None:
    """Why a mission status is refused: the coordinator's clock follows the world's, so a status
    stamped beyond the next frame is from the future."""
    now = frame * frame_dt
    if status.sim_time > now + 1.5 * frame_dt:  # (half a frame: frame times are rounded)
        return f"sim time {status.sim_time} is in the future (now {now})"
    return None
