"""The process supervisor with real child processes: logs, the manifest, readiness, exit
meanings and the stop order."""

from __future__ import annotations

import json
import signal
import sys
from pathlib import Path

from common.process import EXIT_PEER_LOST
from common.supervisor import Child, Supervisor, describe_exit, tail

# a child that logs when it got SIGTERM (and the wall time), then exits
TRAPPER = """
import signal, sys, time
def bye(*_):
    print("stopped", time.monotonic(), flush=True)
    sys.exit(0)
signal.signal(signal.SIGTERM, bye)
print("ready", flush=True)
while True:
    time.sleep(0.01)
"""


def py(source: str) -> list[str]:
    return [sys.executable, "-c", source]


def test_a_child_logs_into_the_run_directory_and_is_listed_in_the_manifest(
        tmp_path: Path) -> None:
    sup = Supervisor(tmp_path)
    child = Child("agent", "d1", py("print('hello from d1')"))
    sup.start(child)
    assert child.proc is not None and child.proc.wait(10) == 0
    assert child.name == "agent-d1" and child.log == tmp_path / "agent-d1.log"
    assert child.log.read_text().strip() == "hello from d1"
    rows = json.loads((tmp_path / "processes.json").read_text())
    assert rows == [{"role": "agent", "id": "d1", "pid": child.proc.pid,
                     "log": str(child.log), "argv": child.argv}]
    assert tail(child.log) == "    hello from d1" and tail(None) == ""


def test_wait_ready_sees_the_line_and_a_child_that_exits_first_is_not_ready(
        tmp_path: Path) -> None:
    sup = Supervisor(tmp_path)
    ready, dead = Child("world", "world", py(TRAPPER)), Child("coordinator", "coordinator",
                                                               py("raise SystemExit(4)"))
    sup.start(ready)
    sup.start(dead)
    assert sup.wait_ready(ready, "ready", timeout=10)
    assert not sup.wait_ready(dead, "ready", timeout=10)
    assert dead.poll() == EXIT_PEER_LOST and describe_exit(4) == "exit status 4 (lost the world)"
    sup.stop_all()
    assert ready.poll() == 0


def test_stop_all_stops_the_recorder_after_every_other_child(tmp_path: Path) -> None:
    sup = Supervisor(tmp_path)
    children = [Child("recorder", "recorder", py(TRAPPER)), Child("world", "world", py(TRAPPER)),
                Child("agent", "d1", py(TRAPPER))]
    for child in children:
        sup.start(child)
    for child in children:
        assert sup.wait_ready(child, "ready", timeout=10)
    sup.stop_all()
    stopped_at = {c.name: float(c.log.read_text().split()[-1]) for c in children if c.log}
    assert stopped_at["recorder"] > max(stopped_at["world"], stopped_at["agent-d1"])


def test_a_child_that_ignores_sigterm_is_killed(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr("common.supervisor.GRACE_S", 0.5)
    sup = Supervisor(tmp_path)
    stubborn = Child("agent", "d2", py("import signal, time\n"
                                       "signal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
                                       "print('ready', flush=True)\ntime.sleep(60)"))
    sup.start(stubborn)
    assert sup.wait_ready(stubborn, "ready", timeout=10)
    sup.stop(stubborn)
    assert stubborn.poll() == -signal.SIGKILL
    assert describe_exit(-signal.SIGKILL) == "exit status -9 (killed)"
