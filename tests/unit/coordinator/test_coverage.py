"""The coverage grid: cell bookkeeping and reachability judged on the inflated map."""

from __future__ import annotations

import numpy as np

from common.config import load_config
from common.grid import CellStatus, GridGeometry
from coordinator.coverage import Coverage, reachable_ground

CELLS = GridGeometry(12.0, 12.0, 3.0)  # 4 x 4 cells
FINE = GridGeometry(12.0, 12.0, 0.1)
BASE = (1.0, 1.0)


def test_the_default_mission_has_the_papers_10_by_10_grid_of_3_m_cells() -> None:
    cov = Coverage.for_mission(load_config())
    assert (cov.geometry.nx, cov.geometry.ny, cov.total) == (10, 10, 100)
    assert cov.centres([0, 99]).tolist() == [[1.5, 1.5], [28.5, 28.5]]
    assert cov.cell_id(12) == (2, 1) and cov.flat((2, 1)) == 12


def test_an_open_map_leaves_every_cell_reachable() -> None:
    assert reachable_ground(CELLS, FINE, np.zeros(FINE.shape, bool), BASE)[0] == {}


def test_a_blocked_cell_is_inside_obstacles_and_an_enclosed_one_is_cut_off() -> None:
    blocked = np.zeros(FINE.shape, bool)
    blocked[60:90, 0:30] = True  # cell (0, 2) wholly blocked
    blocked[58:92, 58:92] = True  # a wall around cell (2, 2) ...
    blocked[61:89, 61:89] = False  # ... with free ground inside
    verdicts, _ = reachable_ground(CELLS, FINE, blocked, BASE)
    assert verdicts[CELLS.nx * 2 + 0] == "inside obstacles"
    assert verdicts[CELLS.nx * 2 + 2].startswith("enclosed")
    assert len(verdicts) == 2  # the cells the wall touches keep free ground outside it


def test_scans_and_verdicts_are_kept_once_and_a_scan_overrules_unreachable() -> None:
    cov = Coverage(CELLS)
    assert cov.mark_unreachable(5, "enclosed") and not cov.mark_unreachable(5, "again")
    assert cov.mark_scanned(5, "d1", 10.0)  # it got there after all
    assert cov.status[5] == CellStatus.SCANNED and 5 not in cov.reasons
    assert not cov.mark_scanned(5, "d2", 11.0) and cov.scanned_by[5] == "d1"
    assert cov.count(CellStatus.SCANNED) == 1 and not cov.done
    for f in range(16):
        cov.mark_scanned(f, "d1", 12.0)
    assert cov.done and cov.pending() == []


def test_a_cell_whose_centre_is_walled_in_gets_a_waypoint_on_ground_joined_to_the_base() -> None:
    blocked = np.zeros(FINE.shape, bool)
    blocked[65:85, 65:85] = True  # a wall around the centre (7.5, 7.5) of cell (2, 2) ...
    blocked[67:83, 67:83] = False  # ... free inside, and free ground around it in the cell
    cov = Coverage(CELLS)
    marked, moved = cov.judge_reachability(FINE, blocked, BASE)
    flat = cov.flat((2, 2))
    assert marked == [] and moved == [flat]
    x, y = cov.waypoints([flat])[0]
    assert 6.0 <= x <= 9.0 and 6.0 <= y <= 9.0  # still in the cell
    assert not (6.5 <= x <= 8.5 and 6.5 <= y <= 8.5)  # outside the wall
    assert cov.judge_reachability(FINE, blocked, BASE) == ([], [])  # moved once
