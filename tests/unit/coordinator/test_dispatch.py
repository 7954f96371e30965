"""Dispatch: tours for every scout, progress from status, home and land, the mission's end."""

from __future__ import annotations

import pickle
from collections.abc import Callable

import numpy as np
import pytest

from common.config import load_config
from common.grid import CellStatus, GridGeometry
from common.messages import AgentMode, AgentStatus, MissionPhase, PersonReport, Task, TaskKind
from coordinator.balanced import makespan, tour_cost
from coordinator.coverage import Coverage
from coordinator.dispatch import RESEND_S, Dispatcher

HOMES = {"d1": (1.0, 1.0), "d2": (1.6, 1.0), "d3": (1.0, 1.6), "r1": (1.6, 1.6)}


def make(allocator: str = "balanced", **overrides) -> Dispatcher:
    cfg = load_config(overrides={"drones": 3, "rescuers": 0, "forest.width_m": 15.0,
                                 "forest.height_m": 15.0, "coverage.allocator": allocator,
                                 **overrides})
    return Dispatcher(cfg, Coverage.for_mission(cfg), HOMES)


def status(task: Task, progress: int, arrived: bool = False, skipped: tuple[int, ...] = (),
           t: float = 1.0, mode: str = AgentMode.FLYING.value, detail: str = "") -> AgentStatus:
    return AgentStatus(task.drone_id, int(t * 48), t, mode, (0.0, 0.0, 3.0), arrived, detail,
                       task.assignment, progress, skipped, 0)


def started(allocator: str = "balanced", **overrides) -> tuple[Dispatcher, dict[str, Task]]:
    d = make(allocator, **overrides)
    d.start(0.0, ["d1", "d2", "d3"])
    return d, {t.drone_id: t for t in d.take_outbox()}


@pytest.mark.parametrize("allocator", ["balanced", "bfs"])
def test_every_cell_goes_to_exactly_one_scout_each_at_its_own_altitude(allocator: str) -> None:
    d, tasks = started(allocator)
    assert d.phase is MissionPhase.SCANNING and set(tasks) == {"d1", "d2", "d3"}
    cells = np.concatenate([t.cell_array for t in tasks.values()])
    assert sorted(cells.tolist()) == list(range(25))  # 5 x 5 cells, each once
    assert len({t.altitude for t in tasks.values()}) == 3
    for t in tasks.values():
        assert t.kind == TaskKind.SCAN and t.assignment == 1
        assert np.allclose(t.waypoint_array, d.coverage.centres(t.cell_array.tolist()))


def test_progress_marks_cells_scanned_and_skipped_ones_unreachable() -> None:
    d, tasks = started()
    t = tasks["d1"]
    d.on_status(status(t, 3, skipped=(1,), detail="no path"), 5.0)
    cells = t.cell_array.tolist()
    assert d.coverage.status[cells[0]] == CellStatus.SCANNED
    assert d.coverage.status[cells[1]] == CellStatus.UNREACHABLE
    assert d.coverage.reasons[cells[1]] == "no path"
    assert d.tracks["d1"].cells_scanned == 2


def test_a_status_about_an_older_task_moves_nothing() -> None:
    d, tasks = started()
    old = tasks["d1"]
    d.drop_unreachable(0.0)  # nothing changed: no new task
    assert d.take_outbox() == []
    stale = AgentStatus("d1", 48, 1.0, "flying", (0.0, 0.0, 3.0), False, "", 0, 5, (), 0)
    d.on_status(stale, 1.0)
    assert d.coverage.count(CellStatus.SCANNED) == 0 and d.tracks["d1"].assignment == 1
    d.tick(1.0 + RESEND_S + 0.1)  # never acknowledged: sent again, same assignment
    again = d.take_outbox()
    assert {t.drone_id for t in again} == {"d1", "d2", "d3"} and again[0].assignment == 1
    d.on_status(status(old, 0), 3.0)
    d.tick(3.0 + 2 * RESEND_S)
    assert "d1" not in {t.drone_id for t in d.take_outbox()}


def test_a_scout_done_with_its_tour_is_sent_home_and_the_mission_completes_when_all_land(
        ) -> None:
    d, tasks = started()
    report_nearly_done(d, tasks, 9.0)
    for i, (drone, t) in enumerate(tasks.items()):
        d.on_status(status(t, len(t.cell_array), arrived=True, t=10.0 + i), 10.0 + i)
        home = d.take_outbox()
        assert [h.kind for h in home] == [TaskKind.RETURN] and home[0].assignment == 2
        assert np.allclose(home[0].waypoint_array, [HOMES[drone]])
    assert d.coverage.done and d.coverage_time_s == 12.0
    assert d.phase is MissionPhase.RETURNING
    returns = {tr.drone_id: tr for tr in d.tracks.values()}
    for drone, tr in returns.items():
        task = Task("coordinator", drone, tr.assignment, TaskKind.RETURN.value, tr.altitude,
                    np.array([HOMES[drone]], "<f4").tobytes(), b"")
        assert d.phase is not MissionPhase.COMPLETE
        d.on_status(status(task, 1, arrived=True, mode=AgentMode.LANDED.value, t=30.0), 30.0)
    assert d.phase is MissionPhase.COMPLETE


def test_a_scout_done_early_takes_over_part_of_the_longest_tour_left() -> None:
    """d1 is done while d2 has passed half its cells and d3 none: d1 takes over part of the
    longest flight left (counted from the cells last passed), d3's, and the two parts hold
    exactly what d3 had left; d2 is left alone."""
    d, tasks = started()
    d.on_status(status(tasks["d2"], len(tasks["d2"].cell_array) // 2, t=4.0), 4.0)
    left = list(d.tracks["d3"].remaining)
    d.on_status(status(tasks["d1"], len(tasks["d1"].cell_array), arrived=True, t=5.0), 5.0)
    new = {t.drone_id: t for t in d.take_outbox()}
    assert set(new) == {"d1", "d3"} and all(t.kind == TaskKind.SCAN for t in new.values())
    assert new["d1"].assignment == 2 and new["d3"].assignment == 2
    parts = [new[x].cell_array.tolist() for x in ("d1", "d3")]
    assert all(parts) and sorted(parts[0] + parts[1]) == sorted(left)
    assert d.tracks["d2"].assignment == 1
    starts = {"d1": d._position(d.tracks["d1"]), "d3": HOMES["d3"]}
    cell = d.coverage.cell_id
    shared = makespan({x: [cell(c) for c in new[x].cell_array.tolist()] for x in starts},
                      starts, 3.0)
    assert shared <= tour_cost([cell(c) for c in left], HOMES["d3"], 3.0) - 2 * 3.0


def test_a_scout_done_when_the_others_have_little_left_goes_home() -> None:
    d, tasks = started()
    for drone in ("d2", "d3"):  # two cells left each: sharing them saves under 2 cells
        d.on_status(status(tasks[drone], len(tasks[drone].cell_array) - 2, t=4.0), 4.0)
    d.on_status(status(tasks["d1"], len(tasks["d1"].cell_array), arrived=True, t=5.0), 5.0)
    (home,) = d.take_outbox()
    assert home.drone_id == "d1" and home.kind == TaskKind.RETURN


def test_cells_found_unreachable_are_dropped_from_the_tours() -> None:
    d, tasks = started()
    cells = tasks["d2"].cell_array.tolist()
    d.coverage.mark_unreachable(cells[-1], "enclosed by obstacles")
    d.drop_unreachable(2.0)
    (new,) = d.take_outbox()
    assert new.drone_id == "d2" and new.assignment == 2
    assert new.cell_array.tolist() == cells[:-1]


def test_the_time_limit_ends_the_mission_incomplete() -> None:
    d, _ = started()
    d.tick(d.cfg.coverage.time_limit_s + 1)
    assert d.phase is MissionPhase.INCOMPLETE and "25 cells" in d.detail


def report(drone: str, x: float, y: float, t: float) -> PersonReport:
    return PersonReport(drone, int(48 * t), t, (x, y, 0.1))


def report_nearly_done(d: Dispatcher, tasks: dict[str, Task] | list[Task], t: float) -> None:
    """Every scout's status as agents send it each tick: all its cells but the last passed
    (so that, when the first is done, none is seen with a tour left worth taking over)."""
    for task in (tasks.values() if isinstance(tasks, dict) else tasks):
        d.on_status(status(task, len(task.cell_array) - 1, t=t), t)


def finish_scan(d: Dispatcher, tasks: dict[str, Task], t: float) -> None:
    report_nearly_done(d, tasks, t)
    for task in tasks.values():
        d.on_status(status(task, len(task.cell_array), arrived=True, t=t), t)
    for tr in d.tracks.values():
        task = Task("coordinator", tr.drone_id, tr.assignment, TaskKind.RETURN.value,
                    tr.altitude, np.array([tr.home], "<f4").tobytes(), b"")
        d.on_status(status(task, 1, arrived=True, mode=AgentMode.LANDED.value, t=t), t)


def test_a_person_found_brings_the_rescue_drone_and_the_mission_waits_for_relief() -> None:
    d, tasks = started(rescuers=1)
    d.take_outbox()
    for k in range(5):  # the same person, several frames, two scouts
        d.on_person(report("d1" if k % 2 else "d2", 7.0 + 0.02 * k, 4.0, 10.0 + k), 10.0 + k)
    (rescue,) = d.take_outbox()
    assert rescue.drone_id == "r1" and rescue.kind == TaskKind.RESCUE
    assert np.allclose(rescue.waypoint_array, [[7.0, 4.0]], atol=0.01)
    kinds = [e.kind for e in d.take_events()]
    assert kinds == ["person_found", "rescue_dispatched"]
    finish_scan(d, tasks, 40.0)
    assert d.phase is MissionPhase.RETURNING  # a person is still waiting for relief
    d.on_status(status(rescue, 1, arrived=True, t=45.0), 45.0)
    (home,) = [t for t in d.take_outbox() if t.drone_id == "r1"]
    assert home.kind == TaskKind.RETURN and d.persons[0].delivered_at == 45.0
    d.on_status(status(home, 1, arrived=True, mode=AgentMode.LANDED.value, t=60.0), 60.0)
    assert d.phase is MissionPhase.COMPLETE and "1 of 1 persons" in d.detail


def test_persons_are_served_nearest_first_and_an_unreachable_one_is_reported() -> None:
    d, _ = started(rescuers=1)
    d.take_outbox()
    d.on_person(report("d1", 12.0, 12.0, 5.0), 5.0)  # the rescue drone leaves for this one
    d.on_person(report("d2", 3.0, 12.0, 6.0), 6.0)
    d.on_person(report("d3", 11.0, 9.0, 7.0), 7.0)
    first = d.take_outbox()[-1]
    d.on_status(status(first, 1, skipped=(0,), detail="enclosed by trunks", t=9.0), 9.0)
    second = d.take_outbox()[-1]
    assert np.allclose(second.waypoint_array, [[11.0, 9.0]])  # nearest to (12, 12)
    assert d.persons[0].status == "unreachable" and d.persons[0].reason == "enclosed by trunks"
    assert d.rescue_order == [1, 3]
    d.on_status(status(second, 1, arrived=True, t=12.0), 12.0)
    assert d.rescue_order == [1, 3, 2]


def test_a_scout_whose_remaining_cells_all_turn_out_unreachable_goes_home() -> None:
    d, tasks = started()
    for drone in ("d1", "d2"):  # one cell left each: nothing worth taking over
        d.on_status(status(tasks[drone], len(tasks[drone].cell_array) - 1, t=1.5), 1.5)
    for cell in tasks["d3"].cell_array.tolist():
        d.coverage.mark_unreachable(cell, "enclosed by obstacles")
    d.drop_unreachable(2.0)
    (home,) = d.take_outbox()
    assert home.drone_id == "d3" and home.kind == TaskKind.RETURN


def test_a_lost_scouts_cells_are_split_among_the_others_exactly() -> None:
    d, tasks = started()
    d.on_status(status(tasks["d1"], 2, t=5.0), 5.0)
    d.on_status(status(tasks["d2"], 3, t=5.0), 5.0)
    left = {c for tr in d.tracks.values() for c in tr.remaining}
    d.drone_lost("d3", 6.0)
    new = {t.drone_id: t for t in d.take_outbox()}
    assert set(new) == {"d1", "d2"} and all(t.kind == TaskKind.SCAN for t in new.values())
    cells = [c for t in new.values() for c in t.cell_array.tolist()]
    assert sorted(cells) == sorted(left)  # what was left, each cell once
    assert [e.kind for e in d.take_events()] == ["drone_lost"]
    report_nearly_done(d, list(new.values()), 49.0)
    for t in new.values():  # the survivors finish and go home: the mission completes
        d.on_status(status(t, len(t.cell_array), arrived=True, t=50.0), 50.0)
    for tr in d.tracks.values():
        if not tr.lost:
            task = Task("coordinator", tr.drone_id, tr.assignment, TaskKind.RETURN.value,
                        tr.altitude, np.array([tr.home], "<f4").tobytes(), b"")
            d.on_status(status(task, 1, arrived=True, mode=AgentMode.LANDED.value, t=60.0), 60.0)
    assert d.coverage.done and d.phase is MissionPhase.COMPLETE


def test_with_the_rescue_drone_lost_the_nearest_scout_takes_the_person_over() -> None:
    d, tasks = started(rescuers=1)
    d.take_outbox()
    for drone in ("d1", "d2", "d3"):
        d.on_status(status(tasks[drone], 1, t=5.0), 5.0)
    d.on_person(report("d2", 12.0, 12.0, 6.0), 6.0)
    d.take_outbox()
    before = {c for tr in d.tracks.values() for c in tr.remaining}
    d.drone_lost("r1", 8.0)
    out = d.take_outbox()
    rescue = [t for t in out if t.kind == TaskKind.RESCUE]
    assert len(rescue) == 1 and np.allclose(rescue[0].waypoint_array, [[12.0, 12.0]])
    taker = rescue[0].drone_id
    assert d.taken_over == {"r1": taker} and d.persons[0].rescuer == taker
    rescanned = {c for t in out if t.kind == TaskKind.SCAN for c in t.cell_array.tolist()}
    kept = {c for tr in d.tracks.values() for c in tr.remaining}
    assert kept == before and rescanned <= kept  # the taker's cells went to the others
    assert taker not in d.tracks and "drone_lost" in [e.kind for e in d.take_events()]


def test_a_stalled_scout_is_fenced_off_and_joins_anew_when_it_is_back() -> None:
    d, tasks = started()
    d.drone_lost("d2", 5.0)  # stalled: its cells go to the others
    d.take_outbox()
    old = tasks["d2"]
    d.on_status(status(old, 4, t=6.0), 6.0)  # a stale claim on its old tour
    assert d.coverage.count(CellStatus.SCANNED) == 0
    d.drone_back("d2", 7.0)
    new = {t.drone_id: t for t in d.take_outbox()}
    assert "d2" in new and new["d2"].assignment > old.assignment
    cells = [c for t in new.values() for c in t.cell_array.tolist()]
    untouched = [c for drone, t in tasks.items() if drone not in new
                 for c in t.cell_array.tolist()]
    assert sorted(cells + untouched) == list(range(25))  # still every cell exactly once


class Watched:
    """A dispatcher whose every step checks that ``version`` moves exactly when its state does
    (a pickle of it, its outboxes emptied, as the journal holds it)."""

    def __init__(self, d: Dispatcher) -> None:
        self.d, self.sent = d, {}
        self.before = (pickle.dumps(d), d.version)

    def step(self, what: str, call: Callable[[], object]) -> None:
        call()
        self.sent.update({t.drone_id: t for t in self.d.take_outbox()})
        self.d.take_events()
        blob = pickle.dumps(self.d)
        assert (blob != self.before[0]) == (self.d.version != self.before[1]), what
        self.before = (blob, self.d.version)


def test_the_version_moves_exactly_when_the_mission_state_does() -> None:
    w = Watched(make(rescuers=1))
    d, sent, step = w.d, w.sent, w.step
    step("start", lambda: d.start(0.0, ["d1", "d2", "d3"]))
    step("progress", lambda: d.on_status(status(sent["d1"], 2), 1.0))
    step("the same progress again", lambda: d.on_status(status(sent["d1"], 2), 1.1))
    step("a skipped cell", lambda: d.on_status(status(sent["d2"], 1, skipped=(0,)), 1.2))
    step("nothing to resend yet", lambda: d.tick(0.5))
    step("a resend", lambda: d.tick(2.0))
    step("nothing to resend again", lambda: d.tick(2.5))
    step("a person found", lambda: d.on_person(report("d1", 7.0, 4.0, 3.0), 3.0))
    step("seen again", lambda: d.on_person(report("d2", 7.1, 4.0, 3.1), 3.1))
    step("the rescuer under way", lambda: d.on_status(status(sent["r1"], 0, t=4.0), 4.0))
    step("and again", lambda: d.on_status(status(sent["r1"], 0, t=4.1), 4.1))
    step("relief delivered", lambda: d.on_status(status(sent["r1"], 1, True, t=5.0), 5.0))
    fine = GridGeometry(15.0, 15.0, 0.1)
    blocked = np.zeros(fine.shape, bool)
    blocked[65:85, 65:85] = True  # a wall around the centre of cell (2, 2) ...
    blocked[67:83, 67:83] = False  # ... with free ground around it in the cell
    step("a waypoint moved", lambda: d.drop_unreachable(
        6.0, d.coverage.judge_reachability(fine, blocked, (1.0, 1.0))[1]))
    step("judged again", lambda: d.coverage.judge_reachability(fine, blocked, (1.0, 1.0)))
    step("a scout lost", lambda: d.drone_lost("d3", 7.0))
    step("lost again", lambda: d.drone_lost("d3", 7.1))
    step("back", lambda: d.drone_back("d3", 8.0))
    step("the rescuer lost", lambda: d.drone_lost("r1", 9.0))
    for k in range(20):  # every task done, until the mission is
        t = 10.0 + k
        for task in list(sent.values()):
            step(f"{task.drone_id} done at {t}",
                 lambda task=task, t=t: d.on_status(status(task, len(task.waypoint_array),
                                                           True, t=t), t))
        if d.phase.final:
            break
    assert d.phase is MissionPhase.COMPLETE
    step("after the end", lambda: d.tick(1e4))
    step("aborted after the end", lambda: d.abort("late"))


def test_the_version_moves_when_the_mission_ends_by_itself_or_is_aborted() -> None:
    for end in ("time limit", "abort"):
        w = Watched(make())
        w.step("start", lambda w=w: w.d.start(0.0, ["d1", "d2", "d3"]))
        for task in list(w.sent.values()):
            w.step("acknowledged", lambda w=w, task=task: w.d.on_status(status(task, 0), 1.0))
        w.step(end, lambda w=w, end=end: w.d.tick(1e4) if end == "time limit"
               else w.d.abort("the world is gone"))
        assert w.d.phase.final
