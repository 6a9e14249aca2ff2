"""core.solve: accuracy, the least-squares optimum, robustness of the start, weights and locks."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import core
from core import quaternion
from core.jacobian import jacobian
from synthetic import perturbed, random_scene

DIST = 8.0


def parameter_errors(a, b):
    return (
        abs(a.focal - b.focal) / b.focal,
        np.linalg.norm(np.subtract(a.position, b.position)) / DIST,
        quaternion.angle_between(a.rotation, b.rotation),
    )


@pytest.mark.parametrize("m", [4, 5, 6, 8, 12, 20, 50, 200])
def test_noise_free_scenes_are_solved_exactly(rng, m):
    for _ in range(10):
        points, truth = random_scene(rng, m, distance=DIST)
        targets = truth.project(points)
        start = perturbed(rng, truth, 15.0, 0.2, 0.1, DIST)
        sol = core.solve(points, targets, start)
        assert sol.converged, sol.message
        assert sol.rms < 1e-6
        assert np.all(sol.errors < 1e-6)
        assert max(parameter_errors(sol.camera, truth)) < 1e-6


def cost_gradient(sol, points, targets):
    cam = sol.camera
    J = jacobian(cam.to_camera(points), cam.rotation_matrix, cam.focal)
    r = (cam.project(points) - targets).reshape(-1)
    return J.T @ r, np.linalg.norm(J, axis=0) * np.linalg.norm(r)


def test_noisy_scenes_reach_the_least_squares_optimum(rng):
    for _ in range(20):
        points, truth = random_scene(rng, 30, distance=DIST)
        targets = truth.project(points) + rng.normal(scale=1.0, size=(30, 2))
        sol = core.solve(points, targets, perturbed(rng, truth, 15.0, 0.2, 0.1, DIST))
        assert sol.converged
        # First-order optimality: the residual is orthogonal to every column of J.
        g, scale = cost_gradient(sol, points, targets)
        assert np.all(np.abs(g) <= 1e-7 * scale)
        # The same optimum as a start at the truth, and no nearby camera does better.
        ref = core.solve(points, targets, truth)
        assert sol.rms == pytest.approx(ref.rms, rel=1e-9)
        for _ in range(20):
            other = perturbed(rng, sol.camera, 0.01, 1e-4, 1e-4, DIST)
            e = other.project(points) - targets
            assert math.sqrt(np.mean(np.sum(e * e, axis=1))) >= sol.rms * (1 - 1e-12)


def test_far_starts_converge_at_least_99_percent(rng):
    trials, good = 300, 0
    for _ in range(trials):
        points, truth = random_scene(rng, 20, distance=DIST)
        targets = truth.project(points) + rng.normal(scale=0.5, size=(20, 2))
        ref = core.solve(points, targets, truth)
        sol = core.solve(points, targets, perturbed(rng, truth, 60.0, 0.5, 0.4, DIST))
        assert np.isfinite(sol.rms) and np.all(np.isfinite(sol.residuals))
        good += sol.converged and sol.rms <= ref.rms * (1 + 1e-6)
    assert good >= 0.99 * trials


def test_result_fields(rng):
    points, truth = random_scene(rng, 10)
    targets = truth.project(points)
    sol = core.solve(points, targets, perturbed(rng, truth, 5, 0.05, 0.05, DIST))
    assert isinstance(sol.camera, core.Camera)
    assert sol.residuals.shape == (10, 2) and sol.errors.shape == (10,)
    assert sol.iterations >= 1
    assert sol.camera.principal_point == truth.principal_point


def test_non_square_pixels(rng):
    points, truth = random_scene(rng, 12)
    truth = truth.replace(aspect=0.8)
    targets = truth.project(points)
    sol = core.solve(points, targets, perturbed(rng, truth, 10, 0.1, 0.1, DIST))
    assert sol.rms < 1e-6 and max(parameter_errors(sol.camera, truth)) < 1e-6


# --- under-constrained systems: the minimum-norm step (Sec. 5.1) -------------------------------


def scaled_change(a, b, focal0, dist):
    d = np.concatenate(
        [
            [(a.focal - b.focal) / focal0],
            np.subtract(a.position, b.position) / dist,
            quaternion.log_map(quaternion.multiply(a.rotation, (b.rotation[0], *(-np.array(b.rotation[1:]))))),
        ]
    )
    return d


@pytest.mark.parametrize("pins", [1, 2, 3])
def test_dragging_few_pins_moves_the_camera_as_little_as_possible(rng, pins):
    points, cam = random_scene(rng, pins)
    targets = cam.project(points)
    targets[0] += (6.0, -4.0)  # drag the first pin
    sol = core.solve(points, targets, cam)
    assert sol.converged
    assert np.all(sol.errors < 1e-6)  # dragged pin under the mouse, the others held exactly
    # The change matches the linearised minimum-norm step J_s^+ dh to first order ...
    rms_dist = math.sqrt(np.mean(np.sum((points - cam.position) ** 2, axis=1)))
    D = np.array([1 / cam.focal] + [1 / rms_dist] * 3 + [1.0] * 3)
    J = jacobian(cam.to_camera(points), cam.rotation_matrix, cam.focal) / D
    predicted = np.linalg.pinv(J) @ (targets - cam.project(points)).reshape(-1)
    moved = scaled_change(sol.camera, cam, cam.focal, rms_dist)
    assert np.linalg.norm(moved - predicted) < 0.05 * np.linalg.norm(predicted)
    # ... and is smaller than another exact solution: moving the camera on its tripod only.
    tripod = core.solve(points, targets, cam, lock=("focal", "position"))
    if pins == 1:
        assert tripod.rms < 1e-6
        assert np.linalg.norm(moved) < np.linalg.norm(scaled_change(tripod.camera, cam, cam.focal, rms_dist))


# --- weights, stiffness, locks (Sec. 5.2) -------------------------------------------------------


def test_locks_hold_exactly(rng):
    points, truth = random_scene(rng, 15)
    targets = truth.project(points) + rng.normal(size=(15, 2))
    start = perturbed(rng, truth, 5, 0.1, 0.05, DIST)
    for lock in [("focal",), ("position",), ("rotation",), ("focal", "position"), ("position", "rotation")]:
        sol = core.solve(points, targets, start, lock=lock)
        assert sol.rms < core.solve(points, targets, start, max_iterations=0, restart=False).rms
        if "focal" in lock:
            assert sol.camera.focal == start.focal
        if "position" in lock:
            assert sol.camera.position == start.position
        if "rotation" in lock:
            assert sol.camera.rotation == start.rotation
    everything = core.solve(points, targets, start, lock=core.PARAMETERS)
    assert everything.camera == start and everything.converged


def test_stiffness_makes_a_parameter_change_less(rng):
    points, cam = random_scene(rng, 2)
    targets = cam.project(points) + (15.0, 5.0)  # pan the view: turning or sliding both do it
    soft = core.solve(points, targets, cam)
    stiff = core.solve(points, targets, cam, stiffness={"rotation": 50.0})
    assert soft.rms < 1e-6 and stiff.rms < 1e-6
    turn = lambda s: quaternion.angle_between(s.camera.rotation, cam.rotation)  # noqa: E731
    move = lambda s: np.linalg.norm(np.subtract(s.camera.position, cam.position))  # noqa: E731
    assert turn(stiff) < 0.8 * turn(soft)
    assert move(stiff) > move(soft)
    # As a sequence (focal, position, rotation) too.
    assert core.solve(points, targets, cam, stiffness=(1.0, 1.0, 50.0)).camera == stiff.camera


def test_row_weights_favour_heavy_points(rng):
    points, truth = random_scene(rng, 10)
    targets = truth.project(points)
    targets[0] += (20.0, 0.0)  # one inconsistent pin
    plain = core.solve(points, targets, truth)
    heavy = core.solve(points, targets, truth, weights=[10.0] + [1.0] * 9)
    ignored = core.solve(points, targets, truth, weights=[0.0] + [1.0] * 9)
    assert heavy.errors[0] < plain.errors[0]
    assert ignored.errors[0] == pytest.approx(20.0, abs=1e-3)
    assert np.all(ignored.errors[1:] < 1e-6)
    assert ignored.rms < 1e-6  # rms over the points that count


# --- bad input -----------------------------------------------------------------------------------


def test_bad_input_is_refused_with_a_reason():
    cam = core.Camera(1000.0, (0, 0), (1, 0, 0, 0), (0, 0, -5))
    P = np.zeros((3, 3))
    T = np.zeros((3, 2))
    cases = [
        (dict(points=np.zeros((3, 3)), targets=np.zeros((2, 2))), "match"),
        (dict(points=np.zeros((0, 3)), targets=np.zeros((0, 2))), "empty"),
        (dict(points=np.zeros((3, 2)), targets=T), "points"),
        (dict(points=[[0, 0, float("nan")]] * 3, targets=T), "finite"),
        (dict(points=P, targets=[[0, float("inf")]] * 3), "finite"),
        (dict(points=P, targets=T, weights=[1, -1, 1]), ">= 0"),
        (dict(points=P, targets=T, weights=[0, 0, 0]), "zero"),
        (dict(points=P, targets=T, weights=[1, 1]), "one number per point"),
        (dict(points=P, targets=T, lock=("zoom",)), "lock"),
        (dict(points=P, targets=T, stiffness={"focal": 0}), "stiffness"),
        (dict(points=P, targets=T, stiffness=(1, 2)), "stiffness"),
    ]
    for kwargs, words in cases:
        with pytest.raises(ValueError, match=words):
            core.solve(camera=cam, **kwargs)
    with pytest.raises(ValueError, match="camera"):
        core.solve(P, T, "camera")


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(focal=0.0), "focal"),
        (dict(focal=-3.0), "focal"),
        (dict(focal=float("nan")), "focal"),
        (dict(focal=1.0, rotation=(0, 0, 0, 0)), "non-zero"),
        (dict(focal=1.0, rotation=(1, 0, 0)), "rotation"),
        (dict(focal=1.0, position=(0, 0)), "position"),
        (dict(focal=1.0, position=(0, 0, float("inf"))), "position"),
        (dict(focal=1.0, principal_point=(float("nan"), 0)), "principal_point"),
        (dict(focal=1.0, aspect=0.0), "aspect"),
    ],
)
def test_bad_cameras_are_refused(kwargs, words):
    with pytest.raises(ValueError, match=words):
        core.Camera(**kwargs)


def test_points_behind_the_start_camera_are_handled(rng):
    points, truth = random_scene(rng, 12)
    targets = truth.project(points)
    # Turn the start camera right round: every point is behind it.
    flip = quaternion.multiply(quaternion.exp_map((0.0, math.pi * 0.95, 0.0)), truth.rotation)
    start = truth.replace(rotation=flip)
    assert np.all(start.to_camera(points)[:, 2] < 0)
    sol = core.solve(points, targets, start)
    assert np.all(np.isfinite(sol.residuals)) and math.isfinite(sol.rms)
    assert sol.converged and sol.rms < 1e-6 and sol.behind == 0
    # Only the focal free: nothing can bring the points round to the front, and it says so.
    fixed = core.solve(points, targets, start, lock=("position", "rotation"))
    assert not fixed.converged and fixed.behind == 12
    # With rotation locked it cannot turn round: it says so instead of returning garbage.
    stuck = core.solve(points, targets, start, lock=("rotation",))
    assert np.all(np.isfinite(stuck.residuals)) and math.isfinite(stuck.rms)
    assert np.all(np.isfinite(stuck.camera.position)) and stuck.camera.focal > 0
    if not stuck.converged:
        assert "behind" in stuck.message or "stalled" in stuck.message


def test_no_convergence_returns_the_best_iterate_not_nan(rng):
    points, truth = random_scene(rng, 20)
    targets = truth.project(points) + rng.normal(size=(20, 2))
    start = perturbed(rng, truth, 30, 0.3, 0.2, DIST)
    first = core.solve(points, targets, start, max_iterations=1, restart=False)
    assert not first.converged and first.iterations == 1
    assert first.rms < core.solve(points, targets, start, max_iterations=0, restart=False).rms


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    m=st.integers(1, 40),
    noise=st.floats(0.0, 5.0),
    degrees=st.floats(0.0, 90.0),
)
def test_never_nan_and_never_worse_than_the_start(seed, m, noise, degrees):
    rng = np.random.default_rng(seed)
    points, truth = random_scene(rng, m)
    targets = truth.project(points) + rng.normal(scale=noise, size=(m, 2))
    start = perturbed(rng, truth, degrees, 0.3, 0.3, DIST)
    sol = core.solve(points, targets, start)
    assert np.all(np.isfinite(sol.residuals)) and math.isfinite(sol.rms)
    assert np.all(np.isfinite(sol.camera.position)) and sol.camera.focal > 0
    if np.all(start.to_camera(points)[:, 2] > 0):
        before = core.solve(points, targets, start, max_iterations=0, restart=False).rms
        assert sol.rms <= before * (1 + 1e-12)
