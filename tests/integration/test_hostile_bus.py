"""Hostile input on every key the world, an agent and the coordinator subscribe to, and on what
the recorder keeps: random bytes, truncated encodings, wrong field types, NaN and infinities,
unknown schemas and fields, frames from the far future and the past, points outside the area or
the sensor, huge arrays, senders that do not match the key, ids that are not ids, drones that do
not exist, floods. Every payload is refused and counted per subscription (``Bus.dropped``), the
node keeps stepping and what it holds (commands, packages, map, coverage, persons, tasks) does
not change.

The payloads are scripts/bench_hostile.py's, drawn by hypothesis: the generic mutations with
its own choices, the faults of each key from a seed it draws. One node serves every example of
a test.
"""

from __future__ import annotations

import threading
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pytest
import zenoh
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from agents.node import AgentNode
from common.bus import Bus
from common.codec import encode
from common.config import load_config
from common.grid import Cell
from common.layout import launch_positions
from common.messages import (
    COORDINATOR,
    MAX_SIM_TIME,
    WORLD,
    AgentMode,
    Beat,
    DroneState,
    MapSnapshot,
    MapUpdate,
    MissionPhase,
    WorldEvent,
)
from coordinator.node import CoordinatorNode
from coordinator.recorder import Recorder
from coordinator.recording import read_recording
from scripts.bench_hostile import (
    DOMAIN,
    JUNK,
    KEY_KINDS,
    KINDS,
    Context,
    bad_fields,
    bad_schema,
    changed,
    domain_payload,
    hostile_payloads,
    non_finite,
    template,
    truncated,
    wrong_type,
)
from world.node import WorldNode
from world.physics import Physics

AREA = {"drones": 1, "forest.width_m": 10.0, "forest.height_m": 10.0}  # scout d1, rescuer r1
CTX = Context.of(load_config(None, AREA))
FLOOD = 2000
# no shrinking: each retry of a failing example waits out a timeout; it prints its payloads
EXAMPLES = settings(max_examples=4, deadline=None, derandomize=True, database=None,
                    phases=(Phase.explicit, Phase.generate),
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow, HealthCheck.data_too_large])


def payloads(key_kind: str, drone: str, kinds: tuple[str, ...] = DOMAIN, frame: int = 100,
             valid: bool = False) -> st.SearchStrategy[bytes]:
    """Hostile payloads for ``drone``'s ``key_kind`` key: hypothesis's generic mutations of a
    valid message and the faults ``kinds`` of the key (and the valid message itself if
    ``valid``: for a drone that does not exist)."""
    msg = template(key_kind, drone, CTX, frame)
    index = st.integers(0, 1000)
    generic = st.one_of(
        st.binary(max_size=300),
        index.map(lambda cut: truncated(msg, cut)),
        st.builds(lambda f, j: wrong_type(msg, f, j), index, st.integers(0, len(JUNK) - 1)),
        st.builds(lambda w, v: non_finite(msg, w, v), index, st.integers(0, 2)),
        (st.integers(-(2**63), 2**63 - 1) | st.none() | st.text(max_size=3)).map(
            lambda v: bad_schema(msg, v)),
        st.builds(lambda f, add: bad_fields(msg, f, add), index, st.booleans()))
    faults = st.builds(lambda kind, seed: domain_payload(np.random.default_rng(seed), kind,
                                                         key_kind, drone, CTX, frame),
                       st.sampled_from(kinds), st.integers(0, 2**32 - 1))
    out = generic | faults
    return out | st.just(encode(msg)) if valid else out


def wait_until(condition: Callable[[], bool], timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.005)
    return True


class Loop:
    """Calls ``step`` on a thread until stopped, keeping what it raised."""

    def __init__(self, step: Callable[[], object]) -> None:
        self.steps = 0
        self.errors: list[BaseException] = []
        self._step = step
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self._step()
            except BaseException as exc:  # the test fails on it
                self.errors.append(exc)
                return
            self.steps += 1

    def still_stepping(self) -> bool:
        n = self.steps
        return not self.errors and wait_until(lambda: self.steps > n + 3, 5.0)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(10)


class Attacker:
    """A session of its own that puts raw payloads on any key, never dropping one."""

    def __init__(self, bus: Bus) -> None:
        self.bus = bus
        self._pubs: dict[str, zenoh.Publisher] = {}

    def put(self, key: str, payload: bytes) -> None:
        pub = self._pubs.get(key)
        if pub is None:
            pub = self.bus.session.declare_publisher(
                key, congestion_control=zenoh.CongestionControl.BLOCK)
            assert wait_until(lambda: pub.matching_status.matching), f"nobody hears {key}"
            self._pubs[key] = pub
        pub.put(payload)


@dataclass
class Rig:
    """A node under attack: its bus, whether it still steps, the attacker, and per family of
    keys (a key kind) the drones, the keys to attack and the counters its refusals go to."""

    bus: Bus
    alive: Callable[[], bool]
    attacker: Attacker
    families: dict[str, tuple[list[str], list[str], list[str]]] = field(default_factory=dict)

    def dropped(self, family: str) -> int:
        return sum(self.bus.dropped[c] for c in self.families[family][2])

    def attack(self, batches: dict[tuple[str, str], list[bytes]]) -> None:
        """Put every batch (by (family, key)) and wait until each family counted them all."""
        before = {f: self.dropped(f) for f in self.families}
        sent = dict.fromkeys(self.families, 0)
        for (family, key), batch in batches.items():
            for payload in batch:
                self.attacker.put(key, payload)
            sent[family] += len(batch)
        wait_until(lambda: all(self.dropped(f) - before[f] >= sent[f] for f in sent), 5.0)
        time.sleep(0.05)  # anything counted late would show now
        assert {f: self.dropped(f) - before[f] for f in sent} == sent
        assert self.alive()

    def key(self, family: str, drone: str = "d1") -> str:
        drones, keys, _ = self.families[family]
        return keys[drones.index(drone)] if drone in drones else keys[0]

    def draw(self, data: st.DataObject, n: int, kinds: tuple[str, ...] = DOMAIN,
             frame: int = 100) -> dict[tuple[str, str], list[bytes]]:
        """``n`` hostile payloads for every key of every family; for a drone that does not
        exist its valid messages too."""
        out = {}
        for name, (drones, keys, _) in self.families.items():
            for d, key in zip(drones, keys):
                ghost = bool(d) and d not in CTX.drones
                out[name, key] = data.draw(st.lists(payloads(name, d or "d1", kinds, frame,
                                                             ghost), min_size=n, max_size=n))
        return out


def families(bus: Bus, spec: dict[str, tuple[list[str], str]]) -> dict:
    """Per key kind of ``spec`` (its drones, "" for a key of the mission, and the node's own
    counter): the drones, their keys and the counters of refusals, the subscription's (the
    codec's and the bus's) and the node's."""
    out = {}
    for key_kind, (drones, counter) in spec.items():
        make = KEY_KINDS[key_kind][1]
        topic = make(bus.keys, "d1").rsplit("/", 1)[-1]
        sub = bus.keys.all_drones(topic) if drones[0] else make(bus.keys, "")
        if key_kind in ("state", "scan", "sighting", "task"):  # an agent's own keys
            sub = make(bus.keys, "d1")
        out[key_kind] = (drones, [make(bus.keys, d) for d in drones], [sub, counter])
    return out


# --- the world: rotor commands, the coordinator's ticks, mission status ----------------------

WORLD_FAMILIES = {"cmd": (["d1", "r1", "ghost", "-1"], "cmd"),
                  "tick": ([""], "tick"),
                  "mission_status": ([""], "mission")}


@pytest.fixture
def world_rig(make_bus, mission):
    cfg = load_config(None, {**AREA, "name": mission})
    bus = make_bus("world")
    with Physics(cfg.drone, cfg.sim.physics_hz, launch_positions(cfg)) as physics:
        world = WorldNode(cfg, bus, physics, cfg.all_drone_ids, coordinator=True)
        loop = Loop(lambda: (world.step(), time.sleep(0.002)))
        rig = Rig(bus, loop.still_stepping, Attacker(make_bus("attacker")),
                  families(bus, WORLD_FAMILIES))
        assert wait_until(lambda: world.frame > 60)  # "past" frames are past, drops stale
        yield world, rig
        loop.stop()
        assert not loop.errors


def world_held(world: WorldNode) -> tuple:
    """What a hostile message must not change: the commands taken, packages, the mission's
    end, where the drones are."""
    links = tuple((tuple(link.rpm), link.cmd_frame) for link in world.links.values())
    where = tuple(tuple(np.round(world.physics.state(i).position, 2))
                  for i in range(len(world.ids)))
    return links, len(world.packages), world.mission_over, where


@EXAMPLES
@given(data=st.data())
def test_the_world_refuses_and_counts_every_hostile_command_tick_and_status(world_rig,
                                                                            data) -> None:
    world, rig = world_rig
    before = world_held(world)
    rig.attack(rig.draw(data, 6))
    assert world_held(world) == before
    assert not world.packages and not world.mission_over


def test_a_flood_of_hostile_commands_leaves_the_world_stepping(world_rig) -> None:
    world, rig = world_rig
    before = world_held(world)
    kinds = tuple(k for k in KINDS if k != "huge")
    flood = list(hostile_payloads(np.random.default_rng(1), "cmd", FLOOD, "d1", CTX, kinds))
    rig.attack({("cmd", rig.key("cmd")): flood})
    assert world_held(world) == before


# --- an agent: its state, scans, sightings, tasks; map updates, mission status ----------------

AGENT_FAMILIES = {"state": (["d1"], "state"), "scan": (["d1"], "scan"),
                  "sighting": (["d1"], "sighting"), "task": (["d1"], "task"),
                  "map_update": ([""], "map"), "mission_status": ([""], "status"),
                  "tick": ([""], "tick")}
FIRST_FRAME = 1000


@dataclass
class FakeWorld:
    """Plays the world for one agent: its drone hovers at 3 m, a state every 5 ms."""

    bus: Bus
    frame: int = FIRST_FRAME

    def __post_init__(self) -> None:
        self._pub = self.bus.publisher(self.bus.keys.drone_state("d1"))
        self.loop = Loop(self._tick)

    def _tick(self) -> None:
        frame = self.frame
        self.frame += 1  # first: ``frame`` is ahead of every state sent, as the world's is
        self._pub.put(DroneState(WORLD, "d1", frame, frame * CTX.frame_dt, (5.0, 5.0, 3.0),
                                 (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                 False))
        time.sleep(0.005)


@pytest.fixture
def agent_rig(make_bus, mission):
    # no coordinator: the agent waits a second for one, then flies on its own
    cfg = load_config(None, {**AREA, "name": mission, "sim.startup_timeout_s": 1.0})
    agent = AgentNode(cfg, make_bus("agent-d1"), "d1", None)
    stop = threading.Event()
    outcome: list[object] = []
    run = threading.Thread(target=lambda: outcome.append(agent.run(stop)), daemon=True)
    run.start()
    world = FakeWorld(make_bus("world"))

    def answering() -> bool:
        """The agent still answers the world's frames."""
        frame = agent.last_frame
        return wait_until(lambda: agent.last_frame > frame + 3, 5.0) and run.is_alive()

    rig = Rig(agent.bus, answering, Attacker(make_bus("attacker")),
              families(agent.bus, AGENT_FAMILIES))
    assert wait_until(lambda: agent.last_frame >= FIRST_FRAME + 5)
    yield agent, world, rig
    stop.set()
    run.join(10)
    world.loop.stop()
    assert outcome == ["stopped"], outcome


def agent_held(agent: AgentNode) -> tuple:
    fl = agent.flight
    keys = agent.bus.keys
    return (agent.map.seq, bool((agent.map.states == Cell.UNKNOWN).all()),
            agent.map.needs_snapshot, fl.task, fl.assignment, fl.mode, agent.phase,
            agent.bus.sent[keys.drone_obstacles("d1")], agent.bus.sent[keys.drone_person("d1")])


def assert_agent_untouched(agent: AgentNode, world: FakeWorld, before: tuple) -> None:
    assert agent_held(agent) == before
    assert agent.flight.mode is AgentMode.IDLE and agent.phase is MissionPhase.WAITING
    assert FIRST_FRAME <= agent.last_frame < world.frame  # never beyond the world's frame
    assert agent.clock <= world.frame * CTX.frame_dt


@EXAMPLES
@given(data=st.data())
def test_an_agent_refuses_and_counts_every_hostile_message(agent_rig, data) -> None:
    agent, world, rig = agent_rig
    before = agent_held(agent)
    # around the frame the world is at: their faults get them refused, not their age
    rig.attack(rig.draw(data, 6, frame=world.frame + 3))
    assert_agent_untouched(agent, world, before)


def test_a_flood_of_hostile_states_and_scans_leaves_the_agent_flying(agent_rig) -> None:
    agent, world, rig = agent_rig
    before = agent_held(agent)
    kinds = tuple(k for k in KINDS if k != "huge")
    rng = np.random.default_rng(2)
    batches = {(k, rig.key(k)): list(hostile_payloads(rng, k, FLOOD // 2, "d1", CTX, kinds,
                                                      now=lambda: world.frame))
               for k in ("state", "scan")}
    rig.attack(batches)
    assert_agent_untouched(agent, world, before)


def test_hostile_snapshot_replies_never_reach_the_agents_map(agent_rig) -> None:
    """An update ahead of the replica makes the agent ask for a snapshot; whoever answers,
    with whatever, the map stays as it was."""
    agent, world, rig = agent_rig
    nx = ny = 100  # the 10 m area at 0.1 m
    hostile = [b"\x00garbage",
               encode(MapSnapshot(COORDINATOR, 5, nx, ny, 0.1, b"not zlib at all")),
               encode(MapSnapshot(COORDINATOR, 5, nx, ny, 0.1, zlib.compress(bytes(10**8)))),
               encode(MapSnapshot(COORDINATOR, 2**40, nx, ny, 0.1, zlib.compress(bytes(nx * ny)))),
               encode(MapSnapshot(COORDINATOR, 5, nx + 1, ny, 0.1, zlib.compress(bytes(nx * ny)))),
               encode(MapSnapshot("attacker", 5, nx, ny, 0.1, zlib.compress(bytes(nx * ny))))]
    answered: list[bytes] = []

    def answer(query: zenoh.Query) -> None:
        payload = hostile[len(answered) % len(hostile)]
        answered.append(payload)
        query.reply(rig.bus.keys.map_snapshot, payload)

    rig.attacker.bus.session.declare_queryable(rig.bus.keys.map_snapshot, answer)
    before_map = rig.bus.dropped[rig.bus.keys.map_snapshot] + rig.bus.dropped["map"]
    update = MapUpdate(COORDINATOR, 3, 1.0, np.array([0], "<u4").tobytes(), b"\x02")
    rig.attacker.put(rig.bus.keys.map_update, encode(update))  # seq 3: 1 and 2 are missing
    assert wait_until(lambda: len(answered) >= 2 * len(hostile), 20.0)
    assert rig.alive()
    dropped = rig.bus.dropped[rig.bus.keys.map_snapshot] + rig.bus.dropped["map"] - before_map
    assert dropped >= len(answered) - 1  # the one in flight may not be counted yet
    assert agent.map.seq == 0 and (agent.map.states == Cell.UNKNOWN).all()
    assert FIRST_FRAME <= agent.last_frame < world.frame


# --- the coordinator: obstacle and person reports, statuses, world events ---------------------

COORD_FAMILIES = {"obstacles": (["d1", "r1"], "obstacles"),
                  "person": (["d1", "r1", "ghost", "-1"], "person"),
                  "status": (["d1", "r1", "ghost"], "status"),
                  "world_event": ([""], "world_event")}
SEED_TIME = 2.0  # sim s of the good reports every test starts from
TICKED_FRAME = 100  # the world's beat says it got this far: the coordinator ticks up to here


@pytest.fixture
def coordinator_rig(make_bus, mission):
    # scout d2 never reports: for a gap below
    cfg = load_config(None, {**AREA, "name": mission, "drones": 2, "sim.startup_timeout_s": 0.0})
    coord = CoordinatorNode(cfg, make_bus("coordinator"))
    coord.dispatcher.start(0.0, ["d1"])  # scanning, as after the scout appeared
    loop = Loop(lambda: coord.step(0.01))
    rig = Rig(coord.bus, loop.still_stepping, Attacker(make_bus("attacker")),
              families(coord.bus, COORD_FAMILIES))
    for d in ("d1", "r1"):  # a report of each: a report from before is from the past
        good = template("obstacles", d, CTX, frame=round(SEED_TIME / CTX.frame_dt))
        rig.attacker.put(coord.bus.keys.drone_obstacles(d), encode(good))
    # no agent is present: the world's beat paces the ticks, which merge what they hear
    rig.attacker.put(coord.bus.keys.beat(WORLD), encode(Beat(WORLD, TICKED_FRAME)))
    assert wait_until(lambda: coord.reports["d1"] == coord.reports["r1"] == 1)
    assert loop.still_stepping()
    time.sleep(0.1)  # the map update and the status those reports brought
    yield coord, rig
    loop.stop()
    assert not loop.errors


def coordinator_held(coord: CoordinatorNode) -> tuple:
    d = coord.dispatcher
    tracks = tuple((t.drone_id, t.assignment, t.kind, t.progress, t.lost, t.cells_scanned)
                   for t in [*d.tracks.values(), *d.rescuers.values()])
    return (coord.grid.hits.tobytes(), coord.grid.misses.tobytes(), coord.coverage.status.tobytes(),
            len(d.persons), d.phase, tracks, coord.sim_time, dict(coord.reports),
            coord.world_stopped)


@EXAMPLES
@given(data=st.data())
def test_the_coordinator_refuses_and_counts_every_hostile_message(coordinator_rig,
                                                                  data) -> None:
    coord, rig = coordinator_rig
    before = coordinator_held(coord)
    rig.attack(rig.draw(data, 5, DOMAIN))
    assert coordinator_held(coord) == before
    assert coord.dispatcher.persons == [] and coord.sim_time == TICKED_FRAME * CTX.frame_dt


def test_a_flood_of_hostile_reports_leaves_the_map_and_the_coverage_alone(
        coordinator_rig) -> None:
    coord, rig = coordinator_rig
    before = coordinator_held(coord)
    kinds = tuple(k for k in KINDS if k != "huge")
    rng = np.random.default_rng(3)
    batches = {(k, rig.key(k)): list(hostile_payloads(rng, k, FLOOD // 2, "d1", CTX, kinds))
               for k in ("obstacles", "status")}
    rig.attack(batches)
    assert coordinator_held(coord) == before


def _at(key_kind: str, drone: str, sim_time: float) -> bytes:
    """A message of ``key_kind`` whose frame and time agree, at ``sim_time`` [s]."""
    return encode(template(key_kind, drone, CTX, frame=round(sim_time / CTX.frame_dt)))


COORDINATOR_FORGERIES = {
    # merge(): the sender must be a drone of the mission
    "an obstacle report from a drone of no mission": (
        "obstacles", "ghost", encode(template("obstacles", "ghost", CTX))),
    # merge(), _on_person(), _on_status(): sim_time must be its frame's, within the mission's
    # limit, and not further ahead of the coordinator's clock than the sim can have run since
    "an obstacle report far ahead of the mission": ("obstacles", "d1",
                                                     _at("obstacles", "d1", 3000.0)),
    "an obstacle report beyond the mission's time limit": ("obstacles", "d1",
                                                           _at("obstacles", "d1", 5e6)),
    "an obstacle report whose time is not its frame's": ("obstacles", "d1", encode(changed(
        template("obstacles", "d1", CTX, frame=round(SEED_TIME / CTX.frame_dt)),
        sim_time=SEED_TIME + 1.0))),
    "a person report far ahead of the mission": ("person", "d1", _at("person", "d1", 3000.0)),
    "a status far ahead of the mission": ("status", "d1", _at("status", "d1", 3000.0)),
    # _on_world_event(): the frame, the time and the drone id of a world event
    "a world event from the far future": ("world_event", "", encode(
        WorldEvent(WORLD, 2**40, 1.0, "agent_silent", "d1", "forged"))),
    "a world event about a drone of no mission": ("world_event", "", encode(
        WorldEvent(WORLD, 100, 100 * CTX.frame_dt, "agent_silent", "ghost", "forged"))),
}


@pytest.mark.parametrize("case", list(COORDINATOR_FORGERIES))
def test_the_coordinator_refuses_forged_senders_times_and_drones(coordinator_rig,
                                                                 case: str) -> None:
    coord, rig = coordinator_rig
    key_kind, drone, payload = COORDINATOR_FORGERIES[case]
    key = KEY_KINDS[key_kind][1](rig.bus.keys, drone)
    before, dropped = coordinator_held(coord), sum(rig.bus.dropped.values())
    rig.attacker.put(key, payload)
    wait_until(lambda: sum(rig.bus.dropped.values()) > dropped, 1.0)
    time.sleep(0.1)
    assert rig.alive()
    assert sum(rig.bus.dropped.values()) == dropped + 1
    assert coordinator_held(coord) == before


# --- the recorder keeps every payload, hostile or not, and never stops ------------------------

def test_the_recorder_keeps_every_hostile_payload_and_goes_on(make_bus, mission,
                                                              tmp_path) -> None:
    cfg = load_config(None, {**AREA, "name": mission})
    recorder = Recorder(cfg, make_bus("recorder"), tmp_path / "recording.mcap")
    loop = Loop(lambda: recorder.step(0.01))
    attacker = Attacker(make_bus("attacker"))
    rng = np.random.default_rng(4)
    sent = 0
    for key_kind, (_, make) in KEY_KINDS.items():
        for payload in hostile_payloads(rng, key_kind, 40, "d1", CTX):
            attacker.put(make(attacker.bus.keys, "d1"), payload)
            sent += 1
    # a state from the world whose clock would not fit a recording's stamps
    far = changed(template("state", "d1", CTX), sim_time=1e300)
    attacker.put(attacker.bus.keys.drone_state("d1"), encode(far))
    sent += 1
    assert wait_until(lambda: sum(recorder.writer.counts.values()) >= sent, 20.0)
    assert loop.still_stepping(), loop.errors
    loop.stop()
    recorder.writer.close()
    assert sum(recorder.writer.counts.values()) == sent
    assert len(read_recording(tmp_path / "recording.mcap").messages) == sent
    assert recorder.sim_time <= MAX_SIM_TIME  # its stamps stay whole nanoseconds in uint64
