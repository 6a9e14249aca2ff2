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


def _bent_lens_scene(rng, k1, views=1, m=30):
    """m points seen through a lens bent by k1 from `views` eyes round them (0.5 px of noise), and
    the pinhole start cameras that cannot bend: the fit leaves the bend as a misfit."""
    from core.distortion import Distortion
    from synthetic import look_at

    P = rng.uniform((-2, -2, -1), (2, 2, 1), (m, 3))
    lens = Distortion("POLYNOMIAL", (k1, 0.0, 0.0))
    targets, starts = [], []
    for v in range(views):
        eye = np.array([8.0 * np.sin(0.3 * v), -8.0 * np.cos(0.3 * v), 2.0])
        cam = core.Camera(1000.0, (640.0, 360.0), look_at(eye, (0, 0, 0)), eye, distortion=lens)
        targets.append(cam.project(P) + rng.normal(0.0, 0.5, (m, 2)))
        starts.append(cam.replace(distortion=None))
    return P, targets, starts


def test_sigma_grows_with_a_misfit_beyond_the_pins_noise(rng):
    """A pinhole fitted to a bent lens leaves 3 px: the focal's error over its sigma has an rms of
    2.4 with s^2 (J^T J)^-1 alone, 1.1 with sigma grown by the misfit (s / 1 px); a fit within the
    pins' noise keeps its sigma."""
    z, z_noise, rms = [], [], []
    for _ in range(30):
        for k1, out in ((-0.8, z), (0.0, z_noise)):
            P, (T,), (start,) = _bent_lens_scene(rng, k1)
            sol = core.solve(P, T, start)
            out.append((sol.camera.focal - 1000.0) / sol.sigma.focal)
            if k1:
                rms.append(sol.rms)
    assert np.mean(rms) > 2.5
    assert float(np.sqrt(np.mean(np.square(z)))) < 1.5
    assert 0.7 < float(np.sqrt(np.mean(np.square(z_noise)))) < 1.4


def test_joint_sigma_grows_with_a_misfit_beyond_the_pins_noise(rng):
    """The same in a joint solve of 6 views sharing the focal: errors over sigma 2.8 rms before, 1.5 after."""
    z, rms = [], []
    for _ in range(30):
        P, T, starts = _bent_lens_scene(rng, -0.8, views=6)
        sol = core.solve_views([P] * 6, T, starts)
        rms.append(sol.rms)
        z.append((sol.cameras[0].focal - 1000.0) / sol.sigma["focal"])
    assert np.mean(rms) > 2.5
    assert float(np.sqrt(np.mean(np.square(z)))) < 1.7


def _direction_draws(rng, per_axis, draws, noise=0.5):
    """Focal errors over sigma of solves from direction pins (per_axis segments along each world axis)
    and 2 point pins, each endpoint and pin with `noise` px of noise."""
    from lines_scenes import axis_segments, camera_at, project_segments

    z = []
    for _ in range(draws):
        truth = camera_at((6.5, -7.0, 4.0), target=(0.0, 0.0, 0.5), focal=1000.0)
        dirs, segments = axis_segments(rng, per_axis)
        S = project_segments(truth, segments) + rng.normal(0.0, noise, (len(segments), 2, 2))
        P = rng.uniform(-2.0, 2.0, (2, 3))
        T = truth.project(P) + rng.normal(0.0, noise, (2, 2))
        sol = core.solve(P, T, truth, directions=(dirs, S), restart=False)
        z.append((sol.camera.focal - truth.focal) / sol.sigma.focal)
    return float(np.sqrt(np.mean(np.square(z))))


def test_direction_pins_sigma_is_honest_with_few_segments(rng):
    """The photo workflow: 3 directions of 2 segments and 2 point pins leave 3 degrees of freedom,
    s^2 from them makes error / sigma Student's t (rms 1.8 before the small-sample factor)."""
    assert 0.7 < _direction_draws(rng, 2, 300) < 1.4


def test_direction_pins_sigma_is_honest_with_many_segments(rng):
    """90 segments: the between-directions factor does not make sigma timid where the directions hold."""
    assert 0.7 < _direction_draws(rng, 30, 150) < 1.4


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


def test_origin_sigma_matches_the_spread_of_the_origin_seen_by_repeated_noisy_solves(rng):
    """Issue 21: a view solved in a tracked object's frame; the object's position relative to the camera
    (the world origin in the camera frame, R (0 - C)) spreads over noisy solves as origin_sigma says. It
    is far smaller than the camera centre's own spread, which carries the rotation's lever arm."""
    from core.uncertainty import origin_sigma

    points, truth = random_scene(rng, 16)
    points = points - points.mean(axis=0)  # the object's origin among its points, as a head's is
    clean = truth.project(points)
    origins, centres, sigmas = [], [], []
    for _ in range(300):
        sol = core.solve(points, clean + rng.normal(scale=0.5, size=clean.shape), truth, restart=False,
                         lock=("focal",))  # fmt: skip
        cam = sol.camera
        origins.append(-cam.rotation_matrix @ np.asarray(cam.position))
        centres.append(np.asarray(cam.position))
        sigmas.append(origin_sigma(cam, sol.problem))
    spread = np.sqrt(np.sum(np.var(origins, axis=0)))
    assert np.mean(sigmas) == pytest.approx(spread, rel=0.2)
    assert np.sqrt(np.sum(np.var(centres, axis=0))) > 1.5 * spread
