"""Lines as pins without Blender (issue 12): picking a line's end, and where a world direction
vanishes in core's image (bridge), checked against the projection of far points."""

import numpy as np
import pytest
from addon import module

import core


@pytest.fixture(scope="module")
def ds():
    return module("drag_state")


@pytest.fixture(scope="module")
def bridge():
    return module("bridge")


def test_pick_end_takes_the_nearest_end_within_the_radius(ds):
    segments = [((0, 0), (100, 0)), ((104, 3), (200, 50))]
    assert ds.pick_end((103, 2), segments) == (1, 0)  # 1.4 px from line 1's start, 3.6 from line 0's end
    assert ds.pick_end((99, 1), segments) == (0, 1)
    assert ds.pick_end((150, 100), segments) is None
    assert ds.pick_end((0, 0), []) is None


def camera(rng):
    q = rng.normal(size=4)
    return core.Camera(900.0, (640.0, 360.0), tuple(q / np.linalg.norm(q)), (0.5, -2.0, 1.0), aspect=1.1)


def test_vanishing_point_is_where_far_points_along_the_direction_project(bridge):
    rng = np.random.default_rng(4)
    cam = camera(rng)
    for _ in range(20):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        v = bridge.direction_to_vanishing(cam, d)
        if abs(v[2]) < 1e-3:
            continue
        start = np.asarray(cam.position) + cam.rotation_matrix.T @ np.array([0.0, 0.0, 5.0])
        if cam.to_camera((start + 1e7 * d)[None])[0, 2] <= 0:  # a direction pointing behind: its point is behind too
            continue
        far = cam.project((start + 1e7 * d)[None])[0]
        assert np.allclose(far, v[:2] / v[2], atol=1e-3)


def test_image_direction_through_runs_towards_the_vanishing_point(bridge):
    v = np.array([2000.0, 700.0, 1.0])
    u = bridge.image_direction_through(v, (1000.0, 700.0))
    assert np.allclose(u, (1.0, 0.0))
    at_infinity = np.array([3.0, 4.0, 0.0])  # parallel lines: every line runs along (3, 4)
    assert np.allclose(bridge.image_direction_through(at_infinity, (10.0, 20.0)), (0.6, 0.8))
    assert not bridge.image_direction_through(v, (2000.0, 700.0)).any()  # at the vanishing point itself
