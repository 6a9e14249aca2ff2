"""core.solve with edge and direction pins, alone and mixed with point pins (issue 12)."""

import math

import numpy as np
import pytest
from lines_scenes import (
    PHOTO_DIRS,
    PHOTO_POINTS,
    PHOTO_SEGMENTS_3D,
    axis_segments,
    camera_at,
    project_segments,
    random_edges,
)

import core
from core import quaternion
from core.diagnostics import FOCAL_UNDETERMINED, PARALLEL_LINES, POSITION_UNCONSTRAINED
from core.distortion import Distortion
from synthetic import look_at, perturbed, random_scene
from synthetic import pose_errors as errors

NONE = (np.zeros((0, 3)), np.zeros((0, 2)))


def test_edge_pins_alone_from_nothing(rng):
    for _ in range(5):
        _, truth = random_scene(rng, 1)
        ends, lines = random_edges(rng, 12)
        sol = core.solve(*NONE, core.Camera(1000.0, truth.principal_point), edges=(ends, lines(truth)))
        assert sol.converged and sol.rms < 1e-8 and max(errors(sol.camera, truth)) < 1e-9
        assert sol.edge_residuals.shape == (12, 2) and sol.direction_residuals.shape == (0, 2)
        assert np.abs(sol.edge_residuals).max() < 1e-8 and sol.residuals.shape == (0, 2)
        assert not sol.warnings


def test_points_and_edges_noisy_reach_the_optimum(rng):
    """Mixed, with noise: the solve from nothing ends where the solve from the truth ends, at a
    stationary point of the stacked cost."""
    for _ in range(5):
        points, truth = random_scene(rng, 10)
        ends, lines = random_edges(rng, 30)
        targets = truth.project(points) + rng.normal(scale=0.5, size=(10, 2))
        L = lines(truth) + rng.normal(scale=0.5, size=(30, 2, 2))
        sol = core.solve(points, targets, core.Camera(800.0, truth.principal_point), edges=(ends, L))
        ref = core.solve(points, targets, truth, edges=(ends, L), restart=False)
        assert sol.converged and ref.converged
        assert sol.rms == pytest.approx(ref.rms, rel=1e-8)
        assert max(errors(sol.camera, truth)) < 0.03
        J, r, _ = core.lines.stacked_system(sol.problem, sol.camera)
        g = J[:, list(sol.problem.free)].T @ r
        assert np.abs(g).max() < 1e-6 * np.linalg.norm(J) * np.linalg.norm(r)
        e = np.hypot(*sol.residuals.T) ** 2
        assert sol.rms == pytest.approx(math.sqrt((e.sum() + (sol.edge_residuals**2).sum()) / 40))


def test_photo_only_workflow():
    truth = camera_at((6.0, -8.0, 3.0))
    segs = project_segments(truth, PHOTO_SEGMENTS_3D)
    for start in (
        core.Camera(800.0, truth.principal_point),
        core.Camera(3000.0, truth.principal_point, position=(0, 0, 5)),
    ):
        sol = core.solve(PHOTO_POINTS, truth.project(PHOTO_POINTS), start, directions=(PHOTO_DIRS, segs))
        assert sol.converged and max(errors(sol.camera, truth)) < 1e-9 and not sol.warnings
        assert sol.direction_residuals.shape == (6, 2)
    # the segments a few pixels off, as a user draws them: still the upright camera
    noisy = segs + np.random.default_rng(3).normal(scale=1.0, size=segs.shape)
    sol = core.solve(PHOTO_POINTS, truth.project(PHOTO_POINTS), core.Camera(800.0, truth.principal_point),
                     directions=(PHOTO_DIRS, noisy))  # fmt: skip
    f, d, angle = errors(sol.camera, truth)
    assert f < 0.15 and d < 0.15 and angle < 0.03  # two segments a direction: little redundancy


def test_directions_alone_keep_the_position_and_say_so():
    truth = camera_at((6.0, -8.0, 3.0))
    segs = project_segments(truth, PHOTO_SEGMENTS_3D)
    start = core.Camera(900.0, truth.principal_point, quaternion.multiply(quaternion.exp_map((0.1, 0.2, 0.0)),
                        truth.rotation), position=(1.0, 2.0, 3.0))  # fmt: skip
    sol = core.solve(*NONE, start, directions=(PHOTO_DIRS, segs))
    assert sol.converged and np.allclose(sol.camera.position, start.position, atol=1e-8)
    assert sol.camera.focal == pytest.approx(truth.focal, rel=1e-9)
    assert quaternion.angle_between(sol.camera.rotation, truth.rotation) < 1e-9
    assert [w.code for w in sol.warnings] == [POSITION_UNCONSTRAINED]
    assert sol.sigma is not None and np.isinf(sol.sigma.position).all() and 0 <= sol.sigma.focal < 1e-6


def test_three_directions_two_segments_each_principal_point_free_is_guarded(rng):
    """Exactly determined: the closed form starts it, the focal stays positive and finite."""
    for _ in range(5):
        eye = np.array([rng.uniform(5, 9), rng.uniform(-9, -5), rng.uniform(2, 6)])
        truth = camera_at(eye, focal=rng.uniform(600, 2000))
        dirs, segs = axis_segments(rng, 2, box=1.5)
        px = project_segments(truth, segs)
        for start_focal in (20.0, 1e5):
            start = core.Camera(start_focal, (600.0, 400.0), position=tuple(truth.position))
            sol = core.solve(*NONE, start, directions=(dirs, px), solve_principal_point=True)
            assert sol.converged and math.isfinite(sol.camera.focal) and sol.camera.focal > 0
            assert sol.camera.focal == pytest.approx(truth.focal, rel=1e-6)
            assert np.allclose(sol.camera.principal_point, truth.principal_point, atol=1e-3)


def test_directions_that_leave_the_focal_undetermined_are_reported():
    truth = camera_at((8.0, -6.0, 0.5), target=(1.0, 1.5, 0.5))  # level: Z parallel in the image
    segs = project_segments(truth, PHOTO_SEGMENTS_3D)
    only_x_and_z = [0, 1, 4, 5]
    start = truth.replace(focal=700.0)
    sol = core.solve(*NONE, start, directions=(PHOTO_DIRS[only_x_and_z], segs[only_x_and_z]), restart=False)
    codes = [w.code for w in sol.warnings]
    assert PARALLEL_LINES in codes and FOCAL_UNDETERMINED in codes and POSITION_UNCONSTRAINED in codes
    assert math.isfinite(sol.camera.focal) and sol.camera.focal > 0
    # with all three directions, the focal comes from X and Y: only the parallel verticals are named
    sol = core.solve(PHOTO_POINTS, truth.project(PHOTO_POINTS), start, directions=(PHOTO_DIRS, segs))
    assert [w.code for w in sol.warnings] == [PARALLEL_LINES] and max(errors(sol.camera, truth)) < 1e-8


def test_weights_locks_and_stiffness(rng):
    points, truth = random_scene(rng, 3)
    ends, lines = random_edges(rng, 8)
    L = lines(truth)
    L[0] += 40.0  # a wrong line, weighted 0
    w = np.ones(8)
    w[0] = 0.0
    sol = core.solve(points, truth.project(points), truth.replace(focal=1100.0), edges=(ends, L), edge_weights=w)
    assert max(errors(sol.camera, truth)) < 1e-9 and abs(sol.edge_residuals[0]).max() > 1.0
    sol = core.solve(points, truth.project(points), truth.replace(focal=1100.0), edges=(ends, L), lock="focal",
                     edge_weights=w)  # fmt: skip
    assert sol.camera.focal == 1100.0 and sol.converged
    stiff = core.solve(points, truth.project(points), truth.replace(focal=1100.0), edges=(ends, L), edge_weights=w,
                       stiffness={"focal": 1e6}, restart=False, max_iterations=1)  # fmt: skip
    assert abs(stiff.camera.focal - 1100.0) < abs(sol.camera.focal - truth.focal)
    # direction weights scale rows: a wrong segment weighted 0 is ignored
    dirs, segs = axis_segments(rng, 3)
    px = project_segments(truth, segs)
    px[0, 1] += 30.0
    wd = np.ones(9)
    wd[0] = 0.0
    sol = core.solve(points, truth.project(points), truth.replace(focal=1100.0), directions=(dirs, px),
                     direction_weights=wd)  # fmt: skip
    assert max(errors(sol.camera, truth)) < 1e-8


def test_through_a_lens(rng):
    lens = Distortion("POLYNOMIAL", (-0.1, 0.03, 0.0))
    truth = camera_at((7.0, -5.0, 3.0), focal=900.0).replace(distortion=lens)
    points = rng.uniform(-2, 2, (6, 3))
    ends = rng.uniform(-2, 2, (10, 2, 3))
    lines = project_segments(truth, ends)  # the endpoints themselves, through the lens
    dirs, segs = axis_segments(rng, 3)
    px = project_segments(truth, segs)
    start = perturbed(rng, truth, 3.0, 0.05, 0.05, 9.0)
    sol = core.solve(points, truth.project(points), start, edges=(ends, lines), directions=(dirs, px))
    assert sol.converged and max(errors(sol.camera, truth)) < 1e-6 and sol.camera.distortion == lens
    sol = core.solve(points, truth.project(points), start.replace(distortion=lens.with_values({"k1": 0.0})),
                     edges=(ends, lines), directions=(dirs, px), solve_distortion=("k1",))  # fmt: skip
    assert sol.camera.distortion.coefficients[0] == pytest.approx(-0.1, abs=1e-3)


def test_warm_steps_move_little(rng):
    points, truth = random_scene(rng, 4)
    ends, lines = random_edges(rng, 10)
    L = lines(truth)
    L[3] += (2.0, -1.0)
    sol = core.solve(points, truth.project(points), truth, edges=(ends, L), restart=False)
    assert sol.converged and sol.start == "given" and max(errors(sol.camera, truth)) < 0.05


def test_bad_line_input_is_refused():
    cam = core.Camera(1000.0)
    seg = np.array([[[0.0, 0.0], [1.0, 1.0]]] * 6)
    with pytest.raises(ValueError, match="perspective"):
        core.solve(*NONE, cam.replace(projection="orthographic"), edges=(np.zeros((6, 2, 3)), seg))
    with pytest.raises(ValueError, match="segments"):
        core.solve(*NONE, cam, directions=(np.eye(3), np.zeros((2, 2, 2))))
    with pytest.raises(ValueError, match="differ"):
        core.solve(*NONE, cam, directions=(np.eye(3), np.zeros((3, 2, 2))))
    with pytest.raises(ValueError, match="finite"):
        core.solve(*NONE, cam, edges=(np.full((1, 2, 3), np.nan), seg[:1]))
    with pytest.raises(ValueError, match="nothing counts"):
        core.solve(*NONE, cam, directions=(np.eye(3), seg[:3]), direction_weights=np.zeros(3))


def test_robust_finds_bad_lines_and_points(rng):
    for _ in range(3):
        points, truth = random_scene(rng, 10)
        ends, lines = random_edges(rng, 60, slide=0.0)
        L = lines(truth)
        longest = np.argsort(-np.hypot(*(L[:, 1] - L[:, 0]).T))[:30]  # short segments give poor lines
        ends, L = ends[longest], L[longest] + rng.normal(scale=0.3, size=(30, 2, 2))
        bad = rng.choice(30, 6, replace=False)
        d = L[bad, 1] - L[bad, 0]
        across = np.stack([-d[:, 1], d[:, 0]], axis=1) / np.hypot(*d.T)[:, None]
        L[bad, 1] += across * rng.choice([-1.0, 1.0], size=(6, 1)) * rng.uniform(25.0, 60.0, size=(6, 1))
        T = truth.project(points) + rng.normal(scale=0.3, size=(10, 2))
        T[0] += 50.0
        dirs, segs = axis_segments(rng, 4)
        px = project_segments(truth, segs) + rng.normal(scale=0.3, size=(12, 2, 2))
        d = px[5, 1] - px[5, 0]
        px[5, 0] += 60.0 * np.array([-d[1], d[0]]) / np.hypot(*d)  # one end 60 px across: not along its axis
        sol = core.solve(points, T, core.Camera(1000.0, truth.principal_point), edges=(ends, L),
                         directions=(dirs, px), robust=True)  # fmt: skip
        assert sol.converged and [w.code for w in sol.outliers] == ["outliers"]
        assert set(np.flatnonzero(~sol.edge_inliers)) == set(bad)
        assert list(np.flatnonzero(~sol.inliers)) == [0] and list(np.flatnonzero(~sol.direction_inliers)) == [5]
        assert max(errors(sol.camera, truth)) < 0.01
        clean = core.solve(points[1:], T[1:], truth, edges=(ends[sol.edge_inliers], L[sol.edge_inliers]),
                           directions=(dirs[sol.direction_inliers], px[sol.direction_inliers]))  # fmt: skip
        assert sol.rms == pytest.approx(clean.rms, rel=1e-6)


def test_robust_on_clean_lines_changes_nothing(rng):
    points, truth = random_scene(rng, 6)
    ends, lines = random_edges(rng, 10)
    sol = core.solve(points, truth.project(points), truth.replace(focal=1000.0), edges=(ends, lines(truth)),
                     robust=True)  # fmt: skip
    assert sol.edge_inliers.all() and sol.inliers.all() and not sol.outliers and max(errors(sol.camera, truth)) < 1e-9


def test_sigma_with_lines_matches_the_scatter_of_noisy_solves(rng):
    """The standard deviations from (J^T J)^-1 and the residuals over every kind of pin are those
    of the solved parameters across noise draws (within the sampling error of 60 draws)."""
    points, truth = random_scene(rng, 4)
    ends = random_edges(rng, 15)[0]
    dirs, segs = axis_segments(rng, 3)
    # the image lines through the projected endpoints themselves: noise alike on every residual
    clean_L, clean_S, clean_T = project_segments(truth, ends), project_segments(truth, segs), truth.project(points)
    focals, xs, sds = [], [], []
    for _ in range(60):
        sol = core.solve(points, clean_T + rng.normal(scale=0.5, size=clean_T.shape), truth,
                         edges=(ends, clean_L + rng.normal(scale=0.5, size=clean_L.shape)),
                         directions=(dirs, clean_S + rng.normal(scale=0.5, size=clean_S.shape)),
                         restart=False)  # fmt: skip
        focals.append(sol.camera.focal)
        xs.append(sol.camera.position[0])
        sds.append((sol.sigma.focal, sol.sigma.position[0]))
    sd_f, sd_x = np.median(sds, axis=0)
    assert 0.7 < np.std(focals) / sd_f < 1.4
    assert 0.7 < np.std(xs) / sd_x < 1.4
    assert sol.sigma.dof == 2 * 4 + 2 * 15 + 9 - 7


def test_lines_with_a_focal_prior(rng):
    """Directions that leave the focal undetermined, and a focal prior: the prior holds it (no
    focal_undetermined); a prior far from what the lines say is reported."""
    truth = camera_at((8.0, -6.0, 0.5), target=(1.0, 1.5, 0.5))  # level: Z parallel in the image
    segs = project_segments(truth, PHOTO_SEGMENTS_3D)
    x_and_z = [0, 1, 4, 5]
    start = truth.replace(focal=900.0)
    sol = core.solve(*NONE, start, directions=(PHOTO_DIRS[x_and_z], segs[x_and_z]), priors={"focal": (1000.0, 5.0)},
                     restart=False)  # fmt: skip
    codes = [w.code for w in sol.warnings]
    assert FOCAL_UNDETERMINED not in codes and sol.camera.focal == pytest.approx(1000.0, rel=1e-6)
    # edge pins fix the focal firmly (directions fix it only weakly in pixels): a far prior is named
    _, truth = random_scene(rng, 1)
    ends, lines = random_edges(rng, 20)
    sol = core.solve(*NONE, truth, edges=(ends, lines(truth)), priors={"focal": (1500.0, 20.0)})
    assert "focal_prior_disagrees" in [w.code for w in sol.warnings]


def test_diagnose_before_a_solve_with_lines():
    truth = camera_at((8.0, -6.0, 0.5), target=(1.0, 1.5, 0.5))
    segs = project_segments(truth, PHOTO_SEGMENTS_3D)
    codes = [w.code for w in core.diagnose(*NONE, truth, directions=(PHOTO_DIRS, segs))]
    assert codes == [POSITION_UNCONSTRAINED, PARALLEL_LINES]
    codes = [w.code for w in core.diagnose(PHOTO_POINTS, truth.project(PHOTO_POINTS), truth,
                                           directions=(PHOTO_DIRS, segs))]  # fmt: skip
    assert codes == [PARALLEL_LINES]
    assert core.diagnose(PHOTO_POINTS, truth.project(PHOTO_POINTS), truth)[0].code == "too_few_points"


@pytest.mark.parametrize("seed", range(12))
def test_edge_pins_take_the_pinhole_path_to_the_general_paths_optimum(seed):
    # Edge pins through a pinhole are rows of core.refine's one product (an endpoint's row is its (u, v)
    # rows on its line's normal): the same iterates as core.newton's general path, to round-off.
    from core import newton
    from core.problem import make_problem
    from core.refine import refine, takes_problem

    rng = np.random.default_rng(seed)
    eye = np.array([7.0, -6.0, 3.0]) + rng.normal(size=3)
    cam = core.Camera(rng.uniform(900.0, 1600.0), (640.0, 360.0), look_at(eye, (0.0, 0.0, 0.5)), eye)
    m, k = int(rng.integers(0, 8)), int(rng.integers(3, 30))
    P = rng.uniform(-2.0, 2.0, (m, 3))
    ends = rng.uniform(-2.0, 2.0, (k, 2, 3))
    lines = cam.project(ends.reshape(-1, 3)).reshape(k, 2, 2) + rng.normal(scale=0.5, size=(k, 2, 2))
    kw = dict(edges=(ends, lines), lock=(("focal",), (), ("rotation",))[seed % 3], solve_principal_point=seed % 4 == 1)
    if m:
        kw["weights"] = rng.uniform(0.2, 2.0, m) if seed % 2 else None
    if seed % 5 == 2:
        kw["edge_weights"] = np.r_[0.0, rng.uniform(0.2, 2.0, k - 1)]  # one left out
    targets = cam.project(P) + rng.normal(scale=0.5, size=(m, 2)) if m else np.zeros((0, 2))
    start = cam.replace(focal=cam.focal * 1.03, position=eye + rng.normal(scale=0.1, size=3))
    fast = refine(make_problem(P, targets, **kw), start)
    problem = make_problem(P, targets, **kw)
    assert takes_problem(problem, start)
    general = newton.refine_general(problem, start)
    assert fast.converged and general.converged and fast.iterations == general.iterations
    assert fast.camera.focal == pytest.approx(general.camera.focal, rel=1e-9)
    assert np.allclose(fast.camera.position, general.camera.position, rtol=0, atol=1e-9 * np.linalg.norm(eye))
    assert np.allclose(fast.edge_residuals, general.edge_residuals, rtol=0, atol=1e-6)
    assert np.allclose(fast.residuals, general.residuals, rtol=0, atol=1e-6)
    assert fast.rms == pytest.approx(general.rms, rel=1e-6, abs=1e-9)
    assert fast.direction_residuals.shape == (0, 2)


@pytest.mark.parametrize("seed", [1, 17, 53, 65, 135, 221, 253])
def test_few_edge_pins_take_the_general_paths_steps_where_the_system_is_singular(seed):
    # Two or three edge pins and at most a point (fewer rows than unknowns, or barely more): J^T J is
    # singular, so after a failed step the minimum-norm steps come from the SVD of J_s (core.damped), which
    # must be this evaluation's (a new array each time), not a later one's. (Seeds where it was not: the
    # fast path stopped at 117-377 px, "converged", where the general path fits exactly.)
    from core import newton
    from core.problem import make_problem
    from core.refine import refine, takes_problem

    rng = np.random.default_rng(seed)
    eye = np.array([7.0, -6.0, 3.0]) + rng.normal(size=3)
    cam = core.Camera(float(rng.uniform(900, 1600)), (640.0, 360.0), look_at(eye, (0.0, 0.0, 0.5)), eye)
    m, k = int(rng.integers(0, 4)), int(rng.integers(2, 8))
    P = rng.uniform(-2.0, 2.0, (m, 3))
    ends = rng.uniform(-2.0, 2.0, (k, 2, 3))
    lines = cam.project(ends.reshape(-1, 3)).reshape(k, 2, 2) + rng.normal(scale=5.0, size=(k, 2, 2))
    start = cam.replace(focal=cam.focal * rng.uniform(0.6, 1.6), position=eye + rng.normal(scale=1.5, size=3))
    targets = cam.project(P) if m else np.zeros((0, 2))
    problem = make_problem(P, targets, edges=(ends, lines))
    assert takes_problem(problem, start)
    fast = refine(problem, start)
    general = newton.refine_general(make_problem(P, targets, edges=(ends, lines)), start)
    assert (fast.converged, fast.iterations) == (general.converged, general.iterations)
    assert fast.rms == pytest.approx(general.rms, rel=1e-6, abs=1e-6)
    assert fast.camera.focal == pytest.approx(general.camera.focal, rel=1e-6)
