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

MISSION_MODULES = ("test_lockstep.py", "test_paced.py")  # in-process flights, first like missions
SHARED_MISSIONS = ("small_run", "scout_killed_run")  # session fixtures: one mission, many tests


def flies_a_mission(item: pytest.Item) -> bool:
    """Whether ``item`` runs real mission processes (the ``slow`` marker) or an in-process
    flight."""
    return item.get_closest_marker("slow") is not None or item.path.name in MISSION_MODULES


def group_of(item: pytest.Item) -> str:
    """The xdist group of ``item``: the tests that read one shared mission together (it is
    flown once per worker), every other mission alone, every other module as one."""
    if not flies_a_mission(item):
        return item.nodeid.split("::")[0]
    shared = [name for name in SHARED_MISSIONS if name in getattr(item, "fixturenames", ())]
    return shared[0] if shared else item.nodeid


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under pytest-xdist (``--dist loadgroup``): the missions run first, spread over both
    workers (a loaded machine slows a mission and changes nothing: ``test_determinism``), each
    with the tests of the mission it shares; the other modules fill in meanwhile."""
    if not hasattr(config, "workerinput"):  # not an xdist worker: the order stays as it is
        return
    for item in items:
        item.add_marker(pytest.mark.xdist_group(group_of(item)))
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
