"""The navigator: plans in slices, replans when the map blocks its path, gives up with a reason."""

from __future__ import annotations

import dataclasses

import numpy as np

from agents.navigator import Navigator, NavState
from common.config import load_config
from common.grid import GridGeometry
from common.occupancy import blocked_from_circles

CFG = load_config()
GEOMETRY = GridGeometry(20.0, 20.0, 0.1)
MOTION = (CFG.flight.cruise_speed_mps, CFG.flight.cruise_accel_mps2,
          CFG.flight.arrive_radius_m)  # speed, acceleration, arrival radius


def fly(nav: Navigator, xy: np.ndarray, frames: int, grid_after: dict | None = None):
    """Move an ideal point by the navigator's velocity commands; swap maps at given frames."""
    t = [0.0]
    for k in range(frames):
        if grid_after and k in grid_after:
            nav.update_map(grid_after[k])
        sp = nav.step(xy, 1 / 48, lambda: t[0])
        xy = xy + sp.velocity[:2] / 48
        t[0] += 1 / 48
        if nav.state in (NavState.ARRIVED, NavState.UNREACHABLE):
            break
    return xy, k


def test_an_enclosed_goal_is_reported_unreachable_after_bounded_attempts() -> None:
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.column_stack([10 + 2.0 * np.cos(angles), 10 + 2.0 * np.sin(angles),
                            np.full(24, 0.3)])
    params = dataclasses.replace(CFG.planning, max_iterations=2000, max_attempts=3)
    nav = Navigator([(10.0, 10.0)], 2.0, params, *MOTION, np.random.default_rng(0))
    nav.update_map(blocked_from_circles(GEOMETRY, ring, 0.25))
    _, frames = fly(nav, np.array([2.0, 2.0]), 48 * 60)
    assert nav.state is NavState.UNREACHABLE and nav.attempts == 3
    assert "no path" in nav.reason
    assert frames < 48 * 60  # it gave up instead of retrying forever


def test_a_trunk_appearing_on_the_path_makes_it_replan_around_it() -> None:
    empty = blocked_from_circles(GEOMETRY, np.zeros((0, 3)), 0.25)
    nav = Navigator([(18.0, 10.0)], 2.0, CFG.planning, *MOTION, np.random.default_rng(0))
    nav.update_map(empty)
    trunk = np.array([[10.0, 10.0, 0.4]])
    late = blocked_from_circles(GEOMETRY, trunk, 0.25)
    xy, _ = fly(nav, np.array([2.0, 10.0]), 48 * 60, grid_after={96: late})
    assert nav.replans == 1 and len(nav.plans) == 2
    assert nav.state is NavState.ARRIVED and np.linalg.norm(xy - [18.0, 10.0]) < 0.2
    path = nav.plans[-1].path
    assert all(late.segment_free(*a, *b) for a, b in zip(path, path[1:]))


def test_a_tour_flies_through_its_goals_without_stopping_at_each() -> None:
    goals = [(4.0, 10.0), (8.0, 10.0), (12.0, 10.0), (12.0, 14.0), (8.0, 14.0)]
    nav = Navigator(goals, 3.0, CFG.planning, 2.0, 2.0, 0.1, np.random.default_rng(0),
                    pass_radius=0.3)
    nav.update_map(blocked_from_circles(GEOMETRY, np.zeros((0, 3)), 0.25))
    xy, t, speeds = np.array([2.0, 10.0]), [0.0], {}
    for _ in range(48 * 40):
        sp = nav.step(xy, 1 / 48, lambda: t[0])
        xy = xy + sp.velocity[:2] / 48
        t[0] += 1 / 48
        speeds.setdefault(nav.passed, float(np.hypot(*sp.velocity[:2])))
        if nav.state is NavState.ARRIVED:
            break
    assert nav.state is NavState.ARRIVED and nav.reached == 5 and nav.skipped == []
    assert speeds[1] > 1.5 and speeds[2] > 1.5  # straight on through goals 0 and 1
    assert np.linalg.norm(xy - goals[-1]) < 0.3


def test_an_unreachable_goal_inside_a_tour_is_skipped_with_its_reason() -> None:
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.column_stack([10 + 2.0 * np.cos(angles), 10 + 2.0 * np.sin(angles),
                            np.full(24, 0.3)])
    params = dataclasses.replace(CFG.planning, max_iterations=2000, max_attempts=2)
    goals = [(4.0, 4.0), (10.0, 10.0), (16.0, 4.0)]
    nav = Navigator(goals, 2.0, params, *MOTION, np.random.default_rng(1))
    nav.update_map(blocked_from_circles(GEOMETRY, ring, 0.25))
    fly(nav, np.array([2.0, 2.0]), 48 * 90)
    assert nav.state is NavState.ARRIVED and nav.passed == 3 and nav.reached == 2
    assert [k for k, _ in nav.skipped] == [1] and "no path" in nav.skipped[0][1]


def test_a_long_tour_is_planned_ahead_in_pieces_and_extended_on_the_move() -> None:
    goals = [(2.0 + 3 * k, 3.0 if k % 2 else 17.0) for k in range(6)]  # ~90 m of zig-zag
    nav = Navigator(goals, 3.0, CFG.planning, 2.0, 2.0, 0.1, np.random.default_rng(0))
    nav.update_map(blocked_from_circles(GEOMETRY, np.zeros((0, 3)), 0.25))
    nav.step(np.array([2.0, 2.0]), 1 / 48, lambda: 0.0)
    assert nav._planned < len(goals)  # not everything at once
    fly(nav, np.array([2.0, 2.0]), 48 * 120)
    assert nav.state is NavState.ARRIVED and nav.reached == len(goals)


def test_a_paused_tour_passes_the_goal_ahead_comes_to_rest_on_its_path_and_goes_on() -> None:
    """The coordinator is gone: finish the cell ahead, hold on the path; resume when back."""
    trees = np.array([[6.0, 8.5, 0.3], [10.0, 11.5, 0.3], [14.0, 8.5, 0.3]])
    grid = blocked_from_circles(GEOMETRY, trees, 0.35)
    goals = [(4.0, 10.0), (8.0, 10.0), (12.0, 10.0), (16.0, 10.0)]
    nav = Navigator(goals, 2.0, CFG.planning, *MOTION, np.random.default_rng(0), pass_radius=0.5)
    nav.update_map(grid)
    xy, t = np.array([2.0, 10.0]), [0.0]
    track = []

    def run(frames: int) -> None:
        nonlocal xy
        for _ in range(frames):
            sp = nav.step(xy, 1 / 48, lambda: t[0])
            xy = xy + sp.velocity[:2] / 48
            t[0] += 1 / 48
            track.append(xy.copy())

    while nav.passed < 1:
        run(1)
    nav.pause()
    for _ in range(48 * 10):
        run(1)
        if nav.at_rest:
            break
    assert nav.passed == 2 and nav.pausing and nav.at_rest  # the goal ahead, then rest
    assert 8.0 < xy[0] < 10.0  # braked along the path just after the goal
    rest = xy.copy()
    run(48 * 2)
    assert np.linalg.norm(xy - rest) < 1e-6  # it holds
    assert all(grid.segment_free(*a, *b) for a, b in zip(track, track[1:]))
    nav.resume()
    for _ in range(48 * 30):
        run(1)
        if nav.state is NavState.ARRIVED:
            break
    assert nav.state is NavState.ARRIVED and nav.reached == 4 and not nav.skipped
    assert all(grid.segment_free(*a, *b) for a, b in zip(track, track[1:]))


def test_a_planning_job_keeps_time_by_the_clock_of_each_new_frame() -> None:
    """Agents hand every frame a clock frozen at that frame's sim time; a job spanning many
    frames must read the newest one, or its time budget never runs out."""
    trunks = np.array([[10.0, 10.0, 0.5], [10.0, 8.5, 0.5], [10.0, 11.5, 0.5]])
    grid = blocked_from_circles(GEOMETRY, trunks, 0.25)
    params = dataclasses.replace(CFG.planning, improve_s=0.05, max_iterations=50_000)
    nav = Navigator([(18.0, 10.0)], 2.0, params, *MOTION, np.random.default_rng(0))
    nav.update_map(grid)
    xy = np.array([2.0, 10.0])
    for frame in range(48 * 5):
        now = frame / 48
        nav.step(xy, 1 / 48, lambda now=now: now)
        if nav.plans:
            break
    assert nav.plans and nav.plans[0].iterations < 2_000  # improved ~0.05 s, then stopped
