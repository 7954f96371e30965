"""Draining a node's inbox: the queue its bus callbacks feed."""

from __future__ import annotations

import queue
from typing import TypeVar

T = TypeVar("T")


def drain(inbox: queue.SimpleQueue[T], timeout: float) -> list[T]:
    """Everything in ``inbox``, waiting up to ``timeout`` seconds for the first item."""
    try:
        items = [inbox.get(timeout=timeout)] if timeout > 0 else [inbox.get_nowait()]
    except queue.Empty:
        return []
    while True:
        try:
            items.append(inbox.get_nowait())
        except queue.Empty:
            return items
