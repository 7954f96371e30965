"""The coordinator's side of the frame-stamping rule: a tick is decided only once every
report and status of the frames it hears has come, and acts on them in a fixed order."""

from __future__ import annotations

from common.messages import WORLD, EventKind, WorldEvent
from coordinator.ledger import Hearing, Held, Ledger


def test_a_frame_is_covered_once_the_status_chain_reaches_it_and_its_reports_came() -> None:
    ledger = Ledger()
    assert ledger.covers(-1) and not ledger.covers(3)
    ledger.status(0, 3, reports=2)
    assert not ledger.covers(3)  # two reports claimed, none came
    ledger.report(1)
    assert not ledger.covers(3)
    ledger.report(3)
    assert ledger.covers(3) and not ledger.covers(4)


def test_a_status_beyond_a_gap_waits_for_the_one_before_it() -> None:
    ledger = Ledger()
    ledger.status(4, 7, reports=0)  # the status of frames 0-3 is still on its way
    assert not ledger.covers(3) and not ledger.covers(7)
    ledger.status(0, 3, reports=0)
    assert ledger.covers(7)


def test_after_a_restart_the_chain_starts_after_the_first_status_heard() -> None:
    ledger = Ledger(covered=None)
    assert not ledger.covers(-1)
    ledger.status(400, 403, reports=1)  # its report may have gone out before anyone listened
    assert ledger.covers(403) and not ledger.covers(404)
    ledger.status(404, 407, reports=1)
    assert not ledger.covers(407)
    ledger.report(406)
    assert ledger.covers(407)


def test_reports_ahead_of_the_chain_are_kept_until_a_status_claims_them() -> None:
    ledger = Ledger()
    ledger.status(0, 3, reports=0)
    for frame in (10, 20):  # sent by an agent catching up; its status is still on its way
        ledger.report(frame)
    ledger.forget_before(100)  # the ticks went on without it meanwhile
    ledger.status(4, 23, reports=2)
    assert ledger.covers(23)


def test_held_messages_come_out_by_frame_kind_and_sender_whatever_the_arrival() -> None:
    held = Held()
    held.add(5, "status", "d1", "k", "s5-d1")
    held.add(5, "report", "d2", "k", "r5-d2")
    held.add(9, "report", "d1", "k", "r9-d1")
    held.add(5, "report", "d1", "k", "r5-d1")
    held.add(4, "person", "d2", "k", "p4-d2")
    assert [m for _, _, m in held.take(8)] == ["p4-d2", "r5-d1", "r5-d2", "s5-d1"]
    assert len(held) == 1 and held.take(9) == [] and len(held.take(10)) == 1


def test_no_tick_is_decided_before_the_world_was_heard_even_with_every_agent_present() -> None:
    hearing = Hearing(("d1",))
    hearing.present.add("d1")
    assert not hearing.ready(0)  # the world may not be listening yet: it would miss tick 0
    hearing.world_event(WorldEvent(WORLD, 0, 0.0, EventKind.STARTED, "", "2 drones"))
    assert hearing.ready(0) and not hearing.ready(1)  # the agent's chain covers no frame yet
    hearing.ledgers["d1"].status(0, 3, reports=0)
    assert hearing.ready(1)


def test_a_chain_broken_while_the_link_was_down_starts_over_once_the_token_went() -> None:
    """A status lost when an agent's link dropped leaves a gap no status fills: once its
    token went, the chain starts after the first status heard, and the ticks go on."""
    hearing = Hearing(("d1",))
    hearing.present.add("d1")
    hearing.world_event(WorldEvent(WORLD, 0, 0.0, EventKind.STARTED, "", "1 drone"))
    hearing.ledgers["d1"].status(0, 3, reports=0)
    hearing.ledgers["d1"].status(8, 11, reports=0)  # the one of frames 4-7 was lost
    assert hearing.ready(1) and not hearing.ready(2)
    hearing.left("d1")
    assert "d1" not in hearing.present
    hearing.present.add("d1")  # its token is back
    hearing.ledgers["d1"].status(12, 15, reports=2)  # the first heard: starts the chain
    hearing.ledgers["d1"].status(16, 19, reports=0)
    assert hearing.ready(5) and not hearing.ready(6)
