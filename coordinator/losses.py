"""Drones lost and back: what the dispatcher does when an agent is gone (its cells split anew,
its person waiting again, a scout standing in for the last rescue drone) and when it answers
again (work at once, whatever its role), each recorded in the dispatcher's ``degradation``.
Functions of the ``Dispatcher`` they change."""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import numpy as np

from common.messages import MissionEventKind, MissionPhase, TaskKind
from coordinator.degradation import (
    AWAITED,
    BY_TOKEN,
    RESCUE,
    SCOUT,
    TOKEN_WITHDRAWN,
    Loss,
    RoleChange,
)
from coordinator.rescue import PersonStatus, next_person
from coordinator.tracks import Track

if TYPE_CHECKING:
    from coordinator.dispatch import Dispatcher

log = logging.getLogger("coordinator.dispatch")



def drone_lost(d: Dispatcher, drone: str, t: float, reason: str = TOKEN_WITHDRAWN) -> None:
    """A drone's agent is gone (``reason``, in words). A scout's cells left are split anew
    among the others; a rescue drone's person waits again and, with no rescue drone left,
    the scout nearest to it stands in (its own cells split among the other scouts). A
    drone lost for its silence or its token's absence may answer again (``d.awaited``, until
    ``d.give_up``): with every scout lost the mission waits for one (until the time limit)
    unless none may."""
    track = d.track(drone)
    if track is None or d.phase.final:
        return
    if reason in AWAITED:
        d.awaited.add(drone)
    if track.lost:  # a stalled one whose token went too: awaited still, until given up
        return
    if drone in d.rescuers:
        rescuer_lost(d, drone, t, reason)
        return
    left = track.remaining
    d._changes += 1
    track.lost, track.kind, track.tour, track.progress = True, None, [], 0
    loss = Loss(drone, SCOUT, float(t), reason, len(left))
    d.degradation.losses.append(loss)
    if d.phase is MissionPhase.SCANNING:
        loss.resplit = d._resplit(t, left)
    split = ", ".join(f"{d} {n}" for d, n in loss.resplit.items()) or "none"
    d._event(t, MissionEventKind.DRONE_LOST, drone,
                detail=f"scout {drone} lost ({reason}) with {len(left)} cells left; "
                f"re-split: {split}"[:1000])
    d._after_progress(t)


def drone_back(d: Dispatcher, drone: str, t: float) -> None:
    """A drone counted lost answers again: it rejoins at once, with a new assignment
    (statuses about its old one change nothing): a scout in a re-split of the cells left
    (home if none come its way), a rescue drone to the next person waiting (a scout that
    stood in for one scans again when nobody needs it)."""
    track = d.track(drone)
    if track is None or not track.lost or d.phase.final:
        return
    track.lost = False
    d.awaited.discard(drone)
    d._changes += 1
    loss = d.degradation.open_loss(drone)
    if loss is not None:
        loss.rejoined_at_s = float(t)
    log.info("%s is back: given work anew", drone)
    if drone in d.rescuers:
        d._serve(t)  # a stand-in nobody needs goes back to scanning in there
    elif d.phase is MissionPhase.SCANNING:
        d._resplit(t, [])
    if track.kind is None and not track.lost:  # nothing for it: home
        track.at = track.home
        d._send(track, TaskKind.RETURN, t, waypoints=np.array([track.home]))
    d._after_progress(t)


def token_back(d: Dispatcher, drone: str, t: float) -> None:
    """The liveliness token of ``drone`` is up: if it was counted lost for its token's
    absence, it is back (one lost for its silence comes back when the world hears it)."""
    loss = d.degradation.open_loss(drone)
    track = d.track(drone)
    if loss is not None and loss.reason in BY_TOKEN and track is not None and track.lost:
        drone_back(d, drone, t)


def rescuer_lost(d: Dispatcher, drone: str, t: float, reason: str) -> None:
    track = d.rescuers[drone]
    if track.lost or d.phase.final:
        return
    d._changes += 1
    person, track.person = track.person, None
    track.lost, track.kind = True, None
    if person is not None and person.status is PersonStatus.DISPATCHED:
        person.status, person.rescuer, person.dispatched_at = PersonStatus.FOUND, "", None
    loss = Loss(drone, RESCUE, float(t), reason, 0)
    d.degradation.losses.append(loss)
    taker = ""
    if needs_stand_in(d):
        taker, loss.resplit = take_over(d, t)
    d._event(t, MissionEventKind.DRONE_LOST, drone, person,
                f"rescue drone {drone} lost ({reason})"
                + (f" on its way to person {person.id}" if person else "")
                + (f"; scout {taker} stands in" if taker else ""))
    d._serve(t)
    d._after_progress(t)


def needs_stand_in(d: Dispatcher) -> bool:
    """Persons wait, every rescue drone is lost and a scout is not."""
    return (bool(d.rescuers) and all(r.lost for r in d.rescuers.values())
            and d._waiting() and any(not tr.lost for tr in d.tracks.values()))


def take_over(d: Dispatcher, t: float) -> tuple[str, dict[str, int]]:
    """The scout nearest to a waiting person becomes a rescue drone in place of the one
    lost last; its cells left are split among the other scouts. Returns the scout and
    the re-split (cells per scout; empty if none was made)."""
    def gap(tr: Track) -> float:
        here = d._position(tr)
        person = next_person(d.persons, here)
        return (float(np.hypot(*(person.position[:2] - np.asarray(here))))
                if person is not None else float("inf"))

    pick = min((tr for tr in d.tracks.values() if not tr.lost), key=gap)
    lost = d.degradation.last_lost(RESCUE) or next(
        r for r, tr in d.rescuers.items() if tr.lost)
    left = pick.remaining
    pick.at = d._position(pick)
    pick.kind, pick.tour, pick.progress = None, [], 0
    del d.tracks[pick.drone_id]
    d.rescuers[pick.drone_id] = pick
    d.taken_over[lost] = pick.drone_id
    d.degradation.role_changes.append(
        RoleChange(pick.drone_id, SCOUT, RESCUE, float(t), lost))
    d._changes += 1
    log.info("scout %s takes the rescue over from %s", pick.drone_id, lost)
    split = d._resplit(t, left) if d.phase is MissionPhase.SCANNING else {}
    return pick.drone_id, split


def back_to_scouting(d: Dispatcher, track: Track, t: float) -> None:
    """A scout that stood in for a lost rescue drone, with nobody waiting for it, scans
    again: in a re-split of the cells left (home if none come its way)."""
    drone = track.drone_id
    del d.rescuers[drone]
    d.tracks[drone] = track
    track.kind, track.tour, track.progress, track.person = None, [], 0, None
    change = d.degradation.open_change(drone)
    if change is not None:
        change.back_at_s = float(t)
    d._changes += 1
    log.info("%s is a scout again", drone)
    if d.phase is MissionPhase.SCANNING:
        d._resplit(t, [])
    if track.kind is None:
        track.at = track.home
        d._send(track, TaskKind.RETURN, t, waypoints=np.array([track.home]))
