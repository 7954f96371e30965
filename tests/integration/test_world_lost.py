"""End to end: the world SIGKILLed mid-mission. The coordinator and every agent notice within a
bounded time and exit saying why; the launcher stops the rest and reports the mission aborted."""

from __future__ import annotations

import json
import os
import signal
import time
from datetime import datetime
from pathlib import Path

import pytest

from tests.integration.test_run_swarm import (
    SMALL,
    cells_scanned,
    launch,
    pid_alive,
    wait_for,
)

pytestmark = pytest.mark.slow
NOTICE_WITHIN_S = 3.0  # wall s: the liveliness token vanishes at once, plus a 1 s grace


def logged_at(log: Path, text: str) -> float | None:
    """Wall time (epoch s) of the first log line holding ``text``."""
    for line in log.read_text().splitlines():
        if text in line:
            return datetime.strptime(line[:23], "%Y-%m-%d %H:%M:%S,%f").timestamp()
    return None


def test_a_killed_world_aborts_the_mission_and_everyone_exits_saying_why(
        repo_root, tmp_path, mission) -> None:
    proc = launch(repo_root, "--no-dashboard", *SMALL, "--mission", mission,
                  "--run-dir", str(tmp_path))
    coordinator_log = tmp_path / "coordinator.log"

    wait_for(lambda: cells_scanned(coordinator_log) >= 6, 180, "the scan to get going")
    rows = json.loads((tmp_path / "processes.json").read_text())
    world = next(p for p in rows if p["role"] == "world")
    killed = time.time()
    os.kill(world["pid"], signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1
    assert "world failed: exit status -9 (killed)" in err
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["outcome"] == "aborted" and "world" in report["reason"]
    assert report["coverage"]["cells_scanned"] >= 6
    noticed = logged_at(coordinator_log, "the world process is gone")
    assert noticed is not None and noticed - killed < NOTICE_WITHIN_S
    for drone in ("d1", "d2", "r1"):
        at = logged_at(tmp_path / f"agent-{drone}.log", "the world process is gone")
        assert at is not None and at - killed < NOTICE_WITHIN_S, drone
    assert "coordinator exited: exit status 4 (lost the world)" in err
    assert not [p["pid"] for p in rows if pid_alive(p["pid"])]
