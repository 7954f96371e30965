"""The swarm on three hosts: Linux network namespaces on one bridge, no route out of them
(the router and the world on the first, the coordinator and the recorder on the second, the
agents on the third), each started by its own launcher as a person would on real machines,
in the secure layout, its certificates made once for the router's address."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from coordinator.degradation import TOKEN_WITHDRAWN
from coordinator.recording import read_recording
from scripts.netlab.netns import Host, can_make_namespaces, hosts, ip
from scripts.netlab.swarm import PORT, fly
from tests.integration.missions import sent_per_key
from tests.integration.test_secure_mission import TINY
from tests.integration.test_world_lost import logged_at

pytestmark = pytest.mark.slow
CUT_S = 3.0  # wall s the agents' host is cut off
# wall s of a cut the links ride out: TCP sends again what it held up after its back-off
# (at least 0.2 s); a longer cut trips the world's bound on a silent agent (0.5 s), the world
# races on without the agents and backs their links up until the lease drops them (measured:
# a 0.25 s cut on a loaded machine)
SHORT_CUT_S = 0.1
AGENTS = 2  # the host of the agents


def test_three_hosts_fly_the_secured_mission_as_one_and_a_short_cut_loses_nothing(
        repo_root, tmp_path, mission) -> None:
    """One launcher per host; mid-scan the agents' host is off the bridge for
    ``SHORT_CUT_S``: no link is dropped, so no token goes and no message is lost (TCP sends
    again what the cut held up). On a loaded machine TCP's back-off may still trip the
    world's 0.5 s bound on a silent agent: such a drone comes back at once."""
    report, cut, address = fly_cut(repo_root, tmp_path, mission, SHORT_CUT_S)
    assert len(cut) == 2
    run_dir = tmp_path / "run"
    assert report["outcome"] == "complete" and report["layout"]["layout"] == "secure"
    assert report["coverage"]["area_fraction"] >= 0.99
    assert report["collisions"] == 0 and report["separation"]["violations"] == 0
    hosts_of: dict[str, set[str]] = {}
    for p in json.loads((run_dir / "processes.json").read_text()):
        hosts_of.setdefault(Path(p["host_dir"]).name, set()).add(p["id"])
    assert hosts_of == {"host0": {"router", "world"}, "host1": {"coordinator", "recorder"},
                        "host2": {"d1", "d2", "r1"}}
    assert f"tls/{address}:{PORT}" in (tmp_path / "pki" / "d1.json5").read_text()
    losses = report["degradation"]["losses"]
    assert not [x for x in losses if x["reason"] == TOKEN_WITHDRAWN], losses
    assert all(x["rejoined_at_s"] is not None for x in losses), losses
    assert read_recording(run_dir / "recording.mcap").counts() == sent_per_key(report)


def wait_for_line(log: Path, text: str, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not (log.exists() and text in log.read_text(errors="replace")):
        assert time.monotonic() < deadline, f"{log.name} never said {text!r}"
        time.sleep(0.05)


def fly_cut(repo_root: Path, tmp_path: Path, mission: str, seconds: float
            ) -> tuple[dict, list[float], str]:
    """The tiny mission on three hosts, the agents' host cut off for ``seconds`` mid-scan
    (``cut_off``): its report, the epoch times of the cut, the router's address. Skipped
    where namespaces cannot be made."""
    reason = can_make_namespaces()
    if reason is not None:
        pytest.skip(reason)
    cut: list[float] = []
    with hosts(3) as machines:
        report = fly(repo_root, machines, tmp_path, ["--mission", mission, *TINY],
                     during=lambda run_dir: cut_off(machines, run_dir, seconds, cut))
    return report, cut, machines[0].address


def cut_off(machines: list[Host], run_dir: Path, seconds: float, cut: list[float]) -> None:
    """Once the scan is 5 s of sim time in, take the agents' host off the bridge for
    ``seconds`` of wall time; ``cut`` gets the epoch times it went down and up."""
    wait_for_line(run_dir / "coordinator.log", "scanning at 5.0 s sim")
    agents = machines[AGENTS]
    ip("link", "set", agents.veth, "down")
    cut.append(time.time())
    time.sleep(seconds)
    ip("link", "set", agents.veth, "up")
    cut.append(time.time())


def test_the_agents_host_cut_off_for_3_s_rejoins_and_the_mission_completes(
        repo_root, tmp_path, mission) -> None:
    """Mid-scan the agents' host loses its link for ``CUT_S`` of wall time: the world flies
    their drones' failsafe, the coordinator counts them lost; once the link is back they
    rejoin, are given the cells left, and the mission completes."""
    report, cut, _ = fly_cut(repo_root, tmp_path, mission, CUT_S)
    assert len(cut) == 2 and cut[1] - cut[0] >= CUT_S
    run_dir = tmp_path / "run"
    seen = {"coordinator": logged_at(run_dir / "coordinator.log", "is gone (liveliness token"),
            "d1": logged_at(run_dir / "agent-d1.log", "the coordinator is gone")}
    print("the cut seen after " + ", ".join(f"{who} {at - cut[0]:.2f} s" for who, at in
                                            seen.items() if at is not None))
    assert report["outcome"] == "complete", report.get("reason")
    assert report["coverage"]["area_fraction"] >= 0.99
    assert report["collisions"] == 0 and report["separation"]["violations"] == 0
    losses = report["degradation"]["losses"]
    scouts_lost = {x["drone"] for x in losses if x["role"] == "scout"}
    assert scouts_lost == {"d1", "d2"}, losses
    assert all(x["rejoined_at_s"] is not None for x in losses), losses
    failsafe = {x["drone"] for x in report["degradation"]["failsafes"]}
    assert {"d1", "d2"} <= failsafe
    assert report["verdict"].startswith("complete, degraded")
