"""core.envelope: a result that leaves the sane envelope is a failure, with a stable code and the
pins that disagree most; orthographic cameras solve from a bad start as perspective ones do."""

import math

import numpy as np
import pytest

import core
from core import envelope, quaternion
from core.problem import make_problem
from synthetic import random_scene

CODES = {envelope.CAMERA_TOO_FAR, envelope.FOCAL_OUT_OF_RANGE, envelope.PINS_COLLAPSED, envelope.NOT_FINITE}


@pytest.mark.parametrize("value", [1e9, 3.4e38])  # a typo, and an inf target stored as FLT_MAX
def test_an_absurd_target_makes_a_degenerate_result_a_failure_that_names_the_pin(rng, value):
    for _ in range(5):
        points, truth = random_scene(rng, 12)
        targets = truth.project(points)
        bad = int(rng.integers(12))
        targets[bad, int(rng.integers(2))] = value
        sol = core.solve(points, targets, truth)
        assert sol.degenerate is not None and sol.degenerate.code in CODES
        assert not sol.converged
        assert sol.degenerate.pins[0] == bad
        assert sol.degenerate in sol.warnings and sol.degenerate.message in sol.message


def ortho_scene(rng, m=16):
    points, persp = random_scene(rng, m)
    cam = persp.replace(focal=80.0, projection="orthographic")
    axis = rng.normal(size=3)
    turn = quaternion.exp_map(axis / np.linalg.norm(axis) * math.radians(170.0))
    return points, cam, cam.replace(rotation=quaternion.multiply(turn, cam.rotation))


def exact(sol, truth):
    across = np.subtract(sol.camera.position, truth.position)
    axis = truth.rotation_matrix[2]
    return (
        sol.converged
        and sol.rms < 1e-6
        and abs(sol.camera.focal / truth.focal - 1) < 1e-6
        and quaternion.angle_between(sol.camera.rotation, truth.rotation) < 1e-6
        and np.linalg.norm(across - (across @ axis) * axis) < 1e-6
    )


def test_orthographic_cameras_solve_from_a_start_170_degrees_off(rng):
    collapsed = 0
    for _ in range(40):
        points, truth, start = ortho_scene(rng)
        targets = truth.project(points)
        sol = core.solve(points, targets, start)
        assert exact(sol, truth) and sol.degenerate is None
        warm = core.solve(points, targets, start, restart=False)
        projected = targets + warm.residuals
        if np.std(projected, axis=0).max() < 0.05 * np.std(targets, axis=0).max():
            collapsed += 1  # the warm start shrank every pin onto one spot: that is no result
            assert warm.degenerate.code == envelope.PINS_COLLAPSED and not warm.converged
            assert sol.start == "initialize"  # a sane result beats a degenerate one
    assert collapsed > 0


def test_robust_orthographic_solves_from_170_degrees_off_keep_every_exact_pin(rng):
    for _ in range(20):
        points, truth, start = ortho_scene(rng)
        sol = core.solve(points, truth.project(points), start, robust=True)
        assert sol.inliers.all() and "outliers" not in [w.code for w in sol.warnings]
        assert exact(sol, truth)


def test_distant_cameras_with_long_lenses_are_legitimate(rng):
    for distance, focal in [(80.0, 1200.0 * 10), (500.0, 1200.0 * 60), (3000.0, 1200.0 * 370)]:
        points, truth = random_scene(rng, 20, focal=focal, distance=distance)
        targets = truth.project(points) + rng.normal(scale=0.5, size=(20, 2))
        sol = core.solve(points, targets, truth.replace(focal=focal * 1.01))
        assert sol.converged and sol.degenerate is None


def test_check_names_what_left_the_envelope(rng):
    points, cam = random_scene(rng, 10)
    problem = make_problem(points, cam.project(points))
    zero = np.zeros((10, 2))
    assert envelope.check(problem, cam, zero, 0.0) is None
    far = cam.replace(position=np.multiply(cam.position, 1e4))
    assert envelope.check(problem, far, zero, 0.0).code == envelope.CAMERA_TOO_FAR
    assert envelope.check(problem, cam.replace(focal=1e9), zero, 0.0).code == envelope.FOCAL_OUT_OF_RANGE
    assert envelope.check(problem, cam.replace(focal=1e-3), zero, 0.0).code == envelope.FOCAL_OUT_OF_RANGE
    spot = problem.targets.mean(axis=0) - problem.targets  # every pin projected onto the centroid
    rms = math.sqrt(np.mean(np.sum(spot * spot, axis=1)))
    found = envelope.check(problem, cam, spot, rms)
    assert found.code == envelope.PINS_COLLAPSED and len(found.pins) == 3


def _views_and_single(views):
    """The envelope's codes for each view as core.solve_views reports them at the given cameras
    (no iteration) and as core.envelope.check reports each view alone: one envelope, F = 1 or more."""
    points, targets, cameras = zip(*views, strict=True)
    joint = core.solve_views(points, targets, cameras, shared=(), max_iterations=0)
    found = {i: set() for i in range(len(views))}
    for w in joint.warnings:
        if w.code in envelope.CODES:
            for i in w.pins:
                found[i].add(w.code)
    alone = {}
    for i, (P, T, cam) in enumerate(views):
        h = cam.project(P) - T
        bad = envelope.check(make_problem(P, T), cam, h, math.sqrt(float((h * h).sum(axis=1).mean())))
        alone[i] = set() if bad is None else {bad.code}
    return found, alone


def test_the_joint_solve_and_a_single_solve_share_one_envelope(rng):
    """Issue 20: views.astray and envelope.check were two statistics (the bounding box's
    half-diagonal against the rms spread for collapse). Here 19 pins project onto one spot and one
    36 px from it while the targets spread over a 600 px box: the projections' box is 6% of the
    targets' (not collapsed by the box), their rms spread 4.5% (collapsed): one verdict now."""
    cam = core.Camera(1000.0, (640.0, 360.0))
    depth = np.linspace(5.0, 15.0, 19)
    P = np.vstack([np.column_stack([np.zeros(19), np.zeros(19), depth]), [[36.0 / 1000.0 * 10.0, 0.0, 10.0]]])
    T = np.array([640.0, 360.0]) + rng.uniform(-212.0, 212.0, (20, 2))
    normal_P, normal_cam = random_scene(rng, 12)
    normal_T = normal_cam.project(normal_P) + rng.normal(0.0, 0.5, (12, 2))
    far = normal_cam.replace(position=np.asarray(normal_cam.position) * 1e4)
    found, alone = _views_and_single([(P, T, cam), (normal_P, normal_T, normal_cam), (normal_P, normal_T, far)])
    assert alone == {0: {envelope.PINS_COLLAPSED}, 1: set(), 2: {envelope.CAMERA_TOO_FAR}}
    assert found == alone
