"""The coordinator process: merges every drone's obstacle reports into the shared map,
publishes the changed cells at a bounded rate and answers snapshot queries; with dispatch on,
also runs the mission: waits for the scouts, splits the coverage grid among them, follows their
progress, judges which cells are reachable, sends them home and ends the mission.

Thin: bus callbacks only enqueue; ``step`` drains the inbox and holds what the agents sent
until the tick that hears its frame (``coordinator.ledger``); each tick it checks each message
(``coordinator.validation``), hands it to the state (``coordinator.state``: the shared map and
the dispatcher), journals what changed and publishes what follows (``coordinator.reporting``),
stamped with the frame it takes effect at, and last the ``Tick`` that says all of it is out.
Wall time comes from one injected ``common.clock.Clock`` and only bounds waits; the mission's
own clock is the simulation's: the time of the tick being decided (``common.ticks``).
"""

from __future__ import annotations

import contextlib
import logging
import queue
import shutil
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from common.bus import Bus
from common.clock import WALL_CLOCK, WORLD_GRACE_S, Clock
from common.config import MissionConfig
from common.files import write_json
from common.grid import CellStatus
from common.heartbeat import Heartbeat
from common.inbox import drain
from common.keys import AGENT_ROLE
from common.layout import BASE_XY
from common.messages import (
    COORDINATOR,
    WORLD,
    AgentStatus,
    Beat,
    EventKind,
    MapUpdate,
    MissionPhase,
    ObstacleReport,
    PersonReport,
    Tick,
    WorldEvent,
)
from common.occupancy import blocked_from_map
from common.ticks import TICK_FRAMES, decided_at, effect_frame
from coordinator.coverage import Coverage
from coordinator.degradation import ABSENT_AFTER_RESTART, SILENT, TOKEN_WITHDRAWN
from coordinator.dispatch import Dispatcher
from coordinator.journal import Journal
from coordinator.ledger import Held, Ledger
from coordinator.mapping import OccupancyGrid
from coordinator.reporting import (
    coordinator_results,
    mission_record,
    mission_status,
    progress_line,
    write_map,
)
from coordinator.state import REACH_EVERY_S, CoordinatorState, recover_state
from coordinator.validation import (
    MissionTime,
    obstacles_problem,
    person_problem,
    status_problem,
    world_event_problem,
)

log = logging.getLogger(__name__)
STATUS_EVERY_S = 0.5  # sim s between mission status messages
PROGRESS_EVERY_S = 5.0  # sim s between progress lines in the log
FINAL_GRACE_S = 5.0  # wall s the final status is repeated while waiting for the world to stop
SNAPSHOT_EVERY_S = 5.0  # wall s between snapshots of the journal
RECOVERY_GRACE_S = 3.0  # wall s after a restart before absent drones count as lost

Item = tuple[str, str, Any]  # inbox: (what, key or node id, message or presence)


class CoordinatorNode:
    """Owns the shared map of mission ``cfg`` and, if ``dispatch``, runs its coverage; keeps
    its state in the ``journal`` folder (taking it up from there if ``recover``)."""

    def __init__(self, cfg: MissionConfig, bus: Bus, run_dir: Path | None = None,
                 dispatch: bool = True, journal: Path | None = None,
                 recover: bool = False, clock: Clock = WALL_CLOCK) -> None:
        self.cfg, self.bus, self.run_dir, self.dispatch, self.clock = (
            cfg, bus, run_dir, dispatch, clock)
        now = clock()
        self.state = CoordinatorState.new(cfg, now)
        self.merge_s: list[float] = []  # CPU s of each obstacle report merged live
        self.world_stopped = False
        self.present: set[str] = set()  # agents whose liveliness token is up
        self._started_at = now
        self._next_update = self._next_status = self._next_progress = 0.0
        self._inbox: queue.SimpleQueue[Item] = queue.SimpleQueue()
        self._handlers: dict[str, Callable[[str, Any], None]] = {
            "report": self._hold, "event": self._on_world_event, "status": self._hold,
            "person": self._hold, "alive": self._on_alive, "world": self._on_world_alive,
            "beat": self._on_world_beat}
        self._acts: dict[str, Callable[[str, Any], None]] = {
            "report": self._on_report, "status": self._on_status, "person": self._on_person}
        self.nondeterminism: list[dict] = []  # what a wall-clock bound decided: sim s, why
        self.ledgers = {d: Ledger(None if recover else -1) for d in cfg.all_drone_ids}
        self.held = Held()  # the agents' messages until the tick that hears their frame
        self._last_report: dict[str, float] = {}  # sim s of each drone's newest report held
        self.silent: set[str] = set()  # agents the world stopped waiting for
        self.world_frame = -1  # the newest frame the world's beats or events told of
        self.next_tick = 0  # the tick to decide next
        self.heartbeat: Heartbeat | None = None  # while ``run`` runs
        keys, put = bus.keys, self._inbox.put
        bus.subscribe(keys.all_drones("obstacles"), ObstacleReport,
                      lambda key, m: put(("report", key, m)))
        bus.subscribe(keys.world_event, WorldEvent, lambda key, m: put(("event", key, m)))
        bus.subscribe(keys.beat(WORLD), Beat, lambda key, m: put(("beat", key, m)))
        bus.subscribe(keys.all_drones("status"), AgentStatus,
                      lambda key, m: put(("status", key, m)))
        if dispatch:
            bus.subscribe(keys.all_drones("person"), PersonReport,
                          lambda key, m: put(("person", key, m)))
        bus.watch_presence(AGENT_ROLE, cfg.all_drone_ids,
                           lambda node, up: put(("alive", node, up)))
        self._tick_pub = bus.publisher(keys.mission_tick)
        self._status_pub = bus.publisher(keys.mission_status)
        self._tasks = {d: bus.publisher(keys.drone_task(d)) for d in cfg.all_drone_ids}
        self._events = bus.publisher(keys.mission_event)
        self._updates = bus.publisher(keys.map_update)
        self.journal: Journal | None = None
        self.recovered: dict[str, int] = {}
        if journal is not None:
            if recover:
                self.state, self.recovered = recover_state(journal, self.state, now)
                self._log_recovery()
                self.next_tick = round(self.state.sim_time / self._tick_s) + 1
                self.note_nondeterminism("restarted from its journal")
            elif journal.exists():
                shutil.rmtree(journal)
            self.journal = Journal(journal)
            self.journal.snapshot(self.state)  # a clean base (and log) for this run
        now = clock()  # the graces below start once the journal is taken up and written
        self._next_snapshot = now + SNAPSHOT_EVERY_S
        self._journaled = self.state.dispatcher.version  # the mission as the journal holds it
        self._snapshots = bus.serve(keys.map_snapshot)
        # clock time the world's token vanished; after a restart, until the world's shows up
        self.world_gone_at: float | None = now + RECOVERY_GRACE_S if recover else None
        self._recovered_at = now if recover else None
        # invalid liveliness tokens ignored before a restart (the journal kept their count)
        self._invalid_before = self.state.dispatcher.degradation.invalid_presence
        bus.watch_presence(WORLD, (WORLD,), lambda _id, up: put(("world", _id, up)))
        self._token = bus.declare_token(COORDINATOR, COORDINATOR)

    @property
    def dispatcher(self) -> Dispatcher:
        return self.state.dispatcher

    @property
    def coverage(self) -> Coverage:
        return self.state.coverage

    @property
    def grid(self) -> OccupancyGrid:
        return self.state.map.grid

    @property
    def sim_time(self) -> float:
        return self.state.sim_time

    @property
    def reports(self) -> Counter[str]:
        return self.state.reports

    @property
    def _tick_s(self) -> float:
        return TICK_FRAMES / self.cfg.sim.frame_hz

    def _now(self) -> MissionTime:
        return self.state.mission_time(self.clock())

    def note_nondeterminism(self, why: str) -> None:
        """A wall-clock bound decided something: the run is no longer repeatable."""
        log.warning("nondeterministic from %.2f s sim: %s", self.state.sim_time, why)
        self.nondeterminism.append({"sim_time_s": round(self.state.sim_time, 3), "why": why})

    def step(self, timeout: float = 0.05) -> None:
        """Take what arrived (waiting up to ``timeout`` wall s for it), decide every tick it
        holds all inputs for, answer snapshot queries, journal what changed."""
        waiting = (self.heartbeat.waiting() if self.heartbeat is not None
                   else contextlib.nullcontext())
        with waiting:
            items = drain(self._inbox, timeout)
        for what, key, item in items:
            self._handlers[what](key, item)
        self.state.dispatcher.note_invalid_presence(self._invalid_before
                                                    + self.bus.invalid_presence)
        self._count_the_absent()
        while not self.state.dispatcher.phase.final and self.ready(self.next_tick):
            self.decide(self.next_tick)
            self.next_tick += 1
        if self.world_stopped:
            self.publish_update()
        self._snapshots.answer(lambda _params: self.state.map.snapshot())
        if self.journal is not None:
            self.journal.commit()
            now = self.clock()
            if now >= self._next_snapshot:
                self._next_snapshot = now + SNAPSHOT_EVERY_S
                self.journal.snapshot(self.state)

    def _count_the_absent(self) -> None:
        """``RECOVERY_GRACE_S`` after a restart, a drone whose token is not back died while
        the coordinator was gone: it is lost."""
        d = self.state.dispatcher
        if self._recovered_at is None or self.clock() - self._recovered_at <= RECOVERY_GRACE_S:
            return
        self._recovered_at = None  # whoever died while it was gone left no token behind
        for drone in self.cfg.all_drone_ids:
            if drone not in self.present and self.dispatch and d.phase is not MissionPhase.WAITING:
                log.warning("agent %s did not come back while the coordinator was gone", drone)
                d.drone_lost(drone, self.state.sim_time, ABSENT_AFTER_RESTART)

    def awaited(self) -> list[str]:
        """The agents a tick waits for: present, and not left behind by the world."""
        return [d for d in self.cfg.all_drone_ids if d in self.present and d not in self.silent]

    def ready(self, tick: int) -> bool:
        """Whether tick ``tick`` can be decided: every awaited agent's reports and statuses of
        the frames it hears have come (without any, the world got that far); the first one
        waits for every agent of the mission (at most ``sim.startup_timeout_s``)."""
        last = decided_at(tick) - 1
        if tick == 0 and not self.recovered:
            missing = [d for d in self.cfg.all_drone_ids if d not in self.present]
            if missing:
                if self.clock() - self._started_at < self.cfg.sim.startup_timeout_s:
                    return False
                if self.state.sim_time == 0.0 and not self.nondeterminism:
                    self.note_nondeterminism(f"started without {', '.join(missing)} after "
                                             f"{self.cfg.sim.startup_timeout_s:g} s")
        awaited = self.awaited()
        if not awaited:
            return self.world_frame >= last + 1
        return all(self.ledgers[d].covers(last) for d in awaited)

    def decide(self, tick: int) -> None:
        """Decide tick ``tick``: act on what the agents sent of the frames it hears, in a fixed
        order, publish the map update if due and what the mission does next, stamped with
        the frame it takes effect at, and then the tick itself."""
        frame, t = effect_frame(tick), decided_at(tick) * (1.0 / self.cfg.sim.frame_hz)
        self.state.tick(t, self.clock())
        for kind, key, msg in self.held.take(decided_at(tick)):
            self._acts[kind](key, msg)
        for ledger in self.ledgers.values():
            ledger.forget_before(decided_at(tick))
        due = self.state.sim_time >= self._next_update or self.world_stopped
        if due and self.publish_update() is not None:
            self._next_update = self.state.sim_time + 1.0 / self.cfg.map.update_hz
        tasks: Counter[str] = Counter()
        if self.dispatch:
            tasks = self._run_mission(frame)
        drones = tuple(sorted(tasks))
        self._tick_pub.put(Tick(COORDINATOR, frame, self.state.sim_time,
                                self.state.dispatcher.phase.value, self.state.map.seq, drones,
                                tuple(tasks[d] for d in drones)))

    def _hold(self, key: str, msg: ObstacleReport | PersonReport | AgentStatus) -> None:
        """Count an agent's message in its ledger, check it, and hold it for the tick that
        hears its frame."""
        ledger = self.ledgers.get(msg.sender)
        if isinstance(msg, ObstacleReport):
            kind, counter = "report", "obstacles"
            problem = obstacles_problem(self.cfg, msg, self._now(),
                                        self._last_report.get(msg.sender))
        elif isinstance(msg, PersonReport):
            kind, counter = "person", "person"
            problem = person_problem(self.cfg, msg, self._now())
        else:
            kind, counter = "status", "status"
            problem = status_problem(self.cfg, msg, self._now())
        if ledger is not None:  # a drone of the mission sent it (the codec checked the key)
            if isinstance(msg, AgentStatus):
                ledger.status(msg.since, msg.frame, msg.reports)
            else:
                ledger.report(msg.frame)
        if problem is not None:
            self.bus.reject(counter, key, problem)
            return
        if isinstance(msg, ObstacleReport):
            self._last_report[msg.sender] = msg.sim_time
        self.held.add(msg.frame, kind, msg.sender, key, msg)

    def _on_world_beat(self, key: str, beat: Beat) -> None:
        if beat.sender == WORLD:
            self.world_frame = max(self.world_frame, beat.frame)

    def publish_update(self) -> MapUpdate | None:
        """Publish the cells whose state changed since the last update (None if none did)."""
        update = self.state.map.take_update(self.state.sim_time)
        if update is None:
            return None
        if self.journal is not None:  # ahead of the update: replicas never run ahead of it
            self.journal.append("update", update)
            self.journal.commit()
        self._updates.put(update)
        return update

    def _on_report(self, _key: str, report: ObstacleReport) -> None:
        s = self.state
        t0 = time.perf_counter()  # a measurement of the merge's cost, not a clock of the node
        s.merge(report, self.clock())
        self.merge_s.append(time.perf_counter() - t0)
        if self.journal is not None:
            self.journal.append("report", report)

    def _on_world_event(self, key: str, event: WorldEvent) -> None:
        """A stalled agent (the world stopped waiting for it) counts as lost until it answers
        again; then it is given work anew (its old assignment stays fenced off)."""
        if problem := world_event_problem(self.cfg, event, self._now()):
            self.bus.reject("world_event", key, problem)
            return
        self.world_frame = max(self.world_frame, event.frame)
        if event.kind == EventKind.STOPPED:
            self.world_stopped = True
        if event.kind == EventKind.AGENT_SILENT:
            self.silent.add(event.drone_id)
        elif event.kind == EventKind.AGENT_BACK:
            self.silent.discard(event.drone_id)
        d = self.state.dispatcher
        if not self.dispatch or d.phase is MissionPhase.WAITING:
            return
        if event.kind == EventKind.AGENT_SILENT:
            log.warning("agent %s stalled: %s", event.drone_id, event.detail)
            d.drone_lost(event.drone_id, event.sim_time, SILENT)
        elif event.kind == EventKind.AGENT_BACK:
            d.drone_back(event.drone_id, event.sim_time)

    def _on_alive(self, drone: str, up: bool) -> None:
        """A drone's token came (one counted lost for its token's absence is back) or went
        (it is lost)."""
        d = self.state.dispatcher
        if up:
            self.present.add(drone)
            if d.phase is not MissionPhase.WAITING:
                d.token_back(drone, self.state.sim_time)
            return
        self.present.discard(drone)
        if self.dispatch and d.phase is not MissionPhase.WAITING:
            log.warning("agent %s is gone (liveliness token withdrawn)", drone)
            if not d.phase.final:
                self.note_nondeterminism(f"agent {drone} gone (its liveliness token withdrawn)")
            d.drone_lost(drone, self.state.sim_time, TOKEN_WITHDRAWN)

    def _on_world_alive(self, _node: str, up: bool) -> None:
        self.world_gone_at = None if up else self.clock()

    def _on_person(self, _key: str, report: PersonReport) -> None:
        d = self.state.dispatcher
        if not (d.phase.final or d.phase is MissionPhase.WAITING):
            d.on_person(report, self.state.sim_time)

    def _on_status(self, _key: str, status: AgentStatus) -> None:
        if self.dispatch:
            self.state.dispatcher.on_status(status, self.state.sim_time)

    def _run_mission(self, frame: int) -> Counter[str]:
        """Move the mission on; publish its tasks stamped with ``frame`` (returning how many
        went to each drone), its events and, when due, its status."""
        s, now = self.state, self.clock()
        d, t = s.dispatcher, s.sim_time
        before = d.phase
        if d.phase is MissionPhase.WAITING:
            scouts = [x for x in self.cfg.drone_ids if x in self.present]
            late = now - self._started_at > self.cfg.sim.startup_timeout_s
            if len(scouts) == len(self.cfg.drone_ids) or (late and scouts):
                if len(scouts) < len(self.cfg.drone_ids):
                    log.warning("starting with scouts %s only", scouts)
                d.start(t, scouts)
        elif not d.phase.final:
            if t >= s.next_reach:
                s.next_reach = t + REACH_EVERY_S
                self._judge_reachability(t)
            d.tick(t)
        tasks, events = d.take_outbox(), d.take_events()
        self._journal_mission()  # ahead of the tasks it sent: they are never sent twice anew
        sent: Counter[str] = Counter()
        for task in tasks:
            self._tasks[task.drone_id].put(replace(task, frame=frame))
            sent[task.drone_id] += 1
        for event in events:
            self._events.put(event)
        if d.phase is not before or t >= self._next_status or d.phase.final:
            self._next_status = t + STATUS_EVERY_S
            status = mission_status(d, t, sum(self.bus.dropped.values()))
            self._status_pub.put(status)
            if d.phase is not before or t >= self._next_progress:
                self._next_progress = t + PROGRESS_EVERY_S
                log.info("%s", progress_line(status))
        return sent

    def _judge_reachability(self, t: float) -> None:
        shared, d = self.state.map, self.state.dispatcher
        blocked = blocked_from_map(shared.geometry, shared.published,
                                   self.cfg.planning.inflation_m)
        flags = np.frombuffer(blocked.flags, np.uint8).reshape(shared.geometry.shape)
        found, moved = d.coverage.judge_reachability(shared.geometry, flags.astype(bool), BASE_XY)
        for flat, why in found:
            log.info("cell %s unreachable: %s", d.coverage.cell_id(flat), why)
            d.cell_unreachable(t, flat, why)
        for flat in moved:
            log.info("cell %s: waypoint moved to %s, the nearest ground joined to the base",
                     d.coverage.cell_id(flat), d.coverage.moved[flat])
        if found or moved:
            d.drop_unreachable(t, moved)

    def _journal_mission(self) -> None:
        """Log the mission state (coverage, assignments, persons) when it changed."""
        d = self.state.dispatcher
        if self.journal is None or d.version == self._journaled:
            return
        self._journaled = d.version
        self.journal.append("mission", d)
        self.journal.commit()

    def _log_recovery(self) -> None:
        s, counts = self.state, dict(self.recovered)
        snapshot = counts.pop("snapshot")
        log.warning("recovered from the journal (%s snapshot, %s): phase %s at %.1f s sim, map "
                    "update %d, %d/%d cells scanned, %d persons", "a" if snapshot else "no",
                    counts or "no records", s.dispatcher.phase.value, s.sim_time, s.map.seq,
                    s.coverage.count(CellStatus.SCANNED), s.coverage.total,
                    len(s.dispatcher.persons))

    def run(self, stop: threading.Event) -> bool:
        """Until the world stops (or ``stop``); with dispatch, the mission's end stops the world:
        the final status is repeated until it has (at most ``FINAL_GRACE_S``). True when the
        world vanished instead (its token gone for ``WORLD_GRACE_S`` without a stop): the
        mission is aborted."""
        self.heartbeat = heartbeat = Heartbeat(self.bus, COORDINATOR)
        try:
            lost = self._run(stop, heartbeat)
        finally:
            heartbeat.close()
            self.heartbeat = None  # the loop's thread may end: its CPU clock with it
        if self.run_dir is not None:  # once nothing is sent any more (the beats counted too)
            write_map(self.run_dir / "map.npz", self.state.map.grid)
            write_json(self.run_dir / "coordinator_results.json", self.results())
        return lost

    def _run(self, stop: threading.Event, heartbeat: Heartbeat) -> bool:
        final_since: float | None = None
        lost = False
        while not stop.is_set() and not self.world_stopped:
            self.step()
            heartbeat.progress(decided_at(self.next_tick))
            now, gone = self.clock(), self.world_gone_at
            if gone is not None and now - gone > WORLD_GRACE_S:
                lost = True
                why = (f"the world process is gone (its liveliness token vanished at "
                       f"{self.state.sim_time:.1f} s sim)")
                log.error("%s: aborting the mission", why)
                self.state.dispatcher.abort(why)
                break
            if self.state.dispatcher.phase.final:
                final_since = now if final_since is None else final_since
                if now - final_since > FINAL_GRACE_S:
                    log.warning("the world did not stop after the mission ended")
                    break
        self.step(0.0)
        if self.journal is not None:
            self.journal.close()
        return lost

    def results(self) -> dict[str, Any]:
        """What ``coordinator_results.json`` holds (see ``coordinator.reporting``)."""
        return {**coordinator_results(
            self.state, self.merge_s, self.bus.dropped, self.bus.sent,
            self.journal.records if self.journal else 0, self.recovered,
            mission_record(self.cfg, self.state.dispatcher) if self.dispatch else None),
            "nondeterminism": self.nondeterminism}
