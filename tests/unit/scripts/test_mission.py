"""The launcher's watch of a mission with real child processes: what it had to do about them
goes into ``launcher.json``, and its lines wait while the dashboard's live view owns the
terminal."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import pytest

from common.supervisor import GRACE_S, Child, Supervisor
from scripts.mission import LAUNCHER_RECORD, LauncherRecord, Voice, watch_mission


def py(source: str) -> list[str]:
    return [sys.executable, "-c", source]


SLEEPER = py("import time\nwhile True: time.sleep(0.05)")  # exits only when stopped


def test_the_record_is_written_at_once_and_after_every_event(tmp_path: Path) -> None:
    now = [100.0]
    record = LauncherRecord(tmp_path, clock=lambda: now[0])
    assert json.loads((tmp_path / LAUNCHER_RECORD).read_text()) == {"events": []}
    now[0] = 102.5
    record.add(Child("agent", "d2", []), "died", "exit status -9 (killed)", -9)
    assert json.loads((tmp_path / LAUNCHER_RECORD).read_text()) == {"events": [
        {"process": "agent-d2", "role": "agent", "id": "d2", "what": "died",
         "detail": "exit status -9 (killed)", "exit": -9, "wall_s": 2.5}]}
    LauncherRecord(None).add(Child("world", "world", []), "failed", "x")  # no run dir: no file


def test_a_live_view_holds_the_lines_until_it_has_ended(tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    sup = Supervisor(tmp_path)
    dashboard = Child("dashboard", "dashboard", py("import time; time.sleep(1.0)"),
                      foreground=True)
    sup.start(dashboard)
    voice = Voice([dashboard], live=True)
    voice.say("launcher: one")
    voice.say("launcher: two", err=False)
    assert capsys.readouterr() == ("", "")  # nothing while the view is drawn
    voice.release(sup, wait_s=GRACE_S)  # it ends by itself within the grace
    out = capsys.readouterr()
    assert (out.err, out.out) == ("launcher: one\n", "launcher: two\n")
    assert dashboard.poll() == 0
    voice.say("launcher: three")
    assert capsys.readouterr().err == "launcher: three\n"  # no view: at once


def test_without_a_terminal_the_lines_go_out_at_once(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    sup = Supervisor(tmp_path)
    dashboard = Child("dashboard", "dashboard", SLEEPER, foreground=True)
    sup.start(dashboard)
    try:
        voice = Voice([dashboard], live=False)  # the dashboard prints plain lines then
        voice.say("launcher: now")
        assert capsys.readouterr().err == "launcher: now\n"
    finally:
        sup.stop_all()


def test_the_watch_records_a_dead_agent_and_one_it_had_to_stop(tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]
                                                                ) -> None:
    sup = Supervisor(tmp_path)
    children = [Child("world", "world", py("pass")), Child("coordinator", "coordinator",
                                                           py("pass")),
                Child("agent", "d1", py("import sys; sys.exit(7)")),
                Child("agent", "d2", SLEEPER),
                Child("dashboard", "dashboard", py("import time; time.sleep(1.5)"),
                      foreground=True)]
    for c in children:
        sup.start(c)
    t0 = time.monotonic()
    try:
        assert watch_mission(sup, children, echo=False, voice=Voice(children, live=True)) == 0
    finally:
        sup.stop_all()
    assert time.monotonic() - t0 < GRACE_S + 4
    events = json.loads((tmp_path / LAUNCHER_RECORD).read_text())["events"]
    assert [(e["process"], e["what"]) for e in events] == [("agent-d1", "died"),
                                                            ("agent-d2", "stopped")]
    assert events[0]["detail"] == "exit status 7" and events[0]["exit"] == 7
    assert events[1]["detail"] == "the mission was over but it had not exited 5 s later"
    err = capsys.readouterr().err
    assert "launcher: agent-d1 died: exit status 7; the mission goes on without it" in err
    assert "launcher: the mission is over but agent-d2 did not exit; stopping it" in err
    assert children[-1].poll() == 0  # the view ended by itself before the lines came
