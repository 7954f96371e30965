"""The Zenoh configuration files of the secure layout: the router's (mutual TLS on its
listener, the mission's access control list) and one per client identity (mutual TLS to the
router). Written as JSON (a subset of JSON5, which Zenoh reads) next to the certificates."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from scripts.secure.pki import Credentials, Pki

RETRY = {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2}
LEASE_MS = 3000  # a peer that stops answering is dropped after this (Zenoh's default: 10 s)


def router_config(pki: Pki, listen: list[str], acl: dict[str, Any]) -> dict[str, Any]:
    return {"mode": "router", "listen": {"endpoints": listen},
            "scouting": {"multicast": {"enabled": False}},
            "transport": {"link": {"tx": {"lease": LEASE_MS},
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
            "transport": {"link": {"tx": {"lease": LEASE_MS},
                                   "tls": {"root_ca_certificate": str(pki.ca.cert),
                                           "connect_certificate": str(me.cert),
                                           "connect_private_key": str(me.key),
                                           "enable_mtls": True}}}}


def write(path: Path, config: dict[str, Any]) -> Path:
    path.write_text(json.dumps(config, indent=1) + "\n")
    return path
