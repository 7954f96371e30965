"""A process's heartbeat: how the others tell a slow process from a stopped or wedged one.

A thread beside the node's loop publishes a ``Beat`` on ``beat/<node id>`` every
``BEAT_EVERY_S`` of wall time, but only while the loop is alive: it passed a point of progress
(``progress``) since the last beat, or it is waiting for an input (``waiting``), or it is
inside a step whose thread CPU time still grows and is under ``step_cpu_s``. A stopped process
(SIGSTOP, a debugger) sends nothing; a loop blocked for good neither progresses nor spends CPU;
one spinning in a step past its own CPU bound stops beating too. A loaded machine only slows
the loop down, and every beat it misses is one its thread did not get the CPU to send, so a
bound of several beat periods on their silence holds under load (README, "Time and
synchronisation").
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Iterator

from common.bus import Bus
from common.messages import Beat

BEAT_EVERY_S = 0.1  # wall s between beats of a live loop


class Heartbeat:
    """Beats for the loop of the calling thread as ``node_id`` on ``bus`` until ``close``."""

    def __init__(self, bus: Bus, node_id: str, *, step_cpu_s: float = math.inf,
                 every_s: float = BEAT_EVERY_S) -> None:
        self._pub = bus.publisher(bus.keys.beat(node_id))
        self._node_id = node_id
        self._step_cpu_s = step_cpu_s
        self._every_s = every_s
        self._cpu_clock = time.pthread_getcpuclockid(threading.get_ident())
        self.frame = -1  # the newest frame the loop reached
        self._progress = 0  # points of progress passed
        self._waits = 0  # waits the loop is in (nested)
        self._seen = (-1, math.nan)  # (progress, CPU s) at the last look
        self._step_began = self._cpu()  # CPU s at the last point of progress
        self._stop = threading.Event()
        self._lock = threading.Lock()  # beats come from the loop and from the thread
        self._thread = threading.Thread(target=self._run, name=f"beat-{node_id}", daemon=True)
        self._thread.start()

    def _cpu(self) -> float:
        return time.clock_gettime(self._cpu_clock)

    def progress(self, frame: int | None = None) -> None:
        """The loop passed a point of progress (at control frame ``frame``, if given)."""
        self._progress += 1
        self._step_began = self._cpu()
        if frame is not None:
            self.frame = frame

    @contextlib.contextmanager
    def waiting(self) -> Iterator[None]:
        """The loop waits for an input (a message, a query's answer) while inside."""
        self._waits += 1
        try:
            yield
        finally:
            self._waits -= 1
            self.progress()

    def beat(self) -> None:
        """Beat now (when the loop begins to wait for another process, so that it hears at
        once how far this one got)."""
        with self._lock:
            self._pub.put(Beat(self._node_id, self.frame))

    def alive(self) -> bool:
        """Whether the loop did something since the last look (see the module's docstring)."""
        progress, cpu = self._progress, self._cpu()
        last_progress, last_cpu = self._seen
        self._seen = (progress, cpu)
        if progress != last_progress or self._waits:
            return True
        return cpu > last_cpu and cpu - self._step_began < self._step_cpu_s

    def _run(self) -> None:
        while not self._stop.wait(self._every_s):
            if self.alive():
                with contextlib.suppress(Exception):  # a closing session: the loop is ending
                    self.beat()

    def close(self) -> None:
        self._stop.set()
        self._thread.join()


def waiting(heartbeat: Heartbeat | None) -> contextlib.AbstractContextManager[None]:
    """``heartbeat.waiting()``, or nothing without a heartbeat (a node driven by a test)."""
    return contextlib.nullcontext() if heartbeat is None else heartbeat.waiting()
