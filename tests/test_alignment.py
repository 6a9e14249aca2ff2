"""core.alignment: the rays through the targets and the rotation that aims the camera at them."""

import math

import numpy as np
import pytest

from core import quaternion
from core.alignment import align_rotation, target_rays
from synthetic import random_scene


def test_target_rays_point_back_through_the_projection(rng):
    points, cam = random_scene(rng, 20)
    cam = cam.replace(aspect=0.8)
    rays = target_rays(cam.project(points), cam.focal, cam.principal_point, cam.aspect)
    bearings = cam.to_camera(points)
    bearings /= np.linalg.norm(bearings, axis=1, keepdims=True)
    assert np.allclose(np.linalg.norm(rays, axis=1), 1.0)
    assert np.allclose(rays, bearings, atol=1e-12)


def test_align_rotation_recovers_the_camera_rotation_from_any_start(rng):
    for _ in range(10):
        points, cam = random_scene(rng, 8)
        rays = target_rays(cam.project(points), cam.focal, cam.principal_point)
        R = align_rotation(points, cam.position, rays)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1.0)
        assert quaternion.angle_between(quaternion.from_matrix(R), cam.rotation) < 1e-9


def test_align_rotation_weights_favour_heavy_rays(rng):
    points, cam = random_scene(rng, 6)
    rays = target_rays(cam.project(points), cam.focal, cam.principal_point)
    # One ray turned away by 0.2 rad: with a heavy weight the fit follows it more.
    turn = quaternion.to_matrix(quaternion.exp_map((0.0, 0.2, 0.0)))
    rays[0] = turn @ rays[0]
    b0 = (points[0] - cam.position) / np.linalg.norm(points[0] - cam.position)
    miss = lambda R: math.acos(min(1.0, float(rays[0] @ R @ b0)))  # noqa: E731  (how far ray 0 is missed)
    light = miss(align_rotation(points, cam.position, rays, np.ones(6)))
    heavy = miss(align_rotation(points, cam.position, rays, [100.0] + [1.0] * 5))
    assert heavy < 0.2 * light and light > 0.05


def test_align_rotation_needs_two_directions(rng):
    points, cam = random_scene(rng, 3)
    rays = target_rays(cam.project(points), cam.focal, cam.principal_point)
    same = np.repeat(points[:1], 3, axis=0)
    assert align_rotation(same, cam.position, rays) is None
    assert align_rotation(np.repeat([cam.position], 3, axis=0), cam.position, rays) is None
    assert align_rotation(points, cam.position, rays) is not None
    assert math.isfinite(float(np.linalg.det(align_rotation(points, cam.position, rays))))
