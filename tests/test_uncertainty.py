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
