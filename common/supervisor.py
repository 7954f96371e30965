"""Child processes of one run on this machine: start them with their logs, name how each ended,
stop them all in order.

Children are separate commands (never forked after a Zenoh session is open), each with its
output in ``<run-dir>/<name>.log`` and listed in ``<run-dir>/processes.json`` (role, id, pid,
log, command line). A child gets SIGTERM when its supervisor dies (Linux). What the children are
and what their exits mean for a mission is the caller's business (``scripts/mission.py``).
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from common.process import (
    EXIT_INTERRUPTED,
    EXIT_PEER_LOST,
    EXIT_TIMEOUT,
    EXIT_UNREACHABLE,
    EXIT_USAGE,
)

GRACE_S = 5.0  # wall s a child has between SIGTERM and SIGKILL
READY_TIMEOUT_S = 20.0  # wall s a child has to log that it is ready
STOPPED_LAST = ("recorder", "router")  # roles that hear or carry the others' last words
EXIT_MEANING = {EXIT_USAGE: "bad usage or configuration", EXIT_TIMEOUT: "sim-time limit reached",
                EXIT_PEER_LOST: "lost the world", EXIT_UNREACHABLE: "target unreachable",
                EXIT_INTERRUPTED: "interrupted", -signal.SIGKILL: "killed",
                -signal.SIGTERM: "terminated"}


@dataclass
class Child:
    """One child process: its ``role`` (world, agent, ...), ``id`` (a drone id, or the role
    again), command line, and once started its process and log file."""

    role: str
    id: str
    argv: list[str]
    proc: subprocess.Popen[bytes] | None = field(default=None, repr=False)
    log: Path | None = None
    foreground: bool = False  # its standard output is the supervisor's (a dashboard)

    @property
    def name(self) -> str:
        """``role``, or ``role-id`` when the two differ (``agent-d1``)."""
        return self.role if self.role == self.id else f"{self.role}-{self.id}"

    def poll(self) -> int | None:
        """Its exit status, None while it runs or before it was started."""
        return self.proc.poll() if self.proc is not None else None


def describe_exit(code: int) -> str:
    """``exit status N`` and, for the statuses the project's processes use, what it means."""
    meaning = EXIT_MEANING.get(code)
    return f"exit status {code}" + (f" ({meaning})" if meaning else "")


def tail(path: Path | None, lines: int = 15) -> str:
    """The last ``lines`` lines of a log, indented by four spaces ("" without a log)."""
    if path is None or not path.exists():
        return ""
    text = path.read_text(errors="replace").splitlines()[-lines:]
    return "\n".join("    " + line for line in text)


def die_with_parent() -> None:
    """In the child, before exec: get SIGTERM if the supervisor dies (Linux's
    PR_SET_PDEATHSIG; a no-op where libc has no ``prctl``)."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)


class Supervisor:
    """Starts children (logs into ``run_dir``, working directory ``cwd``), reports their
    fate and stops them all: the roles in ``stopped_last`` after every other. Its own messages
    on standard error begin with ``name:``."""

    def __init__(self, run_dir: Path, cwd: Path | None = None, name: str = "launcher",
                 stopped_last: Sequence[str] = STOPPED_LAST) -> None:
        self.run_dir = run_dir
        self.cwd = cwd
        self.name = name
        self.stopped_last = tuple(stopped_last)
        self.children: list[Child] = []
        self.failure = ""  # why the run was cut short, in words ("" while it was not)

    def start(self, child: Child, log_name: str | None = None) -> None:
        """Start ``child`` with its output in ``<run_dir>/<log_name or its name>.log`` (a
        foreground child keeps the supervisor's standard output; its errors go to the log)."""
        child.log = self.run_dir / f"{log_name or child.name}.log"
        with child.log.open("wb") as out:
            child.proc = subprocess.Popen(child.argv, stdout=None if child.foreground else out,
                                          stderr=out if child.foreground else subprocess.STDOUT,
                                          stdin=subprocess.DEVNULL, cwd=self.cwd,
                                          preexec_fn=die_with_parent)
        self.children.append(child)
        self._write_manifest()

    def wait_ready(self, child: Child, line: str, timeout: float = READY_TIMEOUT_S) -> bool:
        """Wait until ``child`` has logged ``line`` (False if it exits or the time is up)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if child.log and line in child.log.read_text(errors="replace"):
                return True
            if child.poll() is not None:
                return False
            time.sleep(0.05)
        return False

    def stop(self, child: Child, wait_s: float = 0.0) -> None:
        """Let ``child`` end by itself for ``wait_s``, then SIGTERM it (SIGKILL after grace)."""
        if child.proc is None:
            return
        with contextlib.suppress(subprocess.TimeoutExpired):
            child.proc.wait(wait_s)
        if child.proc.poll() is None:
            child.proc.send_signal(signal.SIGTERM)
            try:
                child.proc.wait(GRACE_S)
            except subprocess.TimeoutExpired:
                child.proc.kill()
                child.proc.wait()

    def stop_all(self) -> None:
        """SIGTERM every running child, wait up to ``GRACE_S``, SIGKILL what is left; the
        ``stopped_last`` roles in a second wave (the recorder hears the others' last words)."""
        alive = [c for c in self.children if c.poll() is None and c.proc is not None]
        for wave in ([c for c in alive if c.role not in self.stopped_last],
                     [c for c in alive if c.role in self.stopped_last]):
            self._terminate(wave)

    def _terminate(self, alive: list[Child]) -> None:
        procs = [(c, c.proc) for c in alive if c.proc is not None]
        for _, proc in reversed(procs):
            proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + GRACE_S
        for c, proc in procs:
            try:
                proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                print(f"{self.name}: {c.name} did not stop in {GRACE_S:.0f} s; killing it",
                      file=sys.stderr)
                proc.kill()
                proc.wait()

    def _write_manifest(self) -> None:
        rows = [{"role": c.role, "id": c.id, "pid": c.proc.pid if c.proc else None,
                 "log": str(c.log), "argv": c.argv} for c in self.children]
        tmp = self.run_dir / "processes.json.tmp"
        tmp.write_text(json.dumps(rows, indent=2))
        tmp.replace(self.run_dir / "processes.json")
