"""The coordinator's journal: snapshots and an append-only log that survive a crash."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from coordinator.journal import Journal, read_log, recover


def test_records_after_the_newest_snapshot_come_back_in_order(tmp_path: Path) -> None:
    j = Journal(tmp_path)
    j.append("report", 1)
    j.commit()
    j.snapshot({"cells": [1]})
    j.append("report", 2)
    j.append("mission", {"phase": "scanning"})
    j.commit()
    j.append("report", 3)  # never committed: lost with the crash
    state, records = recover(tmp_path)
    assert state == {"cells": [1]}
    assert records == [("report", 2), ("mission", {"phase": "scanning"})]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log-1.bin", "snapshot-1.pkl"]


def test_an_empty_folder_recovers_nothing(tmp_path: Path) -> None:
    assert recover(tmp_path) == (None, [])


@settings(max_examples=30, deadline=None)
@given(cut=st.integers(0, 400), flip=st.integers(0, 400))
def test_a_torn_or_corrupt_tail_keeps_every_whole_record_before_it(tmp_path_factory, cut: int,
                                                                  flip: int) -> None:
    folder = tmp_path_factory.mktemp("j")
    j = Journal(folder)
    for k in range(20):
        j.append("report", {"k": k, "pad": "x" * k})
        j.commit()
    j.close()
    data = (folder / "log-0.bin").read_bytes()
    whole = read_log(data)
    assert [r[1]["k"] for r in whole] == list(range(20))
    torn = data[: len(data) - cut]
    got = read_log(torn)
    assert got == whole[: len(got)] and (cut > 0 or len(got) == 20)
    if flip < len(data):
        bad = bytearray(data)
        bad[flip] ^= 0xFF
        got = read_log(bytes(bad))
        assert got == whole[: len(got)] and len(got) < 20


WRITER = """
import sys
from coordinator.journal import Journal
j = Journal({folder!r})
k = 0
while True:
    j.append("report", k)
    j.commit()
    if k % 200 == 0:
        j.snapshot({{"upto": k}})
    print(k, flush=True)
    k += 1
"""


def test_a_writer_killed_mid_stream_loses_nothing_it_committed(tmp_path: Path) -> None:
    proc = subprocess.Popen([sys.executable, "-c", WRITER.format(folder=str(tmp_path))],
                            stdout=subprocess.PIPE, text=True)
    committed = -1
    while committed < 700:
        committed = int(proc.stdout.readline())  # type: ignore[union-attr]
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    state, records = recover(tmp_path)
    assert state is not None
    upto = state["upto"]  # the snapshot holds record ``upto``; its log the ones after
    ks = [k for _, k in records]
    assert ks[: committed - upto] == list(range(upto + 1, committed + 1))
    assert ks == list(range(upto + 1, upto + 1 + len(ks)))


def test_a_journal_opened_after_a_torn_tail_cuts_it_off_and_appends_readably(
        tmp_path: Path) -> None:
    j = Journal(tmp_path)
    for k in range(3):
        j.append("report", k)
    j.commit()
    j.close()
    with (tmp_path / "log-0.bin").open("ab") as f:
        f.write(b"\x40\x00\x00\x00torn")  # the record being written at the kill
    again = Journal(tmp_path)
    again.append("report", 3)
    again.commit()
    assert recover(tmp_path) == (None, [("report", k) for k in range(4)])
