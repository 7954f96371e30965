"""Whether a message the coordinator received may move it. Pure: each check returns why not (a
sentence for the log and the drop count of its key) or None when the message may be used.

The bus has already decoded the message and checked its fields' own bounds and its key; what is
judged here needs the mission: its drones, its area, its frame rate and time limit, and the
coordinator's clock (``MissionTime``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.clock import MAX_RTF
from common.config import MissionConfig, SimConfig
from common.geometry import inside_area
from common.messages import AgentStatus, ObstacleReport, PersonReport, WorldEvent

EDGE_MARGIN_M = 1.0  # a sensor origin or a person may lie this far outside the area
RANGE_MARGIN_M = 0.5  # a beam end may lie this far beyond the lidar's range
MAX_ORIGIN_Z_M = 1000.0  # a sensor origin higher than this is no drone's
CLOCK_JUMP_S = 10.0  # sim s a message may lie ahead of the coordinator's clock (MissionTime)


@dataclass(frozen=True)
class MissionTime:
    """The coordinator's clock as a message arrives: its ``sim_time`` [s] (the newest valid one
    seen) and the wall s since that last moved (``wall_since_s``)."""

    sim_time: float
    wall_since_s: float

    @property
    def reach(self) -> float:
        """The latest sim time [s] a genuine message can carry now: the sim may have run at
        most ``MAX_RTF`` since the clock last moved, so no pause of the traffic, and no restart,
        ever locks genuine messages out."""
        return self.sim_time + CLOCK_JUMP_S + MAX_RTF * max(self.wall_since_s, 0.0)


def sender_problem(cfg: MissionConfig, sender: str) -> str | None:
    """Why ``sender`` cannot be a drone of mission ``cfg`` (None if it is one)."""
    return None if sender in cfg.all_drone_ids else "no such drone in this mission"


def time_problem(sim: SimConfig, frame: int, sim_time: float, now: MissionTime) -> str | None:
    """Why a message of control frame ``frame`` at ``sim_time`` [s] cannot be from this mission
    now (None if it can): its time must be its frame's, within the mission's limit, and no
    further ahead of the coordinator's clock than ``now.reach``."""
    dt = 1.0 / sim.frame_hz
    if abs(sim_time - frame * dt) > dt / 2:
        return f"sim time {sim_time} s is not that of frame {frame}"
    if sim_time > sim.max_sim_time_s + dt:
        return f"sim time {sim_time} s is beyond the mission's {sim.max_sim_time_s} s"
    if sim_time > now.reach:
        return f"sim time {sim_time} s is far ahead of the mission's {now.sim_time:.2f} s"
    return None


def report_problem(cfg: MissionConfig, report: ObstacleReport) -> str | None:
    """Why obstacle ``report`` must not touch the map by its geometry (None if it may): its
    sensor origin in the area, no more beams than allowed, none longer than the lidar's range."""
    x, y, z = report.origin
    if not (inside_area([report.origin], cfg.forest.width_m, cfg.forest.height_m, EDGE_MARGIN_M)
            and 0 <= z <= MAX_ORIGIN_Z_M):
        return f"sensor origin {report.origin} is outside the area"
    ends = report.end_array
    if len(ends) > cfg.map.max_report_points:
        return f"{len(ends)} beams, more than {cfg.map.max_report_points}"
    if len(ends):
        reach = float(np.max(np.hypot(ends[:, 0] - x, ends[:, 1] - y)))
        if reach > cfg.sensors.lidar_range_m + RANGE_MARGIN_M:
            return f"a beam ends {reach:.1f} m from its origin, beyond the lidar's range"
    return None


def obstacles_problem(cfg: MissionConfig, report: ObstacleReport, now: MissionTime,
                      last: float | None) -> str | None:
    """Why obstacle ``report`` must not be merged (None if it may be): a drone of the mission,
    a sound geometry and time, and not older than that drone's ``last`` report merged [sim s]."""
    problem = (sender_problem(cfg, report.sender) or report_problem(cfg, report)
               or time_problem(cfg.sim, report.frame, report.sim_time, now))
    if problem is None and last is not None and report.sim_time < last:
        problem = f"sim time {report.sim_time} is older than this drone's last report"
    return problem


def person_problem(cfg: MissionConfig, report: PersonReport, now: MissionTime) -> str | None:
    """Why person ``report`` must be dropped (None if not): a drone of the mission, a position
    in the area (and between the margin under the ground and ten times it above), a sound
    time."""
    m = EDGE_MARGIN_M
    if problem := sender_problem(cfg, report.sender):
        return problem
    if not (inside_area([report.position], cfg.forest.width_m, cfg.forest.height_m, m)
            and -m <= report.position[2] <= 10 * m):
        return f"position {report.position} is outside the area"
    return time_problem(cfg.sim, report.frame, report.sim_time, now)


def status_problem(cfg: MissionConfig, status: AgentStatus, now: MissionTime) -> str | None:
    """Why agent ``status`` must be dropped (None if not): a drone of the mission, a sound
    time."""
    return (sender_problem(cfg, status.sender)
            or time_problem(cfg.sim, status.frame, status.sim_time, now))


def world_event_problem(cfg: MissionConfig, event: WorldEvent, now: MissionTime,
                        world_s: float = 0.0) -> str | None:
    """Why world ``event`` must be dropped (None if not): about no drone or one of the mission,
    a sound time. The world may be as far ahead as its own beats say it got (``world_s``
    [sim s]): it flies on without the coordinator's ticks once it found it silent."""
    if event.drone_id and event.drone_id not in cfg.all_drone_ids:
        return f"no drone {event.drone_id!r} in this mission"
    ahead = MissionTime(max(now.sim_time, world_s), now.wall_since_s)
    return time_problem(cfg.sim, event.frame, event.sim_time, ahead)


def agent_message_problem(cfg: MissionConfig, msg: ObstacleReport | PersonReport | AgentStatus,
                          now: MissionTime, last_report: float | None) -> tuple[str, str | None]:
    """The counter an agent's message is dropped under, and why it must be (None if not);
    ``last_report`` [sim s] is its sender's newest obstacle report taken."""
    if isinstance(msg, ObstacleReport):
        return "obstacles", obstacles_problem(cfg, msg, now, last_report)
    if isinstance(msg, PersonReport):
        return "person", person_problem(cfg, msg, now)
    return "status", status_problem(cfg, msg, now)
