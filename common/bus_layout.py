"""How the processes of one machine join one Zenoh network on loopback (README, "Bus layout"):
the layout, a free port for its hub, and each process's Zenoh flags."""

from __future__ import annotations

import socket
from enum import StrEnum

LOOPBACK = "127.0.0.1"


class Layout(StrEnum):
    """How the processes join one Zenoh network on loopback."""

    PEER = "peer"  # every process a peer that also listens; gossip links them all directly
    ROUTER = "router"  # a router process, every other process its client
    SECURE = "secure"  # the router layout over mutual TLS, with access control (scripts/secure)


def free_port() -> int:
    """A TCP port on loopback that no process listens on right now."""
    with socket.socket() as s:
        s.bind((LOOPBACK, 0))
        return int(s.getsockname()[1])


def bus_args(layout: Layout, port: int, hub: bool) -> list[str]:
    """Zenoh flags of one process: the hub listens on ``port``, the others join it (in the
    router layout every process is a client of the router on ``port``)."""
    endpoint = f"tcp/{LOOPBACK}:{port}"
    if layout is Layout.SECURE:
        raise ValueError("the secure layout's flags name each process's identity: "
                         "scripts.mission.plan_children gives them")
    if layout is Layout.ROUTER:
        return ["--mode", "client", "--connect", endpoint]
    if hub:
        return ["--listen", endpoint]
    return ["--listen", f"tcp/{LOOPBACK}:0", "--connect", endpoint]
