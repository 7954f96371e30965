"""End to end: a rogue session on the mission's bus declares and withdraws liveliness tokens
under every role's prefix mid-mission (``alive/world/rogue``, ``alive/coordinator/rogue``,
``alive/agent/d9``, ``alive/agent/rogue``); no process is fooled, the mission completes and
each process counts the tokens it ignored among its invalid messages."""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import pytest

from common.bus import Bus, BusConfig
from common.keys import Keys
from tests.integration.conftest import SMALL
from tests.integration.test_presence import ROGUE

pytestmark = pytest.mark.slow


def wait_for(condition, proc: subprocess.Popen, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline or proc.poll() is not None:
            raise AssertionError(f"gave up waiting for {what}")
        time.sleep(0.05)


def cells_scanned(coordinator_log: Path) -> int:
    """The cells scanned in the coordinator's last progress line (0 before the first)."""
    text = coordinator_log.read_text() if coordinator_log.exists() else ""
    lines = [x for x in text.splitlines() if "cells scanned" in x]
    return int(lines[-1].split(" s sim, ")[1].split("/")[0]) if lines else 0


def hub_endpoint(run_dir: Path) -> str:
    """The endpoint the mission's hub (the recorder, in the peer layout) listens on."""
    rows = json.loads((run_dir / "processes.json").read_text())
    argv = next(r["argv"] for r in rows if r["role"] == "recorder")
    return argv[argv.index("--listen") + 1]


def test_rogue_tokens_under_every_prefix_fool_nobody_and_the_mission_completes(
        repo_root, tmp_path, mission) -> None:
    proc = subprocess.Popen([str(repo_root / "scripts" / "run_swarm.sh"), "--no-dashboard",
                             "--no-figures", *SMALL, "--mission", mission, "--run-dir",
                             str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=repo_root)
    try:
        coordinator_log = tmp_path / "coordinator.log"
        wait_for(lambda: cells_scanned(coordinator_log) >= 4, proc, 180,
                 "the scan to get going")
        cfg = BusConfig(listen=("tcp/127.0.0.1:0",), connect=(hub_endpoint(tmp_path),))
        with Bus(cfg, Keys(mission), "rogue") as rogue:
            liveliness = rogue.session.liveliness()
            tokens = [liveliness.declare_token(rogue.keys.alive(role, node))
                      for role, node in ROGUE]
            time.sleep(1.5)
            for token in tokens:
                token.undeclare()
            time.sleep(1.5)  # longer than a world counted gone may stay gone (1 s)
        out, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err[-3000:]
    assert "mission complete" in out
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["outcome"] == "complete"
    coord = json.loads((tmp_path / "coordinator_results.json").read_text())
    # the coordinator watches the world's and the agents' prefixes
    assert coord["degradation"]["invalid_presence"] == 3
    assert coord["degradation"]["losses"] == []
    keys = Keys(mission)
    dropped = report["bus"]["dropped"]
    assert dropped["coordinator"][keys.all_alive("world")] == 1
    assert dropped["coordinator"][keys.all_alive("agent")] == 2
    assert dropped["world"][keys.all_alive("agent")] == 2
    for drone in ("d1", "d2", "r1"):  # each agent watches the world's and the coordinator's
        agent = dropped[f"agent_{drone}"]
        assert agent[keys.all_alive("world")] == 1 and agent[keys.all_alive("coordinator")] == 1
    for log in tmp_path.glob("*.log"):
        assert "process is gone" not in log.read_text(), log.name
