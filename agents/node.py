"""The drone agent process: answers every state of its drone with a rotor command.

Two flights: a fixed ``--goto`` target (``agents.flight.GotoFlight``), or the coordinator's
tasks (``agents.mission.TaskFlight``). The Zenoh callback only decodes and enqueues;
``step(state)`` runs the flight and the controller and publishes; ``run`` drains the inbox,
always acting on the newest state.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from agents.flight import GotoFlight
from agents.mission import TaskFlight
from common.bus import Bus
from common.config import MissionConfig
from common.control import Kinematics, PidState, control_step
from common.frames import beam_ends, heading_to_world, yaw_of
from common.grid import GridGeometry
from common.inbox import drain
from common.messages import (
    AgentMode,
    AgentStatus,
    DroneState,
    LidarScan,
    MapSnapshot,
    MapUpdate,
    MissionPhase,
    MissionStatus,
    ObstacleReport,
    PackageDrop,
    PersonReport,
    PersonSighting,
    RotorCommand,
    Task,
    Vec3,
)
from common.occupancy import blocked_grids
from common.replica import MapReplica

log = logging.getLogger(__name__)
STATUS_EVERY = 24  # frames between status messages (2 Hz at 48 Hz)
RECENT_FRAMES = 48  # states kept to transform scans that arrive late
FRAME_SLACK = 48  # frames a state may lie ahead of the newest, plus...
MAX_RTF = 1000.0  # ...this many sim s per wall s since it came (the config's top speed)
WORLD_GRACE_S = 1.0  # wall s the world's token may be gone before the mission's end arrives
MIN_REPORT_ALTITUDE_M = 0.3  # below this the levelled lidar would sweep the ground clutter
INFLATE_EVERY_S = 0.5  # sim s between rebuilds of the inflated map (a distance transform)
TASK_MARGIN_M = 1.0  # a task's waypoints may lie this far outside the area
STATE_MARGIN_M = 10.0  # a state's position may lie this far outside the area
MAX_TASK_AHEAD = 10_000  # a task's assignment may lie this far ahead of the newest one
CLOCK_SLACK_S = 2.0  # the coordinator's sim time may lie this far ahead of the newest state
SIGHTING_SIGMAS = 6.0  # a sighting may lie this many noise deviations beyond the detector


class Outcome(StrEnum):
    ARRIVED = "arrived"
    MISSION_OVER = "mission_over"  # the coordinator ended the mission
    UNREACHABLE = "unreachable"
    TIME_LIMIT = "time_limit"
    WORLD_LOST = "world_lost"
    STOPPED = "stopped"


@dataclass(frozen=True)
class Presence:
    """The liveliness token of the process of ``role`` appeared (``present``) or vanished."""

    role: str
    present: bool


class AgentNode:
    """Flies drone ``drone_id`` to ``target`` [m; world], holds and lands; or, without a
    target, flies the coordinator's tasks until the mission is over."""

    def __init__(self, cfg: MissionConfig, bus: Bus, drone_id: str, target: Vec3 | None,
                 rng: np.random.Generator | None = None) -> None:
        self.cfg = cfg
        self.bus = bus
        self.drone_id = drone_id
        if rng is None:  # one reproducible stream per drone
            rng = np.random.default_rng([cfg.seed, cfg.all_drone_ids.index(drone_id)])
        rest = cfg.drone.height_m / 2
        self.flight: GotoFlight | TaskFlight
        if target is not None:
            self.flight = GotoFlight(target, cfg.flight, cfg.control, rest, cfg.planning, rng)
        else:
            altitude = cfg.altitude(cfg.all_drone_ids.index(drone_id))
            rescuer = drone_id in cfg.rescuer_ids
            self.flight = TaskFlight(
                cfg.flight, cfg.control, cfg.planning,
                cfg.rescue.speed_mps if rescuer else cfg.coverage.speed_mps,
                cfg.rescue.accel_mps2 if rescuer else cfg.coverage.accel_mps2, rest, rng,
                0.4 * cfg.pass_radius(altitude), cfg.rescue)
        self.phase = MissionPhase.WAITING
        self._reported: tuple = ()  # (assignment, progress) of the last status sent
        self.pid = PidState()
        self.dt = cfg.sim.steps_per_frame / cfg.sim.physics_hz
        self.last_frame = -1
        self.clock = 0.0  # sim time [s] of the newest state received
        self._state_wall = time.monotonic()  # wall time [s] the newest state came
        self._unheard: list[PersonReport] = []  # sent while the coordinator was gone
        self.cells = GridGeometry(cfg.forest.width_m, cfg.forest.height_m,
                                  cfg.coverage.cell_m).size  # coverage cells
        self.recent: dict[int, DroneState] = {}  # the last few states by frame
        self.newest_frame = -1  # of the states received
        self.map = MapReplica(GridGeometry(cfg.forest.width_m, cfg.forest.height_m,
                                           cfg.map.resolution_m))
        self._map_dirty = True  # the inflated map must be (re)built from the replica
        self._next_inflate = 0.0  # sim time [s] of the next rebuild at the earliest
        self.inbox: queue.SimpleQueue[object] = queue.SimpleQueue()
        keys = bus.keys
        self._cmd = bus.publisher(keys.drone_cmd(drone_id))
        self._status = bus.publisher(keys.drone_status(drone_id))
        self._obstacles = bus.publisher(keys.drone_obstacles(drone_id))
        self._persons = bus.publisher(keys.drone_person(drone_id))
        self._drop = bus.publisher(keys.drone_drop(drone_id))
        topics: list[tuple[str, type]] = [(keys.drone_state(drone_id), DroneState),
                                          (keys.drone_scan(drone_id), LidarScan),
                                          (keys.map_update, MapUpdate)]
        if target is None:
            topics += [(keys.drone_task(drone_id), Task), (keys.mission_status, MissionStatus),
                       (keys.drone_sighting(drone_id), PersonSighting)]
        for key, cls in topics:
            bus.subscribe(key, cls, lambda _k, m: self.inbox.put(m))
        self.coordinator_present: bool | None = None  # None: not seen yet
        self.world_gone_at: float | None = None  # wall time the world's token vanished
        for role in ("world", "coordinator") if target is None else ("world",):
            bus.watch_alive(keys.all_alive(role),
                            lambda _id, up, role=role: self.inbox.put(Presence(role, up)))
        self._token = bus.declare_token("agent", drone_id)  # last: we are ready to answer

    def step(self, state: DroneState) -> None:
        """Answer one frame's state with a rotor command (and now and then a status)."""
        if state.frame <= self.last_frame:
            return  # an old frame: already answered a newer one
        self.last_frame = state.frame
        kin = Kinematics.from_state(state.position, state.orientation, state.velocity,
                                    state.angular_velocity)
        if self._map_dirty and state.sim_time >= self._next_inflate:
            self._map_dirty = False
            self._next_inflate = state.sim_time + INFLATE_EVERY_S
            inflation = self.cfg.planning.inflation_m
            check, plan = blocked_grids(self.map.geometry, self.map.states,
                                        (inflation, inflation + self.cfg.planning.slack_m))
            self.flight.update_map(check, plan)
        before = self.flight.mode
        sp = self.flight.update(state.sim_time, kin.position, kin.velocity, self.dt)
        if self.flight.mode is not before:
            log.info("%s: %s at %.2f s, position %s", self.drone_id, self.flight.mode.value,
                     state.sim_time, np.round(kin.position, 3))
            if before is AgentMode.IDLE:
                self.pid = PidState()
        if sp is None:
            rpm = (0.0, 0.0, 0.0, 0.0)
        else:
            out, self.pid = control_step(self.cfg.drone, self.cfg.control, kin, sp, self.pid,
                                         self.dt)
            rpm = tuple(float(w) for w in out)
        self._cmd.put(RotorCommand(self.drone_id, state.frame, rpm))  # type: ignore[arg-type]
        if isinstance(self.flight, TaskFlight) and self.flight.drop_pending:
            self.flight.drop_pending = False
            self._drop.put(PackageDrop(self.drone_id, state.frame))
        self._maybe_status(state)

    def _maybe_status(self, state: DroneState) -> None:
        """Publish the status every ``STATUS_EVERY`` frames, at the end of a goto flight and
        whenever the task's progress or mode changes."""
        fl = self.flight
        goto = isinstance(fl, GotoFlight)
        now = (0, 0, fl.mode, fl.done) if goto else (fl.assignment, fl.progress, fl.mode,
                                                     fl.arrived)
        if state.frame % STATUS_EVERY != 0 and now == self._reported:
            return
        self._reported = now
        if isinstance(fl, GotoFlight):
            replans = fl.navigator.replans if fl.navigator is not None else 0
            status = AgentStatus(self.drone_id, state.frame, state.sim_time, fl.mode.value,
                                 fl.target, fl.arrived, fl.unreachable, 0, 0, (), replans,
                                 sum(self.bus.dropped.values()))
        else:
            status = AgentStatus(self.drone_id, state.frame, state.sim_time, fl.mode.value,
                                 fl.target, fl.arrived, fl.detail, fl.assignment, fl.progress,
                                 fl.skipped, fl.planning_totals()["replans"],
                                 sum(self.bus.dropped.values()))
        self._status.put(status)

    def take_task(self, task: Task) -> None:
        """Validate the coordinator's task (the codec checked its form) and hand it on."""
        key = self.bus.keys.drone_task(self.drone_id)
        if not isinstance(self.flight, TaskFlight):
            self.bus.reject("task", key, "this agent flies a fixed target")
            return
        w, h, m = self.cfg.forest.width_m, self.cfg.forest.height_m, TASK_MARGIN_M
        points = task.waypoint_array
        if len(points) and not ((points[:, 0] >= -m).all() and (points[:, 0] <= w + m).all()
                                and (points[:, 1] >= -m).all() and (points[:, 1] <= h + m).all()):
            self.bus.reject("task", key, "a waypoint lies outside the area")
            return
        if task.altitude > 10 * self.cfg.forest.tree_height_m:
            self.bus.reject("task", key, f"altitude {task.altitude} m is out of reach")
            return
        cells = task.cell_array
        if len(cells) > self.cells or (len(cells) and int(cells.max()) >= self.cells):
            self.bus.reject("task", key, f"cells outside the {self.cells} coverage cells")
            return
        if task.assignment > self.flight.assignment + MAX_TASK_AHEAD:
            self.bus.reject("task", key, f"assignment {task.assignment} is far ahead of "
                                         f"{self.flight.assignment}")
            return
        if not self.flight.assign(task):
            log.info("%s: stale task %d ignored (now %d)", self.drone_id, task.assignment,
                     self.flight.assignment)

    def report_scan(self, scan: LidarScan) -> ObstacleReport | None:
        """Turn a scan into an obstacle report in the world frame, using the drone's state of
        the same frame; None on the ground (it would map the grass) or without that state
        (then counted as dropped, like a scan that does not fit the lidar)."""
        key, lidar = self.bus.keys.drone_scan(self.drone_id), self.cfg.sensors
        state = self.recent.get(scan.frame)
        if len(scan.ranges) != 4 * lidar.lidar_beams or abs(scan.max_range
                                                              - lidar.lidar_range_m) > 1e-6:
            self.bus.reject("scan", key, f"{len(scan.ranges) // 4} beams of {scan.max_range} m, "
                                         f"not this lidar's {lidar.lidar_beams} of "
                                         f"{lidar.lidar_range_m} m")
            return None
        if state is None:
            self.bus.reject("scan", key, f"no state of frame {scan.frame}")
            return None
        if state.position[2] < MIN_REPORT_ALTITUDE_M:
            return None
        ranges = scan.range_array
        ends = heading_to_world(beam_ends(ranges, scan.angle_min, scan.angle_step),
                                state.position, yaw_of(state.orientation))
        report = ObstacleReport(self.drone_id, scan.frame, scan.sim_time, state.position,
                                ends[:, :2].astype("<f4").tobytes(),
                                (ranges < scan.max_range).astype(np.uint8).tobytes())
        self._obstacles.put(report)
        return report

    def report_person(self, sighting: PersonSighting) -> PersonReport | None:
        """A sighting (heading frame) as a world-frame person report, using the drone's state
        of the same frame; None (counted as dropped) without that state or out of the
        detector's reach."""
        key, sensors = self.bus.keys.drone_sighting(self.drone_id), self.cfg.sensors
        reach = sensors.detector_range_m + SIGHTING_SIGMAS * sensors.detector_noise_m * 3**0.5
        state = self.recent.get(sighting.frame)
        if float(np.linalg.norm(sighting.offset)) > reach:
            self.bus.reject("sighting", key, f"offset {sighting.offset} beyond the detector's "
                                             f"{sensors.detector_range_m} m")
            return None
        if state is None:
            self.bus.reject("sighting", key, f"no state of frame {sighting.frame}")
            return None
        where = heading_to_world(np.array([sighting.offset]), state.position,
                                 yaw_of(state.orientation))[0]
        report = PersonReport(self.drone_id, sighting.frame, sighting.sim_time,
                              (float(where[0]), float(where[1]), float(where[2])))
        self._persons.put(report)
        if self.coordinator_present is False:  # nobody heard it: again when it is back
            self._unheard.append(report)
        return report

    def _apply_update(self, update: MapUpdate) -> None:
        self.map.check(update)
        self._check_seq(update.seq)
        if self.map.apply(update):
            self._map_dirty = True

    def _check_seq(self, seq: int) -> None:
        """The coordinator sends at most ``map.update_hz`` updates per sim second: refuse a
        ``seq`` beyond that by the newest state's sim time (it would stall the replica)."""
        most = self.cfg.map.update_hz * (self.clock + CLOCK_SLACK_S) + 1
        if seq > most:
            raise ValueError(f"map seq {seq} is ahead of the at most {most:.0f} sent by "
                             f"{self.clock:.2f} s")

    def _load_snapshot(self, snapshot: MapSnapshot) -> None:
        self._check_seq(snapshot.seq)
        self.map.load(snapshot)

    def _sync_map(self) -> None:
        if self.map.needs_snapshot:
            snapshot = self.bus.query(self.bus.keys.map_snapshot, MapSnapshot, timeout=1.0)
            if snapshot is not None:
                self._guard(self._load_snapshot, snapshot)
                self._map_dirty = True

    def _guard(self, apply, msg) -> None:
        try:
            apply(msg)
        except ValueError as exc:  # a well-formed message that does not fit our map
            self.bus.reject("map", self.bus.keys.map_update, str(exc))

    def state_problem(self, state: DroneState) -> str | None:
        """Why ``state`` cannot be the world's (the codec checked its form), or None."""
        if state.frame <= self.last_frame or state.frame in self.recent:
            return f"frame {state.frame} already seen"
        newest = max(self.last_frame, self.newest_frame)
        reach = newest + FRAME_SLACK + MAX_RTF * self.cfg.sim.frame_hz * max(
            time.monotonic() - self._state_wall, 0.0)
        if state.frame > reach:
            return f"frame {state.frame} is far ahead of frame {newest}"
        if abs(state.sim_time - state.frame * self.dt) > self.dt / 2:
            return f"sim time {state.sim_time} does not match frame {state.frame}"
        if state.sim_time > self.cfg.sim.max_sim_time_s + self.dt:
            return f"sim time {state.sim_time} is beyond the world's limit"
        x, y, z = state.position
        w, h, m = self.cfg.forest.width_m, self.cfg.forest.height_m, STATE_MARGIN_M
        if not (-m <= x <= w + m and -m <= y <= h + m
                and -m <= z <= 10 * self.cfg.forest.tree_height_m):
            return f"position {state.position} is outside the area"
        return None

    def next_state(self, timeout: float) -> DroneState | None:
        """Handle everything in the inbox and return the newest state (older ones are only
        remembered), waiting up to ``timeout`` for something to arrive."""
        newest = None
        for msg in drain(self.inbox, timeout):
            if isinstance(msg, DroneState):
                problem = self.state_problem(msg)
                if problem is not None:
                    self.bus.reject("state", self.bus.keys.drone_state(self.drone_id), problem)
                    continue
                self.recent[msg.frame] = msg
                self.newest_frame = max(self.newest_frame, msg.frame)
                self.clock = max(self.clock, msg.sim_time)
                self._state_wall = time.monotonic()
                if newest is None or msg.frame > newest.frame:
                    newest = msg
            elif isinstance(msg, LidarScan):
                self.report_scan(msg)
            elif isinstance(msg, PersonSighting):
                self.report_person(msg)
            elif isinstance(msg, MapUpdate):
                self._guard(self._apply_update, msg)
            elif isinstance(msg, Task):
                self.take_task(msg)
            elif isinstance(msg, MissionStatus):
                if msg.sim_time > self.clock + CLOCK_SLACK_S:
                    self.bus.reject("status", self.bus.keys.mission_status,
                                    f"sim time {msg.sim_time} is ahead of ours ({self.clock})")
                else:
                    self.phase = MissionPhase(msg.phase)
            elif isinstance(msg, Presence) and msg.role == "coordinator":
                self._on_coordinator(msg.present)
            elif isinstance(msg, Presence):
                self.world_gone_at = None if msg.present else time.monotonic()
        while self.recent:  # forget the oldest (states come in frame order)
            oldest = next(iter(self.recent))
            if oldest >= self.last_frame - RECENT_FRAMES:
                break
            del self.recent[oldest]
        self._sync_map()
        return newest

    def _on_coordinator(self, present: bool) -> None:
        """The coordinator's liveliness token came or went: without it a scout finishes the
        cell ahead and holds; when it is back (restarted from its journal) it goes on."""
        was, self.coordinator_present = self.coordinator_present, present
        if not isinstance(self.flight, TaskFlight) or was is None or was == present:
            return
        if present:
            log.info("%s: the coordinator is back: going on (%d person reports sent again)",
                     self.drone_id, len(self._unheard))
            self.flight.resume()
            for report in self._unheard:
                self._persons.put(report)
            self._unheard.clear()
        else:
            log.warning("%s: the coordinator is gone: finishing the cell ahead, then holding",
                        self.drone_id)
            self.flight.pause()

    def results(self) -> dict:
        """Planning figures of this agent's flight, for the mission report."""
        fl = self.flight
        rescues = fl.rescues if isinstance(fl, TaskFlight) else []
        if isinstance(fl, TaskFlight):
            ms, totals = fl.planning_ms, fl.planning_totals()
        else:
            nav = fl.navigator
            ms = nav.planning_ms if nav else []
            totals = {"legs": len(nav.plans) if nav else 0, "replans": nav.replans if nav else 0,
                      "skipped": len(nav.skipped) if nav else 0}
        return {"drone_id": self.drone_id, "planning_ms": [round(v, 3) for v in ms], **totals,
                "rescues": rescues, "bus_dropped": dict(self.bus.dropped),
                "bus_sent": dict(self.bus.sent)}

    def run(self, stop: threading.Event) -> Outcome:
        """Fly until landed after arriving, the sim-time limit, the world's loss, or ``stop``;
        then withdraw the liveliness token, so that the world no longer waits for this agent."""
        try:
            return self._fly(stop)
        finally:
            self._token.undeclare()

    def _fly(self, stop: threading.Event) -> Outcome:
        limit = self.cfg.flight.time_limit_s
        first_wait = self.cfg.sim.startup_timeout_s + self.cfg.flight.world_timeout_s
        heard = time.monotonic()
        while not stop.is_set():
            state = self.next_state(0.1)
            if isinstance(self.flight, TaskFlight) and self.phase.final:
                log.info("%s: mission %s, mode %s", self.drone_id, self.phase.value,
                         self.flight.mode.value)
                return Outcome.MISSION_OVER
            gone = self.world_gone_at
            if gone is not None and time.monotonic() - gone > WORLD_GRACE_S:
                log.error("%s: the world process is gone (its liveliness token vanished); "
                          "nothing left to fly", self.drone_id)
                return Outcome.WORLD_LOST
            if state is None:
                quiet = time.monotonic() - heard
                if quiet > (first_wait if self.last_frame < 0 else self.cfg.flight.world_timeout_s):
                    log.error("%s: no state from the world for %.1f s", self.drone_id, quiet)
                    return Outcome.WORLD_LOST
                continue
            heard = time.monotonic()
            self.step(state)
            if isinstance(self.flight, TaskFlight):
                continue
            if self.flight.done and self.flight.arrived:
                return Outcome.ARRIVED
            if self.flight.done and self.flight.unreachable:
                log.error("%s: target %s unreachable: %s", self.drone_id, self.flight.target,
                          self.flight.unreachable)
                return Outcome.UNREACHABLE
            if state.sim_time > limit:
                log.error("%s: not done after %.1f s of sim time (mode %s)", self.drone_id,
                          limit, self.flight.mode.value)
                return Outcome.TIME_LIMIT
        return Outcome.STOPPED
