"""After a mission: the shared map and the flight judged against the world's ground truth.

Reads only files of the run directory: ``ground_truth.json`` and ``world_results.json`` (written
by the world), ``map.npz`` and ``coordinator_results.json`` (written by the coordinator).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from common.grid import Cell, GridGeometry

PRECISION_CELLS = 2  # an occupied cell this many cells from a trunk's skin still counts


def map_quality(geometry: GridGeometry, states: np.ndarray, trees: np.ndarray,
                trunks_hit: np.ndarray) -> dict[str, float | int]:
    """Recall: of the trunks some beam hit, the fraction with an occupied cell on them.
    Precision: of the occupied cells, the fraction within ``PRECISION_CELLS`` cells of a trunk.
    Trees are rows (x, y, radius) [m; world]."""
    occupied = np.flatnonzero(np.asarray(states).ravel() == Cell.OCCUPIED)
    centres = geometry.centers(occupied)
    res = geometry.resolution_m
    trunks_hit = np.asarray(trunks_hit, int)
    out: dict[str, float | int] = {"occupied_cells": len(occupied),
                                   "trunks_hit": len(trunks_hit)}
    if len(trees) == 0:
        out.update(recall=float("nan"), precision=1.0 if len(occupied) == 0 else 0.0)
        return out
    index = cKDTree(trees[:, :2])
    if len(occupied):
        d, k = index.query(centres, k=min(4, len(trees)))
        d, k = np.atleast_2d(d.T).T, np.atleast_2d(k.T).T
        gap = (d - trees[k, 2]).min(axis=1)
        out["precision"] = float(np.mean(gap <= PRECISION_CELLS * res))
    else:
        out["precision"] = 1.0
    if len(trunks_hit):
        cells = cKDTree(centres) if len(occupied) else None
        found = 0
        for x, y, r in trees[trunks_hit]:
            near = cells.query_ball_point((x, y), r + res) if cells is not None else []
            found += bool(near)
        out["recall"] = found / len(trunks_hit)
    else:
        out["recall"] = float("nan")
    return out


def evaluate_run(run_dir: Path) -> dict:
    """The map part of the mission report, from the files in ``run_dir``."""
    truth = json.loads((run_dir / "ground_truth.json").read_text())
    world = json.loads((run_dir / "world_results.json").read_text())
    saved = np.load(run_dir / "map.npz")
    ny, nx = (int(v) for v in saved["shape"])
    res = float(saved["resolution"])
    geometry = GridGeometry(nx * res, ny * res, res)
    trees = np.asarray(truth["trees"], float).reshape(-1, 3)
    return {"map": map_quality(geometry, saved["states"], trees,
                               np.asarray(world["trunks_hit"], int)),
            "collisions": sum(len(d["collisions"]) for d in world["drones"].values()),
            "drones": {d: {"collisions": len(v["collisions"]),
                           "min_clearance_m": v["min_clearance_m"]}
                       for d, v in world["drones"].items()}}
