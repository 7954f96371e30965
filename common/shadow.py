"""Where a mapped obstacle may go on unseen: unknown ground near its mapped cells.

A trunk seen from one side is mapped as an arc of its near face; its far side reaches up to a
diameter beyond it, over cells no beam has crossed yet. Paths may cross unknown ground (it is
rechecked as the map grows), but a goal placed there, beside a mapped face, can turn out to be
inside the trunk or within the drone's inflation of it once its far side is seen, too late to
keep the drone clear (default mission, seed 3, on the comb's tours: 0.10 m from a 0.35 m trunk).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt

from common.grid import CELL_HALF_DIAGONAL, Cell


@dataclass(frozen=True)
class Shadow:
    """Unknown cells within ``extent_m`` [m] of an occupied cell (centre to centre) may be more
    of its obstacle; a point out of the shadow keeps ``clear_m`` [m] from all of every such
    cell."""

    extent_m: float
    clear_m: float


def out_of_shadow(states: np.ndarray, res: float, rows: slice, cols: slice,
                  shadow: Shadow) -> np.ndarray:
    """Per cell of the window ``rows`` x ``cols`` of the (ny, nx) map of ``Cell`` states
    ``states`` (cells of ``res`` [m]): True where the cell's centre is out of ``shadow``."""
    ny, nx = states.shape
    pad = math.ceil((shadow.extent_m + shadow.clear_m) / res) + 2
    r0, r1 = max(0, rows.start - pad), min(ny, rows.stop + pad)
    c0, c1 = max(0, cols.start - pad), min(nx, cols.stop + pad)
    near = states[r0:r1, c0:c1]
    inner = (slice(rows.start - r0, rows.stop - r0), slice(cols.start - c0, cols.stop - c0))
    occupied = near == Cell.OCCUPIED
    if not occupied.any():
        return np.ones((rows.stop - rows.start, cols.stop - cols.start), bool)
    shaded = (near == Cell.UNKNOWN) & (distance_transform_edt(~occupied) * res
                                       <= shadow.extent_m + 1e-9)
    if not shaded.any():
        return np.ones((rows.stop - rows.start, cols.stop - cols.start), bool)
    distance = distance_transform_edt(~shaded) * res
    clear: np.ndarray = distance > shadow.clear_m + CELL_HALF_DIAGONAL * res
    return clear[inner]
