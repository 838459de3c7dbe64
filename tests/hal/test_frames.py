import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hal.frames import (
    euler_from_quat,
    quat_from_euler,
    quat_mul,
    quat_rotate,
    quat_rotate_inverse,
)

angles = st.floats(-3.0, 3.0)


@given(angles, st.floats(-1.5, 1.5), angles)
def test_euler_round_trip(r, p, y):
    q = quat_from_euler(r, p, y)
    r2, p2, y2 = euler_from_quat(*q)
    assert math.isclose(math.cos(r), math.cos(r2), abs_tol=1e-9)
    assert p2 == pytest.approx(p, abs=1e-7)


def test_conventions():
    # yaw +90 deg: body x (forward) points east in NED
    q = quat_from_euler(0.0, 0.0, math.pi / 2)
    assert quat_rotate(*q, 1.0, 0.0, 0.0) == pytest.approx((0.0, 1.0, 0.0), abs=1e-12)
    # pitch +10 deg nose up: body x has a negative down component
    q = quat_from_euler(0.0, math.radians(10), 0.0)
    assert quat_rotate(*q, 1.0, 0.0, 0.0)[2] < 0.0
    # scalar first, Hamilton: i*j = k
    assert quat_mul(0, 1, 0, 0, 0, 0, 1, 0) == (0, 0, 0, 1)
    v = quat_rotate_inverse(*q, *quat_rotate(*q, 0.3, -0.2, 0.9))
    assert v == pytest.approx((0.3, -0.2, 0.9))
