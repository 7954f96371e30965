"""The world process: steps the physics, publishes drone states, collects rotor commands.

Lockstep (the default): for each control frame the world publishes every drone's state, waits
until every live, responsive agent has answered that frame (at most ``sim.cmd_timeout_s`` of wall
time), then runs the frame's physics steps. An agent that misses the bound is marked silent and
not waited for again until it answers; its drone keeps its last command for ``sim.stale_frames``
frames, then the world flies the failsafe (hold, then land). Real-time mode does not wait: it
paces frames to the wall clock times ``sim.realtime_factor`` and uses the newest commands.

The world runs until stopped, until ``sim.max_sim_time_s``, or until the coordinator's mission
status says the mission is over.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common.bus import Bus, Publisher
from common.clock import WALL_CLOCK, Clock
from common.config import MissionConfig
from common.control import Kinematics
from common.files import write_json
from common.keys import AGENT_ROLE
from common.messages import (
    WORLD,
    DroneState,
    EventKind,
    LidarScan,
    MissionPhase,
    MissionStatus,
    PackageDrop,
    PersonSighting,
    RotorCommand,
    WorldEvent,
)
from world.checks import command_fault, command_late, drop_fault, status_fault
from world.failsafe import Failsafe, failsafe_step, on_ground
from world.perception import Perception
from world.physics import BodyState, Physics

log = logging.getLogger(__name__)

DROP_BELOW_M = 0.1  # a package is released this far under the drone's centre
LANDED_SPEED_MPS = 0.05  # a package slower than this, resting, has landed


@dataclass
class Package:
    """A relief package released by ``drone`` at ``dropped_at`` [sim s]."""

    body: int
    drone: str
    dropped_at: float
    landed_at: float | None = None
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    still_frames: int = 0

    def record(self) -> dict:
        return {"drone": self.drone, "dropped_at_s": round(self.dropped_at, 3),
                "landed_at_s": None if self.landed_at is None else round(self.landed_at, 3),
                "position": [round(v, 3) for v in self.position]}


@dataclass
class Link:
    """What the world knows of one drone's agent."""

    present: bool = False  # its liveliness token is up
    responsive: bool = True  # it answered in time when last waited for
    rpm: np.ndarray = field(default_factory=lambda: np.zeros(4))
    cmd_frame: int = -1  # frame its newest command answered
    fresh: bool = False  # a command for this frame has arrived
    missed: int = 0  # consecutive frames without a fresh command
    failsafe: Failsafe | None = None


class WorldNode:
    """Lockstep or real-time stepping of ``physics`` for the drones ``drone_ids``."""

    def __init__(self, cfg: MissionConfig, bus: Bus, physics: Physics,
                 drone_ids: Sequence[str], perception: Perception | None = None,
                 run_dir: Path | None = None, *, clock: Clock = WALL_CLOCK) -> None:
        self.cfg = cfg
        self.clock = clock  # wall time: the bounds on waiting for agents, real-time pacing
        self.perception = perception
        self.run_dir = run_dir
        self.bus = bus
        self.physics = physics
        self.ids = list(drone_ids)
        self.index = {d: i for i, d in enumerate(self.ids)}
        self.links = {d: Link() for d in self.ids}
        self.frame = 0
        self.frame_dt = cfg.sim.steps_per_frame / cfg.sim.physics_hz
        self.silences = 0  # times the world gave up waiting for an agent
        self._inbox: queue.SimpleQueue[tuple] = queue.SimpleQueue()
        keys = bus.keys
        self._state_pubs = [bus.publisher(keys.drone_state(d)) for d in self.ids]
        self._sensor_pubs: dict[tuple[type, str], Publisher] = {
            (LidarScan, d): bus.publisher(keys.drone_scan(d)) for d in self.ids}
        self._sensor_pubs.update({(PersonSighting, d): bus.publisher(keys.drone_sighting(d))
                                  for d in self.ids})
        self._events = bus.publisher(keys.world_event)
        bus.subscribe(keys.all_drones("cmd"), RotorCommand,
                      lambda _key, msg: self._inbox.put(("cmd", msg)))
        bus.watch_presence(AGENT_ROLE, self.ids,
                        lambda node, present: self._inbox.put(("alive", node, present)))
        bus.subscribe(keys.mission_status, MissionStatus,
                      lambda _key, msg: self._inbox.put(("mission", msg)))
        bus.subscribe(keys.all_drones("drop"), PackageDrop,
                      lambda _key, msg: self._inbox.put(("drop", msg)))
        self.packages: list[Package] = []
        self.mission_over = ""  # why the coordinator ended the mission, once it has
        self._token = bus.declare_token(WORLD, WORLD)

    @property
    def sim_time(self) -> float:
        return self.frame * self.frame_dt

    def event(self, kind: EventKind, drone_id: str = "", detail: str = "") -> None:
        log.info("event %s %s %s", kind.value, drone_id, detail)
        self._events.put(WorldEvent(WORLD, self.frame, self.sim_time, kind.value, drone_id,
                                    detail))

    def _handle(self, item: tuple) -> str | None:
        """Apply one inbox item; return the drone id when it brought this frame's command."""
        if item[0] == "alive":
            _, node, present = item
            if node in self.links:
                self.links[node].present = present
                if not present:
                    log.info("agent %s left", node)
            return None
        if item[0] == "drop":
            self._drop(item[1])
            return None
        if item[0] == "mission":
            status: MissionStatus = item[1]
            fault = status_fault(status, self.frame, self.frame_dt)
            if fault is not None:
                self.bus.reject("mission", self.bus.keys.mission_status, fault)
                return None
            if MissionPhase(status.phase).final and not self.mission_over:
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
        link.rpm = np.asarray(cmd.rpm, float)
        link.cmd_frame, link.fresh = cmd.frame, True
        return cmd.sender

    def _drop(self, msg: PackageDrop) -> None:
        last = max((k.dropped_at for k in self.packages if k.drone == msg.sender), default=None)
        fault = drop_fault(msg, msg.sender in self.index, self.frame, self.frame_dt, last)
        if fault is not None:
            self.bus.reject("drop", self.bus.keys.drone_drop(msg.sender), fault)
            return
        s = self.physics.state(self.index[msg.sender])
        where = (s.position[0], s.position[1], s.position[2] - DROP_BELOW_M)
        body = self.physics.drop_package(where, s.velocity)
        self.packages.append(Package(body, msg.sender, self.sim_time))
        log.info("package released by %s at %s", msg.sender, np.round(where, 2))

    def _watch_packages(self) -> None:
        for k in self.packages:
            if k.landed_at is not None:
                continue
            b = self.physics.body_state(k.body)
            k.position = tuple(float(v) for v in b.position)  # type: ignore[assignment]
            slow = float(np.linalg.norm(b.velocity)) < LANDED_SPEED_MPS
            k.still_frames = k.still_frames + 1 if slow else 0
            if k.still_frames >= 5:
                k.landed_at = self.sim_time
                log.info("package of %s landed at %s", k.drone, np.round(k.position, 2))

    def wait_for_agents(self, stop: threading.Event) -> bool:
        """Wait (wall clock, ``sim.startup_timeout_s``) until every drone's agent is present."""
        deadline = self.clock() + self.cfg.sim.startup_timeout_s
        while not all(link.present for link in self.links.values()):
            remaining = deadline - self.clock()
            if remaining <= 0 or stop.is_set():
                missing = [d for d, link in self.links.items() if not link.present]
                log.warning("starting without agents %s", missing)
                return False
            with contextlib.suppress(queue.Empty):
                self._handle(self._inbox.get(timeout=min(remaining, 0.1)))
        return True

    def _publish_states(self) -> list[BodyState]:
        t = self.sim_time
        states = [self.physics.state(i) for i in range(len(self.ids))]
        for d, pub, s in zip(self.ids, self._state_pubs, states):
            pub.put(DroneState(WORLD, d, self.frame, t, s.position, s.orientation, s.velocity,
                               s.angular_velocity, self.links[d].failsafe is not None))
        if self.perception is not None:
            for msg in self.perception.observe(self.frame, t, states):
                self._sensor_pubs[type(msg), msg.drone_id].put(msg)
        return states

    def _gather(self) -> None:
        """Lockstep: take commands until every awaited agent answered this frame, or timeout."""
        waiting = {d for d, link in self.links.items()
                   if link.present and link.responsive and not link.fresh}
        deadline = self.clock() + self.cfg.sim.cmd_timeout_s
        while waiting:
            remaining = deadline - self.clock()
            if remaining <= 0:
                break
            try:
                item = self._inbox.get(timeout=remaining)
            except queue.Empty:
                break
            waiting.discard(self._handle(item))
            waiting = {d for d in waiting if self.links[d].present}
        for d in waiting:
            self.links[d].responsive = False
            self.silences += 1
            self.event(EventKind.AGENT_SILENT, d,
                       f"no command for frame {self.frame} within {self.cfg.sim.cmd_timeout_s} s")

    def _drain(self) -> None:
        while True:
            try:
                self._handle(self._inbox.get_nowait())
            except queue.Empty:
                return

    def _apply(self) -> None:
        cfg = self.cfg
        for d, link in self.links.items():
            i = self.index[d]
            if link.fresh:
                link.fresh, link.missed = False, 0
                if link.failsafe is not None:
                    link.failsafe = None
                    self.event(EventKind.AGENT_BACK, d, "agent flies its drone again")
                self.physics.set_rpm(i, link.rpm)
                continue
            link.missed += 1
            if link.missed <= cfg.sim.stale_frames and link.failsafe is None:
                continue  # keeps its last command
            s = self.physics.state(i)
            kin = Kinematics.from_state(s.position, s.orientation, s.velocity, s.angular_velocity)
            if link.failsafe is None:
                link.failsafe = Failsafe(kin.position.copy(), self.sim_time)
                grounded = on_ground(cfg.drone, cfg.flight, kin)
                where = "on the ground" if grounded else "holding, then landing"
                self.event(EventKind.FAILSAFE, d, f"no command for {link.missed} frames; {where}")
            was_landed = link.failsafe.landed
            rpm = failsafe_step(cfg.drone, cfg.control, cfg.sim, cfg.flight, link.failsafe, kin,
                                self.sim_time, self.frame_dt)
            if link.failsafe.landed and not was_landed and self.sim_time > link.failsafe.since:
                self.event(EventKind.FAILSAFE_LANDED, d, f"at {np.round(kin.position, 2)}")
            self.physics.set_rpm(i, rpm)

    def step(self) -> None:
        """One control frame: publish states, collect commands, apply them, step physics."""
        self._publish_states()
        self._drain()  # presence changes and late answers, also from agents not waited for
        if self.cfg.sim.lockstep:
            self._gather()
        self._apply()
        self.physics.step(self.cfg.sim.steps_per_frame)
        self.frame += 1
        if self.packages:
            self._watch_packages()
        if self.perception is not None:
            after = [self.physics.state(i) for i in range(len(self.ids))]
            for drone, what in self.perception.judge(self.sim_time, after):
                self.event(EventKind.COLLISION, drone, f"hit {what}")

    def run(self, stop: threading.Event) -> None:
        """Step until ``stop`` is set or ``sim.max_sim_time_s`` has passed."""
        self.wait_for_agents(stop)
        self.event(EventKind.STARTED, detail=f"{len(self.ids)} drones, "
                   f"{'lockstep' if self.cfg.sim.lockstep else 'real time'}")
        wall0 = self.clock()
        factor = self.cfg.sim.realtime_factor
        while (not stop.is_set() and self.sim_time < self.cfg.sim.max_sim_time_s
               and not self.mission_over):
            self.step()
            if not self.cfg.sim.lockstep:
                ahead = wall0 + self.sim_time / factor - self.clock()
                if ahead > 0:
                    stop.wait(ahead)
        self.event(EventKind.STOPPED, detail=f"at {self.sim_time:.2f} s sim time")
        if self.run_dir is not None and self.perception is not None:
            self.perception.save_arrays(self.run_dir)
            results = {"sim_time_s": self.sim_time, "frames": self.frame,
                       "silences": self.silences, "stopped_by": self.mission_over or "signal",
                       "bus_dropped": dict(self.bus.dropped),
                       "bus_sent": dict(self.bus.sent),
                       "packages": [k.record() for k in self.packages],
                       **self.perception.results()}
            write_json(self.run_dir / "world_results.json", results)
