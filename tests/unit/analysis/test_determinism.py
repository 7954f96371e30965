"""What made a run non-deterministic, from small hand-made run directories: each source of
``scripts.analysis.determinism.nondeterminism`` alone, then all together in their order."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from scripts.analysis.determinism import (
    REALTIME,
    nondeterminism,
    wall_clock_key,
    with_determinism,
)
from scripts.analysis.summary import render_summary

BOUND_D2 = ("the world's bound on d2's commands (0.5 s wall) fired at 3.5 s; its agent "
            "answered again at 6.0 s")
BOUND_D3 = ("the world's bound on d3's commands (0.5 s wall) fired at 7.9 s; its agent never "
            "answered again")


def write(run_dir: Path, name: str, data: Any) -> None:
    (run_dir / name).write_text(json.dumps(data))


def record_world_events(run_dir: Path, events: list[tuple[float, str, str]],
                        lockstep: bool = True) -> None:
    """A recording holding only the world's events (sim time, kind, drone) of mission
    ``det``, with the default configuration (``sim.lockstep`` as given) as metadata."""
    from common.codec import encode
    from common.config import load_config
    from common.keys import Keys
    from common.messages import WorldEvent
    from coordinator.recorder import mission_metadata
    from coordinator.recording import RecordingWriter

    cfg = load_config()
    cfg = replace(cfg, name="det", sim=replace(cfg.sim, lockstep=lockstep))
    writer = RecordingWriter(run_dir / "recording.mcap", mission_metadata(cfg))
    for t, kind, drone in events:
        writer.write(Keys("det").world_event, encode(WorldEvent(
            "world", round(t * 48), t, kind, drone, "no command for 0.5 s")), t, 0)
    writer.close()


def test_a_lockstep_run_with_nothing_to_tell_is_deterministic(tmp_path: Path) -> None:
    write(tmp_path, "mission.json", {"sim": {"lockstep": True}})
    write(tmp_path, "world_results.json", {"silences": 0, "nondeterminism": []})
    write(tmp_path, "coordinator_results.json", {})  # no list: none
    write(tmp_path, "agent_d1.json", {"nondeterminism": []})
    write(tmp_path, "launcher.json", {"events": []})
    write(tmp_path, "processes.json", [{"role": "world", "id": "world"},
                                       {"role": "agent", "id": "d1"}])
    assert nondeterminism(tmp_path) == []
    assert nondeterminism(tmp_path / "empty-and-missing") == []  # no file at all: nothing


def test_the_real_time_mode_is_exempt_and_says_so(tmp_path: Path) -> None:
    write(tmp_path, "mission.json", {"sim": {"lockstep": False, "realtime_factor": 1.0}})
    assert nondeterminism(tmp_path) == [{"process": "world", "sim_time_s": None,
                                         "why": REALTIME}]
    assert REALTIME == ("real-time mode (--realtime): frames follow the wall clock; exempt "
                        "from the determinism guarantee")


def test_without_mission_json_the_recordings_configuration_tells_the_mode(
        tmp_path: Path) -> None:
    record_world_events(tmp_path, [], lockstep=False)
    assert [x["why"] for x in nondeterminism(tmp_path)] == [REALTIME]


def test_each_process_list_is_taken_up_under_its_name(tmp_path: Path) -> None:
    write(tmp_path, "world_results.json", {"nondeterminism": [
        {"sim_time_s": 12.34567, "why": "a wall-clock wait ran out"}]})
    write(tmp_path, "coordinator_results.json", {"nondeterminism": [
        {"sim_time_s": None, "why": "journal taken up after a restart"}]})
    write(tmp_path, "agent_d1.json", {"nondeterminism": [
        {"sim_time_s": 3, "why": "a planning step passed its CPU bound"},
        {"why": "no time given"}]})
    write(tmp_path, "agent_r1.json", {"planning_ms": [1.0]})  # an older agent: no list
    assert nondeterminism(tmp_path) == [
        {"process": "world", "sim_time_s": 12.346, "why": "a wall-clock wait ran out"},
        {"process": "coordinator", "sim_time_s": None,
         "why": "journal taken up after a restart"},
        {"process": "agent-d1", "sim_time_s": 3.0,
         "why": "a planning step passed its CPU bound"},
        {"process": "agent-d1", "sim_time_s": None, "why": "no time given"}]


def test_every_bound_the_world_fired_is_named_once(tmp_path: Path) -> None:
    record_world_events(tmp_path, [(7.9, "agent_silent", "d3"), (3.5, "agent_silent", "d2"),
                                   (6.0, "agent_back", "d2"), (1.0, "collision", "d1")])
    write(tmp_path, "world_results.json", {"silences": 3})  # one the recording missed
    assert nondeterminism(tmp_path) == [
        {"process": "world", "sim_time_s": 3.5, "why": BOUND_D2},
        {"process": "world", "sim_time_s": 7.9, "why": BOUND_D3},
        {"process": "world", "sim_time_s": None,
         "why": "the world's bound on an agent's commands fired 3 times (2 in the recording)"}]
    # the world naming a firing itself: it is not listed again from the recording
    write(tmp_path, "world_results.json", {"silences": 2, "nondeterminism": [
        {"sim_time_s": 3.5, "why": "d2 silent past 0.5 s wall"}]})
    assert nondeterminism(tmp_path) == [
        {"process": "world", "sim_time_s": 3.5, "why": "d2 silent past 0.5 s wall"},
        {"process": "world", "sim_time_s": 7.9, "why": BOUND_D3}]


def test_a_bound_counted_without_a_recording_still_counts(tmp_path: Path) -> None:
    write(tmp_path, "world_results.json", {"silences": 1})
    assert nondeterminism(tmp_path) == [{
        "process": "world", "sim_time_s": None,
        "why": "the world's bound on an agent's commands fired 1 times (no recording says "
               "when)"}]


def test_every_process_the_launcher_stepped_in_for_and_every_restart(tmp_path: Path) -> None:
    write(tmp_path, "launcher.json", {"events": [
        {"process": "agent-d3", "role": "agent", "id": "d3", "what": "died",
         "detail": "exit status -9 (killed)", "exit": -9, "wall_s": 3.1},
        {"process": "coordinator", "role": "coordinator", "id": "coordinator",
         "what": "restarted", "detail": "exit status -9 (killed); restarted from its journal "
                                        "(1/3)", "exit": -9, "wall_s": 5.0}]})
    processes = [{"role": r, "id": i} for r, i in (
        ("world", "world"), ("coordinator", "coordinator"), ("agent", "d3"),
        ("coordinator", "coordinator"), ("agent", "d1"), ("agent", "d1"))]
    write(tmp_path, "processes.json", processes)
    assert nondeterminism(tmp_path) == [
        {"process": "agent-d3", "sim_time_s": None,
         "why": "the launcher: agent-d3 died: exit status -9 (killed)"},
        {"process": "coordinator", "sim_time_s": None,
         "why": "the launcher: coordinator restarted: exit status -9 (killed); restarted "
                "from its journal (1/3)"},
        {"process": "agent-d1", "sim_time_s": None,  # the coordinator's is explained
         "why": "started 2 times (processes.json), with no launcher.json event saying why"}]


def test_a_recording_that_does_not_hold_what_was_sent(tmp_path: Path) -> None:
    beats = {"sar/det/beat/world": 40, "sar/det/map": 3}  # wall-clock keys: never compared
    write(tmp_path, "world_results.json", {"bus_sent": {"sar/det/drone/d1/state": 10,
                                                        "sar/det/beat/world": 41}})
    write(tmp_path, "agent_d1.json", {"bus_sent": {"sar/det/drone/d1/cmd": 10}})
    write(tmp_path, "recorder_results.json", {"messages": 63, "per_key": {
        "sar/det/drone/d1/state": 10, "sar/det/drone/d1/cmd": 10, **beats}})
    assert nondeterminism(tmp_path) == []  # the heartbeats' counts differ: no matter
    write(tmp_path, "recorder_results.json", {"messages": 60, "per_key": {
        "sar/det/drone/d1/state": 10, "sar/det/drone/d1/cmd": 7, **beats}})
    assert nondeterminism(tmp_path) == [{
        "process": "recorder", "sim_time_s": None,
        "why": "the recording holds 3 messages fewer than were sent (the recorder missed "
               "them)"}]
    write(tmp_path, "recorder_results.json", {"messages": 68, "per_key": {
        "sar/det/drone/d1/state": 10, "sar/det/drone/d1/cmd": 10,
        "sar/det/drone/d1/obstacles": 5, **beats}})
    assert nondeterminism(tmp_path) == [{
        "process": "recorder", "sim_time_s": None,
        "why": "the recording holds 5 messages more than the mission's processes counted as "
               "sent (another publisher, or a process's counts missing)"}]


def test_all_sources_together_come_in_order(tmp_path: Path) -> None:
    write(tmp_path, "mission.json", {"sim": {"lockstep": False}})
    write(tmp_path, "agent_d2.json", {"nondeterminism": [{"sim_time_s": 2.0, "why": "cpu"}]})
    record_world_events(tmp_path, [(3.5, "agent_silent", "d2"), (6.0, "agent_back", "d2")])
    write(tmp_path, "launcher.json", {"events": [
        {"process": "dashboard", "role": "dashboard", "id": "dashboard", "what": "stopped",
         "detail": "the mission was over but it had not exited", "exit": -15, "wall_s": 9.0}]})
    assert [(x["process"], x["sim_time_s"]) for x in nondeterminism(tmp_path)] == [
        ("world", None), ("agent-d2", 2.0), ("world", 3.5), ("dashboard", None)]


@pytest.mark.parametrize(("key", "wall"), [
    ("sar/m/beat/d1", True), ("sar/m/beat/*", True), ("sar/m/map", True),
    ("sar/m/map/update", False), ("sar/m/drone/d1/cmd", False), ("sar/beat/drone/d1/cmd", False),
    ("sar/m/mission/tick", False), ("map", False), ("obstacles", False), ("k/map", False)])
def test_wall_clock_keys_are_the_heartbeats_and_the_map_snapshots(key: str, wall: bool) -> None:
    assert wall_clock_key(key) is wall


def test_the_fields_go_after_degraded_and_the_summary_says_it_in_one_line(
        tmp_path: Path) -> None:
    write(tmp_path, "mission.json", {"sim": {"lockstep": False}})
    report = with_determinism({"outcome": "complete", "degraded": [], "map": {}}, tmp_path)
    assert list(report) == ["outcome", "degraded", "deterministic", "nondeterminism", "map"]
    assert report["deterministic"] is False
    assert with_determinism({"map": {}}, tmp_path / "none") == {
        "map": {}, "deterministic": True, "nondeterminism": []}
    text = render_summary(report)
    assert f"\n- Deterministic: no: world: {REALTIME}\n" in text
    more = {**report, "nondeterminism": [
        {"process": "world", "sim_time_s": float(t), "why": "w"} for t in range(5)]}
    assert "- Deterministic: no: world at 0.0 s: w; world at 1.0 s: w; world at 2.0 s: w; " \
           "2 more in report.json\n" in render_summary(more)
