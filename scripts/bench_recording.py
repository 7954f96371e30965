"""What a recording keeps when its writer is killed, and how fast it writes.

    .venv/bin/python scripts/bench_recording.py [--messages 20000]

For each writer, a child process writes ``--messages`` messages of 200 bytes (the size of a
drone state), says so, and is SIGKILLed; the parent reads back what the file holds. Writers:
the ``mcap`` library's default (chunked, 1 MiB chunks, zstd), and ours
(``coordinator.recording.RecordingWriter``: unchunked, flushed per record). Also the time per
message of ours, written without a kill.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from coordinator.recording import RecordingWriter, read_recording

CHILD = """
import time
from pathlib import Path
payload = bytes(200)
if {ours!r}:
    from coordinator.recording import RecordingWriter
    w = RecordingWriter(Path({path!r}), {{"mission": {{"name": "bench"}}}})
    for i in range({n}):
        w.write("sar/bench/drone/d1/state", payload, i / 48, time.time_ns())
else:
    from mcap.writer import Writer
    f = open({path!r}, "wb")
    w = Writer(f)
    w.start()
    ch = w.register_channel("sar/bench/drone/d1/state", "msgpack", 0)
    for i in range({n}):
        w.add_message(ch, i, payload, i)
print("written", flush=True)
time.sleep(60)
"""


def killed_writer(ours: bool, n: int, folder: Path) -> int:
    """Messages readable after the writer of ``n`` messages was SIGKILLed."""
    path = folder / ("ours.mcap" if ours else "default.mcap")
    proc = subprocess.Popen([sys.executable, "-c", CHILD.format(ours=ours, path=str(path),
                                                                n=n)],
                            stdout=subprocess.PIPE, text=True)
    proc.stdout.readline()  # type: ignore[union-attr]
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    return len(read_recording(path).messages)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--messages", type=int, default=20_000)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for ours in (False, True):
            kept = killed_writer(ours, args.messages, folder)
            name = "ours (unchunked, flushed)" if ours else "mcap default (1 MiB chunks)"
            print(f"{name:30s} killed after {args.messages} messages: {kept} readable")
        w = RecordingWriter(folder / "speed.mcap", {})
        t0 = time.perf_counter()
        for i in range(args.messages):
            w.write("sar/bench/drone/d1/state", bytes(200), i / 48, i)
        spent = time.perf_counter() - t0
        w.close()
        print(f"ours: {1e6 * spent / args.messages:.1f} us per message "
              f"({args.messages / spent:,.0f} messages/s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
