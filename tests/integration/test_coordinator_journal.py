"""A coordinator that crashed is taken up again from its journal: the map, the map updates sent,
the coverage, the assignments and the persons, exactly as they were."""

from __future__ import annotations

import time

import numpy as np

from common.codec import encode
from common.config import load_config
from common.grid import CellStatus
from common.messages import AgentStatus, ObstacleReport, PersonReport
from coordinator.node import CoordinatorNode
from tests.integration.harness import WorldPace


class ManualClock:
    """A coordinator's clock that moves only when the test says so [s]."""

    def __init__(self, t: float = 100.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def wait_until(condition, timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.01)


def test_a_new_coordinator_recovers_what_the_crashed_one_knew(make_bus, mission,
                                                             tmp_path) -> None:
    cfg = load_config(None, {"name": mission, "drones": 1, "rescuers": 0,
                             "forest.width_m": 12.0, "forest.height_m": 12.0,
                             "sim.startup_timeout_s": 0.0})
    journal = tmp_path / "journal"
    first = CoordinatorNode(cfg, make_bus("coordinator"), journal=journal, clock=ManualClock())
    agent = make_bus("agent")
    keys = agent.keys
    first.dispatcher.start(0.0, ["d1"])  # scanning, as after the scout appeared
    first.step(0.0)
    (track,) = first.dispatcher.tracks.values()
    pubs = {k: agent.session.declare_publisher(k) for k in
            (keys.drone_obstacles("d1"), keys.drone_status("d1"), keys.drone_person("d1"))}
    wait_until(lambda: all(p.matching_status.matching for p in pubs.values()))
    ends = np.array([[6.0, 5.0], [6.0, 6.0], [4.0, 6.0]], "<f4").tobytes()
    pubs[keys.drone_obstacles("d1")].put(encode(ObstacleReport("d1", 48, 1.0, (3.0, 4.0, 3.0),
                                                               ends, bytes([1, 1, 0]))))
    pubs[keys.drone_status("d1")].put(encode(AgentStatus(
        "d1", 96, 2.0, "flying", (0.0, 0.0, 3.0), False, "", track.assignment, 3, (), 0)))
    pubs[keys.drone_person("d1")].put(encode(PersonReport("d1", 96, 2.0, (7.5, 7.5, 0.2))))
    pace = WorldPace(agent)  # no agent is present: the world's beats pace the ticks
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and not (first.reports["d1"] and first.dispatcher.persons
                                               and first.state.map.seq):
        pace.beat()
        first.step(0.05)
    assert first.reports["d1"] == 1 and first.state.map.seq >= 1
    assert len(first.dispatcher.persons) == 1
    scanned = first.coverage.count(CellStatus.SCANNED)
    assert scanned == 3
    # the first one "crashes" here: it never closes its journal
    clock = ManualClock()
    second = CoordinatorNode(cfg, make_bus("coordinator-2"), journal=journal, recover=True,
                             clock=clock)
    assert np.array_equal(second.grid.hits, first.grid.hits)
    assert np.array_equal(second.grid.misses, first.grid.misses)
    assert np.array_equal(second.state.map.published, first.state.map.published)
    assert second.state.map.seq == first.state.map.seq
    assert np.array_equal(second.coverage.status, first.coverage.status)
    assert second.coverage.scanned_by == first.coverage.scanned_by
    assert [p.record() for p in second.dispatcher.persons] == \
        [p.record() for p in first.dispatcher.persons]
    again = second.dispatcher.tracks["d1"]
    assert (again.assignment, again.progress, again.tour) == (track.assignment, 3, track.tour)
    assert second.dispatcher.phase is first.dispatcher.phase
    assert second.recovered["snapshot"] == 1 and second.recovered["report"] == 1
    # d1 had no liveliness token here: once the grace is over it counts as lost, its cells
    # go back to the pool
    clock.t += 10.0
    second.step(0.0)
    assert second.dispatcher.tracks["d1"].lost
