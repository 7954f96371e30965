"""The drone agent process: answers every state of its drone with a rotor command.

Two flights (``agents.flight.Flight``): a fixed ``--goto`` target (``agents.flight.GotoFlight``),
or the coordinator's tasks (``agents.mission.TaskFlight``). The Zenoh callback only decodes and
enqueues; ``next_state`` files what came (``agents.inputs``) and returns the newest frame whose
inputs are all held, having acted on them (reports of its scans and sightings, the
coordinator's tick, tasks and map updates of that frame); ``step(state)`` runs the flight and
the controller and publishes. What is heard is judged by ``agents.validation`` and what is said
is built by ``agents.reports``; wall time comes from the clock the node is given, and only
bounds how long it waits (what such a bound decided goes into ``nondeterminism``).
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np

from agents.budget import STEP_CPU_S
from agents.flight import Flight, FlightEnd, GotoFlight, TaskAnswer
from agents.inputs import Due, Inputs
from agents.mission import TaskFlight
from agents.reports import (
    StatusKey,
    agent_results,
    agent_status,
    obstacle_report,
    person_report,
    status_due,
    status_key,
)
from agents.validation import (
    FRAME_SLACK,
    coverage_cells,
    scan_problem,
    seq_problem,
    sighting_problem,
    state_problem,
    status_problem,
    task_problem,
)
from common.bus import Bus
from common.clock import MAX_RTF, WALL_CLOCK, WORLD_GRACE_S, Clock
from common.config import MissionConfig
from common.control import Kinematics, PidState, control_step
from common.grid import GridGeometry
from common.heartbeat import Heartbeat
from common.inbox import drain
from common.keys import AGENT_ROLE
from common.messages import (
    COORDINATOR,
    WORLD,
    AgentMode,
    Beat,
    DroneState,
    LidarScan,
    MapSnapshot,
    MapUpdate,
    MissionPhase,
    MissionStatus,
    ObstacleReport,
    PersonReport,
    PersonSighting,
    RotorCommand,
    Task,
    Tick,
    Vec3,
)
from common.occupancy import blocked_grids
from common.replica import MapReplica
from common.seeds import planner_rng
from common.ticks import closes_window, tick_fault

log = logging.getLogger(__name__)
RECENT_FRAMES = 48  # states kept to transform scans that arrive late
INFLATE_EVERY_S = 0.5  # sim s between rebuilds of the inflated map (a distance transform)
INPUT_WAIT_S = 5.0  # wall s a frame waits for an input the world or the coordinator announced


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
    return TaskFlight(cfg.flight, cfg.control, cfg.planning,
                      cfg.rescue.speed_mps if rescuer else cfg.coverage.speed_mps,
                      cfg.rescue.accel_mps2 if rescuer else cfg.coverage.accel_mps2, rest, rng,
                      0.4 * cfg.pass_radius(altitude), cfg.rescue)


@dataclass(frozen=True)
class Presence:
    """The liveliness token of the process of ``role`` appeared (``present``) or vanished."""

    role: str
    present: bool


class AgentNode:
    """Flies drone ``drone_id`` to ``target`` [m; world], holds and lands; or, without a
    target, flies the coordinator's tasks until the mission is over. ``clock`` gives wall
    time [s] (how long the world has been quiet or gone); sim time comes from the states."""

    def __init__(self, cfg: MissionConfig, bus: Bus, drone_id: str, target: Vec3 | None,
                 rng: np.random.Generator | None = None, clock: Clock = WALL_CLOCK) -> None:
        self.cfg = cfg
        self.bus = bus
        self.drone_id = drone_id
        self.wall_clock = clock
        self.inputs = Inputs()
        self.nondeterminism: list[dict] = []  # what a wall-clock bound decided: sim s, why
        self.heartbeat: Heartbeat | None = None  # while ``run`` runs
        self.final_frame: int | None = None  # a tick's frame with a final phase: fly no further
        self.coordinator_responsive = True  # it ticked or beat in time when last waited for
        self._coordinator_heard = -float("inf")  # wall time of its newest tick or beat
        self._world_heard = clock()  # wall time of the world's newest state or beat
        self._answered_wall = clock()  # wall time this agent last answered a frame
        self._overruns = 0  # planning or following steps dropped past their bounds, so far
        self._waiting_since: tuple[int, float] | None = None  # (frame, wall s) not yet due
        self._ticked = False  # a tick came: the phase follows the ticks
        self._since = 0  # the first frame the next status's report count covers
        self._reports = 0  # obstacle and person reports sent of frames since then
        if rng is None:  # one reproducible stream per drone
            rng = planner_rng(cfg, drone_id)
        self.flight: Flight = build_flight(cfg, drone_id, target, rng)
        self.phase = MissionPhase.WAITING
        self._reported: StatusKey | None = None  # of the last status sent
        self.pid = PidState()
        self.dt = cfg.sim.steps_per_frame / cfg.sim.physics_hz
        self.last_frame = -1
        self.clock = 0.0  # sim time [s] of the newest state received
        self._state_wall = clock()  # wall time [s] the newest state came
        self._unheard: list[PersonReport] = []  # sent while the coordinator was gone
        self.cells = coverage_cells(cfg)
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
        topics: list[tuple[str, type]] = [(keys.drone_state(drone_id), DroneState),
                                          (keys.drone_scan(drone_id), LidarScan),
                                          (keys.map_update, MapUpdate),
                                          (keys.mission_tick, Tick),
                                          (keys.beat(WORLD), Beat),
                                          (keys.beat(COORDINATOR), Beat)]
        if target is None:
            topics += [(keys.drone_task(drone_id), Task), (keys.mission_status, MissionStatus),
                       (keys.drone_sighting(drone_id), PersonSighting)]
        for key, cls in topics:
            bus.subscribe(key, cls, self._enqueue)
        self.expects_coordinator = target is None  # a task flight waits for it at the start
        self.coordinator_present: bool | None = None  # None: not seen yet
        self.world_gone_at: float | None = None  # wall time the world's token vanished
        for role in (WORLD, COORDINATOR):
            bus.watch_presence(role, (role,), self._presence_sink(role))  # its id: the role
        self._token = bus.declare_token(AGENT_ROLE, drone_id)  # last: we are ready to answer

    def _enqueue(self, _key: str, msg: object) -> None:
        self.inbox.put(msg)

    @property
    def synced(self) -> bool:
        """Whether the agent follows the coordinator's ticks: it is there and alive."""
        return bool(self.coordinator_present) and self.coordinator_responsive

    def note_nondeterminism(self, why: str) -> None:
        """A wall-clock bound decided something: the run is no longer repeatable."""
        log.warning("%s: nondeterministic from %.2f s sim: %s", self.drone_id, self.clock, why)
        self.nondeterminism.append({"sim_time_s": round(self.clock, 3), "why": why})

    def _presence_sink(self, role: str) -> Callable[[str, bool], None]:
        return lambda _id, present: self.inbox.put(Presence(role, present))

    def step(self, state: DroneState) -> None:
        """Answer one frame's state with a rotor command (and now and then a status)."""
        if state.frame <= self.last_frame:
            return  # an old frame: already answered a newer one
        self.last_frame = state.frame
        self._answered_wall = self.wall_clock()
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
        overruns = self.flight.record().overruns
        if overruns > self._overruns:  # a bound on CPU time may have decided it: say so
            self._overruns = overruns
            self.note_nondeterminism("a planning or following step overran its own bound "
                                     f"({overruns} so far)")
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
            rpm = (float(out[0]), float(out[1]), float(out[2]), float(out[3]))
        self._cmd.put(RotorCommand(self.drone_id, state.frame, rpm, self.flight.take_drop()))
        if status_due(state.frame, status_key(self.flight), self._reported) or closes_window(
                state.frame):
            self._send_status(state)

    def _send_status(self, state: DroneState) -> None:
        """A status as of ``state``'s frame, counting the reports sent since the last one."""
        self._reported = status_key(self.flight)
        self._status.put(agent_status(self.drone_id, state, self.flight,
                                      sum(self.bus.dropped.values()), self._since,
                                      self._reports))
        self._since, self._reports = state.frame + 1, 0

    def _count_report(self, frame: int) -> None:
        if frame >= self._since:
            self._reports += 1

    def take_task(self, task: Task) -> None:
        """Validate the coordinator's task (the codec checked its form) and hand it on."""
        key = self.bus.keys.drone_task(self.drone_id)
        problem = task_problem(task, self.cfg, self.cells, self.flight.assignment)
        if problem is not None:
            self.bus.reject("task", key, problem)
            return
        answer = self.flight.assign(task)
        if answer is TaskAnswer.REFUSED:
            self.bus.reject("task", key, "this agent flies a fixed target")
        elif answer is TaskAnswer.STALE:
            log.info("%s: stale task %d ignored (now %d)", self.drone_id, task.assignment,
                     self.flight.assignment)

    def report_scan(self, scan: LidarScan) -> ObstacleReport | None:
        """Turn a scan into an obstacle report in the world frame, using the drone's state of
        the same frame; None on the ground (it would map the grass) or without that state
        (then counted as dropped, like a scan that does not fit the lidar)."""
        state = self.recent.get(scan.frame)
        problem = scan_problem(scan, self.cfg.sensors, state)
        if problem is not None or state is None:
            self.bus.reject("scan", self.bus.keys.drone_scan(self.drone_id), str(problem))
            return None
        report = obstacle_report(self.drone_id, scan, state)
        if report is not None:
            self._obstacles.put(report)
            self._count_report(report.frame)
        return report

    def report_person(self, sighting: PersonSighting) -> PersonReport | None:
        """A sighting (heading frame) as a world-frame person report, using the drone's state
        of the same frame; None (counted as dropped) without that state or out of the
        detector's reach."""
        state = self.recent.get(sighting.frame)
        problem = sighting_problem(sighting, self.cfg.sensors, state)
        if problem is not None or state is None:
            self.bus.reject("sighting", self.bus.keys.drone_sighting(self.drone_id),
                            str(problem))
            return None
        report = person_report(self.drone_id, sighting, state)
        self._persons.put(report)
        self._count_report(report.frame)
        if self.coordinator_present is False:  # nobody heard it: again when it is back
            self._unheard.append(report)
        return report

    def _file_update(self, update: MapUpdate) -> None:
        self.map.check(update)
        self._check_seq(update.seq)
        self.inputs.add(update)

    def _apply_update(self, update: MapUpdate) -> None:
        if self.map.apply(update):
            self._map_dirty = True

    def _check_seq(self, seq: int) -> None:
        problem = seq_problem(seq, self.cfg.map.update_hz, self.clock)
        if problem is not None:
            raise ValueError(problem)

    def _load_snapshot(self, snapshot: MapSnapshot) -> None:
        self._check_seq(snapshot.seq)
        self.map.load(snapshot)
        self.inputs.map_taken = max(self.inputs.map_taken, self.map.seq)

    def _sync_map(self) -> None:
        if self.map.needs_snapshot:
            self.note_nondeterminism(f"map update {self.map.seq + 1} missing: asked for a "
                                     "snapshot")
            with self._waiting():
                snapshot = self.bus.query(self.bus.keys.map_snapshot, MapSnapshot, timeout=1.0)
            if snapshot is not None:
                self._guard(self._load_snapshot, snapshot)
                self._map_dirty = True

    def _guard(self, apply: Callable[[Any], None], msg: object) -> None:
        try:
            apply(msg)
        except ValueError as exc:  # a well-formed message that does not fit our map
            self.bus.reject("map", self.bus.keys.map_update, str(exc))

    def state_problem(self, state: DroneState) -> str | None:
        """Why ``state`` cannot be the world's (the codec checked its form), or None."""
        return state_problem(state, self.cfg, self.last_frame, self.newest_frame, self.recent,
                             self.wall_clock() - self._state_wall)

    def next_state(self, timeout: float) -> DroneState | None:
        """File everything in the inbox (waiting up to ``timeout`` wall s for something to
        arrive) and return the newest state whose frame's inputs are all held, having acted on
        them (``agents.inputs``); None while it waits for one."""
        with self._waiting():
            items = drain(self.inbox, timeout)
        for msg in items:
            self._file(msg)
        while self.recent:  # forget the oldest (states come in frame order)
            oldest = next(iter(self.recent))
            if oldest >= self.last_frame - RECENT_FRAMES:
                break
            del self.recent[oldest]
        self._sync_map()
        frame = self.inputs.newest()
        if frame is None:
            return None
        synced = self._still_synced(frame)
        missing = self.inputs.missing(frame, synced)
        if missing is not None:
            if self._waiting_since is None or self._waiting_since[0] != frame:
                self._waiting_since = (frame, self.wall_clock())
            if missing.startswith("tick") or (
                    self.wall_clock() - self._waiting_since[1] < INPUT_WAIT_S):
                return None  # (the coordinator is alive: ``_still_synced``)
            self.note_nondeterminism(f"answered frame {frame} without {missing} after "
                                     f"{INPUT_WAIT_S:g} s")
        self._waiting_since = None
        due = self.inputs.take(frame, synced)
        self._act_on(due)
        return due.state

    def _still_synced(self, frame: int) -> bool:
        """Whether frame ``frame`` waits for the coordinator's tick: not once the coordinator
        gave no sign of life (a tick, a beat) for ``sim.cmd_timeout_s`` while waited for."""
        if not self.synced:
            return False
        missing = self.inputs.missing(frame, True)
        if missing is None or not missing.startswith("tick"):
            return True
        since = self._waiting_since[1] if (self._waiting_since is not None
                                           and self._waiting_since[0] == frame) else None
        if since is None:
            if self.heartbeat is not None:
                self.heartbeat.beat()  # the coordinator hears at once how far we got
            return True
        if self.wall_clock() - max(since, self._coordinator_heard) < self.cfg.sim.cmd_timeout_s:
            return True
        self.coordinator_responsive = False
        self.note_nondeterminism(f"the coordinator silent: no tick for frame {frame} and no "
                                 f"sign of life for {self.cfg.sim.cmd_timeout_s:g} s")
        return False

    def _act_on(self, due: Due) -> None:
        """Act on what is due at a frame, in a fixed order: sensor reports, the coordinator's
        ticks (the phase), its tasks, its map updates."""
        for scan in due.scans:
            self.report_scan(scan)
        for sighting in due.sightings:
            self.report_person(sighting)
        for tick in due.ticks:
            self.phase = MissionPhase(tick.phase)
        for task in due.tasks:
            self.take_task(task)
        for update in due.updates:
            self._apply_update(update)

    def _file(self, msg: object) -> None:
        """Check one message from the inbox and hold it until due (or act on it at once: the
        presence of the others, beats, the mission status before any tick)."""
        if isinstance(msg, DroneState):
            problem = self.state_problem(msg)
            if problem is not None:
                self.bus.reject("state", self.bus.keys.drone_state(self.drone_id), problem)
                return
            self.recent[msg.frame] = msg
            self.newest_frame = max(self.newest_frame, msg.frame)
            self.clock = max(self.clock, msg.sim_time)
            self._state_wall = self._world_heard = self.wall_clock()
            if msg.frame > self.last_frame:
                self.inputs.add(msg)
        elif isinstance(msg, LidarScan | PersonSighting):
            if msg.frame <= self.last_frame:  # late: its frame is answered, report it now
                if isinstance(msg, LidarScan):
                    self.report_scan(msg)
                else:
                    self.report_person(msg)
            elif msg.frame > self._reach():
                kind = "scan" if isinstance(msg, LidarScan) else "sighting"
                key = (self.bus.keys.drone_scan if kind == "scan"
                       else self.bus.keys.drone_sighting)(self.drone_id)
                self.bus.reject(kind, key, f"frame {msg.frame} is far ahead of the states")
            else:
                self.inputs.add(msg)
        elif isinstance(msg, Task):
            if msg.frame > self._reach():
                self.bus.reject("task", self.bus.keys.drone_task(self.drone_id),
                                f"frame {msg.frame} is too far ahead")
            else:
                self.inputs.add(msg)
        elif isinstance(msg, MapUpdate):
            self._guard(self._file_update, msg)
        elif isinstance(msg, Tick):
            self._coordinator_heard = self.wall_clock()
            self.coordinator_responsive = True
            problem = tick_fault(msg, self._reach())
            if problem is not None:
                self.bus.reject("tick", self.bus.keys.mission_tick, problem)
            elif msg.frame > self.last_frame and self.coordinator_present:
                self._ticked = True
                self.inputs.add(msg)
                if MissionPhase(msg.phase).final and self.final_frame is None:
                    self.final_frame = msg.frame  # the world flies no further
        elif isinstance(msg, Beat):
            if msg.sender == WORLD:
                self._world_heard = self.wall_clock()
            else:
                self._coordinator_heard = self.wall_clock()
                self.coordinator_responsive = True
        elif isinstance(msg, MissionStatus):
            problem = status_problem(msg, self.clock)
            if problem is not None:
                self.bus.reject("status", self.bus.keys.mission_status, problem)
            elif not self._ticked:  # (a coordinator that ticks says the phase in its ticks)
                self.phase = MissionPhase(msg.phase)
        elif isinstance(msg, Presence) and msg.role == COORDINATOR:
            self._on_coordinator(msg.present)
        elif isinstance(msg, Presence):
            self.world_gone_at = None if msg.present else self.wall_clock()

    def _reach(self) -> int:
        """The furthest frame an input from the world or the coordinator can be stamped with
        now: as far as the world can have flown since this agent last answered a frame (it
        may have been stopped, the world going on without it), at least a second's worth."""
        since = max(self.wall_clock() - self._answered_wall, 1.0)
        return (max(self.newest_frame, self.last_frame) + FRAME_SLACK
                + int(MAX_RTF * self.cfg.sim.frame_hz * since))

    def _waiting(self) -> contextlib.AbstractContextManager[None]:
        return contextlib.nullcontext() if self.heartbeat is None else self.heartbeat.waiting()

    def _on_coordinator(self, present: bool) -> None:
        """The coordinator's liveliness token came or went: without it a scout finishes the
        cell ahead and holds; when it is back (restarted from its journal) it goes on."""
        was, self.coordinator_present = self.coordinator_present, present
        if was is None or was == present:
            return
        if present:
            log.info("%s: the coordinator is back: going on (%d person reports sent again)",
                     self.drone_id, len(self._unheard))
            self.note_nondeterminism("the coordinator was gone and is back")
            self.coordinator_responsive = True
            if self.last_frame in self.recent:  # it hears at once how far we got
                self._send_status(self.recent[self.last_frame])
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
        return {**agent_results(self.drone_id, self.flight.record(), self.bus.dropped,
                                self.bus.sent), "nondeterminism": self.nondeterminism}

    def run(self, stop: threading.Event) -> Outcome:
        """Fly until landed after arriving, the sim-time limit, the world's loss, or ``stop``;
        then withdraw the liveliness token, so that the world no longer waits for this agent."""
        self.heartbeat = Heartbeat(self.bus, self.drone_id, step_cpu_s=2 * STEP_CPU_S)
        try:
            self._await_coordinator(stop)
            return self._fly(stop)
        finally:
            self.heartbeat.close()
            self.heartbeat = None  # the loop's thread is done: its CPU clock is gone
            self._token.undeclare()

    def _await_coordinator(self, stop: threading.Event) -> None:
        """A task flight first waits (``sim.startup_timeout_s``) for the coordinator: it must
        follow its ticks from the first."""
        deadline = self.wall_clock() + self.cfg.sim.startup_timeout_s
        while self.expects_coordinator and not self.coordinator_present and not stop.is_set():
            if self.wall_clock() > deadline:
                self.note_nondeterminism("started without the coordinator after "
                                         f"{self.cfg.sim.startup_timeout_s:g} s")
                return
            with self._waiting():
                items = drain(self.inbox, 0.1)
            for msg in items:
                self._file(msg)

    def _fly(self, stop: threading.Event) -> Outcome:
        first_wait = self.cfg.sim.startup_timeout_s + self.cfg.flight.world_timeout_s
        self._world_heard = self.wall_clock()
        while not stop.is_set():
            state = self.next_state(0.1)
            if (self.final_frame is not None and self.last_frame + 1 >= self.final_frame) or (
                    self.phase.final and self.final_frame is None):
                log.info("%s: mission %s, mode %s", self.drone_id, self.phase.value,
                         self.flight.mode.value)
                return Outcome.MISSION_OVER
            gone = self.world_gone_at
            if gone is not None and self.wall_clock() - gone > WORLD_GRACE_S:
                log.error("%s: the world process is gone (its liveliness token vanished); "
                          "nothing left to fly", self.drone_id)
                return Outcome.WORLD_LOST
            if state is None:
                quiet = self.wall_clock() - self._world_heard
                if quiet > (first_wait if self.last_frame < 0 else self.cfg.flight.world_timeout_s):
                    log.error("%s: no state from the world for %.1f s", self.drone_id, quiet)
                    return Outcome.WORLD_LOST
                continue
            self.step(state)
            if self.heartbeat is not None:
                self.heartbeat.progress(state.frame)
            end = self.flight.ended(state.sim_time)
            if end is FlightEnd.UNREACHABLE:
                log.error("%s: target %s unreachable: %s", self.drone_id, self.flight.target,
                          self.flight.detail)
            elif end is FlightEnd.TIME_LIMIT:
                log.error("%s: not done after %.1f s of sim time (mode %s)", self.drone_id,
                          self.cfg.flight.time_limit_s, self.flight.mode.value)
            if end is not None:
                return Outcome(end.value)
        return Outcome.STOPPED
