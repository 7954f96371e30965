"""Who scanned which cell, as the recording tells it (``scripts.analysis.mission_log``): worked
out from the tasks and the agents' statuses as the coordinator's dispatcher does it, and drawn
by Fig. 1 (not the drones' first tours)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from common.codec import encode
from common.config import load_config
from common.keys import Keys
from common.messages import AgentStatus, MissionEvent, MissionStatus, Task
from coordinator.recorder import RECORDING, mission_metadata
from coordinator.recording import RecordingWriter, read_recording
from scripts.analysis.mission_log import cell_scanners, read_log, recorded_log


def task(drone: str, assignment: int, cells: list[int], kind: str = "scan") -> Task:
    points = np.array([[1.5 + 3 * (c % 10), 1.5 + 3 * (c // 10)] for c in cells], "<f4")
    if kind != "scan":
        points, cells = np.array([[1.0, 1.0]], "<f4"), []
    return Task("coordinator", drone, assignment, kind, 3.0, points.tobytes(),
                np.asarray(cells, "<u4").tobytes())


def status(drone: str, assignment: int, progress: int, skipped: tuple[int, ...] = (),
           t: float = 1.0) -> AgentStatus:
    return AgentStatus(drone, round(t * 48), t, "flying", (0.0, 0.0, 3.0), False, "",
                       assignment, progress, skipped, 0)


def lost(drone: str, t: float = 5.0) -> MissionEvent:
    return MissionEvent("coordinator", t, "drone_lost", drone, 0, (0.0, 0.0, 0.0), "gone")


def scanned(n: int, cells: list[int]) -> np.ndarray:
    states = np.zeros(n, np.uint8)
    states[cells] = 1
    return states


def test_a_status_claims_its_tour_up_to_its_progress_but_not_what_it_gave_up() -> None:
    progress = [task("d1", 1, [0, 1, 2, 3]), status("d1", 1, 2), status("d1", 1, 4, (2,))]
    assert cell_scanners(progress, scanned(10, [0, 1, 3])) == {0: "d1", 1: "d1", 3: "d1"}


def test_the_first_claim_wins_and_only_cells_shown_scanned_count() -> None:
    progress = [task("d1", 1, [0, 1]), task("d2", 1, [1, 2]), status("d2", 1, 1),
                status("d1", 1, 2), status("d2", 1, 2)]
    assert cell_scanners(progress, scanned(10, [0, 1])) == {0: "d1", 1: "d2"}  # 2: not shown


def test_a_lost_drone_claims_nothing_until_it_has_new_work() -> None:
    progress = [task("d1", 1, [0, 1, 2]), status("d1", 1, 1), lost("d1"),
                status("d1", 1, 3),  # its old assignment, after the loss: ignored
                task("d2", 2, [1, 2]), status("d2", 2, 1),
                task("d1", 2, [2]), status("d1", 2, 1),  # given work anew
                status("d2", 1, 2)]  # d2's stale assignment: ignored
    assert cell_scanners(progress, scanned(10, [0, 1, 2])) == {0: "d1", 1: "d2", 2: "d1"}


def test_a_scout_on_a_rescue_claims_no_cells_and_a_resent_task_keeps_the_progress() -> None:
    progress = [task("d1", 1, [0, 1, 2]), status("d1", 1, 1), task("d1", 1, [0, 1, 2]),
                status("d1", 1, 2), task("d1", 2, [], kind="rescue"), status("d1", 2, 1)]
    assert cell_scanners(progress, scanned(10, [0, 1, 2])) == {0: "d1", 1: "d1"}


def test_the_recording_of_a_run_gives_fig1_its_scanners(tmp_path: Path) -> None:
    cfg = replace(load_config(), name="sb")  # 10 x 10 cells of 3 m; d1..d3, r1
    keys = Keys("sb")
    rows = [(keys.drone_task("d1"), task("d1", 1, [0, 1, 11])),
            (keys.drone_task("d2"), task("d2", 1, [99, 98])),
            (keys.drone_status("d1"), status("d1", 1, 3)),
            (keys.drone_status("d2"), status("d2", 1, 1)),
            (keys.drone_status("d3"), status("d1", 1, 3)),  # on d3's key: not d3's, dropped
            (keys.mission_status, MissionStatus(
                "coordinator", 2.0, "scanning", 100, 4, 0, "",
                scanned(100, [0, 1, 11, 99]).tobytes(), ("d1", "d2", "d3"), (3, 1, 0), 0, 0))]
    writer = RecordingWriter(tmp_path / RECORDING, mission_metadata(cfg))
    for key, msg in rows:
        writer.write(key, encode(msg), 1.0, 0)
    writer.close()
    log = read_log(read_recording(tmp_path / RECORDING), tracks=False)
    assert log.map_states is None and log.invalid == 0
    assert log.scanned_by() == {(0, 0): "d1", (1, 0): "d1", (1, 1): "d1", (9, 9): "d2"}
    cached = recorded_log(tmp_path)
    assert cached is not None and cached.scanned_by() == log.scanned_by()
    assert recorded_log(tmp_path) is cached  # read once for the report and the figures
    assert recorded_log(tmp_path / "nowhere") is None


def test_progress_is_read_in_the_order_the_coordinator_acted_on_it_not_as_recorded() -> None:
    from common.messages import COORDINATOR, AgentStatus, Task
    from common.ticks import LEAD_FRAMES
    from scripts.analysis.mission_log import decided

    d = 40  # a tick decided at frame 40 hears the statuses of frames up to 39
    task = Task(COORDINATOR, "d2", 2, "hold", 3.0, b"", b"", d + LEAD_FRAMES)

    def status(sender: str, frame: int) -> AgentStatus:
        return AgentStatus(sender, frame, frame / 48, "flying", (0.0, 0.0, 3.0), False, "", 1,
                           0, (), 0)

    heard = [status("d2", d), task, status("d1", d - 1), status("d1", d)]
    order = sorted(heard, key=lambda m: decided(m, 48.0))
    assert order == [heard[2], task, heard[3], heard[0]]
