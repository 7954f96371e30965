"""The Zenoh configuration files of the secure layout: the router's (mutual TLS on its
listener, the mission's access control list) and one per client identity (mutual TLS to the
router). Written as JSON (a subset of JSON5, which Zenoh reads) next to the certificates."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from scripts.secure.pki import Credentials, Pki

RETRY = {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2}
# a node that stops answering is dropped after the lease (Zenoh's default: 10 s), keep-alives
# every lease / KEEP_ALIVE; set on every node, the router too, so that a cut is seen within
# the lease on both sides of it. 1 s proved too short on a loaded 2-core machine: a 0.1 s cut
# dropped the links in 2 of 3 runs (TCP's back-off in sending again what the cut held up,
# behind a backlog), at 2 s in none of 4 (BENCHMARKS.md, "Across hosts")
LEASE_MS = 2000
KEEP_ALIVE = 4
LINK_TX = {"lease": LEASE_MS, "keep_alive": KEEP_ALIVE}


def router_config(pki: Pki, listen: list[str], acl: dict[str, Any]) -> dict[str, Any]:
    return {"mode": "router", "listen": {"endpoints": listen},
            "scouting": {"multicast": {"enabled": False}},
            "transport": {"link": {"tx": LINK_TX,
                                   "tls": {"listen_certificate": str(pki.router.cert),
                                           "listen_private_key": str(pki.router.key),
                                           "root_ca_certificate": str(pki.ca.cert),
                                           "enable_mtls": True}}},
            "access_control": acl}


def client_config(pki: Pki, me: Credentials, connect: list[str]) -> dict[str, Any]:
    return {"mode": "client",
            "connect": {"endpoints": connect, "timeout_ms": -1, "exit_on_failure": False,
                        "retry": RETRY},
            "scouting": {"multicast": {"enabled": False}},
            "transport": {"link": {"tx": LINK_TX,
                                   "tls": {"root_ca_certificate": str(pki.ca.cert),
                                           "connect_certificate": str(me.cert),
                                           "connect_private_key": str(me.key),
                                           "enable_mtls": True}}}}


def write(path: Path, config: dict[str, Any]) -> Path:
    path.write_text(json.dumps(config, indent=1) + "\n")
    return path
