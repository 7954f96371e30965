"""The coverage grid: the area cut into cells sized to the person detector, and what is known of
each (still to scan, scanned by whom and when, or unreachable and why). Pure numpy/scipy.

Cells are a ``common.grid.GridGeometry`` of ``coverage.cell_m``: flat index = row * nx + column,
cell (column, row) centred at ((column + 0.5) * cell_m, (row + 0.5) * cell_m) [m; world].
Reachability is judged on the shared map inflated by the drone's size (unknown counts as free):
a cell is reachable when free ground inside it connects to the base through free ground.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from common.config import MissionConfig
from common.grid import CellStatus, GridGeometry

CellId = tuple[int, int]  # (column, row), as the allocators use
NEAR_JOINED_M = 0.6  # a waypoint this near ground joined to the base stays where it is


@dataclass
class Coverage:
    """The state of every coverage cell over ``geometry``."""

    geometry: GridGeometry
    status: np.ndarray = field(init=False)
    reasons: dict[int, str] = field(default_factory=dict)  # unreachable cells: why
    scanned_by: dict[int, str] = field(default_factory=dict)
    scanned_at: dict[int, float] = field(default_factory=dict)  # sim time [s]
    moved: dict[int, tuple[float, float]] = field(default_factory=dict)  # cell -> waypoint
    version: int = field(default=0, init=False, compare=False)  # grows with every change

    def __post_init__(self) -> None:
        self.status = np.full(self.geometry.size, CellStatus.PENDING, np.uint8)

    @classmethod
    def for_mission(cls, cfg: MissionConfig) -> Coverage:
        return cls(GridGeometry(cfg.forest.width_m, cfg.forest.height_m, cfg.coverage.cell_m))

    @property
    def total(self) -> int:
        return self.geometry.size

    def count(self, status: CellStatus) -> int:
        return int(np.count_nonzero(self.status == status))

    def pending(self) -> list[int]:
        return [int(i) for i in np.flatnonzero(self.status == CellStatus.PENDING)]

    @property
    def done(self) -> bool:
        """Every cell scanned or unreachable."""
        return not (self.status == CellStatus.PENDING).any()

    def cell_id(self, flat: int) -> CellId:
        row, col = divmod(int(flat), self.geometry.nx)
        return col, row

    def flat(self, cell: CellId) -> int:
        return cell[1] * self.geometry.nx + cell[0]

    def centres(self, flats: list[int]) -> np.ndarray:
        """Cell centres (rows x, y) [m; world]."""
        return self.geometry.centers(np.asarray(flats, np.int64)).reshape(-1, 2)

    def waypoints(self, flats: list[int]) -> np.ndarray:
        """Where to fly for each cell (rows x, y) [m; world]: its centre, or the nearest free
        ground joined to the base when the centre is not (see ``judge_reachability``)."""
        out = self.centres(flats)
        for k, f in enumerate(flats):
            if f in self.moved:
                out[k] = self.moved[f]
        return out

    def mark_scanned(self, flat: int, drone: str, t: float) -> bool:
        """Record a scan of ``flat``; False if it was already scanned. A scan overrules an
        earlier verdict of unreachable: the drone got there after all."""
        if self.status[flat] == CellStatus.SCANNED:
            return False
        self.status[flat] = CellStatus.SCANNED
        self.reasons.pop(flat, None)
        self.scanned_by[flat], self.scanned_at[flat] = drone, t
        self.version += 1
        return True

    def mark_unreachable(self, flat: int, reason: str) -> bool:
        """Give up a cell still pending; False if it is not pending."""
        if self.status[flat] != CellStatus.PENDING:
            return False
        self.status[flat] = CellStatus.UNREACHABLE
        self.reasons[flat] = reason
        self.version += 1
        return True

    def judge_reachability(self, fine: GridGeometry, blocked: np.ndarray,
                           base_xy: tuple[float, float]) -> tuple[list[tuple[int, str]], list[int]]:
        """Mark pending cells that the inflated map (``blocked``, shape ``fine.shape``) shows
        inside obstacles or cut off from the base (returned with the reason), and move the
        waypoint of a pending cell whose centre is not on free ground joined to the base to the
        nearest such ground in the cell (the cells whose waypoint moved are returned)."""
        verdicts, joined = reachable_ground(self.geometry, fine, blocked, base_xy)
        marked = [(f, why) for f, why in verdicts.items() if self.mark_unreachable(f, why)]
        moved = []
        for f in self.pending():
            here = self.waypoints([f])[0]
            if joined(here) or f not in joined.points:
                continue
            pts = joined.points[f]
            gap = np.hypot(*(pts - here).T)
            if gap.min() <= NEAR_JOINED_M:
                continue  # a trunk near the waypoint: the drone steps aside by itself
            best = pts[int(np.argmin(np.hypot(*(pts - self.centres([f])[0]).T)))]
            self.moved[f] = (float(best[0]), float(best[1]))
            self.version += 1
            moved.append(f)
        return marked, moved


@dataclass
class JoinedGround:
    """The free ground joined to the base: a test for a point, and its points per cell."""

    fine: GridGeometry
    mask: np.ndarray  # (ny, nx) over the fine map
    points: dict[int, np.ndarray]  # coverage cell -> its joined free points (rows x, y)

    def __call__(self, xy: np.ndarray) -> bool:
        k = int(self.fine.index_of(np.asarray(xy, float))[0])
        return k >= 0 and bool(self.mask.ravel()[k])


def reachable_ground(cells: GridGeometry, fine: GridGeometry, blocked: np.ndarray,
                     base_xy: tuple[float, float]) -> tuple[dict[int, str], JoinedGround]:
    """Coverage cells (flat index) with no free ground of ``blocked`` (a bool array over the
    fine map ``fine``) in them, or none connected to the base's free ground, with the reason;
    and the free ground joined to the base."""
    free = ~np.asarray(blocked, bool).reshape(fine.shape)
    labels, _ = ndimage.label(free)  # 4-connected components of free ground
    ys, xs = np.nonzero(free)
    if not len(xs):
        empty = JoinedGround(fine, np.zeros(fine.shape, bool), {})
        return {f: "inside obstacles" for f in range(cells.size)}, empty
    points = np.column_stack([(xs + 0.5) * fine.resolution_m, (ys + 0.5) * fine.resolution_m])
    nearest = int(np.argmin(np.hypot(points[:, 0] - base_xy[0], points[:, 1] - base_xy[1])))
    base_label = labels[ys[nearest], xs[nearest]]
    owner = cells.index_of(points)
    inside = owner >= 0
    on_base = labels[ys, xs] == base_label
    free_count = np.bincount(owner[inside], minlength=cells.size)
    joined = np.bincount(owner[inside], weights=on_base[inside], minlength=cells.size)
    out = {}
    for f in range(cells.size):
        if free_count[f] == 0:
            out[f] = "inside obstacles"
        elif joined[f] == 0:
            out[f] = "enclosed by obstacles: no free route from the base"
    keep = inside & on_base
    order = np.argsort(owner[keep], kind="stable")
    grouped = np.split(points[keep][order], np.cumsum(np.bincount(owner[keep],
                                                                  minlength=cells.size))[:-1])
    return out, JoinedGround(fine, labels == base_label,
                             {f: g for f, g in enumerate(grouped) if len(g)})

