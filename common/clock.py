"""Wall-clock time as the nodes see it: each node is handed one clock (tests pass their own), and
the bounds that relate the wall clock to the world's sim time live here once."""

from __future__ import annotations

import time
from collections.abc import Callable

Clock = Callable[[], float]  # wall seconds, monotonic: only differences mean anything
WALL_CLOCK: Clock = time.monotonic

MAX_RTF = 1000.0  # the fastest sim s per wall s the world may run (the config's top speed)
WORLD_GRACE_S = 1.0  # wall s the world's token may be gone before its stop event arrives


def world_gone(gone_at: float | None, now: float, linked: Callable[[], bool]
               ) -> tuple[float | None, bool]:
    """Whether the world counts as gone for good: its token vanished ``WORLD_GRACE_S`` before
    ``now`` while this process was ``linked()`` to the network. Cut off itself (no router or
    peer linked: a network cut), it cannot tell, and the grace starts again once it is
    linked. Returns the vanishing time to keep (None: the world is there) and the verdict."""
    if gone_at is None:
        return None, False
    if not linked():
        return now, False
    return gone_at, now - gone_at > WORLD_GRACE_S
