"""End to end: the coordinator SIGKILLed mid-mission is restarted by the launcher from its
journal; the scouts hold meanwhile; nothing scanned is scanned again, no person is forgotten."""

from __future__ import annotations

import json
import os
import signal
import time

import numpy as np
import pytest

from common.codec import decode
from common.keys import Keys
from common.messages import AgentStatus, MissionStatus, Task, TaskKind
from coordinator.recording import read_recording
from tests.integration.test_run_swarm import (
    PERSON_AT,
    SMALL,
    cells_scanned,
    launch,
    process_pid,
    wait_for,
)

pytestmark = pytest.mark.slow


def test_a_killed_coordinator_comes_back_from_its_journal_and_the_mission_completes(
        repo_root, tmp_path, mission) -> None:
    proc = launch(repo_root, "--no-dashboard", "--no-figures", *SMALL, *PERSON_AT,
                  "--mission", mission, "--run-dir", str(tmp_path))
    coordinator_log = tmp_path / "coordinator.log"

    wait_for(lambda: cells_scanned(coordinator_log) >= 12
             and "event person_found" in coordinator_log.read_text(),
             180, "cells scanned and the person found")
    victim = process_pid(tmp_path, "coordinator")
    killed_ns = time.time_ns()
    os.kill(victim, signal.SIGKILL)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-3000:]
    assert "the coordinator died" in err and "restarting it from its journal" in err
    restarted = (tmp_path / "coordinator-1.log").read_text()
    assert "recovered from the journal" in restarted

    report = json.loads((tmp_path / "report.json").read_text())
    assert report["outcome"] == "complete" and report["coverage"]["area_fraction"] >= 0.99
    (person,) = report["persons"]  # found before the kill, not forgotten, and served
    assert person["status"] == "delivered" and person["package_distance_m"] <= 1.0

    keys = Keys(mission)
    recording = read_recording(tmp_path / "recording.mcap")
    before = [m for m in recording.messages if m.wall_ns < killed_ns]
    after = [m for m in recording.messages if m.wall_ns > killed_ns]
    last = [decode(MissionStatus, m.payload) for m in before if m.key == keys.mission_status][-1]
    scanned_before = set(np.flatnonzero(last.cell_array == 1).tolist())
    assert len(scanned_before) >= 12
    resent: set[int] = set()
    for m in after:
        if m.key.endswith("/task"):
            task = decode(Task, m.payload)
            if task.kind == TaskKind.SCAN.value:
                resent.update(task.cell_array.tolist())
    assert not resent & scanned_before  # nothing scanned is handed out again

    # while it was gone the scouts only finished the cell ahead (then held, if it was gone long
    # enough): no scout's status in the gap is further on its task than one waypoint past
    # where it was when the coordinator was killed (two: it may hear of the death a frame late)
    first_back = next(m.wall_ns for m in after if m.key == keys.mission_status)
    for d in ("d1", "d2"):
        key = keys.drone_status(d)
        at_kill = [decode(AgentStatus, m.payload) for m in before if m.key == key][-1]
        gap = [decode(AgentStatus, m.payload) for m in after
               if m.wall_ns < first_back and m.key == key]
        assert gap and all(s.assignment == at_kill.assignment
                           and s.progress <= at_kill.progress + 2 for s in gap), d
    for d in ("d1", "d2"):
        log = (tmp_path / f"agent-{d}.log").read_text()
        assert "the coordinator is gone" in log and "the coordinator is back" in log
