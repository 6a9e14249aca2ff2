import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core import quaternion

vec3 = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3)
quat = st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(lambda q: sum(c * c for c in q) > 1e-3)


@given(quat)
def test_matrix_round_trip(q):
    q = quaternion.normalize(q)
    R = quaternion.to_matrix(q)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    back = quaternion.from_matrix(R)
    assert min(np.abs(np.subtract(back, q)).max(), np.abs(np.add(back, q)).max()) < 1e-9


@given(quat, quat)
def test_product_is_matrix_product(a, b):
    a, b = quaternion.normalize(a), quaternion.normalize(b)
    ab = quaternion.to_matrix(quaternion.multiply(a, b))
    assert np.allclose(ab, quaternion.to_matrix(a) @ quaternion.to_matrix(b), atol=1e-12)


@given(vec3)
def test_exp_is_rodrigues_and_log_inverts_it(w):
    w = np.array(w)
    angle = np.linalg.norm(w)
    q = quaternion.exp_map(w)
    assert sum(c * c for c in q) == pytest.approx(1.0)
    R = quaternion.to_matrix(q)
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    if angle > 0:
        K = K / angle
    rodrigues = np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K
    assert np.allclose(R, rodrigues, atol=1e-12)
    if angle < math.pi - 1e-6:
        assert np.allclose(quaternion.log_map(q), w, atol=1e-9)


def test_tiny_rotation_vector_is_exact():
    q = quaternion.exp_map((1e-12, 0.0, 0.0))
    assert q[1] == pytest.approx(5e-13, rel=1e-12)


@settings(max_examples=50)
@given(quat, quat)
def test_angle_between(a, b):
    a, b = quaternion.normalize(a), quaternion.normalize(b)
    rel = quaternion.multiply(b, (a[0], -a[1], -a[2], -a[3]))
    assert quaternion.angle_between(a, b) == pytest.approx(np.linalg.norm(quaternion.log_map(rel)), abs=1e-6)


@pytest.mark.parametrize("bad", [(0, 0, 0, 0), (float("nan"), 0, 0, 1), (float("inf"), 0, 0, 0)])
def test_normalize_rejects_zero_and_non_finite(bad):
    with pytest.raises(ValueError):
        quaternion.normalize(bad)


def test_angle_between_is_exact_at_tiny_angles():
    """A rotation of 1e-12 rad reads as 1e-12, not as 0 or 3e-8 (2 acos(a . b) cannot resolve an
    angle below one ulp of the dot product near 1, so such a test passed or failed by the last bit
    of the solve: numpy 2 and 1.26 round differently)."""
    q = quaternion.normalize((0.3, -0.5, 0.7, 0.2))
    for angle in (1e-12, 1e-9, 1e-6, 0.1, 3.0):
        turned = quaternion.multiply(quaternion.exp_map((0.0, angle, 0.0)), q)
        assert quaternion.angle_between(q, turned) == pytest.approx(angle, rel=1e-6)
        assert quaternion.angle_between(q, tuple(-c for c in turned)) == pytest.approx(angle, rel=1e-6)
