"""A mission's bus traffic as an MCAP file: one channel per key, msgpack payloads as they were
carried, stamped with sim time.

The writer is unchunked and flushes every record to the operating system as it goes, so a hard
kill of the recording process loses at most the record being written; ``read_recording`` reads
such a cut-short file up to its last whole record. (With the library's default 1 MiB chunks a
killed writer leaves nothing readable: the chunk in memory is lost, and with it every message.)

Stamps: ``log_time`` is the sim time [ns] at which the message was recorded (the world's clock
as the recorder knows it), ``publish_time`` the wall time [ns since the epoch] it arrived.
"""

from __future__ import annotations

import struct
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from mcap.exceptions import McapError
from mcap.records import Channel, Footer, Message, Metadata
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

MESSAGE_ENCODING = "msgpack"  # an MCAP well-known encoding: self-describing, no schema
PROFILE = "sar-swarm"
NS = 1_000_000_000


@dataclass(frozen=True, slots=True)
class Recorded:
    """One recorded message: its key, sim time [s], wall arrival time [ns] and payload."""

    key: str
    sim_time_s: float
    wall_ns: int
    payload: bytes


class RecordingWriter:
    """Writes ``path``: metadata records first, then every message as it comes."""

    def __init__(self, path: Path, metadata: dict[str, dict[str, str]]) -> None:
        self._file: BinaryIO = path.open("wb")
        self._writer = Writer(self._file, use_chunking=False, compression=CompressionType.NONE)
        self._writer.start(profile=PROFILE)
        for name, data in metadata.items():
            self._writer.add_metadata(name, data)
        self._channels: dict[str, int] = {}
        self.counts: Counter[str] = Counter()
        self._file.flush()

    def write(self, key: str, payload: bytes, sim_time_s: float, wall_ns: int) -> None:
        channel = self._channels.get(key)
        if channel is None:
            channel = self._writer.register_channel(key, MESSAGE_ENCODING, 0)
            self._channels[key] = channel
        self._writer.add_message(channel, round(max(sim_time_s, 0.0) * NS), payload, wall_ns,
                                 sequence=self.counts[key])
        self.counts[key] += 1
        self._file.flush()

    def close(self) -> None:
        """Write the summary section (indexes, statistics) and close the file."""
        self._writer.finish()
        self._file.close()


@dataclass
class Recording:
    """What a recording holds; ``complete`` is False when it was cut short (no footer)."""

    metadata: dict[str, dict[str, str]]
    messages: list[Recorded]
    complete: bool

    def counts(self) -> Counter[str]:
        return Counter(m.key for m in self.messages)


class _WholeReads:
    """A file whose reads give all the bytes asked for or raise ``EOFError``, so that a record
    cut short is never taken for a whole one."""

    def __init__(self, f: BinaryIO) -> None:
        self._f = f

    def read(self, n: int = -1) -> bytes:
        data = self._f.read(n)
        if n > 0 and len(data) < n:
            raise EOFError(f"{n - len(data)} bytes missing")
        return data


def read_recording(path: Path) -> Recording:
    """Every whole record of ``path`` in file order, also of a file cut short by a crash."""
    metadata: dict[str, dict[str, str]] = {}
    messages: list[Recorded] = []
    channels: dict[int, str] = {}
    footer = complete = False
    with path.open("rb") as f:
        try:
            for record in StreamReader(_WholeReads(f)).records:  # type: ignore[arg-type]
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message) and record.channel_id in channels:
                    messages.append(Recorded(channels[record.channel_id], record.log_time / NS,
                                             record.publish_time, bytes(record.data)))
                elif isinstance(record, Metadata):
                    metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Footer):
                    footer = True
            complete = footer  # and the closing magic after it was whole
        except (McapError, EOFError, ValueError, OSError, struct.error):
            pass  # cut short: keep what was whole
    return Recording(metadata, messages, complete)
