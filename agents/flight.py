"""An agent's flights: what the agent node asks of every one (``Flight``), and the simplest one,
``GotoFlight``: take off, fly to a target, hold there, land. The other is the coordinator's tasks
(``agents.mission.TaskFlight``).

``update`` is driven by sim time [s] and the measured position [m] and velocity [m/s] (world
frame); it returns the controller setpoint, or ``None`` for motors off on the ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol

import numpy as np

from agents.navigator import Navigator, NavState
from common.config import ControlConfig, FlightConfig, PlanningConfig
from common.control import Setpoint, touched_down
from common.messages import AgentMode, Claim, Task, Traffic, Vec3
from common.occupancy import BlockedGrid
from common.trajectory import Leg, stop_distance

STOP_MARGIN_M = 0.2  # the way ahead a command carries reaches this far past the stopping point


def way_ahead(sp: Setpoint, navigator: Navigator | None, leg_end: Vec3 | None) -> np.ndarray:
    """The vertices past ``sp``'s position along which the drone would brake to rest
    (``common.trajectory.Braking``; rows x, y, z [m; world]): along the path the
    ``navigator`` follows, else straight on along ``sp``'s velocity, not past ``leg_end``."""
    speed = float(np.linalg.norm(sp.velocity))
    reach = stop_distance(speed) + STOP_MARGIN_M
    here = np.asarray(sp.position, float)
    if navigator is not None:
        xy = navigator.way_ahead(here[:2], reach)
        return np.column_stack([xy, np.full(len(xy), here[2])])
    if speed <= 0.0:
        return np.zeros((0, 3))
    if leg_end is not None:
        reach = min(reach, math.dist(here, leg_end))
    return (here + np.asarray(sp.velocity, float) / speed * reach).reshape(1, 3)


class FlightEnd(StrEnum):
    """How a flight ended by itself (a task flight never does: the mission ends it)."""

    ARRIVED = "arrived"  # at the target, held there and landed
    UNREACHABLE = "unreachable"  # no path to the target: landed where it was
    TIME_LIMIT = "time_limit"  # not done within the flight's sim-time limit


class TaskAnswer(StrEnum):
    """What a flight made of a (valid) task of the coordinator's."""

    TAKEN = "taken"  # flown from the next update on, in place of the task before
    STALE = "stale"  # not newer than the newest task so far: ignored
    REFUSED = "refused"  # this flight flies no tasks


@dataclass(frozen=True)
class PlanningRecord:
    """What a flight planned, for the mission report: the thread CPU time [ms] of every leg
    searched for, legs planned, replans, waypoints given up, one entry per rescue task, and
    the planning or following steps dropped past their bounds (``agents.budget``)."""

    planning_ms: list[float]
    legs: int
    replans: int
    skipped: int
    rescues: list[dict] = field(default_factory=list)
    overruns: int = 0


class Flight(Protocol):
    """Everything the agent node asks of a flight, frame by frame and at the end."""

    @property
    def mode(self) -> AgentMode: ...

    @property
    def target(self) -> Vec3:
        """Where it is headed [m; world]."""

    @property
    def arrived(self) -> bool:
        """The target is reached (a goto flight) or the current task is done."""

    @property
    def detail(self) -> str:
        """Why the last goal could not be reached; empty if it could."""

    @property
    def assignment(self) -> int:
        """The current task's assignment number (0: none)."""

    @property
    def progress(self) -> int:
        """Waypoints of the current task behind the drone (reached or given up)."""

    @property
    def skipped(self) -> tuple[int, ...]:
        """Indices of the current task's waypoints given up."""

    @property
    def replans(self) -> int:
        """Replans so far, over the whole flight."""

    @property
    def claim(self) -> Claim | None:
        """The vertical column requested or flown in (``agents.airspace``), or None."""

    def see_traffic(self, traffic: Traffic) -> None:
        """The world's ``Traffic`` of this frame (validated), before ``update``."""

    def planned(self) -> tuple[int, np.ndarray] | None:
        """The path followed from now on (rows x, y [m; world]) with a number that changes
        with every new plan; None while it follows none."""

    def update(self, t: float, position: np.ndarray, velocity: np.ndarray,
               dt: float) -> Setpoint | None:
        """This frame's setpoint at sim time ``t`` [s] (``dt`` [s] since the last frame), or
        None for motors off on the ground."""

    def update_map(self, grid: BlockedGrid, plan_grid: BlockedGrid | None = None) -> None:
        """The inflated map changed: ``grid`` to check paths on, ``plan_grid`` to plan on."""

    def assign(self, task: Task) -> TaskAnswer:
        """Take the coordinator's ``task`` (already validated) on, or say why not."""

    def pause(self) -> None:
        """The coordinator is gone."""

    def resume(self) -> None:
        """The coordinator is back."""

    def way_ahead(self, sp: Setpoint) -> np.ndarray:
        """The way ``sp`` leads on, to brake along should later commands not come
        (``way_ahead``)."""

    def take_drop(self) -> bool:
        """True once when the relief package is to be released now."""

    def ended(self, t: float) -> FlightEnd | None:
        """How the flight ended by itself by sim time ``t`` [s]; None while it goes on."""

    def record(self) -> PlanningRecord:
        """What the flight planned so far."""


@dataclass
class GotoFlight:
    """A ``Flight``: take off vertically to the target's altitude, fly the straight leg to
    ``target``, hold it for ``flight.hold_s`` within ``flight.arrive_radius_m`` (then
    ``arrived``), and land."""

    target: Vec3
    flight: FlightConfig
    limits: ControlConfig
    rest_height: float  # body centre above the ground when resting [m]
    planning: PlanningConfig | None = None  # None: fly the straight line, plan nothing
    rng: np.random.Generator | None = None
    mode: AgentMode = AgentMode.IDLE
    arrived: bool = False
    unreachable: str = ""  # why, if the target could not be reached
    navigator: Navigator | None = None
    _grid: BlockedGrid | None = None
    _plan_grid: BlockedGrid | None = None
    _leg: Leg | None = None
    _leg_t0: float = 0.0
    _near_since: float | None = None

    @property
    def done(self) -> bool:
        return self.mode is AgentMode.LANDED

    @property
    def detail(self) -> str:
        return self.unreachable

    @property
    def assignment(self) -> int:
        return 0  # a goto flight has no tasks

    @property
    def progress(self) -> int:
        return 0

    @property
    def skipped(self) -> tuple[int, ...]:
        return ()

    @property
    def replans(self) -> int:
        return self.navigator.replans if self.navigator is not None else 0

    @property
    def claim(self) -> Claim | None:
        return None  # a goto flight flies alone (a single-drone check): it claims no column

    def see_traffic(self, traffic: Traffic) -> None:
        """Nothing to do: a goto flight claims no column and yields to none."""

    def planned(self) -> tuple[int, np.ndarray] | None:
        nav = self.navigator
        path = nav.planned() if nav is not None else None
        return None if nav is None or path is None else (nav.accepted, path)

    def assign(self, task: Task) -> TaskAnswer:
        """A goto flight flies its fixed target: it refuses every task."""
        return TaskAnswer.REFUSED

    def pause(self) -> None:
        """Nothing to do: a goto flight does not need the coordinator."""

    def resume(self) -> None:
        """Nothing to do: a goto flight does not need the coordinator."""

    def way_ahead(self, sp: Setpoint) -> np.ndarray:
        flying = self.mode is AgentMode.FLYING and self.navigator is not None
        end = None if self._leg is None else self._leg.end
        return way_ahead(sp, self.navigator if flying else None, end)

    def take_drop(self) -> bool:
        return False  # it carries no relief

    def ended(self, t: float) -> FlightEnd | None:
        """Arrived and landed, or landed because the target is unreachable, or still not done
        after ``flight.time_limit_s`` of sim time ``t`` [s]."""
        if self.done and self.arrived:
            return FlightEnd.ARRIVED
        if self.done and self.unreachable:
            return FlightEnd.UNREACHABLE
        if t > self.flight.time_limit_s:
            return FlightEnd.TIME_LIMIT
        return None

    def record(self) -> PlanningRecord:
        nav = self.navigator
        if nav is None:
            return PlanningRecord([], 0, 0, 0)
        return PlanningRecord(nav.planning_ms, len(nav.plans), nav.replans, len(nav.skipped),
                              overruns=nav.overruns)

    def _begin(self, leg: Leg, mode: AgentMode, t: float) -> None:
        self._leg, self._leg_t0, self.mode = leg, t, mode

    def update_map(self, grid: BlockedGrid, plan_grid: BlockedGrid | None = None) -> None:
        """The inflated map changed: ``grid`` to check paths on, ``plan_grid`` to plan on."""
        self._grid, self._plan_grid = grid, plan_grid
        if self.navigator is not None:
            self.navigator.update_map(grid, plan_grid)

    def update(self, t: float, position: np.ndarray, velocity: np.ndarray,
               dt: float = 0.0) -> Setpoint | None:
        f = self.flight
        if self.mode is AgentMode.LANDED:
            return None
        if self._leg is None:
            here = (float(position[0]), float(position[1]), float(position[2]))
            top = (here[0], here[1], float(self.target[2]))
            climb = min(f.cruise_speed_mps, self.limits.max_climb_mps)
            self._begin(Leg(here, top, climb, f.cruise_accel_mps2), AgentMode.TAKEOFF, t)
        leg = self._leg
        assert leg is not None
        elapsed = t - self._leg_t0
        if self.mode is AgentMode.TAKEOFF and elapsed >= leg.duration:
            cruise = Leg(leg.end, self.target, f.cruise_speed_mps, f.cruise_accel_mps2)
            self._begin(cruise, AgentMode.FLYING, t)
            if self.planning is not None:
                self.navigator = Navigator([(self.target[0], self.target[1])], self.target[2],
                                           self.planning, f.cruise_speed_mps, f.cruise_accel_mps2,
                                           f.arrive_radius_m, self.rng or np.random.default_rng())
                if self._grid is not None:
                    self.navigator.update_map(self._grid, self._plan_grid)
        elif self.mode is AgentMode.FLYING and self.navigator is not None:
            return self._navigate(t, position, dt)
        elif self.mode is AgentMode.FLYING and elapsed >= leg.duration:
            self.mode = AgentMode.HOLDING
        elif self.mode is AgentMode.HOLDING:
            self._hold(t, position)
        elif self.mode is AgentMode.LANDING and touched_down(
                float(position[2]), math.hypot(*velocity), self.rest_height, f.landed_height_m):
            self.mode = AgentMode.LANDED
            return None
        assert self._leg is not None
        return self._leg.at(t - self._leg_t0)

    def _navigate(self, t: float, position: np.ndarray, dt: float) -> Setpoint:
        nav = self.navigator
        assert nav is not None
        sp = nav.step(position[:2], dt, lambda: t)
        if nav.state is NavState.ARRIVED:
            end = nav.end  # the goal itself, or free ground next to it if it was blocked
            self.target = (float(end[0]), float(end[1]), self.target[2])
            self.mode = AgentMode.HOLDING
            self._leg = Leg(self.target, self.target, 1.0, 1.0)
            self._leg_t0 = t
        elif nav.state is NavState.UNREACHABLE:
            self.unreachable = nav.reason
            here = (float(position[0]), float(position[1]), float(position[2]))
            below = (here[0], here[1], self.rest_height - 0.05)
            descent = min(self.flight.cruise_speed_mps, self.limits.max_descent_mps)
            self._begin(Leg(here, below, descent, self.flight.cruise_accel_mps2),
                        AgentMode.LANDING, t)
        return sp

    def _hold(self, t: float, position: np.ndarray) -> None:
        f = self.flight
        if math.dist(position, self.target) > f.arrive_radius_m:
            self._near_since = None
            return
        if self._near_since is None:
            self._near_since = t
        if t - self._near_since >= f.hold_s:
            self.arrived = True
            below = (self.target[0], self.target[1], self.rest_height - 0.05)
            descent = min(f.cruise_speed_mps, self.limits.max_descent_mps)
            self._begin(Leg(self.target, below, descent, f.cruise_accel_mps2),
                        AgentMode.LANDING, t)
