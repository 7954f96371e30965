"""What the mission does at each of the coordinator's ticks: it starts once the scouts are
there, judges once a sim second which cells the drones can reach on the published map, and
moves the dispatcher on."""

from __future__ import annotations

import logging

from common.config import MissionConfig
from common.layout import BASE_XY
from common.messages import MissionPhase
from common.occupancy import blocked_cells
from coordinator.dispatch import Dispatcher
from coordinator.mapping import SharedMap
from coordinator.state import REACH_EVERY_S, CoordinatorState

log = logging.getLogger(__name__)


def advance(s: CoordinatorState, cfg: MissionConfig, present: set[str], late: bool) -> None:
    """Move the mission of ``cfg`` on at the state's sim time: start it when every scout is
    ``present`` (or some are and it is ``late``), or judge reachability when due and tick the
    dispatcher."""
    d, t = s.dispatcher, s.sim_time
    if d.phase.final:
        return
    if d.phase is MissionPhase.WAITING:
        scouts = [x for x in cfg.drone_ids if x in present]
        if len(scouts) == len(cfg.drone_ids) or (late and scouts):
            if len(scouts) < len(cfg.drone_ids):
                log.warning("starting with scouts %s only", scouts)
            d.start(t, scouts)
        return
    if t >= s.next_reach:
        s.next_reach = t + REACH_EVERY_S
        judge_reachability(s.map, d, cfg.planning.inflation_m, t)
    d.tick(t)


def judge_reachability(shared: SharedMap, d: Dispatcher, inflation_m: float, t: float) -> None:
    """Grow the map's trunks by ``inflation_m`` [m] and label the free ground joined to the
    base: cells with none, or cut off, are unreachable from sim time ``t`` [s] on; a cell whose
    centre is blocked gets its waypoint moved to the nearest joined ground. The dispatcher
    drops them from the tours."""
    blocked = blocked_cells(shared.geometry, shared.published, inflation_m)
    found, moved = d.coverage.judge_reachability(shared.geometry, blocked, BASE_XY)
    for flat, why in found:
        log.info("cell %s unreachable: %s", d.coverage.cell_id(flat), why)
        d.cell_unreachable(t, flat, why)
    for flat in moved:
        log.info("cell %s: waypoint moved to %s, the nearest ground joined to the base",
                 d.coverage.cell_id(flat), d.coverage.moved[flat])
    if found or moved:
        d.drop_unreachable(t, moved)
