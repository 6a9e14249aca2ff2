"""The 2m x 7 Jacobian (Sec. 3.2) against central finite differences of the projection."""

import numpy as np
import pytest

import core
from core import quaternion
from core.jacobian import jacobian, normal_equations


def numeric_jacobian(camera, points, h=1e-6):
    def proj(dx):
        q = quaternion.multiply(quaternion.exp_map(dx[4:7]), camera.rotation)
        cam = camera.replace(focal=camera.focal + dx[0], position=np.add(camera.position, dx[1:4]), rotation=q)
        return cam.project(points).reshape(-1)

    J = np.empty((2 * len(points), 7))
    for k in range(7):
        step = h * (camera.focal if k == 0 else 1.0)
        e = np.zeros(7)
        e[k] = step
        J[:, k] = (proj(e) - proj(-e)) / (2 * step)
    return J


@pytest.mark.parametrize("aspect", [1.0, 0.75, 1.6])
def test_matches_finite_differences(rng, aspect):
    for _ in range(20):
        points = rng.uniform(-2, 2, (7, 3))
        q = quaternion.normalize(rng.normal(size=4))
        R = quaternion.to_matrix(q)
        centre = -R.T @ np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), 9.0])
        camera = core.Camera(rng.uniform(300, 3000), (640, 360), q, centre, aspect)
        X = camera.to_camera(points)
        assert np.all(X[:, 2] > 0)
        analytic = jacobian(X, R, camera.focal, aspect)
        numeric = numeric_jacobian(camera, points)
        assert analytic.shape == (14, 7)
        scale = np.abs(numeric).max(axis=0)
        assert np.all(np.abs(analytic - numeric) <= 1e-6 * scale + 1e-7)


def test_rows_are_u_v_interleaved(rng):
    camera = core.Camera(1000.0, (0, 0), (1, 0, 0, 0), (0, 0, -5))
    X = camera.to_camera(np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
    J = jacobian(X, camera.rotation_matrix, camera.focal)
    # d u / d f = x / z for the first point, d v / d f = y / z for the second.
    assert J[0, 0] == pytest.approx(0.2) and J[1, 0] == 0.0
    assert J[3, 0] == pytest.approx(0.2) and J[2, 0] == 0.0


@pytest.mark.parametrize("weighted", [False, True])
def test_normal_equations_match_the_explicit_jacobian(rng, weighted):
    points = rng.uniform(-2, 2, (30, 3))
    q = quaternion.normalize(rng.normal(size=4))
    R = quaternion.to_matrix(q)
    camera = core.Camera(1100.0, (640, 360), q, -R.T @ np.array([0.3, -0.2, 9.0]), 0.9)
    X = camera.to_camera(points)
    h = rng.normal(size=(30, 2))
    w = rng.uniform(0.1, 3.0, 30) if weighted else None
    J = jacobian(X, R, camera.focal, camera.aspect)
    Wr = np.ones(60) if w is None else np.repeat(w, 2)
    A, g = normal_equations(X, R, camera.focal, camera.aspect, h, w)
    assert np.allclose(A, (J * Wr[:, None] ** 2).T @ J, rtol=1e-10, atol=1e-6)
    assert np.allclose(g, J.T @ (Wr**2 * h.reshape(-1)), rtol=1e-10, atol=1e-8)
