"""Robust solves against the core of 9ca1863 (main when issue 20 was filed), loaded from git: on random
scenes of every kind that has a robust solve (points with 6 and 7 unknowns, in space and on a
plane, a lens solved, priors, an orthographic camera, line pins, many views) today's RANSAC keeps
the same inliers and reaches the same optimum (the cost to 1e-9 relative, the camera to 1e-6), or
a lower cost over the same pins."""

import math

import numpy as np
import pytest
from lines_scenes import axis_segments, project_segments, random_edges
from old_core import load
from test_views import _nudged, _views

import core
from core import quaternion
from core.distortion import Distortion
from core.priors import deviations
from core.refine import refine
from synthetic import perturbed, random_scene

REFERENCE = "9ca1863"


@pytest.fixture(scope="module")
def old():
    return load(REFERENCE)


def as_old(old, cam):
    lens = cam.distortion
    if lens is not None:
        lens = old.Distortion(lens.model, lens.coefficients, lens.image_size)
    return old.Camera(cam.focal, cam.principal_point, cam.rotation, cam.position, cam.aspect, cam.projection, lens)


def corrupt(rng, targets, fraction, low=40.0, high=300.0):
    m = len(targets)
    bad = rng.choice(m, int(round(fraction * m)), replace=False)
    out = targets.copy()
    angle = rng.uniform(0, 2 * np.pi, len(bad))
    out[bad] += np.column_stack([np.cos(angle), np.sin(angle)]) * rng.uniform(low, high, (len(bad), 1))
    return out


def cost(sol) -> float:
    """The least-squares cost solved: the weighted squares over the pins the solve kept (points,
    edges and directions) and the priors' rows."""
    w = sol.problem.weights * (sol.inliers if sol.inliers is not None else 1.0)
    total = float((w[:, None] ** 2 * sol.residuals**2).sum())
    total += sum(d * d for d in deviations(sol.problem.priors, sol.camera).values())
    for r, inl, pins in ((sol.edge_residuals, sol.edge_inliers, sol.problem.edges),
                         (sol.direction_residuals, sol.direction_inliers, sol.problem.directions)):  # fmt: skip
        if r is not None and len(r):
            wl = pins[2] * (inl if inl is not None else 1.0)
            total += float((wl[:, None] ** 2 * r**2).sum())
    return total


def camera_difference(a, b, distance) -> float:
    """The largest of: the focal's relative change, the position's over the distance (across the view
    only for an orthographic camera, which cannot see along it), the rotation's angle and the
    principal point's over the focal; and with a lens, its coefficients'."""
    d = np.subtract(a.position, b.position)
    if a.orthographic:
        axis = a.rotation_matrix[2]
        d = d - (d @ axis) * axis
    out = max(abs(a.focal / b.focal - 1.0), float(np.linalg.norm(d)) / distance,
              quaternion.angle_between(a.rotation, b.rotation),
              float(np.abs(np.subtract(a.principal_point, b.principal_point)).max()) / a.focal)  # fmt: skip
    if a.distortion is not None:
        out = max(out, float(np.abs(np.subtract(a.distortion.coefficients, b.distortion.coefficients)).max()))
    return out


def same_camera(a, b, distance, tol=1e-6):
    assert camera_difference(a, b, distance) < tol


def polished(sol, like=None):
    """sol's camera refined on its inliers with no tolerance (today's core; `like`: a solution of
    today's core whose problem to use, for a reference core's camera)."""
    problem = (like or sol).problem
    camera = sol.camera if like is None else core.Camera(
        sol.camera.focal, sol.camera.principal_point, sol.camera.rotation, sol.camera.position, sol.camera.aspect,
        sol.camera.projection, Distortion(sol.camera.distortion.model, sol.camera.distortion.coefficients)
        if sol.camera.distortion is not None else None)  # fmt: skip
    inliers = (like or sol).inliers
    kept = problem.with_weights(problem.weights * inliers) if inliers is not None else problem
    for _ in range(20):  # refined again from where it stops, until it no longer moves: on a flat optimum
        polished_camera = refine(kept, camera, 100, 0.0).camera  # each call may settle a little short of it
        if camera_difference(polished_camera, camera, 8.0) < 1e-10:
            break
        camera = polished_camera
    return polished_camera


def same_optimum(new, ref, distance=8.0):
    """The same inliers, and the same optimum over them (or a lower cost)."""
    for name in ("inliers", "edge_inliers", "direction_inliers"):
        a, b = getattr(new, name), getattr(ref, name)
        assert (a is None) == (b is None), name
        if a is not None:
            assert np.array_equal(a, b), (name, np.flatnonzero(a != b))
    c_new, c_ref = cost(new), cost(ref)
    assert c_new <= c_ref * (1.0 + 1e-9) + 1e-18
    if c_new >= c_ref * (1.0 - 1e-9):
        if camera_difference(new.camera, ref.camera, distance) >= 1e-6:
            # A flat optimum (a plane's focal against its distance, a lens's k1 against k2): the
            # iteration stops where the cost no longer changes (to 1e-12), the parameters a little
            # apart. Polished on the same pins both must meet.
            a, b = polished(new), polished(ref, new)
            same_camera(a, b, distance)
    assert new.converged == ref.converged
    assert [w.code for w in new.outliers] == [w.code for w in ref.outliers]


@pytest.mark.parametrize("lock", [(), ("focal",)], ids=["7 DOF", "6 DOF"])
@pytest.mark.parametrize("planar", [False, True], ids=["space", "plane"])
def test_points_same_inliers_and_optimum(rng, old, lock, planar):
    for m, fraction in ((50, 0.3), (20, 0.2), (12, 0.15), (120, 0.45), (50, 0.0)):
        for _ in range(4):
            points, truth = random_scene(rng, m)
            if planar:
                points[:, 2] = 0.0
            targets = corrupt(rng, truth.project(points) + rng.normal(scale=0.7, size=(m, 2)), fraction)
            start = perturbed(rng, truth, 10, 0.1, 0.05, 8.0)
            if lock:
                start = start.replace(focal=truth.focal)
            new = core.solve(points, targets, start, robust=True, lock=lock)
            ref = old.solve(points, targets, as_old(old, start), robust=True, lock=lock)
            same_optimum(new, ref)
            if fraction == 0.0:  # clean pins: the plain solve, as it is
                assert new.camera == core.solve(points, targets, start, lock=lock).camera


def test_warm_and_from_nothing_same_inliers_and_optimum(rng, old):
    for restart, initialize in ((False, False), (True, True)):
        for _ in range(6):
            points, truth = random_scene(rng, 40)
            targets = corrupt(rng, truth.project(points) + rng.normal(scale=0.5, size=(40, 2)), 0.25)
            start = perturbed(rng, truth, 3, 0.02, 0.01, 8.0)
            new = core.solve(points, targets, start, robust=True, restart=restart, initialize=initialize)
            ref = old.solve(points, targets, as_old(old, start), robust=True, restart=restart, initialize=initialize)
            same_optimum(new, ref)


def test_a_lens_solved_same_inliers_and_optimum(rng, old):
    for model, coefficients in (("POLYNOMIAL", (-0.08, 0.01, 0.0)), ("BROWN", (-0.1, 0.02, 0.0, 0.0, 0.001, -0.002))):
        for _ in range(4):
            points, truth = random_scene(rng, 40)
            truth = truth.replace(distortion=Distortion(model, coefficients))
            targets = corrupt(rng, truth.project(points) + rng.normal(scale=0.3, size=(40, 2)), 0.1, 30.0, 80.0)
            flat = Distortion(model, (0.0,) * len(coefficients))
            start = perturbed(rng, truth, 2, 0.02, 0.01, 8.0).replace(distortion=flat)
            options = dict(robust=True, threshold=3.0, solve_distortion=("k1", "k2"))
            new = core.solve(points, targets, start, **options)
            ref = old.solve(points, targets, as_old(old, start), **options)
            same_optimum(new, ref)


def test_priors_and_weights_same_inliers_and_optimum(rng, old):
    for _ in range(6):
        points, truth = random_scene(rng, 30, focal=1090.0)
        targets = corrupt(rng, truth.project(points) + rng.normal(scale=0.5, size=(30, 2)), 0.2)
        weights = rng.uniform(0.5, 2.0, 30)
        weights[rng.choice(30, 3, replace=False)] = 0.0
        start = perturbed(rng, truth, 8, 0.1, 0.05, 8.0)
        priors = {"focal": (1100.0, 30.0), "roll": (0.0, 0.5)}
        new = core.solve(points, targets, start, robust=True, priors=priors, weights=weights)
        ref = old.solve(points, targets, as_old(old, start), robust=True, priors=priors, weights=weights)
        same_optimum(new, ref)


def test_orthographic_same_inliers_and_optimum(rng, old):
    for _ in range(6):
        points = rng.uniform(-1.0, 1.0, (25, 3))
        q = quaternion.normalize(rng.normal(size=4))
        cam = core.Camera(300.0, (640.0, 360.0), q, (0.0, 0.0, 0.0), projection="orthographic")
        cam = cam.replace(position=tuple(-10.0 * cam.rotation_matrix[2]))
        targets = corrupt(rng, cam.project(points) + rng.normal(scale=0.5, size=(25, 2)), 0.2)
        start = perturbed(rng, cam, 8, 0.05, 0.05, 10.0)
        new = core.solve(points, targets, start, robust=True)
        ref = old.solve(points, targets, as_old(old, start), robust=True)
        same_optimum(new, ref, distance=10.0)


def test_line_pins_same_inliers_and_optimum(rng, old):
    for _ in range(4):
        points, truth = random_scene(rng, 10)
        ends, lines = random_edges(rng, 40, slide=0.0)
        L = lines(truth)
        longest = np.argsort(-np.hypot(*(L[:, 1] - L[:, 0]).T))[:20]
        ends, L = ends[longest], L[longest] + rng.normal(scale=0.3, size=(20, 2, 2))
        bad = rng.choice(20, 4, replace=False)
        d = L[bad, 1] - L[bad, 0]
        across = np.stack([-d[:, 1], d[:, 0]], axis=1) / np.hypot(*d.T)[:, None]
        L[bad, 1] += across * rng.uniform(25.0, 60.0, size=(4, 1))
        T = truth.project(points) + rng.normal(scale=0.3, size=(10, 2))
        T[rng.integers(10)] += 50.0
        dirs, segs = axis_segments(rng, 3)
        px = project_segments(truth, segs) + rng.normal(scale=0.3, size=(9, 2, 2))
        start = core.Camera(1000.0, truth.principal_point)
        new = core.solve(points, T, start, edges=(ends, L), directions=(dirs, px), robust=True)
        ref = old.solve(points, T, as_old(old, start), edges=(ends, L), directions=(dirs, px), robust=True)
        same_optimum(new, ref)


def test_views_same_inliers_and_optimum(rng, old):
    for smoothing in (0.0, 1.0):
        points, targets, truth = _views(rng, 8, noise=0.4)
        for i, j in ((1, 4), (5, 0), (5, 7), (6, 13)):
            targets[i][j] += (25.0, -20.0)
        starts = [_nudged(c, rng, focal=1.01) for c in truth]
        new = core.solve_views(points, targets, starts, robust=True, smoothing=smoothing)
        ref = old.solve_views(points, targets, [as_old(old, c) for c in starts], robust=True, smoothing=smoothing)
        assert all(np.array_equal(a, b) for a, b in zip(new.inliers, ref.inliers, strict=True))
        for a, b in zip(new.cameras, ref.cameras, strict=True):
            same_camera(a, b, 8.0)
        assert math.isclose(new.rms, ref.rms, rel_tol=1e-9)
