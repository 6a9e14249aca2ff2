"""Robust solving: outlier pins are found, flagged and left out."""

import numpy as np
import pytest

import core
from core import quaternion
from synthetic import perturbed, random_scene


def corrupt(rng, targets, fraction):
    m = len(targets)
    bad = rng.choice(m, int(round(fraction * m)), replace=False)
    out = targets.copy()
    angle = rng.uniform(0, 2 * np.pi, len(bad))
    out[bad] += np.column_stack([np.cos(angle), np.sin(angle)]) * rng.uniform(40, 300, (len(bad), 1))
    mask = np.ones(m, bool)
    mask[bad] = False
    return out, mask


@pytest.mark.parametrize("planar", [False, True])
def test_outliers_are_found_and_the_camera_comes_from_the_inliers(rng, planar):
    for _ in range(8):
        points, truth = random_scene(rng, 50)
        if planar:
            points[:, 2] = 0.0
        clean = truth.project(points) + rng.normal(scale=0.5, size=(50, 2))
        targets, truly_in = corrupt(rng, clean, 0.3)
        start = perturbed(rng, truth, 10, 0.1, 0.05, 8.0)
        sol = core.solve(points, targets, start, robust=True, threshold=8.0)
        assert np.array_equal(sol.inliers, truly_in)
        ref = core.solve(points[truly_in], targets[truly_in], truth)
        assert sol.rms == pytest.approx(ref.rms, rel=1e-6)
        assert quaternion.angle_between(sol.camera.rotation, ref.camera.rotation) < 1e-6
        codes = [w.code for w in sol.warnings]
        assert "outliers" in codes
        plain = core.solve(points, targets, start)
        assert plain.rms > 5 * sol.rms  # least squares alone is dragged off by the outliers


def test_no_outliers_no_flags(rng):
    points, truth = random_scene(rng, 30)
    targets = truth.project(points) + rng.normal(scale=0.5, size=(30, 2))
    sol = core.solve(points, targets, truth, robust=True)
    assert sol.inliers.all() and "outliers" not in [w.code for w in sol.warnings]


def test_too_few_pins_to_tell(rng):
    points, truth = random_scene(rng, 6)
    targets = truth.project(points)
    targets[0] += 100
    sol = core.solve(points, targets, truth, robust=True)
    assert sol.inliers.all()  # six pins cannot outvote one


def test_threshold_must_be_positive(rng):
    points, truth = random_scene(rng, 10)
    with pytest.raises(ValueError, match="threshold"):
        core.solve(points, truth.project(points), truth, robust=True, threshold=0)


def test_nearly_flat_pin_sets_are_not_worse_robust_or_from_nothing(rng):
    """A floor with a little relief: the DLT is ill-conditioned there, a plane only fits roughly."""
    for thickness in (1e-4, 1e-3, 1e-2, 3e-2):
        for _ in range(6):
            points, truth = random_scene(rng, 20)
            points[:, 2] *= thickness
            targets = truth.project(points) + rng.normal(scale=0.5, size=(20, 2))
            start = perturbed(rng, truth, 5, 0.05, 0.05, 8.0)
            plain = core.solve(points, targets, start)
            robust = core.solve(points, targets, start, robust=True)
            fresh = core.solve(points, targets, start, initialize=True)
            assert robust.rms <= plain.rms * (1 + 1e-6) and robust.inliers.all()
            assert fresh.converged and fresh.rms <= plain.rms * (1 + 1e-6)


def test_hopeless_pin_sets_do_not_crash(rng):
    points, truth = random_scene(rng, 400)
    targets = rng.uniform(0, 1280, (400, 2))  # nothing agrees with anything
    sol = core.solve(points, targets, truth, robust=True)
    assert np.isfinite(sol.rms) and sol.inliers.shape == (400,)


def test_clean_pins_stop_at_the_plain_solve(rng):
    """Every residual of the plain solve under the threshold: nothing to sample, the plain solve it is."""
    for m in (8, 30, 300):
        points, truth = random_scene(rng, m)
        targets = truth.project(points) + rng.normal(scale=0.5, size=(m, 2))
        start = perturbed(rng, truth, 10, 0.1, 0.05, 8.0)
        plain = core.solve(points, targets, start)
        robust = core.solve(points, targets, start, robust=True)
        assert robust.inliers.all() and robust.camera == plain.camera and robust.iterations == plain.iterations
