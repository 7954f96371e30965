"""The coordinator's journal: what it must not forget when it is killed, kept crash-safely.

A folder holds snapshots (``snapshot-<n>.pkl``: the whole state, written to a temporary file,
fsynced, then renamed over, and the folder fsynced) and, after snapshot ``n``, the append-only
log ``log-<n>.bin`` of what changed since: records framed by their length and CRC-32, written
ahead of what they cause and fsynced at every ``commit``. ``recover`` loads the newest snapshot
and the whole records of its log, stopping at a torn tail (the record being written at the kill).

Payloads are pickled: the journal is written and read only by the coordinator itself (its
snapshot is a ``coordinator.state.CoordinatorState``, its records what changed since).
"""

from __future__ import annotations

import os
import pickle
import struct
import zlib
from pathlib import Path
from typing import Any

HEADER = struct.Struct("<II")  # payload length, CRC-32 of the payload


class Journal:
    """Writes the journal in ``folder`` (created), continuing after what is already there."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.generation = _newest(self.folder, "snapshot") or 0
        path = self.folder / f"log-{self.generation}.bin"
        if path.exists():  # cut a torn tail off: what is appended must stay readable
            with path.open("r+b") as f:
                f.truncate(whole_length(f.read()))
        self._log = path.open("ab")
        self._pending: list[bytes] = []
        self.records = 0

    def append(self, kind: str, data: Any) -> None:
        """Queue one record; it is durable after the next ``commit``."""
        payload = pickle.dumps((kind, data), protocol=pickle.HIGHEST_PROTOCOL)
        self._pending.append(HEADER.pack(len(payload), zlib.crc32(payload)) + payload)

    def commit(self) -> None:
        """Write the queued records and fsync them."""
        if not self._pending:
            return
        self._log.write(b"".join(self._pending))
        self._log.flush()
        os.fdatasync(self._log.fileno())
        self.records += len(self._pending)
        self._pending.clear()

    def snapshot(self, state: Any) -> None:
        """Make ``state`` the new base: write snapshot ``n + 1``, start its empty log, drop the
        older generation. Records still queued belong to the old log and are committed first."""
        self.commit()
        n = self.generation + 1
        final = self.folder / f"snapshot-{n}.pkl"
        tmp = final.with_suffix(".tmp")
        with tmp.open("wb") as f:
            pickle.dump(state, f, protocol=pickle.HIGHEST_PROTOCOL)
            f.flush()
            os.fsync(f.fileno())
        (self.folder / f"log-{n}.bin").touch()
        tmp.replace(final)
        _fsync_dir(self.folder)
        self._log.close()
        self._log = (self.folder / f"log-{n}.bin").open("ab")
        for old in (f"snapshot-{self.generation}.pkl", f"log-{self.generation}.bin"):
            (self.folder / old).unlink(missing_ok=True)
        self.generation = n

    def close(self) -> None:
        self.commit()
        self._log.close()


def recover(folder: Path) -> tuple[Any | None, list[tuple[str, Any]]]:
    """The newest snapshot's state (None if there is none) and the records logged after it."""
    folder = Path(folder)
    n = _newest(folder, "snapshot")
    state = None
    if n is not None:
        with (folder / f"snapshot-{n}.pkl").open("rb") as f:
            state = pickle.load(f)
    log = folder / f"log-{n or 0}.bin"
    return state, read_log(log.read_bytes()) if log.exists() else []


def read_log(data: bytes) -> list[tuple[str, Any]]:
    """The whole records of a log, up to the first torn or corrupt one."""
    return [pickle.loads(payload) for payload in _payloads(data)]


def whole_length(data: bytes) -> int:
    """The bytes of a log up to the end of its last whole record."""
    return sum(HEADER.size + len(payload) for payload in _payloads(data))


def _payloads(data: bytes):
    at = 0
    while at + HEADER.size <= len(data):
        length, crc = HEADER.unpack_from(data, at)
        payload = data[at + HEADER.size: at + HEADER.size + length]
        if len(payload) < length or zlib.crc32(payload) != crc:
            return
        yield payload
        at += HEADER.size + length


def _newest(folder: Path, stem: str) -> int | None:
    numbers = [int(p.stem.split("-", 1)[1]) for p in folder.glob(f"{stem}-*.pkl")
               if p.stem.split("-", 1)[1].isdigit()]
    return max(numbers) if numbers else None


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
