"""Wall-clock time as the nodes see it: each node is handed one clock (tests pass their own), and
the bounds that relate the wall clock to the world's sim time live here once."""

from __future__ import annotations

import time
from collections.abc import Callable

Clock = Callable[[], float]  # wall seconds, monotonic: only differences mean anything
WALL_CLOCK: Clock = time.monotonic

MAX_RTF = 1000.0  # the fastest sim s per wall s the world may run (the config's top speed)
WORLD_GRACE_S = 1.0  # wall s the world's token may be gone before its stop event arrives
