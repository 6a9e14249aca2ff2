"""The principal point as a solved parameter, and orthographic cameras."""

import numpy as np
import pytest

import core
from core import quaternion
from core.jacobian import jacobian_orthographic
from synthetic import random_scene


def test_principal_point_is_solved_when_asked(rng):
    for _ in range(10):
        points, truth = random_scene(rng, 25)
        truth = truth.replace(principal_point=(700.0, 330.0))
        targets = truth.project(points)
        start = truth.replace(principal_point=(640.0, 360.0), focal=truth.focal * 1.05)
        fixed = core.solve(points, targets, start)
        assert fixed.camera.principal_point == (640.0, 360.0) and fixed.rms > 0.1
        free = core.solve(points, targets, start, solve_principal_point=True)
        assert free.converged and free.rms < 1e-6
        assert np.allclose(free.camera.principal_point, (700.0, 330.0), atol=1e-5)


def test_principal_point_stiffness(rng):
    points, cam = random_scene(rng, 2)
    targets = cam.project(points) + (10.0, 0.0)
    soft = core.solve(points, targets, cam, solve_principal_point=True, stiffness={"principal_point": 0.01})
    stiff = core.solve(points, targets, cam, solve_principal_point=True, stiffness={"principal_point": 100.0})
    shift = lambda s: np.hypot(*np.subtract(s.camera.principal_point, cam.principal_point))  # noqa: E731
    assert soft.rms < 1e-6 and stiff.rms < 1e-6
    assert shift(soft) > 9.0 and shift(stiff) < 0.1  # a soft principal point does the panning itself


def ortho_scene(rng, m=20):
    points, persp = random_scene(rng, m)
    return points, persp.replace(focal=80.0, projection="orthographic")


def test_orthographic_jacobian_matches_finite_differences(rng):
    points, cam = ortho_scene(rng, 5)
    X = cam.to_camera(points)
    J = jacobian_orthographic(X, cam.rotation_matrix, cam.focal, 0.9)
    cam = cam.replace(aspect=0.9)
    h = 1e-6
    for k in range(7):
        e = np.zeros(7)
        e[k] = h

        def proj(d):
            q = quaternion.multiply(quaternion.exp_map(d[4:7]), cam.rotation)
            moved = cam.replace(focal=cam.focal + d[0], position=np.add(cam.position, d[1:4]), rotation=q)
            return moved.project(points)

        num = ((proj(e) - proj(-e)) / (2 * h)).reshape(-1)
        assert np.allclose(J[:, k], num, atol=1e-5 * max(1.0, np.abs(num).max()))


def test_orthographic_solve_keeps_the_unseen_distance(rng):
    for _ in range(10):
        points, truth = ortho_scene(rng)
        targets = truth.project(points)
        q = quaternion.multiply(quaternion.exp_map((0.05, -0.08, 0.03)), truth.rotation)
        axis = truth.rotation_matrix[2]
        start = truth.replace(
            focal=truth.focal * 1.2, rotation=q, position=np.add(truth.position, (0.3, -0.2, 0.1))
        )
        sol = core.solve(points, targets, start)
        assert sol.converged and sol.rms < 1e-6
        assert sol.camera.focal == pytest.approx(truth.focal, rel=1e-6)
        assert quaternion.angle_between(sol.camera.rotation, truth.rotation) < 1e-6
        moved = np.subtract(sol.camera.position, start.position)
        # Along the view axis nothing changed: the image cannot tell.
        assert abs(moved @ sol.camera.rotation_matrix[2]) < 1e-6 * (1 + abs(moved).max())
        across = np.subtract(sol.camera.position, truth.position)
        assert np.linalg.norm(across - (across @ axis) * axis) < 1e-6


def test_camera_rejects_unknown_projection():
    with pytest.raises(ValueError, match="projection"):
        core.Camera(1.0, projection="fisheye")


def test_orthographic_sigma_and_robust_solve(rng):
    points, cam = ortho_scene(rng)
    targets = cam.project(points) + rng.normal(scale=0.5, size=(20, 2))
    sol = core.solve(points, targets, cam)
    assert sol.sigma is not None and sol.sigma.focal > 0 and np.all(sol.sigma.position > 0)
    bad = rng.choice(20, 5, replace=False)
    targets[bad] += rng.uniform(40, 200, (5, 2))
    robust = core.solve(points, targets, cam, robust=True)
    assert sorted(np.flatnonzero(~robust.inliers)) == sorted(bad)
    assert robust.rms < 1.5 and "outliers" in [w.code for w in robust.warnings]
