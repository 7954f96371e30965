"""End to end, the operator's view: the run directory's report, figures, summary and recording
of a real mission; its replay over the bus; the live dashboard; Ctrl-C leaving nothing behind."""

from __future__ import annotations

import json
import signal
import subprocess
from collections import Counter
from pathlib import Path

import matplotlib.image as mpimg
import pytest

from coordinator.recording import read_recording
from tests.integration.conftest import SMALL
from tests.integration.missions import sent_per_key
from tests.integration.test_run_swarm import launch, pid_alive, wait_for

pytestmark = pytest.mark.slow
PNG = b"\x89PNG\r\n\x1a\n"
FIGURES = ("fig1_map_paths.png", "fig2_rrt_tree.png", "coverage_time.png", "rescue_path.png")


def test_the_run_directory_holds_figures_a_summary_and_the_processes(small_run) -> None:
    run_dir, _ = small_run
    for name in FIGURES:
        data = (run_dir / name).read_bytes()
        assert data.startswith(PNG), name
        height, width = mpimg.imread(run_dir / name).shape[:2]
        assert width >= 400 and height >= 300, (name, width, height)
    summary = (run_dir / "summary.md").read_text()
    report = json.loads((run_dir / "report.json").read_text())
    assert "complete" in summary
    assert f"{100 * report['coverage']['area_fraction']:.2f} %" in summary
    for name in FIGURES:
        assert f"]({name})" in summary
    roles = Counter(p["role"] for p in json.loads((run_dir / "processes.json").read_text()))
    assert roles == {"recorder": 1, "world": 1, "coordinator": 1, "agent": 3, "foxglove": 1}
    assert "](mission.mp4)" in summary and "](foxglove.mcap)" in summary


def test_the_recording_holds_every_message_the_processes_sent(small_run) -> None:
    run_dir, _ = small_run
    recording = read_recording(run_dir / "recording.mcap")
    assert recording.complete
    report = json.loads((run_dir / "report.json").read_text())
    sent = sent_per_key(report)
    recorded = recording.counts()
    assert sum(sent.values()) > 10_000
    assert recorded == sent
    assert report["bus"]["recorded"]["messages"] + \
        report["timing"]["bus"]["recorded"]["messages"] == sum(recorded.values())
    stamps = [m.sim_time_s for m in recording.messages]
    assert stamps == sorted(stamps) and 0 < stamps[-1] <= report["sim_time_s"] + 1e-6


def test_a_replay_over_the_bus_reproduces_the_reported_coverage(repo_root: Path,
                                                                small_run) -> None:
    run_dir, _ = small_run
    out = run_dir / "replayed"
    proc = subprocess.run([str(repo_root / "scripts" / "replay.sh"), str(run_dir), "--speed",
                           "0", "--no-dashboard", "--out", str(out)],
                          capture_output=True, text=True, timeout=300, cwd=repo_root)
    assert proc.returncode == 0, proc.stderr[-3000:]
    replayed = json.loads((out / "replay_report.json").read_text())
    report = json.loads((run_dir / "report.json").read_text())
    assert replayed["replayed_messages"] == replayed["source_messages"] > 10_000
    assert replayed["check"]["complete"] and not replayed["check"]["extra"]
    assert replayed["coverage_matches"] is True
    assert replayed["coverage"]["area_fraction"] == pytest.approx(
        report["coverage"]["area_fraction"], abs=1e-9)
    assert replayed["coverage"]["seen_area_m2"] == report["coverage"]["seen_area_m2"]


def test_sigint_mid_mission_stops_every_process_and_the_dashboard_reported(
        repo_root: Path, tmp_path: Path, mission: str) -> None:
    """With standard output a pipe, the dashboard prints plain status lines."""
    proc = launch(repo_root, *SMALL, "--mission", mission, "--run-dir", str(tmp_path))
    manifest = tmp_path / "processes.json"

    def all_started() -> bool:
        return manifest.exists() and len(json.loads(manifest.read_text())) == 7

    wait_for(all_started, 60, "every process to start")
    coordinator_log = tmp_path / "coordinator.log"
    wait_for(lambda: "progress: scanning" in coordinator_log.read_text()
             or proc.poll() is not None, 90, "the mission to be under way")
    pids = [p["pid"] for p in json.loads(manifest.read_text())]
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err[-2000:]
    assert "stopping every process" in err
    assert not [pid for pid in pids if pid_alive(pid)]
    assert "dashboard" in {p["role"] for p in json.loads(manifest.read_text())}
    assert " | sim " in out and " | coverage " in out  # the dashboard's plain status lines
