"""Whether what an agent hears can be what it claims to be: pure checks of decoded messages.

The codec already checked each message's form (``check()``); these checks judge it against the
mission's configuration and what the agent knows (the frames it has seen, its sim time). Each
returns why the message is refused, or None to accept it; the node counts and drops the refused.
"""

from __future__ import annotations

from collections.abc import Container

import numpy as np

from common.clock import MAX_RTF
from common.config import MissionConfig, SensorConfig
from common.geometry import inside_area
from common.grid import GridGeometry
from common.messages import (
    DroneState,
    LidarScan,
    MissionStatus,
    PersonSighting,
    Task,
    Traffic,
)
from common.ticks import TICK_FRAMES

FRAME_SLACK = 48  # frames a state may lie ahead of the newest, plus MAX_RTF sim s per wall s
TASK_MARGIN_M = 1.0  # a task's waypoints may lie this far outside the area
STATE_MARGIN_M = 10.0  # a state's position may lie this far outside the area (and below ground)
CEILING_TREES = 10  # nothing flies higher than this many tree heights
MAX_TASK_AHEAD = 10_000  # a task's assignment may lie this far ahead of the newest one
CLOCK_SLACK_S = 2.0  # the coordinator's sim time may lie this far ahead of the newest state
SIGHTING_SIGMAS = 6.0  # a sighting may lie this many noise deviations beyond the detector


def state_problem(state: DroneState, cfg: MissionConfig, last_frame: int, newest_frame: int,
                  seen: Container[int], wall_since_newest_s: float) -> str | None:
    """Why ``state`` cannot be the world's, or None. ``last_frame`` is the frame answered last,
    ``newest_frame`` the newest received, ``seen`` the frames remembered, and
    ``wall_since_newest_s`` [wall s] how long ago the newest came: the world runs at most
    ``MAX_RTF`` times faster than the wall clock."""
    if state.frame <= last_frame or state.frame in seen:
        return f"frame {state.frame} already seen"
    newest = max(last_frame, newest_frame)
    reach = newest + FRAME_SLACK + MAX_RTF * cfg.sim.frame_hz * max(wall_since_newest_s, 0.0)
    if state.frame > reach:
        return f"frame {state.frame} is far ahead of frame {newest}"
    dt = cfg.sim.steps_per_frame / cfg.sim.physics_hz
    if abs(state.sim_time - state.frame * dt) > dt / 2:
        return f"sim time {state.sim_time} does not match frame {state.frame}"
    if state.sim_time > cfg.sim.max_sim_time_s + dt:
        return f"sim time {state.sim_time} is beyond the world's limit"
    z = state.position[2]
    if not (inside_area([state.position], cfg.forest.width_m, cfg.forest.height_m,
                        STATE_MARGIN_M)
            and -STATE_MARGIN_M <= z <= CEILING_TREES * cfg.forest.tree_height_m):
        return f"position {state.position} is outside the area"
    return None


def coverage_cells(cfg: MissionConfig) -> int:
    """How many coverage cells the area holds (a task's cell indices lie below)."""
    return GridGeometry(cfg.forest.width_m, cfg.forest.height_m, cfg.coverage.cell_m).size


def task_problem(task: Task, cfg: MissionConfig, cells: int, assignment: int) -> str | None:
    """Why the coordinator cannot have meant ``task``, or None: its waypoints must lie in the
    area (within ``TASK_MARGIN_M``), its altitude within reach, its cells among the ``cells``
    coverage cells, and its assignment not far ahead of the current ``assignment``."""
    if not inside_area(task.waypoint_array, cfg.forest.width_m, cfg.forest.height_m,
                       TASK_MARGIN_M):
        return "a waypoint lies outside the area"
    if task.altitude > CEILING_TREES * cfg.forest.tree_height_m:
        return f"altitude {task.altitude} m is out of reach"
    ids = task.cell_array
    if len(ids) > cells or (len(ids) and int(ids.max()) >= cells):
        return f"cells outside the {cells} coverage cells"
    if task.assignment > assignment + MAX_TASK_AHEAD:
        return f"assignment {task.assignment} is far ahead of {assignment}"
    return None


def scan_problem(scan: LidarScan, lidar: SensorConfig, state: DroneState | None) -> str | None:
    """Why ``scan`` cannot be this lidar's, or cannot be placed (``state``, the drone's state of
    the scan's frame, is None), or None."""
    if len(scan.ranges) != 4 * lidar.lidar_beams or abs(scan.max_range
                                                          - lidar.lidar_range_m) > 1e-6:
        return (f"{len(scan.ranges) // 4} beams of {scan.max_range} m, not this lidar's "
                f"{lidar.lidar_beams} of {lidar.lidar_range_m} m")
    if state is None:
        return f"no state of frame {scan.frame}"
    return None


def sighting_problem(sighting: PersonSighting, sensors: SensorConfig,
                     state: DroneState | None) -> str | None:
    """Why ``sighting`` cannot be the detector's (beyond its reach, noise allowed), or cannot be
    placed (``state``, the drone's state of its frame, is None), or None."""
    reach = sensors.detector_range_m + SIGHTING_SIGMAS * sensors.detector_noise_m * 3**0.5
    if float(np.linalg.norm(sighting.offset)) > reach:
        return f"offset {sighting.offset} beyond the detector's {sensors.detector_range_m} m"
    if state is None:
        return f"no state of frame {sighting.frame}"
    return None


def seq_problem(seq: int, update_hz: float, sim_time: float) -> str | None:
    """The coordinator sends at most ``update_hz`` map updates per sim second: why ``seq`` lies
    beyond that by ``sim_time`` [s] (the newest state's; it would stall the replica), or None."""
    most = update_hz * (sim_time + CLOCK_SLACK_S) + 1
    if seq > most:
        return f"map seq {seq} is ahead of the at most {most:.0f} sent by {sim_time:.2f} s"
    return None


def status_problem(status: MissionStatus, sim_time: float, reach_s: float) -> str | None:
    """Why the coordinator's ``status`` lies too far ahead, or None: beyond ``sim_time`` [s],
    the newest state's, by more than ``CLOCK_SLACK_S``, and beyond ``reach_s`` [s], the latest
    time the world can have reached since this agent last answered (``AgentNode._reach``:
    an agent back from a cut is behind the mission, and the coordinator's statuses are not
    forged for being ahead of it)."""
    if status.sim_time > max(sim_time + CLOCK_SLACK_S, reach_s):
        return f"sim time {status.sim_time} is ahead of ours ({sim_time})"
    return None


def traffic_problem(traffic: Traffic, cfg: MissionConfig, drone_id: str,
                    reach: int) -> str | None:
    """Why ``traffic`` cannot be the world's, or None: it comes at a tick's frame, not beyond
    ``reach`` (the furthest frame the world can be at), its sim time that frame's, and it
    lists ``drone_id`` among drones of this mission's."""
    if traffic.frame % TICK_FRAMES:
        return f"frame {traffic.frame} is not a traffic frame (every {TICK_FRAMES})"
    if traffic.frame > reach:
        return f"frame {traffic.frame} is far ahead of the states"
    dt = cfg.sim.steps_per_frame / cfg.sim.physics_hz
    if abs(traffic.sim_time - traffic.frame * dt) > dt / 2:
        return f"sim time {traffic.sim_time} does not match frame {traffic.frame}"
    if drone_id not in traffic.drone_ids:
        return f"{drone_id} is not listed"
    strangers = set(traffic.drone_ids) - set(cfg.all_drone_ids)
    if strangers:
        return f"drones not of this mission: {sorted(strangers)}"
    return None
