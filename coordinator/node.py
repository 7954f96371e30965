"""The coordinator process: merges the drones' obstacle reports into the shared map, publishes
the changed cells at a bounded rate and answers snapshot queries; with dispatch on, it runs
the mission too: splits the coverage grid among the scouts, follows them, judges what is
reachable, sends them home and ends the mission. Thin: callbacks only enqueue; ``step`` holds
what the agents sent until the tick that hears its frame (``coordinator.ledger``), then checks
it (``coordinator.validation``), hands it to the state (``coordinator.state``), journals what
changed and publishes what follows, stamped with the frame it takes effect at, and last the
``Tick`` (``coordinator.outbox``). The injected wall clock only bounds waits; the mission's
clock is the time of the tick being decided (``common.ticks``).
"""

from __future__ import annotations

import logging
import queue
import shutil
import threading
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

from common.bus import Bus
from common.clock import WALL_CLOCK, Clock, world_gone
from common.config import MissionConfig
from common.files import write_json
from common.heartbeat import Heartbeat, waiting
from common.inbox import drain
from common.keys import AGENT_ROLE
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
    WorldEvent,
)
from common.ticks import TICK_FRAMES, decided_at, effect_frame
from coordinator.advance import advance
from coordinator.coverage import Coverage
from coordinator.degradation import ABSENT_AFTER_RESTART, SILENT, TOKEN_WITHDRAWN
from coordinator.dispatch import Dispatcher
from coordinator.journal import Journal
from coordinator.ledger import Hearing
from coordinator.mapping import OccupancyGrid
from coordinator.outbox import Outbox
from coordinator.reporting import (
    coordinator_results,
    mission_record,
    mission_status,
    progress_line,
    recovery_line,
    write_map,
)
from coordinator.state import CoordinatorState, recover_state
from coordinator.validation import MissionTime, agent_message_problem, world_event_problem

log = logging.getLogger(__name__)
STATUS_EVERY_S = 0.5  # sim s between mission status messages
PROGRESS_EVERY_S = 5.0  # sim s between progress lines in the log
FINAL_GRACE_S = 5.0  # wall s the final status is repeated while waiting for the world to stop
SNAPSHOT_EVERY_S = 5.0  # wall s between snapshots of the journal
RECOVERY_GRACE_S = 3.0  # wall s after a restart before absent drones count as lost
REJOIN_GRACE_S = 15.0  # wall s a drone whose token went may take to come back (a cut heals)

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
        self.hearing = Hearing(cfg.all_drone_ids, recover)  # what the agents sent, and who
        self._last_report: dict[str, float] = {}  # sim s of each drone's newest report held
        self.next_tick = 0  # the tick to decide next
        self.heartbeat: Heartbeat | None = None  # while ``run`` runs
        keys, put = bus.keys, self._inbox.put
        topics: list[tuple[str, str, type]] = [  # the reports first: a status counts them
            ("report", keys.all_drones("obstacles"), ObstacleReport),
            *([("person", keys.all_drones("person"), PersonReport)] if dispatch else []),
            ("status", keys.all_drones("status"), AgentStatus),
            ("event", keys.world_event, WorldEvent), ("beat", keys.beat(WORLD), Beat)]
        for what, key_expr, cls in topics:
            bus.subscribe(key_expr, cls, self._sink(what))
        bus.watch_presence(AGENT_ROLE, cfg.all_drone_ids,
                           lambda node, up: put(("alive", node, up)))
        self.outbox = Outbox(bus, cfg.all_drone_ids)
        self.journal: Journal | None = None
        self.recovered: dict[str, int] = {}
        if journal is not None:
            if recover:
                self.state, self.recovered = recover_state(journal, self.state, now)
                log.warning("%s", recovery_line(self.state, self.recovered))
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
        self._token_gone: dict[str, float] = {}  # drone -> clock time its token went
        self._ended = self.state.dispatcher.phase.final  # a tick of the final phase went out
        # invalid liveliness tokens ignored before a restart (the journal kept their count)
        self._invalid_before = self.state.dispatcher.degradation.invalid_presence
        bus.watch_presence(WORLD, (WORLD,), lambda _id, up: put(("world", _id, up)))
        self._token = bus.declare_token(COORDINATOR, COORDINATOR)

    def _sink(self, what: str) -> Callable[[str, Any], None]:
        return lambda key, m: self._inbox.put((what, key, m))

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
    def present(self) -> set[str]:
        """The agents whose liveliness token is up."""
        return self.hearing.present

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
        with waiting(self.heartbeat):
            items = drain(self._inbox, timeout)
        for what, key, item in items:
            self._handlers[what](key, item)
        self.state.dispatcher.note_invalid_presence(self._invalid_before
                                                    + self.bus.invalid_presence)
        self._count_the_absent()
        self._give_up_on_the_gone()
        # an end decided between ticks (the drones given up on) goes out in the next tick
        while not self._ended and self.ready(self.next_tick):
            self.decide(self.next_tick)
            self.next_tick += 1
            self._ended = self.state.dispatcher.phase.final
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
        if self.dispatch and d.phase is not MissionPhase.WAITING:
            for drone in sorted(set(self.cfg.all_drone_ids) - self.present):
                log.warning("agent %s did not come back while the coordinator was gone", drone)
                d.drone_lost(drone, self.state.sim_time, ABSENT_AFTER_RESTART)

    def _give_up_on_the_gone(self) -> None:
        """A drone whose token stayed away ``REJOIN_GRACE_S`` will not come back: given up on
        (with every scout given up on, the scan is aborted)."""
        now = self.clock()
        for drone, since in list(self._token_gone.items()):
            if now - since > REJOIN_GRACE_S:
                del self._token_gone[drone]
                log.warning("agent %s did not come back in %g s: given up on", drone,
                            REJOIN_GRACE_S)
                self.state.dispatcher.give_up(drone)

    def ready(self, tick: int) -> bool:
        """Whether tick ``tick`` can be decided: every awaited agent's reports and statuses of
        the frames it hears have come (without any, the world got that far; never before the
        world was heard); the first one waits, at most ``sim.startup_timeout_s``, for every
        agent it expects: the scouts, and the rescue drones if it dispatches them."""
        if tick == 0 and not self.recovered:
            expected = self.cfg.all_drone_ids if self.dispatch else self.cfg.drone_ids
            missing = [d for d in expected if d not in self.present]
            if missing:
                if self.clock() - self._started_at < self.cfg.sim.startup_timeout_s:
                    return False
                if self.state.sim_time == 0.0 and not self.nondeterminism:
                    self.note_nondeterminism(f"started without {', '.join(missing)} after "
                                             f"{self.cfg.sim.startup_timeout_s:g} s")
        return self.hearing.ready(tick)

    def decide(self, tick: int) -> None:
        """Decide tick ``tick``: act on what the agents sent of the frames it hears, in a fixed
        order, publish the map update if due and what the mission does next, stamped with
        the frame it takes effect at, and then the tick itself."""
        frame, t = effect_frame(tick), decided_at(tick) * (1.0 / self.cfg.sim.frame_hz)
        self.state.tick(t, self.clock())
        for kind, key, msg in self.hearing.take(tick):
            self._acts[kind](key, msg)
        due = self.state.sim_time >= self._next_update or self.world_stopped
        if due and self.publish_update() is not None:
            self._next_update = self.state.sim_time + 1.0 / self.cfg.map.update_hz
        tasks: Counter[str] = Counter()
        if self.dispatch:
            tasks = self._run_mission(frame)
        self.outbox.tick(frame, self.state.sim_time, self.state.dispatcher.phase,
                         self.state.map.seq, tasks)

    def _hold(self, key: str, msg: ObstacleReport | PersonReport | AgentStatus) -> None:
        """Count an agent's message in its ledger, check it, and hold it for the tick that
        hears its frame."""
        self.hearing.count(msg)
        counter, problem = agent_message_problem(self.cfg, msg, self._now(),
                                                 self._last_report.get(msg.sender))
        if problem is not None:
            self.bus.reject(counter, key, problem)
            return
        if isinstance(msg, ObstacleReport):
            self._last_report[msg.sender] = msg.sim_time
        kind = {"obstacles": "report", "person": "person", "status": "status"}[counter]
        self.hearing.held.add(msg.frame, kind, msg.sender, key, msg)

    def _on_world_beat(self, key: str, beat: Beat) -> None:
        if beat.sender == WORLD:
            self.hearing.world_frame = max(self.hearing.world_frame, beat.frame)

    def publish_update(self) -> MapUpdate | None:
        """Publish the cells whose state changed since the last update (None if none did)."""
        update = self.state.map.take_update(self.state.sim_time)
        if update is None:
            return None
        if self.journal is not None:  # ahead of the update: replicas never run ahead of it
            self.journal.append("update", update)
            self.journal.commit()
        self.outbox.update(update)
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
        world_s = self.hearing.world_frame / self.cfg.sim.frame_hz  # (its beats say)
        if problem := world_event_problem(self.cfg, event, self._now(), world_s):
            self.bus.reject("world_event", key, problem)
            return
        self.hearing.world_event(event)
        self.world_stopped |= event.kind == EventKind.STOPPED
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
            self._token_gone.pop(drone, None)
            if d.phase is not MissionPhase.WAITING:
                d.token_back(drone, self.state.sim_time)
            return
        self.hearing.left(drone)
        self._token_gone.setdefault(drone, self.clock())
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
        d, t = self.state.dispatcher, self.state.sim_time
        before = d.phase
        late = self.clock() - self._started_at > self.cfg.sim.startup_timeout_s
        advance(self.state, self.cfg, self.present, late)
        tasks, events = d.take_outbox(), d.take_events()
        self._journal_mission()  # ahead of the tasks it sent: they are never sent twice anew
        sent = self.outbox.tasks(tasks, frame)
        self.outbox.events(events)
        if d.phase is not before or t >= self._next_status or d.phase.final:
            self._next_status = t + STATUS_EVERY_S
            status = mission_status(d, t, sum(self.bus.dropped.values()))
            self.outbox.status(status)
            if d.phase is not before or t >= self._next_progress:
                self._next_progress = t + PROGRESS_EVERY_S
                log.info("%s", progress_line(status))
        return sent

    def _journal_mission(self) -> None:
        """Log the mission state (coverage, assignments, persons) when it changed."""
        d = self.state.dispatcher
        if self.journal is None or d.version == self._journaled:
            return
        self._journaled = d.version
        self.journal.append("mission", d)
        self.journal.commit()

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
            now = self.clock()
            self.world_gone_at, gone = world_gone(self.world_gone_at, now, self.bus.linked)
            if gone:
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
