"""core.solve_views: many views, one lens, one joint least-squares problem.

On truth nobody here wrote: Zhang's five views and calib1's seven (their published calibrations),
each optimum checked against scipy's least_squares on residuals written here independently of
core (OpenCV's / Bouguet's formulas); and a synthetic shot against per-frame core.solve.
"""

import math

import numpy as np
import pytest

import core
from core import quaternion
from core.distortion import Distortion
from tests import realdata
from tests.synthetic import glitching_shot, jitter, look_at

# Independent residuals (OpenCV's formulas, Rodrigues' rotation vectors), for the optimum checks.


def _rotvec(R):
    """The rotation vector of R (angle times unit axis; the rotations here are far from a half turn)."""
    angle = math.acos(max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0)))
    if angle < 1e-12:
        return np.zeros(3)
    skew = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return skew * (angle / (2.0 * math.sin(angle)))


def _rodrigues(rv):
    """R of a rotation vector (Rodrigues' formula), in plain arithmetic so that a complex step
    differentiates it exactly."""
    theta = np.sqrt(rv @ rv)
    K = np.array([[0, -rv[2], rv[1]], [rv[2], 0, -rv[0]], [-rv[1], rv[0], 0]])
    return np.eye(3) + np.sin(theta) / theta * K + (1 - np.cos(theta)) / (theta * theta) * (K @ K)


def _independent_residuals(params, objects, images, n_shared, aspect, lens):
    """Pixels minus targets of every view: params = (f, cx, cy, coefficients..., then per view
    rotation vector and t with X_cam = R X + t). lens(x, y, coefficients) -> (xd, yd)."""
    f, cx, cy = params[:3]
    coefficients = params[3:n_shared]
    out = []
    for i, (X, uv) in enumerate(zip(objects, images, strict=True)):
        rv, t = params[n_shared + 6 * i : n_shared + 6 * i + 3], params[n_shared + 6 * i + 3 : n_shared + 6 * i + 6]
        Xc = X @ _rodrigues(rv).T + t
        x, y = Xc[:, 0] / Xc[:, 2], Xc[:, 1] / Xc[:, 2]
        xd, yd = lens(x, y, coefficients)
        out.append(np.column_stack([f * xd + cx, aspect * f * yd + cy]) - uv)
    return np.concatenate(out).ravel()


def _radial(x, y, k):
    """Zhang's (and OpenCV's) radial model: (x, y) (1 + k1 r^2 + k2 r^4)."""
    r2 = x * x + y * y
    g = 1.0 + k[0] * r2 + k[1] * r2 * r2
    return x * g, y * g


def _brown_opencv(x, y, k):
    """Bouguet's / OpenCV's k1, k2, p1, p2 (y down):
    (x g + 2 p1 x y + p2 (r^2 + 2 x^2), y g + p1 (r^2 + 2 y^2) + 2 p2 x y)."""
    k1, k2, p1, p2 = k
    r2 = x * x + y * y
    g = 1.0 + k1 * r2 + k2 * r2 * r2
    return x * g + 2 * p1 * x * y + p2 * (r2 + 2 * x * x), y * g + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y


def _params(cameras, coefficients):
    c = cameras[0]
    out = [c.focal, *c.principal_point, *coefficients]
    for cam in cameras:
        R = cam.rotation_matrix
        out += [*_rotvec(R), *(-R @ np.asarray(cam.position))]
    return np.array(out)


def _least_squares_optimum(start, objects, images, n_shared, aspect, lens):
    args = (objects, images, n_shared, aspect, lens)
    try:  # scipy is a bench peer: where it is installed, MINPACK's LM first
        from scipy.optimize import least_squares
    except ImportError:
        x = np.asarray(start, dtype=float)
    else:
        x = least_squares(_independent_residuals, start, args=args, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15,
                          max_nfev=20000).x  # fmt: skip
    # MINPACK stops on a small damped step, ~1e-6 short along the weakest direction (k2 here):
    # Gauss-Newton steps finish it (or, without scipy, find the optimum from the start given), by
    # least squares (no normal equations) on the Jacobian from complex steps (exact to round-off,
    # unlike differences, whose error shifts a weak optimum).
    for _ in range(12):  # linear convergence along the weak direction: a factor of ~5 per step
        r = _independent_residuals(x, *args)
        J = np.empty((len(r), len(x)))
        for j in range(len(x)):
            e = np.zeros(len(x), complex)
            e[j] = 1e-30j
            J[:, j] = _independent_residuals(x + e, *args).imag / 1e-30
        scale = np.sqrt((J * J).sum(axis=0))  # unit columns: lstsq's cut-off must not drop a weak direction
        x = x + np.linalg.lstsq(J / scale, -r, rcond=None)[0] / scale
    return x


def _pose(cam):
    R = cam.rotation_matrix
    return R, -R @ np.asarray(cam.position)


def _check_optimum(ours, theirs, n_shared, F):
    """Every parameter equal to 1e-6 relative: the shared ones each to its own size, a view's
    rotation vector and translation each to its norm."""
    for j in range(n_shared):
        assert abs(ours[j] - theirs[j]) <= 1e-6 * abs(theirs[j]), (j, ours[j], theirs[j])
    for i in range(F):
        for part in (slice(0, 3), slice(3, 6)):
            a = ours[n_shared + 6 * i :][part]
            b = theirs[n_shared + 6 * i :][part]
            assert np.linalg.norm(a - b) <= 1e-6 * np.linalg.norm(b), (i, a, b)


# Zhang's five views.


def _zhang_solution():
    model, images, published, poses = realdata.zhang_raw()
    lens = Distortion("POLYNOMIAL", (0.0, 0.0, 0.0))
    starts = [core.initialize(model, uv, (320.0, 240.0)).replace(distortion=lens) for uv in images]
    sol = core.solve_views(
        [model] * 5, images, starts, shared=("focal", "principal_point", "distortion"), solve_distortion=("k1", "k2"),
        solve_principal_point=True,
    )  # fmt: skip
    return sol, starts, model, images, published, poses


def test_zhang_five_views_reach_the_published_calibration():
    sol, _, _, _, published, poses = _zhang_solution()
    assert sol.converged, sol.message
    cam = sol.cameras[0]
    assert all(c.focal == cam.focal and c.principal_point == cam.principal_point for c in sol.cameras)
    assert abs(cam.focal - 832.5) <= 1e-3 * 832.5
    k1, k2, k3 = cam.distortion.coefficients
    assert k3 == 0.0
    assert abs(k1 - published["k1"]) <= 0.05 * abs(published["k1"])
    assert abs(k2 - published["k2"]) <= 0.05 * abs(published["k2"])
    for c, (R, t) in zip(sol.cameras, poses, strict=True):
        angle = math.degrees(quaternion.angle_between(c.rotation, quaternion.from_matrix(R)))
        assert angle <= 0.1
        Rs, ts = _pose(c)
        assert np.linalg.norm(ts - t) <= 0.01 * np.linalg.norm(t)
    # without skew the fit is OpenCV's (SOURCE.md: rms 0.33689 px per point), a hair above Zhang's 0.3364
    assert sol.rms == pytest.approx(0.3369, abs=2e-4)
    assert sol.rms_views.shape == (5,)
    assert set(sol.sigma) == {"focal", "principal_point", "distortion"}
    assert 0.0 < sol.sigma["focal"] < 5.0


def test_zhang_five_views_are_the_joint_least_squares_optimum():
    sol, starts, model, images, _, _ = _zhang_solution()
    start = _params(starts, (0.0, 0.0))
    theirs = _least_squares_optimum(start, [model] * 5, images, 5, 1.0, _radial)
    ours = _params(sol.cameras, sol.cameras[0].distortion.coefficients[:2])
    _check_optimum(ours, theirs, 5, 5)


# calib1's seven views (Bouguet's toolbox reference, non-square pixels).

CALIB1_ASPECT = 0.9958


def _calib1_solution():
    objects, pixels, reference, poses, (w, h) = realdata.calib1_raw()
    lens = Distortion("BROWN", (0.0,) * 6)
    centre = ((w - 1) / 2, (h - 1) / 2)
    starts = [core.initialize(o, uv, centre, aspect=CALIB1_ASPECT).replace(distortion=lens)
              for o, uv in zip(objects, pixels, strict=True)]  # fmt: skip
    sol = core.solve_views(
        objects, pixels, starts, shared=("focal", "principal_point", "distortion"),
        solve_distortion=("k1", "k2", "p1", "p2"), solve_principal_point=True,
    )  # fmt: skip
    return sol, starts, objects, pixels, reference, poses


def _opencv_tangential(cam):
    """core's BROWN (libmv's, in core's y-down frame) p1, p2 as OpenCV's / Bouguet's: libmv's p1
    is OpenCV's p2, and its p2 acts with the other sign on a y-down image (core.distortion)."""
    k1, k2, _, _, p1, p2 = cam.distortion.coefficients
    return k1, k2, -p2, p1


def test_calib1_seven_views_reach_the_toolbox_calibration():
    sol, _, _, _, ref, poses = _calib1_solution()
    assert sol.converged, sol.message
    cam = sol.cameras[0]
    assert cam.aspect == CALIB1_ASPECT
    # OpenCV's own regression tolerances for this file: 0.1 on fx, fy, cx, cy, distortion and t,
    # 0.05 on R (max-norm)
    fx, fy = cam.focal, cam.focal * cam.aspect
    for ours, theirs in zip((fx, fy, *cam.principal_point), (ref["fx"], ref["fy"], ref["cx"], ref["cy"]), strict=True):
        assert abs(ours - theirs) <= 0.1
    k1, k2, p1, p2 = _opencv_tangential(cam)
    for ours, theirs in zip((k1, k2, p1, p2), (ref["k1"], ref["k2"], ref["p1"], ref["p2"]), strict=True):
        assert abs(ours - theirs) <= 0.01 * max(abs(theirs), 0.01) + 1e-3
    for c, (R, t) in zip(sol.cameras, poses, strict=True):
        Rs, ts = _pose(c)
        assert np.abs(Rs - R).max() <= 0.05
        assert np.abs(ts - t).max() <= 0.1
    # Bouguet's err = [0.10179 0.09492] per axis; OpenCV's rms 0.13889 px per point
    assert sol.rms == pytest.approx(0.13889, abs=2e-4)


def test_calib1_seven_views_are_the_joint_least_squares_optimum():
    sol, starts, objects, pixels, _, _ = _calib1_solution()
    start = _params(starts, (0.0, 0.0, 0.0, 0.0))
    theirs = _least_squares_optimum(start, objects, pixels, 7, CALIB1_ASPECT, _brown_opencv)
    ours = _params(sol.cameras, _opencv_tangential(sol.cameras[0]))
    _check_optimum(ours, theirs, 7, 7)


# A synthetic shot: one fixed lens, noisy tracks, three glitching.

FOCAL = 1500.0


def test_fixed_lens_shot_beats_per_frame_on_focal_jitter_and_finds_glitches(rng):
    points, targets, truth, glitches = glitching_shot(rng, FOCAL)
    start = truth[0].replace(focal=1300.0, position=np.asarray(truth[0].position) * 1.1)
    per_frame, cam = [], start
    for T in targets:  # the paper's animation: each frame solved on its own, warm from the last
        cam = core.solve(points, T, cam, robust=True, restart=False).camera
        per_frame.append(cam)
    focal_error_per_frame = float(np.median([abs(c.focal - FOCAL) for c in per_frame]))
    fixed = core.solve_views([points] * len(targets), targets, per_frame, shared=("focal",), smoothing=1.0,
                             robust=True)  # fmt: skip
    assert fixed.converged, fixed.message
    focal_error = abs(fixed.cameras[0].focal - FOCAL)
    assert all(c.focal == fixed.cameras[0].focal for c in fixed.cameras)
    assert focal_error * 5.0 <= focal_error_per_frame, (focal_error, focal_error_per_frame)
    assert jitter(fixed.cameras) * 3.0 <= jitter(per_frame), (jitter(fixed.cameras), jitter(per_frame))
    # every glitch is found, and nothing else
    found = {i: sorted(np.flatnonzero(~inl).tolist()) for i, inl in enumerate(fixed.inliers) if not inl.all()}
    assert found == {i: sorted(t) for i, t in glitches.items()}
    assert any(w.code == "outliers" for w in fixed.warnings)
    assert fixed.rms < 0.8


# The joint problem itself: what it reduces to, what it holds, what it refuses.


def _views(rng, frames, sizes=None, focal=1200.0, lens=None, noise=0.3):
    points, targets, cameras = [], [], []
    for i in range(frames):
        m = 20 if sizes is None else sizes[i]
        P = rng.uniform(-1.0, 1.0, (m, 3)) * (2.0, 2.0, 1.0)
        eye = np.array([8.0 * math.cos(0.05 * i), 8.0 * math.sin(0.05 * i), 3.0])
        cam = core.Camera(focal, (640.0, 360.0), look_at(eye, (0.0, 0.0, 0.0)), eye, distortion=lens)
        points.append(P)
        targets.append(cam.project(P) + rng.normal(0.0, noise, (m, 2)))
        cameras.append(cam)
    return points, targets, cameras


def _nudged(cam, rng, focal=1.03):
    q = quaternion.multiply(quaternion.exp_map(rng.normal(size=3) * 0.01), cam.rotation)
    position = np.asarray(cam.position) + rng.normal(size=3) * 0.1
    return cam.replace(focal=cam.focal * focal, rotation=q, position=position)


def test_nothing_shared_is_each_view_solved_alone(rng):
    points, targets, truth = _views(rng, 6, sizes=[7, 20, 12, 30, 9, 15])
    starts = [_nudged(c, rng) for c in truth]
    joint = core.solve_views(points, targets, starts, shared=())
    assert joint.converged
    for P, T, s, c in zip(points, targets, starts, joint.cameras, strict=True):
        alone = core.solve(P, T, s, restart=False).camera
        assert c.focal == pytest.approx(alone.focal, rel=1e-7)
        np.testing.assert_allclose(c.position, alone.position, rtol=1e-7, atol=1e-9)
        assert quaternion.angle_between(c.rotation, alone.rotation) < 1e-8
    assert [len(r) for r in joint.residuals] == [7, 20, 12, 30, 9, 15]
    assert joint.sigma is None  # nothing shared


def test_shared_focal_with_distortion_recovers_the_lens(rng):
    lens = Distortion("POLYNOMIAL", (-0.08, 0.0, 0.0))
    points, targets, truth = _views(rng, 40, lens=lens, noise=0.0)
    starts = [_nudged(c, rng).replace(distortion=Distortion("POLYNOMIAL", (0.0, 0.0, 0.0))) for c in truth]
    sol = core.solve_views(points, targets, starts, solve_distortion=("k1",))
    assert sol.converged
    assert sol.cameras[0].focal == pytest.approx(1200.0, rel=1e-9)
    assert sol.cameras[0].distortion.coefficients[0] == pytest.approx(-0.08, rel=1e-8)
    assert sol.rms < 1e-6


def test_one_lens_is_one_lens_whatever_the_views_image_sizes(rng):
    """Photos of one set of different sizes (a portrait beside a landscape) carry their lens with
    their own image size: a pinhole (zero coefficients), or any model but NUKE, is one lens for all;
    NUKE is one lens when it is normalised by the same larger side. Other coefficients differ."""
    points, targets, truth = _views(rng, 3, noise=0.0)
    sizes = ((1280.0, 720.0), (720.0, 1280.0), (640.0, 360.0))
    for model, k in (("POLYNOMIAL", (0.0, 0.0, 0.0)), ("BROWN", (-0.1, 0.0, 0.0, 0.0, 0.0, 0.0)),
                     ("NUKE", (0.0, 0.0))):  # fmt: skip
        lenses = [Distortion(model, k, s) for s in sizes]
        cams = [c.replace(distortion=lens) for c, lens in zip(truth, lenses, strict=True)]
        tg = [c.project(P) for c, P in zip(cams, points, strict=True)]
        sol = core.solve_views(points, tg, [_nudged(c, rng) for c in cams])
        assert sol.converged and sol.rms < 1e-6, model
    nuke = [Distortion("NUKE", (-0.05, 0.0), s) for s in sizes[:2]]  # larger side 1280 in both
    cams = [c.replace(distortion=lens) for c, lens in zip(truth[:2], nuke, strict=True)]
    assert core.solve_views(points[:2], targets[:2], cams).converged
    with pytest.raises(ValueError, match="distortion differs"):
        core.solve_views(points, targets, [c.replace(distortion=Distortion("NUKE", (-0.05, 0.0), s))
                                           for c, s in zip(truth, sizes, strict=True)])  # fmt: skip
    with pytest.raises(ValueError, match="distortion differs"):
        core.solve_views(points, targets, [c.replace(distortion=Distortion("POLYNOMIAL", (k, 0.0, 0.0)))
                                           for c, k in zip(truth, (0.0, 0.0, -0.1), strict=True)])  # fmt: skip


def test_locks_hold_and_pixel_aspect_is_kept(rng):
    points, targets, truth = _views(rng, 8)
    truth = [c.replace(aspect=1.1) for c in truth]
    targets = [c.project(P) for c, P in zip(truth, points, strict=True)]
    starts = [_nudged(c, rng, focal=1.0) for c in truth]
    sol = core.solve_views(points, targets, starts, lock=("position",))
    assert sol.converged
    for s, c in zip(starts, sol.cameras, strict=True):
        assert c.position == s.position
        assert c.aspect == 1.1
    locked_focal = core.solve_views(points, targets, starts, lock=("focal",))
    assert [c.focal for c in locked_focal.cameras] == [s.focal for s in starts]


def _smoothing_residuals(cams, s, sf, distances, f0):
    """Issue 11's second differences, written here with scipy's rotations."""
    from scipy.spatial.transform import Rotation

    C = np.array([c.position for c in cams])
    Rm = [Rotation.from_matrix(c.rotation_matrix) for c in cams]
    phi = np.array([(Rm[j + 1] * Rm[j].inv()).as_rotvec() for j in range(len(cams) - 1)])
    f = np.array([c.focal for c in cams])
    pos = s * (C[:-2] - 2 * C[1:-1] + C[2:]) / (1e-3 * distances[1:-1, None])
    rot = s * (phi[1:] - phi[:-1]) / 1e-3
    foc = sf * (f[:-2] - 2 * f[1:-1] + f[2:]) / (1e-3 * f0[1:-1])
    return np.concatenate([pos.ravel(), rot.ravel(), foc])


def test_smoothing_is_the_optimum_of_its_stated_cost(rng):
    """With smoothing (and focal smoothing of a zoom), the result is a stationary point of the
    pixel residuals plus issue 11's second differences, checked by scipy from the result."""
    from_scipy = pytest.importorskip("scipy.optimize", reason="scipy (a bench peer) is not installed")
    from scipy.spatial.transform import Rotation

    points, targets, truth = _views(rng, 9, noise=1.0)
    starts = [_nudged(c, rng) for c in truth]
    s, sf = 2.0, 0.5
    sol = core.solve_views(points, targets, starts, shared=(), smoothing=s, focal_smoothing=sf)
    assert sol.converged
    distances = np.array([np.sqrt(((P - c.position) ** 2).sum(axis=1).mean())
                          for P, c in zip(points, starts, strict=True)])  # fmt: skip
    f0 = np.array([c.focal for c in starts])

    def cams_of(x):
        out = []
        for i, c in enumerate(starts):
            f, rv, C = x[7 * i], x[7 * i + 1 : 7 * i + 4], x[7 * i + 4 : 7 * i + 7]
            q = quaternion.from_matrix(Rotation.from_rotvec(rv).as_matrix())
            out.append(core.Camera(f, c.principal_point, q, C))
        return out

    def residuals(x):
        cams = cams_of(x)
        pix = [c.project(P) - T for c, P, T in zip(cams, points, targets, strict=True)]
        return np.concatenate([np.concatenate(pix).ravel(), _smoothing_residuals(cams, s, sf, distances, f0)])

    x = np.concatenate([[c.focal, *_rotvec(c.rotation_matrix), *c.position] for c in sol.cameras])
    fit = from_scipy.least_squares(residuals, x, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    np.testing.assert_allclose(fit.x, x, rtol=1e-6, atol=1e-6)
    ours = residuals(x)
    assert ours @ ours <= fit.cost * 2 * (1 + 1e-9)
    # and smoothing made the path smoother than without it
    rough = core.solve_views(points, targets, starts, shared=())
    assert jitter(sol.cameras) < jitter(rough.cameras)


def test_bad_input_is_refused(rng):
    points, targets, cams = _views(rng, 3)
    with pytest.raises(ValueError, match="shared"):
        core.solve_views(points, targets, cams, shared=("lens",))
    with pytest.raises(ValueError, match="lock"):
        core.solve_views(points, targets, cams, lock=("zoom",))
    with pytest.raises(ValueError, match="one points and one targets"):
        core.solve_views(points[:2], targets, cams)
    with pytest.raises(ValueError, match="aspect"):
        core.solve_views(points, targets, [cams[0], cams[1].replace(aspect=2.0), cams[2]])
    with pytest.raises(ValueError, match="distortion model"):
        core.solve_views(points, targets, cams, solve_distortion=("k1",))
    with pytest.raises(ValueError, match="smoothing"):
        core.solve_views(points, targets, cams, smoothing=-1.0)
    with pytest.raises(ValueError, match="at least one view"):
        core.solve_views([], [], [])


def test_weights_zero_leave_pins_out_and_stiffness_keeps_the_optimum(rng):
    points, targets, truth = _views(rng, 5, sizes=[12, 15, 20, 9, 14])
    starts = [_nudged(c, rng) for c in truth]
    weights = [np.ones(len(P)) for P in points]
    weights[2][:6] = 0.0
    targets[2][:6] += 80.0  # far off, but weighed 0
    weighed = core.solve_views(points, targets, starts, weights=weights, stiffness={"focal": 10.0, "rotation": 0.1})
    removed = core.solve_views([P if i != 2 else P[6:] for i, P in enumerate(points)],
                               [T if i != 2 else T[6:] for i, T in enumerate(targets)], starts)  # fmt: skip
    assert weighed.converged and removed.converged
    assert weighed.cameras[0].focal == pytest.approx(removed.cameras[0].focal, rel=1e-9)
    for a, b in zip(weighed.cameras, removed.cameras, strict=True):
        np.testing.assert_allclose(a.position, b.position, rtol=1e-8, atol=1e-10)
    assert weighed.residuals[2].shape == (20, 2)  # every pin's residual, counted or not
    assert weighed.rms_views[2] == pytest.approx(removed.rms_views[2], rel=1e-9)


def test_robust_through_a_lens_finds_the_bad_pins(rng):
    lens = Distortion("BROWN", (-0.1, 0.02, 0.0, 0.0, 0.001, -0.002))
    points, targets, truth = _views(rng, 12, lens=lens, noise=0.3)
    bad = {(1, 4), (5, 0), (5, 7), (9, 13)}
    for i, j in bad:
        targets[i][j] += (25.0, -20.0)
    starts = [_nudged(c, rng, focal=1.01).replace(distortion=Distortion("BROWN", (0.0,) * 6)) for c in truth]
    sol = core.solve_views(points, targets, starts, solve_distortion=("k1", "k2", "p1", "p2"), robust=True)
    assert sol.converged
    found = {(i, int(j)) for i, inl in enumerate(sol.inliers) for j in np.flatnonzero(~inl)}
    assert found == bad
    assert sol.cameras[0].focal == pytest.approx(1200.0, rel=2e-3)
    assert sol.rms < 0.6


def test_a_view_with_too_few_pins_is_named_and_does_not_stop_the_others(rng):
    points, targets, truth = _views(rng, 6, sizes=[20, 20, 2, 20, 20, 20])
    starts = [_nudged(c, rng) for c in truth]
    sol = core.solve_views(points, targets, starts)
    assert sol.converged
    (few,) = [w for w in sol.warnings if w.code == "too_few_points"]
    assert few.pins == (2,)
    assert sol.cameras[0].focal == pytest.approx(1200.0, rel=5e-3)
    assert np.isfinite(np.array([c.position for c in sol.cameras])).all()


def test_priors_as_in_core_solve(rng):
    """Nothing shared: each view with its focal and roll priors is core.solve's problem with the
    same priors (its general refinement), view by view; a shared focal takes one focal prior."""
    points, targets, truth = _views(rng, 4, noise=1.0)
    starts = [_nudged(c, rng) for c in truth]
    priors = {"focal": (1180.0, 5.0), "roll": (0.02, 0.01)}
    joint = core.solve_views(points, targets, starts, shared=(), priors=priors)
    assert joint.converged
    for P, T, s, c in zip(points, targets, starts, joint.cameras, strict=True):
        alone = core.solve(P, T, s, restart=False, priors=priors).camera
        assert c.focal == pytest.approx(alone.focal, rel=1e-7)
        np.testing.assert_allclose(c.position, alone.position, rtol=1e-7, atol=1e-9)
        assert quaternion.angle_between(c.rotation, alone.rotation) < 1e-8
    tight = core.solve_views(points, targets, starts, priors={"focal": (1190.0, 1e-3)})
    assert tight.converged
    assert tight.cameras[0].focal == pytest.approx(1190.0, abs=0.01)
    assert all(c.focal == tight.cameras[0].focal for c in tight.cameras)
    wrong = core.solve_views(points, targets, starts, priors={"focal": (1100.0, 2.0)})
    assert 1100.0 < wrong.cameras[0].focal < 1200.0
    (warning,) = [w for w in wrong.warnings if w.code == "focal_prior_disagrees"]
    assert warning.pins == (0, 1, 2, 3)


def test_a_view_started_facing_away_is_reaimed(rng):
    points, targets, truth = _views(rng, 5)
    starts = [_nudged(c, rng) for c in truth]
    starts[2] = starts[2].replace(rotation=quaternion.multiply(quaternion.exp_map((0.0, math.pi, 0.0)),
                                                              starts[2].rotation))  # fmt: skip
    sol = core.solve_views(points, targets, starts)
    assert sol.converged, sol.message
    assert "re-aimed 1" in sol.message
    assert quaternion.angle_between(sol.cameras[2].rotation, truth[2].rotation) < 0.01
    assert sol.rms < 0.5


def test_views_that_leave_the_sane_envelope_fail_the_joint_solve(rng):
    """core.envelope's checks on every view: a camera held 1e5 times the pins' extent away (its
    position locked there) is not a camera the pins placed, and the joint solve is not taken."""
    points, targets, truth = _views(rng, 4)
    good = core.solve_views(points, targets, [_nudged(c, rng) for c in truth])
    assert good.converged and not [w for w in good.warnings if w.code == "camera_too_far"]
    far = [c.replace(position=np.asarray(c.position) * 1e5) if i == 2 else c for i, c in enumerate(truth)]
    sol = core.solve_views(points, targets, far, lock=("position",))
    (astray,) = [w for w in sol.warnings if w.code == "camera_too_far"]
    assert astray.pins == (2,) and not sol.converged
    assert "went astray" in sol.message  # said in the message the add-on's refusal quotes


def _central_shot(rng, scale, frames=24):
    """A shot through a lens (k1 -0.05, k2 0.03) of points `scale` times a 4 x 4 x 2 box at 8
    units: at 1 the pins stay within 360 x 270 px of the centre of a 1280 x 720 frame."""
    lens = Distortion("POLYNOMIAL", (-0.05, 0.03, 0.0))
    points, targets, starts = [], [], []
    for i in range(frames):
        P = rng.uniform(-1.0, 1.0, (16, 3)) * (2.0, 2.0, 1.0) * scale
        eye = np.array([8.0 * math.cos(0.02 * i), 8.0 * math.sin(0.02 * i), 3.0])
        cam = core.Camera(1200.0, (640.0, 360.0), look_at(eye, (0.0, 0.0, 0.0)), eye, distortion=lens)
        points.append(P)
        targets.append(cam.project(P) + rng.normal(0.0, 0.3, (16, 2)))
        starts.append(cam.replace(distortion=Distortion("POLYNOMIAL", (0.0, 0.0, 0.0))))
    return points, targets, starts


def test_a_shared_lens_the_pins_cannot_see_is_warned_as_in_a_single_solve():
    """Pins near the centre only: k1 and k2 trade off with the focal length and pose, the corners'
    bend is a guess. A joint solve says so with the single solve's code and sentence."""
    rng = np.random.default_rng(4)
    points, targets, starts = _central_shot(rng, 1.0)
    options = dict(shared=("focal", "distortion"), solve_distortion=("k1", "k2"))
    sol = core.solve_views(points, targets, starts, **options)
    assert sol.converged
    assert sol.sigma["distortion"]["k2"] > 0.05  # k2 is a guess (0.03 true)
    found = [w for w in sol.warnings if w.code == "distortion_unconstrained"]
    assert len(found) == 1 and "the pins cannot tell the lens distortion (k1, k2) apart" in found[0].message
    single = core.solve(points[0], targets[0], starts[0], solve_distortion=("k1", "k2"))
    assert "distortion_unconstrained" in [w.code for w in single.warnings]
    # pins out to the frame's edges: the lens is seen, nothing said
    wide = core.solve_views(*_central_shot(rng, 2.0), **options)
    assert wide.converged and "distortion_unconstrained" not in [w.code for w in wide.warnings]
    assert wide.cameras[0].distortion.coefficients[1] == pytest.approx(0.03, abs=0.005)


def test_robust_from_given_inliers_classifies_them_again(rng):
    """solve_views(robust=True, inliers=...) starts from each view's inliers instead of its own RANSAC
    (a shot's frames have them from their start solves): a pin wrongly left out comes back, a bad
    one given as an inlier is found, and the result is the one its own RANSAC reaches."""
    points, targets, truth = _views(rng, 6, noise=0.3)
    bad = {(1, 4), (3, 0), (4, 9)}
    for i, j in bad:
        targets[i][j] += (30.0, -25.0)
    starts = [_nudged(c, rng, focal=1.01) for c in truth]
    own = core.solve_views(points, targets, starts, robust=True)
    assert {(i, int(j)) for i, inl in enumerate(own.inliers) for j in np.flatnonzero(~inl)} == bad
    given = [np.ones(len(p), bool) for p in points]
    given[2][[3, 5]] = False  # two good pins left out, and the bad ones in
    sol = core.solve_views(points, targets, starts, robust=True, inliers=given)
    assert sol.converged
    assert all(np.array_equal(a, b) for a, b in zip(sol.inliers, own.inliers, strict=True))
    for a, b in zip(sol.cameras, own.cameras, strict=True):
        assert a.focal == pytest.approx(b.focal, rel=1e-7)
        np.testing.assert_allclose(a.position, b.position, rtol=1e-6, atol=1e-7)
    assert "outliers" in [w.code for w in sol.warnings]
    with pytest.raises(ValueError, match="robust"):
        core.solve_views(points, targets, starts, inliers=given)
    with pytest.raises(ValueError, match="inliers"):
        core.solve_views(points, targets, starts, robust=True, inliers=given[:3])
    with pytest.raises(ValueError, match="booleans"):
        core.solve_views(points, targets, starts, robust=True, inliers=[np.ones(3, bool)] * 6)


def test_robust_keeps_a_views_set_where_the_new_one_would_leave_too_few_pins(rng):
    """A view of 4 pins, 2 of them far off: against the joint result most of its pins are beyond
    the threshold, which would leave fewer than its own 6 unknowns need. It keeps its set (as the
    add-on's joint solve of a shot always did): the joint solve converges, no view is stripped."""
    for _ in range(4):
        points, targets, truth = _views(rng, 5, sizes=[20, 20, 4, 20, 20], noise=0.3)
        targets[2][0] += (60.0, 0.0)
        targets[2][1] += (0.0, -60.0)
        starts = [_nudged(c, rng, focal=1.01) for c in truth]
        sol = core.solve_views(points, targets, starts, robust=True, inliers=[np.ones(len(p), bool) for p in points])
        assert sol.converged and 2 * int(sol.inliers[2].sum()) >= 6
        assert "too_few_points" not in [w.code for w in sol.warnings]


def test_chains_smooth_along_each_and_never_across(rng):
    """Two moving things seen as two chains of views (issue 21): with nothing shared, solving both
    chains in one problem is solving each on its own, with their smoothing; one chain over all the
    views (the default) is another problem, smoothed across the junction."""
    points, targets, truth = _views(rng, 10, noise=1.0)
    starts = [_nudged(c, rng) for c in truth]
    chains = [0] * 5 + [1] * 5
    both = core.solve_views(points, targets, starts, shared=(), smoothing=3.0, focal_smoothing=1.0, chains=chains)
    first = core.solve_views(points[:5], targets[:5], starts[:5], shared=(), smoothing=3.0, focal_smoothing=1.0)
    second = core.solve_views(points[5:], targets[5:], starts[5:], shared=(), smoothing=3.0, focal_smoothing=1.0)
    assert both.converged and first.converged and second.converged
    alone = list(first.cameras) + list(second.cameras)
    for a, b in zip(both.cameras, alone, strict=True):
        assert np.allclose(a.position, b.position, rtol=0, atol=1e-7 * np.linalg.norm(b.position))
        assert a.focal == pytest.approx(b.focal, rel=1e-8)
    one = core.solve_views(points, targets, starts, shared=(), smoothing=3.0, focal_smoothing=1.0)
    assert max(np.linalg.norm(np.subtract(a.position, b.position)) for a, b in zip(one.cameras, alone, strict=True)) \
        > 1e-4  # fmt: skip
    with pytest.raises(ValueError, match="consecutive"):
        core.solve_views(points, targets, starts, smoothing=1.0, chains=[0, 1] * 5)
    with pytest.raises(ValueError, match="one int per view"):
        core.solve_views(points, targets, starts, smoothing=1.0, chains=[0] * 9)


def test_frames_share_each_frames_focal_and_nothing_else(rng):
    """Issue 21: views of one frame (a camera and a tracked object seen at one moment) share that
    frame's focal length. Solving 4 frames of 2 views each in one problem with frames= is solving each
    frame's pair with its focal shared; with no frames each view keeps its own focal."""
    points, targets, truth = _views(rng, 8, noise=0.8)
    starts = [_nudged(c, rng, focal=1.03) for c in truth]
    frames = [0, 1, 2, 3, 0, 1, 2, 3]
    chains = [0] * 4 + [1] * 4
    joint = core.solve_views(points, targets, starts, shared=(), frames=frames, chains=chains)
    assert joint.converged
    for f in range(4):
        pair = core.solve_views([points[f], points[4 + f]], [targets[f], targets[4 + f]], [starts[f], starts[4 + f]],
                                shared=("focal",))  # fmt: skip
        assert pair.converged
        for a, b in zip((joint.cameras[f], joint.cameras[4 + f]), pair.cameras, strict=True):
            assert a.focal == pytest.approx(b.focal, rel=1e-8)
            assert np.allclose(a.position, b.position, rtol=0, atol=1e-7 * np.linalg.norm(b.position))
        assert joint.cameras[f].focal == joint.cameras[4 + f].focal
    alone = core.solve_views(points, targets, starts, shared=())
    pairs = zip(alone.cameras[:4], alone.cameras[4:], strict=True)
    assert any(abs(a.focal - b.focal) > 1e-3 * a.focal for a, b in pairs)
    with pytest.raises(ValueError, match="one int per view"):
        core.solve_views(points, targets, starts, shared=(), frames=[0] * 7)
    with pytest.raises(ValueError, match="focal_smoothing"):
        core.solve_views(points, targets, starts, shared=(), frames=frames, focal_smoothing=1.0)


def test_views_of_float_arrays_are_checked_at_once_as_one_by_one(rng):
    """Views given as float arrays of their shapes are checked in one pass: the same solution as the same
    views given as lists (checked view by view), with and without weights, and the same error, naming the
    same view's row, for a view with a bad point or weights."""
    points, targets, truth = _views(rng, 6, noise=0.5)
    starts = [_nudged(c, rng, focal=1.02) for c in truth]
    weights = [rng.uniform(0.5, 1.0, len(p)) for p in points]
    for w in (None, weights):
        fast = core.solve_views(points, targets, starts, weights=w)
        slow = core.solve_views([p.tolist() for p in points], [t.tolist() for t in targets], starts,
                                weights=None if w is None else [x.tolist() for x in w])  # fmt: skip
        assert fast.cost == slow.cost and fast.iterations == slow.iterations
        for a, b in zip(fast.cameras, slow.cameras, strict=True):
            assert a.focal == b.focal and np.array_equal(a.position, b.position)
    bad = [p.copy() for p in points]
    bad[3][2, 1] = np.nan
    with pytest.raises(ValueError, match=r"points must be finite: row 2"):
        core.solve_views(bad, targets, starts)
    for value, said in ((-1.0, ">= 0"), (np.inf, "finite")):
        w = [x.copy() for x in weights]
        w[4][1] = value
        with pytest.raises(ValueError, match=said):
            core.solve_views(points, targets, starts, weights=w)
    w = [x.copy() for x in weights]
    w[2][:] = 0.0
    with pytest.raises(ValueError, match="all weights are zero"):
        core.solve_views(points, targets, starts, weights=w)


def test_view_lock_holds_what_each_view_names_and_frees_the_others(rng):
    """Issue 21: a tripod camera (its position held) seen with a tracked object (its view free), one
    focal: view_lock holds each view's own; it is the optimum of that problem (lower cost than any
    nudge of the free unknowns), and the held unknowns are exactly the start's."""
    points, targets, truth = _views(rng, 6, noise=0.5)
    starts = [_nudged(c, rng, focal=1.02) for c in truth]
    starts[:3] = [s.replace(position=t.position) for s, t in zip(starts[:3], truth[:3], strict=True)]
    held = [("position",)] * 3 + [()] * 3
    sol = core.solve_views(points, targets, starts, view_lock=held)
    assert sol.converged
    for s, c in zip(starts[:3], sol.cameras[:3], strict=True):
        assert c.position == s.position
    assert any(c.position != s.position for s, c in zip(starts[3:], sol.cameras[3:], strict=True))
    for i in (0, 4):  # given the shared focal, each view is its own solve with what it holds
        alone = core.solve(points[i], targets[i], starts[i].replace(focal=sol.cameras[i].focal), restart=False,
                           lock=("focal",) + held[i])  # fmt: skip
        assert np.allclose(alone.camera.rotation_matrix, sol.cameras[i].rotation_matrix, atol=1e-7)
        assert np.allclose(alone.camera.position, sol.cameras[i].position, atol=1e-6)
    free = core.solve_views(points, targets, starts)
    assert free.converged and free.cost <= sol.cost + 1e-9 * sol.cost
    assert sol.dof == free.dof + 9
    with pytest.raises(ValueError, match="view_lock"):
        core.solve_views(points, targets, starts, view_lock=[("focal",)] * 6)
    with pytest.raises(ValueError, match="view_lock"):
        core.solve_views(points, targets, starts, view_lock=[()] * 5)
