"""Shared fixtures: real Zenoh sessions on loopback, one mission name per test; and how the
suite is split between pytest-xdist's workers (``scripts/test.sh`` runs ``-n 2``)."""

from __future__ import annotations

import shutil
import tempfile
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from common.bus import Bus, BusConfig
from common.keys import Keys


@pytest.fixture
def mission() -> str:
    """A mission name of this test's own, so tests never hear each other."""
    return f"t{uuid.uuid4().hex[:12]}"


@pytest.fixture
def keys(mission: str) -> Keys:
    return Keys(mission)


@pytest.fixture
def hub_endpoint() -> Iterator[str]:
    """A unix-socket endpoint in a fresh short directory (socket paths must be < 108 bytes)."""
    folder = tempfile.mkdtemp(prefix="zt")
    yield f"unixsock-stream/{folder}/hub.sock"
    shutil.rmtree(folder, ignore_errors=True)


BusFactory = Callable[[str], Bus]

MISSIONS = "missions"  # the xdist group of tests flown one at a time, on one worker
MISSION_MODULES = ("test_lockstep.py", "test_paced.py")  # in-process flights, with the missions


def flies_a_mission(item: pytest.Item) -> bool:
    """Whether ``item`` runs real mission processes (the ``slow`` marker) or an in-process
    flight that a loaded machine could push past the world's 0.5 s command bound."""
    return item.get_closest_marker("slow") is not None or item.path.name in MISSION_MODULES


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under pytest-xdist (``--dist loadgroup``): the tests that fly missions form one group,
    run first and one at a time on one worker; every other module is a group of its own (its
    module fixtures built once), spread over the workers meanwhile. (Two missions at once, one
    of them beside two CPU hogs, were seen to judge the coordinator silent: no beat for 0.9 s
    of wall time, BENCHMARKS "Missions on both workers".)"""
    if not hasattr(config, "workerinput"):  # not an xdist worker: the order stays as it is
        return
    for item in items:
        group = MISSIONS if flies_a_mission(item) else item.nodeid.split("::")[0]
        item.add_marker(pytest.mark.xdist_group(group))
    items.sort(key=lambda item: not flies_a_mission(item))  # stable: the missions first


@pytest.fixture
def make_bus(keys: Keys, hub_endpoint: str) -> Iterator[BusFactory]:
    """``make_bus(name)`` opens a peer session: the first listens on the hub endpoint, the
    others connect to it and listen on loopback too, so gossip links every pair directly."""
    opened: list[Bus] = []

    def factory(name: str) -> Bus:
        if not opened:
            cfg = BusConfig(listen=(hub_endpoint,))
        else:
            cfg = BusConfig(listen=("tcp/127.0.0.1:0",), connect=(hub_endpoint,))
        bus = Bus(cfg, keys, name)
        opened.append(bus)
        return bus

    yield factory
    for bus in reversed(opened):
        bus.close()


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return Path(__file__).resolve().parent.parent
