"""Malformed and hostile obstacle reports are refused and counted; the map stays as it was."""

from __future__ import annotations

import threading
import time

import msgpack
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from common.codec import encode
from common.config import load_config
from common.messages import AgentStatus, ObstacleReport, PersonReport
from coordinator.node import CoordinatorNode
from tests.integration.harness import WorldPace


def report(sender="d1", origin=(5.0, 5.0, 1.5), ends=((6.0, 5.0),), hits=(1,),
           sim_time=1.0) -> ObstacleReport:
    return ObstacleReport(sender, round(sim_time * 48), sim_time, origin,
                          np.array(ends, "<f4").tobytes(),
                          bytes(hits))


def wait_until(condition, timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.01)


def test_hostile_reports_are_dropped_and_counted_and_the_map_is_unchanged(make_bus,
                                                                           mission) -> None:
    cfg = load_config(None, {"name": mission, "forest.width_m": 10.0, "forest.height_m": 10.0,
                             "sim.startup_timeout_s": 0.0})
    coord = CoordinatorNode(cfg, make_bus("coordinator"), dispatch=False)
    attacker = make_bus("attacker")
    keys = attacker.keys
    stop = threading.Event()
    pace = WorldPace(attacker)  # no agent is present: the world's beats pace the ticks
    loop = threading.Thread(target=lambda: [(pace.beat(), coord.step(0.01))
                                            for _ in iter(stop.is_set, True)])
    loop.start()
    pub = attacker.session.declare_publisher(keys.drone_obstacles("d1"))
    wait_until(lambda: pub.matching_status.matching)
    good = report()
    pub.put(encode(good))
    wait_until(lambda: coord.reports["d1"] == 1)
    before = (coord.grid.hits.copy(), coord.grid.misses.copy())
    nan = np.array([[np.nan, 1.0]], "<f4").tobytes()
    hostile = [
        b"\x00\xff garbage",
        encode(good)[:-3],  # truncated
        msgpack.packb({"schema": 1, "sender": "d1", "frame": "ten"}),
        encode(report(sender="d2")),  # a sender that does not match the key
        encode(report(origin=(500.0, 5.0, 1.5), ends=((500.5, 5.0),))),  # outside the area
        encode(report(ends=((6.0, 5.0),) * 5000, hits=(1,) * 5000)),  # absurdly many points
        encode(report(ends=((1e6, 1e6),))),  # beyond the lidar's range
        encode(report(ends=((6.0, 5.0), (6.0, 6.0)), hits=(1,))),  # lengths disagree
        encode(report(sim_time=0.5)),  # older than the drone's last report
        encode(report(origin=(5.0, 5.0, float("inf")))),
        msgpack.packb({**msgpack.unpackb(encode(good)), "ends": nan}),
    ]
    for payload in hostile:
        pub.put(payload)
    wait_until(lambda: sum(coord.bus.dropped.values()) >= len(hostile) - 1)
    pub.put(encode(report(sim_time=2.0)))  # and a good one still gets through afterwards
    wait_until(lambda: coord.reports["d1"] == 2)
    stop.set()
    loop.join(5)
    assert sum(coord.bus.dropped.values()) == len(hostile)
    assert coord.reports["d1"] == 2
    after_hostile_only = (coord.grid.hits - before[0], coord.grid.misses - before[1])
    assert after_hostile_only[0].sum() == 1  # only the last good report's hit was added


fields = st.sampled_from(["schema", "sender", "frame", "sim_time", "origin", "ends", "hits", "x"])
values = (st.none() | st.integers(-5, 5) | st.floats() | st.binary(max_size=16)
          | st.text(max_size=4) | st.lists(st.floats(), max_size=4))
payloads = st.binary(max_size=200) | st.builds(
    msgpack.packb, st.dictionaries(fields, values, max_size=8)) | st.builds(
    lambda body, name, junk: msgpack.packb({**body, name: junk}),
    st.just(msgpack.unpackb(encode(report()))), fields, values)


@settings(max_examples=1, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(batch=st.lists(payloads, min_size=300, max_size=300))
def test_random_payloads_never_reach_the_map(make_bus, mission, batch: list[bytes]) -> None:
    cfg = load_config(None, {"name": mission, "forest.width_m": 10.0, "forest.height_m": 10.0,
                             "sim.startup_timeout_s": 0.0})
    coord = CoordinatorNode(cfg, make_bus("coordinator"), dispatch=False)
    pub = make_bus("attacker").session.declare_publisher(coord.bus.keys.drone_obstacles("d1"))
    wait_until(lambda: pub.matching_status.matching)
    for payload in batch:
        pub.put(payload)
    wait_until(lambda: sum(coord.bus.dropped.values()) + coord.reports["d1"] >= len(batch))
    coord.step(0.0)
    valid = coord.reports["d1"]
    assert sum(coord.bus.dropped.values()) + valid == len(batch)
    if not valid:
        assert coord.grid.hits.sum() == 0 and coord.grid.misses.sum() == 0


def test_hostile_person_reports_and_statuses_leave_the_mission_untouched(make_bus,
                                                                         mission) -> None:
    cfg = load_config(None, {"name": mission, "drones": 1, "forest.width_m": 10.0,
                             "forest.height_m": 10.0, "sim.startup_timeout_s": 0.0})
    coord = CoordinatorNode(cfg, make_bus("coordinator"))
    attacker = make_bus("attacker")
    keys = attacker.keys
    coord.dispatcher.start(0.0, ["d1"])  # scanning, as after the scout appeared
    persons = attacker.session.declare_publisher(keys.drone_person("d1"))
    status = attacker.session.declare_publisher(keys.drone_status("d9"))
    wait_until(lambda: persons.matching_status.matching and status.matching_status.matching)
    good = PersonReport("d1", 48, 1.0, (5.0, 5.0, 0.1))
    for payload in (encode(PersonReport("d1", 48, 1.0, (500.0, 5.0, 0.1))),  # outside
                    encode(PersonReport("d2", 48, 1.0, (5.0, 5.0, 0.1))),  # not the key's drone
                    msgpack.packb({**msgpack.unpackb(encode(good)), "position": [1, 2]}),
                    b"\x93garbage"):
        persons.put(payload)
    status.put(encode(AgentStatus("d9", 1, 1.0, "flying", (0.0, 0.0, 3.0), False, "", 1, 0,
                                  (), 0)))  # no such drone
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline and sum(coord.bus.dropped.values()) < 5:
        coord.step(0.01)
    assert sum(coord.bus.dropped.values()) == 5
    assert coord.dispatcher.persons == [] and coord.coverage.count(1) == 0
    persons.put(encode(good))  # and a good one still counts
    pace = WorldPace(attacker)  # no agent is present: the world's beats pace the ticks
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline and not coord.dispatcher.persons:
        pace.beat()
        coord.step(0.01)
    assert len(coord.dispatcher.persons) == 1
