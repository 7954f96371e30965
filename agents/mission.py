"""A task-driven flight: wait on the ground for the coordinator's task, take off to its altitude,
fly through its waypoints (``agents.navigator``), then hold (scan) or land at the end (return).
Every change of altitude (take-off, a climb to the task's altitude, the delivery descent,
landing) is vertical and waits, holding, until the airspace rule lets it start; a cruise stops
short of another drone's column (``agents.airspace``; without a ``rule``, neither waits).

``TaskFlight`` is an ``agents.flight.Flight``: ``update`` is driven by sim time [s] and the
measured position [m] and velocity [m/s] (world frame); it returns the controller setpoint, or
``None`` for motors off on the ground. A newer task replaces the current one at once.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from agents.airspace import (
    NOT_HEARD,
    REACH_MARGIN_M,
    AirspaceRule,
    activated,
    brake_reason,
    column,
    hold_reason,
)
from agents.flight import FlightEnd, PlanningRecord, TaskAnswer, way_ahead
from agents.navigator import Navigator, NavState
from common.config import ControlConfig, FlightConfig, PlanningConfig, RescueConfig
from common.control import Setpoint, touched_down
from common.messages import COLUMN_WAIT, AgentMode, Claim, Task, TaskKind, Traffic, Vec3
from common.occupancy import BlockedGrid
from common.trajectory import Leg

log = logging.getLogger(__name__)
AIRBORNE_M = 0.1  # above its resting height a drone counts as flying when a task comes
LEVEL_M = 0.15  # an airborne drone further than this from a task's altitude climbs to it first


def _vec3(position: np.ndarray) -> Vec3:
    """A position [m] as Python floats."""
    return float(position[0]), float(position[1]), float(position[2])


@dataclass
class TaskFlight:
    """One drone's flight through the tasks it is given, at ``speed`` [m/s] and ``accel``
    [m/s^2] between waypoints."""

    flight: FlightConfig
    limits: ControlConfig
    planning: PlanningConfig
    speed: float
    accel: float
    rest_height: float  # body centre above the ground when resting [m]
    rng: np.random.Generator
    pass_radius: float = 0.0  # a scan waypoint counts as reached this near [m]
    rescue: RescueConfig | None = None  # how to deliver relief (None: defaults)
    mode: AgentMode = AgentMode.IDLE
    drop_pending: bool = False  # release the package now (``take_drop`` clears it)
    rescues: list[dict] = field(default_factory=list)  # per rescue task: target, plan, outcome
    task: Task | None = None
    navigator: Navigator | None = None
    planning_ms: list[float] = field(default_factory=list)  # CPU time of every RRT* leg
    totals: dict[str, int] = field(default_factory=lambda: {"legs": 0, "replans": 0,
                                                            "skipped": 0, "overruns": 0})
    coordinator_gone: bool = False  # paused: scans hold after the cell ahead
    drone_id: str = ""
    rule: AirspaceRule | None = None  # None: changes of altitude start at once
    claim: Claim | None = None  # the column requested or flown in (sent with the commands)
    _traffic: Traffic | None = None  # the world's newest
    _traffic_new: bool = False  # not yet acted on
    _climb_to: AgentMode | None = None  # waiting for its column, then this mode
    _wait: str = ""  # why it waits or stopped
    _yield: str | None = None  # the drone whose column a cruise stopped short of
    _pending: Task | None = None
    _grid: BlockedGrid | None = None
    _plan_grid: BlockedGrid | None = None
    _leg: Leg | None = None
    _leg_t0: float = 0.0
    _hold: np.ndarray | None = None
    _position: np.ndarray | None = None

    @property
    def assignment(self) -> int:
        return self.task.assignment if self.task is not None else 0

    @property
    def progress(self) -> int:
        """Waypoints of the task behind the drone (reached or given up)."""
        return self.navigator.passed if self.navigator is not None else 0

    @property
    def skipped(self) -> tuple[int, ...]:
        return tuple(k for k, _ in self.navigator.skipped) if self.navigator else ()

    @property
    def detail(self) -> str:
        if self._wait:
            return self._wait
        return self.navigator.reason if self.navigator is not None else ""

    @property
    def arrived(self) -> bool:
        """The current task is done (a scan flown, relief dropped, a return landed)."""
        nav = self.navigator
        if self.task is None or self.task.kind in (TaskKind.HOLD, TaskKind.LAND):
            return self.task is not None and self._climb_to is None \
                and self.mode in (AgentMode.HOLDING, AgentMode.LANDED)
        if self.task.kind == TaskKind.RESCUE:
            return bool(self.rescues) and self.rescues[-1]["assignment"] == self.assignment \
                and self.rescues[-1]["delivered_at_s"] is not None
        if nav is None or nav.state not in (NavState.ARRIVED, NavState.UNREACHABLE):
            return False
        return self.task.kind == TaskKind.SCAN or self.mode is AgentMode.LANDED

    @property
    def target(self) -> Vec3:
        if self.navigator is not None:
            x, y = self.navigator.goal
            return float(x), float(y), self.navigator.altitude
        if self._position is not None:
            return _vec3(self._position)
        return 0.0, 0.0, 0.0

    @property
    def replans(self) -> int:
        """Replans so far, over every task."""
        return self.planning_totals()["replans"]

    def planning_totals(self) -> dict[str, int]:
        """Legs planned, replans, waypoints given up and steps dropped past their bounds
        over every task so far."""
        nav = self.navigator
        now = {"legs": len(nav.plans), "replans": nav.replans, "skipped": len(nav.skipped),
               "overruns": nav.overruns} if nav else {}
        return {k: v + now.get(k, 0) for k, v in self.totals.items()}

    def update_map(self, grid: BlockedGrid, plan_grid: BlockedGrid | None = None) -> None:
        """The inflated map changed: ``grid`` to check paths on, ``plan_grid`` to plan on."""
        self._grid, self._plan_grid = grid, plan_grid
        if self.navigator is not None:
            self.navigator.update_map(grid, plan_grid)

    def assign(self, task: Task) -> TaskAnswer:
        """Take ``task`` on at the next update, unless it is not newer than the newest so far."""
        newest = self._pending or self.task
        if newest is not None and task.assignment <= newest.assignment:
            return TaskAnswer.STALE
        self._pending = task
        return TaskAnswer.TAKEN

    def way_ahead(self, sp: Setpoint) -> np.ndarray:
        """The path ahead while cruising; straight on while climbing or descending."""
        if self.mode is AgentMode.FLYING and self.navigator is not None:
            return way_ahead(sp, self.navigator, None)
        moving = self.mode in (AgentMode.TAKEOFF, AgentMode.LANDING, AgentMode.DELIVERING)
        end = self._leg.end if moving and self._leg is not None else None
        return way_ahead(sp, None, end)

    def take_drop(self) -> bool:
        """True once when the relief package is to be released now."""
        drop, self.drop_pending = self.drop_pending, False
        return drop

    def ended(self, t: float) -> FlightEnd | None:
        """Never: the coordinator's tasks go on until the mission ends."""
        return None

    def record(self) -> PlanningRecord:
        totals = self.planning_totals()
        return PlanningRecord(self.planning_ms, totals["legs"], totals["replans"],
                              totals["skipped"], self.rescues, totals["overruns"])

    def pause(self) -> None:
        """The coordinator is gone: finish the cell ahead of a scan, then hold there (a rescue,
        a return or a landing goes on: each is whole without the coordinator). A scan begun
        while it is gone (after a take-off) pauses at once."""
        self.coordinator_gone = True
        if self.navigator is not None and self.task is not None \
                and self.task.kind == TaskKind.SCAN:
            self.navigator.pause()

    def resume(self) -> None:
        """The coordinator is back: go on with the scan from where the drone holds."""
        self.coordinator_gone = False
        nav = self.navigator
        if nav is None or not nav.pausing:
            if nav is not None:
                nav.resume()
            return
        nav.resume()
        if self.mode is AgentMode.HOLDING and self._climb_to is None:
            self.mode = AgentMode.FLYING

    @property
    def paused(self) -> bool:
        return self.navigator is not None and self.navigator.pausing

    def see_traffic(self, traffic: Traffic) -> None:
        """The world's traffic of this frame: what the next ``update`` decides by."""
        self._traffic, self._traffic_new = traffic, True

    def planned(self) -> tuple[int, np.ndarray] | None:
        """The current task's path (the number: its assignment and plans, one increasing
        count) from the task's navigator; None while it follows none."""
        nav = self.navigator
        path = nav.planned() if nav is not None else None
        if nav is None or path is None:
            return None
        return self.assignment * 1_000_000 + nav.accepted, path

    def update(self, t: float, position: np.ndarray, velocity: np.ndarray,
               dt: float) -> Setpoint | None:
        self._position = np.asarray(position, float)
        if self._pending is not None:
            self._start(self._pending, t, position)
            self._pending = None
        if self._climb_to is not None:
            self._try_column(t, position)
        self._traffic_new = False
        if self.mode in (AgentMode.IDLE, AgentMode.LANDED):
            return None
        if self._climb_to is not None:  # holding until the column is clear
            return None if self._hold is None else Setpoint(self._hold.copy())
        if self.mode is AgentMode.TAKEOFF:
            assert self._leg is not None and self.task is not None
            if t - self._leg_t0 < self._leg.duration:
                return self._leg.at(t - self._leg_t0)
            self.claim = None
            self._fly(self.task)
        if self.mode is AgentMode.FLYING:
            return self._navigate(t, position, velocity, dt)
        if self.mode is AgentMode.DELIVERING:
            return self._deliver(t, position)
        if self.mode is AgentMode.LANDING:
            assert self._leg is not None
            if touched_down(float(position[2]), math.hypot(*velocity), self.rest_height,
                            self.flight.landed_height_m):
                self.mode, self.claim = AgentMode.LANDED, None
                return None
            return self._leg.at(t - self._leg_t0)
        assert self._hold is not None  # HOLDING
        return Setpoint(self._hold.copy())

    def _retire_navigator(self) -> None:
        nav = self.navigator
        if nav is not None:
            self.totals["legs"] += len(nav.plans)
            self.totals["replans"] += nav.replans
            self.totals["skipped"] += len(nav.skipped)
            self.totals["overruns"] += nav.overruns
        self.navigator = None

    def _start(self, task: Task, t: float, position: np.ndarray) -> None:
        self._retire_navigator()
        self.task = task
        self.claim, self._climb_to, self._wait, self._yield = None, None, "", None
        here = _vec3(position)
        airborne = here[2] > self.rest_height + AIRBORNE_M and self.mode is not AgentMode.LANDED
        log.info("task %d: %s of %d waypoints at %.1f m", task.assignment, task.kind,
                 len(task.waypoint_array), task.altitude)
        nothing_to_fly = task.kind == TaskKind.SCAN and not len(task.waypoint_array)
        if task.kind == TaskKind.HOLD or nothing_to_fly:
            if airborne:
                self._hover_at(np.array(here))
        elif task.kind == TaskKind.LAND:
            if airborne:
                self._land(t, here)
        elif airborne and abs(here[2] - task.altitude) <= LEVEL_M:
            self._fly(task)
        else:
            top = (here[0], here[1], task.altitude)
            rate = self.limits.max_climb_mps if top[2] > here[2] else self.limits.max_descent_mps
            self._vertical(AgentMode.TAKEOFF, t, here, top, min(self.speed, rate),
                           grounded=not airborne)

    def _vertical(self, mode: AgentMode, t: float, here: Vec3, end: Vec3, rate: float,
                  grounded: bool = False) -> None:
        """Fly from ``here`` straight up or down to ``end`` at ``rate`` [m/s] in ``mode``, once
        the airspace rule lets it: until then hold ``here`` (``grounded``: motors off)."""
        self._leg, self._leg_t0 = Leg(here, end, rate, self.accel), t
        if self.rule is None:
            self.mode = mode
            return
        since = self._traffic.frame if self._traffic is not None else 0
        self.claim = column(here[0], here[1], here[2], end[2], since)
        self._climb_to, self.mode = mode, AgentMode.HOLDING
        self._hold = None if grounded else np.asarray(here, float)
        self._wait = COLUMN_WAIT + NOT_HEARD

    def _try_column(self, t: float, position: np.ndarray) -> None:
        """At a traffic frame, start the vertical move waited for if the column is clear."""
        if not self._traffic_new or self._traffic is None or self.claim is None:
            return
        assert self.rule is not None and self._leg is not None and self._climb_to is not None
        why = hold_reason(self.drone_id, self.claim, self._traffic, self.rule)
        if why is not None:
            said = self._wait.removeprefix(COLUMN_WAIT).split(" ")[0]
            if why != NOT_HEARD and why.split(" ")[0] != said:  # a new drone in the way
                log.info("%s: holding for a clear column: %s", self.drone_id, why)
            self._wait = COLUMN_WAIT + why
            return
        here = _vec3(position) if self._hold is not None else self._leg.start
        end = (self.claim[0], self.claim[1], float(self._leg.end[2]))
        self._leg = Leg(here, end, self._leg.speed, self.accel)
        self._leg_t0, self.mode, self._climb_to = t, self._climb_to, None
        self.claim, self._wait = activated(self.claim), ""

    def _fly(self, task: Task) -> None:
        goals = [(float(x), float(y)) for x, y in task.waypoint_array]
        passing = self.pass_radius if task.kind == TaskKind.SCAN else 0.0
        rescue = task.kind == TaskKind.RESCUE
        arrive = self._rescue.arrive_radius_m if rescue else self.flight.arrive_radius_m
        self.navigator = Navigator(goals, task.altitude, self.planning, self.speed, self.accel,
                                   arrive, self.rng, passing, any_angle=rescue,
                                   planning_ms=self.planning_ms)
        if rescue:
            self.rescues.append({"assignment": task.assignment, "target": list(goals[0]),
                                 "planned_m": None, "delivered_at_s": None, "reason": ""})
        if self._grid is not None:
            self.navigator.update_map(self._grid, self._plan_grid)
        if self.coordinator_gone and task.kind == TaskKind.SCAN:
            self.navigator.pause()
        self.mode = AgentMode.FLYING

    def _give_way(self, nav: Navigator, position: np.ndarray, velocity: np.ndarray) -> None:
        """Stop short of another drone's column in use on the path ahead (``agents.airspace``)."""
        if self.rule is None or self._traffic is None:
            return
        reach = self.rule.reach(float(np.hypot(velocity[0], velocity[1]))) + REACH_MARGIN_M
        why = brake_reason(self.drone_id, nav.altitude, nav.ahead(position[:2], reach),
                           self._traffic, self._yield)
        if why is None:
            if self._yield is not None:
                log.info("%s: %s's column is clear: going on", self.drone_id, self._yield)
            self._go_on(nav)
            return
        if self._yield != why[0]:
            log.info("%s: %s", self.drone_id, why[1])
        self._yield, self._wait, nav.braking = why[0], why[1], True

    def _go_on(self, nav: Navigator) -> None:
        """Yield to no column any more."""
        self._yield, self._wait, nav.braking = None, "", False

    def _navigate(self, t: float, position: np.ndarray, velocity: np.ndarray,
                  dt: float) -> Setpoint:
        nav = self.navigator
        assert nav is not None and self.task is not None
        self._give_way(nav, position, velocity)
        sp = nav.step(position[:2], dt, lambda: t)
        if nav.at_rest:
            self._hover_at(sp.position)  # paused: at rest on the path until ``resume``
            return sp
        if self.task.kind == TaskKind.RESCUE:
            self.rescues[-1]["planned_m"] = nav.first_path_m
        if nav.state in (NavState.ARRIVED, NavState.UNREACHABLE):
            if nav.state is NavState.UNREACHABLE:
                log.warning("task %d: nothing reachable: %s", self.task.assignment, nav.reason)
            if self.task.kind == TaskKind.RESCUE and nav.state is NavState.ARRIVED:
                here = _vec3(position)
                low = (here[0], here[1], self._rescue.delivery_height_m)
                descent = min(self.speed, self.limits.max_descent_mps)
                self._go_on(nav)
                self._vertical(AgentMode.DELIVERING, t, here, low, descent)
            elif self.task.kind == TaskKind.RESCUE:
                self.rescues[-1]["reason"] = nav.reason
                self._hover_at(sp.position)
            elif self.task.kind == TaskKind.RETURN:
                self._go_on(nav)
                here = _vec3(position)
                if nav.state is NavState.ARRIVED:  # down the home pad's own column, not
                    home = self.task.waypoint_array[-1]  # where arrival was declared
                    here = (float(home[0]), float(home[1]), here[2])
                self._land(t, here)
            else:
                self._hover_at(sp.position)
        return sp

    @property
    def _rescue(self) -> RescueConfig:
        return self.rescue or RescueConfig()

    def _deliver(self, t: float, position: np.ndarray) -> Setpoint:
        """Down to the delivery height, settle, release the package, hover there."""
        assert self._leg is not None
        elapsed = t - self._leg_t0
        if elapsed >= self._leg.duration + self._rescue.settle_s:
            self.drop_pending = True
            self.rescues[-1]["delivered_at_s"] = round(t, 3)
            log.info("task %d: relief released at %s", self.assignment, np.round(position, 2))
            self._hover_at(np.asarray(self._leg.end, float))
            self.claim = None
        return self._leg.at(elapsed)

    def _hover_at(self, where: np.ndarray) -> None:
        self._hold = np.asarray(where, float).copy()
        self.mode = AgentMode.HOLDING

    def _land(self, t: float, here: tuple[float, float, float]) -> None:
        below = (here[0], here[1], self.rest_height - 0.05)
        descent = min(self.speed, self.limits.max_descent_mps)
        self._vertical(AgentMode.LANDING, t, here, below, descent)
