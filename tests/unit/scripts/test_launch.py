"""The launcher's end of a mission: a recorder that has not finished writing when its drain
time is up is stopped, and that goes into ``launcher.json`` (it makes the run
non-deterministic: ``scripts.analysis.determinism``)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

import common.supervisor
import scripts.launch
from common.supervisor import Child, Supervisor
from scripts.launch import stop_recorder
from scripts.mission import LAUNCHER_RECORD, LauncherRecord

DEAF = [sys.executable, "-c", "import signal, time\nsignal.signal(signal.SIGTERM, "
        "signal.SIG_IGN)\nprint('up', flush=True)\nwhile True: time.sleep(0.05)"]
OBEDIENT = [sys.executable, "-c", "import time\nprint('up', flush=True)\n"
            "while True: time.sleep(0.05)"]


@pytest.mark.parametrize(("argv", "stopped"), [(DEAF, True), (OBEDIENT, False)])
def test_a_recorder_still_writing_after_its_drain_is_stopped_and_recorded(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, argv: list[str], stopped: bool
        ) -> None:
    monkeypatch.setattr(scripts.launch, "RECORDER_DRAIN_S", 0.3)
    monkeypatch.setattr(common.supervisor, "GRACE_S", 0.3)
    sup = Supervisor(tmp_path)
    recorder = Child("recorder", "recorder", argv)
    sup.start(recorder)
    try:
        assert sup.wait_ready(recorder, "up")  # its handler is set
        record = LauncherRecord(tmp_path)
        stop_recorder(sup, recorder, record)
        assert recorder.poll() is not None
    finally:
        sup.stop_all()
    events = json.loads((tmp_path / LAUNCHER_RECORD).read_text())["events"]
    if not stopped:
        assert events == []
        return
    assert [(e["process"], e["what"], e["detail"]) for e in events] == [
        ("recorder", "stopped", "it had not finished writing 0.3 s after the mission")]
    assert events[0]["exit"] == -9  # it ignored SIGTERM: killed


def test_only_needs_the_pki_of_a_swarm_over_several_hosts(tmp_path, capsys) -> None:
    args = scripts.launch.parse_args(["--only", "agents", "--run-dir", str(tmp_path / "a")])
    assert scripts.launch.configure(args) == 2
    assert "run_swarm: error: --only: only with --pki" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        scripts.launch.parse_args(["--only", "agents,pilots"])
    assert exc.value.code == 2
    assert "expected roles out of router, recorder, world" in capsys.readouterr().err


def test_a_pki_directory_without_an_identity_is_refused_naming_it(tmp_path) -> None:
    (tmp_path / "world.json5").write_text("{}")
    why = scripts.launch.pki_files(tmp_path, ["world", "d1"])
    assert isinstance(why, str) and "no Zenoh file for d1" in why
    assert scripts.launch.pki_files(tmp_path, ["world"]) == {"world": tmp_path / "world.json5"}
