"""The secure layout end to end (``scripts/run_swarm.sh --secure``): a router over mutual TLS
with the mission's access control list, every process its client with a certificate of its
own. Rogue clients try to join it, and with agent d1's valid certificate try every forgery:
none is delivered to any process, the mission completes, the router logs the refusals. (A
certificate of the mission's authority for no identity of it: ``tests/unit/scripts/
test_secure.py``.)"""

from __future__ import annotations

import datetime as dt
import json
import re
import time
from pathlib import Path

import numpy as np
import pytest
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
from coordinator.recording import read_recording
from scripts.secure.pki import authority, issue, save
from tests.integration.missions import cells_scanned, finish, launch, sent_per_key, wait_for

pytestmark = pytest.mark.slow

LINKED_MS = 30_000  # a client with a valid certificate links, however loaded the machine
TINY = ("--drones", "2", "--set", "forest.width_m=9", "--set", "forest.height_m=9",
        "--set", "forest.trees=15")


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


def test_rogues_reach_nobody_and_the_secured_mission_completes(repo_root, tmp_path, mission
                                                               ) -> None:
    run_dir = tmp_path / "run"
    proc = launch(repo_root, "--secure", "--no-dashboard", "--no-figures", *TINY,
                  "--mission", mission, "--run-dir", str(run_dir))
    keys = Keys(mission)
    refused: dict[str, str] = {}
    try:
        wait_for(lambda: cells_scanned(run_dir / "coordinator.log") >= 1, 180,
                 "the scan to get going")
        pki = run_dir / "pki"
        now = dt.datetime.now(dt.UTC)
        ca_key = serialization.load_pem_private_key((pki / "ca.key").read_bytes(), None)
        ca_cert = x509.load_pem_x509_certificate((pki / "ca.pem").read_bytes())
        other_key, other_ca = authority("elsewhere", now)
        rogues = {  # refused at the handshake: no link at all
            "no certificate": (None, None),
            "another CA": save(tmp_path, "world", *issue("world", "elsewhere", other_key,
                                                         other_ca, now)),
            "expired": save(tmp_path, "d1-expired", *issue(
                "d1", mission, ca_key, ca_cert, now - dt.timedelta(days=30), days=1)),
        }
        for case, creds in rogues.items():
            cert, key = (None, None) if creds == (None, None) else (creds.cert, creds.key)
            try:
                zenoh.open(rogue_config(run_dir, cert, key, pki / "ca.pem")).close()
            except zenoh.ZError as exc:
                refused[case] = str(exc)
        # 3. agent d1's own certificate: linked, and every forgery refused at the router
        session = zenoh.open(rogue_config(run_dir, pki / "d1.pem", pki / "d1.key",
                                          pki / "ca.pem", LINKED_MS))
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
        done = finish(proc, 300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert set(refused) == {"no certificate", "another CA", "expired"}, refused
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads((run_dir / "report.json").read_text())
    assert report["outcome"] == "complete" and report["layout"]["layout"] == "secure"
    assert report["coverage"]["area_fraction"] >= 0.99
    assert not any(report["bus"]["dropped"][p] for p in report["bus"]["dropped"])  # none came
    coord = json.loads((run_dir / "coordinator_results.json").read_text())
    assert coord["degradation"]["invalid_presence"] == 0 and coord["degradation"]["losses"] == []
    # the recorder reads every key of the mission: it got exactly what the processes sent
    assert read_recording(run_dir / "recording.mcap").counts() == sent_per_key(report)
    refusals = (run_dir / "router.log").read_text()
    assert "invalid peer certificate: UnknownIssuer" in refusals  # another CA
    assert "invalid peer certificate: certificate expired" in refusals
    for key_expr, _ in forgeries(keys):
        assert re.search(rf"CertCommonName\(d1\)\S* is unauthorized to Put \(ingress\) on "
                         rf"{re.escape(key_expr)}\b", refusals), key_expr
    assert (run_dir / "pki").stat().st_mode & 0o777 == 0o700
    assert all(p.stat().st_mode & 0o777 == 0o600 for p in (run_dir / "pki").glob("*.key"))
    assert "PRIVATE KEY" not in "".join(p.read_text(errors="replace")
                                        for p in run_dir.glob("*.log"))
