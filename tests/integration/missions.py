"""Helpers of the end-to-end tests: ``scripts/run_swarm.sh`` as a real process, and what its
run directory and logs say while it flies."""

from __future__ import annotations

import json
import os
import subprocess
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path


def launch(repo_root: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen([str(repo_root / "scripts" / "run_swarm.sh"), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=repo_root)


def sent_per_key(report: dict) -> Counter[str]:
    """Messages every process of a run sent, per key (the report's mission and wall-clock
    keys together): what its recording must hold."""
    sent: Counter[str] = Counter()
    for bus in (report["bus"], report["timing"]["bus"]):
        for per_key in bus["sent"].values():
            sent.update(per_key)
    return sent


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def cells_scanned(coordinator_log: Path) -> int:
    """The cells scanned in the coordinator's last progress line (0 before the first)."""
    text = coordinator_log.read_text() if coordinator_log.exists() else ""
    lines = [x for x in text.splitlines() if "cells scanned" in x]
    return int(lines[-1].split(" s sim, ")[1].split("/")[0]) if lines else 0


def process_pid(run_dir: Path, node_id: str) -> int:
    """The pid the launcher's ``processes.json`` gives for ``node_id`` (an agent's drone id,
    or a role such as ``coordinator``)."""
    return next(p["pid"] for p in json.loads((run_dir / "processes.json").read_text())
                if p["id"] == node_id)


def wait_for(condition: Callable[[], bool], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def finish(proc: subprocess.Popen, timeout: float) -> subprocess.CompletedProcess:
    """Wait for the launcher to end (killed if it does not in ``timeout`` s): its exit status
    and output."""
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)
