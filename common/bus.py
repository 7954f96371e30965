"""The one place zenoh is imported: sessions, typed publishers, validating subscribers, presence.

Callbacks only decode, validate and hand the message to a sink (normally a queue's ``put``);
the node's own loop does the work. A message that fails validation is logged (rate-limited),
counted per subscription in ``Bus.dropped`` and dropped. Presence is exact: ``watch_presence``
hands on only the tokens of the identities it is given; any other token under the role's
prefix is logged, counted in ``Bus.dropped`` (``Bus.invalid_presence`` sums them) and ignored.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import threading
from collections import Counter
from collections.abc import Callable, Collection
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any, TypeVar

import zenoh

from common.codec import DecodeError, decode, encode
from common.keys import Keys

log = logging.getLogger(__name__)
T = TypeVar("T")
RETRY = {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2}


class BusMode(StrEnum):
    PEER = "peer"
    CLIENT = "client"
    ROUTER = "router"


@dataclass(frozen=True)
class BusConfig:
    """How a process joins the Zenoh network. The default is an isolated loopback peer:
    no multicast scouting, no listener; give ``connect``/``listen`` endpoints to join others."""

    mode: BusMode = BusMode.PEER
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    config_file: Path | None = None
    # wall s a reliable (blocking) publisher may wait for room in its transmit queue before
    # zenoh closes the link, losing what is in flight; None: zenoh's own (5 s)
    block_wait_s: float | None = None


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """The connection flags every process accepts."""
    g = parser.add_argument_group("zenoh")
    g.add_argument("--mode", choices=[m.value for m in BusMode],
                   default=BusMode.PEER.value,
                   help="zenoh session mode (default: peer)")
    g.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                   help="endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)")
    g.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                   help="endpoint to listen on, e.g. tcp/127.0.0.1:0 (repeatable)")
    g.add_argument("--zenoh-config", type=Path, default=None, metavar="FILE",
                   help="a zenoh JSON5 configuration file; the flags above override it")


def bus_config_from_args(args: argparse.Namespace) -> BusConfig:
    return BusConfig(mode=BusMode(args.mode), listen=tuple(args.listen),
                     connect=tuple(args.connect), config_file=args.zenoh_config)


def zenoh_config(cfg: BusConfig) -> zenoh.Config:
    """Translate ``cfg`` into a ``zenoh.Config`` (multicast scouting always off)."""
    conf = zenoh.Config.from_file(str(cfg.config_file)) if cfg.config_file else zenoh.Config()
    conf.insert_json5("mode", json.dumps(str(cfg.mode)))
    conf.insert_json5("scouting/multicast/enabled", "false")
    if cfg.listen or not cfg.config_file:
        conf.insert_json5("listen/endpoints", json.dumps(list(cfg.listen)))
    if cfg.connect or not cfg.config_file:
        conf.insert_json5("connect/endpoints", json.dumps(list(cfg.connect)))
    if not cfg.config_file:
        # processes start in any order: keep retrying an endpoint that is not up yet (a client
        # waits in open() until its router answers) instead of failing
        conf.insert_json5("connect/exit_on_failure", "false")
        conf.insert_json5("connect/timeout_ms", "-1")
        conf.insert_json5("connect/retry", json.dumps(RETRY))
    if cfg.block_wait_s is not None:
        conf.insert_json5("transport/link/tx/queue/congestion_control/block/wait_before_close",
                          json.dumps(round(cfg.block_wait_s * 1e6)))  # [µs]
    return conf


class Publisher:
    """Publishes messages of one key, counting them in ``sent`` (shared per session)."""

    def __init__(self, pub: zenoh.Publisher, key: str, sent: Counter[str]) -> None:
        self._pub = pub
        self._key = key
        self._sent = sent

    def put(self, msg: Any) -> None:
        self.put_raw(encode(msg))

    def put_raw(self, payload: bytes) -> None:
        """Publish an already encoded payload (a replayed recording)."""
        self._pub.put(payload)
        self._sent[self._key] += 1


class Bus:
    """One Zenoh session of one process in one mission."""

    def __init__(self, cfg: BusConfig, keys: Keys, name: str) -> None:
        self.keys = keys
        self.name = name
        self.dropped: Counter[str] = Counter()
        self.sent: Counter[str] = Counter()  # messages published, per key
        self._lock = threading.Lock()
        self._presence_counters: set[str] = set()  # the keys of ``dropped`` that count tokens
        self._rogue_tokens: set[str] = set()  # tokens of no identity, counted, still up
        self.session = zenoh.open(zenoh_config(cfg))

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.session.close()  # type: ignore[no-untyped-call]  # unannotated in zenoh's stubs

    def linked(self) -> bool:
        """Whether the session is linked to any router or peer now (not: cut off)."""
        info = self.session.info
        return bool(list(info.routers_zid()) or list(info.peers_zid()))

    def publisher(self, key: str, *, reliable: bool = True) -> Publisher:
        """A publisher on ``key``; ``reliable`` blocks rather than drops when congested."""
        cc = zenoh.CongestionControl.BLOCK if reliable else zenoh.CongestionControl.DROP
        return Publisher(self.session.declare_publisher(
            key, encoding=zenoh.Encoding("application/msgpack"), congestion_control=cc,
            express=True), key, self.sent)

    def subscribe(self, key_expr: str, cls: type[T], sink: Callable[[str, T], None]) -> None:
        """Deliver every valid ``cls`` message on ``key_expr`` as ``sink(key, msg)``."""
        id_field = getattr(cls, "KEY_ID_FIELD", "")
        concrete = not any(c in key_expr for c in "*$")  # then every sample's key is key_expr
        drone_id = self.keys.drone_id_of(key_expr) if concrete else None
        put = zenoh.SampleKind.PUT

        def on_sample(sample: zenoh.Sample) -> None:
            key = key_expr if concrete else str(sample.key_expr)
            try:
                if sample.kind != put:
                    raise DecodeError("a delete where a message was expected")
                msg = decode(cls, sample.payload.to_bytes())
                if id_field:
                    expected = drone_id if concrete else self.keys.drone_id_of(key)
                    if getattr(msg, id_field) != expected:
                        raise DecodeError(f"{id_field} {getattr(msg, id_field)!r} does not "
                                          f"match the key's drone {expected!r}")
            except DecodeError as exc:
                self.reject(key_expr, key, str(exc))
                return
            sink(key, msg)

        # run on Zenoh's network thread: no extra Python thread per subscriber, one hand-over
        # less per message (measured +25 % lockstep speed), and it never blocks interpreter exit
        self.session.declare_subscriber(key_expr,
                                        zenoh.handlers.Callback(on_sample, indirect=False))

    def subscribe_raw(self, key_expr: str, sink: Callable[[str, bytes], None]) -> None:
        """Deliver every payload put on ``key_expr``, undecoded, as ``sink(key, payload)``
        (for the recorder, which keeps what the bus carried, valid or not)."""

        def on_sample(sample: zenoh.Sample) -> None:
            if sample.kind == zenoh.SampleKind.PUT:
                sink(str(sample.key_expr), sample.payload.to_bytes())

        self.session.declare_subscriber(key_expr,
                                        zenoh.handlers.Callback(on_sample, indirect=False))

    def reject(self, counter: str, key: str, reason: str) -> None:
        """Count and log (rate-limited) one dropped message."""
        with self._lock:
            self.dropped[counter] += 1
            n = self.dropped[counter]
        if n <= 5 or n % 1000 == 0:
            log.warning("%s: dropped message #%d on %s: %s", self.name, n, key, reason)

    def serve(self, key: str) -> Queryable:
        """A queryable on ``key`` whose queries the node answers in its own loop."""
        return Queryable(self.session.declare_queryable(key, zenoh.handlers.FifoChannel(64)),
                         key)

    def query(self, key: str, cls: type[T], timeout: float = 1.0) -> T | None:
        """The first valid ``cls`` reply to a query on ``key`` (None if there is none)."""
        for reply in self.session.get(key, timeout=timeout):
            if reply.ok is None:
                continue
            try:
                return decode(cls, reply.ok.payload.to_bytes())
            except DecodeError as exc:
                self.reject(key, key, str(exc))
        return None

    def declare_token(self, role: str, node_id: str) -> zenoh.LivelinessToken:
        """Announce this process as ``alive/<role>/<node_id>`` for as long as the session lives."""
        return self.session.liveliness().declare_token(self.keys.alive(role, node_id))

    def watch_alive(self, key_expr: str, sink: Callable[[str, bool], None]) -> None:
        """Call ``sink(node_id, present)`` as liveliness tokens on ``key_expr`` come and go,
        starting with the ones already present: every token, unchecked (for tools that only
        wait for something to show up; nodes use ``watch_presence``)."""

        def on_sample(sample: zenoh.Sample) -> None:
            sink(Keys.last_chunk(str(sample.key_expr)), sample.kind == zenoh.SampleKind.PUT)

        self.session.liveliness().declare_subscriber(key_expr, on_sample, history=True)

    def watch_presence(self, role: str, ids: Collection[str],
                       sink: Callable[[str, bool], None]) -> None:
        """Call ``sink(node_id, present)`` as the liveliness token of each identity of ``role``
        in ``ids`` (exactly ``alive/<role>/<id>``) comes and goes, starting with those present:
        on changes only, and after a withdrawal the token is looked for again (``RECHECK_S``),
        so that a withdrawal heard late does not hide a token declared anew. Any other token
        under ``alive/<role>/`` (an id not in ``ids``, a wildcard) is ignored:
        logged, counted once in ``dropped`` (under ``keys.all_alive(role)``) when it appears,
        and its withdrawal is ignored too (counted only if its appearance was not seen)."""
        counter = self.keys.all_alive(role)
        exact = {self.keys.alive(role, node_id): node_id for node_id in ids}
        with self._lock:
            self._presence_counters.add(counter)
        put = zenoh.SampleKind.PUT
        presence = Presence(sink)

        def on_sample(sample: zenoh.Sample) -> None:
            key, up = str(sample.key_expr), sample.kind == put
            node_id = exact.get(key)
            if node_id is not None:
                heard = presence.heard(node_id, up)
                for delay in () if up else RECHECK_S:
                    timer = threading.Timer(delay, self.recheck, (presence, node_id, key, heard))
                    timer.daemon = True
                    timer.start()
                return
            with self._lock:
                seen = key in self._rogue_tokens
                if up:
                    self._rogue_tokens.add(key)
                else:
                    self._rogue_tokens.discard(key)
            if not seen:
                self.reject(counter, key, f"a liveliness token of no {role} of this mission "
                            f"{'declared' if up else 'withdrawn'}: ignored")
            elif not up:
                log.info("%s: the ignored liveliness token %s was withdrawn", self.name, key)

        self.session.liveliness().declare_subscriber(counter, on_sample, history=True)

    def recheck(self, presence: Presence, node_id: str, key: str, heard: int) -> None:
        """Look for the token ``key`` of ``node_id`` (withdrawn at sample ``heard``): found, it
        is present again (``Presence.found``)."""
        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None and presence.found(node_id, heard):
                log.warning("%s: the liveliness token %s is there after its withdrawal was "
                            "heard: present", self.name, key)

        with contextlib.suppress(zenoh.ZError):  # the session is closed
            self.session.liveliness().get(key, on_reply, timeout=RECHECK_TIMEOUT_S)

    @property
    def invalid_presence(self) -> int:
        """Liveliness tokens of no identity watched for, so far (``watch_presence``)."""
        with self._lock:
            return sum(self.dropped[c] for c in self._presence_counters)


# wall s after a token's withdrawal was heard that it is looked for again: a link that drops
# and comes back may deliver the old link's withdrawal after the token was declared anew
# (seen across hosts: the coordinator heard three agents' tokens go and none come back)
RECHECK_S = (0.5, 2.0, 5.0)
RECHECK_TIMEOUT_S = 1.0


class Presence:
    """What ``watch_presence`` last handed on to ``sink`` per identity, so that it hands on
    only changes; a recheck after a withdrawal counts only if nothing was heard since."""

    def __init__(self, sink: Callable[[str, bool], None]) -> None:
        self._sink = sink
        self._lock = threading.Lock()
        self._present: dict[str, bool] = {}
        self._heard: Counter[str] = Counter()  # the subscriber's samples per identity

    def heard(self, node_id: str, up: bool) -> int:
        """The subscriber's sample (token declared or withdrawn); its number."""
        with self._lock:
            self._heard[node_id] += 1
            self._hand_on(node_id, up)
            return self._heard[node_id]

    def found(self, node_id: str, heard: int) -> bool:
        """A recheck found the token after sample ``heard``: present again, unless the
        subscriber heard more since. True when that was news."""
        with self._lock:
            return self._heard[node_id] == heard and self._hand_on(node_id, True)

    def _hand_on(self, node_id: str, up: bool) -> bool:
        if self._present.get(node_id) is up:
            return False
        self._present[node_id] = up
        self._sink(node_id, up)  # an enqueue: cheap under the lock, and in order
        return True


ACCESS_CONTROL_LOG = "zenoh::net::routing::interceptor::access_control"


def log_refusals() -> None:
    """Have Zenoh log (on standard output) each key and identity its access control decides on
    first, refusals included ("... is unauthorized to Put (ingress) on KEY"), and its
    warnings; ``RUST_LOG`` overrides."""
    zenoh.init_log_from_env_or(f"warn,{ACCESS_CONTROL_LOG}=trace")


def serve_router(cfg: BusConfig, stop: threading.Event) -> None:
    """Run a Zenoh router (a session in router mode) until ``stop`` is set."""
    with zenoh.open(zenoh_config(BusConfig(BusMode.ROUTER, cfg.listen, cfg.connect,
                                           cfg.config_file))):
        stop.wait()


class Queryable:
    """A queryable served from the node's own loop: ``answer`` replies to pending queries."""

    def __init__(self, queryable: zenoh.Queryable[zenoh.handlers.Handler[zenoh.Query]],
                 key: str) -> None:
        self._q = queryable
        self._key = key

    def answer(self, reply: Callable[[str], Any | None]) -> int:
        """Reply ``reply(parameters)`` (a message, or None for no reply) to every pending
        query; return how many were answered."""
        n = 0
        while (query := self._q.try_recv()) is not None:
            with query:
                msg = reply(str(query.parameters))
                if msg is not None:
                    query.reply(self._key, encode(msg))
                    n += 1
        return n
