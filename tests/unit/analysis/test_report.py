"""The mission report of a small hand-made run directory: every number of ``report.json``
against values worked out by hand below (not by the code under test), and
``python -m scripts.analysis.report`` on a finished run directory.

The run: a 4 m x 4 m area, a map of 1 m cells, two trunks, three persons, two scouts (d1, d2)
and one rescue drone (r1), coverage cells of 2 m, one of them unreachable.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from common.grid import Cell
from scripts.analysis.evaluation import evaluate_run, safety_figures
from scripts.analysis.report import main, write_aborted_report, write_report

ROOT = Path(__file__).resolve().parents[3]
SIDE_M = 4.0
TREES = [[1.5, 1.5, 0.3], [3.5, 0.5, 0.2]]  # x, y, r [m]
PERSONS = [[3.4, 3.4], [0.5, 0.5], [0.5, 2.5]]
FOUND = [  # the coordinator's record: person 1 served by r1, person 3 found only
    {"position": [3.4, 3.5, 0.0], "found_at_s": 6.0, "found_by": "d2", "dispatched_at_s": 7.0,
     "delivered_at_s": 11.0, "rescuer": "r1", "status": "delivered", "reason": ""},
    {"position": [0.6, 2.5, 0.0], "found_at_s": 9.0, "found_by": "d1", "dispatched_at_s": None,
     "delivered_at_s": None, "rescuer": None, "status": "found", "reason": ""},
]
SENT = {"coordinator": {"k/task": 7}, "world": {"k/state": 40}, "agent_d1": {"k/obs": 3},
        "agent_d2": {"k/obs": 4}, "agent_r1": {}}
DROPPED = {"coordinator": {"k/person": 2}, "world": {}, "agent_d1": {}, "agent_d2": {"k/map": 1},
           "agent_r1": {}}
PER_KEY = {"k/obs": 7, "k/state": 40, "k/task": 7}  # every message sent, recorded
# on wall-clock keys, in the results files beside the counts above: heartbeats and the map
# snapshot queryable (they go to ``timing.bus``, never to ``bus``)
BEAT, SNAPSHOT = "sar/deg/beat/world", "sar/deg/map"
SENT_WALL = {"coordinator": {"sar/deg/beat/coordinator": 30, SNAPSHOT: 2},
             "world": {BEAT: 31}, "agent_d1": {"sar/deg/beat/d1": 29}, "agent_d2": {},
             "agent_r1": {}}
DROPPED_WALL = {"coordinator": {"sar/deg/beat/*": 1}, "world": {}, "agent_d1": {},
                "agent_d2": {SNAPSHOT: 1}, "agent_r1": {}}
PER_KEY_WALL = {BEAT: 20, "sar/deg/beat/d1": 5}


def counts(name: str, field: str) -> dict[str, int]:
    """What process ``name``'s results file holds as ``bus_<field>``: both kinds of key."""
    mission, wall = {"sent": (SENT, SENT_WALL), "dropped": (DROPPED, DROPPED_WALL)}[field]
    return {**mission[name], **wall[name]}


def r1_track() -> np.ndarray:
    """r1 waits at (0.5, 3.5) until its dispatch at 7 s, then flies a bent line towards the
    reported person (3.4, 3.5) and hovers there; rows t, x, y, z at 1 s. At 10 s it is 0.52 m
    from the reported spot: inside the arrival radius only with the 4 Hz slack."""
    rows = [(float(t), 0.5, 3.5, 0.1) for t in range(7)]
    rows += [(7.0, 0.5, 3.5, 2.0), (8.0, 1.5, 3.0, 2.0), (9.0, 2.5, 3.5, 2.0),
             (10.0, 2.88, 3.5, 2.0), (11.0, 3.4, 3.5, 1.0), (12.0, 3.4, 3.5, 1.0)]
    return np.array(rows)


SEPARATION = {"minimum": 2.25, "pair": ["d1", "r1"], "sim_time_s": 4.5, "violations": 0,
              "ticks": 4800, "radii_m": [0.5, 0.5, 0.4], "airborne_above_m": 0.3}


def write_run(run_dir: Path) -> None:
    """Every file ``evaluate_run`` reads, for the run described in the module docstring."""
    states = np.full((4, 4), Cell.FREE, np.uint8)
    states[1, 1] = Cell.OCCUPIED  # on trunk 0
    states[3, 3] = Cell.OCCUPIED  # nowhere near a trunk
    np.savez(run_dir / "map.npz", states=states.ravel(), shape=np.array([4, 4]),
             resolution=np.float64(1.0))
    (run_dir / "ground_truth.json").write_text(json.dumps(
        {"width_m": SIDE_M, "height_m": SIDE_M, "trees": TREES, "persons": PERSONS}))
    (run_dir / "world_results.json").write_text(json.dumps({
        "sim_time_s": 20.0,
        "drones": {"d1": {"distance_m": 10.0, "collisions": [], "min_clearance_m": 0.8},
                   "d2": {"distance_m": 12.5, "collisions": [{"sim_time_s": 3.0,
                                                               "with": "tree"}],
                          "min_clearance_m": 0.1},
                   "r1": {"distance_m": 4.0, "collisions": [], "min_clearance_m": 1.2}},
        "separation": SEPARATION,
        "trunks_hit": [0, 1],
        "packages": [{"drone": "r1", "dropped_at_s": 5.0, "landed_at_s": None,  # before
                      "position": [0.5, 3.5, 0.0]},
                     {"drone": "r1", "dropped_at_s": 11.2, "landed_at_s": 12.0,
                      "position": [3.5, 3.2, 0.0]}],
        "bus_dropped": counts("world", "dropped"), "bus_sent": counts("world", "sent")}))
    mission = {"outcome": "complete", "reason": "every cell scanned", "allocator": "balanced",
               "cell_m": 2.0, "speed_mps": 1.0, "cells_total": 4, "cells_scanned": 3,
               "cells_unreachable": 1, "unreachable": {"[1, 0]": "inside obstacles"},
               "coverage_time_s": 5.5, "inflation_m": 0.25, "rescue_arrive_m": 0.5,
               "drones": {"d1": {"cells_scanned": 2}, "d2": {"cells_scanned": 1}},
               "rescuers": {"r1": {}}, "persons": FOUND, "rescue_order": [1]}
    (run_dir / "coordinator_results.json").write_text(json.dumps(
        {"mission": mission, "bus_dropped": counts("coordinator", "dropped"),
         "bus_sent": counts("coordinator", "sent"), "merge_ms_median": 0.41234}))
    free = np.ones((4, 4), bool)
    free[1, 1] = False  # the ground point (1.5, 1.5) is inside trunk 0
    seen_by = np.array([[1, 1, 0, 0],  # bit 0: d1, bit 1: d2; rows y = 0.5 .. 3.5 m
                        [1, 1, 1, 0],
                        [3, 2, 0, 0],
                        [2, 2, 2, 0]], np.uint64)
    np.savez(run_dir / "coverage.npz", seen_by=seen_by, free=free, resolution=np.float64(1.0))
    still = np.array([[0.0, 1.0, 1.0, 0.1], [20.0, 1.0, 1.0, 0.1]])
    np.savez(run_dir / "trajectories.npz", d1=still, d2=still, r1=r1_track())
    agents = {"d1": {"planning_ms": [1.0, 2.0, 3.0], "legs": 4, "replans": 1, "skipped": 0},
              "d2": {"planning_ms": [4.0, 10.0], "legs": 3, "replans": 2, "skipped": 1},
              "r1": {"planning_ms": [], "legs": 1, "replans": 0, "skipped": 0,
                     "rescues": [{"target": [0.6, 2.5], "planned_m": 9.9},  # another's
                                 {"target": [3.4, 3.5], "planned_m": 3.05}]}}
    for d, agent in agents.items():
        agent.update(bus_dropped=counts(f"agent_{d}", "dropped"),
                     bus_sent=counts(f"agent_{d}", "sent"))
        (run_dir / f"agent_{d}.json").write_text(json.dumps(agent))
    (run_dir / "recorder_results.json").write_text(json.dumps(
        {"messages": 79, "per_key": {**PER_KEY, **PER_KEY_WALL}}))


# Worked out by hand:
# - map: occupied cell centres (1.5, 1.5) and (3.5, 3.5). Precision: (1.5, 1.5) lies on trunk 0;
#   (3.5, 3.5) is 2.828 - 0.3 = 2.53 m from trunk 0's skin and 3.0 - 0.2 = 2.8 m from trunk 1's,
#   beyond 2 cells (2 m): 1 of 2. Recall: trunk 0 has an occupied centre within r + 1 cell
#   (1.3 m), trunk 1 none within 1.2 m (nearest 2.24 m away): 1 of 2.
# - coverage: coverage cell (1, 0) (x 2..4, y 0..2) is unreachable, so of the 16 ground points
#   the 4 in it and (1.5, 1.5) inside trunk 0 are left out: 11 wanted, 11 m^2. Seen among them:
#   2 in row 0, 1 in row 1, 2 in row 2, 3 in row 3 = 8 (8 m^2); seen by both: (0.5, 2.5), 1 m^2.
# - lower bound: the sweep rate is 2 scouts * 2 m * 1 m/s = 4 m^2/s; all 11 m^2 take 2.75 s, but
#   the 5 points at least 2.55 m from the launch point (1, 1) take the flight out to
#   2.55 - 1 m (half the swath) and 5 m^2 more: 1.55 + 1.25 = 2.80 s, the largest; 5.5 s is
#   1.965 times it.
# - person 1: reported 0.1 m off; r1 comes within 0.5 + 0.05 m of the reported spot at 10 s
#   (2.88, 3.5), flying sqrt(1.25) + sqrt(1.25) + 0.38 m, then straight to the person at
#   (3.4, 3.4): sqrt(0.52^2 + 0.1^2) m; the optimum from (0.5, 3.5) is the straight line,
#   sqrt(2.9^2 + 0.1^2) m (the nearest inflated trunk is 2 m off it); the package dropped after
#   the delivery landed sqrt(0.1^2 + 0.2^2) m from the person; the plan is the one aimed there.
# - planning: 5 calls; median of 1, 2, 3, 4, 10 ms is 3; p95 interpolates 4 + 0.8 * 6 = 8.8.
# - bus: the recording's 79 messages are the 7 + 40 + 3 + 4 = 54 sent on the mission's keys
#   and 25 heartbeats.
FLOWN = 2 * math.sqrt(1.25) + 0.38 + math.sqrt(0.52 ** 2 + 0.1 ** 2)
OPTIMAL = math.sqrt(2.9 ** 2 + 0.1 ** 2)
NOTHING_DEGRADED = {"losses": [], "role_changes": [], "invalid_presence": 0, "silences": [],
                    "failsafes": [], "world_silences": None, "late_frames": None,
                    "launcher": []}
TIMING: dict[str, Any] = {
    "wall_time_s": 8.0, "real_time_factor": 2.5,
    "planning": {"median_ms": 3.0, "p95_ms": 8.8}, "merge_ms_median": 0.412,
    "bus": {"dropped": DROPPED_WALL, "sent": SENT_WALL,
            "recorded": {"messages": 25, "per_key": PER_KEY_WALL}},
    "launcher": []}
EXPECTED: dict[str, Any] = {
    "outcome": "complete", "reason": "every cell scanned", "verdict": "complete", "degraded": [],
    "deterministic": True, "nondeterminism": [],
    "sim_time_s": 20.0,
    "allocator": "balanced",
    "coverage": {"area_fraction": 8 / 11, "free_area_m2": 11.0, "seen_area_m2": 8.0,
                 "overlap_area_m2": 1.0, "cells_total": 4, "cells_scanned": 3,
                 "cells_unreachable": 1, "unreachable": {"[1, 0]": "inside obstacles"}},
    "coverage_time_s": 5.5, "lower_bound_s": 2.8, "coverage_over_lower_bound": 1.965,
    "persons": [
        {"id": 1, "true_position": [3.4, 3.4], "status": "delivered", "found_at_s": 6.0,
         "found_by": "d2", "position_error_m": 0.1, "dispatched_at_s": 7.0,
         "delivered_at_s": 11.0, "rescuer": "r1", "reason": "", "package_landed": True,
         "package_distance_m": 0.224, "rescue_path_m": 3.146, "rescue_planned_m": 3.05,
         "optimal_path_m": 2.902, "flown_over_optimal": 1.084},
        {"id": 2, "true_position": [0.5, 0.5], "status": "not found"},
        {"id": 3, "true_position": [0.5, 2.5], "status": "not served", "found_at_s": 9.0,
         "found_by": "d1", "position_error_m": 0.1, "dispatched_at_s": None,
         "delivered_at_s": None, "rescuer": None, "reason": ""},
    ],
    "rescue_order": [1],
    "collisions": 1,
    "contacts": {"tree": 1, "drone": 0, "person": 0, "ground": 0},
    "separation": SEPARATION,
    "min_trunk_clearance_m": 0.1,
    "drones": [
        {"id": "d1", "role": "scout", "distance_m": 10.0, "cells_scanned": 2, "collisions": 0,
         "min_clearance_m": 0.8},
        {"id": "d2", "role": "scout", "distance_m": 12.5, "cells_scanned": 1, "collisions": 1,
         "min_clearance_m": 0.1},
        {"id": "r1", "role": "rescue", "distance_m": 4.0, "cells_scanned": None,
         "collisions": 0, "min_clearance_m": 1.2},
    ],
    "map": {"occupied_cells": 2, "trunks_hit": 2, "precision": 0.5, "recall": 0.5},
    "planning": {"calls": 5, "legs": 8, "replans": 3, "unreachable": 1},
    "bus": {"dropped": DROPPED, "sent": SENT,
            "recorded": {"file": "recording.mcap", "messages": 54, "per_key": PER_KEY},
            "missing": {}},
    "layout": {"layout": "peer", "security": "none: every process on loopback trusts the bus"},
    "degradation": NOTHING_DEGRADED,
    "timing": TIMING,
}


def test_the_hand_worked_numbers_hold() -> None:
    assert round(FLOWN, 3) == 3.146 and round(OPTIMAL, 3) == 2.902
    assert round(FLOWN / OPTIMAL, 4) == 1.084
    assert round(math.hypot(0.1, 0.2), 3) == 0.224


def test_report_json_holds_every_number_worked_out_by_hand(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]
                                                            ) -> None:
    write_run(tmp_path)
    returned = write_report(tmp_path, 8.004)  # 20 s / 8.004 s = 2.4988 -> 2.5 (unrounded wall)
    written = json.loads((tmp_path / "report.json").read_text())
    assert written == EXPECTED
    assert returned == EXPECTED
    assert list(written) == list(EXPECTED)  # the README's order of the fields
    assert capsys.readouterr().out == (
        "launcher: map recall 0.500, precision 0.500, collisions 1, coverage 72.7 % of the "
        f"reachable area in 5.50 s sim (2.5x real time); report in {tmp_path / 'report.json'}\n")


def test_a_goto_run_has_no_mission_fields(tmp_path: Path) -> None:
    write_run(tmp_path)
    (tmp_path / "coordinator_results.json").write_text(json.dumps({}))
    report = evaluate_run(tmp_path)
    assert list(report) == ["sim_time_s", "collisions", "contacts", "separation",
                            "min_trunk_clearance_m", "drones", "map", "planning", "bus", "layout",
                            "degraded", "deterministic", "nondeterminism", "degradation",
                            "timing"]
    assert report["degraded"] == [] and report["degradation"] == NOTHING_DEGRADED
    assert [d["role"] for d in report["drones"]] == ["scout", "scout", "scout"]
    assert [d["cells_scanned"] for d in report["drones"]] == [None, None, None]
    assert report["map"] == EXPECTED["map"] and report["planning"] == EXPECTED["planning"]


def test_a_missing_file_means_no_report(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    write_run(tmp_path)
    (tmp_path / "coverage.npz").unlink()
    assert write_report(tmp_path, 1.0) is None
    assert not (tmp_path / "report.json").exists()
    assert "launcher: no evaluation: " in capsys.readouterr().err


def test_an_aborted_report_without_a_recording(tmp_path: Path) -> None:
    report = write_aborted_report(tmp_path, "the world process failed: exit status 1", 3.456)
    assert report == {"outcome": "aborted", "reason": "the world process failed: exit status 1",
                      "verdict": "aborted", "degraded": [], "deterministic": True,
                      "nondeterminism": [], "degradation": NOTHING_DEGRADED,
                      "timing": {"wall_time_s": 3.46, "launcher": []}}
    assert json.loads((tmp_path / "report.json").read_text()) == report


def test_rewriting_keeps_the_wall_time_and_writes_figures_and_summary(tmp_path: Path) -> None:
    write_run(tmp_path)
    old = {**EXPECTED, "timing": {**TIMING, "real_time_factor": 2.49}}  # as the launcher had it
    (tmp_path / "report.json").write_text(json.dumps(old))
    assert main([str(tmp_path)]) == 0
    assert json.loads((tmp_path / "report.json").read_text()) == old
    for name in ("fig1_map_paths.png", "fig2_rrt_tree.png", "coverage_time.png",
                 "rescue_path.png", "summary.md"):
        assert (tmp_path / name).stat().st_size > 0


def test_rewriting_an_aborted_run_keeps_it_aborted(tmp_path: Path) -> None:
    write_run(tmp_path)
    old = {"outcome": "aborted", "reason": "the world process failed", "verdict": "aborted",
           "degraded": [], "deterministic": True, "nondeterminism": [],
           "degradation": NOTHING_DEGRADED, "timing": {"wall_time_s": 2.5, "launcher": []}}
    (tmp_path / "report.json").write_text(json.dumps(old))
    assert main([str(tmp_path)]) == 0
    assert json.loads((tmp_path / "report.json").read_text()) == old
    assert not (tmp_path / "summary.md").exists()


def test_not_a_run_directory_exits_2(tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path / "nowhere")]) == 2
    assert "no such directory" in capsys.readouterr().err
    (tmp_path / "map.npz").write_bytes(b"")
    assert main([str(tmp_path)]) == 2
    assert capsys.readouterr().err.endswith(
        "is not a finished run directory: no ground_truth.json, world_results.json, "
        "coordinator_results.json\n")
    with pytest.raises(SystemExit) as exc:
        main([])
    assert exc.value.code == 2


def run_module(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "scripts.analysis.report", *args],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)


def test_the_module_writes_the_report_of_a_run_directory(tmp_path: Path) -> None:
    write_run(tmp_path)
    done = run_module(str(tmp_path))
    assert done.returncode == 0, done.stderr
    report = json.loads((tmp_path / "report.json").read_text())
    unknown = {k: v for k, v in TIMING.items() if k not in ("wall_time_s", "real_time_factor")}
    assert report == {**EXPECTED, "timing": unknown}  # no wall time known
    assert "report: map recall 0.500" in done.stdout
    assert "report: 4 figures and " in done.stdout and (tmp_path / "summary.md").exists()


def test_the_module_exits_2_on_a_missing_directory(tmp_path: Path) -> None:
    done = run_module(str(tmp_path / "nowhere"))
    assert done.returncode == 2
    assert "report: error: " in done.stderr and "nowhere" in done.stderr


# ---- a degraded run: the same run directory, but on the way d2 went silent and came back,
# d3 was killed (its cells re-split), r1 was lost and d1 stood in for it, and the launcher had
# to stop agent-d2 at the end. Every one of these must reach report.json and summary.md.

LOSSES = [
    {"drone": "d2", "role": "scout", "lost_at_s": 4.0, "reason": "silent past the world's bound",
     "cells_left": 0, "resplit": {}, "rejoined_at_s": 6.5},
    {"drone": "d3", "role": "scout", "lost_at_s": 8.0, "reason": "token withdrawn",
     "cells_left": 2, "resplit": {"d1": 1, "d2": 1}, "rejoined_at_s": None},
    {"drone": "r1", "role": "rescue", "lost_at_s": 8.5, "reason": "token withdrawn",
     "cells_left": 0, "resplit": {}, "rejoined_at_s": None},
]
ROLE_CHANGES = [{"drone": "d1", "from": "scout", "to": "rescue", "at_s": 9.0,
                 "in_place_of": "r1", "back_at_s": 12.0}]
LAUNCHER_EVENTS = [
    {"process": "agent-d3", "role": "agent", "id": "d3", "what": "died",
     "detail": "exit status -9 (killed)", "exit": -9, "wall_s": 3.1},
    {"process": "agent-d2", "role": "agent", "id": "d2", "what": "stopped",
     "detail": "the mission was over but it had not exited 5 s later", "exit": -15,
     "wall_s": 12.0},
]
WORLD_EVENTS = [  # sim time, kind, drone, detail; d3's silence and failsafe come first in
    (7.9, "agent_silent", "d3", "no command for 0.5 s"),  # the recording, d2's first in time
    (8.1, "failsafe", "d3", "hold, descend, motors off"),
    (3.5, "agent_silent", "d2", "no command for 0.5 s"),
    (6.0, "agent_back", "d2", ""),
    (15.0, "failsafe_landed", "d3", ""),
    (1.0, "collision", "d1", "not a bound"),
]


def write_degraded_run(run_dir: Path) -> None:
    """``write_run`` with the degradation above: the coordinator's record, the world's count
    and events (in a recording), the launcher's record, every process that ran, and d3's
    results missing (it was killed)."""
    from dataclasses import replace

    from common.codec import encode
    from common.config import load_config
    from common.keys import Keys
    from common.messages import WorldEvent
    from coordinator.recorder import mission_metadata
    from coordinator.recording import RecordingWriter

    write_run(run_dir)
    coord = json.loads((run_dir / "coordinator_results.json").read_text())
    coord["degradation"] = {"losses": LOSSES, "role_changes": ROLE_CHANGES,
                            "invalid_presence": 1}
    (run_dir / "coordinator_results.json").write_text(json.dumps(coord))
    world = json.loads((run_dir / "world_results.json").read_text())
    world["silences"] = 2
    (run_dir / "world_results.json").write_text(json.dumps(world))
    (run_dir / "recorder_results.json").write_text(json.dumps(
        {"messages": 50, "per_key": PER_KEY}))
    (run_dir / "launcher.json").write_text(json.dumps({"events": LAUNCHER_EVENTS}))
    processes = [{"role": role, "id": node} for role, node in (
        ("recorder", "recorder"), ("world", "world"), ("coordinator", "coordinator"),
        ("agent", "d1"), ("agent", "d2"), ("agent", "d3"), ("agent", "r1"),
        ("dashboard", "dashboard"))]
    (run_dir / "processes.json").write_text(json.dumps(processes))
    cfg = replace(load_config(), name="deg")
    writer = RecordingWriter(run_dir / "recording.mcap", mission_metadata(cfg))
    for t, kind, drone, detail in WORLD_EVENTS:
        writer.write(Keys("deg").world_event,
                     encode(WorldEvent("world", round(t * 48), t, kind, drone, detail)), t, 0)
    writer.close()


DEGRADED = [
    "scout d2 lost at 4.0 s (silent past the world's bound); rejoined at 6.5 s",
    "scout d3 lost at 8.0 s (token withdrawn); its 2 cells left re-split, the scouts then "
    "holding d1 1, d2 1; never rejoined",
    "rescue drone r1 lost at 8.5 s (token withdrawn); never rejoined",
    "d1 changed from scout to rescue at 9.0 s in place of r1; back to scout at 12.0 s",
    "the world's bound on d2's commands (0.5 s wall) fired at 3.5 s; its agent answered "
    "again at 6.0 s",
    "the world's bound on d3's commands (0.5 s wall) fired at 7.9 s; its agent never "
    "answered again",
    "d3 flew the world's failsafe from 8.1 s, landed at 15.0 s",
    "1 liveliness token of no identity of the mission ignored by the coordinator",
    "the launcher: agent-d3 died: exit status -9 (killed)",
    "the launcher: agent-d2 stopped: the mission was over but it had not exited 5 s later",
    "bus: no message counts of agent_d3 (no agent_d3.json: agent-d3 died: exit status -9 "
    "(killed))",
    "bus: the recording holds 50 of the 54 messages sent",
]
NONDETERMINISM = [  # the bounds that fired (from the recording), the launcher's events, the
    # recording short of messages: in that order
    {"process": "world", "sim_time_s": 3.5, "why": DEGRADED[4]},
    {"process": "world", "sim_time_s": 7.9, "why": DEGRADED[5]},
    {"process": "agent-d3", "sim_time_s": None,
     "why": "the launcher: agent-d3 died: exit status -9 (killed)"},
    {"process": "agent-d2", "sim_time_s": None, "why": DEGRADED[9]},
    {"process": "recorder", "sim_time_s": None,
     "why": "the recording holds 4 messages fewer than were sent (the recorder missed them)"},
]
VERDICT = ("complete, degraded: 3 drone losses (d2, d3, r1), rejoined: d2; d1 stood in as "
           "rescue for r1; the world's command bound fired 2x (d2, d3); failsafe: d3; died: "
           "agent-d3; stopped by the launcher: agent-d2; 1 invalid liveliness token; no "
           "message counts of agent_d3; the recording is short of 4 messages")


def test_a_degraded_run_names_every_loss_rejoin_bound_and_stop(tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str]
                                                               ) -> None:
    from scripts.analysis.report import write_figures_and_summary

    write_degraded_run(tmp_path)
    report = write_report(tmp_path, 8.0)
    assert report is not None
    assert report["outcome"] == "complete"  # the outcome stays as the coordinator said it
    assert report["verdict"] == VERDICT
    assert report["degraded"] == DEGRADED
    assert list(report)[:6] == ["outcome", "reason", "verdict", "degraded", "deterministic",
                                "nondeterminism"]
    assert list(report)[-2:] == ["degradation", "timing"]
    assert report["deterministic"] is False and report["nondeterminism"] == NONDETERMINISM
    assert report["degradation"] == {
        "losses": LOSSES, "role_changes": ROLE_CHANGES, "invalid_presence": 1,
        "silences": [{"drone": "d2", "silent_at_s": 3.5, "back_at_s": 6.0,
                      "detail": "no command for 0.5 s"},
                     {"drone": "d3", "silent_at_s": 7.9, "back_at_s": None,
                      "detail": "no command for 0.5 s"}],
        "failsafes": [{"drone": "d3", "at_s": 8.1, "landed_at_s": 15.0}],
        "world_silences": 2, "late_frames": None,
        "launcher": [{k: v for k, v in e.items() if k != "wall_s"} for e in LAUNCHER_EVENTS]}
    assert report["timing"]["launcher"] == [  # the launcher's wall times, apart
        {"process": "agent-d3", "what": "died", "wall_s": 3.1},
        {"process": "agent-d2", "what": "stopped", "wall_s": 12.0}]
    assert report["bus"]["missing"] == {
        "agent_d3": "no agent_d3.json: agent-d3 died: exit status -9 (killed)"}
    assert json.loads((tmp_path / "report.json").read_text()) == report
    capsys.readouterr()
    write_figures_and_summary(tmp_path, report)
    err = capsys.readouterr().err.splitlines()
    assert err[0] == f"launcher: warning: mission {VERDICT}"
    assert [line.strip() for line in err[1:]] == DEGRADED
    summary = (tmp_path / "summary.md").read_text()
    assert f"**Verdict: {VERDICT}**" in summary
    section = summary.split("## Degradation\n\n", 1)[1].split("\n\n", 1)[0].splitlines()
    assert section == [f"- {r}" for r in DEGRADED]
    assert "no counts of agent_d3 (no agent_d3.json: agent-d3 died" in summary
    assert (f"\n- Deterministic: no: world at 3.5 s: {DEGRADED[4]}; world at 7.9 s: "
            f"{DEGRADED[5]}; agent-d3: the launcher: agent-d3 died: exit status -9 (killed); "
            "2 more in report.json\n") in summary


def test_an_undegraded_run_says_so_and_prints_no_warning(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    from scripts.analysis.report import write_figures_and_summary

    write_run(tmp_path)
    report = write_report(tmp_path, 8.0)
    assert report is not None and report["verdict"] == "complete"
    capsys.readouterr()
    write_figures_and_summary(tmp_path, report)
    assert "warning" not in capsys.readouterr().err
    summary = (tmp_path / "summary.md").read_text()
    assert "**Verdict: complete**: no drone lost, no wall-clock bound fired" in summary
    assert "\n- Deterministic: yes (the same configuration and seed give the same report " \
           "apart from `timing`)\n" in summary
    assert "- Time: 20.0 s sim in 8.0 s wall (2.50x real time)\n" in summary
    assert "- Planning: 5 RRT* calls (median 3.0 ms, p95 8.8 ms CPU)" in summary
    assert "## Degradation" not in summary


def test_an_aborted_report_lists_what_degraded_the_mission_before(tmp_path: Path) -> None:
    write_degraded_run(tmp_path)
    report = write_aborted_report(tmp_path, "the world process failed", 2.0)
    assert report["verdict"].startswith("aborted, degraded: 3 drone losses (d2, d3, r1)")
    assert report["degraded"] == [r for r in DEGRADED if not r.startswith("bus: ")]
    assert report["degradation"]["silences"][1]["drone"] == "d3"
    assert report["nondeterminism"] == NONDETERMINISM and not report["deterministic"]
    assert report["timing"] == {"wall_time_s": 2.0, "launcher": [
        {"process": "agent-d3", "what": "died", "wall_s": 3.1},
        {"process": "agent-d2", "what": "stopped", "wall_s": 12.0}]}
    assert "sim_time_s" not in report  # the recording holds no mission status


def test_old_run_directories_have_no_degradation_record(tmp_path: Path) -> None:
    write_run(tmp_path)  # no "degradation", no silences count, no recording, no launcher.json
    report = evaluate_run(tmp_path)
    assert report["verdict"] == "complete" and report["degradation"] == NOTHING_DEGRADED


def test_a_run_the_coordinator_ended_aborted_is_rewritten_in_full(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write_run(tmp_path)
    coord = json.loads((tmp_path / "coordinator_results.json").read_text())
    coord["mission"].update(outcome="aborted", reason="every scout lost, 1 cells left",
                            coverage_time_s=None)
    (tmp_path / "coordinator_results.json").write_text(json.dumps(coord))
    first = write_report(tmp_path, 8.0)
    assert first is not None and first["outcome"] == "aborted" and "map" in first
    assert "coverage 72.7 % of the reachable area (3 of 4 cells scanned)" in \
        capsys.readouterr().out  # no coverage time to give
    assert main([str(tmp_path)]) == 0  # not cut down to the launcher's short aborted report
    again = json.loads((tmp_path / "report.json").read_text())
    assert again == first and again["timing"]["wall_time_s"] == 8.0
    assert (tmp_path / "summary.md").exists()


def test_a_contact_between_two_drones_counts_once_apart_from_trunk_contacts() -> None:
    world = {"drones": {
        "d1": {"collisions": [{"sim_time_s": 3.0, "with": "drone r1"},
                              {"sim_time_s": 7.0, "with": "tree"}], "min_clearance_m": 0.2},
        "r1": {"collisions": [{"sim_time_s": 3.0, "with": "drone d1"},
                              {"sim_time_s": 9.0, "with": "ground"}], "min_clearance_m": None},
        "d2": {"collisions": [{"sim_time_s": 9.5, "with": "drone r1"}],
               "min_clearance_m": 0.4}}}
    out = safety_figures(world)
    assert out["contacts"] == {"tree": 1, "drone": 2, "person": 0, "ground": 1}
    assert out["min_trunk_clearance_m"] == 0.2 and out["separation"] is None


def test_paced_frames_flown_without_their_own_command_make_the_run_degraded(tmp_path: Path
                                                                           ) -> None:
    from scripts.analysis.degradation import degradation, verdict

    section, reasons = degradation(tmp_path, None, {"late_frames": 3}, None)
    assert section["late_frames"] == 3
    assert reasons == ["3 paced frames flown without the agent's command of that frame (it "
                       "missed the frame's slot of wall time; the world flew its earlier "
                       "command's reference)"]
    assert verdict("complete", reasons, section) == "complete, degraded: 3 late paced frames"
    section, reasons = degradation(tmp_path, None, {"late_frames": 0}, None)
    assert reasons == [] and verdict("complete", reasons, section) == "complete"

