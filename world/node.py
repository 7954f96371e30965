"""The world process: steps the physics, publishes drone states, collects rotor commands.

Lockstep (the default): for each control frame the world publishes every drone's sensor
readings and state, waits until every live, responsive agent has answered that frame, then
runs the frame's physics steps. It waits as long as the agent's heartbeat says its loop is alive
(``common.heartbeat``); an agent with neither a command nor a beat for ``sim.cmd_timeout_s`` of
wall time is marked silent and not waited for again until it answers. A drone without a
command for a frame keeps its last one, or (paced: commands carry a reference) flies that
command's reference with the controller, braking to rest along the way it led on
(``common.trajectory.Braking``); after ``sim.failsafe_after`` such frames the world flies the
failsafe (brake there or hold, then land).
With a coordinator the world holds its tick of every tick's frame before flying that frame
(``common.ticks``). Real-time mode paces frames to the wall clock times
``sim.realtime_factor``: it waits for each frame's commands no longer than the frame's slot
of wall time and uses the newest ones; one that answers an earlier frame is flown as its
reference on the state of now. The run ends when stopped, at
``sim.max_sim_time_s``, or at the frame of the coordinator's final tick (without ticks: on its
final mission status). What a wall-clock bound decided goes into ``nondeterminism``.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from common.bus import Bus, Publisher
from common.clock import WALL_CLOCK, Clock
from common.config import MissionConfig
from common.control import Kinematics, control_step
from common.files import write_json
from common.heartbeat import Heartbeat, waiting
from common.keys import AGENT_ROLE, Keys
from common.messages import (
    COORDINATOR,
    WORLD,
    Beat,
    DroneState,
    EventKind,
    LidarScan,
    MissionPhase,
    MissionStatus,
    PersonSighting,
    RotorCommand,
    Tick,
    WorldEvent,
)
from common.ticks import LEAD_FRAMES, tick_fault, tick_of
from world.checks import (
    claim_fault,
    command_fault,
    command_late,
    reference_fault,
    release_fault,
    status_fault,
)
from world.failsafe import Failsafe, failsafe_step, on_ground
from world.links import CoordinatorLink, Link
from world.packages import Package, release, watch_packages
from world.perception import Perception
from world.physics import BodyState, Physics
from world.traffic import traffic_due, traffic_of

log = logging.getLogger(__name__)

class WorldNode:
    """Lockstep or real-time stepping of ``physics`` for the drones ``drone_ids``."""

    def __init__(self, cfg: MissionConfig, bus: Bus, physics: Physics,
                 drone_ids: Sequence[str], perception: Perception | None = None,
                 run_dir: Path | None = None, *, clock: Clock = WALL_CLOCK,
                 coordinator: bool = False) -> None:
        self.cfg = cfg
        self.clock = clock  # wall time: the bounds on waiting for agents, real-time pacing
        self.paced_start = 0.0  # wall s the run's first frame started at (real-time pacing)
        self.perception = perception
        self._after_each_step = perception.tick if perception is not None else None
        self.run_dir = run_dir
        self.bus = bus
        self.physics = physics
        self.ids = list(drone_ids)
        self.index = {d: i for i, d in enumerate(self.ids)}
        self.links = {d: Link() for d in self.ids}
        self.frame = 0
        self.frame_dt = cfg.sim.steps_per_frame / cfg.sim.physics_hz
        self.silences = 0  # times the world gave up waiting for an agent
        self.late_frames = 0  # paced: frames a present agent had not answered in their slot
        self.coordinator = CoordinatorLink(coordinator)
        self.nondeterminism: list[dict] = []  # what a wall-clock bound decided: sim s, why
        self.heartbeat: Heartbeat | None = None  # while ``run`` runs
        self._inbox: queue.SimpleQueue[tuple] = queue.SimpleQueue()
        keys = bus.keys
        self._state_pubs = [bus.publisher(keys.drone_state(d)) for d in self.ids]
        self._sensor_pubs: dict[tuple[type, str], Publisher] = {
            (LidarScan, d): bus.publisher(keys.drone_scan(d)) for d in self.ids}
        self._sensor_pubs.update({(PersonSighting, d): bus.publisher(keys.drone_sighting(d))
                                  for d in self.ids})
        self._events = bus.publisher(keys.world_event)
        self._traffic = bus.publisher(keys.traffic)
        bus.subscribe(keys.all_drones("cmd"), RotorCommand,
                      lambda _key, msg: self._inbox.put(("cmd", msg)))
        bus.watch_presence(AGENT_ROLE, self.ids,
                        lambda node, present: self._inbox.put(("alive", node, present)))
        bus.subscribe(keys.mission_status, MissionStatus,
                      lambda _key, msg: self._inbox.put(("mission", msg)))
        bus.subscribe(keys.all_beats, Beat, lambda key, msg: self._inbox.put(("beat", key, msg)))
        if coordinator:
            bus.subscribe(keys.mission_tick, Tick, lambda _key, msg: self._inbox.put(("tick", msg)))
            bus.watch_presence(COORDINATOR, (COORDINATOR,),
                               lambda _id, present: self._inbox.put(("coordinator", present)))
        self.packages: list[Package] = []
        self.mission_over = ""  # why the coordinator ended the mission, once it has
        self._token = bus.declare_token(WORLD, WORLD)

    @property
    def sim_time(self) -> float:
        return self.frame * self.frame_dt

    def note_nondeterminism(self, why: str) -> None:
        """A wall-clock bound decided something: the run is no longer repeatable."""
        log.warning("nondeterministic from %.2f s sim: %s", self.sim_time, why)
        self.nondeterminism.append({"sim_time_s": round(self.sim_time, 3), "why": why})

    def event(self, kind: EventKind, drone_id: str = "", detail: str = "") -> None:
        log.info("event %s %s %s", kind.value, drone_id, detail)
        self._events.put(WorldEvent(WORLD, self.frame, self.sim_time, kind.value, drone_id,
                                    detail))

    def _handle(self, item: tuple) -> str | None:
        """Apply one inbox item; return the drone id when it brought this frame's command."""
        if item[0] == "alive":
            _, node, present = item
            link = self.links.get(node)
            if link is not None:
                if present and not link.present and link.responsive and self.frame > 0:
                    # back after its link dropped: what went either way meanwhile may be
                    # lost, so it is not waited for until it answers again
                    link.responsive = False
                    log.info("agent %s is back: not waited for until it answers", node)
                link.present = present
                if not present:
                    log.info("agent %s left", node)
            return None
        if item[0] == "beat":
            self._on_beat(item[1], item[2])
            return None
        if item[0] == "tick":
            self._on_tick(item[1])
            return None
        if item[0] == "coordinator":
            self.coordinator.present = item[1]
            return None
        if item[0] == "mission":
            status: MissionStatus = item[1]
            fault = status_fault(status, self.frame, self.frame_dt)
            if fault is not None:
                self.bus.reject("mission", self.bus.keys.mission_status, fault)
                return None
            if (MissionPhase(status.phase).final and not self.mission_over
                    and not (self.coordinator.expected and self.cfg.sim.lockstep)):
                # (in lockstep its tick says when; paced, the world reads no ticks)
                self.mission_over = f"mission {status.phase}: {status.detail}"
                log.info("coordinator: %s", self.mission_over)
            return None
        cmd: RotorCommand = item[1]
        link = self.links.get(cmd.sender)
        fault = command_fault(cmd, None if link is None else link.cmd_frame, self.frame)
        if fault is not None:
            self.bus.reject("cmd", self.bus.keys.drone_cmd(cmd.sender), fault)
            return None
        assert link is not None  # command_fault refuses a drone this world does not have
        if not link.responsive:  # even if too late to fly: it is answering again
            link.responsive = True
            self.event(EventKind.AGENT_BACK, cmd.sender, f"answered frame {cmd.frame}")
        late = command_late(cmd, link.cmd_frame, self.frame, self.cfg.sim.lockstep)
        if late is not None:
            self.bus.reject("cmd", self.bus.keys.drone_cmd(cmd.sender), late)
            return None
        if cmd.claim is not None or cmd.reference is not None:  # (else no physics query)
            here = self.physics.state(self.index[cmd.sender]).position
            fault = claim_fault(cmd.claim, here) or reference_fault(cmd, here)
            if fault is not None:
                self.bus.reject("cmd", self.bus.keys.drone_cmd(cmd.sender), fault)
                return None
        link.rpm = np.asarray(cmd.rpm, float)
        link.cmd_frame, link.fresh, link.release = cmd.frame, True, cmd.release
        link.claim = cmd.claim
        link.take(cmd, self.frame_dt)
        link.heard = self.clock()
        return cmd.sender

    def _on_beat(self, key: str, beat: Beat) -> None:
        if beat.sender != Keys.last_chunk(key):
            self.bus.reject("beat", key, f"sender {beat.sender!r} does not match the key")
        elif beat.sender == COORDINATOR:
            if not self._tick_lost(beat.frame):
                self.coordinator.heard = self.clock()
        elif beat.sender in self.links:
            link = self.links[beat.sender]
            if beat.frame < self.frame or link.fresh:  # else: its command of it was lost
                link.heard = self.clock()

    def _tick_lost(self, decided: int) -> bool:
        """Whether the coordinator, having decided the ticks before frame ``decided``, has
        published this frame's tick that never came (lost while a link was down): its beats
        are then no sign of life for it."""
        return (tick_of(self.frame) is not None and self.frame not in self.coordinator.ticks
                and decided > self.frame - LEAD_FRAMES)

    def _on_tick(self, tick: Tick) -> None:
        c = self.coordinator
        c.heard = self.clock()
        if tick.frame < self.frame:
            return  # a restarted coordinator catching up: that frame is flown
        fault = tick_fault(tick, self.frame)
        if fault is not None:
            self.bus.reject("tick", self.bus.keys.mission_tick, fault)
            return
        c.ticks[tick.frame] = tick
        if not c.responsive:
            c.responsive = True
            log.info("the coordinator ticks again (frame %d)", tick.frame)

    def _release(self, drone: str) -> None:
        """Drop ``drone``'s relief package now, as its command for this frame asked."""
        last = max((k.dropped_at for k in self.packages if k.drone == drone), default=None)
        fault = release_fault(self.frame, self.frame_dt, last)
        if fault is not None:
            self.bus.reject("cmd", self.bus.keys.drone_cmd(drone), f"release: {fault}")
            return
        self.packages.append(release(self.physics, self.index[drone], drone, self.sim_time))

    def wait_for_agents(self, stop: threading.Event) -> bool:
        """Wait (wall clock, ``sim.startup_timeout_s``) until every drone's agent (and the
        coordinator, if the mission has one) is present."""
        deadline = self.clock() + self.cfg.sim.startup_timeout_s
        c = self.coordinator
        while not all(link.present for link in self.links.values()) or (
                c.expected and not c.present):
            remaining = deadline - self.clock()
            if remaining <= 0 or stop.is_set():
                missing = [d for d, link in self.links.items() if not link.present]
                if c.expected and not c.present:
                    missing.append(COORDINATOR)
                log.warning("starting without %s", missing)
                self.note_nondeterminism(f"started without {', '.join(missing)} after "
                                         f"{self.cfg.sim.startup_timeout_s:g} s")
                return False
            with contextlib.suppress(queue.Empty), self._waiting():
                self._handle(self._inbox.get(timeout=min(remaining, 0.1)))
        return True

    def _publish_states(self) -> list[BodyState]:
        """Each drone's sensor readings of this frame (and at a tick's frame the traffic), then
        its state saying which it has."""
        t = self.sim_time
        states = [self.physics.state(i) for i in range(len(self.ids))]
        sensors = dict.fromkeys(self.ids, 0)
        if traffic_due(self.frame):
            links = [self.links[d] for d in self.ids]
            self._traffic.put(traffic_of(
                self.frame, t, self.ids, states, [k.claim for k in links],
                [None if k.failsafe is None else (k.failsafe, k.failsafe_frame) for k in links]))
            sensors = dict.fromkeys(self.ids, DroneState.TRAFFIC)
        if self.perception is not None:
            for msg in self.perception.observe(self.frame, t, states):
                self._sensor_pubs[type(msg), msg.drone_id].put(msg)
                sensors[msg.drone_id] |= (DroneState.SCAN if isinstance(msg, LidarScan)
                                          else DroneState.SIGHTING)
        for d, pub, s in zip(self.ids, self._state_pubs, states):
            pub.put(DroneState(WORLD, d, self.frame, t, s.position, s.orientation, s.velocity,
                               s.angular_velocity, self.links[d].failsafe is not None,
                               sensors[d]))
        return states

    def _next_item(self, since: float) -> bool:
        """Handle the next inbox item, waiting until ``sim.cmd_timeout_s`` after ``since``
        [wall s] at most; when that passed, handle everything there is (a world the machine
        left without CPU wakes to a full inbox). False when nothing came in time."""
        remaining = since + self.cfg.sim.cmd_timeout_s - self.clock()
        if remaining > 0:
            try:
                with self._waiting():
                    item = self._inbox.get(timeout=remaining)
                self._handle(item)
                return True
            except queue.Empty:
                pass
        self._drain()
        return False

    def _waiting(self) -> contextlib.AbstractContextManager[None]:
        return waiting(self.heartbeat)

    def _gather(self) -> None:
        """Lockstep: take commands until every awaited agent answered this frame; an agent
        with no sign of life (command or beat) for ``sim.cmd_timeout_s`` is silent."""
        start = self.clock()
        while True:
            waiting = [d for d, link in self.links.items()
                       if link.present and link.responsive and not link.fresh]
            if not waiting:
                return
            since = min(max(start, self.links[d].heard) for d in waiting)
            if self._next_item(since):
                continue
            bound = self.cfg.sim.cmd_timeout_s
            for d in waiting:
                link = self.links[d]
                if (link.present and not link.fresh
                        and self.clock() - max(start, link.heard) >= bound):
                    link.responsive = False
                    self.silences += 1
                    why = (f"no command for frame {self.frame} and no sign of life for "
                           f"{bound:g} s")
                    self.event(EventKind.AGENT_SILENT, d, why)
                    self.note_nondeterminism(f"agent {d} silent: {why}")

    def _gather_paced(self) -> None:
        """Real time: take commands until every present agent answered this frame or the
        frame's slot of wall time is over (an agent that misses it answered an earlier frame:
        ``_apply`` flies that command's reference on the state of now)."""
        slot_end = (self.paced_start
                    + (self.frame + 1) * self.frame_dt / self.cfg.sim.realtime_factor)
        while any(link.present and link.cmd_frame < self.frame for link in self.links.values()):
            remaining = slot_end - self.clock()
            if remaining <= 0:
                return
            try:
                with self._waiting():
                    item = self._inbox.get(timeout=remaining)
            except queue.Empty:
                return
            self._handle(item)

    def _await_tick(self) -> None:
        """Before flying a tick's frame, hold the coordinator's tick of it (while the coordinator
        is there and alive); a final phase there ends the run at this frame."""
        c = self.coordinator
        if tick_of(self.frame) is None or not c.synced:
            return
        start = self.clock()
        if self.frame not in c.ticks and self.heartbeat is not None:
            self.heartbeat.beat()  # the coordinator hears at once how far the world got
        while self.frame not in c.ticks and c.synced:
            if (not self._next_item(max(start, c.heard)) and self.frame not in c.ticks
                    and c.present
                    and self.clock() - max(start, c.heard) >= self.cfg.sim.cmd_timeout_s):
                c.responsive = False
                self.note_nondeterminism(
                    f"the coordinator silent: no tick for frame {self.frame} and no sign "
                    f"of life for {self.cfg.sim.cmd_timeout_s:g} s")
        tick = c.ticks.pop(self.frame, None)
        for old in [f for f in c.ticks if f < self.frame]:
            del c.ticks[old]
        if tick is not None and MissionPhase(tick.phase).final:
            self.mission_over = f"mission {tick.phase} (its tick of frame {tick.frame})"
            log.info("coordinator: %s", self.mission_over)

    def _drain(self) -> None:
        while True:
            try:
                self._handle(self._inbox.get_nowait())
            except queue.Empty:
                return

    def _apply(self) -> None:
        """Set every drone's rotor speeds for this frame: its command's when the command
        answers this frame, else the controller's on its newest command's reference, braking
        on (``common.trajectory.Braking``); after ``sim.failsafe_after`` frames without a
        command, the failsafe's."""
        cfg = self.cfg
        for d, link in self.links.items():
            i = self.index[d]
            late = not cfg.sim.lockstep and link.cmd_frame < self.frame
            self.late_frames += late and link.present
            if link.fresh:
                link.fresh, link.missed = False, 0
                if link.failsafe is not None:
                    link.failsafe = None
                    self.event(EventKind.AGENT_BACK, d, "agent flies its drone again")
                self.physics.set_rpm(i, self._fly_reference(i, link) if late and link.braking
                                     else link.rpm)
                if link.release:
                    link.release = False
                    self._release(d)
                continue
            link.missed += 1
            if link.missed <= cfg.sim.failsafe_after and link.failsafe is None:
                if link.braking is not None:
                    self.physics.set_rpm(i, self._fly_reference(i, link))
                continue  # (on the ground: keeps its last command)
            kin = self._kinematics(i)
            if link.failsafe is None:
                b = link.braking
                link.failsafe = Failsafe(kin.position.copy() if b is None else b.rest.copy(),
                                         self.sim_time, link.pid, braking=b)
                link.failsafe_frame = self.frame
                grounded = on_ground(cfg.drone, cfg.flight, kin)
                where = ("on the ground" if grounded else "holding, then landing" if b is None
                         else "braking to rest along its way, holding, then landing")
                self.event(EventKind.FAILSAFE, d, f"no command for {link.missed} frames; {where}")
            was_landed = link.failsafe.landed
            rpm = failsafe_step(cfg.drone, cfg.control, cfg.sim, cfg.flight, link.failsafe, kin,
                                self.sim_time, self.frame_dt)
            if link.failsafe.landed and not was_landed and self.sim_time > link.failsafe.since:
                self.event(EventKind.FAILSAFE_LANDED, d, f"at {np.round(kin.position, 2)}")
            self.physics.set_rpm(i, rpm)

    def _fly_reference(self, i: int, link: Link) -> np.ndarray:
        """Rotor speeds [RPM] for drone ``i`` now: the controller on its state of this frame
        and its newest command's reference at this frame's time, braking on."""
        assert link.braking is not None
        rpm, link.pid = control_step(self.cfg.drone, self.cfg.control, self._kinematics(i),
                                     link.braking.at(self.sim_time), link.pid, self.frame_dt)
        return rpm

    def _kinematics(self, i: int) -> Kinematics:
        s = self.physics.state(i)
        return Kinematics.from_state(s.position, s.orientation, s.velocity, s.angular_velocity)

    def step(self) -> None:
        """One control frame: hold the coordinator's tick of it (if due), publish states,
        collect commands, apply them, step physics. Nothing once the tick ends the mission."""
        if self.cfg.sim.lockstep:
            self._await_tick()
        if self.mission_over:
            return
        self._publish_states()
        self._drain()  # presence changes and late answers, also from agents not waited for
        if self.cfg.sim.lockstep:
            self._gather()
        else:
            self._gather_paced()
        self._apply()
        self.physics.step(self.cfg.sim.steps_per_frame, self._after_each_step)
        self.frame += 1
        if self.packages:
            watch_packages(self.physics, self.packages, self.sim_time)
        if self.perception is not None:
            after = [self.physics.state(i) for i in range(len(self.ids))]
            for drone, what in self.perception.judge(self.sim_time, after):
                self.event(EventKind.COLLISION, drone, f"hit {what}")

    def run(self, stop: threading.Event) -> None:
        """Step until ``stop`` is set or ``sim.max_sim_time_s`` has passed."""
        self.heartbeat = Heartbeat(self.bus, WORLD)
        try:
            self._run(stop)
        finally:
            self._stop_beating()
        self._write_results()

    def _stop_beating(self) -> None:
        if self.heartbeat is not None:
            self.heartbeat.close()
            self.heartbeat = None  # the loop's thread may end: its CPU clock with it

    def _run(self, stop: threading.Event) -> None:
        self.wait_for_agents(stop)
        self.event(EventKind.STARTED, detail=f"{len(self.ids)} drones, "
                   f"{'lockstep' if self.cfg.sim.lockstep else 'real time'}")
        self.paced_start = self.clock()
        factor = self.cfg.sim.realtime_factor
        while (not stop.is_set() and self.sim_time < self.cfg.sim.max_sim_time_s
               and not self.mission_over):
            self.step()
            if self.heartbeat is not None:
                self.heartbeat.progress(self.frame)
            if not self.cfg.sim.lockstep:
                ahead = self.paced_start + self.sim_time / factor - self.clock()
                if ahead > 0:
                    stop.wait(ahead)
        self.event(EventKind.STOPPED, detail=f"at {self.sim_time:.2f} s sim time")

    def _write_results(self) -> None:
        """``world_results.json``, once nothing is sent any more (the beats counted too)."""
        if self.run_dir is not None and self.perception is not None:
            self.perception.save_arrays(self.run_dir)
            results = {"sim_time_s": self.sim_time, "frames": self.frame,
                       "silences": self.silences, "late_frames": self.late_frames,
                       "stopped_by": self.mission_over or "signal",
                       "nondeterminism": self.nondeterminism,
                       "bus_dropped": dict(self.bus.dropped),
                       "bus_sent": dict(self.bus.sent),
                       "packages": [k.record() for k in self.packages],
                       **self.perception.results()}
            write_json(self.run_dir / "world_results.json", results)
