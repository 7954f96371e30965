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
