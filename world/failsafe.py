"""What the world flies when a drone's agent is silent: brake to rest along the way its last
command led on (``common.trajectory.Braking``; without one: where it is), hold, then land slowly.

Uses the agents' flight controller (a pure module); never cuts the motors in the air.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from common.config import ControlConfig, DroneParams, FlightConfig, SimConfig
from common.control import Kinematics, PidState, Setpoint, control_step, touched_down
from common.trajectory import Braking, Leg


@dataclass
class Failsafe:
    """Failsafe of one drone, engaged at ``since`` [s sim] over ``anchor`` [m; world], where
    ``braking`` (if any) comes to rest."""

    anchor: np.ndarray
    since: float
    pid: PidState = field(default_factory=PidState)
    landed: bool = False
    braking: Braking | None = None

    @property
    def at_rest_from(self) -> float:
        """Sim time [s] from which it holds ``anchor``."""
        b = self.braking
        return self.since if b is None else max(self.since, b.t0 + b.duration)


def on_ground(params: DroneParams, flight: FlightConfig, state: Kinematics) -> bool:
    """True when the drone rests on (or is about to touch) the ground: the agents' rule."""
    return touched_down(float(state.position[2]), float(np.linalg.norm(state.velocity)),
                        params.height_m / 2, flight.landed_height_m)


def failsafe_step(params: DroneParams, gains: ControlConfig, sim: SimConfig,
                  flight: FlightConfig, fs: Failsafe, state: Kinematics, t: float,
                  dt: float) -> np.ndarray:
    """Rotor speeds [RPM] for this frame; updates ``fs`` (pid memory, landed)."""
    if fs.landed or on_ground(params, flight, state):
        fs.landed = True
        return np.zeros(4)
    held = t - fs.at_rest_from
    if held < 0.0 and fs.braking is not None:
        sp = fs.braking.at(t)
    elif held < sim.failsafe_hold_s:
        sp = Setpoint(fs.anchor.copy())
    else:
        below = (float(fs.anchor[0]), float(fs.anchor[1]), params.height_m / 2 - 0.05)
        leg = Leg(tuple(map(float, fs.anchor)), below, sim.failsafe_descent_mps, 0.5)  # type: ignore[arg-type]
        sp = leg.at(held - sim.failsafe_hold_s)
    rpm, fs.pid = control_step(params, gains, state, sp, fs.pid, dt)
    return rpm
