"""Getting a drone through a list of goals in the forest: plan on the map as it stands, follow
the path through the goals without stopping at each, replan when the map shows the path blocked,
skip a goal with a reason after repeated failures.

A leg between goals is the straight line when the inflated map shows it free, else RRT* on a
slice of the map (``agents.legs``), in slices between control frames: the drone holds where it is
until a first path is ready, and the result does not depend on the wall clock. The path is
planned ``agents.legs.PLAN_AHEAD_M`` ahead and extended on the move.

Every step of planning and of following is bounded in iterations and thread CPU time
(``agents.budget``); one that overruns its bounds is dropped with a line in the log saying why,
and the drone holds where it is and plans again from there (a goal whose planning overran
``max_attempts`` times in a row is given up), so that the agent never stops answering.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np

from agents.budget import Budget, Overrun
from agents.follow import Follower, densify_marked, follow_step
from agents.legs import Legs, Mark, plan_legs
from agents.planning import Plan
from agents.tree import Point
from common.config import PlanningConfig
from common.control import Setpoint
from common.geometry import path_length
from common.occupancy import BlockedGrid, nearest_free

log = logging.getLogger(__name__)
START_ESCAPE_M = 1.0  # a drone inside an inflated obstacle first moves to free ground this near
JOIN_MARGIN_M = 0.5  # beyond the braking distance: where a new path may leave the old one
EXTEND_BELOW_M = 6.0  # path left [m] below which the next legs are planned on the move
REST_MPS = 0.05  # a paused drone slower than this on its cut path is at rest


class NavState(StrEnum):
    PLANNING = "planning"
    FOLLOWING = "following"
    ARRIVED = "arrived"  # every goal passed, at least one of them reached
    UNREACHABLE = "unreachable"  # every goal given up


@dataclass
class Navigator:
    """Flies through ``goals`` (x, y) [m; world] in order at ``altitude`` [m], at ``speed``
    [m/s] and ``accel`` [m/s^2]. With a ``pass_radius`` [m], a leg may end up to that far from
    its goal when that makes it straight, and the goal counts as reached that near (so within
    twice the radius of the goal itself); the flight ends within ``arrive_radius`` of the end
    of the path."""

    goals: Sequence[Point]
    altitude: float
    params: PlanningConfig
    speed: float
    accel: float
    arrive_radius: float
    rng: np.random.Generator
    pass_radius: float = 0.0  # 0: the arrival radius
    any_angle: bool = False  # legs by the near-optimal grid search (agents.shortest), not RRT*
    cpu: Callable[[], float] = time.thread_time  # thread CPU time [s]: what the bounds count
    state: NavState = NavState.PLANNING
    reason: str = ""  # why the last goal given up was
    passed: int = 0  # goals behind the drone, reached or given up
    reached: int = 0
    skipped: list[tuple[int, str]] = field(default_factory=list)  # (goal index, why)
    attempts: int = 0  # failed attempts at the last leg that failed
    replans: int = 0
    overruns: int = 0  # steps dropped past their bounds (``agents.budget``)
    overrun: str = ""  # why the last one was
    plans: list[Plan] = field(default_factory=list)
    planning_ms: list[float] = field(default_factory=list)  # thread CPU time of each planned leg
    first_path_m: float | None = None  # length of the first path accepted
    accepted: int = 0  # paths accepted so far (``planned`` changes with each)
    _planned_path: tuple[int, np.ndarray] | None = None  # ``planned`` of plan ``accepted``
    braking: bool = False  # stop on the path and wait there (``agents.airspace``), until unset
    _grid: BlockedGrid | None = None  # what paths are checked against
    _plan_grid: BlockedGrid | None = None  # what paths are planned on: a little more inflated
    _job: Generator[None, None, Legs] | None = None
    _budget: Budget | None = None  # the job's bounds
    _overran: tuple[int, int] = (-1, 0)  # (goal, overruns in a row while it was the next)
    _job_join: int | None = None  # the job continues the path from this vertex (else anew)
    _job_start: Point = (0.0, 0.0)
    _replan: bool = False  # replan on the move: the path is blocked far ahead
    _follower: Follower | None = None
    _marks: list[Mark] = field(default_factory=list)  # on the follower's path, not yet passed
    _planned: int = 0  # goals [passed, _planned) are on the path (or given up)
    _hold: np.ndarray | None = None
    _stop_after: int | None = None  # paused: come to rest once this many goals are behind
    _cut: bool = False  # the path was cut short to come to rest on it
    _clock: Callable[[], float] = time.monotonic  # replaced by every ``step``'s clock
    _braked: np.ndarray | None = None  # where the drone came to rest braking

    @property
    def goal(self) -> Point:
        """The last goal."""
        return self.goals[-1]

    @property
    def end(self) -> tuple[float, float]:
        """Where the current path ends (the last planned goal, possibly moved to free ground)."""
        if self._follower is None:
            return self.goal
        x, y = self._follower.goal
        return float(x), float(y)

    def update_map(self, grid: BlockedGrid, plan_grid: BlockedGrid | None = None) -> None:
        """A new inflated map: replan if the rest of the path now runs through an obstacle.
        Far enough ahead that the drone could still turn before it (``join_distance`` plus a
        margin along the path), the drone keeps following the old path while the new one is
        planned from a point ahead; closer, it holds still until it is. New paths are planned
        on ``plan_grid`` (default ``grid``), inflated a little more than the check, so that a
        trunk's outline growing as more of it is seen does not block every fresh path."""
        self._grid = grid
        self._plan_grid = plan_grid or grid
        f = self._follower
        if self.state is not NavState.FOLLOWING or f is None:
            return
        if self._job is not None and self._job_join is not None \
                and self._job_join < len(f.path) - 1:
            return  # already replanning on the move
        rest = f.path[max(f.target - 1, 0):]
        budget = Budget(self.cpu)
        budget.begin()
        try:
            blocked = []
            for k, (a, b) in enumerate(zip(rest, rest[1:])):
                budget.tick("checking the path")
                if not grid.segment_free(*a, *b):
                    blocked.append(k)
                    break
        except Overrun as why:
            self._overrun(str(why))
            return
        if not blocked:
            return
        self.replans += 1
        ahead = path_length(rest[:blocked[0] + 1])
        log.info("path to goal %d blocked %.1f m ahead: replanning", self.passed, ahead)
        self._job = None
        if ahead <= self.join_distance(f) + JOIN_MARGIN_M:
            self.state, self._follower, self._marks = NavState.PLANNING, None, []
        else:
            self._replan = True

    def pause(self) -> None:
        """Pass the goal ahead, then come to rest on the path (braking along it) and plan
        nothing more until ``resume``."""
        if self._stop_after is None and self.state in (NavState.PLANNING, NavState.FOLLOWING):
            self._stop_after = self.passed + 1

    def resume(self) -> None:
        """Go on through the remaining goals after a ``pause`` (from where the drone is)."""
        self._stop_after, self._cut = None, False

    @property
    def pausing(self) -> bool:
        """Paused with the goal ahead passed: braking to rest, or at rest."""
        return self._stop_after is not None and self.passed >= self._stop_after

    @property
    def at_rest(self) -> bool:
        """Paused and at rest at the end of the cut path (or with no path at all)."""
        f = self._follower
        return self.pausing and (f is None or (self._cut and f.target >= len(f.path) - 1
                                               and float(np.hypot(*f.velocity)) < REST_MPS))

    def _cut_path(self, xy: np.ndarray) -> None:
        """Cut the path where the drone can come to rest on it (``join_distance`` ahead); the
        goals beyond are planned again on ``resume``."""
        f = self._follower
        assert f is not None
        row = self._join_row(f, xy)
        self._follower = replace(f, path=f.path[:row + 1], corners=None, along=None,
                                 target=min(f.target, row), near=min(f.near, row))
        removed = [m for m in self._marks if m.row > row]
        self._marks = [m for m in self._marks if m.row <= row]
        if removed:
            self._planned = removed[0].goal
        self._job, self._replan, self._cut = None, False, True

    def planned(self, every: int = 4) -> np.ndarray | None:
        """The path being followed as accepted (rows x, y [m; world]), every ``every``-th of
        its waypoints and its end, made once per plan (it is asked every frame); None when
        it follows none."""
        f = self._follower
        if f is None or self.state is not NavState.FOLLOWING:
            return None
        if self._planned_path is None or self._planned_path[0] != self.accepted:
            self._planned_path = (self.accepted, np.vstack([f.path[:-1:every], f.path[-1:]]))
        return self._planned_path[1]

    def ahead(self, xy: np.ndarray, distance: float) -> np.ndarray:
        """The drone's position and the vertices of its path up to ``distance`` [m] along it
        ahead of the drone (rows x, y [m; world])."""
        here = np.asarray(xy, float).reshape(1, 2)
        f = self._follower
        if f is None or self.state is not NavState.FOLLOWING:
            return here
        along = f.along
        assert along is not None
        start = along[f.near] - float(np.linalg.norm(f.path[f.near] - here[0]))
        stop = int(np.searchsorted(along, start + distance, side="right"))
        return np.vstack([here, f.path[f.near:max(stop, f.near + 1)]])

    def way_ahead(self, xy: np.ndarray, distance: float) -> np.ndarray:
        """The vertices of the path past the point ``xy`` on it, up to ``distance`` [m] along
        it (rows x, y [m; world]); none while no path is followed."""
        points = self.ahead(xy, distance)[1:]
        if len(points) >= 2 and np.dot(points[0] - xy, points[1] - points[0]) < 0:
            points = points[1:]  # the drone's nearest vertex is already behind the point
        return points

    def _now(self) -> float:
        """The clock of the newest ``step`` (a planning job lives over many frames)."""
        return self._clock()

    def step(self, xy: np.ndarray, dt: float, clock: Callable[[], float]) -> Setpoint:
        """This frame's setpoint; plans one slice when a path is due (holding still while there
        is none yet)."""
        self._clock = clock
        if self._hold is None:
            self._hold = np.array([xy[0], xy[1], self.altitude])
        if self.pausing and self._follower is not None and not self._cut:
            self._cut_path(xy)
        if self._grid is not None and self.state in (NavState.PLANNING, NavState.FOLLOWING) \
                and not self.pausing:
            self._advance_job(xy)
        if self.state is NavState.FOLLOWING and self._follower is not None:
            budget = Budget(self.cpu)
            budget.begin()
            speed = 0.0 if self.braking else self.speed
            try:
                sp, self._follower = follow_step(self._follower, xy, self.altitude, speed,
                                                 self.accel, self.params.lookahead_m, dt, budget)
            except Overrun as why:
                self._overrun(str(why))
                return Setpoint(self._hold.copy())
            self._pass_goals(xy)
            if self.braking and not any(self._follower.velocity):
                if self._braked is None:  # at rest: hold the spot, not wherever it drifts
                    self._braked = np.array([xy[0], xy[1], self.altitude])
                sp = Setpoint(self._braked.copy())
            elif not self.braking:
                self._braked = None
            self._hold = sp.position.copy()
            return sp
        return Setpoint(self._hold.copy())

    def _pass_goals(self, xy: np.ndarray) -> None:
        f = self._follower
        assert f is not None
        reach = max(self.pass_radius, self.arrive_radius)
        while self._marks:
            m = self._marks[0]
            if f.target <= m.row and math.dist(xy, f.path[m.row]) > reach:
                break
            self._marks.pop(0)
            self.passed += 1
            if m.reason:
                self.skipped.append((m.goal, m.reason))
            else:
                self.reached += 1
        if self.passed == len(self.goals) and math.dist(xy, f.goal) <= reach:
            self.state = NavState.ARRIVED

    def _advance_job(self, xy: np.ndarray) -> None:
        """Start the planning job that is due, if any, and run one slice of it."""
        if self._job is None:
            f = self._follower
            if self.state is NavState.PLANNING:
                self._start_job(xy)
            elif f is not None and (self._replan or (self._planned < len(self.goals)
                                                     and f.remaining(xy) < EXTEND_BELOW_M)):
                join = self._join_row(f, xy) if self._replan else len(f.path) - 1
                self._replan = False
                self._start_job(xy, join if join > f.near else None)
        if self._job is None:
            return
        budget = self._budget
        assert budget is not None
        try:
            budget.begin()
            next(self._job)
        except StopIteration as done:
            self._job = None
            self._accept(done.value, xy)
        except Overrun as why:
            self._overrun(str(why))
        finally:
            budget.end()

    def _overrun(self, why: str) -> None:
        """A step went past a bound it set itself: drop the job and the path, hold where the
        drone is and plan again from there. The goal ahead is given up once its planning
        overran ``max_attempts`` times in a row."""
        goal = self.passed
        count = self._overran[1] + 1 if self._overran[0] == goal else 1
        self._overran = (goal, count)
        self.overruns += 1
        self.overrun = why
        self._job, self._job_join, self._budget, self._replan = None, None, None, False
        self._follower, self._marks, self._planned = None, [], self.passed
        self.state = NavState.PLANNING
        if count < self.params.max_attempts:
            log.warning("planning or following towards goal %d overran (%s): job dropped, "
                        "holding and planning again", goal, why)
            return
        reason = f"planning overran its bounds {count} times in a row ({why})"
        log.warning("giving up goal %d: %s", goal, reason)
        self.skipped.append((goal, reason))
        self.passed = self._planned = goal + 1
        self.reason, self._overran = reason, (-1, 0)
        if self.passed == len(self.goals):
            self.state = NavState.ARRIVED if self.reached else NavState.UNREACHABLE

    def join_distance(self, f: Follower) -> float:
        """How far ahead [m] along the path a new path may branch off: beyond where the
        drone, braking at half its acceleration (see ``agents.follow``), can slow down for a
        sharp corner, plus ``JOIN_MARGIN_M``."""
        return float(np.hypot(*f.velocity)) ** 2 / self.accel + JOIN_MARGIN_M

    def _join_row(self, f: Follower, xy: np.ndarray) -> int:
        """The vertex ``join_distance`` along the path ahead of the drone (or the path's end)."""
        seg = np.linalg.norm(np.diff(f.path[f.near:], axis=0), axis=1)
        along = np.cumsum(seg) + float(np.linalg.norm(f.path[f.near] - xy))
        k = int(np.searchsorted(along, self.join_distance(f)))
        return min(f.near + k + 1, len(f.path) - 1)

    def _start_job(self, xy, join: int | None = None) -> None:
        """Plan anew from the drone (``join`` None: it holds meanwhile), or on the move from
        vertex ``join`` of the current path, keeping the path up to there."""
        grid = self._plan_grid
        assert grid is not None
        if join is None:
            start = nearest_free(grid, float(xy[0]), float(xy[1]), START_ESCAPE_M)
            first = self.passed
        else:
            f = self._follower
            assert f is not None
            start = (float(f.path[join][0]), float(f.path[join][1]))
            if grid.blocked(*start):  # the map grew around the join: plan anew from the drone
                self._start_job(xy)
                return
            later = [m.goal for m in self._marks if m.row > join]
            first = later[0] if later else self._planned
        if start is None:
            self._job = None
            self._give_up(first, f"the drone is inside obstacles with no free ground within "
                                 f"{START_ESCAPE_M} m")
            return
        self._job_start, self._job_join = start, join
        self._budget = Budget(self.cpu)
        self._job = plan_legs(grid, self._grid, start, self.goals, first, self.params, self.rng,
                              self._now, self.pass_radius, self.any_angle, self, self._budget)

    def _give_up(self, first: int, why: str) -> None:
        """No path can start: give up every goal from ``first`` on."""
        for k in range(first, len(self.goals)):
            self.skipped.append((k, why))
        self.passed, self._planned, self.reason = len(self.goals), len(self.goals), why
        self._marks = []
        self.state = NavState.ARRIVED if self.reached else NavState.UNREACHABLE
        log.warning("giving up goals %d..%d: %s", first, len(self.goals) - 1, why)

    def _accept(self, legs: Legs, xy: np.ndarray) -> None:
        f, join = self._follower, self._job_join
        if join is not None and (f is None or f.near >= join):
            self._replan = True  # the drone is past the join meanwhile: plan again from here
            return
        self.attempts = 0 if legs.marks and not legs.marks[-1].reason else self.attempts
        self._overran = (-1, 0)
        self._planned = legs.next_goal
        if self.first_path_m is None and len(legs.path) > 1:
            self.first_path_m = path_length(legs.path)
        if join is not None and f is not None:
            points, rows = densify_marked(legs.path, self.params.waypoint_spacing_m)
            self._follower = Follower(np.vstack([f.path[:join + 1], points[1:]]),
                                      min(f.target, join), f.velocity, near=f.near)
            self._marks = [m for m in self._marks if m.row <= join] + [
                Mark(m.goal, rows[m.row] + join, m.reason) for m in legs.marks]
        else:
            here = (float(xy[0]), float(xy[1]))
            path, shift = [here], 1
            rest = legs.path[1:]
            # planned on the move, the drone has gone on: join the new path directly if it can
            if rest and self._grid is not None and not self._grid.segment_free(*here, *rest[0]):
                path.append(self._job_start)
                shift = 2
            path += rest
            points, rows = densify_marked(path, self.params.waypoint_spacing_m)
            velocity = f.velocity if f is not None else (0.0, 0.0)
            self._follower = Follower(points, 0, velocity)
            self._marks = [Mark(m.goal, rows[max(m.row - 1 + shift, 0)], m.reason)
                           for m in legs.marks]
        self.state = NavState.FOLLOWING
        self.accepted += 1
        if self._follower is not None:
            self._pass_goals(xy)
        if self.passed == len(self.goals) and not self.reached:
            self.state = NavState.UNREACHABLE
