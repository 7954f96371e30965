"""A replay that misses messages says so and fails: ``scripts.replay`` checks the replay's
recording against the source, message by message (key and payload), and its report exits 1
naming what is missing and where the replayed recording ends, or how its coverage differs from
the run's report. It keeps the replayer on the bus until the replay's recording, counted as it
is written, holds every message."""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import pytest

from common.codec import encode
from common.config import MissionConfig, load_config
from common.keys import Keys
from common.messages import DroneState, WorldEvent
from coordinator.recorder import RECORDING, mission_metadata
from coordinator.recording import Recorded, Recording, RecordingWriter, read_recording
from scripts.analysis.mission_log import read_log, replay_coverage, replayed_coverage_figures
from scripts.replay import RecordedCount, check_replay, wait_recorded, write_replay_report


def small_cfg(name: str) -> MissionConfig:
    cfg = load_config(overrides={"forest.width_m": 6.0, "forest.height_m": 6.0,
                                 "forest.trees": 3, "forest.launch_clearance_m": 1.0,
                                 "drones": 1, "rescuers": 0})
    return replace(cfg, name=name)


def messages(name: str, frames: int = 48) -> list[Recorded]:
    """A drone's states once a frame for a sim second and the world's start event."""
    keys = Keys(name)
    out = [Recorded(keys.world_event, 0.0, 0, encode(WorldEvent("world", 0, 0.0, "started",
                                                                "", "")))]
    for f in range(frames):
        t = f / 48
        out.append(Recorded(keys.drone_state("d1"), t, 0, encode(DroneState(
            "world", "d1", f, t, (1.0 + 0.5 * t, 1.0, 2.0), (0.0, 0.0, 0.0, 1.0),
            (0.5, 0.0, 0.0), (0.0, 0.0, 0.0), False))))
    return out


def recording(cfg: MissionConfig, rows: list[Recorded]) -> Recording:
    return Recording(mission_metadata(cfg), rows, True)


def write(path: Path, cfg: MissionConfig, rows: list[Recorded]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = RecordingWriter(path, mission_metadata(cfg))
    for m in rows:
        writer.write(m.key, m.payload, m.sim_time_s, m.wall_ns)
    writer.close()


def moved(rows: list[Recorded], old: str, new: str) -> list[Recorded]:
    return [replace(m, key=Keys(new).prefix + m.key[len(Keys(old).prefix):]) for m in rows]


def test_every_message_back_is_complete() -> None:
    source = messages("t")
    check = check_replay(recording(small_cfg("t"), source),
                         recording(small_cfg("t-replay"), moved(source, "t", "t-replay")),
                         "t", "t-replay")
    assert check.complete and check.expected == check.came_back == 49 and not check.extra
    assert check.problem() == ""


def test_one_message_missing_is_named_by_key_with_where_the_replay_ends() -> None:
    source = messages("t")
    back = moved(source, "t", "t-replay")[:-1]  # the last state never came back
    check = check_replay(recording(small_cfg("t"), source),
                         recording(small_cfg("t-replay"), back), "t", "t-replay")
    assert not check.complete
    assert check.missing == {"sar/t-replay/drone/d1/state": 1} and check.came_back == 48
    assert check.problem() == (
        "1 of 49 messages did not come back over the bus (sar/t-replay/drone/d1/state 1); "
        f"the replayed recording ends at {46 / 48:.1f} s of {47 / 48:.1f} s sim")


def test_a_message_back_with_another_payload_does_not_count() -> None:
    source = messages("t")
    back = moved(source, "t", "t-replay")
    back[5] = replace(back[5], payload=back[6].payload)  # frame 4 twice, frame 5 not at all
    check = check_replay(recording(small_cfg("t"), source),
                         recording(small_cfg("t-replay"), back), "t", "t-replay")
    assert check.missing == {"sar/t-replay/drone/d1/state": 1}
    assert check.extra == {"sar/t-replay/drone/d1/state": 1}


@pytest.mark.parametrize("lose", [0, 1])
def test_the_replay_report_exits_1_when_a_message_is_missing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], lose: int) -> None:
    source_rows = messages("t")
    write(tmp_path / "run" / RECORDING, small_cfg("t"), source_rows)
    back = moved(source_rows, "t", "t-replay")
    del back[len(back) // 2:len(back) // 2 + lose]
    write(tmp_path / "out" / RECORDING, small_cfg("t-replay"), back)
    source = read_recording(tmp_path / "run" / RECORDING)
    code = write_replay_report(tmp_path / "run", tmp_path / "out", source)
    out, err = capsys.readouterr()
    report = json.loads((tmp_path / "out" / "replay_report.json").read_text())
    assert report["check"]["complete"] is (lose == 0)
    assert f"replay: {49 - lose} of 49 messages came back over the bus" in out
    if lose:
        assert code == 1
        assert err.startswith("replay: error: 1 of 49 messages did not come back over the bus "
                              "(sar/t-replay/drone/d1/state 1)")
        assert report["check"]["missing"] == {"sar/t-replay/drone/d1/state": 1}
    else:
        assert code == 0 and err == ""


def test_the_count_of_a_recording_being_written_takes_whole_message_records_only(
        tmp_path: Path) -> None:
    path = tmp_path / RECORDING
    counter = RecordedCount(path)
    assert counter.update() == 0  # not created yet
    rows = messages("t")
    writer = RecordingWriter(path, mission_metadata(small_cfg("t")))
    for m in rows[:10]:
        writer.write(m.key, m.payload, m.sim_time_s, m.wall_ns)
    assert counter.update() == 10
    for m in rows[10:]:
        writer.write(m.key, m.payload, m.sim_time_s, m.wall_ns)
    writer.close()  # the summary section holds no message records
    assert counter.update() == counter.update() == 49
    whole = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole[:len(whole) // 2])
    cut_short = RecordedCount(cut)
    n = cut_short.update()
    assert n == len(read_recording(cut).messages) and 0 < n < 49
    cut.write_bytes(whole)  # the rest of the record it stopped in, and the others
    assert cut_short.update() == 49


def test_waiting_for_the_recording_ends_once_it_holds_every_message_or_stops_growing(
        tmp_path: Path) -> None:
    path = tmp_path / RECORDING
    write(path, small_cfg("t"), messages("t"))
    assert wait_recorded(path, 49, lambda: True, stall_s=5.0, poll_s=0.01) == 49
    started = time.monotonic()
    assert wait_recorded(path, 50, lambda: True, stall_s=0.2, poll_s=0.01) == 49
    assert 0.2 <= time.monotonic() - started < 2.0
    assert wait_recorded(path, 50, lambda: False, stall_s=5.0, poll_s=0.01) == 49


@pytest.mark.parametrize("off_by", [0.0, 0.25])
def test_the_replay_report_exits_1_when_the_coverage_is_not_the_runs(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], off_by: float) -> None:
    source_rows = messages("t")
    write(tmp_path / "run" / RECORDING, small_cfg("t"), source_rows)
    write(tmp_path / "out" / RECORDING, small_cfg("t-replay"),
          moved(source_rows, "t", "t-replay"))
    log = read_log(read_recording(tmp_path / "out" / RECORDING))
    coverage = replayed_coverage_figures(log, replay_coverage(log))
    assert coverage["seen_area_m2"] > 0
    was = {**coverage, "seen_area_m2": coverage["seen_area_m2"] + off_by, "cells_total": 4}
    (tmp_path / "run" / "report.json").write_text(json.dumps({"coverage": was}))
    source = read_recording(tmp_path / "run" / RECORDING)
    code = write_replay_report(tmp_path / "run", tmp_path / "out", source)
    _, err = capsys.readouterr()
    report = json.loads((tmp_path / "out" / "replay_report.json").read_text())
    assert report["check"]["complete"] and report["coverage_matches"] is (off_by == 0)
    if off_by:
        assert code == 1
        assert err == ("replay: error: the replay's coverage differs from the run's report: "
                       f"seen_area_m2 {coverage['seen_area_m2']} against "
                       f"{coverage['seen_area_m2'] + off_by}\n")
    else:
        assert code == 0 and err == ""
