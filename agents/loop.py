"""An agent node's run: a task flight first waits for the coordinator, then the node answers
the world's states until its flight or the mission ends, the world is lost, or it is stopped.

Wall time (the node's clock) only bounds the waits: for the coordinator at the start
(``sim.startup_timeout_s``), for the world (``flight.world_timeout_s``, with the start-up wait
on top before the first state) and, once its token vanished while the agent is linked to the
network, ``common.clock.WORLD_GRACE_S`` (``common.clock.world_gone``).
"""

from __future__ import annotations

import logging
import threading
from typing import TYPE_CHECKING

from agents.budget import STEP_CPU_S
from agents.flight import FlightEnd
from agents.setup import Outcome
from common.clock import world_gone
from common.heartbeat import Heartbeat

if TYPE_CHECKING:
    from agents.node import AgentNode

log = logging.getLogger(__name__)


def run(node: AgentNode, stop: threading.Event) -> Outcome:
    """Fly until landed after arriving, the sim-time limit, the world's loss, or ``stop``;
    then withdraw the liveliness token, so that the world no longer waits for this agent."""
    heartbeat = node.heartbeat = Heartbeat(node.bus, node.drone_id, step_cpu_s=2 * STEP_CPU_S)
    try:
        _await_coordinator(node, stop)
        return _fly(node, stop)
    finally:
        heartbeat.close()
        node.heartbeat = None  # the loop's thread is done: its CPU clock is gone
        node.withdraw()


def _await_coordinator(node: AgentNode, stop: threading.Event) -> None:
    """A task flight first waits (``sim.startup_timeout_s``) for the coordinator: it must
    follow its ticks from the first."""
    deadline = node.wall_clock() + node.cfg.sim.startup_timeout_s
    while node.expects_coordinator and not node.coordinator_present and not stop.is_set():
        if node.wall_clock() > deadline:
            node.note_nondeterminism("started without the coordinator after "
                                     f"{node.cfg.sim.startup_timeout_s:g} s")
            return
        node.file_inbox(0.1)


def _fly(node: AgentNode, stop: threading.Event) -> Outcome:
    cfg = node.cfg
    first_wait = cfg.sim.startup_timeout_s + cfg.flight.world_timeout_s
    node.world_heard = node.wall_clock()
    while not stop.is_set():
        state = node.next_state(0.1)
        if (node.final_frame is not None and node.last_frame + 1 >= node.final_frame) or (
                node.phase.final and node.final_frame is None):
            log.info("%s: mission %s, mode %s", node.drone_id, node.phase.value,
                     node.flight.mode.value)
            return Outcome.MISSION_OVER
        node.world_gone_at, gone = world_gone(node.world_gone_at, node.wall_clock(),
                                              node.bus.linked)
        if gone:
            log.error("%s: the world process is gone (its liveliness token vanished); "
                      "nothing left to fly", node.drone_id)
            return Outcome.WORLD_LOST
        if state is None:
            quiet = node.wall_clock() - node.world_heard
            if quiet > (first_wait if node.last_frame < 0 else cfg.flight.world_timeout_s):
                log.error("%s: no state from the world for %.1f s", node.drone_id, quiet)
                return Outcome.WORLD_LOST
            continue
        node.step(state)
        if node.heartbeat is not None:
            node.heartbeat.progress(state.frame)
        end = node.flight.ended(state.sim_time)
        if end is FlightEnd.UNREACHABLE:
            log.error("%s: target %s unreachable: %s", node.drone_id, node.flight.target,
                      node.flight.detail)
        elif end is FlightEnd.TIME_LIMIT:
            log.error("%s: not done after %.1f s of sim time (mode %s)", node.drone_id,
                      cfg.flight.time_limit_s, node.flight.mode.value)
        if end is not None:
            return Outcome(end.value)
    return Outcome.STOPPED
