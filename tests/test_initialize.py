"""core.initialize: a camera from correspondences alone (DLT, homography, RQ)."""

import numpy as np
import pytest

import core
from core import quaternion
from core.initialize import initialize_orthographic, orthonormal, rq
from synthetic import perturbed, random_scene
from synthetic import pose_errors as errors

DIST = 8.0


def test_rq_and_orthonormal(rng):
    for _ in range(20):
        M = rng.normal(size=(3, 3))
        K, Q = rq(M)
        assert np.allclose(K @ Q, M) and np.allclose(np.tril(K, -1), 0) and np.all(np.diag(K) > 0)
        assert np.allclose(Q @ Q.T, np.eye(3))
        R = orthonormal(M)
        assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)


@pytest.mark.parametrize("planar, m", [(False, 6), (False, 30), (True, 4), (True, 30)])
def test_noise_free_correspondences_give_the_camera(rng, planar, m):
    for _ in range(20):
        points, truth = random_scene(rng, m, distance=DIST)
        if planar:
            points[:, 2] = 0.5 * points[:, 0] - 0.2  # a tilted plane, not through the origin
        cam = core.initialize(points, truth.project(points), truth.principal_point)
        assert max(errors(cam, truth)) < 1e-6


def test_non_square_pixels(rng):
    points, truth = random_scene(rng, 12)
    truth = truth.replace(aspect=1.3)
    cam = core.initialize(points, truth.project(points), truth.principal_point, aspect=1.3)
    assert max(errors(cam, truth)) < 1e-6 and cam.aspect == 1.3


def test_noisy_starts_are_near_and_refine_to_the_optimum(rng):
    for planar in (False, True):
        for _ in range(20):
            points, truth = random_scene(rng, 40)
            if planar:
                points[:, 2] = 0.0
            targets = truth.project(points) + rng.normal(scale=0.5, size=(40, 2))
            cam = core.initialize(points, targets, truth.principal_point)
            assert errors(cam, truth)[2] < 0.1  # radians
            sol = core.solve(points, targets, cam)
            ref = core.solve(points, targets, truth)
            assert sol.converged and sol.rms == pytest.approx(ref.rms, rel=1e-8)


def test_known_focal_is_kept(rng):
    points, truth = random_scene(rng, 10)
    cam = core.initialize(points, truth.project(points), truth.principal_point, focal=truth.focal)
    assert cam.focal == truth.focal and max(errors(cam, truth)) < 1e-6


def test_degenerate_sets_are_refused(rng):
    points, truth = random_scene(rng, 10)
    T = truth.project(points)
    with pytest.raises(ValueError, match="at least 4"):
        core.initialize(points[:3], T[:3], truth.principal_point)
    line = np.outer(np.linspace(-1, 1, 8), [1.0, 0.5, 0.2])
    with pytest.raises(ValueError, match="line"):
        core.initialize(line, truth.project(line), truth.principal_point)
    with pytest.raises(ValueError, match="6 points"):
        core.initialize(points[:5], T[:5], truth.principal_point)  # 5 points in space
    # A plane seen face-on: the focal length is not determined, unless given.
    face_on = core.Camera(1000.0, (640, 360), (1, 0, 0, 0), (0, 0, -10))
    grid = np.array([[x, y, 0.0] for x in (-1, 0, 1) for y in (-1, 0, 1)])
    with pytest.raises(ValueError, match="face-on"):
        core.initialize(grid, face_on.project(grid), (640, 360))
    cam = core.initialize(grid, face_on.project(grid), (640, 360), focal=1000.0)
    assert np.allclose(cam.position, (0, 0, -10), atol=1e-6)


# --- solve() restarts from initialize when the given start fails --------------------------------


def test_a_start_pointing_away_restarts_from_nothing(rng):
    for _ in range(10):
        points, truth = random_scene(rng, 20)
        targets = truth.project(points) + rng.normal(scale=0.3, size=(20, 2))
        start = perturbed(rng, truth, 150.0, 0.5, 2.0, DIST)  # turned right round, far away
        sol = core.solve(points, targets, start)
        ref = core.solve(points, targets, truth)
        assert sol.converged and sol.rms == pytest.approx(ref.rms, rel=1e-8)
        if start.to_camera(points)[:, 2].min() < 0:
            assert sol.start in ("given", "initialize")


def test_the_result_says_which_start_won(rng):
    points, truth = random_scene(rng, 20)
    targets = truth.project(points)
    near = core.solve(points, targets, perturbed(rng, truth, 5, 0.05, 0.05, DIST))
    assert near.start == "given"
    # A default camera at the origin looking down -Z from inside the points: hopeless as a start.
    default = core.Camera(truth.focal, truth.principal_point, (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    far = core.solve(points, targets, default)
    assert far.start == "initialize" and far.converged and far.rms < 1e-6
    forced = core.solve(points, targets, perturbed(rng, truth, 5, 0.05, 0.05, DIST), initialize=True)
    assert forced.start == "initialize" and forced.rms < 1e-6
    no_restart = core.solve(points, targets, default, restart=False)
    assert no_restart.start == "given" and not (no_restart.converged and no_restart.rms < 1e-6)


def test_forcing_initialize_needs_enough_pins(rng):
    points, truth = random_scene(rng, 3)
    with pytest.raises(ValueError, match="from nothing"):
        core.solve(points, truth.project(points), truth, initialize=True)


@pytest.mark.parametrize("planar", [False, True])
def test_orthographic_cameras_from_correspondences_alone(rng, planar):
    for _ in range(10):
        points, persp = random_scene(rng, 12)
        if planar:
            points[:, 2] = 0.3 * points[:, 0] - 0.1
        truth = persp.replace(focal=80.0, projection="orthographic", aspect=0.9)
        targets = truth.project(points)
        cam = initialize_orthographic(points, targets, truth.principal_point, 0.9, position=truth.position)
        assert cam.orthographic and cam.aspect == 0.9
        assert abs(cam.focal / truth.focal - 1) < 1e-6
        assert np.abs(cam.project(points) - targets).max() < 1e-5  # planar: either mirror image fits
        if not planar:
            assert quaternion.angle_between(cam.rotation, truth.rotation) < 1e-6
    with pytest.raises(ValueError, match="line"):
        line = np.outer(np.linspace(-1, 1, 5), [1.0, 0.5, 0.2])
        initialize_orthographic(line, truth.project(line), truth.principal_point)
