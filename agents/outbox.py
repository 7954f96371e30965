"""What an agent tells the coordinator, over the bus: obstacle and person reports of its scans
and sightings, and statuses that count them.

Each report is placed in the world frame by the drone's state of its scan's or sighting's frame
(``agents.reports``), and carries that frame. Each status counts the reports sent of the frames
since the previous one, so the statuses form the chain the coordinator's ticks wait for
(``README``, "Time and synchronisation"). Person reports sent while the coordinator was gone are
kept, to be sent again when it is back.
"""

from __future__ import annotations

import numpy as np

from agents.flight import Flight
from agents.reports import (
    StatusKey,
    agent_status,
    obstacle_report,
    person_report,
    status_due,
    status_key,
)
from agents.validation import scan_problem, sighting_problem
from common.bus import Bus
from common.config import MissionConfig
from common.messages import (
    AgentStatus,
    DroneState,
    LidarScan,
    ObstacleReport,
    PersonReport,
    PersonSighting,
    PlannedPath,
)
from common.ticks import closes_window, decided_at, tick_of


class Outbox:
    """The reports and statuses of drone ``drone_id`` on ``bus``."""

    def __init__(self, cfg: MissionConfig, bus: Bus, drone_id: str) -> None:
        self.cfg = cfg
        self.bus = bus
        self.drone_id = drone_id
        keys = bus.keys
        self._status = bus.publisher(keys.drone_status(drone_id))
        self.last_status: AgentStatus | None = None
        self._obstacles = bus.publisher(keys.drone_obstacles(drone_id))
        self._persons = bus.publisher(keys.drone_person(drone_id))
        self._paths = bus.publisher(keys.drone_path(drone_id))
        self._path_version: int | None = None  # of the last path sent
        self._reported: StatusKey | None = None  # of the last status sent
        self._since = 0  # the first frame the next status's report count covers
        self._reports = 0  # obstacle and person reports sent of frames since then
        self.unheard: list[PersonReport] = []  # sent while the coordinator was gone

    def scan(self, scan: LidarScan, state: DroneState | None) -> ObstacleReport | None:
        """Send ``scan`` as an obstacle report, placed by ``state`` (the drone's of the same
        frame); None on the ground (it would map the grass) or without that state (then
        counted as dropped, like a scan that does not fit the lidar)."""
        problem = scan_problem(scan, self.cfg.sensors, state)
        if problem is not None or state is None:
            self.bus.reject("scan", self.bus.keys.drone_scan(self.drone_id), str(problem))
            return None
        report = obstacle_report(self.drone_id, scan, state)
        if report is not None:
            self._obstacles.put(report)
            self._count(report.frame)
        return report

    def person(self, sighting: PersonSighting, state: DroneState | None,
               unheard: bool) -> PersonReport | None:
        """Send ``sighting`` (heading frame) as a world-frame person report, placed by
        ``state`` (the drone's of the same frame), and keep it when ``unheard`` (the
        coordinator gone); None (counted as dropped) without that state or out of the
        detector's reach."""
        problem = sighting_problem(sighting, self.cfg.sensors, state)
        if problem is not None or state is None:
            self.bus.reject("sighting", self.bus.keys.drone_sighting(self.drone_id),
                            str(problem))
            return None
        report = person_report(self.drone_id, sighting, state)
        self._persons.put(report)
        self._count(report.frame)
        if unheard:  # nobody heard it: again when it is back
            self.unheard.append(report)
        return report

    def status_if_due(self, state: DroneState, flight: Flight) -> None:
        """A status at ``state``'s frame when one is due (``agents.reports.status_due``) or a
        tick's window closed since the last status (at this frame, or at frames skipped)."""
        if status_due(state.frame, status_key(flight), self._reported) or closes_window(
                self._since, state.frame):
            self.status(state, flight)

    def owes_status(self, frame: int) -> bool:
        """Whether the tick that takes effect at ``frame`` hears frames this agent has sent no
        status of (it skipped them, catching up): that tick waits for a status of them."""
        tick = tick_of(frame)
        return tick is not None and decided_at(tick) - 1 >= self._since

    def status(self, state: DroneState, flight: Flight) -> None:
        """A status as of ``state``'s frame, counting the reports sent since the last one."""
        self._reported = status_key(flight)
        self.last_status = agent_status(self.drone_id, state, flight,
                                        sum(self.bus.dropped.values()), self._since,
                                        self._reports)
        self._status.put(self.last_status)
        self._since, self._reports = state.frame + 1, 0

    def path_if_new(self, state: DroneState, flight: Flight) -> None:
        """The flight's path, once for each new plan, as of ``state``'s frame, at the
        altitude it is headed for."""
        planned = flight.planned()
        if planned is None or planned[0] == self._path_version:
            return
        self._path_version, points = planned
        self._paths.put(PlannedPath(self.drone_id, state.frame, state.sim_time,
                                    flight.assignment, max(0.0, float(flight.target[2])),
                                    np.asarray(points, "<f4").tobytes()))

    def status_again(self) -> None:
        """The last status once more (to a coordinator just back, which may have missed it)."""
        if self.last_status is not None:
            self._status.put(self.last_status)

    def send_unheard(self) -> None:
        """Send again the person reports the coordinator did not hear, and forget them."""
        for report in self.unheard:
            self._persons.put(report)
        self.unheard.clear()

    def _count(self, frame: int) -> None:
        if frame >= self._since:
            self._reports += 1
