"""Fixtures of the end-to-end tests: one real mission shared by the tests that read its run."""

from __future__ import annotations

import subprocess
import uuid
from pathlib import Path

import pytest

SMALL = ("--drones", "2", "--set", "forest.width_m=20", "--set", "forest.height_m=20",
         "--set", "forest.trees=100")
PERSON_AT = ("--set", "forest.person_x_m=13.5", "--set", "forest.person_y_m=10.5")


@pytest.fixture(scope="session")
def small_run(repo_root: Path, tmp_path_factory: pytest.TempPathFactory
              ) -> tuple[Path, subprocess.CompletedProcess]:
    """One real mission on a 20 m x 20 m forest (two scouts, the rescue drone, a person at a
    known spot): its run directory and the launcher's exit status and output."""
    run_dir = tmp_path_factory.mktemp("small_run")
    proc = subprocess.run([str(repo_root / "scripts" / "run_swarm.sh"), "--no-dashboard", *SMALL,
                           *PERSON_AT, "--mission", f"t{uuid.uuid4().hex[:12]}", "--run-dir",
                           str(run_dir)], capture_output=True, text=True, timeout=300,
                          cwd=repo_root)
    return run_dir, proc
