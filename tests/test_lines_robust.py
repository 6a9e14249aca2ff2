"""Robust solving, the sane envelope and core.diagnose with line pins (issue 12, the review of the
Blender side): a stray segment in the photo-only workflow, a camera sitting on a pin."""

import inspect

import numpy as np
import pytest
from lines_scenes import BOX_SEGMENTS_3D, PHOTO_POINTS, camera_at, project_segments, stray_segment_scene

import core
from core import envelope, quaternion, robust_lines
from core.diagnostics import OUTLIERS
from core.problem import make_problem


def off(a, b):
    return max(abs(a.focal / b.focal - 1), np.linalg.norm(np.subtract(a.position, b.position)),
               quaternion.angle_between(a.rotation, b.rotation))  # fmt: skip


@pytest.mark.parametrize("tilt", [0.0, 0.03, 0.3])
def test_a_stray_segment_is_the_outlier_and_both_point_pins_stay(tilt):
    """Line-only consensuses fit exactly and cannot see the position: they must not win over the one
    that keeps the point pins. The seventh segment is the only outlier and the camera is the truth."""
    points, targets, directions, truth, start = stray_segment_scene(tilt)
    sol = core.solve(points, targets, start, directions=directions, robust=True)
    assert sol.converged and sol.degenerate is None
    assert sol.inliers.all()
    assert sol.direction_inliers.tolist() == [True] * 6 + [False]
    assert off(sol.camera, truth) < 1e-6
    assert [w.code for w in sol.outliers] == [OUTLIERS] and sol.outliers[0].pins == ()
    assert sol.outliers[0].message.startswith("1 of 7 lines (direction) is more than 8 px off")  # lines, not pins


def test_clean_photo_only_robust_keeps_everything():
    points, targets, directions, truth, start = stray_segment_scene(None)
    sol = core.solve(points, targets, start, directions=directions, robust=True)
    assert sol.inliers.all() and sol.direction_inliers.all() and off(sol.camera, truth) < 1e-6


def test_a_consensus_must_see_what_all_the_pins_see_with_an_equation_to_spare():
    points, targets, directions, truth, _ = stray_segment_scene(0.0)
    problem = make_problem(points, targets, directions=directions)
    segs = np.array([True] * 6 + [False])
    empty = np.zeros(0, bool)
    assert robust_lines.sound(problem, (np.ones(2, bool), empty, segs), truth)
    # the six segments alone fit the rotation and lens but leave the position unseen
    assert not robust_lines.sound(problem, (np.zeros(2, bool), empty, segs), truth)
    # one point: its depth along its ray is unseen
    assert not robust_lines.sound(problem, (np.array([True, False]), empty, segs), truth)
    # two segments a direction of two directions and the two points: 8 equations, 7 unknowns
    assert robust_lines.sound(problem, (np.ones(2, bool), empty, np.array([1, 1, 1, 1, 0, 0, 0], bool)), truth)
    # ... and with one segment fewer, exactly determined: it fits anything
    assert not robust_lines.sound(problem, (np.ones(2, bool), empty, np.array([1, 1, 1, 0, 0, 0, 0], bool)), truth)
    # with lines alone in the problem the position is no parameter anyone sees
    lines_only = make_problem(np.zeros((0, 3)), np.zeros((0, 2)), directions=directions)
    assert robust_lines.sound(lines_only, (empty, empty, segs), truth)


def test_a_camera_on_a_pin_is_refused():
    """The stray segment (tilt 0.1) and the Scale pin's target moved: the solve must not end with the
    camera sitting on the Scale empty, where that pin fits any target."""
    points, targets, directions, truth, start = stray_segment_scene(0.1, scale_offset=(0.1, -0.05))
    problem = make_problem(points, targets, directions=directions)
    on_pin = truth.replace(position=tuple(PHOTO_POINTS[1] + (1e-7, 2e-7, 1e-7)))
    bad = envelope.check(problem, on_pin, np.zeros((2, 2)), 1.0)
    assert bad is not None and bad.code == envelope.CAMERA_ON_PIN and bad.pins == (1,)
    assert envelope.check(problem, truth, np.zeros((2, 2)), 1.0) is None
    for robust in (False, True):
        sol = core.solve(points, targets, start, directions=directions, robust=robust)
        nearest = np.linalg.norm(PHOTO_POINTS - np.asarray(sol.camera.position), axis=1).min()
        assert nearest > 0.1 or (sol.degenerate is not None and not sol.converged)


def test_core_diagnose_takes_lines_and_their_weights():
    params = inspect.signature(core.diagnose).parameters
    assert list(params) == ["points", "targets", "camera", "weights", "lock", "solve_principal_point", "edges",
                            "directions", "edge_weights", "direction_weights"]  # fmt: skip
    points, targets, directions, truth, _ = stray_segment_scene(None)
    found = core.diagnose(points, targets, truth, weights=[0.0, 0.0], directions=directions,
                          direction_weights=np.ones(6))  # fmt: skip
    assert "position_unconstrained" in [w.code for w in found]
    found = core.diagnose(points, targets, truth, weights=[0.0, 0.0], lock=("position",), directions=directions)
    assert "position_unconstrained" not in [w.code for w in found]


@pytest.mark.parametrize("tilt", [0.0, 0.03, 0.3])
def test_without_robust_a_stray_segment_ends_at_an_optimum_or_says_it_stalled_fast(tilt):
    """The stray segment's large residual shrinks as the camera backs away with an ever longer lens:
    Gauss-Newton creeps out a few % a step for hundreds of iterations. The solve must end at a
    stationary point (converged) or stop early and say it stalled (not converged), never run its
    100 iterations for nothing."""
    points, targets, directions, truth, start = stray_segment_scene(tilt)
    sol = core.solve(points, targets, start, directions=directions)
    assert sol.iterations < 100  # both starts together
    if sol.converged:
        J, r, _ = core.lines.stacked_system(sol.problem, sol.camera)
        g = J[:, list(sol.problem.free)].T @ r
        assert np.abs(g).max() < 1e-6 * np.linalg.norm(J) * np.linalg.norm(r)
    else:
        assert "stalled" in sol.message and "backed away" in sol.message
    if not sol.converged:  # the run-off is real: from where it stopped, the fit still improves farther out
        on = core.solve(points, targets, sol.camera, directions=directions, restart=False)
        assert on.rms < sol.rms and on.camera.focal > sol.camera.focal and "stalled" in on.message


def test_distant_cameras_with_long_lenses_and_lines_still_converge():
    rng = np.random.default_rng(1)
    for distance, focal in [(30.0, 3000.0), (100.0, 10000.0), (400.0, 40000.0)]:
        points, targets, directions, truth, start = stray_segment_scene(None)
        axis = np.subtract(truth.position, (1.0, 1.0, 0.8))
        eye = (1.0, 1.0, 0.8) + axis / np.linalg.norm(axis) * distance
        far = camera_at(eye, target=(1.0, 1.0, 0.8), focal=focal)
        segs = project_segments(far, BOX_SEGMENTS_3D) + rng.normal(scale=0.3, size=(6, 2, 2))
        for restart in (True, False):
            sol = core.solve(points, far.project(points), start, directions=(directions[0], segs), restart=restart)
            assert sol.converged and sol.degenerate is None and sol.rms < 0.5


def test_a_camera_on_a_point_pin_is_refused_without_lines_too(rng):
    from synthetic import random_scene

    points, truth = random_scene(rng, 12)
    weights = np.ones(12)
    weights[0] = 0.0  # a pin left out does not count, and is not named
    problem = make_problem(points, truth.project(points), weights)
    bad = envelope.check(problem, truth.replace(position=tuple(points[5] + 1e-9)), np.zeros((12, 2)), 1.0)
    assert bad is not None and bad.code == envelope.CAMERA_ON_PIN and bad.pins == (5,)
    assert envelope.check(problem, truth.replace(position=tuple(points[0])), np.zeros((12, 2)), 1.0) is None
    assert envelope.check(problem, truth, np.zeros((12, 2)), 1.0) is None
