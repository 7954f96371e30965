from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from common.control import Setpoint
from common.trajectory import (
    STOP_DECEL_MPS2,
    Braking,
    Leg,
    stop_distance,
    trapezoid,
    trapezoid_duration,
)


@given(distance=st.floats(0.01, 100), vmax=st.floats(0.1, 5), amax=st.floats(0.1, 5))
def test_trapezoid_goes_rest_to_rest_within_limits(distance, vmax, amax) -> None:
    total = trapezoid_duration(distance, vmax, amax)
    ts = np.linspace(0, total, 200)
    s, v, _ = np.array([trapezoid(distance, vmax, amax, t) for t in ts]).T
    assert s[0] == 0 and s[-1] == pytest.approx(distance)
    assert v[0] == 0 and v[-1] == pytest.approx(0, abs=1e-9)
    assert np.all(v <= vmax + 1e-9) and np.all(np.diff(s) >= -1e-12)


def test_a_leg_holds_its_end_after_it_is_done() -> None:
    leg = Leg((0.0, 0.0, 1.0), (3.0, 4.0, 1.0), 1.0, 1.0)
    assert leg.length == 5.0
    sp = leg.at(leg.duration + 10)
    assert np.allclose(sp.position, [3, 4, 1]) and np.allclose(sp.velocity, 0)
    mid = leg.at(leg.duration / 2)
    assert np.allclose(mid.velocity, [0.6, 0.8, 0.0])


def _braking(speed: float, ahead: list, t0: float = 1.0) -> Braking:
    start = Setpoint(np.array([0.0, 0.0, 2.0]), np.array([speed, 0.0, 0.0]), yaw=0.3)
    return Braking(start, np.array(ahead, float), t0)


def test_braking_comes_to_rest_at_its_stopping_distance_along_the_way_round_a_corner() -> None:
    b = _braking(1.5, [[0.5, 0.0, 2.0], [0.5, 3.0, 2.0]])
    assert b.length == pytest.approx(stop_distance(1.5)) == pytest.approx(1.125)
    assert np.allclose(b.rest, [0.5, 0.625, 2.0])  # 0.5 m on, round the corner, 0.625 m more
    assert b.duration == pytest.approx(1.5 / STOP_DECEL_MPS2)
    ts = np.linspace(b.t0, b.t0 + b.duration, 60)
    speeds = [float(np.linalg.norm(b.at(t).velocity)) for t in ts]
    assert speeds[0] == pytest.approx(1.5) and np.all(np.diff(speeds) < 0)  # only slows down
    turned = b.at(b.t0 + 0.6)  # past the corner: moving along +y
    assert turned.position[0] == pytest.approx(0.5) and turned.velocity[1] > 0
    assert np.allclose(b.at(b.t0 + 99).position, b.rest) and not np.any(b.at(99).velocity)
    assert b.at(b.t0 - 5).position == pytest.approx([0, 0, 2])  # (before t0: its start)
    assert b.at(b.t0 + 0.2).yaw == 0.3


def test_braking_stops_at_the_end_of_a_short_way_and_at_once_when_there_is_none() -> None:
    short = _braking(2.0, [[0.4, 0.0, 2.0]])
    assert short.length == pytest.approx(0.4) and np.allclose(short.rest, [0.4, 0, 2])
    assert short.duration < 2.0 / STOP_DECEL_MPS2
    for b in (_braking(1.0, []), _braking(0.0, [[3.0, 0.0, 2.0]])):
        assert b.duration == 0.0 and np.allclose(b.at(b.t0 + 1).position, [0, 0, 2])


@given(speed=st.floats(0.0, 5.0), turns=st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)),
                                                 min_size=0, max_size=6))
def test_braking_never_leaves_its_way_nor_goes_further_than_it_may(speed, turns) -> None:
    ahead = [[x, y, 2.0] for x, y in turns]
    b = _braking(speed, ahead)
    way = b.way
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(way, axis=0), axis=1))])
    assert b.length <= min(stop_distance(speed), along[-1]) + 1e-9
    for t in np.linspace(b.t0, b.t0 + b.duration + 0.1, 25):
        p = b.at(t).position
        gaps = [np.linalg.norm(p - q) for q in way]
        seg = [np.linalg.norm(np.cross(q1 - q0, p - q0)) / max(np.linalg.norm(q1 - q0), 1e-12)
               for q0, q1 in zip(way, way[1:]) if np.linalg.norm(q1 - q0) > 1e-9]
        assert min(gaps + seg) < 1e-6  # on the way
