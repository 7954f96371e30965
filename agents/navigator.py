"""Getting a drone to a goal through the forest: plan on the map as it stands, follow the path,
replan when the map shows the path blocked, give up with a reason after repeated failures.

Planning runs in slices between control frames (``agents.planning.plan_in_slices``): the drone
holds where it is until a path is ready, and the result does not depend on the wall clock.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Generator
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from agents.control import Setpoint
from agents.follow import Follower, densify, follow_step
from agents.occupancy import BlockedGrid, nearest_free
from agents.planning import Plan, plan_in_slices
from common.config import FlightConfig, PlanningConfig

log = logging.getLogger(__name__)
START_ESCAPE_M = 1.0  # a drone inside an inflated obstacle first moves to free ground this near
STOP_AHEAD_M = 2.0  # a blockage nearer than this along the path stops the drone to replan


class NavState(StrEnum):
    PLANNING = "planning"
    FOLLOWING = "following"
    ARRIVED = "arrived"
    UNREACHABLE = "unreachable"


@dataclass
class Navigator:
    """Flies to ``goal`` (x, y) [m; world] at ``altitude`` [m]."""

    goal: tuple[float, float]
    altitude: float
    params: PlanningConfig
    flight: FlightConfig
    rng: np.random.Generator
    state: NavState = NavState.PLANNING
    reason: str = ""
    attempts: int = 0
    replans: int = 0
    plans: list[Plan] = field(default_factory=list)
    _grid: BlockedGrid | None = None
    _job: Generator[None, None, Plan | None] | None = None
    _job_start: tuple[float, float] = (0.0, 0.0)
    _padding: float = 0.0
    _follower: Follower | None = None
    _hold: np.ndarray | None = None
    _replan_on_the_move: bool = False

    @property
    def end(self) -> tuple[float, float]:
        """Where the current path ends (the goal, possibly moved to free ground)."""
        if self._follower is None:
            return self.goal
        x, y = self._follower.goal
        return float(x), float(y)

    def update_map(self, grid: BlockedGrid) -> None:
        """A new inflated map: replan if the rest of the path now runs through an obstacle.
        Far ahead (more than ``STOP_AHEAD_M`` along the path), the drone keeps following the
        old path while the new one is planned; closer, it holds still until it is."""
        self._grid = grid
        f = self._follower
        if self.state is not NavState.FOLLOWING or f is None or self._job is not None:
            return
        rest = f.path[max(f.target - 1, 0):]
        blocked = [k for k, (a, b) in enumerate(zip(rest, rest[1:]))
                   if not grid.segment_free(*a, *b)]
        if not blocked:
            return
        self.replans += 1
        ahead = float(np.linalg.norm(np.diff(rest[:blocked[0] + 1], axis=0), axis=1).sum())
        log.info("path to %s blocked %.1f m ahead: replanning", self.goal, ahead)
        if ahead <= STOP_AHEAD_M:
            self.state, self._follower, self._job = NavState.PLANNING, None, None
        else:
            self._replan_on_the_move = True

    def _start_job(self, xy: np.ndarray, clock) -> None:
        grid = self._grid
        assert grid is not None
        goal = nearest_free(grid, *self.goal, self.params.goal_shift_m)
        start = nearest_free(grid, float(xy[0]), float(xy[1]), START_ESCAPE_M)
        if goal is None or start is None:
            what = "goal" if goal is None else "drone"
            self._fail(f"the {what} is inside obstacles with no free ground within "
                       f"{self.params.goal_shift_m if goal is None else START_ESCAPE_M} m")
            return
        pad = self.params.slice_padding_m + self._padding
        box = (min(start[0], goal[0]) - pad, min(start[1], goal[1]) - pad,
               max(start[0], goal[0]) + pad, max(start[1], goal[1]) + pad)
        self._job_start = start
        self._job = plan_in_slices(grid.window(*box), start, goal, self.rng, self.params, clock)

    def _fail(self, why: str) -> None:
        self.attempts += 1
        log.info("planning to %s failed (attempt %d): %s", self.goal, self.attempts, why)
        if self.attempts >= self.params.max_attempts:
            self.state, self.reason = NavState.UNREACHABLE, why
            log.warning("goal %s unreachable: %s", self.goal, why)
        else:
            self._padding = self._padding * 2 + self.params.slice_padding_m  # a bigger slice
            self._job = None

    def step(self, xy: np.ndarray, dt: float, clock) -> Setpoint:
        """This frame's setpoint; plans one slice while there is no path (holding still)."""
        if self._hold is None:
            self._hold = np.array([xy[0], xy[1], self.altitude])
        if self.state is NavState.PLANNING and self._grid is not None:
            self._advance_job(xy, clock)
        if self.state is NavState.FOLLOWING and self._replan_on_the_move:
            self._advance_job(xy, clock)
        if self.state is NavState.FOLLOWING and self._follower is not None:
            f = self.flight
            sp, self._follower = follow_step(self._follower, xy, self.altitude,
                                             f.cruise_speed_mps, f.cruise_accel_mps2,
                                             self.params.lookahead_m, dt)
            if math.dist(xy, self._follower.goal) <= f.arrive_radius_m:
                self.state = NavState.ARRIVED
            self._hold = sp.position.copy()
            return sp
        return Setpoint(self._hold.copy())

    def _advance_job(self, xy: np.ndarray, clock) -> None:
        """Start a planning job if there is none, and run one slice of it."""
        if self._job is None:
            self._start_job(xy, clock)
        if self._job is None:
            return
        try:
            next(self._job)
        except StopIteration as done:
            self._job = None
            self._replan_on_the_move = False
            self._accept(done.value, xy)

    def _accept(self, result: Plan | None, xy: np.ndarray) -> None:
        if result is None:
            if self.state is NavState.FOLLOWING:  # planned on the move: stop and try again
                self.state, self._follower = NavState.PLANNING, None
            self._fail("no path found within the planning budget")
            return
        self.plans.append(result)
        log.info("path to %s: %.1f m, %d vertices, %d iterations", self.goal, result.length,
                 len(result.path), result.iterations)
        self.attempts = 0
        here = (float(xy[0]), float(xy[1]))
        path = [here]
        rest = result.path[1:]
        # planned on the move, the drone has gone on: join the new path directly if it can
        if rest and self._grid is not None and not self._grid.segment_free(*here, *rest[0]):
            path.append(self._job_start)
        path += rest
        self._follower = Follower(densify(path, self.params.waypoint_spacing_m))
        self.state = NavState.FOLLOWING
