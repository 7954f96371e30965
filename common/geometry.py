"""Plane geometry every package needs: polyline length and whether points lie in the area."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def path_length(path: Sequence[Sequence[float]] | np.ndarray) -> float:
    """Length [m] of a polyline of (x, y[, z]) points; 0 for fewer than two."""
    points = np.asarray(path, float)
    if len(points) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def inside_area(points: Sequence[Sequence[float]] | np.ndarray, width_m: float, height_m: float,
                margin_m: float = 0.0) -> bool:
    """True when every (x, y, ...) point lies within the ``width_m`` x ``height_m`` area [m;
    world frame, origin at the base corner] grown by ``margin_m`` on every side (no points:
    True). Only x and y are judged."""
    xy = np.asarray(points, float)
    if not xy.size:
        return True
    xy = xy.reshape(len(xy), -1)[:, :2]
    lo, hi = -margin_m, np.array([width_m + margin_m, height_m + margin_m])
    return bool(np.isfinite(xy).all() and (xy >= lo).all() and (xy <= hi).all())
