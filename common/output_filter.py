"""Drop some lines of a process's output at its file descriptor, where Zenoh's Rust log writes
(to standard output) as well as Python."""

from __future__ import annotations

import contextlib
import os
import sys
import threading
from collections.abc import Callable, Iterator


@contextlib.contextmanager
def filtered_output(fd: int, keep: Callable[[bytes], bool]) -> Iterator[None]:
    """Within the block, pass each line written to file descriptor ``fd`` (1 or 2) on only if
    ``keep(line)``; on leaving, put ``fd`` back and pass on what is left."""
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    saved, out = os.dup(fd), os.dup(fd)
    read, write = os.pipe()
    os.dup2(write, fd)
    os.close(write)

    def pump() -> None:
        with os.fdopen(read, "rb") as lines, os.fdopen(out, "wb", buffering=0) as sink:
            for line in lines:
                if keep(line):
                    sink.write(line)

    thread = threading.Thread(target=pump, name=f"filter-fd{fd}", daemon=True)
    thread.start()
    try:
        yield
    finally:
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        os.dup2(saved, fd)  # the pipe's last writer gone: the pump reads to its end and stops
        os.close(saved)
        thread.join(timeout=5.0)
