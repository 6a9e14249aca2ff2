"""core.uncertainty: Solution.sigma, the standard deviations of the solve."""

import numpy as np
import pytest

import core
from synthetic import random_scene


def test_sigma_matches_the_spread_of_repeated_noisy_solves(rng):
    points, truth = random_scene(rng, 25)
    clean = truth.project(points)
    focals, xs, sigmas = [], [], []
    for _ in range(300):
        targets = clean + rng.normal(scale=1.0, size=clean.shape)
        sol = core.solve(points, targets, truth)
        focals.append(sol.camera.focal)
        xs.append(sol.camera.position[0])
        sigmas.append(sol.sigma)
    s_focal = np.mean([s.focal for s in sigmas])
    s_x = np.mean([s.position[0] for s in sigmas])
    assert np.std(focals) == pytest.approx(s_focal, rel=0.2)
    assert np.std(xs) == pytest.approx(s_x, rel=0.2)
    assert all(s.dof == 2 * 25 - 7 for s in sigmas)


def test_sigma_of_locked_parameters_is_zero_and_none_without_redundancy(rng):
    points, truth = random_scene(rng, 12)
    targets = truth.project(points) + rng.normal(size=(12, 2))
    sol = core.solve(points, targets, truth, lock=("focal",))
    assert sol.sigma.focal == 0.0 and sol.sigma.rotation > 0.0
    few = core.solve(points[:3], targets[:3], truth)
    assert few.sigma is None


def test_focal_spread_is_the_spread_of_noisy_solves_and_needs_no_residuals(rng):
    points, truth = random_scene(rng, 25)
    clean = truth.project(points)
    spread = core.focal_spread(points, clean, truth, noise=1.0)  # pins exactly on target: still a spread
    assert spread.redundancy == 2 * 25 - 7
    focals = [core.solve(points, clean + rng.normal(scale=1.0, size=clean.shape), truth).camera.focal
              for _ in range(300)]  # fmt: skip
    assert np.std(focals) == pytest.approx(spread.sigma, rel=0.2)
    assert core.focal_spread(points, clean, truth, noise=3.0).sigma == pytest.approx(3.0 * spread.sigma)


def test_focal_spread_at_one_depth_is_wide_and_inf_or_zero_where_it_cannot_mean_anything(rng):
    points, truth = random_scene(rng, 25)
    centre = points.mean(axis=0)
    toward = np.asarray(truth.position) - centre
    toward /= np.linalg.norm(toward)
    flat = points - np.outer((points - centre) @ toward, toward) * 0.98  # squashed to 2% of their depth
    deep = core.focal_spread(points, truth.project(points), truth).sigma / truth.focal
    shallow = core.focal_spread(flat, truth.project(flat), truth).sigma / truth.focal
    assert shallow > 10.0 * deep
    few = core.focal_spread(points[:3], truth.project(points[:3]), truth)
    assert few.sigma == np.inf and few.redundancy == 6 - 7
    assert core.focal_spread(points, truth.project(points), truth, lock=("focal",)).sigma == 0.0
