"""A simple flight for one drone: take off, fly to a target, hold there, land.

``GotoFlight.update`` is driven by sim time [s] and the measured position [m] and velocity
[m/s] (world frame); it returns the controller setpoint, or ``None`` for motors off on the ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agents.navigator import Navigator, NavState
from common.config import ControlConfig, FlightConfig, PlanningConfig
from common.control import Setpoint, touched_down
from common.messages import AgentMode, Vec3
from common.occupancy import BlockedGrid
from common.trajectory import Leg


@dataclass
class GotoFlight:
    """Take off vertically to the target's altitude, fly the straight leg to ``target``, hold it
    for ``flight.hold_s`` within ``flight.arrive_radius_m`` (then ``arrived``), and land."""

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
