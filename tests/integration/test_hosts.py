"""The swarm on three hosts: Linux network namespaces on one bridge, no route out of them
(router, world and recorder on the first, the coordinator on the second, the agents on the
third), in the secure layout, its certificates made once for the router's address."""

from __future__ import annotations

import json
import time

import pytest

from common.bus_layout import Layout
from common.supervisor import Child, Supervisor
from coordinator.recording import read_recording
from scripts.analysis.report import write_report
from scripts.launch import configure, mission_argv, parse_args, stop_recorder
from scripts.mission import plan_children
from scripts.secure.setup import secure_files
from tests.integration.missions import sent_per_key
from tests.integration.netns import Host, can_make_namespaces, hosts
from tests.integration.test_secure_mission import TINY

pytestmark = pytest.mark.slow
PORT = 7447
WHERE = {"router": 0, "recorder": 0, "world": 0, "coordinator": 1, "agent": 2}


def fly(machines: list[Host], tmp_path, mission: str) -> dict:
    """The tiny mission across ``machines``; its report."""
    args = parse_args([*TINY, "--mission", mission, "--run-dir", str(tmp_path / "run"),
                       "--secure", "--no-dashboard"])
    configured = configure(args)
    assert not isinstance(configured, int)
    cfg, run_dir = configured
    router = machines[WHERE["router"]]
    files = secure_files(run_dir / "pki", cfg, router.address, PORT)
    sup = Supervisor(run_dir)
    children = [Child(c.role, c.id, machines[WHERE[c.role]].command(c.argv))
                for c in plan_children(cfg, mission_argv(args), None, Layout.SECURE, PORT,
                                       run_dir=run_dir, zenoh_files=files)]
    t0 = time.monotonic()
    try:
        for child in children:
            sup.start(child)
        deadline = time.monotonic() + 300
        while any(c.poll() is None for c in children if c.role in ("world", "coordinator",
                                                                    "agent")):
            assert time.monotonic() < deadline, "the mission did not end in 300 s"
            time.sleep(0.2)
        for c in children:
            if c.role == "recorder":
                stop_recorder(sup, c)
        codes = {c.name: c.poll() for c in children if c.role != "router"}
    finally:
        sup.stop_all()
    assert all(code == 0 for code in codes.values()), codes
    report = write_report(run_dir, time.monotonic() - t0, who="test")
    assert report is not None
    return report


def test_three_hosts_fly_the_secured_mission_as_one(tmp_path, mission) -> None:
    reason = can_make_namespaces()
    if reason is not None:
        pytest.skip(reason)
    with hosts(3) as machines:
        report = fly(machines, tmp_path, mission)
    run_dir = tmp_path / "run"
    assert report["outcome"] == "complete" and report["layout"]["layout"] == "secure"
    assert report["coverage"]["area_fraction"] >= 0.99
    assert report["collisions"] == 0 and report["separation"]["violations"] == 0
    processes = json.loads((run_dir / "processes.json").read_text())
    where = {p["id"]: p["argv"][3] for p in processes}  # ip netns exec <namespace> ...
    assert where["world"] == where["router"] != where["coordinator"] != where["d1"]
    assert f"tls/{machines[0].address}:{PORT}" in (run_dir / "pki" / "d1.json5").read_text()
    assert read_recording(run_dir / "recording.mcap").counts() == sent_per_key(report)

