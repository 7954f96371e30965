"""End to end: scripts/run_swarm.sh starts the world and agents as real processes."""

from __future__ import annotations

import json
import os
import re
import signal
import time

import pytest

from tests.integration.conftest import KILLED_AFTER_CELLS, PERSON_AT, SMALL, SMALL_CELLS
from tests.integration.missions import (  # noqa: F401  (cells_scanned: other tests take it here)
    cells_scanned,
    launch,
    pid_alive,
    process_pid,
    wait_for,
)

pytestmark = pytest.mark.slow
NO_TREES = ("--set", "forest.trees=0")  # the goto flight flies straight: nothing to plan around
# one scout over 4 cells, no person: a paced mission of some 20 s
PACED = ("--drones", "1", "--set", "forest.width_m=6", "--set", "forest.height_m=6",
         "--set", "forest.trees=4", "--set", "forest.persons=0", "--set", "rescuers=0")


def test_one_drone_flies_to_its_target_and_the_launcher_exits_0(repo_root, tmp_path,
                                                                   mission) -> None:
    proc = launch(repo_root, "--drones", "1", "--goto", "5,5,2", "--no-dashboard", *NO_TREES,
                  "--no-figures", "--mission", mission, "--run-dir", str(tmp_path))
    out, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, err
    assert "mission complete" in out
    assert not list(tmp_path.glob("*.png")) and not (tmp_path / "summary.md").exists()
    roles = {(p["role"], p["id"]) for p in json.loads((tmp_path / "processes.json").read_text())}
    assert roles == {("recorder", "recorder"), ("world", "world"),
                     ("coordinator", "coordinator"), ("agent", "d1")}
    assert "landed" in (tmp_path / "agent-d1.log").read_text()
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["collisions"] == 0 and report["map"]["occupied_cells"] == 0  # no trees


def test_a_flight_that_cannot_finish_in_time_fails_naming_the_cause(repo_root, tmp_path,
                                                                    mission) -> None:
    proc = launch(repo_root, "--drones", "1", "--goto", "5,5,2", "--time-limit", "3",
                  "--no-dashboard", *NO_TREES,
                  "--mission", mission, "--run-dir", str(tmp_path))
    _, err = proc.communicate(timeout=240)
    assert proc.returncode == 3
    assert "agent-d1 failed" in err and "sim-time limit" in err


@pytest.mark.parametrize("sig, delay", [(signal.SIGTERM, 0.5)])  # SIGINT: test_operator_view
def test_a_signal_stops_every_process_it_started(repo_root, tmp_path, mission, sig,
                                                 delay) -> None:
    proc = launch(repo_root, "--drones", "2", "--goto", "20,20,2", "--no-dashboard",
                  "--mission", mission, "--run-dir", str(tmp_path))
    manifest = tmp_path / "processes.json"
    wait_for(lambda: manifest.exists() and len(json.loads(manifest.read_text())) == 5, 60,
             "every process to start")
    time.sleep(delay)  # at different moments of the mission: start-up, flight
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    pids = [p["pid"] for p in json.loads(manifest.read_text())]
    assert not [pid for pid in pids if pid_alive(pid)]


def test_two_scouts_scan_a_small_forest_completely_and_come_home(small_run) -> None:
    """...and the person lying at a known spot is found, served and relief lands on them."""
    tmp_path, proc = small_run
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "mission complete" in proc.stdout
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["outcome"] == "complete" and report["allocator"] == "balanced"
    assert report["coverage"]["area_fraction"] >= 0.99
    assert report["coverage"]["cells_scanned"] + report["coverage"]["cells_unreachable"] == \
        SMALL_CELLS
    assert report["collisions"] == 0 and not any(report["contacts"].values())
    separation = report["separation"]  # judged at every physics tick, 240 Hz
    assert separation["ticks"] == round(report["sim_time_s"] * 240)
    assert separation["minimum"] is not None and separation["violations"] == 0
    assert 0 < report["min_trunk_clearance_m"] == min(d["min_clearance_m"]
                                                      for d in report["drones"])
    scouts = [d for d in report["drones"] if d["role"] == "scout"]
    assert {d["id"] for d in scouts} == {"d1", "d2"}
    assert all(d["distance_m"] > 20 and d["cells_scanned"] > 0 for d in scouts)
    (person,) = report["persons"]
    assert person["true_position"] == [13.5, 10.5] and person["status"] == "delivered"
    assert person["found_by"] in ("d1", "d2") and person["position_error_m"] <= 0.5
    assert person["package_landed"] and person["package_distance_m"] <= 1.0
    assert person["found_at_s"] <= person["dispatched_at_s"] < person["delivered_at_s"]
    assert 0.9 < person["flown_over_optimal"] < 1.1 and person["rescue_planned_m"] > 0
    assert report["coverage_time_s"] >= report["lower_bound_s"] > 0
    assert report["planning"]["legs"] > 0 and report["map"]["recall"] >= 0.99
    for drone in ("d1", "d2"):  # home and landed
        assert f"{drone}: landed" in (tmp_path / f"agent-{drone}.log").read_text()


def run_rescue(repo_root, tmp_path, mission, *args: str) -> dict:
    proc = launch(repo_root, "--no-dashboard", "--no-figures", "--drones", "2", "--set",
                  "forest.width_m=15", "--set", "forest.height_m=15", "--set", "forest.trees=40",
                  *args, "--mission", mission, "--run-dir", str(tmp_path))
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-3000:]
    return json.loads((tmp_path / "report.json").read_text())


def test_a_crowded_airspace_serves_every_person_and_no_drone_comes_near_another(
        repo_root, tmp_path, mission) -> None:
    """The crowded scenario's fleet (5 scouts, 2 rescue drones, 4 persons, the BFS allocator,
    whose tours cross most) over a quarter of the default forest at its density: every
    take-off, climb, delivery and landing waits for clear airspace (issue 17)."""
    report = run_rescue(repo_root, tmp_path, mission, "--scenario", "scenarios/crowded.toml",
                        "--drones", "5", "--set", "forest.trees=50")
    assert report["outcome"] == "complete" and report["allocator"] == "bfs"
    assert len(report["persons"]) == 4 and sorted(report["rescue_order"]) == [1, 2, 3, 4]
    assert all(p["status"] == "delivered" and p["package_distance_m"] <= 1.0
               for p in report["persons"])
    separation = report["separation"]
    assert separation["violations"] == 0 and separation["minimum"] >= 1.0
    assert report["collisions"] == 0 and not any(report["contacts"].values())
    assert report["min_trunk_clearance_m"] >= 0.15
    logs = "".join((tmp_path / f"agent-{d}.log").read_text()
                   for d in ("d1", "d2", "d3", "d4", "d5", "r1", "r2"))
    assert "holding for a clear column" in logs or "stopped short of" in logs


def test_an_enclosed_person_is_reported_unreachable_and_the_mission_completes(
        repo_root, tmp_path, mission) -> None:
    report = run_rescue(repo_root, tmp_path, mission, "--set", "forest.person_x_m=9",
                        "--set", "forest.person_y_m=7", "--set",
                        "forest.enclose_first_person=true")
    assert report["outcome"] == "complete"
    (person,) = report["persons"]
    assert person["status"] == "unreachable" and person["reason"]
    assert person["delivered_at_s"] is None


def test_a_scout_killed_mid_mission_is_replaced_and_the_scan_still_completes(
        scout_killed_run) -> None:
    tmp_path, proc = scout_killed_run  # d2 SIGKILLed once KILLED_AFTER_CELLS were scanned
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "agent-d2 died" in proc.stderr and "killed" in proc.stderr
    log = (tmp_path / "coordinator.log").read_text()
    assert "d2 is gone" in log and "re-split" in log
    assert "failsafe d2" in (tmp_path / "world.log").read_text()  # the world lands it
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["outcome"] == "complete" and report["coverage"]["area_fraction"] >= 0.99
    assert report["coverage"]["cells_scanned"] + report["coverage"]["cells_unreachable"] == \
        SMALL_CELLS
    assert report["coverage"]["cells_scanned"] >= KILLED_AFTER_CELLS


def test_a_stalled_scout_is_worked_around_and_taken_back_when_it_resumes(
        repo_root, tmp_path, mission) -> None:
    proc = launch(repo_root, "--no-dashboard", "--no-figures", *SMALL, "--mission", mission,
                  "--run-dir", str(tmp_path))
    coordinator_log = tmp_path / "coordinator.log"

    def logged(text: str) -> bool:
        return coordinator_log.exists() and text in coordinator_log.read_text()

    def scanning() -> bool:  # some cells scanned, most still ahead (progress every 5 sim s)
        text = coordinator_log.read_text() if coordinator_log.exists() else ""
        done = [int(n) for n in re.findall(rf"(\d+)/{SMALL_CELLS} cells scanned", text)]
        return any(1 <= n <= SMALL_CELLS // 2 for n in done)

    wait_for(scanning, 120, "the scan to get going")
    victim = process_pid(tmp_path, "d2")
    os.kill(victim, signal.SIGSTOP)  # its Zenoh threads stop too, its token stays
    try:
        wait_for(lambda: logged("agent d2 stalled") and logged("re-split"), 60,
                 "the stall to be noticed")
        time.sleep(2.0)
    finally:
        os.kill(victim, signal.SIGCONT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-3000:]
    assert logged("d2 is back")
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["outcome"] == "complete" and report["coverage"]["area_fraction"] >= 0.99
    assert report["deterministic"] is False  # the world's wall-clock bound decided something
    assert any(e["process"] == "world" and "agent d2 silent" in e["why"]
               for e in report["nondeterminism"]), report["nondeterminism"]
    # resumed, it is behind the mission: the statuses and map updates ahead of it are genuine
    assert json.loads((tmp_path / "agent_d2.json").read_text())["bus_dropped"] == {}


def test_with_the_rescue_drone_killed_on_its_way_a_scout_delivers_the_relief(
        repo_root, tmp_path, mission) -> None:
    proc = launch(repo_root, "--no-dashboard", "--no-figures", *SMALL, *PERSON_AT,
                  "--mission", mission, "--run-dir", str(tmp_path))
    coordinator_log = tmp_path / "coordinator.log"
    wait_for(lambda: coordinator_log.exists()
             and "event rescue_dispatched r1" in coordinator_log.read_text(), 180,
             "the rescue drone to be sent")
    victim = process_pid(tmp_path, "r1")
    os.kill(victim, signal.SIGKILL)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-3000:]
    assert "takes the rescue over from r1" in coordinator_log.read_text()
    report = json.loads((tmp_path / "report.json").read_text())
    (person,) = report["persons"]
    assert person["status"] == "delivered" and person["rescuer"] in ("d1", "d2")
    assert person["package_landed"] and person["package_distance_m"] <= 1.0
    assert report["outcome"] == "complete" and report["coverage"]["area_fraction"] >= 0.99


def test_a_paced_mission_ends_when_the_coordinator_says_so(repo_root, tmp_path, mission
                                                          ) -> None:
    """Paced to the wall clock (``--realtime``) the world reads no ticks: the coordinator's
    final status ends it, and every process exits by itself (an agent at the coordinator's
    final tick: the world does not fly on to its frame)."""
    proc = launch(repo_root, "--no-dashboard", "--no-figures", *PACED, "--realtime", "3",
                  "--mission", mission, "--run-dir", str(tmp_path))
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err[-2000:]
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["outcome"] == "complete" and report["collisions"] == 0
    assert report["sim_time_s"] < 40  # stopped at the end, not at sim.max_sim_time_s
    assert "died" not in report["verdict"] and "stopped" not in report["verdict"], report[
        "verdict"]
