from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from common.frames import (
    body_to_world,
    heading_to_world,
    quat_matrix,
    world_to_body,
    world_to_heading,
    yaw_of,
)

coords = st.floats(-100, 100)
points = st.lists(st.tuples(coords, coords, coords), min_size=1, max_size=10)


@st.composite
def quaternions(draw: st.DrawFn) -> tuple[float, float, float, float]:
    q = np.array(draw(st.tuples(*[st.floats(-1, 1)] * 4).filter(
        lambda v: sum(x * x for x in v) > 0.01)))
    return tuple(q / np.linalg.norm(q))


@given(points, st.tuples(coords, coords, coords), quaternions())
def test_body_to_world_to_body_is_the_identity(pts, position, q) -> None:
    back = world_to_body(body_to_world(np.array(pts), position, q), position, q)
    assert np.allclose(back, pts, atol=1e-9)


@given(points, st.tuples(coords, coords, coords), st.floats(-math.pi, math.pi))
def test_heading_to_world_to_heading_is_the_identity(pts, position, yaw) -> None:
    back = world_to_heading(heading_to_world(np.array(pts), position, yaw), position, yaw)
    assert np.allclose(back, pts, atol=1e-9)


@given(quaternions())
def test_rotation_matrices_are_rotations_and_yaw_is_the_heading(q) -> None:
    r = quat_matrix(q)
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(r), 1.0)
    forward = r[:, 0]
    if math.hypot(forward[0], forward[1]) > 1e-3:
        assert math.isclose(yaw_of(q), math.atan2(forward[1], forward[0]), abs_tol=1e-9)


def test_a_point_ahead_of_a_drone_yawed_90_degrees_lies_north_of_it() -> None:
    q = (0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4))
    world = body_to_world(np.array([[2.0, 0.0, 0.0]]), (5.0, 5.0, 1.0), q)
    assert np.allclose(world, [[5.0, 7.0, 1.0]])
