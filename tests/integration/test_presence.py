"""Presence is exact: only the liveliness token of the exact identity counts (the world's
``alive/world/world``, the coordinator's, each agent's own id among the mission's drones). A
rogue session that declares and withdraws tokens under every role's prefix fools no process:
each ignores them, logs them and counts them as invalid (``Bus.dropped``, summed in
``Bus.invalid_presence``; the coordinator's degradation record keeps the count).

Real in-process Zenoh sessions, under a mission name of the test's own."""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable

import pytest
import zenoh

from agents.node import AgentNode
from common.bus import Bus, Presence
from common.clock import WORLD_GRACE_S
from common.config import load_config
from common.keys import AGENT_ROLE
from common.layout import launch_positions
from common.messages import COORDINATOR, WORLD, DroneState
from coordinator.dashboard.__main__ import listen
from world.node import WorldNode
from world.physics import Physics

ROGUE = [(WORLD, "rogue"), (COORDINATOR, "rogue"), (AGENT_ROLE, "d9"), (AGENT_ROLE, "rogue")]


def wait_until(condition: Callable[[], bool], timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def rogue_tokens(bus: Bus, hold_s: float = 0.3) -> None:
    """Declare a token under each role's prefix with an identity of no process, hold them,
    withdraw them."""
    liveliness = bus.session.liveliness()
    tokens = [liveliness.declare_token(bus.keys.alive(role, node)) for role, node in ROGUE]
    time.sleep(hold_s)
    for token in tokens:
        token.undeclare()


def presence_drops(bus: Bus) -> dict[str, int]:
    return {k: n for k, n in bus.dropped.items() if "/alive/" in k}


def test_watch_presence_hands_on_only_the_exact_identities(make_bus) -> None:
    watcher, rogue, world = make_bus("watcher"), make_bus("rogue"), make_bus("world")
    seen: queue.SimpleQueue[tuple[str, str, bool]] = queue.SimpleQueue()
    for role, ids in ((WORLD, (WORLD,)), (COORDINATOR, (COORDINATOR,)),
                      (AGENT_ROLE, ("d1", "r1"))):
        watcher.watch_presence(role, ids, lambda node, up, role=role: seen.put((role, node, up)))
    real = world.declare_token(WORLD, WORLD)
    assert seen.get(timeout=5) == (WORLD, WORLD, True)
    rogue_tokens(rogue)
    wildcard = rogue.session.liveliness().declare_token(watcher.keys.all_alive(AGENT_ROLE))
    assert wait_until(lambda: watcher.invalid_presence == 5)
    wildcard.undeclare()
    real.undeclare()
    assert seen.get(timeout=5) == (WORLD, WORLD, False)
    time.sleep(0.2)  # a withdrawal counted or handed on late would show now
    assert seen.empty()
    assert watcher.invalid_presence == 5  # each counted once: declared, not again withdrawn
    assert presence_drops(watcher) == {watcher.keys.all_alive(WORLD): 1,
                                       watcher.keys.all_alive(COORDINATOR): 1,
                                       watcher.keys.all_alive(AGENT_ROLE): 3}


def test_a_token_withdrawn_before_its_appearance_was_seen_counts_once(make_bus) -> None:
    rogue = make_bus("rogue")
    token = rogue.session.liveliness().declare_token(rogue.keys.alive(WORLD, "rogue"))
    watcher = make_bus("watcher")  # it hears the token from the history
    watcher.watch_presence(WORLD, (WORLD,), lambda node, up: None)
    assert wait_until(lambda: watcher.invalid_presence == 1)
    token.undeclare()
    time.sleep(0.3)
    assert watcher.invalid_presence == 1


def test_an_agent_is_not_fooled_by_rogue_tokens(make_bus, mission) -> None:
    cfg = load_config(None, {"name": mission, "drones": 1, "forest.width_m": 10.0,
                             "forest.height_m": 10.0})
    world, coordinator, rogue = make_bus("world"), make_bus("coordinator"), make_bus("rogue")
    tokens = [world.declare_token(WORLD, WORLD), coordinator.declare_token(COORDINATOR,
                                                                           COORDINATOR)]
    agent = AgentNode(cfg, make_bus("agent-d1"), "d1", None)
    states = world.publisher(world.keys.drone_state("d1"))
    stop = threading.Event()
    outcome: list[object] = []
    run = threading.Thread(target=lambda: outcome.append(agent.run(stop)), daemon=True)
    run.start()
    frame = [1000]

    def tick() -> None:
        frame[0] += 1
        states.put(DroneState(WORLD, "d1", frame[0], frame[0] * cfg.sim.steps_per_frame
                              / cfg.sim.physics_hz, (5.0, 5.0, 3.0), (0.0, 0.0, 0.0, 1.0),
                              (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), False))

    try:
        assert wait_until(lambda: (tick(), agent.coordinator_present)[1] is True)
        rogue_tokens(rogue)
        # the agent watches the world's and the coordinator's prefixes: two rogue tokens
        assert wait_until(lambda: (tick(), agent.bus.invalid_presence == 2)[1])
        deadline = time.monotonic() + WORLD_GRACE_S + 0.5
        while time.monotonic() < deadline:  # the world goes on; a world counted gone ends it
            tick()
            time.sleep(0.01)
        assert run.is_alive() and agent.world_gone_at is None
        assert agent.coordinator_present is True and agent.last_frame >= frame[0] - 5
    finally:
        stop.set()
        run.join(10)
    assert outcome == ["stopped"], outcome
    assert agent.bus.invalid_presence == 2
    del tokens


def test_the_world_is_not_fooled_by_rogue_tokens(make_bus, mission) -> None:
    cfg = load_config(None, {"name": mission, "drones": 1, "forest.width_m": 10.0,
                             "forest.height_m": 10.0})
    rogue = make_bus("rogue")
    bus = make_bus("world")
    with Physics(cfg.drone, cfg.sim.physics_hz, launch_positions(cfg)) as physics:
        world = WorldNode(cfg, bus, physics, cfg.all_drone_ids)
        rogue_tokens(rogue)
        # the world watches the agents' prefix: two rogue tokens
        assert wait_until(lambda: (world.step(), bus.invalid_presence == 2)[1])
        before = world.frame
        for _ in range(20):
            world.step()
        assert world.frame > before
    assert bus.invalid_presence == 2
    assert presence_drops(bus) == {bus.keys.all_alive(AGENT_ROLE): 2}


def test_the_dashboard_shows_only_the_missions_processes(make_bus, mission) -> None:
    cfg = load_config(None, {"name": mission, "drones": 1})
    dash, world, rogue = make_bus("dashboard"), make_bus("world"), make_bus("rogue")
    inbox: queue.SimpleQueue[tuple] = queue.SimpleQueue()
    listen(dash, inbox, lambda: 0.0, cfg.all_drone_ids)
    token = world.declare_token(WORLD, WORLD)
    rogue_tokens(rogue)
    assert wait_until(lambda: dash.invalid_presence == 4)
    token.undeclare()
    items = []
    assert wait_until(lambda: (items.extend(_drain(inbox)), len(items) >= 2)[1])
    time.sleep(0.1)
    items.extend(_drain(inbox))
    assert [(i[2], i[3], i[4]) for i in items if i[0] == "alive"] == [
        (WORLD, WORLD, True), (WORLD, WORLD, False)]


def _drain(inbox: queue.SimpleQueue[tuple]) -> list[tuple]:
    out = []
    while True:
        try:
            out.append(inbox.get_nowait())
        except queue.Empty:
            return out


@pytest.mark.parametrize("role, node", ROGUE)
def test_a_rogue_token_key_is_a_key_of_the_mission(keys, role, node) -> None:
    """The rogue keys above sit under the watched prefixes (else the tests prove nothing)."""
    expr = zenoh.KeyExpr(keys.all_alive(role))
    assert expr.includes(zenoh.KeyExpr(keys.alive(role, node)))


def test_a_withdrawal_heard_while_the_token_is_there_is_undone_by_looking_again(make_bus) -> None:
    """A link that drops and comes back may deliver the old link's withdrawal after the token
    was declared anew (three hosts, the agents' cut off for 3 s: the coordinator heard their
    tokens go and none come back). The watcher hands on the withdrawal, looks again, finds
    the token and hands on its presence; a look asked before a later sample changes nothing,
    nor does one that finds no token; samples that change nothing are not handed on."""
    watcher, agent = make_bus("watcher"), make_bus("agent")
    seen: queue.SimpleQueue[tuple[str, bool]] = queue.SimpleQueue()
    presence = Presence(lambda node, up: seen.put((node, up)))
    key = watcher.keys.alive(AGENT_ROLE, "d1")
    token = agent.declare_token(AGENT_ROLE, "d1")
    assert wait_until(lambda: bool(list(watcher.session.liveliness().get(key, timeout=1.0))))

    def taken(n: int) -> list[tuple[str, bool]]:
        return [seen.get(timeout=5.0) for _ in range(n)]

    presence.heard("d1", True)
    presence.heard("d1", True)  # no change: not handed on
    late = presence.heard("d1", False)  # the old link's withdrawal, heard late
    watcher.recheck(presence, "d1", key, late)
    assert taken(3) == [("d1", True), ("d1", False), ("d1", True)]
    stale = presence.heard("d1", False)
    presence.heard("d1", True)  # heard after the look was asked for: the look is void
    watcher.recheck(presence, "d1", key, stale)
    assert taken(2) == [("d1", False), ("d1", True)]
    token.undeclare()
    assert wait_until(lambda: not list(watcher.session.liveliness().get(key, timeout=1.0)))
    gone = presence.heard("d1", False)
    watcher.recheck(presence, "d1", key, gone)  # no token to find
    assert taken(1) == [("d1", False)]
    time.sleep(1.5)  # both looks have had their replies, or timed out
    assert seen.empty()
