"""The MCAP recording: round trip, a file cut short at any byte, a writer killed mid-stream."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from coordinator.recording import RecordingWriter, read_recording

KEYS = ["sar/t/drone/d1/state", "sar/t/drone/d1/cmd", "sar/t/mission/status"]


def write_some(path: Path, n: int, ends: list[int] | None = None) -> list[tuple[str, bytes]]:
    """Write ``n`` messages; ``ends`` gets the file size after each (flushed) message."""
    sent = [(KEYS[i % 3], bytes([i % 256]) * (1 + i % 40)) for i in range(n)]
    w = RecordingWriter(path, {"mission": {"name": "t", "config": "{}"}})
    for i, (key, payload) in enumerate(sent):
        w.write(key, payload, i / 48, 1_000 + i)
        if ends is not None:
            ends.append(path.stat().st_size)
    w.close()
    return sent


def test_round_trip_keeps_keys_payloads_stamps_and_metadata(tmp_path: Path) -> None:
    path = tmp_path / "r.mcap"
    sent = write_some(path, 200)
    rec = read_recording(path)
    assert rec.complete
    assert rec.metadata == {"mission": {"name": "t", "config": "{}"}}
    assert [(m.key, m.payload) for m in rec.messages] == sent
    assert abs(rec.messages[96].sim_time_s - 2.0) < 1e-9
    assert rec.messages[5].wall_ns == 1_005
    assert sum(rec.counts().values()) == 200


@settings(max_examples=40, deadline=None)
@given(cut=st.floats(0.0, 1.0))
def test_a_file_cut_anywhere_keeps_every_whole_message_before_the_cut(tmp_path_factory,
                                                                      cut: float) -> None:
    path = tmp_path_factory.mktemp("cut") / "r.mcap"
    ends: list[int] = []
    sent = write_some(path, 120, ends)
    data = path.read_bytes()
    at = int(cut * len(data))
    path.write_bytes(data[:at])
    rec = read_recording(path)
    assert rec.complete == (at == len(data))
    got = [(m.key, m.payload) for m in rec.messages]
    assert got == sent[: sum(1 for end in ends if end <= at)]


WRITER = """
import sys, time
from pathlib import Path
from coordinator.recording import RecordingWriter
w = RecordingWriter(Path({path!r}), {{"mission": {{"name": "k"}}}})
i = 0
while True:
    w.write("sar/k/drone/d1/state", i.to_bytes(4, "little") * 8, i / 48, time.time_ns())
    i += 1
    if i % 50 == 0:
        print(i, flush=True)
"""


def test_a_killed_writer_leaves_every_message_it_wrote_readable(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen([sys.executable, "-c", WRITER.format(path=str(path))],
                            stdout=subprocess.PIPE, text=True)
    written = 0
    deadline = time.monotonic() + 30
    while written < 2000 and time.monotonic() < deadline:
        written = int(proc.stdout.readline())  # type: ignore[union-attr]
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    rec = read_recording(path)
    assert not rec.complete
    assert rec.metadata == {"mission": {"name": "k"}}
    assert len(rec.messages) >= written >= 2000
    for i, m in enumerate(rec.messages):
        assert m.payload == i.to_bytes(4, "little") * 8
