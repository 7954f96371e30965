"""The drone agent process: answers every state of its drone with a rotor command.

Two flights (``agents.flight.Flight``, built by ``agents.setup.build_flight``): a fixed
``--goto`` target, or the coordinator's tasks. The Zenoh callback only decodes and enqueues;
``next_state`` files what came (``agents.inputs``) and returns the newest frame whose inputs are
all held, having acted on them (reports of its scans and sightings, the coordinator's tick,
tasks and map updates of that frame); ``step(state)`` runs the flight and the controller and
publishes; ``run`` loops over the two (``agents.loop``). What is heard is judged by
``agents.validation``; the map is kept by ``agents.map_link``, and reports and statuses go out
through ``agents.outbox``. Wall time comes from the clock the node is given, and only bounds
how long it waits (what such a bound decided goes into ``nondeterminism``).
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from agents import loop
from agents.flight import Flight, TaskAnswer
from agents.inputs import Due, Inputs
from agents.map_link import MapLink
from agents.outbox import Outbox
from agents.reports import agent_results
from agents.setup import Outcome, Presence, build_flight
from agents.validation import (
    FRAME_SLACK,
    coverage_cells,
    state_problem,
    status_problem,
    task_problem,
    traffic_problem,
)
from common.bus import Bus
from common.clock import MAX_RTF, WALL_CLOCK, Clock
from common.config import MissionConfig
from common.control import Kinematics, PidState, Setpoint, control_step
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
    MapUpdate,
    MissionPhase,
    MissionStatus,
    ObstacleReport,
    PersonReport,
    PersonSighting,
    RotorCommand,
    Rpm4,
    Task,
    Tick,
    Traffic,
    Vec3,
)
from common.replica import MapReplica
from common.seeds import planner_rng
from common.ticks import LEAD_FRAMES, tick_fault

__all__ = ["AgentNode", "Outcome", "Presence"]  # (``Outcome``, ``Presence``: agents.setup)

log = logging.getLogger(__name__)
RECENT_FRAMES = 48  # states kept to transform scans that arrive late
INPUT_WAIT_S = 5.0  # wall s a frame waits for an input the world or the coordinator announced
STATUS_AGAIN_S = 0.5  # wall s between statuses sent again to a coordinator just back


def _floats(values: Iterable[float]) -> Any:
    """Numbers as a tuple of Python floats (what a message carries)."""
    return tuple(float(v) for v in values)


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
        self._rejoining = False  # the coordinator is back and has not ticked yet
        self._resent = -float("inf")  # wall time the last status was sent again
        self.final_frame: int | None = None  # a tick's frame with a final phase: fly no further
        self.coordinator_responsive = True  # it ticked or beat in time when last waited for
        self._coordinator_heard = -float("inf")  # wall time of its newest tick or beat
        self._coordinator_decided = -1  # its beats: it decided the ticks before this frame
        self._coordinator_s = 0.0  # sim s of the newest tick or mission status taken
        self.world_heard = clock()  # wall time of the world's newest state or beat
        self._answered_wall = clock()  # wall time this agent last answered a frame
        self._overruns = 0  # planning or following steps dropped past their bounds, so far
        self._waiting_since: tuple[int, float] | None = None  # (frame, wall s) not yet due
        self._ticked = False  # a tick came: the phase follows the ticks
        if rng is None:  # one reproducible stream per drone
            rng = planner_rng(cfg, drone_id)
        self.flight: Flight = build_flight(cfg, drone_id, target, rng)
        self.phase = MissionPhase.WAITING
        self.pid = PidState()
        self.dt = cfg.sim.steps_per_frame / cfg.sim.physics_hz
        self.last_frame = -1
        self.clock = 0.0  # sim time [s] of the newest state received
        self._state_wall = clock()  # wall time [s] the newest state came
        self.cells = coverage_cells(cfg)
        self.recent: dict[int, DroneState] = {}  # the last few states by frame
        self.newest_frame = -1  # of the states received
        self.map_link = MapLink(cfg, bus, self.inputs, self.note_nondeterminism, self._waiting)
        self.inbox: queue.SimpleQueue[object] = queue.SimpleQueue()
        keys = bus.keys
        self._cmd = bus.publisher(keys.drone_cmd(drone_id))
        self.outbox = Outbox(cfg, bus, drone_id)
        topics: list[tuple[str, type]] = [(keys.drone_state(drone_id), DroneState),
                                          (keys.drone_scan(drone_id), LidarScan),
                                          (keys.traffic, Traffic),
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
    def map(self) -> MapReplica:
        """This agent's replica of the coordinator's map (``agents.map_link``)."""
        return self.map_link.replica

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
        grids = self.map_link.inflated()
        if grids is not None:
            self.flight.update_map(*grids)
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
        if sp is None or self.cfg.sim.lockstep:  # (lockstep: every command comes in time)
            rpm = (0.0, 0.0, 0.0, 0.0) if sp is None else self._control(kin, sp)
            cmd = RotorCommand(self.drone_id, state.frame, rpm, self.flight.take_drop(),
                               self.flight.claim)
        else:  # paced: what the world flies should the next commands come late
            cmd = RotorCommand(
                self.drone_id, state.frame, self._control(kin, sp), self.flight.take_drop(),
                self.flight.claim, _floats((*sp.position, *sp.velocity, *sp.acceleration,
                                            sp.yaw)),
                _floats(self.pid.vel_integral), tuple(map(_floats, self.flight.way_ahead(sp))))
        self._cmd.put(cmd)
        self.outbox.status_if_due(state, self.flight)
        self.outbox.path_if_new(state, self.flight)

    def _control(self, kin: Kinematics, sp: Setpoint) -> Rpm4:
        """Rotor speeds [RPM] flying ``sp`` from ``kin`` (the controller's memory moves on)."""
        out, self.pid = control_step(self.cfg.drone, self.cfg.control, kin, sp, self.pid,
                                     self.dt)
        return _floats(out)  # type: ignore[no-any-return]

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
        """Send a scan as an obstacle report in the world frame (``agents.outbox``), using the
        drone's state of the same frame; None on the ground or without that state."""
        return self.outbox.scan(scan, self.recent.get(scan.frame))

    def report_person(self, sighting: PersonSighting) -> PersonReport | None:
        """Send a sighting as a world-frame person report (``agents.outbox``), using the
        drone's state of the same frame; None without that state or out of reach."""
        return self.outbox.person(sighting, self.recent.get(sighting.frame),
                                  unheard=self.coordinator_present is False)

    def state_problem(self, state: DroneState) -> str | None:
        """Why ``state`` cannot be the world's (the codec checked its form), or None."""
        return state_problem(state, self.cfg, self.last_frame, self.newest_frame, self.recent,
                             self.wall_clock() - self._state_wall)

    def next_state(self, timeout: float) -> DroneState | None:
        """File everything in the inbox (waiting up to ``timeout`` wall s for something to
        arrive) and return the newest state whose frame's inputs are all held, having acted on
        them (``agents.inputs``); None while it waits for one."""
        self.file_inbox(timeout)
        while self.recent:  # forget the oldest (states come in frame order)
            oldest = next(iter(self.recent))
            if oldest >= self.last_frame - RECENT_FRAMES:
                break
            del self.recent[oldest]
        self.map_link.sync(self._mission_s())
        frame = self.inputs.newest()
        if frame is None:
            return None
        synced = self._still_synced(frame)
        missing = self.inputs.missing(frame, synced)
        if missing is not None and missing.startswith("tick") and self.outbox.owes_status(frame):
            # caught up to a tick's frame past frames it skipped: the tick waits for a status
            # of those, which this agent sends on acting on a frame after them
            earlier = self.inputs.newest_untimed_before(frame)
            if earlier is not None:
                frame, missing = earlier, self.inputs.missing(earlier, synced)
        if missing is not None:
            if self._waiting_since is None or self._waiting_since[0] != frame:
                self._waiting_since = (frame, self.wall_clock())
            if missing.startswith("tick") and self._rejoining and (
                    self.wall_clock() - self._resent >= STATUS_AGAIN_S):
                self._resent = self.wall_clock()
                self.outbox.status_again()  # a coordinator just back starts from our status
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
        # a coordinator that decided this frame's tick (its beats say) sent it: lost while a
        # link was down, it never comes, and its signs of life are none for it
        heard = since if self._coordinator_decided > frame - LEAD_FRAMES else max(
            since, self._coordinator_heard)
        if self.wall_clock() - heard < self.cfg.sim.cmd_timeout_s:
            return True
        self.coordinator_responsive = False
        self.note_nondeterminism(f"the coordinator silent: no tick for frame {frame} and no "
                                 f"sign of life for {self.cfg.sim.cmd_timeout_s:g} s")
        return False

    def _act_on(self, due: Due) -> None:
        """Act on what is due at a frame, in a fixed order: sensor reports, the world's traffic,
        the coordinator's ticks (the phase), its tasks, its map updates."""
        for scan in due.scans:
            self.report_scan(scan)
        for sighting in due.sightings:
            self.report_person(sighting)
        if due.traffic is not None:
            self.flight.see_traffic(due.traffic)
        for tick in due.ticks:
            self.phase = MissionPhase(tick.phase)
        for task in due.tasks:
            self.take_task(task)
        for update in due.updates:
            self.map_link.apply(update)

    def file_inbox(self, timeout: float) -> None:
        """File everything in the inbox, waiting up to ``timeout`` wall s for something."""
        with self._waiting():
            items = drain(self.inbox, timeout)
        for msg in items:
            self._file(msg)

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
            self._state_wall = self.world_heard = self.wall_clock()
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
        elif isinstance(msg, Traffic):
            if msg.frame <= self.last_frame:
                return  # late: its frame is answered without it (``INPUT_WAIT_S``)
            problem = traffic_problem(msg, self.cfg, self.drone_id, self._reach())
            if problem is not None:
                self.bus.reject("traffic", self.bus.keys.traffic, problem)
            else:
                self.inputs.add(msg)
        elif isinstance(msg, Task):
            if msg.frame > self._reach():
                self.bus.reject("task", self.bus.keys.drone_task(self.drone_id),
                                f"frame {msg.frame} is too far ahead")
            else:
                self.inputs.add(msg)
        elif isinstance(msg, MapUpdate):
            self.map_link.file(msg, self._mission_s())
        elif isinstance(msg, Tick):
            self._coordinator_heard = self.wall_clock()
            self.coordinator_responsive = True
            problem = tick_fault(msg, self._reach())
            if problem is not None:
                self.bus.reject("tick", self.bus.keys.mission_tick, problem)
            elif msg.frame > self.last_frame and self.coordinator_present is not False:
                # (its token may come after its first ticks: held, they apply once it has)
                self._ticked, self._rejoining = True, False
                self._coordinator_s = max(self._coordinator_s, msg.sim_time)
                self.inputs.add(msg)
                if MissionPhase(msg.phase).final and self.final_frame is None:
                    # lockstep: the world flies no further; paced, it stops once it hears it
                    self.final_frame = msg.frame if self.cfg.sim.lockstep else 0
        elif isinstance(msg, Beat):
            if msg.sender == WORLD:
                self.world_heard = self.wall_clock()
            else:
                self._coordinator_heard = self.wall_clock()
                self._coordinator_decided = msg.frame
                self.coordinator_responsive = True
        elif isinstance(msg, MissionStatus):
            problem = status_problem(msg, self.clock, self._reach() / self.cfg.sim.frame_hz)
            if problem is not None:
                self.bus.reject("status", self.bus.keys.mission_status, problem)
                return
            self._coordinator_heard = max(self._coordinator_heard, self.wall_clock())
            self._coordinator_s = max(self._coordinator_s, msg.sim_time)
            if not self._ticked:  # (a coordinator that ticks says the phase in its ticks)
                self.phase = MissionPhase(msg.phase)
        elif isinstance(msg, Presence) and msg.role == COORDINATOR:
            self._on_coordinator(msg.present)
        elif isinstance(msg, Presence):
            self.world_gone_at = None if msg.present else self.wall_clock()

    def _mission_s(self) -> float:
        """How far the mission got [sim s], as this agent knows: its newest state's time, or
        the coordinator's newest tick or status taken when that is later (the agent is behind,
        resumed after a stall or back from a cut): what bounds the map updates' seq."""
        return max(self.clock, self._coordinator_s)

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
                     self.drone_id, len(self.outbox.unheard))
            self.note_nondeterminism("the coordinator was gone and is back")
            self.coordinator_responsive = True
            self._rejoining = True  # until its first tick: it may not hear us at once
            if self.last_frame in self.recent:  # it hears at once how far we got
                self.outbox.status(self.recent[self.last_frame], self.flight)
            self.flight.resume()
            self.outbox.send_unheard()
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
        then withdraw the liveliness token (``agents.loop``)."""
        return loop.run(self, stop)

    def withdraw(self) -> None:
        """Withdraw the liveliness token: the world no longer waits for this agent."""
        self._token.undeclare()
