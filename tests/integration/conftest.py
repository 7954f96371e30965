"""Fixtures of the end-to-end tests: real missions, each shared by the tests that read its run."""

from __future__ import annotations

import os
import signal
import subprocess
import uuid
from pathlib import Path

import pytest

from common.bus_layout import free_port
from scripts.view3d.client import Collector
from tests.integration.missions import cells_scanned, finish, launch, process_pid, wait_for

# The small mission most end-to-end tests fly: two scouts and the rescue drone over 15 m x 15 m
# (5 x 5 cells of 3 m) with 56 trunks, as dense as the default forest's 200 on 30 m x 30 m.
SMALL = ("--drones", "2", "--set", "forest.width_m=15", "--set", "forest.height_m=15",
         "--set", "forest.trees=56")
SMALL_CELLS = 25
PERSON_AT = ("--set", "forest.person_x_m=13.5", "--set", "forest.person_y_m=10.5")
KILLED_AFTER_CELLS = 6  # scout d2 of ``scout_killed_run`` dies once this many are scanned


def new_mission() -> str:
    return f"t{uuid.uuid4().hex[:12]}"


@pytest.fixture(scope="session")
def small_view() -> Collector:
    """The Foxglove WebSocket client ``small_run`` connects to its live view (not started)."""
    return Collector(f"ws://127.0.0.1:{free_port()}")


@pytest.fixture(scope="session")
def small_run(repo_root: Path, tmp_path_factory: pytest.TempPathFactory, small_view: Collector
              ) -> tuple[Path, subprocess.CompletedProcess]:
    """One real mission on the small forest (two scouts, the rescue drone, a person at a
    known spot), with the Foxglove live view that ``small_view`` listens to all along: its
    run directory and the launcher's exit status and output."""
    run_dir = tmp_path_factory.mktemp("small_run")
    port = small_view.url.rsplit(":", 1)[1]
    proc = launch(repo_root, "--no-dashboard", *SMALL, *PERSON_AT, "--foxglove", port,
                  "--mission", new_mission(), "--run-dir", str(run_dir))
    small_view.start()
    try:
        done = finish(proc, 300)
    finally:
        small_view.join(30)  # the view closes the connection as it exits
        small_view.stop()
    return run_dir, done


@pytest.fixture(scope="session")
def scout_killed_run(repo_root: Path, tmp_path_factory: pytest.TempPathFactory
                     ) -> tuple[Path, subprocess.CompletedProcess]:
    """One real mission on the small forest whose scout d2 is SIGKILLed once
    ``KILLED_AFTER_CELLS`` cells are scanned: its run directory and the launcher's exit status
    and output (the tests of the re-split and of the degraded verdict read it)."""
    run_dir = tmp_path_factory.mktemp("scout_killed_run")
    proc = launch(repo_root, "--no-dashboard", *SMALL, "--mission", new_mission(),
                  "--run-dir", str(run_dir))
    try:
        wait_for(lambda: cells_scanned(run_dir / "coordinator.log") >= KILLED_AFTER_CELLS, 120,
                 "a few cells scanned")
        os.kill(process_pid(run_dir, "d2"), signal.SIGKILL)
    except BaseException:
        proc.send_signal(signal.SIGINT)  # the launcher stops every process it started
        finish(proc, 30)
        raise
    return run_dir, finish(proc, 300)
