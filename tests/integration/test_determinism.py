"""Same seed, same mission: real missions (``scripts/run_swarm.sh``) flown again beside CPU hogs
give the same recording, key by key, and the same report apart from its ``timing``."""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from scripts.analysis.fingerprint import differences, run_digests
from tests.integration.conftest import PERSON_AT, SMALL, new_mission

pytestmark = pytest.mark.slow


@contextlib.contextmanager
def cpu_hogs(n: int) -> Iterator[None]:
    """``n`` busy loops, each a process that would take a whole core."""
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        yield
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()


def fly(repo_root: Path, run_dir: Path) -> tuple[str, dict[str, tuple[int, str]], dict]:
    """The small mission of ``small_run`` again into ``run_dir``: its digests and report."""
    mission = new_mission()
    proc = subprocess.run([str(repo_root / "scripts" / "run_swarm.sh"), "--no-dashboard",
                           "--no-figures", *SMALL, *PERSON_AT, "--mission", mission,
                           "--run-dir", str(run_dir)], capture_output=True, text=True,
                          timeout=600, cwd=repo_root)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report, keys = run_digests(run_dir, mission)
    return report, keys, json.loads((run_dir / "report.json").read_text())


def digests_of(run_dir: Path) -> tuple[str, dict[str, tuple[int, str]]]:
    return run_digests(run_dir, json.loads((run_dir / "mission.json").read_text())["name"])


def test_two_cpu_hogs_slow_a_mission_down_and_change_nothing(small_run, repo_root,
                                                             tmp_path) -> None:
    first_dir, _ = small_run
    first_report, first_keys = digests_of(first_dir)
    with cpu_hogs(2):  # one per core (one hog was a test of its own: this one is harder)
        report, keys, full = fly(repo_root, tmp_path)
    assert full["outcome"] == "complete" and full["degradation"]["losses"] == []
    assert full["deterministic"] is True, full["nondeterminism"]
    assert differences(first_keys, keys) == []
    assert len(keys) > 10 and sum(n for n, _ in keys.values()) > 1000  # a whole mission
    assert report == first_report
