"""Presence is exact, for the coordinator: rogue liveliness tokens under the world's and the
agents' prefixes (see ``tests/integration/test_presence.py``) neither end the mission (a world
counted gone) nor lose a drone; they are counted as invalid in its drop counters and in the
degradation record of ``coordinator_results.json``."""

from __future__ import annotations

import threading
import time

from common.clock import WORLD_GRACE_S
from common.config import load_config
from common.keys import AGENT_ROLE
from common.messages import WORLD, MissionPhase
from coordinator.node import CoordinatorNode
from tests.integration.harness import WorldPace
from tests.integration.test_presence import presence_drops, rogue_tokens, wait_until


def test_the_coordinator_is_not_fooled_by_rogue_tokens(make_bus, mission, tmp_path) -> None:
    cfg = load_config(None, {"name": mission, "drones": 1, "rescuers": 1,
                             "forest.width_m": 12.0, "forest.height_m": 12.0})
    world, agents, rogue = make_bus("world"), make_bus("agents"), make_bus("rogue")
    tokens = [world.declare_token(WORLD, WORLD), agents.declare_token(AGENT_ROLE, "d1"),
              agents.declare_token(AGENT_ROLE, "r1")]
    coord = CoordinatorNode(cfg, make_bus("coordinator"), run_dir=tmp_path)
    stop = threading.Event()
    lost: list[bool] = []
    run = threading.Thread(target=lambda: lost.append(coord.run(stop)), daemon=True)
    run.start()
    pace = WorldPace(world)  # the world beats: it listens for ticks
    try:
        assert wait_until(lambda: pace.beat() or coord.dispatcher.phase is MissionPhase.SCANNING)
        rogue_tokens(rogue)
        # the coordinator watches the world's and the agents' prefixes: three rogue tokens
        assert wait_until(lambda: coord.dispatcher.degradation.invalid_presence == 3)
        time.sleep(WORLD_GRACE_S + 0.5)  # long enough for a world counted gone to abort
        assert run.is_alive() and coord.world_gone_at is None
        d = coord.dispatcher
        assert d.phase is MissionPhase.SCANNING and d.degradation.losses == []
        assert not d.tracks["d1"].lost and not d.rescuers["r1"].lost
        assert coord.present == {"d1", "r1"}
    finally:
        stop.set()
        run.join(10)
    assert lost == [False]
    results = coord.results()
    assert results["degradation"]["invalid_presence"] == 3
    assert sum(presence_drops(coord.bus).values()) == 3
    assert all(results["bus_dropped"][k] == n for k, n in presence_drops(coord.bus).items())
    del tokens
