from __future__ import annotations

import numpy as np

from agents.follow import Follower, densify, follow_step


def test_densified_paths_keep_their_corners_and_spacing() -> None:
    dense = densify([(0.0, 0.0), (3.0, 0.0), (3.0, 2.0)], 0.25)
    assert np.allclose(dense[0], [0, 0]) and np.allclose(dense[-1], [3, 2])
    assert np.any(np.all(np.isclose(dense, [3.0, 0.0]), axis=1))
    assert np.max(np.linalg.norm(np.diff(dense, axis=0), axis=1)) <= 0.25 + 1e-9


def test_an_ideal_point_following_the_commands_tracks_the_path_and_stops_at_its_end() -> None:
    path = densify([(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (8.0, 4.0)], 0.25)
    f, xy, dt = Follower(path), np.array([0.0, 0.0]), 1 / 48
    worst, top = 0.0, 0.0
    for _ in range(48 * 40):
        sp, f = follow_step(f, xy, 2.0, 1.0, 1.0, 1.0, dt)
        xy = xy + sp.velocity[:2] * dt
        top = max(top, float(np.linalg.norm(sp.velocity[:2])))
        worst = max(worst, float(np.min(np.linalg.norm(path - xy, axis=1))))
    assert np.linalg.norm(xy - [8.0, 4.0]) < 0.06
    assert worst < 0.4 and top <= 1.0 + 1e-9
    assert sp.position[2] == 2.0


def _fly_ideally(path: np.ndarray, speed: float, accel: float, lookahead: float,
                 seconds: float) -> tuple[np.ndarray, list[np.ndarray]]:
    """Where an ideal point that does as told ends up, and where it went."""
    f, xy, dt = Follower(path), path[0].copy(), 1 / 48
    track = []
    for _ in range(int(seconds / dt)):
        sp, f = follow_step(f, xy, 2.0, speed, accel, lookahead, dt)
        xy = xy + sp.velocity[:2] * dt
        track.append(xy)
    return xy, track


def _distance_to_path(points: list[np.ndarray], path: np.ndarray) -> np.ndarray:
    fine = densify([tuple(p) for p in path], 0.005)
    return np.array([np.min(np.linalg.norm(fine - p, axis=1)) for p in points])


def test_corners_are_cut_only_a_little_even_at_speed() -> None:
    path = densify([(0.0, 0.0), (6.0, 0.0), (6.0, 6.0), (2.0, 2.5), (12.0, 3.0)], 0.25)
    xy, track = _fly_ideally(path, 2.0, 4.0, 0.6, 30.0)
    assert np.linalg.norm(xy - path[-1]) < 0.06
    # the cut (CUT_M) and the drift while turning (CORNER_DRIFT_M) do not add up
    assert _distance_to_path(track, path).max() < 0.15


def test_a_loop_of_the_path_that_passes_near_itself_is_not_skipped() -> None:
    # out to a goal and back along a line 0.15 m away: a chord across would stay that near
    path = densify([(0.0, 0.0), (3.0, 0.0), (3.0, 0.15), (0.5, 0.15), (0.5, 2.0)], 0.25)
    _, track = _fly_ideally(path, 2.0, 2.0, 0.6, 15.0)
    assert max(p[0] for p in track) > 2.8  # it went round the far end
