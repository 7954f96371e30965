"""The coordinator's recoverable state: one dataclass the journal snapshots, the log replayed
onto it; and what the coordinator reports from it."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

from common.config import load_config
from common.messages import AgentStatus, ObstacleReport, PersonReport
from coordinator.journal import Journal
from coordinator.reporting import coordinator_results, mission_record, mission_status
from coordinator.state import CoordinatorState, JournalError, recover_state

CFG = load_config(None, {"drones": 1, "rescuers": 0, "forest.width_m": 12.0,
                         "forest.height_m": 12.0})


def report(t: float, y: float = 6.0) -> ObstacleReport:
    ends = np.array([[6.0, y], [3.0, 8.0]], "<f4").tobytes()
    return ObstacleReport("d1", round(48 * t), t, (3.0, 4.0, 3.0), ends, bytes([1, 0]))


def test_merging_moves_the_counts_and_the_clock_and_an_update_takes_the_changes() -> None:
    s = CoordinatorState.new(CFG, now=50.0)
    s.merge(report(1.0), now=51.0)
    assert s.reports["d1"] == 1 and s.last_report == {"d1": 1.0}
    assert (s.sim_time, s.ticked_at) == (1.0, 51.0)
    s.tick(0.5, now=52.0)  # an older time moves nothing
    assert (s.sim_time, s.ticked_at) == (1.0, 51.0)
    assert s.mission_time(now=53.0).wall_since_s == 2.0
    update = s.map.take_update(s.sim_time)
    assert update is not None and update.seq == s.map.seq == 1
    assert s.map.take_update(s.sim_time) is None  # nothing changed since
    assert s.map.update_bytes == len(update.cells) + len(update.states)


def test_a_pickled_map_rebuilds_what_its_replicas_lack() -> None:
    s = CoordinatorState.new(CFG, now=0.0)
    s.merge(report(1.0), now=0.0)
    again = pickle.loads(pickle.dumps(s.map))
    assert "dirty" not in s.map.__getstate__()
    assert np.array_equal(again.dirty, again.grid.states() != again.published)
    assert again.dirty.any() and again.take_update(1.0) is not None


def test_the_journal_gives_back_the_state_with_its_log_replayed(tmp_path: Path) -> None:
    s = CoordinatorState.new(CFG, now=100.0)
    s.dispatcher.start(0.0, ["d1"])
    s.dispatcher.take_outbox()
    j = Journal(tmp_path)
    j.snapshot(s)
    s.merge(report(1.0), now=101.0)
    j.append("report", report(1.0))
    update = s.map.take_update(s.sim_time)
    j.append("update", update)
    (track,) = s.dispatcher.tracks.values()
    s.dispatcher.on_status(AgentStatus("d1", 96, 2.0, "flying", (0.0, 0.0, 3.0), False, "",
                                       track.assignment, 2, (), 0), 2.0)
    s.dispatcher.on_person(PersonReport("d1", 96, 2.0, (7.5, 7.5, 0.2)), 2.0)
    j.append("mission", s.dispatcher)
    s.merge(report(2.0, y=9.0), now=102.0)  # merged, not yet published
    j.append("report", report(2.0, y=9.0))
    j.commit()

    fresh = CoordinatorState.new(CFG, now=200.0)
    got, counts = recover_state(tmp_path, fresh, now=200.0)
    assert counts == {"snapshot": 1, "report": 2, "update": 1, "mission": 1}
    assert np.array_equal(got.map.grid.hits, s.map.grid.hits)
    assert np.array_equal(got.map.grid.misses, s.map.grid.misses)
    assert np.array_equal(got.map.published, s.map.published) and got.map.seq == 1
    assert np.array_equal(got.map.dirty, got.map.grid.states() != got.map.published)
    assert got.map.dirty.any()  # the second report's cells: the replicas lack them
    assert (got.sim_time, got.reports, got.last_report) == (2.0, s.reports, s.last_report)
    assert got.ticked_at == 100.0  # the snapshot's: the wall time since bounds the sim's run
    assert got.coverage is got.dispatcher.coverage
    assert [p.record() for p in got.dispatcher.persons] == \
        [p.record() for p in s.dispatcher.persons]
    assert np.array_equal(got.coverage.status, s.coverage.status)
    assert got.dispatcher.version == s.dispatcher.version


def test_a_snapshot_from_a_later_clock_is_bounded_by_now(tmp_path: Path) -> None:
    Journal(tmp_path).snapshot(CoordinatorState.new(CFG, now=1e6))  # e.g. before a reboot
    got, counts = recover_state(tmp_path, CoordinatorState.new(CFG, now=5.0), now=5.0)
    assert got.ticked_at == 5.0 and counts == {"snapshot": 1}


def test_an_empty_journal_recovers_the_fresh_state(tmp_path: Path) -> None:
    fresh = CoordinatorState.new(CFG, now=5.0)
    got, counts = recover_state(tmp_path, fresh, now=5.0)
    assert got is fresh and counts == {"snapshot": 0}


def test_a_journal_of_something_else_is_refused(tmp_path: Path) -> None:
    Journal(tmp_path).snapshot({"not": "a state"})
    with pytest.raises(JournalError, match="dict"):
        recover_state(tmp_path, CoordinatorState.new(CFG, now=0.0), now=0.0)
    j = Journal(tmp_path / "other")
    j.snapshot(CoordinatorState.new(CFG, now=0.0))
    j.append("report", "not a report")
    j.commit()
    with pytest.raises(JournalError, match="'report' record"):
        recover_state(tmp_path / "other", CoordinatorState.new(CFG, now=0.0), now=0.0)


def test_the_results_and_the_mission_record_keep_their_fields() -> None:
    s = CoordinatorState.new(CFG, now=0.0)
    s.dispatcher.start(0.0, ["d1"])
    status = mission_status(s.dispatcher, 1.5, dropped=3)
    assert (status.sim_time, status.phase, status.cells_total, status.dropped) == \
        (1.5, "scanning", 16, 3)
    record = mission_record(CFG, s.dispatcher)
    assert record["outcome"] == "aborted" and record["reason"] == "stopped in phase scanning"
    assert set(record) == {"outcome", "reason", "allocator", "coverage_time_s", "cell_m",
                           "speed_mps", "inflation_m", "rescue_arrive_m", "grid", "cells_total",
                           "cells_scanned", "cells_unreachable", "unreachable", "persons",
                           "rescue_order", "rescuers", "taken_over", "drones"}
    out = coordinator_results(s, [0.002, 0.001, 0.003], {"status": 1}, {"k": 2}, 7,
                              {"snapshot": 1}, record)
    assert set(out) == {"sim_time_s", "reports", "map_updates", "map_update_bytes",
                        "merge_ms_median", "bus_dropped", "bus_sent", "journal", "degradation",
                        "mission"}
    assert out["degradation"] == {"losses": [], "role_changes": [], "invalid_presence": 0}
    assert out["merge_ms_median"] == pytest.approx(2.0)
    assert out["journal"] == {"records": 7, "recovered": {"snapshot": 1}}
    assert "mission" not in coordinator_results(s, [], {}, {}, 0, {}, None)
