"""A drone counted lost that answers again works again, whatever its role; a scout standing in
for a lost rescue drone scans again when nobody needs it; and the degradation record the
coordinator keeps of all that (``coordinator.degradation``), from hand-driven dispatchers."""

from __future__ import annotations

from pathlib import Path

from common.config import load_config
from common.grid import CellStatus
from common.messages import MissionPhase, Task, TaskKind
from coordinator.degradation import ABSENT_AFTER_RESTART, SILENT, TOKEN_WITHDRAWN
from coordinator.dispatch import Dispatcher
from coordinator.journal import Journal
from coordinator.reporting import coordinator_results
from coordinator.state import CoordinatorState, recover_state
from tests.unit.coordinator.test_dispatch import Watched, make, report, started, status


def by_drone(tasks: list[Task]) -> dict[str, Task]:
    return {t.drone_id: t for t in tasks}


def owned(d: Dispatcher) -> list[int]:
    """Every cell on a scout's remaining tour, with repeats."""
    return sorted(c for tr in d.tracks.values() for c in tr.remaining)


def pending(d: Dispatcher) -> list[int]:
    return sorted(d.coverage.pending())


def test_a_scout_lost_then_back_gets_cells_at_once_and_the_loss_is_closed() -> None:
    d, tasks = started()
    for drone in ("d1", "d2", "d3"):
        d.on_status(status(tasks[drone], 1, t=5.0), 5.0)
    d.drone_lost("d2", 6.0, SILENT)
    split = by_drone(d.take_outbox())
    assert "d2" not in split and owned(d) == pending(d)
    d.drone_back("d2", 7.0)
    back = by_drone(d.take_outbox())
    assert back["d2"].kind == TaskKind.SCAN and len(back["d2"].cell_array) > 0
    assert back["d2"].assignment > tasks["d2"].assignment
    assert owned(d) == pending(d)  # every pending cell on exactly one tour
    (loss,) = d.degradation.losses
    assert (loss.drone, loss.role, loss.lost_at_s, loss.reason, loss.rejoined_at_s) == \
        ("d2", "scout", 6.0, SILENT, 7.0)
    assert loss.cells_left == len(tasks["d2"].cell_array) - 1
    assert loss.resplit == {"d1": len(d.tours["d1"][-2]), "d3": len(d.tours["d3"][-2])}
    assert sum(loss.resplit.values()) == len(pending(d))


def test_a_scout_back_after_every_cell_went_elsewhere_is_in_the_next_resplit() -> None:
    d, _ = started()
    d.drone_lost("d2", 3.0)
    d.take_outbox()
    d.coverage.status[:] = CellStatus.SCANNED  # nothing left for it when it is back ...
    pend = d.tracks["d1"].tour[-3:]
    d.coverage.status[pend] = CellStatus.PENDING  # ... but the tail of d1's tour
    d.tracks["d3"].progress = len(d.tracks["d3"].tour)
    d.drone_back("d2", 4.0)
    assert by_drone(d.take_outbox())["d2"].kind in (TaskKind.SCAN, TaskKind.RETURN)
    d.drone_lost("d1", 5.0)  # its cells go to the scouts left, d2 among them
    loss = d.degradation.losses[-1]
    assert set(loss.resplit) == {"d2", "d3"} and sum(loss.resplit.values()) == 3
    assert sorted(c for tr in d.tracks.values() for c in tr.remaining) == sorted(pend)


def stand_in(rescuers: int = 1) -> tuple[Dispatcher, dict[str, Task], Task]:
    """Scanning, the rescue drone lost with nobody waiting, then a person found: the scout
    nearest to them stands in. Returns its rescue task too."""
    d, tasks = started(rescuers=rescuers)
    d.take_outbox()
    for drone in ("d1", "d2", "d3"):
        d.on_status(status(tasks[drone], 1, t=5.0), 5.0)
    d.drone_lost("r1", 6.0)
    assert d.take_outbox() == [] and d.taken_over == {}  # nobody waits: nobody stands in
    d.on_person(report("d2", 12.0, 12.0, 7.0), 7.0)
    out = d.take_outbox()
    (rescue,) = [t for t in out if t.kind == TaskKind.RESCUE]
    assert rescue.drone_id in ("d1", "d2", "d3") and rescue.drone_id not in d.tracks
    assert owned(d) == pending(d)  # the stand-in's cells went to the others
    return d, tasks, rescue


def test_a_scout_standing_in_for_the_rescue_drone_scans_again_when_the_rescue_is_done(
        ) -> None:
    d, _, rescue = stand_in()
    x = rescue.drone_id
    assert d.taken_over == {"r1": x}
    d.on_status(status(rescue, 1, arrived=True, t=20.0), 20.0)
    out = by_drone(d.take_outbox())
    assert d.persons[0].status == "delivered" and x in d.tracks and x not in d.rescuers
    assert out[x].kind == TaskKind.SCAN and len(out[x].cell_array) > 0  # scanning again
    assert owned(d) == pending(d)
    (change,) = d.degradation.role_changes
    assert change.record() == {"drone": x, "from": "scout", "to": "rescue", "at_s": 7.0,
                               "in_place_of": "r1", "back_at_s": 20.0}
    other = next(s for s in ("d1", "d2", "d3") if s != x)
    d.drone_lost(other, 21.0)  # the next re-split counts it in
    assert x in d.degradation.losses[-1].resplit
    assert owned(d) == pending(d)


def test_the_rescue_drone_back_serves_the_next_person_and_the_stand_in_scans_again() -> None:
    d, _, rescue = stand_in()
    x = rescue.drone_id
    d.drone_back("r1", 8.0)  # nobody waits for it: home; the stand-in keeps its person
    (home,) = d.take_outbox()
    assert (home.drone_id, home.kind) == ("r1", TaskKind.RETURN)
    assert d.rescuers[x].kind is TaskKind.RESCUE and d.persons[0].rescuer == x
    d.on_person(report("d1", 3.0, 12.0, 9.0), 9.0)
    (second,) = d.take_outbox()
    assert (second.drone_id, second.kind) == ("r1", TaskKind.RESCUE)
    d.on_status(status(rescue, 1, arrived=True, t=12.0), 12.0)
    out = by_drone(d.take_outbox())
    assert out[x].kind == TaskKind.SCAN and x in d.tracks  # a scout again
    assert d.degradation.role_changes[0].back_at_s == 12.0
    assert d.degradation.losses[0].rejoined_at_s == 8.0
    d.on_status(status(second, 1, arrived=True, t=14.0), 14.0)
    assert by_drone(d.take_outbox())["r1"].kind == TaskKind.RETURN  # r1 stays the rescuer
    assert "r1" in d.rescuers


def test_a_stand_in_lost_and_back_scans_again_and_counts_in_the_next_resplit() -> None:
    """Issue 21: r1 lost, d2 stood in and was lost too, came back and landed with no cells,
    never counted in a re-split, not even when d3 dropped out."""
    d, _, rescue = stand_in()
    x = rescue.drone_id
    d.drone_lost(x, 8.0, SILENT)  # the stand-in, on its way: another scout stands in
    out = d.take_outbox()
    (again,) = [t for t in out if t.kind == TaskKind.RESCUE]
    y = again.drone_id
    assert y not in (x, "r1") and d.persons[0].rescuer == y and d.taken_over == {"r1": x, x: y}
    loss = d.degradation.losses[-1]
    assert (loss.drone, loss.role, loss.reason) == (x, "rescue", SILENT)
    assert set(loss.resplit) == {s for s in d.tracks if not d.tracks[s].lost}
    d.drone_back(x, 9.0)
    back = by_drone(d.take_outbox())
    assert back[x].kind == TaskKind.SCAN and x in d.tracks and not d.tracks[x].lost
    assert d.degradation.open_change(x) is None and loss.rejoined_at_s == 9.0
    z = next(s for s in ("d1", "d2", "d3") if s not in (x, y))
    d.drone_lost(z, 10.0)
    assert d.degradation.losses[-1].resplit.get(x, 0) > 0
    assert owned(d) == pending(d) and d.phase is MissionPhase.SCANNING


def test_a_lone_scout_standing_in_does_not_abort_the_mission_and_scans_again() -> None:
    d = make(drones=1, rescuers=1)
    d.start(0.0, ["d1"])
    (task,) = d.take_outbox()
    d.on_status(status(task, 2, t=5.0), 5.0)
    d.on_person(report("d1", 12.0, 12.0, 6.0), 6.0)
    (to_person,) = d.take_outbox()
    d.drone_lost("r1", 7.0)
    (rescue,) = d.take_outbox()
    assert rescue.drone_id == "d1" and rescue.kind == TaskKind.RESCUE
    assert d.phase is MissionPhase.SCANNING and d.tracks == {}
    assert to_person.drone_id == "r1"
    d.on_status(status(rescue, 1, arrived=True, t=20.0), 20.0)
    (scan,) = d.take_outbox()
    assert scan.drone_id == "d1" and scan.kind == TaskKind.SCAN
    assert sorted(scan.cell_array.tolist()) == pending(d)


def test_a_token_back_undoes_only_a_loss_by_token() -> None:
    d, _ = started()
    d.drone_lost("d1", 3.0, TOKEN_WITHDRAWN)
    d.drone_lost("d2", 3.0, SILENT)
    d.take_outbox()
    d.token_back("d2", 4.0)  # its token never went: it is back when the world hears it
    d.token_back("d1", 4.0)
    d.token_back("d3", 4.0)  # never lost
    assert not d.tracks["d1"].lost and d.tracks["d2"].lost
    assert [x.rejoined_at_s for x in d.degradation.losses] == [4.0, None]


def test_a_loss_event_names_the_role() -> None:
    d, _, rescue = stand_in()
    events = d.take_events()
    lost = [e for e in events if e.kind == "drone_lost"]
    assert lost[0].drone_id == "r1" and lost[0].detail.startswith("rescue drone r1 lost")
    assert TOKEN_WITHDRAWN in lost[0].detail
    d.drone_lost("d1" if rescue.drone_id != "d1" else "d2", 9.0, SILENT)
    (e,) = [e for e in d.take_events() if e.kind == "drone_lost"]
    assert e.detail.startswith("scout ") and SILENT in e.detail and "re-split" in e.detail


def test_the_degradation_record_has_its_schema_exactly() -> None:
    d, _, rescue = stand_in()
    d.note_invalid_presence(3)
    d.on_status(status(rescue, 1, arrived=True, t=20.0), 20.0)
    rec = d.degradation.record()
    assert set(rec) == {"losses", "role_changes", "invalid_presence"}
    assert rec["invalid_presence"] == 3
    (loss,) = rec["losses"]
    assert loss == {"drone": "r1", "role": "rescue", "lost_at_s": 6.0,
                    "reason": TOKEN_WITHDRAWN, "cells_left": 0, "resplit": {},
                    "rejoined_at_s": None}
    (change,) = rec["role_changes"]
    assert set(change) == {"drone", "from", "to", "at_s", "in_place_of", "back_at_s"}
    assert (change["from"], change["to"], change["in_place_of"], change["back_at_s"]) == \
        ("scout", "rescue", "r1", 20.0)
    state = CoordinatorState.new(d.cfg, now=0.0)
    state.dispatcher = d
    out = coordinator_results(state, [], {}, {}, 0, {}, None)
    assert out["degradation"] == rec


def test_the_degradation_record_survives_a_restart(tmp_path: Path) -> None:
    cfg = load_config(overrides={"drones": 3, "rescuers": 1, "forest.width_m": 15.0,
                                 "forest.height_m": 15.0})
    state = CoordinatorState.new(cfg, now=0.0)
    d = state.dispatcher
    journal = Journal(tmp_path)
    journal.snapshot(state)
    d.start(0.0, ["d1", "d2", "d3"])
    d.drone_lost("d3", 2.0, SILENT)
    d.note_invalid_presence(2)
    journal.append("mission", d)
    journal.commit()
    journal.close()
    back, _ = recover_state(tmp_path, CoordinatorState.new(cfg, now=0.0), now=1.0)
    assert back.dispatcher.degradation == d.degradation
    assert back.dispatcher.degradation.record()["invalid_presence"] == 2


def test_the_version_moves_exactly_when_the_degradation_record_does() -> None:
    w = Watched(make(rescuers=1))
    d, sent, step = w.d, w.sent, w.step
    step("start", lambda: d.start(0.0, ["d1", "d2", "d3"]))
    step("invalid presence", lambda: d.note_invalid_presence(1))
    step("the same count", lambda: d.note_invalid_presence(1))
    step("the rescuer lost", lambda: d.drone_lost("r1", 1.0))
    step("a person: a stand-in", lambda: d.on_person(report("d1", 12.0, 12.0, 2.0), 2.0))
    taker = d.taken_over["r1"]
    step("a token back that undoes nothing", lambda: d.token_back("d1", 2.5))
    step("the stand-in delivers", lambda: d.on_status(status(sent[taker], 1, True, t=3.0), 3.0))
    step("a scout lost", lambda: d.drone_lost("d3" if taker != "d3" else "d2", 4.0))
    step("its token back", lambda: d.token_back("d3" if taker != "d3" else "d2", 5.0))
    step("the rescuer back", lambda: d.drone_back("r1", 6.0))
    step("a scout stalled", lambda: d.drone_lost("d1", 7.0, SILENT))
    step("stalled, then killed", lambda: d.drone_lost("d1", 7.5, TOKEN_WITHDRAWN))
    step("killed again", lambda: d.drone_lost("d1", 7.6, TOKEN_WITHDRAWN))
    step("its token back: the world has yet to hear it", lambda: d.token_back("d1", 8.0))
    step("the world hears it", lambda: d.drone_back("d1", 8.5))
    assert not any(tr.lost for tr in [*d.tracks.values(), *d.rescuers.values()])
    assert d.awaited == set()


def test_a_scout_whose_cells_all_went_elsewhere_in_a_resplit_goes_home() -> None:
    d, tasks = started()
    d.coverage.status[:] = CellStatus.SCANNED
    last = tasks["d1"].cell_array.tolist()[-1]
    d.coverage.status[last] = CellStatus.PENDING  # one cell left in all
    d.drone_lost("d3", 5.0)
    out = by_drone(d.take_outbox())
    holders = [tr.drone_id for tr in d.tracks.values() if last in tr.remaining]
    assert len(holders) == 1  # on one tour only
    other = next(s for s in ("d1", "d2") if s not in holders)
    assert out[other].kind == TaskKind.RETURN  # not left flying a tour given to another
    assert d.degradation.losses[0].resplit == {holders[0]: 1, other: 0}


def test_with_every_scout_stalled_the_scan_waits_for_one_to_answer_again() -> None:
    """Under load every scout may miss the world's bound at once: they may answer again."""
    d, _ = started()
    d.drone_lost("d1", 3.0, SILENT)
    d.drone_lost("d2", 3.0, SILENT)
    d.drone_lost("d3", 3.0, SILENT)
    assert d.phase is MissionPhase.SCANNING and d.awaited == {"d1", "d2", "d3"}
    d.take_outbox()
    d.drone_back("d2", 5.0)
    (back,) = d.take_outbox()
    assert back.drone_id == "d2" and sorted(back.cell_array.tolist()) == pending(d)
    assert d.awaited == {"d1", "d3"}


def test_the_scan_is_aborted_once_every_scout_is_lost_for_good() -> None:
    """A token withdrawn may come back (a network cut heals) until the coordinator gives up
    on it; one absent after a restart does not."""
    d, _ = started()
    d.drone_lost("d1", 3.0, TOKEN_WITHDRAWN)
    d.drone_lost("d2", 3.0, SILENT)
    d.drone_lost("d3", 3.0, ABSENT_AFTER_RESTART)
    assert d.phase is MissionPhase.SCANNING and d.awaited == {"d1", "d2"}
    d.drone_lost("d2", 4.0, TOKEN_WITHDRAWN)  # stalled, then its token went
    d.give_up("d1")
    d.give_up("d3")  # never awaited: nothing changes
    assert d.phase is MissionPhase.SCANNING  # d2 may yet come back
    d.give_up("d2")
    assert d.phase is MissionPhase.ABORTED and d.detail == "every scout lost, 25 cells left"
    assert [x.reason for x in d.degradation.losses] == [TOKEN_WITHDRAWN, SILENT,
                                                        ABSENT_AFTER_RESTART]
