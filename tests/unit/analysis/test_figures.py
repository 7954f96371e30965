"""Run figures and the summary from small synthetic inputs: valid PNGs, an RRT* tree with edges,
rescue lengths as the report measures them, a summary that links every figure."""

from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from common.config import PlanningConfig
from common.grid import Cell
from scripts.analysis.figures import (
    FIGURES,
    detected_trunks,
    draw_coverage_time,
    draw_map_paths,
    draw_rescue_path,
    draw_rrt_tree,
    polyline_length,
    rescue_leg,
    write_figures,
)
from scripts.analysis.summary import render_summary, write_summary

RES = 0.1
SIDE_M = 8.0
TREES = np.array([[4.0, 4.0, 0.5], [2.0, 6.0, 0.3], [6.0, 2.0, 0.3]])
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def map_states(trees: np.ndarray = TREES, side: float = SIDE_M) -> np.ndarray:
    """A fully known map: cells inside the trunks occupied, every other cell free."""
    n = round(side / RES)
    c = (np.arange(n) + 0.5) * RES
    gx, gy = np.meshgrid(c, c)
    states = np.full((n, n), Cell.FREE, np.uint8)
    for x, y, r in trees:
        states[np.hypot(gx - x, gy - y) <= r] = Cell.OCCUPIED
    return states


def track(points: list[tuple[float, float]], t0: float = 0.0, speed: float = 1.0,
          z: float = 2.0) -> np.ndarray:
    """Rows t, x, y, z along straight legs through ``points`` at 4 Hz-ish samples."""
    rows = []
    t = t0
    for (ax, ay), (bx, by) in zip(points, points[1:]):
        n = max(1, math.ceil(math.dist((ax, ay), (bx, by)) / (speed / 4)))
        for s in np.linspace(0, 1, n, endpoint=False):
            rows.append((t, ax + s * (bx - ax), ay + s * (by - ay), z))
            t += 0.25
    rows.append((t, *points[-1], z))
    return np.array(rows)


def assert_png(path: Path, min_px: int = 200) -> None:
    assert path.exists()
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    image = mpimg.imread(path)
    h, w = image.shape[:2]
    assert min_px <= h <= 4000 and min_px <= w <= 4000
    assert image.std() > 0  # something drawn


def test_detected_trunks_follow_the_occupied_cells() -> None:
    states = map_states(TREES[:2])  # the third trunk is not on the map
    assert detected_trunks(states, RES, TREES).tolist() == [True, True, False]
    assert not detected_trunks(np.zeros_like(states), RES, TREES).any()


def test_map_paths_figure_is_a_png(tmp_path) -> None:
    tracks = {"d1": track([(1.0, 1.0), (7.0, 1.0), (7.0, 7.0)]),
              "r1": track([(1.5, 1.0), (1.5, 7.0)])}
    out = draw_map_paths(tmp_path / "fig1.png", map_states(TREES[:2]), RES, TREES,
                         np.array([[1.5, 7.0]]), tracks, cell_m=2.0,
                         scanned_by={(0, 0): "d1", (1, 0): "d1", (3, 3): "d1"},
                         unreachable=[[2, 2]],
                         reported=np.array([[1.52, 7.01]]), rescuers=("r1",))
    assert out == tmp_path / "fig1.png"
    assert_png(out)


def test_rrt_tree_figure_draws_the_tree_and_is_reproducible(tmp_path) -> None:
    params = PlanningConfig()
    states = map_states()
    out, edges = draw_rrt_tree(tmp_path / "fig2.png", states, RES, (1.0, 1.0), (7.0, 7.0),
                               params, seed=3, iterations=400)
    assert_png(out)
    assert edges > 20  # a tree, not just the path
    _, again = draw_rrt_tree(tmp_path / "again.png", states, RES, (1.0, 1.0), (7.0, 7.0),
                             params, seed=3, iterations=400)
    assert again == edges


def test_rrt_tree_figure_without_a_path_says_so(tmp_path) -> None:
    states = map_states(np.array([[4.0, 4.0, 1.5]]))
    out, edges = draw_rrt_tree(tmp_path / "fig2.png", states, RES, (4.0, 4.0), (7.0, 7.0),
                               PlanningConfig(), seed=0, iterations=50)
    assert_png(out)
    assert edges == 0  # the start is deep inside the trunk: no free ground near it


def test_coverage_time_figure_is_a_png_with_and_without_history(tmp_path) -> None:
    t = np.arange(0.0, 30.0)
    d1, d2 = 2.0 * t, 1.5 * t
    out = draw_coverage_time(tmp_path / "cov.png", t, np.minimum(d1 + d2, 60.0),
                             {"d1": d1, "d2": d2}, free_area_m2=62.0, coverage_time_s=25.0,
                             lower_bound_s=18.0)
    assert_png(out)
    empty = draw_coverage_time(tmp_path / "none.png", np.zeros(0), np.zeros(0), {})
    assert_png(empty)


def test_rescue_leg_is_measured_like_the_report() -> None:
    rows = track([(1.0, 1.0), (1.0, 4.0), (7.0, 7.0), (7.0, 7.2)], t0=10.0)
    rows = np.vstack([track([(1.0, 1.0), (1.0, 1.0)], t0=5.0)[:-1], rows])  # waiting
    leg = rescue_leg(rows, 1, "r1", (7.0, 7.0), (7.0, 7.0), 10.0, rows[-1, 0], TREES, 0.25,
                     (0.0, 0.0, SIDE_M, SIDE_M))
    assert leg.flown[0].tolist() == [1.0, 1.0]  # from the dispatch
    assert math.dist(leg.flown[-1], (7.0, 7.0)) <= 0.55  # to the arrival, not the hover
    assert leg.flown_m == pytest.approx(polyline_length(leg.flown)
                                        + math.dist(leg.flown[-1], (7.0, 7.0)))
    assert leg.optimal is not None
    assert math.dist((1.0, 1.0), (7.0, 7.0)) <= leg.optimal.length_m <= leg.flown_m + 1e-9


def test_rescue_path_figure_is_a_png_with_and_without_a_rescue(tmp_path) -> None:
    rows = track([(1.0, 1.0), (1.0, 4.0), (7.0, 7.0)], t0=0.0)
    bounds = (0.0, 0.0, SIDE_M, SIDE_M)
    leg = rescue_leg(rows, 1, "r1", (7.0, 7.0), (7.0, 7.0), 0.0, rows[-1, 0], TREES, 0.25,
                     bounds)
    assert_png(draw_rescue_path(tmp_path / "rescue.png", TREES, 0.25, bounds, [leg]))
    assert_png(draw_rescue_path(tmp_path / "none.png", TREES, 0.25, bounds, []))


REPORT = {"outcome": "complete", "reason": "every reachable cell scanned, drones home",
          "sim_time_s": 40.0,
          "allocator": "balanced",
          "coverage": {"area_fraction": 0.9876, "free_area_m2": 60.0, "seen_area_m2": 59.3,
                       "overlap_area_m2": 10.0, "cells_total": 16, "cells_scanned": 15,
                       "cells_unreachable": 1, "unreachable": {"[3, 3]": "inside obstacles"}},
          "coverage_time_s": 30.0, "lower_bound_s": 20.0, "coverage_over_lower_bound": 1.5,
          "persons": [{"id": 1, "true_position": [7.0, 7.0], "status": "delivered",
                       "found_at_s": 8.0, "found_by": "d1", "position_error_m": 0.01,
                       "dispatched_at_s": 10.0, "delivered_at_s": 22.0, "rescuer": "r1",
                       "reason": "", "package_landed": True, "package_distance_m": 0.3,
                       "rescue_path_m": 9.1, "rescue_planned_m": 9.0, "optimal_path_m": 8.6,
                       "flown_over_optimal": 1.0581}],
          "rescue_order": [1], "collisions": 0,
          "drones": [{"id": "d1", "role": "scout", "distance_m": 30.0, "cells_scanned": 15,
                      "collisions": 0, "min_clearance_m": 0.4},
                     {"id": "r1", "role": "rescue", "distance_m": 12.0, "cells_scanned": None,
                      "collisions": 0, "min_clearance_m": 0.5}],
          "map": {"occupied_cells": 100, "trunks_hit": 3, "precision": 1.0, "recall": 1.0},
          "planning": {"calls": 4, "legs": 9, "replans": 1, "unreachable": 0},
          "bus": {"dropped": {"coordinator": {"sar/x/drone/d1/person": 2}, "world": {}}},
          "timing": {"wall_time_s": 10.0, "real_time_factor": 4.0,
                     "planning": {"median_ms": 2.0, "p95_ms": 5.0}}}


def write_run_dir(run_dir: Path, scan: bool = True) -> None:
    """The run-directory files the figures read, for a small synthetic mission."""
    states = map_states()
    np.savez(run_dir / "map.npz", states=states.ravel(), shape=np.array(states.shape),
             resolution=np.float64(RES), hits=np.zeros(states.size), misses=np.zeros(states.size))
    truth = {"width_m": SIDE_M, "height_m": SIDE_M, "tree_height_m": 8.0,
             "trees": TREES.tolist(), "persons": [[7.0, 7.0]]}
    (run_dir / "ground_truth.json").write_text(json.dumps(truth))
    d1 = track([(1.0, 1.0), (7.0, 1.0), (7.0, 7.0), (1.0, 7.0), (1.0, 1.0)])
    r1 = np.vstack([track([(1.5, 1.0), (1.5, 1.0)])[:-1],
                    track([(1.5, 1.0), (1.5, 4.0), (7.0, 7.0)], t0=10.0)])
    np.savez(run_dir / "trajectories.npz", d1=d1, r1=r1)
    mission = {}
    if scan:
        mission = {"allocator": "balanced", "cell_m": 2.0, "inflation_m": 0.25,
                   "rescue_arrive_m": 0.5, "coverage_time_s": 30.0,
                   "drones": {"d1": {"tours": [[[0, 0], [3, 0], [3, 3]]]}},
                   "rescuers": {"r1": {}},
                   "persons": [{"position": [7.01, 7.0, 0.25], "rescuer": "r1",
                                "dispatched_at_s": 10.0}]}
        t = np.arange(0.0, 31.0)
        np.savez(run_dir / "coverage_history.npz", t=t, all=2.0 * t, d1=1.5 * t, r1=0.5 * t)
    (run_dir / "coordinator_results.json").write_text(json.dumps({"mission": mission}))
    free = np.ones((32, 32), bool)
    np.savez(run_dir / "coverage.npz", seen_by=np.zeros((32, 32), np.uint64), free=free,
             resolution=np.float64(0.25))


def test_write_figures_writes_all_four_into_the_run_dir(tmp_path) -> None:
    write_run_dir(tmp_path)
    figures = write_figures(tmp_path, REPORT, seed=1)
    assert [f.name for f in figures] == list(FIGURES)
    for f in figures:
        assert f.parent == tmp_path
        assert_png(f)


def test_write_figures_on_a_goto_run_without_persons_or_history(tmp_path) -> None:
    write_run_dir(tmp_path, scan=False)
    report = {"sim_time_s": 12.0, "collisions": 0,
              "drones": [{"id": "d1", "role": "scout"}, {"id": "r1", "role": "scout"}]}
    figures = write_figures(tmp_path, report)
    assert [f.name for f in figures] == list(FIGURES)
    for f in figures:
        assert_png(f)
    text = write_summary(tmp_path, report, figures).read_text()
    assert "Coverage" not in text and "## Persons" not in text


def test_summary_names_the_outcome_the_coverage_and_links_every_figure(tmp_path) -> None:
    figures = [tmp_path / name for name in FIGURES]
    out = write_summary(tmp_path, REPORT, figures)
    assert out == tmp_path / "summary.md"
    text = out.read_text()
    assert "complete" in text and "every reachable cell scanned" in text
    assert "98.76 %" in text
    for name in FIGURES:
        assert f"]({name})" in text  # relative links
    assert "1.50x" in text  # coverage time over the lower bound
    assert "9.10 m" in text and "8.60 m" in text  # rescue flown and optimal
    assert "2 invalid messages dropped" in text
    assert "inside obstacles" in text
    assert "- Time: 40.0 s sim in 10.0 s wall (4.00x real time)" in text  # from ``timing``
    assert "(median 2.0 ms, p95 5.0 ms CPU)" in text
    assert "Deterministic" not in text  # a report from before the field says nothing of it


def test_summary_of_a_sparse_report_does_not_fail() -> None:
    assert "goto flight" in render_summary({})
    assert "Outcome: unknown" in render_summary({"allocator": "bfs"})
    text = render_summary({"outcome": "aborted", "map": {"recall": float("nan")},
                           "persons": [{"id": 1, "status": "not found"}]})
    assert "aborted" in text and "recall n/a" in text and "0 of 1 found" in text
