"""What the dashboard's event log says of an event: pure functions of the message's fields."""

from __future__ import annotations

from common.messages import EventKind

WORLD_EVENT_TEXTS = {EventKind.STARTED: "world started", EventKind.STOPPED: "world stopped",
                     EventKind.COLLISION: "{d} collision", EventKind.AGENT_SILENT:
                     "{d} agent silent", EventKind.AGENT_BACK: "{d} agent back",
                     EventKind.FAILSAFE: "{d} failsafe",
                     EventKind.FAILSAFE_LANDED: "{d} failsafe landed"}


def world_event_text(kind: str, drone_id: str, detail: str) -> str:
    """A world event of ``kind`` about ``drone_id``, with its detail after a colon."""
    tail = f": {detail}" if detail else ""
    known = WORLD_EVENT_TEXTS.get(EventKind(kind)) if kind in set(EventKind) else None
    return (known.format(d=drone_id) if known else kind) + tail


def lost_text(detail: str, drone_id: str, role: str) -> str:
    """A drone lost: the coordinator's detail names the drone with its role then ("scout d2
    lost (token withdrawn) with ..."), kept as it is; else the ``role`` as seen here."""
    head, named, _ = detail.partition(f"{drone_id} lost")
    return detail if named and head.strip() else f"{role} {drone_id} lost: {detail}"


def cell_unreachable_text(detail: str, cell: tuple[int, int] | None) -> str:
    """A cell found unreachable; the detail reads "cell (col, row): why"."""
    where, sep, why = detail.partition(": ")
    reason = why if sep and where.startswith("cell") else detail
    return f"cell {cell or '?'} unreachable: {reason}"
