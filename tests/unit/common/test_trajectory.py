from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from common.trajectory import Leg, trapezoid, trapezoid_duration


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
