"""A minimal Foxglove WebSocket client (for the tests and the benchmark): it connects to the
live view, subscribes to every channel the server advertises and keeps each message, decoded
against the schema the server advertised with it (protobuf through ``mcap-protobuf-support``,
or JSON). Needs the ``test`` extras (websockets, mcap-protobuf-support)."""

from __future__ import annotations

import base64
import json
import struct
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect
from websockets.typing import Subprotocol

SUBPROTOCOL = Subprotocol("foxglove.sdk.v1")
MESSAGE_DATA = 1  # the opcode of a binary message-data frame


@dataclass
class Received:
    topic: str
    log_time_ns: int
    message: Any  # a protobuf message, or for a JSON channel a dict


@dataclass
class Collector:
    """Collects from ``url`` on its own thread (``start``) until the server closes the
    connection or ``stop`` is called."""

    url: str
    connect_timeout_s: float = 120.0
    messages: list[Received] = field(default_factory=list)
    channels: dict[int, dict[str, Any]] = field(default_factory=dict)  # id -> advertised
    connected: threading.Event = field(default_factory=threading.Event)
    error: BaseException | None = None
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None

    def start(self) -> Collector:
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 10.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)

    def join(self, timeout_s: float) -> None:
        if self._thread is not None:
            self._thread.join(timeout_s)

    def topic(self, name: str) -> list[Received]:
        return [m for m in self.messages if m.topic == name]

    def _run(self) -> None:
        try:
            self._collect()
        except BaseException as exc:  # handed to the test, which fails on it
            self.error = exc

    def _collect(self) -> None:
        deadline = time.monotonic() + self.connect_timeout_s
        while True:
            try:
                ws = connect(self.url, subprotocols=[SUBPROTOCOL], open_timeout=2)
                break
            except OSError:
                if time.monotonic() > deadline or self._stop.is_set():
                    raise
                time.sleep(0.2)
        self.connected.set()
        decoders: dict[int, Any] = {}  # subscription id -> (topic, decode)
        factory = DecoderFactory()
        with ws:
            while not self._stop.is_set():
                try:
                    frame = ws.recv(timeout=0.5)
                except TimeoutError:
                    continue
                except ConnectionClosed:
                    return
                if isinstance(frame, str):
                    self._on_text(ws, json.loads(frame), decoders, factory)
                elif frame[0] == MESSAGE_DATA:
                    sub, log_time = struct.unpack_from("<IQ", frame, 1)
                    topic, decode = decoders[sub]
                    self.messages.append(Received(topic, log_time, decode(frame[13:])))

    def _on_text(self, ws: Any, msg: dict[str, Any], decoders: dict[int, Any],
                 factory: DecoderFactory) -> None:
        if msg.get("op") != "advertise":
            return
        subscriptions = []
        for ch in msg["channels"]:
            self.channels[ch["id"]] = ch
            decoders[ch["id"]] = (ch["topic"], decoder(ch, factory))
            subscriptions.append({"id": ch["id"], "channelId": ch["id"]})
        ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))


def decoder(channel: dict[str, Any], factory: DecoderFactory) -> Any:
    """bytes -> message for an advertised channel (a dict for JSON)."""
    if channel["encoding"] == "json":
        return lambda data: json.loads(data)
    schema = Schema(id=channel["id"], name=channel["schemaName"], encoding="protobuf",
                    data=base64.b64decode(channel["schema"]))
    decode = factory.decoder_for("protobuf", schema)
    assert decode is not None, f"no protobuf decoder for {channel['schemaName']}"
    return decode
