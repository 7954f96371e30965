"""Hosts for the tests and benchmarks: Linux network namespaces joined by veth pairs to one
bridge, with no route out of them; created and removed by whoever makes them (root only)."""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import uuid
from collections.abc import Iterator
from dataclasses import dataclass


def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


def can_make_namespaces() -> str | None:
    """Why namespaces cannot be made here (None: they can)."""
    if shutil.which("ip") is None:
        return "no `ip` command"
    if os.geteuid() != 0:
        return "network namespaces need root"
    name = f"sarchk{uuid.uuid4().hex[:6]}"
    try:
        ip("netns", "add", name)
    except subprocess.CalledProcessError as exc:
        return f"`ip netns add` failed: {exc.stderr.strip()}"
    ip("netns", "del", name)
    return None


@dataclass(frozen=True)
class Host:
    name: str  # the namespace
    address: str  # its IPv4 address on the bridge
    veth: str  # its end of the link, in the root namespace (down: the host is cut off)

    def command(self, argv: list[str]) -> list[str]:
        return ["ip", "netns", "exec", self.name, *argv]


@contextlib.contextmanager
def hosts(count: int) -> Iterator[list[Host]]:
    """``count`` hosts 10.213.<n>.1, .2, ... on a bridge of their own."""
    tag = uuid.uuid4().hex[:5]
    subnet = int(tag, 16) % 200 + 20
    bridge = f"br{tag}"
    made: list[Host] = []
    try:
        ip("link", "add", bridge, "type", "bridge")
        ip("link", "set", bridge, "up")
        for i in range(count):
            ns, outer, inner = f"sar{tag}{i}", f"v{tag}{i}", f"e{tag}{i}"
            host = Host(ns, f"10.213.{subnet}.{i + 1}", outer)
            ip("netns", "add", ns)
            made.append(host)
            ip("link", "add", outer, "type", "veth", "peer", "name", inner)
            ip("link", "set", inner, "netns", ns)
            ip("link", "set", outer, "master", bridge)
            ip("link", "set", outer, "up")
            ip("-n", ns, "addr", "add", f"{host.address}/24", "dev", inner)
            ip("-n", ns, "link", "set", inner, "up")
            ip("-n", ns, "link", "set", "lo", "up")
        yield made
    finally:
        for host in made:
            with contextlib.suppress(subprocess.CalledProcessError):
                ip("link", "del", host.veth)
            with contextlib.suppress(subprocess.CalledProcessError):
                ip("netns", "del", host.name)
        with contextlib.suppress(subprocess.CalledProcessError):
            ip("link", "del", bridge)
