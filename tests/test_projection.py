"""core.projection: the fused one-camera pinhole rows (pixels and Jacobian in one product) against the
general rows (the same camera through a lens that changes nothing), and against finite differences."""

import numpy as np
import pytest

from core import Distortion, quaternion
from core.projection import project_points

NONE = Distortion("POLYNOMIAL", (0.0, 0.0, 0.0))  # takes the general (lens) rows, changes no pixel


def _camera(rng):
    q = quaternion.normalize(rng.normal(size=4))
    R = quaternion.to_matrix(q)
    C = -R.T @ np.array([0.3, -0.2, 8.0])  # the points' box ahead of the camera
    return R, C


@pytest.mark.parametrize("aspect", [1.0, 1.25])
def test_pinhole_rows_match_the_general_rows(rng, aspect):
    R, C = _camera(rng)
    P = rng.uniform(-2.0, 2.0, (40, 3))
    for position, pp in ((C, (640.0, 360.0)), (C + rng.normal(scale=0.01, size=(40, 3)), rng.normal(600, 5, (40, 2)))):
        fast = project_points(P, R, position, 1100.0, pp, aspect, None, jacobian=True, floor=1e-9)
        general = project_points(P, R, position, 1100.0, pp, aspect, NONE, jacobian=True, floor=1e-9)
        assert fast.J.shape == (40, 2, 9)
        assert np.allclose(fast.pixels, general.pixels, rtol=0, atol=1e-9)
        assert np.allclose(fast.J, general.J[:, :, :9], rtol=1e-12, atol=1e-9)
        assert np.array_equal(fast.depth, general.depth)
        plain = project_points(P, R, position, 1100.0, pp, aspect, None, floor=1e-9)  # without the Jacobian
        assert np.allclose(fast.pixels, plain.pixels, rtol=0, atol=1e-9)


def test_pinhole_rows_clamp_points_behind_and_keep_their_depth(rng):
    R, C = _camera(rng)
    P = rng.uniform(-2.0, 2.0, (10, 3))
    P[3] = C - 2.0 * R[2]  # behind the camera
    P[5] = C  # on it
    fast = project_points(P, R, C, 900.0, (320.0, 240.0), 1.0, None, jacobian=True, floor=1e-6)
    general = project_points(P, R, C, 900.0, (320.0, 240.0), 1.0, NONE, jacobian=True, floor=1e-6)
    assert fast.depth[3] < 0.0 and abs(fast.depth[5]) < 1e-12
    assert np.array_equal(fast.depth, general.depth)
    assert np.isfinite(fast.pixels).all() and np.isfinite(fast.J).all()
    assert np.allclose(fast.pixels, general.pixels, rtol=1e-12, atol=1e-6)
    assert np.allclose(fast.J, general.J[:, :, :9], rtol=1e-12, atol=1e-3)


def test_pinhole_rows_are_the_derivatives(rng):
    R, C = _camera(rng)
    P = rng.uniform(-2.0, 2.0, (6, 3))
    f, pp, a = 1000.0, np.array([640.0, 360.0]), 1.1
    J = project_points(P, R, C, f, pp, a, None, jacobian=True).J

    def pixels(x):
        turn = quaternion.to_matrix(quaternion.exp_map(x[4:7]))
        return project_points(P, turn @ R, C + x[1:4], f + x[0], pp + x[7:9], a).pixels

    h = 1e-6
    for c in range(9):
        dx = np.zeros(9)
        dx[c] = h
        numeric = (pixels(dx) - pixels(-dx)) / (2.0 * h)
        assert np.allclose(J[:, :, c], numeric, rtol=1e-5, atol=1e-4), c


@pytest.mark.parametrize("model, k", [("POLYNOMIAL", (-0.1, 0.02, 0.0)),
                                      ("BROWN", (-0.05, 0.01, 0.0, 0.0, 1e-3, -5e-4))])
def test_the_lens_columns_left_out_are_zero_and_the_rest_the_same(rng, model, k):
    R, C = _camera(rng)
    P = rng.uniform(-2.0, 2.0, (25, 3))
    lens = Distortion(model, k)
    full = project_points(P, R, C, 1100.0, (640.0, 360.0), 1.2, lens, jacobian=True, floor=1e-9)
    held = project_points(P, R, C, 1100.0, (640.0, 360.0), 1.2, lens, jacobian=True, floor=1e-9, coefficients=False)
    assert np.array_equal(full.pixels, held.pixels)
    assert np.array_equal(full.J[:, :, :9], held.J[:, :, :9])
    assert np.abs(full.J[:, :, 9:]).max() > 0.0 and not held.J[:, :, 9:].any()
    plain = project_points(P, R, C, 1100.0, (640.0, 360.0), 1.2, lens, floor=1e-9)  # the cost alone: the same pixels
    assert np.array_equal(full.pixels, plain.pixels)
