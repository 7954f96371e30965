"""What the coordinator has heard of each agent, and when a tick may be decided: the
frame-stamping rule, on the coordinator's side (README, "Time and synchronisation").

Tick ``j`` hears every report and status of the frames before ``common.ticks.decided_at(j)``.
Each agent's statuses form a chain (each one's ``since`` is one past the frame of the one
before) and say how many obstacle and person reports it sent of the frames they cover; the
coordinator decides tick ``j`` once, for every agent it waits for, the chain reaches the last
frame the tick hears and every report it claims has come. Then it acts on what it holds of
those frames in a fixed order (``Held.take``), whatever order it arrived in. Pure.
"""

from __future__ import annotations

import heapq
import itertools
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from common.messages import AgentStatus, EventKind, ObstacleReport, PersonReport, WorldEvent
from common.ticks import decided_at

KINDS = ("report", "person", "status")  # the order a frame's messages are acted on in


@dataclass
class Claim:
    """A status's word: ``reports`` reports of the frames ``since`` to ``frame``."""

    since: int
    frame: int
    reports: int


@dataclass
class Ledger:
    """One agent's chain of statuses and the reports come of each frame. ``covered`` is the
    last frame the chain reaches without a gap (None: nothing heard since the coordinator
    started over from its journal, so the chain starts after the first status heard)."""

    covered: int | None = -1
    claims: list[Claim] = field(default_factory=list)  # not yet seen to be met
    waiting: dict[int, Claim] = field(default_factory=dict)  # by since: beyond a gap
    received: Counter[int] = field(default_factory=Counter)  # reports come, by frame

    def report(self, frame: int) -> None:
        """A report of ``frame`` came (valid or not: it was sent)."""
        self.received[frame] += 1

    def status(self, since: int, frame: int, reports: int) -> None:
        """A status covering frames ``since`` to ``frame`` with ``reports`` reports came. The
        first one heard since a restart starts the chain after it: the reports it counts may
        have been sent before the coordinator listened, and would be waited for forever."""
        if self.covered is None:
            self.covered = frame
            return
        if frame <= self.covered:
            return  # a status already covered (sent again, or before a restart)
        self.waiting[since] = Claim(since, frame, reports)
        while self.covered + 1 in self.waiting:
            claim = self.waiting.pop(self.covered + 1)
            self.claims.append(claim)
            self.covered = claim.frame

    def covers(self, frame: int) -> bool:
        """Whether everything this agent sent of the frames up to ``frame`` has come."""
        if self.covered is None or self.covered < frame:
            return False
        self.claims = [c for c in self.claims if not self._met(c)]
        return all(c.since > frame for c in self.claims)

    def _met(self, c: Claim) -> bool:
        return sum(n for f, n in self.received.items() if c.since <= f <= c.frame) >= c.reports

    def forget_before(self, frame: int) -> None:
        """Drop the report counts of frames before ``frame`` that no claim needs any more: not
        those of a claim unmet, nor those beyond the chain (a status yet to come claims them,
        as after the agent was stopped and caught up)."""
        keep = min(frame, *(c.since for c in self.claims),
                   -1 if self.covered is None else self.covered + 1)
        for f in [f for f in self.received if f < keep]:
            del self.received[f]


@dataclass
class Held:
    """Messages from the agents held until the tick that hears their frame."""

    _heap: list[tuple[int, int, str, int, str, Any]] = field(default_factory=list)
    _order: itertools.count = field(default_factory=itertools.count)

    def add(self, frame: int, kind: str, sender: str, key: str, msg: Any) -> None:
        heapq.heappush(self._heap, (frame, KINDS.index(kind), sender, next(self._order),
                                    key, msg))

    def take(self, before: int) -> list[tuple[str, str, Any]]:
        """(kind, key, message) of every message of the frames before ``before``, ordered by
        frame, then kind (``KINDS``), then sender (then arrival, among copies of one)."""
        out = []
        while self._heap and self._heap[0][0] < before:
            _frame, kind, _sender, _n, key, msg = heapq.heappop(self._heap)
            out.append((KINDS[kind], key, msg))
        return out

    def __len__(self) -> int:
        return len(self._heap)


@dataclass
class Hearing:
    """What the coordinator heard of the agents of ``drones``: their ledgers and messages, who
    is present and who the world left behind, and how far the world's beats say it got."""

    drones: tuple[str, ...]
    recovered: bool = False  # taken up from a journal: the chains start at the next status
    present: set[str] = field(default_factory=set)  # their liveliness token is up
    silent: set[str] = field(default_factory=set)  # the world stopped waiting for them
    world_frame: int = -1
    held: Held = field(default_factory=Held)
    ledgers: dict[str, Ledger] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.ledgers = {d: Ledger(None if self.recovered else -1) for d in self.drones}

    def count(self, msg: ObstacleReport | PersonReport | AgentStatus) -> None:
        """Enter ``msg`` in its sender's ledger (whatever it holds: it was sent)."""
        ledger = self.ledgers.get(msg.sender)
        if ledger is None:
            return
        if isinstance(msg, AgentStatus):
            ledger.status(msg.since, msg.frame, msg.reports)
        else:
            ledger.report(msg.frame)

    def left(self, drone: str) -> None:
        """The token of ``drone`` went: its link dropped (a network cut, or its end), and
        what it sent meanwhile may never come; its chain starts over after the first status
        heard, as after a restart, so that no tick waits for it forever."""
        self.present.discard(drone)
        if drone in self.ledgers:
            self.ledgers[drone] = Ledger(None)

    def world_event(self, event: WorldEvent) -> None:
        """The world got to ``event``'s frame; it stopped waiting for an agent or took it back."""
        self.world_frame = max(self.world_frame, event.frame)
        if event.kind == EventKind.AGENT_SILENT:
            self.silent.add(event.drone_id)
        elif event.kind == EventKind.AGENT_BACK:
            self.silent.discard(event.drone_id)

    def awaited(self) -> list[str]:
        """The agents a tick waits for: present, and not left behind by the world."""
        return [d for d in self.drones if d in self.present and d not in self.silent]

    def ready(self, tick: int) -> bool:
        """Whether every awaited agent's reports and statuses of the frames tick ``tick``
        hears have come (without any agent to wait for: whether the world got that far).
        Never before the world was heard: it declares its subscriptions before it beats or
        speaks, so a tick published earlier could miss it, and it would wait for it forever."""
        if self.world_frame < 0:
            return False
        last = decided_at(tick) - 1
        awaited = self.awaited()
        if not awaited:
            return self.world_frame >= last + 1
        return all(self.ledgers[d].covers(last) for d in awaited)

    def take(self, tick: int) -> list[tuple[str, str, Any]]:
        """What tick ``tick`` hears, in the order to act on it (``Held.take``)."""
        heard = self.held.take(decided_at(tick))
        for ledger in self.ledgers.values():
            ledger.forget_before(decided_at(tick))
        return heard
