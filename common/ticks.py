"""The frames of the lockstep's synchronisation rule (README, "Time and synchronisation").

Every ``TICK_FRAMES`` control frames the coordinator decides: tick ``j`` hears every agent's
reports and statuses of the frames before ``decided_at(j)`` and what it publishes takes effect
at frame ``effect_frame(j)``, ``LEAD_FRAMES`` later, so that it decides while the world and
the agents fly the frames between (a costly tick, as the judgement of reachability once a sim
second, then seldom holds them up). An agent's status on the last frame of each window
(``closes_window``) tells the coordinator how many reports to wait for.
"""

from __future__ import annotations

from common.messages import Tick

TICK_FRAMES = 4  # control frames between the coordinator's ticks (12 a second at 48 Hz)
LEAD_FRAMES = 3 * TICK_FRAMES  # from the frame a tick is decided at to the one it acts at


def decided_at(tick: int) -> int:
    """The frame tick ``tick`` is decided at: it heard the frames before it."""
    return tick * TICK_FRAMES


def effect_frame(tick: int) -> int:
    """The frame at which what tick ``tick`` published takes effect."""
    return tick * TICK_FRAMES + LEAD_FRAMES


def tick_of(frame: int) -> int | None:
    """The tick that takes effect at ``frame``, or None if none does."""
    if frame < LEAD_FRAMES or frame % TICK_FRAMES:
        return None
    return (frame - LEAD_FRAMES) // TICK_FRAMES


def closes_window(first: int, last: int) -> bool:
    """Whether a frame from ``first`` to ``last`` is the last one a tick hears (its agents'
    statuses are due). An agent that catches up skips frames: its status at the frame it
    answers closes the windows it skipped, else a tick would wait for it for ever, and it
    for the tick."""
    return (last + 1) // TICK_FRAMES > first // TICK_FRAMES


def tick_fault(tick: Tick, frame: int) -> str | None:
    """Why a coordinator's tick is refused by a process at control frame ``frame``: it must
    take effect at a tick's frame, and it is decided ``LEAD_FRAMES`` ahead of that frame, after
    the frames before, so never further ahead of any process."""
    if tick_of(tick.frame) is None:
        return f"frame {tick.frame} is no tick's frame"
    if tick.frame > frame + LEAD_FRAMES + TICK_FRAMES:
        return f"frame {tick.frame} is too far ahead (now {frame})"
    return None
