"""Process plumbing shared by every ``__main__``: logging, and SIGINT/SIGTERM as a stop event."""

from __future__ import annotations

import logging
import signal
import sys
import threading

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2  # bad argument or configuration value
EXIT_TIMEOUT = 3  # the mission's sim-time limit passed
EXIT_PEER_LOST = 4  # a process this one depends on went away
EXIT_UNREACHABLE = 5  # a goal no path reaches
EXIT_INTERRUPTED = 130


def setup_logging(name: str, level: str = "INFO") -> logging.Logger:
    logging.basicConfig(level=level, stream=sys.stderr,
                        format=f"%(asctime)s {name} %(levelname)s %(message)s")
    logging.getLogger("zenoh").setLevel(logging.ERROR)
    return logging.getLogger(name)


def stop_on_signals(stop: threading.Event) -> None:
    """Make SIGINT and SIGTERM set ``stop`` (main thread only), so loops wind down cleanly."""

    def handler(signum: int, _frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
