"""Issue 21, no agent hangs: every planning and following step is bounded in iterations and CPU
time on a clock it is given, and one that overruns is dropped with the drone holding.

``data/issue21_takeoff_stall.json`` is the step that hung in a real run (a seed-0 mission beside
two CPU hogs): scout d2's first planning step after its take-off, on its map of that moment. It
never returned: ``BlockedGrid.segment_free`` walked a segment from the drone, exactly on the grid
line x = 1.6 m, to a point one ulp west of it, beside a trunk, in steps of 1e-9 cells that
rounding no longer showed in x (fixed in ``common.occupancy``: the walk near obstacles steps
whole cells). The tests below count what that walk does per call (its lines, with a tracer): a
walk past ``WALK_LINES`` fails the test instead of hanging it.
"""

from __future__ import annotations

import json
import logging
import math
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from agents.budget import CHECK_EVERY, Budget, Overrun
from agents.legs import Legs, Mark
from agents.navigator import Navigator, NavState
from common.config import load_config
from common.grid import Cell, GridGeometry
from common.occupancy import BlockedGrid, blocked_from_circles, blocked_grids

CFG = load_config()
CASE = json.loads((Path(__file__).parent / "data" / "issue21_takeoff_stall.json").read_text())
GEOMETRY = GridGeometry(CASE["width_m"], CASE["height_m"], CASE["resolution_m"])
WALK_LINES = 100_000  # lines of one segment_free call: a walk across the whole map needs ~50,000
DT = 1 / 48


class Stalled(Exception):
    """A segment_free call ran past ``WALK_LINES`` lines."""


@contextmanager
def bounded_walks() -> Iterator[None]:
    """Every ``BlockedGrid.segment_free`` call in the block raises ``Stalled`` past
    ``WALK_LINES`` lines (counted by a tracer: an iteration count, not a time)."""
    code = BlockedGrid.segment_free.__code__
    lines = [0]  # of the current call

    def walk(frame, event, _arg):
        if event == "line":
            lines[0] += 1
            if lines[0] > WALK_LINES:
                raise Stalled(f"segment_free from {frame.f_locals.get('ax')}, "
                              f"{frame.f_locals.get('ay')} [cells]")
        return walk

    def calls(frame, event, _arg):
        if frame.f_code is not code:
            return None
        lines[0] = 0
        return walk

    before = sys.gettrace()
    sys.settrace(calls)
    try:
        yield
    finally:
        sys.settrace(before)


def case_grids() -> tuple[BlockedGrid, BlockedGrid]:
    """The map of the case inflated like the agent does: the grid paths are checked on, the
    one they are planned on."""
    states = np.full(GEOMETRY.size, Cell.UNKNOWN, np.uint8)
    states[CASE["occupied"]] = Cell.OCCUPIED
    inflation = CFG.planning.inflation_m
    check, plan = blocked_grids(GEOMETRY, states, (inflation, inflation + CFG.planning.slack_m))
    return check, plan


def scout(cpu: Callable[[], float] | None = None) -> Navigator:
    """Scout d2 of the case as its flight made it at the end of the take-off."""
    extra = {} if cpu is None else {"cpu": cpu}
    nav = Navigator([tuple(g) for g in CASE["goals"]], CASE["altitude_m"], CFG.planning,
                    CFG.coverage.speed_mps, CFG.coverage.accel_mps2, CFG.flight.arrive_radius_m,
                    np.random.default_rng(CASE["seed"]), CASE["pass_radius_m"], **extra)
    nav.update_map(*case_grids())
    return nav


class Ticking:
    """A CPU clock that moves ``step`` [s] at every reading."""

    def __init__(self, step: float) -> None:
        self.now, self.step, self.readings = 0.0, step, 0

    def __call__(self) -> float:
        self.now += self.step
        self.readings += 1
        return self.now


def fly(nav: Navigator, xy: np.ndarray, t: float, frames: int,
        until: Callable[[Navigator], bool]) -> tuple[np.ndarray, int]:
    """Move an ideal point by the navigator's commands until ``until`` holds (or ``frames``)."""
    for k in range(frames):
        sp = nav.step(xy, DT, lambda t=t + k * DT: t)
        xy = xy + sp.velocity[:2] * DT
        if until(nav):
            return xy, k + 1
    return xy, frames


def test_a_budget_bounds_a_step_by_iterations_and_cpu_time_and_a_job_by_both() -> None:
    clock = Ticking(0.001)
    budget = Budget(clock, step_cpu_s=0.1, step_iterations=100, job_cpu_s=0.25, job_steps=3)
    budget.begin()
    budget.tick("here", 90)
    with pytest.raises(Overrun, match=r"^here: more than 100 iterations in one step$"):
        budget.tick("here", 11)
    budget.end()
    budget.begin()  # iterations count per step; the clock is read at the first and every
    readings = clock.readings  # CHECK_EVERY more
    for _ in range(3 * CHECK_EVERY):
        budget.tick("loop")
    assert clock.readings - readings == 3 and budget.iterations == 3 * CHECK_EVERY
    clock.now += 0.15
    with pytest.raises(Overrun, match=r"^loop: the step took more than 100 ms of CPU time "
                                      r"after 48 iterations$"):
        budget.check("loop")
    budget.end()  # the job has spent about 0.157 s of its 0.25
    budget.begin()
    clock.now += 0.095
    with pytest.raises(Overrun, match=r"^last: the job took more than 0\.25 s of CPU time"):
        budget.tick("last", CHECK_EVERY)
    budget.end()
    with pytest.raises(Overrun, match=r"^the job took 3 steps, its bound$"):
        budget.begin()


def test_the_take_off_that_hung_plans_its_first_legs_within_bounds() -> None:
    """The step that never returned now returns, and the first path comes within a few
    frames, none of its steps over a bound (the drone holds meanwhile)."""
    nav = scout()
    start = np.array(CASE["position"][:2])
    with bounded_walks():
        _, frames = fly(nav, start, CASE["sim_time_s"], 48,
                        lambda n: n.state is not NavState.PLANNING)
    assert nav.state is NavState.FOLLOWING and frames < 48
    assert nav.overruns == 0 and nav.plans
    check, _ = case_grids()
    path = nav._follower.path
    assert all(check.segment_free(*a, *b) for a, b in zip(path, path[1:]))


@pytest.mark.parametrize("blocked_at", [10, 30, 50])
def test_a_replan_from_a_point_on_a_cell_border_beside_a_trunk_returns(blocked_at: int) -> None:
    """The replanning state of the report: the scout flies north on the grid line x = 1.6 m
    towards the ring around goal 0 when the trunks of the case appear ahead; it replans (on
    the move, or holding when the blockage is near) from a point on that line, and the goal's
    ring has a point one ulp west of it: the walk that never ended."""
    nav = Navigator([tuple(g) for g in CASE["goals"]], CASE["altitude_m"], CFG.planning,
                    CFG.coverage.speed_mps, CFG.coverage.accel_mps2, CFG.flight.arrive_radius_m,
                    np.random.default_rng(CASE["seed"]), CASE["pass_radius_m"])
    nav.update_map(*blocked_grids(GEOMETRY, np.full(GEOMETRY.size, Cell.UNKNOWN, np.uint8),
                                  (0.25, 0.35)))
    xy = np.array([1.6, 1.0])
    ring = 1.5 + 0.2 * math.cos(math.pi / 3), 13.5 + 0.2 * math.sin(math.pi / 3)
    assert ring[0] == 1.6  # (a point of the goal's ring, due north of the drone)
    nav._accept(Legs([(1.6, 1.0), ring], [Mark(0, 1)], 1), xy)  # as planned on an empty map
    with bounded_walks():
        xy, _ = fly(nav, xy, 0.0, blocked_at, lambda n: False)
        assert xy[0] == 1.6
        nav.update_map(*case_grids())
        assert nav.replans == 1
        _, frames = fly(nav, xy, blocked_at * DT, 48, lambda n: n._job is None
                        and n.state is NavState.FOLLOWING and bool(n.plans))
    assert frames < 48 and nav.overruns == 0


def test_a_step_over_its_cpu_bound_drops_the_job_and_holds_then_gives_the_goal_up(
        caplog) -> None:
    """The agent's own bound, on the case that hung: a CPU clock that says every step is
    over its bound (a second at each reading) makes the first step drop its job at the first
    check, before any walk; the drone holds where it is and plans again at the next frame;
    after ``max_attempts`` overruns in a row the goal is given up with the reason."""
    clock = Ticking(1.0)
    nav = scout(clock)
    start = np.array(CASE["position"][:2])
    with caplog.at_level(logging.WARNING, logger="agents.navigator"):
        sp = nav.step(start, DT, lambda: CASE["sim_time_s"])
    assert nav.overruns == 1 and nav._job is None and nav.state is NavState.PLANNING
    assert np.allclose(sp.position, [*start, CASE["altitude_m"]]) and not sp.velocity.any()
    assert nav.overrun == "legs: the step took more than 400 ms of CPU time after 1 iterations"
    assert caplog.messages == ["planning or following towards goal 0 overran (legs: the step "
                               "took more than 400 ms of CPU time after 1 iterations): job "
                               "dropped, holding and planning again"]
    attempts = CFG.planning.max_attempts
    for k in range(1, attempts):
        sp = nav.step(start, DT, lambda k=k: CASE["sim_time_s"] + k * DT)
        assert np.allclose(sp.position, [*start, CASE["altitude_m"]])
    assert nav.overruns == attempts and nav.passed == 1 and not nav.plans
    assert nav.skipped == [(0, f"planning overran its bounds {attempts} times in a row "
                               f"({nav.overrun})")]
    assert nav.state is NavState.PLANNING  # and on to the next goal


def test_an_rrt_slice_over_its_cpu_bound_is_dropped_and_planned_again() -> None:
    """A CPU clock of 30 ms a reading: the first checks fit in a step, a slice of RRT* samples
    (a reading every 16) does not; once the clock says little time passes, the next plan goes
    through."""
    trunks = np.array([[10.0, 10.0, 0.6]])
    grid = blocked_from_circles(GridGeometry(20.0, 20.0, 0.1), trunks, 0.25)
    clock = Ticking(0.03)
    nav = Navigator([(16.0, 10.0)], 3.0, CFG.planning, 2.0, 3.0, 0.1,
                    np.random.default_rng(0), cpu=clock)
    nav.update_map(grid)
    xy = np.array([4.0, 10.0])
    sp = nav.step(xy, DT, lambda: 0.0)
    assert nav.overruns == 1 and nav.overrun.startswith("RRT*: the step took more than 400 ms")
    assert nav._job is None and nav.state is NavState.PLANNING and not sp.velocity.any()
    nav.cpu = Ticking(1e-6)
    fly(nav, xy, DT, 48 * 30, lambda n: n.state is NavState.ARRIVED)
    assert nav.state is NavState.ARRIVED and nav.overruns == 1 and nav.reached == 1


def test_following_over_its_cpu_bound_holds_and_plans_again() -> None:
    grid = blocked_from_circles(GridGeometry(20.0, 20.0, 0.1), np.zeros((0, 3)), 0.25)
    nav = Navigator([(16.0, 10.0)], 3.0, CFG.planning, 2.0, 3.0, 0.1, np.random.default_rng(0),
                    cpu=Ticking(1e-6))
    nav.update_map(grid)
    xy, _ = fly(nav, np.array([4.0, 10.0]), 0.0, 48, lambda n: False)
    assert nav.state is NavState.FOLLOWING and 5.0 < xy[0] < 8.0
    nav.cpu = Ticking(1.0)
    sp = nav.step(xy, DT, lambda: 1.0)
    assert nav.overruns == 1 and nav.overrun.startswith("following: the step took more than")
    assert nav.state is NavState.PLANNING and nav._follower is None
    assert not sp.velocity.any() and math.dist(sp.position[:2], xy) < 0.1  # holding
    nav.cpu = Ticking(1e-6)
    fly(nav, xy, 1.0, 48 * 20, lambda n: n.state is NavState.ARRIVED)
    assert nav.state is NavState.ARRIVED and nav.reached == 1 and nav.overruns == 1


def test_bounds_that_do_not_fire_change_nothing() -> None:
    """The same flight with the thread's clock and with one that never moves: same plans."""
    trees = np.array([[6.0, 8.5, 0.3], [10.0, 11.5, 0.3], [14.0, 8.5, 0.3], [10.0, 9.0, 0.4]])
    grid = blocked_from_circles(GridGeometry(20.0, 20.0, 0.1), trees, 0.35)
    goals = [(4.0, 10.0), (8.0, 10.0), (12.0, 10.0), (16.0, 10.0)]
    runs = []
    for cpu in (None, lambda: 0.0):
        extra = {} if cpu is None else {"cpu": cpu}
        nav = Navigator(goals, 2.0, CFG.planning, 2.0, 3.0, 0.1,
                        np.random.default_rng(3), pass_radius=0.4, **extra)
        nav.update_map(grid)
        fly(nav, np.array([2.0, 10.0]), 0.0, 48 * 30, lambda n: n.state is NavState.ARRIVED)
        runs.append((nav.state, nav.overruns, [p.path for p in nav.plans]))
    assert runs[0] == runs[1] and runs[0][1] == 0 and runs[0][0] is NavState.ARRIVED
