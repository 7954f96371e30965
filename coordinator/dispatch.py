"""Dispatch: who scans which cells, in which order, at which altitude; progress from the agents'
status; rescue drones sent to the persons found; home and land at the end. Pure: ``Dispatcher``
turns statuses, person reports and the sim time into the tasks and events to send, and keeps
the mission's phase.

Every drone gets its whole tour ahead of time (so it flies through its cells without stopping),
at an altitude of its own (``MissionConfig.altitude``). A scout done before the others takes
over part of the longest tour left, when sharing it saves flight (``Dispatcher._help``). A
task's ``assignment`` number grows with every new task of a drone; a status about an older
assignment moves nothing.

A drone counted lost leaves its cells to the other scouts (a rescue drone its person to the
next rescue drone, or, with none left, to the scout nearest the person, which stands in until
nobody waits for it and then scans again); one that answers again rejoins at once: a scout is
given cells in a re-split on its return, a rescue drone its next person. Every loss and change
of role is kept in ``Dispatcher.degradation`` (``coordinator.degradation``).

``Dispatcher.version`` grows with every change of what it holds (tasks, tracks, persons, phase,
coverage, the degradation record), so that the coordinator's journal logs the mission only when
it changed.
"""

from __future__ import annotations

import logging

import numpy as np

from common.config import MissionConfig
from common.grid import CellStatus
from common.messages import (
    COORDINATOR,
    AgentStatus,
    MissionEvent,
    MissionEventKind,
    MissionPhase,
    PersonReport,
    Task,
    TaskKind,
)
from coordinator import losses
from coordinator.allocation import allocate
from coordinator.balanced import balanced_tours, makespan, tour_cost
from coordinator.coverage import CellId, Coverage
from coordinator.degradation import (
    TOKEN_WITHDRAWN,
    Degradation,
)
from coordinator.rescue import Person, PersonStatus, merge_report, next_person
from coordinator.tracks import Track

log = logging.getLogger(__name__)
RESEND_S = 1.0  # sim s without an acknowledging status before a task is sent again
HELP_GAIN_CELLS = 2.0  # a scout done early helps when that saves this many cells' flight


class Dispatcher:
    """Tasks for the scouts of ``cfg`` over ``coverage``; ``homes`` are their launch points."""

    def __init__(self, cfg: MissionConfig, coverage: Coverage,
                 homes: dict[str, tuple[float, float]]) -> None:
        self.cfg = cfg
        self.coverage = coverage
        self.tracks = {d: Track(d, cfg.altitude(i), homes[d]) for i, d in enumerate(cfg.drone_ids)}
        self.rescuers = {r: Track(r, cfg.altitude(cfg.drones + i), homes[r])
                         for i, r in enumerate(cfg.rescuer_ids)}
        self.persons: list[Person] = []
        self.scouts = list(cfg.drone_ids)  # as at the start (a scout may become a rescuer)
        self.taken_over: dict[str, str] = {}  # lost rescue drone -> the scout that took over
        self.degradation = Degradation()  # losses, changes of role, invalid tokens
        # lost but may answer again: stalled past the world's bound, or its token withdrawn and
        # not yet given up on (``give_up``: the coordinator waits a wall-clock grace, as a
        # network cut heals)
        self.awaited: set[str] = set()
        self.rescue_order: list[int] = []  # person ids in the order they were dispatched
        self.events: list[MissionEvent] = []
        self.phase = MissionPhase.WAITING
        self.detail = ""
        self.coverage_time_s: float | None = None
        self.tours: dict[str, list[list[int]]] = {d: [] for d in self.tracks}  # every scan task
        self._outbox: list[Task] = []
        self._changes = 0  # grows with every change of the state above (not of the outboxes)

    @property
    def version(self) -> int:
        """Grows whenever the mission state changes: the dispatcher's own or its coverage's
        (the tasks and events waiting to be taken are not part of it)."""
        return self._changes + self.coverage.version

    def _send(self, track: Track, kind: TaskKind, t: float, cells: list[int] | None = None,
              waypoints: np.ndarray | None = None) -> None:
        self._changes += 1
        track.assignment += 1
        track.kind, track.progress = kind, 0
        track.tour = list(cells or [])
        track.sent_at, track.acknowledged, track.finished = t, False, False
        if kind is TaskKind.SCAN:
            waypoints = self.coverage.waypoints(track.tour)
            self.tours[track.drone_id].append(list(track.tour))
        pts = np.zeros((0, 2)) if waypoints is None else np.asarray(waypoints).reshape(-1, 2)
        self._outbox.append(track.task(pts))

    def take_outbox(self) -> list[Task]:
        out, self._outbox = self._outbox, []
        return out

    def take_events(self) -> list[MissionEvent]:
        out, self.events = self.events, []
        return out

    def _event(self, t: float, kind: MissionEventKind, drone: str = "",
               person: Person | None = None, detail: str = "") -> None:
        x, y, z = (float(v) for v in person.position) if person else (0.0, 0.0, 0.0)
        log.info("event %s %s %s %s", kind.value, drone, person.id if person else "", detail)
        self.events.append(MissionEvent(COORDINATOR, t, kind.value, drone,
                                        person.id if person else 0, (x, y, z), detail))

    def cell_unreachable(self, t: float, flat: int, why: str) -> None:
        """Announce that coverage cell ``flat`` was judged unreachable (``why``)."""
        x, y = self.coverage.geometry.centers(np.array([flat]))[0]
        log.info("event %s %s %s", MissionEventKind.CELL_UNREACHABLE.value, flat, why)
        cell = self.coverage.cell_id(flat)
        self.events.append(MissionEvent(COORDINATOR, t, MissionEventKind.CELL_UNREACHABLE.value,
                                        "", 0, (float(x), float(y), 0.0),
                                        f"cell {cell}: {why}"[:1000]))

    def on_person(self, report: PersonReport, t: float) -> None:
        """A scout saw a person: merge it with those known; a new one is served."""
        person, new = merge_report(self.persons, report.position, report.sender, t,
                                   self.cfg.rescue.merge_radius_m)
        self._changes += 1  # a new person, or one more report of a known one
        if new:
            x, y, _ = person.position
            self._event(t, MissionEventKind.PERSON_FOUND, report.sender, person,
                        f"person {person.id} at ({x:.2f}, {y:.2f})")
            self._serve(t)
            self._after_progress(t)  # a scout standing in may have left a tour finished

    def start(self, t: float, drones: list[str]) -> None:
        """Split every pending cell among ``drones`` (the scouts present) and send the tours."""
        cov = self.coverage
        starts = {d: self.tracks[d].home for d in drones}
        tours = allocate(self.cfg.coverage.allocator, [cov.cell_id(f) for f in cov.pending()],
                         starts, (cov.geometry.nx, cov.geometry.ny), self.cfg.coverage.cell_m)
        self.phase = MissionPhase.SCANNING
        self._changes += 1
        for d, tour in tours.items():
            self._send(self.tracks[d], TaskKind.SCAN, t, [cov.flat(c) for c in tour])
        log.info("allocation (%s): %s", self.cfg.coverage.allocator,
                 {d: len(v) for d, v in tours.items()})
        self._after_progress(t)

    def on_status(self, status: AgentStatus, t: float) -> None:
        """Progress of one drone; may finish its task and send its next one."""
        if status.sender in self.rescuers:
            self._on_rescuer(self.rescuers[status.sender], status, t)
            return
        track = self.tracks.get(status.sender)
        if track is None or track.lost:
            return  # a lost drone claims nothing until it is given work anew
        if status.assignment != track.assignment or track.kind is None:
            return
        before = track.reported
        track.acknowledged = True
        if track.kind is TaskKind.SCAN:
            skipped = set(status.skipped)
            for i in range(track.progress, min(status.progress, len(track.tour))):
                cell = track.tour[i]
                if i in skipped:
                    why = status.detail or "the drone could not get there"
                    if self.coverage.mark_unreachable(cell, why):
                        log.info("cell %s unreachable for %s: %s",
                                 self.coverage.cell_id(cell), track.drone_id, why)
                elif self.coverage.mark_scanned(cell, track.drone_id, status.sim_time):
                    track.cells_scanned += 1
            track.progress = max(track.progress, min(status.progress, len(track.tour)))
        track.finished = status.arrived
        self._changes += track.reported != before
        self._after_progress(t)

    def _on_rescuer(self, track: Track, status: AgentStatus, t: float) -> None:
        if track.lost:
            return
        if status.assignment != track.assignment or track.kind is None:
            return
        before = track.reported
        track.acknowledged = True
        was_finished, track.finished = track.finished, status.arrived or bool(status.skipped)
        self._changes += track.reported != before
        person = track.person
        if track.kind is TaskKind.RESCUE and person is not None and track.finished \
                and not was_finished:
            self._changes += 1
            track.person = None
            if status.skipped:
                person.status, person.reason = PersonStatus.UNREACHABLE, status.detail
                self._event(t, MissionEventKind.PERSON_UNREACHABLE, track.drone_id, person,
                            status.detail)
            else:
                person.status, person.delivered_at = PersonStatus.DELIVERED, t
                self._event(t, MissionEventKind.RELIEF_DELIVERED, track.drone_id, person,
                            f"by {track.drone_id}")
            self._serve(t)
        self._after_progress(t)

    def _serve(self, t: float) -> None:
        """Send every free rescue drone (at the base, over its last person, or on its way home)
        to the nearest waiting person; one done with its person and with nobody waiting goes
        home, a scout standing in for a lost one scans again. With persons waiting and every
        rescue drone lost, the scout nearest to one stands in."""
        if losses.needs_stand_in(self):
            losses.take_over(self, t)
        for track in list(self.rescuers.values()):
            if track.lost or (track.kind is TaskKind.RESCUE and not track.finished):
                continue  # gone, or on its way to a person
            person = next_person(self.persons, track.at or track.home)
            if person is not None:
                person.status, person.rescuer, person.dispatched_at = (
                    PersonStatus.DISPATCHED, track.drone_id, t)
                track.person = person
                track.at = (float(person.position[0]), float(person.position[1]))
                self.rescue_order.append(person.id)
                self._send(track, TaskKind.RESCUE, t, waypoints=np.array([track.at]))
                self._event(t, MissionEventKind.RESCUE_DISPATCHED, track.drone_id, person,
                            f"{track.drone_id} to person {person.id}; order so far "
                            f"{self.rescue_order} (nearest waiting first)")
            elif track.drone_id not in self.cfg.rescuer_ids:
                losses.back_to_scouting(self, track, t)
            elif track.kind is TaskKind.RESCUE:
                track.at = track.home
                self._send(track, TaskKind.RETURN, t, waypoints=np.array([track.home]))

    def _waiting(self) -> bool:
        return any(p.status is PersonStatus.FOUND for p in self.persons)

    def track(self, drone: str) -> Track | None:
        """The record of any drone, scout or rescue drone."""
        return self.tracks.get(drone) or self.rescuers.get(drone)

    def drone_lost(self, drone: str, t: float, reason: str = TOKEN_WITHDRAWN) -> None:
        """A drone's agent is gone, for ``reason`` (``coordinator.losses.drone_lost``)."""
        losses.drone_lost(self, drone, t, reason)

    def drone_back(self, drone: str, t: float) -> None:
        """A drone counted lost answers again (``coordinator.losses.drone_back``)."""
        losses.drone_back(self, drone, t)

    def token_back(self, drone: str, t: float) -> None:
        """The token of ``drone`` is up again (``coordinator.losses.token_back``)."""
        losses.token_back(self, drone, t)

    def give_up(self, drone: str) -> None:
        """A drone lost may answer again no more (its token stayed away): with every scout
        lost for good the scan is aborted."""
        if drone in self.awaited:
            self.awaited.discard(drone)
            self._changes += 1
            self._abort_if_no_scout_left()

    def note_invalid_presence(self, total: int) -> None:
        """``total`` liveliness tokens of no identity of the mission were ignored so far."""
        if total != self.degradation.invalid_presence:
            self.degradation.invalid_presence = total
            self._changes += 1

    def _position(self, track: Track) -> tuple[float, float]:
        """Where a scout is, as far as the coordinator knows: its last cell passed."""
        if track.kind is TaskKind.SCAN and track.progress > 0:
            x, y = self.coverage.waypoints([track.tour[track.progress - 1]])[0]
            return float(x), float(y)
        return track.at or track.home

    def _resplit(self, t: float, extra: list[int]) -> dict[str, int]:
        """Split ``extra``, every cell still on a tour and every pending cell on none among the
        scouts not lost; return the cells each holds now. With none, the mission is aborted
        unless a scout standing in as a rescue drone will come back to them."""
        active = [tr for tr in self.tracks.values() if not tr.lost]
        pool = list(dict.fromkeys(extra + [c for tr in active for c in tr.remaining]
                                  + self._unowned()))
        pool = [c for c in pool if self.coverage.status[c] == CellStatus.PENDING]
        if not active:
            self._abort_if_no_scout_left()
            return {}
        starts = {tr.drone_id: self._position(tr) for tr in active}
        tours = balanced_tours([self.coverage.cell_id(c) for c in pool], starts,
                               self.cfg.coverage.cell_m)
        for tr in active:
            self._retour(tr, tours[tr.drone_id], starts[tr.drone_id], t)
        split = {d: len(v) for d, v in tours.items()}
        log.info("re-split %d cells: %s", len(pool), split)
        return split

    def _abort_if_no_scout_left(self) -> None:
        """Abort the scan when every scout is lost for good: none is up, none stands in as a
        rescue drone (it scans again after), none may answer again (``awaited``)."""
        scouts = [tr for d, tr in [*self.tracks.items(), *self.rescuers.items()]
                  if d not in self.cfg.rescuer_ids]
        if self.phase is not MissionPhase.SCANNING or any(
                not tr.lost or tr.drone_id in self.awaited for tr in scouts):
            return
        self._finish(MissionPhase.ABORTED, "every scout lost, "
                     f"{self.coverage.count(CellStatus.PENDING)} cells left")

    def drop_unreachable(self, t: float, moved: list[int] | None = None) -> None:
        """Cells found unreachable that are still on a tour: send that tour again without them;
        likewise a tour with a cell whose waypoint ``moved``."""
        moved_set = set(moved or [])
        for track in self.tracks.values():
            left = track.remaining
            keep = [c for c in left if self.coverage.status[c] == CellStatus.PENDING]
            if (keep != left or moved_set.intersection(keep)) and not track.finished:
                if keep:
                    self._send(track, TaskKind.SCAN, t, keep)
                else:  # nothing left to scan: home (below)
                    track.progress, track.finished = len(track.tour), True
                    self._changes += 1
        self._after_progress(t)

    def tick(self, t: float) -> None:
        """Send again what was not acknowledged; end the mission at the time limit."""
        for track in [*self.tracks.values(), *self.rescuers.values()]:
            if track.kind is not None and not track.acknowledged and t - track.sent_at > RESEND_S:
                track.sent_at = t
                self._changes += 1
                pts = (self.coverage.waypoints(track.tour) if track.kind is TaskKind.SCAN
                       else np.array([track.home]) if track.kind is TaskKind.RETURN
                       else np.array([track.at]) if track.kind is TaskKind.RESCUE
                       else np.zeros((0, 2)))
                self._outbox.append(track.task(pts))
        if not self.phase.final and t > self.cfg.coverage.time_limit_s:
            left = self.coverage.count(CellStatus.PENDING)
            self._finish(MissionPhase.INCOMPLETE,
                         f"time limit {self.cfg.coverage.time_limit_s:g} s reached with {left} "
                         "cells not scanned")

    def _after_progress(self, t: float) -> None:
        if self.phase not in (MissionPhase.SCANNING, MissionPhase.RETURNING):
            return
        if self.coverage.done and self.coverage_time_s is None:
            self.coverage_time_s = t
            self.phase = MissionPhase.RETURNING
            self._changes += 1
            log.info("every reachable cell scanned at %.1f s", t)
        for track in self.tracks.values():
            idle = track.kind is TaskKind.SCAN and (track.finished or not track.remaining)
            if not idle:
                continue
            unowned = [] if self.coverage.done else self._unowned()
            if unowned:
                self._send(track, TaskKind.SCAN, t, unowned)
            elif self.coverage.done or not self._help(track, t):
                self._send(track, TaskKind.RETURN, t, waypoints=np.array([track.home]))
        home = all(tr.kind is TaskKind.RETURN and tr.finished
                   for tr in [*self.tracks.values(), *self.rescuers.values()]
                   if tr.kind is not None)
        served = not any(p.status.open for p in self.persons)
        if self.coverage.done and home and served:
            found = len(self.persons)
            delivered = sum(p.status is PersonStatus.DELIVERED for p in self.persons)
            self._finish(MissionPhase.COMPLETE, "every reachable cell scanned, "
                         f"{delivered} of {found} persons found served, drones home")

    def _help(self, idle: Track, t: float) -> bool:
        """A scout done with its tour takes over part of the tour of the scout with the most
        flight left (counted from the cells they last passed), when splitting that tour
        between the two shortens it by ``HELP_GAIN_CELLS`` cells at least; True when it did."""
        cell_m = self.cfg.coverage.cell_m
        busy = [tr for tr in self.tracks.values() if tr is not idle and not tr.lost
                and tr.kind is TaskKind.SCAN and not tr.finished and tr.remaining]
        if not busy:
            return False
        left = {tr.drone_id: tour_cost([self.coverage.cell_id(c) for c in tr.remaining],
                                       self._position(tr), cell_m) for tr in busy}
        top = max(busy, key=lambda tr: (left[tr.drone_id], tr.drone_id))
        starts = {top.drone_id: self._position(top), idle.drone_id: self._position(idle)}
        tours = balanced_tours([self.coverage.cell_id(c) for c in top.remaining], starts, cell_m)
        shared = makespan(tours, starts, cell_m)
        if not tours[idle.drone_id] or shared > left[top.drone_id] - HELP_GAIN_CELLS * cell_m:
            return False
        log.info("%s helps %s: takes %d of its %d cells left (%.0f m of flight left, %.0f m "
                 "shared)", idle.drone_id, top.drone_id, len(tours[idle.drone_id]),
                 len(top.remaining), left[top.drone_id], shared)
        for tr in (top, idle):
            self._retour(tr, tours[tr.drone_id], starts[tr.drone_id], t)
        return True

    def _retour(self, tr: Track, tour: list[CellId], at: tuple[float, float], t: float) -> None:
        """Scout ``tr``'s share of a re-split, flown from ``at``: sent when it changed; none
        ends its scan (its cells went to others: done, home later)."""
        flats = [self.coverage.flat(c) for c in tour]
        if flats and flats != tr.remaining:
            tr.at = at
            self._send(tr, TaskKind.SCAN, t, flats)
        elif not flats and tr.remaining:  # (its tour cut to what it flew: where it is holds)
            tr.tour, tr.at, tr.finished = tr.tour[:tr.progress], at, True
            self._changes += 1

    def _unowned(self) -> list[int]:
        """Pending cells on no drone's remaining tour."""
        owned = {c for tr in self.tracks.values() for c in tr.remaining}
        return [c for c in self.coverage.pending() if c not in owned]

    def abort(self, why: str) -> None:
        """End the mission as aborted (``why`` in words), unless it has ended already."""
        if not self.phase.final:
            self._finish(MissionPhase.ABORTED, why)

    def _finish(self, phase: MissionPhase, detail: str) -> None:
        self.phase, self.detail = phase, detail
        self._changes += 1
        log.info("mission %s: %s", phase.value, detail)
