"""What an agent node starts from and ends with: the flight it flies (``build_flight``), the
coming and going of the others as its inbox carries it (``Presence``), and how its run ends
(``Outcome``)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from agents.airspace import AirspaceRule
from agents.flight import Flight, FlightEnd, GotoFlight
from agents.mission import TaskFlight
from common.config import MissionConfig
from common.messages import Vec3
from common.ticks import TICK_FRAMES


class Outcome(StrEnum):
    """How an agent's run ended: its flight's own end (``agents.flight.FlightEnd``), or why it
    stopped flying."""

    ARRIVED = FlightEnd.ARRIVED.value
    MISSION_OVER = "mission_over"  # the coordinator ended the mission
    UNREACHABLE = FlightEnd.UNREACHABLE.value
    TIME_LIMIT = FlightEnd.TIME_LIMIT.value
    WORLD_LOST = "world_lost"
    STOPPED = "stopped"


def build_flight(cfg: MissionConfig, drone_id: str, target: Vec3 | None,
                 rng: np.random.Generator) -> Flight:
    """Drone ``drone_id``'s flight: to ``target`` [m; world], or through the coordinator's tasks
    (without a target) at its own altitude, as a scout or a rescuer."""
    rest = cfg.drone.height_m / 2
    if target is not None:
        return GotoFlight(target, cfg.flight, cfg.control, rest, cfg.planning, rng)
    altitude = cfg.altitude(cfg.all_drone_ids.index(drone_id))
    rescuer = drone_id in cfg.rescuer_ids
    lag = 2 * TICK_FRAMES / cfg.sim.frame_hz  # two traffic periods
    return TaskFlight(cfg.flight, cfg.control, cfg.planning,
                      cfg.rescue.speed_mps if rescuer else cfg.coverage.speed_mps,
                      cfg.rescue.accel_mps2 if rescuer else cfg.coverage.accel_mps2, rest, rng,
                      0.4 * cfg.pass_radius(altitude), cfg.rescue, drone_id=drone_id,
                      rule=AirspaceRule(lag))


@dataclass(frozen=True)
class Presence:
    """The liveliness token of the process of ``role`` appeared (``present``) or vanished."""

    role: str
    present: bool
