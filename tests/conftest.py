"""Shared fixtures: real Zenoh sessions on loopback, one mission name per test."""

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
