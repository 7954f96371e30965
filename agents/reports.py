"""What an agent tells the others, built from what it knows: pure functions, no bus.

Its status (mode, target, task progress), its lidar scans and person sightings turned into the
world frame by the drone's state of the same frame, and its results for the mission report.
"""

from __future__ import annotations

import numpy as np

from agents.flight import Flight, PlanningRecord
from common.frames import beam_ends, heading_to_world, yaw_of
from common.messages import (
    AgentMode,
    AgentStatus,
    DroneState,
    LidarScan,
    ObstacleReport,
    PersonReport,
    PersonSighting,
)

STATUS_EVERY = 24  # frames between status messages (2 Hz at 48 Hz)
MIN_REPORT_ALTITUDE_M = 0.3  # below this the levelled lidar would sweep the ground clutter

StatusKey = tuple[int, int, AgentMode, bool]


def status_key(flight: Flight) -> StatusKey:
    """What a status is sent again for as soon as it changes: the task, its progress, the mode
    and whether the flight arrived."""
    return flight.assignment, flight.progress, flight.mode, flight.arrived


def status_due(frame: int, key: StatusKey, sent: StatusKey | None) -> bool:
    """A status is due every ``STATUS_EVERY`` frames and whenever ``key`` differs from the one
    ``sent`` last (None: none sent yet)."""
    return frame % STATUS_EVERY == 0 or key != sent


def agent_status(drone_id: str, state: DroneState, flight: Flight, dropped: int,
                 since: int = 0, reports: int = 0) -> AgentStatus:
    """The status of drone ``drone_id`` flying ``flight`` at ``state``'s frame, with the count of
    invalid messages ``dropped`` so far and of the ``reports`` sent of frames ``since`` to it."""
    return AgentStatus(drone_id, state.frame, state.sim_time, flight.mode.value, flight.target,
                       flight.arrived, flight.detail, flight.assignment, flight.progress,
                       flight.skipped, flight.replans, dropped, since, reports)


def obstacle_report(drone_id: str, scan: LidarScan, state: DroneState) -> ObstacleReport | None:
    """``scan`` as beam ends [m; world, float32 x, y] and hit flags, placed by ``state`` (the
    drone's state of the scan's frame); None below ``MIN_REPORT_ALTITUDE_M`` (it would map the
    grass)."""
    if state.position[2] < MIN_REPORT_ALTITUDE_M:
        return None
    ranges = scan.range_array
    ends = heading_to_world(beam_ends(ranges, scan.angle_min, scan.angle_step), state.position,
                            yaw_of(state.orientation))
    return ObstacleReport(drone_id, scan.frame, scan.sim_time, state.position,
                          ends[:, :2].astype("<f4").tobytes(),
                          (ranges < scan.max_range).astype(np.uint8).tobytes())


def person_report(drone_id: str, sighting: PersonSighting, state: DroneState) -> PersonReport:
    """``sighting`` (heading frame) as a world-frame person report, placed by ``state`` (the
    drone's state of the sighting's frame)."""
    where = heading_to_world(np.array([sighting.offset]), state.position,
                             yaw_of(state.orientation))[0]
    return PersonReport(drone_id, sighting.frame, sighting.sim_time,
                        (float(where[0]), float(where[1]), float(where[2])))


def agent_results(drone_id: str, record: PlanningRecord, dropped: dict[str, int],
                  sent: dict[str, int]) -> dict:
    """The agent's results for the mission report (``agent_<id>.json``): its planning figures
    (CPU time [ms] of every leg searched for, rounded to us; steps dropped past their bounds),
    rescues, and the messages it dropped and sent per key."""
    return {"drone_id": drone_id, "planning_ms": [round(v, 3) for v in record.planning_ms],
            "legs": record.legs, "replans": record.replans, "skipped": record.skipped,
            "overruns": record.overruns, "rescues": record.rescues,
            "bus_dropped": dict(dropped), "bus_sent": dict(sent)}
