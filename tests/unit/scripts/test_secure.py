"""The secure layout's parts: certificates (names, addresses, validity, key modes), the access
control list made from the mission (least privilege, checked as data), and both against a
real Zenoh router over mutual TLS in this process."""

from __future__ import annotations

import datetime as dt
import json
import time

import pytest
import zenoh
from cryptography import x509
from cryptography.hazmat.primitives import serialization
from cryptography.x509.oid import NameOID

from common.bus_layout import free_port
from common.keys import Keys
from scripts.secure.acl import DASHBOARD, FOXGLOVE, READ_ONLY, RECORDER, WORLD, grants
from scripts.secure.acl import access_control as acl_of
from scripts.secure.pki import issue, mission_pki, save
from scripts.secure.zenoh_files import client_config, router_config

NOW = dt.datetime(2026, 12, 17, 12, 0, tzinfo=dt.UTC)
KEYS = Keys("sec")
DRONES = ("d1", "d2", "r1")


def test_certificates_name_their_identity_and_keys_are_private(tmp_path) -> None:
    pki = mission_pki(tmp_path / "pki", "sec", ["world", "d1"], ["127.0.0.1", "router.lan"],
                      NOW)
    assert (tmp_path / "pki").stat().st_mode & 0o777 == 0o700
    for creds in (pki.ca, pki.router, *pki.clients.values()):
        assert creds.key.stat().st_mode & 0o777 == 0o600
    d1 = x509.load_pem_x509_certificate(pki.clients["d1"].cert.read_bytes())
    assert d1.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == "d1"
    assert d1.not_valid_before_utc < NOW < d1.not_valid_after_utc
    ca = x509.load_pem_x509_certificate(pki.ca.cert.read_bytes())
    d1.verify_directly_issued_by(ca)
    router = x509.load_pem_x509_certificate(pki.router.cert.read_bytes())
    names = router.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert [str(ip) for ip in names.get_values_for_type(x509.IPAddress)] == ["127.0.0.1"]
    assert names.get_values_for_type(x509.DNSName) == ["router.lan"]


def test_each_identity_publishes_only_its_own_keys() -> None:
    g = grants(KEYS, DRONES)
    assert set(g) == {WORLD, "coordinator", RECORDER, DASHBOARD, FOXGLOVE, *DRONES}
    for d in DRONES:
        assert all(f"/drone/{d}/" in k or k == KEYS.beat(d) for k in g[d].puts)
        others = [k for k in (*g[d].puts, *g[d].reads) if "/drone/" in k
                  and f"/drone/{d}/" not in k]
        assert not others, others  # nothing of another drone, neither sent nor read
        assert g[d].token == KEYS.alive("agent", d)
    for name in READ_ONLY:
        assert g[name].puts == () and not g[name].serves
    assert g[WORLD].puts and all(k not in g[WORLD].puts for k in (KEYS.mission_tick,
                                                                   KEYS.mission_status))
    assert KEYS.world_event not in {k for n, x in g.items() if n != WORLD for k in x.puts}
    acl = acl_of(KEYS, g)
    assert acl["default_permission"] == "deny"
    assert {s["id"]: s["cert_common_names"] for s in acl["subjects"]}["d1"] == ["d1"]
    ids = {r["id"] for r in acl["rules"]}
    assert all(set(p["rules"]) <= ids for p in acl["policies"])


@pytest.fixture
def secured(tmp_path):
    """A router with the mission's list on a free TLS port, and a client factory."""
    g = grants(KEYS, DRONES)
    pki = mission_pki(tmp_path / "pki", "sec", list(g), ["127.0.0.1"],
                      dt.datetime.now(dt.UTC))
    endpoint = f"tls/127.0.0.1:{free_port()}"
    router = zenoh.open(zenoh.Config.from_json5(json.dumps(
        router_config(pki, [endpoint], acl_of(KEYS, g)))))
    sessions = [router]

    def client(name: str) -> zenoh.Session:
        creds = pki.clients.get(name)
        if creds is None:  # a name of no identity, with a certificate of the mission's CA
            ca_key = serialization.load_pem_private_key(pki.ca.key.read_bytes(), None)
            ca_cert = x509.load_pem_x509_certificate(pki.ca.cert.read_bytes())
            now = dt.datetime.now(dt.UTC)
            creds = save(tmp_path, name, *issue(name, "sec", ca_key, ca_cert, now))
        conf = client_config(pki, creds, [endpoint])
        conf["connect"].update(timeout_ms=5000, exit_on_failure=True)
        s = zenoh.open(zenoh.Config.from_json5(json.dumps(conf)))
        sessions.append(s)
        return s

    yield client
    for s in reversed(sessions):
        s.close()


def heard(session: zenoh.Session, key_expr: str) -> list[str]:
    got: list[str] = []
    session.declare_subscriber(key_expr, lambda s: got.append(str(s.key_expr)))
    return got


def test_the_router_delivers_what_the_list_allows_and_nothing_else(secured) -> None:
    world, d1, d2 = secured("world"), secured("d1"), secured("d2")
    commands = heard(world, KEYS.all_drones("cmd"))
    d1_states, d2_states = heard(d1, KEYS.all_drones("state")), heard(d2, KEYS.drone_state("d2"))
    d1_own = heard(d1, KEYS.drone_state("d1"))
    time.sleep(1.0)  # the declarations reach the router and the publishers
    d1.put(KEYS.drone_cmd("d1"), b"mine")
    d1.put(KEYS.drone_cmd("d2"), b"forged")
    world.put(KEYS.drone_state("d1"), b"s1")
    world.put(KEYS.drone_state("d2"), b"s2")
    time.sleep(1.0)
    assert commands == [KEYS.drone_cmd("d1")]
    assert d1_own == [KEYS.drone_state("d1")] and d2_states == [KEYS.drone_state("d2")]
    assert d1_states == [KEYS.drone_state("d1")]  # a wildcard hears only its own keys


def test_a_certificate_of_the_mission_s_ca_naming_no_identity_links_and_gets_nothing(
        secured) -> None:
    world, mallory = secured("world"), secured("mallory")
    commands, events = heard(world, KEYS.all_drones("cmd")), heard(world, KEYS.world_event)
    overheard = heard(mallory, KEYS.everything)
    time.sleep(1.0)
    mallory.put(KEYS.drone_cmd("d1"), b"forged")
    world.put(KEYS.world_event, b"real")
    time.sleep(1.0)
    # it can neither send nor hear (its own put it hears in its own session only)
    assert commands == [] and overheard == [KEYS.drone_cmd("d1")]
    assert events == [KEYS.world_event]  # while the world is heard as ever


def test_the_secure_cli_makes_the_files_and_says_what_each_host_runs(tmp_path, capsys) -> None:
    from scripts.secure.__main__ import main
    assert main(["--router", "10.1.2.3:7447", "--out", str(tmp_path / "pki"), "--mission",
                 "m1", "--drones", "2", "--set", "coverage.allocator=bfs"]) == 0
    out = capsys.readouterr().out.splitlines()
    names = {"router", "recorder", "world", "coordinator", "d1", "d2", "r1", "dashboard"}
    for name in names:
        conf = json.loads((tmp_path / "pki" / f"{name}.json5").read_text())
        assert any(str(tmp_path / "pki" / f"{name}.json5") in line for line in out), name
        assert "tls/10.1.2.3:7447" in json.dumps(conf)
    assert all("--set coverage.allocator=\"bfs\"" in line for line in out if "--mission" in line)


def test_the_secure_cli_names_a_bad_router_address(tmp_path, capsys) -> None:
    from scripts.secure.__main__ import main
    with pytest.raises(SystemExit) as stop:
        main(["--router", "nowhere", "--out", str(tmp_path / "x")])
    assert stop.value.code == 2 and "--router" in capsys.readouterr().err
