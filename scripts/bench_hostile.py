"""Push hostile messages at every subscribed key of a running mission.

    scripts/bench_hostile.py --mission NAME --connect tcp/127.0.0.1:7447 [--drones d1,d2,d3,r1]
                             [--count 10000] [--rate 2000] [--seed 0] [--kinds K,...]
                             [--scenario FILE] [--json OUT]

Starts nothing: it joins the mission's Zenoh network (as a peer it listens on a loopback port
of its own unless given ``--listen``: peers do not relay, so every one must link to it), sends
at least ``--count`` hostile payloads in all, spread evenly over the keys some process
subscribes to (``KEY_KINDS``, for every drone of ``--drones`` and for the unknown ids of
``--ghosts``), ``--rate`` per second per key, and prints how many it sent per key. The payloads
(fixed ``--seed``) mix every kind of ``KINDS``: random bytes, truncated encodings, wrong field
types, NaN and infinities, unknown schema versions, missing or unknown fields, and per key
frames from the far future or the past, values outside the area or the sensor, huge arrays,
senders that do not match the key and ids that are not ids. Each receiver must drop and count
them (``bus_dropped`` in its results; the report's ``bus.dropped``).

``hostile_payloads(rng, key_kind, n)`` is the generator; the pieces (``template``, the mutations,
``domain_payload``) are what tests/integration/test_hostile_bus.py draws from with hypothesis.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import msgpack
import numpy as np

from common.bus import Bus, BusMode, add_bus_arguments, bus_config_from_args
from common.codec import MAX_ITEMS, MAX_PAYLOAD, MAX_STR, DecodeError, decode, encode
from common.config import MissionConfig, load_config
from common.grid import GridGeometry
from common.keys import Keys
from common.messages import (
    COORDINATOR,
    MAX_WAYPOINTS,
    WORLD,
    AgentStatus,
    DroneState,
    LidarScan,
    MapUpdate,
    MissionStatus,
    ObstacleReport,
    PersonReport,
    PersonSighting,
    RotorCommand,
    Task,
    Tick,
    WorldEvent,
)


@dataclass(frozen=True)
class Context:
    """What the payloads assume of the mission: the area [m], the frame period [s], the lidar,
    the coverage cells and the drones that exist."""

    width_m: float = 30.0
    height_m: float = 30.0
    frame_dt: float = 5 / 240
    lidar_beams: int = 180
    lidar_range_m: float = 8.0
    cell_m: float = 3.0
    drones: tuple[str, ...] = ("d1", "d2", "d3", "r1")

    @classmethod
    def of(cls, cfg: MissionConfig) -> Context:
        return cls(cfg.forest.width_m, cfg.forest.height_m,
                   cfg.sim.steps_per_frame / cfg.sim.physics_hz, cfg.sensors.lidar_beams,
                   cfg.sensors.lidar_range_m, cfg.coverage.cell_m, tuple(cfg.all_drone_ids))

    @property
    def cells(self) -> int:
        return GridGeometry(self.width_m, self.height_m, self.cell_m).size

    def other(self, drone: str) -> str:
        """A real drone id that is not ``drone``."""
        return next((d for d in self.drones if d != drone), f"{drone}x")


# key kind -> (message class, key of a drone or of the mission); who subscribes in the comment
KEY_KINDS: dict[str, tuple[type, Callable[[Keys, str], str]]] = {
    "cmd": (RotorCommand, lambda k, d: k.drone_cmd(d)),  # world
    "tick": (Tick, lambda k, _d: k.mission_tick),  # world, agents
    "mission_status": (MissionStatus, lambda k, _d: k.mission_status),  # world, agents
    "state": (DroneState, lambda k, d: k.drone_state(d)),  # agent
    "scan": (LidarScan, lambda k, d: k.drone_scan(d)),  # agent
    "sighting": (PersonSighting, lambda k, d: k.drone_sighting(d)),  # agent
    "task": (Task, lambda k, d: k.drone_task(d)),  # agent
    "map_update": (MapUpdate, lambda k, _d: k.map_update),  # agents
    "obstacles": (ObstacleReport, lambda k, d: k.drone_obstacles(d)),  # coordinator
    "person": (PersonReport, lambda k, d: k.drone_person(d)),  # coordinator
    "status": (AgentStatus, lambda k, d: k.drone_status(d)),  # coordinator
    "world_event": (WorldEvent, lambda k, _d: k.world_event),  # coordinator
}
MISSION_KINDS = ("mission_status", "tick", "map_update", "world_event")  # one key per mission

GENERIC = ("bytes", "truncated", "wrong_type", "non_finite", "schema", "fields")
DOMAIN = ("future", "past", "outside", "huge", "sender", "bad_id")
KINDS = GENERIC + DOMAIN
WEIGHTS = {"huge": 0.2}  # relative to 1 for every other kind: huge payloads are slow
BAD_IDS = ("", "d1/x", "a b", "*", "-" * 65, "d1/**")
JUNK: tuple[Any, ...] = (None, True, 7, 2.5, "x", b"\x00", [1.0, 2.0], {"a": 1}, -(2**63))
NON_FINITE = (math.nan, math.inf, -math.inf)


def template(key_kind: str, drone: str = "d1", ctx: Context = Context(), frame: int = 100):
    """A valid message of ``key_kind`` from ``drone`` (for ``drone``) at ``frame``."""
    t = frame * ctx.frame_dt
    mid = (ctx.width_m / 2, ctx.height_m / 2)
    if key_kind == "cmd":
        return RotorCommand(drone, frame, (15000.0,) * 4)
    if key_kind == "tick":
        return Tick(COORDINATOR, (frame // 4 + 1) * 4, frame * ctx.frame_dt, "scanning", 0, (),
                    ())
    if key_kind == "mission_status":
        return MissionStatus(COORDINATOR, t, "scanning", ctx.cells, 0, 0, "", bytes(ctx.cells),
                             (), (), 0, 0)
    if key_kind == "state":
        return DroneState(WORLD, drone, frame, t, (*mid, 3.0), (0.0, 0.0, 0.0, 1.0),
                          (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), False)
    if key_kind == "scan":
        ranges = np.full(ctx.lidar_beams, ctx.lidar_range_m, "<f4").tobytes()
        return LidarScan(WORLD, drone, frame, t, 0.0, 2 * math.pi / ctx.lidar_beams,
                         ctx.lidar_range_m, ranges)
    if key_kind == "sighting":
        return PersonSighting(WORLD, drone, frame, t, (0.5, 0.2, -2.5))
    if key_kind == "task":
        return Task(COORDINATOR, drone, 1, "hold", 3.0, b"", b"")
    if key_kind == "map_update":
        return MapUpdate(COORDINATOR, 1, t, np.array([0], "<u4").tobytes(), b"\x02")
    if key_kind == "obstacles":
        ends = np.array([[mid[0] + 1.0, mid[1]]], "<f4").tobytes()
        return ObstacleReport(drone, frame, t, (*mid, 3.0), ends, b"\x01")
    if key_kind == "person":
        return PersonReport(drone, frame, t, (*mid, 0.1))
    if key_kind == "status":
        return AgentStatus(drone, frame, t, "flying", (*mid, 3.0), False, "", 1, 0, (), 0)
    if key_kind == "world_event":
        return WorldEvent(WORLD, frame, t, "collision", drone, "hit trunk 1")
    raise ValueError(f"unknown key kind {key_kind!r}")


def _body(msg: Any) -> dict:
    return msgpack.unpackb(encode(msg), raw=False)


def _pack(body: dict) -> bytes:
    return msgpack.packb(body, use_bin_type=True)


def _rejected(cls: type, payload: bytes) -> bool:
    try:
        decode(cls, payload)
    except DecodeError:
        return True
    return False


def truncated(msg: Any, cut: int) -> bytes:
    """``msg``'s encoding cut short (``cut`` bytes, modulo its length)."""
    data = encode(msg)
    return data[:cut % len(data)]


def wrong_type(msg: Any, field: int, junk: int) -> bytes:
    """Field number ``field`` (modulo) of ``msg`` replaced by ``JUNK[junk]`` (modulo), or by the
    next junk the codec refuses there."""
    names = [f.name for f in fields(msg)]
    name = names[field % len(names)]
    body = _body(msg)
    for k in range(len(JUNK)):
        body[name] = JUNK[(junk + k) % len(JUNK)]
        payload = _pack(body)
        if _rejected(type(msg), payload):
            return payload
    raise ValueError(f"no junk the codec refuses in {name}")  # every field refuses some


def _float_paths(msg: Any) -> list[tuple[str, int | None]]:
    """(field, index in a tuple or None) of every float of ``msg``."""
    out: list[tuple[str, int | None]] = []
    for f in fields(msg):
        v = getattr(msg, f.name)
        if isinstance(v, float):
            out.append((f.name, None))
        elif isinstance(v, tuple) and v and all(isinstance(x, float) for x in v):
            out += [(f.name, i) for i in range(len(v))]
    return out


def non_finite(msg: Any, where: int, value: int) -> bytes:
    """One float of ``msg`` (number ``where``, modulo) set to NaN, +inf or -inf (``value``); a
    message without floats gets it in its first field."""
    body = _body(msg)
    bad = NON_FINITE[value % len(NON_FINITE)]
    paths = _float_paths(msg) or [(fields(msg)[0].name, None)]
    name, i = paths[where % len(paths)]
    if i is None:
        body[name] = bad
    else:
        body[name] = [bad if k == i else x for k, x in enumerate(body[name])]
    return _pack(body)


def bad_schema(msg: Any, value: Any) -> bytes:
    """``msg`` with schema version ``value`` (the real one becomes one more)."""
    if value == type(msg).SCHEMA:
        value += 1
    return _pack({**_body(msg), "schema": value})


def bad_fields(msg: Any, field: int, add: bool) -> bytes:
    """``msg`` with an unknown field added, or field number ``field`` (modulo) left out."""
    body = _body(msg)
    if add:
        body[f"x{field}"] = field
    else:
        del body[fields(msg)[field % len(fields(msg))].name]
    return _pack(body)


def changed(msg: Any, **changes: Any) -> Any:
    """``msg`` with ``changes`` to its fields, unchecked."""
    return type(msg)(**{**{f.name: getattr(msg, f.name) for f in fields(msg)}, **changes})


def domain_payload(rng: np.random.Generator, kind: str, key_kind: str, drone: str = "d1",
                   ctx: Context = Context(), frame: int = 100) -> bytes:
    """A payload of ``key_kind`` for ``drone``'s key at ``frame``, well formed but for one fault
    of ``kind`` (one of ``DOMAIN``): every one of them must be refused by its receiver. "past"
    means the early past (frame or time near 0, or negative where the receiver keeps no
    order)."""
    msg = template(key_kind, drone, ctx, frame)
    w, h, dt = ctx.width_m, ctx.height_m, ctx.frame_dt
    far = int(rng.integers(2**30, 2**52))  # a frame far in the future
    late = float(10 ** rng.uniform(4, 9))  # a sim time far in the future, often within codec bounds
    outside = (float(rng.choice([-1, 1]) * rng.uniform(1e3, 1e6)), float(rng.uniform(0, h)))
    many = int(rng.choice([5_000, 100_000, MAX_ITEMS + 1], p=[0.6, 0.35, 0.05]))
    if kind == "sender":
        # where the key's id field is drone_id: a stranger as sender, or another drone's id
        if key_kind in ("state", "scan", "sighting", "task") and rng.random() < 0.5:
            return encode(changed(msg, drone_id=ctx.other(drone)))
        stranger = str(rng.choice(["attacker", ctx.other(drone),
                                   COORDINATOR if msg.sender == WORLD else WORLD]))
        return encode(changed(msg, sender=stranger))
    if kind == "bad_id":
        bad = str(rng.choice(BAD_IDS[1:] if key_kind == "world_event" else BAD_IDS))
        if key_kind in ("state", "scan", "sighting", "task") and rng.random() < 0.5:
            return encode(changed(msg, drone_id=bad))
        if key_kind == "mission_status":
            return encode(changed(msg, drones=(bad,), drone_cells=(0,)))
        if key_kind == "tick":
            return encode(changed(msg, drones=(bad,), tasks=(1,)))
        if key_kind == "world_event":
            return encode(changed(msg, drone_id=bad))
        return encode(changed(msg, sender=bad))
    if key_kind == "cmd":
        if kind == "future":
            return encode(changed(msg, frame=far))
        if kind == "past":
            return encode(changed(msg, frame=int(rng.integers(0, 3))))
        if kind == "outside":
            rpm = float(rng.choice([-1.0, 1.0]) * rng.uniform(1e5 + 1, 1e9))
            return encode(changed(msg, rpm=(rpm, 15000.0, 15000.0, 15000.0)))
        return encode(changed(msg, rpm=(15000.0,) * many))  # huge
    if key_kind == "tick":
        if kind == "future":
            return encode(changed(msg, frame=far * 4))
        if kind == "past":
            return encode(changed(msg, frame=-int(rng.integers(1, 2**40))))
        if kind == "outside":
            return encode(changed(msg, frame=msg.frame + int(rng.integers(1, 4))))
        return encode(changed(msg, drones=tuple(f"d{i}" for i in range(many)),  # huge
                              tasks=(1,) * many))
    if key_kind == "mission_status":
        if kind == "future":
            phase = str(rng.choice(["scanning", "complete", "aborted"]))
            return encode(changed(msg, sim_time=late, phase=phase))
        if kind == "past":
            return encode(changed(msg, sim_time=-float(rng.uniform(1, 1e6))))
        if kind == "outside":
            return encode(changed(msg, cells_scanned=ctx.cells + 1))
        if rng.random() < 0.5:  # huge
            return encode(changed(msg, cell_states=bytes(many)))
        return encode(changed(msg, drones=("d1",) * many, drone_cells=()))
    if key_kind == "state":
        if kind == "future":
            pick = rng.integers(3)
            if pick == 0:  # a frame far ahead, its time too: past any sane clock
                return encode(changed(msg, frame=far, sim_time=far * dt))
            if pick == 1:  # a consistent frame and time beyond the world's time limit
                return encode(changed(msg, frame=round(late / dt), sim_time=round(late / dt) * dt))
            return encode(changed(msg, frame=far))  # a frame that disagrees with its time
        if kind == "past":
            f = int(rng.integers(0, 3))
            return encode(changed(msg, frame=f, sim_time=f * dt))
        if kind == "outside":
            z = float(rng.choice([3.0, -50.0, 1e5]))
            return encode(changed(msg, position=(*outside, z) if z == 3.0 else (w / 2, h / 2, z)))
        return encode(changed(msg, position=(1.0,) * many))  # huge
    if key_kind == "scan":
        if kind == "future":
            return encode(changed(msg, frame=far))
        if kind == "past":
            return encode(changed(msg, frame=int(rng.integers(0, 3))))
        if kind == "outside":  # a lidar that reaches much further
            reach = float(rng.uniform(50, 1000))
            return encode(changed(msg, max_range=reach, ranges=np.full(
                ctx.lidar_beams, reach, "<f4").tobytes()))
        n = min(many, (MAX_PAYLOAD - 1000) // 4)  # huge
        return encode(changed(msg, ranges=np.ones(n, "<f4").tobytes()))
    if key_kind == "sighting":
        if kind == "future":
            return encode(changed(msg, frame=far))
        if kind == "past":
            return encode(changed(msg, frame=int(rng.integers(0, 3))))
        if kind == "outside":
            return encode(changed(msg, offset=(*outside, -3.0)))
        return encode(changed(msg, offset=(1.0,) * many))  # huge
    if key_kind == "task":
        if kind == "future":
            return encode(changed(msg, assignment=far))
        if kind == "past":
            return encode(changed(msg, assignment=-int(rng.integers(0, 2**40))))
        if kind == "outside":
            if rng.random() < 0.5:
                return encode(changed(msg, kind="rescue",
                                       waypoints=np.array([outside], "<f4").tobytes()))
            return encode(changed(msg, altitude=float(rng.uniform(200, 1e6))))
        n = int(rng.choice([ctx.cells + 1, 100_000, MAX_WAYPOINTS + 1]))  # huge scan task
        xy = np.column_stack([rng.uniform(0, w, n), rng.uniform(0, h, n)]).astype("<f4")
        return encode(changed(msg, kind="scan", waypoints=xy.tobytes(),
                               cells=np.arange(n, dtype="<u4").tobytes()))
    if key_kind == "map_update":
        if kind == "future":
            return encode(changed(msg, seq=far))
        if kind == "past":
            return encode(changed(msg, seq=-int(rng.integers(0, 2**40))))
        if kind == "outside":
            if rng.random() < 0.5:  # cells beyond any map of the area
                cells = rng.integers(10**7, 2**32, 8, dtype=np.uint64).astype("<u4")
                return encode(changed(msg, cells=cells.tobytes(), states=bytes(8)))
            return encode(changed(msg, states=bytes([int(rng.integers(3, 256))])))
        n = int(rng.choice([MAX_PAYLOAD // 5 + 1, 800_000]))  # huge: more than a map has
        return encode(changed(msg, cells=np.zeros(n, "<u4").tobytes(), states=bytes(n)))
    if key_kind == "obstacles":
        if kind == "future":
            return encode(changed(msg, sim_time=late))
        if kind == "past":
            return encode(changed(msg, sim_time=float(rng.uniform(0, dt))))
        if kind == "outside":
            if rng.random() < 0.5:
                return encode(changed(msg, origin=(*outside, 3.0)))
            return encode(changed(msg, ends=np.array([outside], "<f4").tobytes()))
        n = min(many, 400_000)  # huge
        ends = np.tile(np.array([[w / 2 + 1.0, h / 2]], "<f4"), (n, 1))
        return encode(changed(msg, ends=ends.tobytes(), hits=bytes(n)))
    if key_kind == "person":
        if kind == "future":
            return encode(changed(msg, sim_time=late))
        if kind == "past":
            return encode(changed(msg, sim_time=-float(rng.uniform(1, 1e6))))
        if kind == "outside":
            return encode(changed(msg, position=(*outside, 0.1)))
        return encode(changed(msg, position=(1.0,) * many))  # huge
    if key_kind == "status":
        if kind == "future":
            return encode(changed(msg, sim_time=late))
        if kind == "past":
            return encode(changed(msg, sim_time=-float(rng.uniform(1, 1e6))))
        if kind == "outside":
            if rng.random() < 0.5:
                return encode(changed(msg, mode="teleporting"))
            return encode(changed(msg, progress=2, skipped=(5,)))
        if rng.random() < 0.5:  # huge
            return encode(changed(msg, skipped=tuple(range(MAX_ITEMS + 1))))
        return encode(changed(msg, detail="x" * (MAX_STR + 1)))
    if key_kind == "world_event":
        if kind == "future":
            return encode(changed(msg, frame=far, sim_time=late))
        if kind == "past":
            return encode(changed(msg, sim_time=-float(rng.uniform(1, 1e6))))
        if kind == "outside":
            if rng.random() < 0.5:
                return encode(changed(msg, kind="earthquake"))
            return encode(changed(msg, detail="x" * 1001))
        return encode(changed(msg, detail="x" * (MAX_STR + 1)))  # huge
    raise ValueError(f"unknown key kind {key_kind!r}")


def hostile_payload(rng: np.random.Generator, kind: str, key_kind: str, drone: str = "d1",
                    ctx: Context = Context(), frame: int = 100) -> bytes:
    """One payload of ``kind`` (any of ``KINDS``) for ``drone``'s ``key_kind`` key."""
    if kind in DOMAIN:
        return domain_payload(rng, kind, key_kind, drone, ctx, frame)
    msg = template(key_kind, drone, ctx, frame)
    pick = int(rng.integers(0, 2**31))
    if kind == "bytes":
        return rng.bytes(int(rng.integers(0, 300)))
    if kind == "truncated":
        return truncated(msg, pick)
    if kind == "wrong_type":
        return wrong_type(msg, pick, int(rng.integers(len(JUNK))))
    if kind == "non_finite":
        return non_finite(msg, pick, int(rng.integers(3)))
    if kind == "schema":
        return bad_schema(msg, rng.choice([0, -1, 99, 2**40]).item())
    if kind == "fields":
        return bad_fields(msg, pick, bool(rng.integers(2)))
    raise ValueError(f"unknown kind {kind!r}")


def hostile_payloads(rng: np.random.Generator, key_kind: str, n: int, drone: str = "d1",
                     ctx: Context = Context(), kinds: tuple[str, ...] = KINDS,
                     now: Callable[[], int] = lambda: 100) -> Iterator[bytes]:
    """``n`` hostile payloads for ``drone``'s ``key_kind`` key, a random mix of ``kinds``
    (``huge`` ones rarer: ``WEIGHTS``), built around the frame ``now()`` a little ahead."""
    p = np.array([WEIGHTS.get(k, 1.0) for k in kinds])
    for kind in rng.choice(list(kinds), size=n, p=p / p.sum()):
        yield hostile_payload(rng, str(kind), key_kind, drone, ctx, now() + 2)


def targets(keys: Keys, drones: list[str], ghosts: list[str]) -> list[tuple[str, str, str]]:
    """(key, key kind, drone) of every key some process subscribes to, for every drone and
    ghost; the mission-wide keys once."""
    out = [(make(keys, ""), kind, drones[0]) for kind, (_, make) in KEY_KINDS.items()
           if kind in MISSION_KINDS]
    for d in drones + ghosts:
        out += [(make(keys, d), kind, d) for kind, (_, make) in KEY_KINDS.items()
                if kind not in MISSION_KINDS]
    return out


def push(bus: Bus, plan: list[tuple[str, str, str]], count: int, rate: float,
         rng: np.random.Generator, ctx: Context, kinds: tuple[str, ...] = KINDS) -> Counter[str]:
    """Send ``count`` payloads in all over the keys of ``plan``, one per key per round,
    ``rate`` rounds per second, around the world's frame as the drones' states show it (its
    own hostile states aside); return how many went to each key."""
    per_key = max(1, math.ceil(count / len(plan)))
    frame = [100]
    own: set[int] = set()  # hashes of the states this sent

    def on_state(_key: str, payload: bytes) -> None:
        if hash(payload) in own:
            return
        try:
            state = decode(DroneState, payload)
        except DecodeError:
            return
        frame[0] = max(frame[0], state.frame)

    bus.subscribe_raw(bus.keys.all_drones("state"), on_state)
    pubs = {key: bus.publisher(key) for key, _, _ in plan}
    streams = {key: hostile_payloads(rng, kind, per_key, drone, ctx, kinds, lambda: frame[0])
               for key, kind, drone in plan}
    sent: Counter[str] = Counter()
    t0 = time.monotonic()
    for k in range(per_key):
        for key, kind, _ in plan:
            payload = next(streams[key])
            if kind == "state":
                own.add(hash(payload))
            pubs[key].put_raw(payload)
            sent[key] += 1
        ahead = t0 + (k + 1) / rate - time.monotonic()
        if ahead > 0:
            time.sleep(ahead)
    return sent


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mission", required=True, help="mission name: keys sar/<name>/")
    parser.add_argument("--drones", default="d1,d2,d3,r1",
                        help="ids of the mission's drones (default d1,d2,d3,r1)")
    parser.add_argument("--ghosts", default="ghost,-1,d999",
                        help="ids of no drone whose keys get hostile messages too")
    parser.add_argument("--count", type=int, default=10_000, help="payloads in all, at least")
    parser.add_argument("--rate", type=float, default=2000.0, help="payloads per second per key")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--kinds", default=",".join(KINDS),
                        help="the kinds of payload to mix (default: all of them)")
    parser.add_argument("--scenario", type=Path, default=None, metavar="FILE",
                        help="the mission's configuration (area, lidar, frame rate)")
    parser.add_argument("--json", type=Path, default=None, help="also write the counts here")
    add_bus_arguments(parser)
    args = parser.parse_args(argv)
    drones = [d for d in args.drones.split(",") if d]
    ghosts = [d for d in args.ghosts.split(",") if d]
    kinds = tuple(k for k in args.kinds.split(",") if k)
    if not drones or args.count < 1 or args.rate <= 0:
        parser.error("need at least one drone, a positive --count and --rate")
    if not kinds or set(kinds) - set(KINDS):
        parser.error(f"--kinds: choose from {','.join(KINDS)}")
    cfg = load_config(args.scenario, {})
    ctx = replace(Context.of(cfg), drones=tuple(drones))
    keys = Keys(args.mission)
    plan = targets(keys, drones, ghosts)
    bus_cfg = bus_config_from_args(args)
    if bus_cfg.mode is BusMode.PEER and not bus_cfg.listen and bus_cfg.config_file is None:
        # peers do not relay: every one must link to this one directly, so it must listen
        bus_cfg = replace(bus_cfg, listen=("tcp/127.0.0.1:0",))
    with Bus(bus_cfg, keys, "hostile") as bus:
        time.sleep(1.0)  # let the routes to the subscribers form
        t0 = time.monotonic()
        sent = push(bus, plan, args.count, args.rate, np.random.default_rng(args.seed), ctx,
                    kinds)
        wall = time.monotonic() - t0
    prefix = keys.prefix + "/"
    for key in sorted(sent):
        print(f"{sent[key]:8d}  {key.removeprefix(prefix)}")
    total = sum(sent.values())
    print(f"{total:8d}  in all, {len(sent)} keys, {wall:.2f} s ({total / wall:.0f} msgs/s)")
    if args.json is not None:
        args.json.write_text(json.dumps({"sent": dict(sent), "total": total,
                                         "wall_s": round(wall, 3)}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
