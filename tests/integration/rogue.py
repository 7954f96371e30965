"""A rogue client of a secured mission, in a process of its own, as a real one would be:
``python -m tests.integration.rogue RUN_DIR MISSION SCRATCH`` tries to link with no
certificate, one of another authority and an expired one, then every forgery with agent d1's
valid certificate; it prints the refused links (case -> why) as JSON."""

from __future__ import annotations

import datetime as dt
import json
import sys
import time
from pathlib import Path

import numpy as np
import zenoh
from cryptography import x509
from cryptography.hazmat.primitives import serialization

from common.codec import encode
from common.keys import Keys
from common.messages import (
    AgentStatus,
    MapUpdate,
    RotorCommand,
    Task,
    Tick,
    WorldEvent,
)
from scripts.secure.pki import authority, issue, save

LINKED_MS = 30_000  # a client with a valid certificate links, however loaded the machine


def forgeries(keys: Keys) -> list[tuple[str, bytes]]:
    """Well-formed messages with the right senders that agent d1 has no business sending."""
    far = 10**6  # frames and sequence numbers ahead of anything real
    return [
        (keys.world_event, encode(WorldEvent("world", far, far / 48, "stopped", "", "forged"))),
        (keys.drone_status("d2"), encode(AgentStatus("d2", far, far / 48, "landed",
                                                     (0.0, 0.0, 0.0), True, "forged", 99, 0,
                                                     (), 0))),
        (keys.mission_tick, encode(Tick("coordinator", far, far / 48, "complete", far,
                                        ("d1", "d2"), (99, 99)))),
        (keys.drone_task("d2"), encode(Task("coordinator", "d2", 99, "land", 3.0,
                                            np.zeros((1, 2), "<f4").tobytes(), b"", far))),
        (keys.map_update, encode(MapUpdate("coordinator", far, far / 48,
                                           np.arange(10, dtype="<u4").tobytes(),
                                           np.full(10, 2, np.uint8).tobytes()))),
        (keys.drone_cmd("d2"), encode(RotorCommand("d2", far, (0.0, 0.0, 0.0, 0.0)))),
    ]


def rogue_config(run_dir: Path, cert: Path | None, key: Path | None, ca: Path,
                 timeout_ms: int = 3000) -> zenoh.Config:
    """A client of the mission's router that gives up after ``timeout_ms``."""
    pki = json.loads((run_dir / "pki" / "d1.json5").read_text())
    tls = pki["transport"]["link"]["tls"]
    tls["root_ca_certificate"] = str(ca)
    for field, path in (("connect_certificate", cert), ("connect_private_key", key)):
        if path is None:
            tls.pop(field)
        else:
            tls[field] = str(path)
    pki["connect"].update(timeout_ms=timeout_ms, exit_on_failure=True)
    return zenoh.Config.from_json5(json.dumps(pki))


def attack(run_dir: Path, mission: str, scratch: Path) -> dict[str, str]:
    """Every attempt; the links refused (case -> why)."""
    keys = Keys(mission)
    pki = run_dir / "pki"
    now = dt.datetime.now(dt.UTC)
    ca_key = serialization.load_pem_private_key((pki / "ca.key").read_bytes(), None)
    ca_cert = x509.load_pem_x509_certificate((pki / "ca.pem").read_bytes())
    other_key, other_ca = authority("elsewhere", now)
    rogues = {  # refused at the handshake: no link at all
        "no certificate": (None, None),
        "another CA": save(scratch, "world", *issue("world", "elsewhere", other_key, other_ca,
                                                    now)),
        "expired": save(scratch, "d1-expired", *issue(
            "d1", mission, ca_key, ca_cert, now - dt.timedelta(days=30), days=1)),
    }
    refused: dict[str, str] = {}
    for case, creds in rogues.items():
        cert, key = (None, None) if creds == (None, None) else (creds.cert, creds.key)
        try:
            zenoh.open(rogue_config(run_dir, cert, key, pki / "ca.pem")).close()
        except zenoh.ZError as exc:
            refused[case] = str(exc)
    # agent d1's own certificate: linked, and every forgery refused at the router
    session = zenoh.open(rogue_config(run_dir, pki / "d1.pem", pki / "d1.key", pki / "ca.pem",
                                      LINKED_MS))
    try:
        for key_expr, payload in forgeries(keys):
            session.put(key_expr, payload)
        liveliness = session.liveliness()
        tokens = [liveliness.declare_token(keys.alive(role, node)) for role, node in
                  (("world", "world"), ("coordinator", "coordinator"), ("agent", "d2"))]
        time.sleep(1.5)
        for token in tokens:
            token.undeclare()
        time.sleep(1.5)
    finally:
        session.close()
    return refused


if __name__ == "__main__":
    print(json.dumps(attack(Path(sys.argv[1]), sys.argv[2], Path(sys.argv[3]))))
