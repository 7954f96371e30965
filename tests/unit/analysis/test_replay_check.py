"""A replay that misses messages says so and fails: ``scripts.replay`` checks the replay's
recording against the source, message by message (key and payload), and its report exits 1
naming what is missing and where the replayed recording ends."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from common.codec import encode
from common.config import MissionConfig, load_config
from common.keys import Keys
from common.messages import DroneState, WorldEvent
from coordinator.recorder import RECORDING, mission_metadata
from coordinator.recording import Recorded, Recording, RecordingWriter, read_recording
from scripts.replay import check_replay, write_replay_report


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
