"""What the coordinator tells about the mission, built from its state: the mission status it
publishes, the progress line it logs, and what it writes at the end (the final map,
``map.npz``, and its results, ``coordinator_results.json``, with the mission record the launcher's
report takes up). Pure but for ``write_map``, which writes its file."""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from common.config import MissionConfig
from common.grid import CellStatus
from common.messages import COORDINATOR, MissionPhase, MissionStatus
from coordinator.dispatch import Dispatcher
from coordinator.mapping import OccupancyGrid
from coordinator.state import CoordinatorState


def mission_status(d: Dispatcher, sim_time: float, dropped: int) -> MissionStatus:
    """The mission status at ``sim_time`` [s]; ``dropped``: invalid messages dropped so far."""
    c = d.coverage
    by = Counter(c.scanned_by.values())
    served = sum(not p.status.open for p in d.persons)
    return MissionStatus(COORDINATOR, sim_time, d.phase.value, c.total,
                         c.count(CellStatus.SCANNED), c.count(CellStatus.UNREACHABLE),
                         d.detail, c.status.tobytes(), tuple(d.scouts),
                         tuple(by.get(s, 0) for s in d.scouts), len(d.persons), served, dropped)


def progress_line(status: MissionStatus) -> str:
    """One line of the log on how far the mission got."""
    return (f"progress: {status.phase} at {status.sim_time:.1f} s sim, {status.cells_scanned}/"
            f"{status.cells_total} cells scanned, {status.cells_unreachable} unreachable"
            + (f" ({status.detail})" if status.detail else ""))


def mission_record(cfg: MissionConfig, d: Dispatcher) -> dict[str, Any]:
    """The coverage mission as the coordinator saw it, for the report: a mission not in a final
    phase counts as aborted."""
    c = d.coverage
    final = d.phase.final
    return {"outcome": d.phase.value if final else MissionPhase.ABORTED.value,
            "reason": d.detail if final else f"stopped in phase {d.phase.value}",
            "allocator": cfg.coverage.allocator,
            "coverage_time_s": d.coverage_time_s,
            "cell_m": cfg.coverage.cell_m, "speed_mps": cfg.coverage.speed_mps,
            "inflation_m": cfg.planning.inflation_m,
            "rescue_arrive_m": cfg.rescue.arrive_radius_m,
            "grid": [c.geometry.nx, c.geometry.ny],
            "cells_total": c.total, "cells_scanned": c.count(CellStatus.SCANNED),
            "cells_unreachable": c.count(CellStatus.UNREACHABLE),
            "unreachable": {str(list(c.cell_id(f))): why for f, why in c.reasons.items()},
            "persons": [p.record() for p in d.persons],
            "rescue_order": d.rescue_order,
            "rescuers": {tr.drone_id: {"altitude_m": tr.altitude, "tasks": tr.assignment,
                                       "lost": tr.lost}
                         for tr in d.rescuers.values() if tr.drone_id not in d.scouts},
            "taken_over": d.taken_over,
            "drones": {tr.drone_id: {"altitude_m": tr.altitude,
                                     "cells_scanned": tr.cells_scanned,
                                     "tasks": tr.assignment, "lost": tr.lost,
                                     "tours": [[list(c.cell_id(f)) for f in tour]
                                               for tour in d.tours[tr.drone_id]]}
                       for tr in map(d.track, d.scouts) if tr is not None}}


def coordinator_results(state: CoordinatorState, merge_s: list[float],
                        bus_dropped: dict[str, int], bus_sent: dict[str, int],
                        journal_records: int, recovered: dict[str, int],
                        mission: dict[str, Any] | None) -> dict[str, Any]:
    """The coordinator's results: reports merged, map traffic, the median CPU time of a merge
    (``merge_s`` [s] each), messages dropped and sent per key, the journal's records written and
    replayed, the ``degradation`` record (``coordinator.degradation``: drones lost, changes of
    role, invalid liveliness tokens) and the ``mission`` record (left out without dispatch)."""
    merge_ms = sorted(1e3 * s for s in merge_s)
    out = {"sim_time_s": state.sim_time, "reports": dict(state.reports),
           "map_updates": state.map.seq, "map_update_bytes": state.map.update_bytes,
           "merge_ms_median": merge_ms[len(merge_ms) // 2] if merge_ms else math.nan,
           "bus_dropped": dict(bus_dropped), "bus_sent": dict(bus_sent),
           "journal": {"records": journal_records, "recovered": recovered},
           "degradation": state.dispatcher.degradation.record()}
    if mission is not None:
        out["mission"] = mission
    return out


def write_map(path: Path, grid: OccupancyGrid) -> None:
    """Write the final map (hit and miss counts, states, shape, resolution) to ``path``
    (``.npz``), whole or not at all."""
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, hits=grid.hits, misses=grid.misses, states=grid.states(),
                        shape=np.array(grid.geometry.shape),
                        resolution=grid.geometry.resolution_m)
    tmp.replace(path)


def recovery_line(state: CoordinatorState, recovered: dict[str, int]) -> str:
    """The log line of a coordinator taken up from its journal (``recovered``: the snapshot
    and the records of each kind replayed)."""
    counts = dict(recovered)
    snapshot = counts.pop("snapshot")
    d = state.dispatcher
    return (f"recovered from the journal ({'a' if snapshot else 'no'} snapshot, "
            f"{counts or 'no records'}): phase {d.phase.value} at {state.sim_time:.1f} s sim, "
            f"map update {state.map.seq}, {state.coverage.count(CellStatus.SCANNED)}/"
            f"{state.coverage.total} cells scanned, {len(d.persons)} persons")
