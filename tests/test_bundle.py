"""core.triangulate and core.solve_bundle: unknown points placed from what the cameras see, and
bundle-adjusted with the cameras (issue 22).

On truth nobody here wrote: the Oxford VGG multi-view sets with their published cameras and 3D points
(tests/vgg_bundle.py), each point checked against an independent per-point Gauss-Newton through a
3 x 4 matrix; the Wadham survey solve (every third point known, the cameras started from their known
pins alone); the joint optimum against scipy's least_squares on residuals written here independently
of core; the covariance's honesty on synthetic scenes with known noise.
"""

import math

import numpy as np
import pytest

import core
from core import bundle
from tests import vgg_bundle as vb
from tests.bundle_scenes import ring_scene

HELD = ("focal", "position", "rotation")


def _matrix(cam):
    """The 3 x 4 P = K R [I | -C] of a core.Camera (no skew, no lens), for the independent checks."""
    K = np.array([[cam.focal, 0.0, cam.principal_point[0]], [0.0, cam.aspect * cam.focal, cam.principal_point[1]],
                  [0.0, 0.0, 1.0]])  # fmt: skip
    R = cam.rotation_matrix
    return K @ np.hstack([R, -R @ np.asarray(cam.position)[:, None]])


def _refined(cams, obs):
    """The linear start and each point's least-squares optimum in pixels, the cameras held."""
    X, valid = core.triangulate(cams, obs)
    sol = core.solve_bundle(X, obs, cams, free_points=np.ones(len(X), bool), lock=HELD)
    return X, valid, sol


# Triangulation with the published cameras held.


@pytest.mark.parametrize("name", vb.COLLEGES)
def test_vgg_colleges_triangulated_at_the_published_points(name):
    cams, _, published, obs = vb.load(name)
    size = vb.scene_size(published)
    X, valid, sol = _refined(cams, obs)
    assert sol.converged, sol.message
    assert np.array_equal(sol.valid, valid) and valid.mean() > 0.95
    linear = np.linalg.norm(X - published, axis=1)[valid] / size
    refined = np.linalg.norm(sol.points - published, axis=1)[valid] / size
    print(f"{name}: linear median {np.median(linear):.1e}, refined median {np.median(refined):.1e} of the scene's size")
    assert np.median(refined) <= 1e-3
    assert np.median(linear) <= 1e-3
    # each point its own least-squares optimum in pixels: an independent Gauss-Newton through P matrices
    Ps = np.array([_matrix(c) for c in cams])
    view, point, targets = obs
    worst = 0.0
    for i in np.flatnonzero(valid):
        on = point == i
        g = vb.gauss_newton_point(Ps[view[on]], targets[on], X[i].copy())
        worst = max(worst, float(np.linalg.norm(g - sol.points[i])) / size)
    assert worst <= 1e-8, worst
    # the unseen ones are named and left as they were
    unseen = [w for w in sol.warnings if w.code == bundle.POINT_UNSEEN]
    assert sorted(unseen[0].pins if unseen else ()) == np.flatnonzero(~valid).tolist()
    assert np.array_equal(sol.points[~valid], X[~valid])


def test_vgg_model_house_skew_cost_reported():
    """Model-House's last views carry up to 26 px of skew, which core's camera drops: the points placed
    with the skew-free cameras against those placed through the published P (skew kept)."""
    cams, Ps, published, obs = vb.load("Model-House")
    size = vb.scene_size(published)
    X, valid, sol = _refined(cams, obs)
    assert sol.converged and valid.all()
    view, point, targets = obs
    Ps = np.array(Ps)
    with_skew = np.array([vb.gauss_newton_point(Ps[view[point == i]], targets[point == i], X[i].copy())
                          for i in range(len(X))])  # fmt: skip
    skew_free = np.linalg.norm(sol.points - published, axis=1) / size
    kept = np.linalg.norm(with_skew - published, axis=1) / size
    moved = np.linalg.norm(sol.points - with_skew, axis=1) / size
    print(f"Model-House: from the published points, median {np.median(skew_free):.1e} (95th percentile "
          f"{np.percentile(skew_free, 95):.1e}) of the scene's size with the skew dropped, {np.median(kept):.1e} "
          f"({np.percentile(kept, 95):.1e}) with it kept; dropping it moves the points by median "
          f"{np.median(moved):.1e}, at most {moved.max():.1e}")  # fmt: skip
    assert np.median(kept) <= 1e-3  # the skew is what the rest costs
    assert np.median(skew_free) <= 1e-3 and np.percentile(skew_free, 95) <= 2e-2


def test_vgg_corridor_weak_depth_flagged():
    """The Corridor's forward motion makes depth weak: its median and 95th percentile reported, the
    points whose rays meet at less than 2 degrees flagged, and none of the others."""
    cams, _, published, obs = vb.load("Corridor")
    size = vb.scene_size(published)
    X, valid, sol = _refined(cams, obs)
    assert sol.converged, sol.message
    d = np.linalg.norm(sol.points - published, axis=1)[valid] / size
    poor = [w for w in sol.warnings if w.code == bundle.POINT_POORLY_PLACED]
    flagged = np.array(sorted(poor[0].pins))
    print(f"Corridor: median {np.median(d):.1e}, 95th percentile {np.percentile(d, 95):.1e} of the scene's size; "
          f"{len(flagged)} of {valid.sum()} points poorly placed (rays within 2 degrees)")  # fmt: skip
    assert np.array_equal(flagged, np.flatnonzero(valid & (sol.angle < 2.0)))
    assert len(flagged) > 0
    # the flagged points are the uncertain ones: their sigma is larger
    good = np.setdiff1d(np.flatnonzero(valid), flagged)
    assert np.median(sol.sigma[flagged]) > 3 * np.median(sol.sigma[good])
    assert np.median(d) <= 1e-2


# The linear triangulation's refusals.


def test_triangulate_invalid_points_are_zeros():
    rng = np.random.default_rng(3)
    cams, P, (view, point, targets) = ring_scene(rng, 6, 3, 0.0)
    keep = ~((point == 1) & (view > 0))  # point 1 seen once
    view, point, targets = view[keep], point[keep], targets[keep]
    X, valid = core.triangulate(cams, (view, point, targets), n_points=8)  # 6, 7 not seen at all
    assert valid.tolist() == [True, False, True, True, True, True, False, False]
    assert np.allclose(X[valid], P[valid[:6]], atol=1e-9)
    assert not X[~valid].any()
    # one centre: every ray from the same point of space fixes nothing
    same = [cams[0], cams[0].replace(rotation=cams[1].rotation)]
    X, valid = core.triangulate(same, (np.array([0, 1]), np.array([0, 0]), np.array([[600.0, 300.0], [700.0, 400.0]])))
    assert not valid[0]


def test_triangulate_behind_a_camera_is_invalid():
    """Two cameras looking the same way, the second beyond the point: their rays meet behind it."""
    rng = np.random.default_rng(4)
    cams, _, _ = ring_scene(rng, 5, 3, 0.0)
    a = cams[0]
    R = a.rotation_matrix
    depth = float(a.to_camera(np.zeros((1, 3)))[0, 2])
    b = a.replace(position=tuple(np.asarray(a.position) + 2.0 * depth * R[2] + 1.0 * R[0]))
    T = np.array([a.project(np.zeros((1, 3)))[0], b.project(np.zeros((1, 3)))[0]])
    X, valid = core.triangulate([a, b], (np.array([0, 1]), np.array([0, 0]), T))
    assert not valid[0] and not X.any()
    c = a.replace(position=tuple(np.asarray(a.position) + 1.0 * R[0]))  # beside the first: in front of both
    T = np.array([a.project(np.zeros((1, 3)))[0], c.project(np.zeros((1, 3)))[0]])
    X, valid = core.triangulate([a, c], (np.array([0, 1]), np.array([0, 0]), T))
    assert valid[0] and np.allclose(X[0], 0.0, atol=1e-9)


# The survey solve: known points fix the frame, the cameras and the unknown points are solved jointly.


def _started_from_known_pins(cams, published, obs, known):
    """Each view's camera from its known pins alone (core.initialize, then core.solve with its focal
    free, the published principal point and aspect held)."""
    view, point, targets = obs
    out = []
    for i, c in enumerate(cams):
        on = (view == i) & known[point]
        P, T = published[point[on]], targets[on]
        out.append(core.solve(P, T, core.initialize(P, T, c.principal_point, c.aspect)).camera)
    return out


def _camera_errors(solved, truth, centre):
    """(rotation degrees, focal relative, position relative to the distance from the scene's centre) per view."""
    out = []
    for c, c0 in zip(solved, truth, strict=True):
        dR = c.rotation_matrix @ c0.rotation_matrix.T
        angle = math.degrees(math.acos(min(1.0, max(-1.0, (np.trace(dR) - 1.0) / 2.0))))
        distance = np.linalg.norm(np.asarray(c0.position) - centre)
        moved = np.linalg.norm(np.subtract(c.position, c0.position)) / distance
        out.append((angle, abs(c.focal / c0.focal - 1.0), moved))
    return np.array(out)


def wadham_survey():
    """(published cameras, published points, observations, known (n,), start points, start cameras)."""
    cams, _, published, obs = vb.load("Wadham-College")
    known = np.zeros(len(published), bool)
    known[::3] = True
    starts = _started_from_known_pins(cams, published, obs, known)
    X, _ = core.triangulate(starts, obs)
    return cams, published, obs, known, np.where(known[:, None], published, X), starts


def test_wadham_survey_solve():
    cams, published, obs, known, P0, starts = wadham_survey()
    size = vb.scene_size(published)
    sol = core.solve_bundle(P0, obs, starts, free_points=~known, shared=())
    assert sol.converged and not sol.warnings, (sol.message, sol.warnings)
    d = np.linalg.norm(sol.points - published, axis=1)[~known] / size
    errors = _camera_errors(sol.cameras, cams, published.mean(axis=0))
    print(f"Wadham survey: free points median {np.median(d):.1e} of the scene's size; cameras within "
          f"{errors[:, 0].max():.4f} deg, focal {errors[:, 1].max():.1e}, position {errors[:, 2].max():.1e}; "
          f"rms {np.round(sol.rms, 3).tolist()} px")  # fmt: skip
    assert np.median(d) <= 3e-3
    assert errors[:, 0].max() <= 0.1 and errors[:, 1:].max() <= 5e-3
    assert np.array_equal(sol.points[known], published[known])  # the known points held
    for c, c0 in zip(sol.cameras, cams, strict=True):  # principal point and aspect held at the published ones
        assert c.principal_point == c0.principal_point and c.aspect == c0.aspect


# The joint optimum against an independent optimizer.


def _independent(cams, P0, obs, free, focal_free=True):
    """(x0, residuals(x), unpack(x) -> (focals, rotations, positions, points), sparsity): pixels minus
    targets with each view's rotation vector, t (X_cam = R X + t) and focal, and the free points, in
    scipy's Rotation, apart from core."""
    from scipy.spatial.transform import Rotation

    F, nf = len(cams), int(free.sum())
    view, point, targets = obs
    pp = np.array([c.principal_point for c in cams])
    aspect = np.array([c.aspect for c in cams])
    x0 = []
    for c in cams:
        R = c.rotation_matrix
        x0 += [*Rotation.from_matrix(R).as_rotvec(), *(-R @ np.asarray(c.position)), c.focal]
    x0 = np.array(x0 + P0[free].ravel().tolist())
    where = np.full(len(P0), -1)
    where[free] = np.arange(nf)

    def unpack(x):
        v = x[: 7 * F].reshape(F, 7)
        pts = P0.copy()
        pts[free] = x[7 * F :].reshape(nf, 3)
        return v[:, 6], Rotation.from_rotvec(v[:, :3]).as_matrix(), v[:, 3:6], pts

    def residuals(x):
        f, R, t, pts = unpack(x)
        Xc = np.einsum("kij,kj->ki", R[view], pts[point]) + t[view]
        u = f[view] * Xc[:, 0] / Xc[:, 2] + pp[view, 0]
        v = aspect[view] * f[view] * Xc[:, 1] / Xc[:, 2] + pp[view, 1]
        return (np.column_stack([u, v]) - targets).ravel()

    from scipy.sparse import lil_matrix

    S = lil_matrix((2 * len(view), len(x0)), dtype=int)
    for o, (v, p) in enumerate(zip(view, point, strict=True)):
        S[2 * o : 2 * o + 2, 7 * v : 7 * v + (7 if focal_free else 6)] = 1
        if where[p] >= 0:
            S[2 * o : 2 * o + 2, 7 * F + 3 * where[p] : 7 * F + 3 * where[p] + 3] = 1
    return x0, residuals, unpack, S


def test_joint_optimum_against_scipy_least_squares():
    """A synthetic survey from a perturbed start: scipy's least_squares (dense, exact trust region,
    tolerances at round-off) on independent residuals reaches the cost and the cameras and points
    core.solve_bundle reaches."""
    optimize = pytest.importorskip("scipy.optimize")
    rng = np.random.default_rng(11)
    cams, P, obs = ring_scene(rng, 40, 4, 0.7, aspects=(1.0, 1.0, 1.1, 0.9))
    free = np.ones(len(P), bool)
    free[::4] = False
    X, _ = core.triangulate(cams, obs)
    starts = [c.replace(position=tuple(np.asarray(c.position) + rng.normal(0.0, 0.1, 3)), focal=c.focal * 1.02)
              for c in cams]  # fmt: skip
    P0 = np.where(free[:, None], X + rng.normal(0.0, 0.02, X.shape), P)
    sol = core.solve_bundle(P0, obs, starts, free_points=free, shared=())
    assert sol.converged, sol.message
    x0, residuals, unpack, _ = _independent(starts, P0, obs, free)
    ref = optimize.least_squares(residuals, x0, method="trf", tr_solver="exact", x_scale="jac", ftol=1e-15,
                                 xtol=1e-15, gtol=1e-15, max_nfev=500)  # fmt: skip
    f, R, t, pts = unpack(ref.x)
    cost_ref = float(ref.fun @ ref.fun)
    assert sol.cost <= cost_ref * (1 + 1e-9)
    assert abs(sol.cost - cost_ref) <= 1e-7 * cost_ref
    size = vb.scene_size(P)
    assert np.abs(sol.points - pts).max() <= 1e-6 * size
    for i, c in enumerate(sol.cameras):
        assert abs(c.focal - f[i]) <= 1e-6 * f[i]
        assert np.allclose(c.position, -R[i].T @ t[i], atol=1e-6 * size)


def test_wadham_optimum_against_scipy_least_squares():
    """On the Wadham survey, scipy's least_squares (with the Jacobian's sparsity) started at core's
    result finds no lower cost and does not move it."""
    optimize = pytest.importorskip("scipy.optimize")
    cams, published, obs, known, P0, starts = wadham_survey()
    sol = core.solve_bundle(P0, obs, starts, free_points=~known, shared=())
    x0, residuals, unpack, S = _independent(sol.cameras, sol.points, obs, ~known)
    assert abs(float(residuals(x0) @ residuals(x0)) - sol.cost) <= 1e-9 * sol.cost
    ref = optimize.least_squares(residuals, x0, jac_sparsity=S, x_scale="jac", ftol=1e-14, xtol=1e-14, gtol=1e-14)
    cost_ref = float(ref.fun @ ref.fun)
    assert cost_ref >= sol.cost * (1 - 1e-9), (cost_ref, sol.cost)
    _, _, _, pts = unpack(ref.x)
    assert np.abs(pts - sol.points).max() <= 1e-6 * vb.scene_size(published)


# The covariance's honesty.


@pytest.mark.parametrize("held", [False, True], ids=["cameras solved", "cameras held"])
def test_point_covariance_is_honest(held):
    """On synthetic scenes with known noise, d^2 = e^T Sigma^-1 e of each free point's error e: sqrt(mean d^2 / 3)
    between 0.7 and 1.4."""
    stats = []
    for seed in range(6):
        rng = np.random.default_rng(100 + seed)
        noise = [0.3, 0.5, 1.0][seed % 3]
        cams, P, obs = ring_scene(rng, 150, 3 + seed % 3, noise)
        X, _ = core.triangulate(cams, obs)
        free = np.ones(len(P), bool)
        if held:
            sol = core.solve_bundle(X, obs, cams, free_points=free, lock=HELD)
        else:
            free[::5] = False
            sol = core.solve_bundle(np.where(free[:, None], X, P), obs, cams, free_points=free, shared=())
        assert sol.converged
        e = (sol.points - P)[free]
        d2 = np.einsum("ni,nij,nj->n", e, np.linalg.inv(sol.point_covariance[free]), e)
        stats.append(math.sqrt(d2.mean() / 3.0))
        assert np.allclose(sol.sigma[free] ** 2, np.linalg.eigvalsh(sol.point_covariance[free])[:, -1])
        assert not sol.sigma[~free].any()
    print(f"sqrt(mean d^2 / 3) per scene: {np.round(stats, 3).tolist()}")
    assert all(0.7 <= s <= 1.4 for s in stats), stats


# solve_views is the case with no free points.


def test_no_free_points_is_solve_views():
    rng = np.random.default_rng(5)
    cams, P, obs = ring_scene(rng, 30, 4, 0.5)
    view, point, targets = obs
    starts = [c.replace(position=tuple(np.asarray(c.position) + rng.normal(0.0, 0.2, 3)), focal=c.focal * 1.05)
              for c in cams]  # fmt: skip
    for shared in [("focal",), ()]:
        sb = core.solve_bundle(P, obs, starts, free_points=np.zeros(len(P), bool), shared=shared)
        sv = core.solve_views([P[point[view == i]] for i in range(4)], [targets[view == i] for i in range(4)], starts,
                              shared=shared)  # fmt: skip
        assert sb.converged and sv.converged
        assert abs(sb.cost - sv.cost) <= 1e-10 * sv.cost
        for a, b in zip(sb.cameras, sv.cameras, strict=True):
            assert abs(a.focal - b.focal) <= 1e-8 * b.focal
            assert np.allclose(a.position, b.position, atol=1e-8)
            assert np.allclose(a.rotation_matrix, b.rotation_matrix, atol=1e-9)
        assert np.allclose(sb.rms, sv.rms_views, rtol=1e-8)


# Refusals and warnings.


def test_free_gauge_refused_with_a_code():
    rng = np.random.default_rng(6)
    cams, P, obs = ring_scene(rng, 20, 3, 0.0)
    for known, off in (([], 0.0), ([0, 1], 0.0), ([0, 1, 2], 0.0), ([0, 1, 2], 2.5e-4)):
        free = np.ones(len(P), bool)
        Q = P.copy()
        if len(known) == 3:  # three known points on one line, or within 0.025% of its length of it
            Q[2] = 0.5 * (Q[0] + Q[1]) + off * np.linalg.norm(Q[1] - Q[0]) * np.array([0.0, 0.0, 1.0])
        free[known] = False
        view, point, targets = obs
        targets = np.concatenate([c.project(Q) for c in cams])
        with pytest.raises(core.Refusal) as refused:
            core.solve_bundle(Q, (view, point, targets), cams, free_points=free)
        assert refused.value.code == bundle.FREE_GAUGE
        assert "pin at least three known points that are not on one line" in str(refused.value)
    # a held view and one known point fix it; so do the held views alone
    free = np.ones(len(P), bool)
    free[0] = False
    sol = core.solve_bundle(P, obs, cams, free_points=free, lock_views=(0,), shared=())
    assert sol.converged and sol.cost < 1e-12
    sol = core.solve_bundle(P, obs, cams, free_points=np.ones(len(P), bool), lock_views=(0, 1))
    assert sol.converged


def test_point_unseen_left_as_given():
    rng = np.random.default_rng(7)
    cams, P, (view, point, targets) = ring_scene(rng, 30, 3, 0.3)
    keep = ~((point == 4) & (view > 0))
    obs = (view[keep], point[keep], targets[keep])
    free = np.ones(len(P), bool)
    free[::3] = False
    start = P + np.where(free[:, None], 0.05, 0.0)
    sol = core.solve_bundle(start, obs, cams, free_points=free)
    assert sol.converged
    unseen = [w for w in sol.warnings if w.code == bundle.POINT_UNSEEN]
    assert len(unseen) == 1 and unseen[0].pins == (4,)
    assert np.array_equal(sol.points[4], start[4]) and not sol.valid[4]
    assert np.isinf(sol.sigma[4])
    assert np.abs(sol.points[free & sol.valid] - P[free & sol.valid]).max() < 0.05


def test_lock_views_hold_their_pose_and_robust_names_the_outlier():
    rng = np.random.default_rng(8)
    cams, P, (view, point, targets) = ring_scene(rng, 60, 4, 0.3)
    targets = targets.copy()
    bad = 17
    targets[bad] += (40.0, -25.0)
    free = np.ones(len(P), bool)
    free[::3] = False
    starts = [c.replace(position=tuple(np.asarray(c.position) + rng.normal(0.0, 0.1, 3))) for c in cams]
    starts[1] = cams[1]
    X, _ = core.triangulate(starts, (view, point, targets))
    P0 = np.where(free[:, None], X, P)
    sol = core.solve_bundle(P0, (view, point, targets), starts, free_points=free, lock_views=(1,), robust=True)
    assert sol.converged
    assert sol.cameras[1].position == cams[1].position and sol.cameras[1].rotation == cams[1].rotation
    assert sol.inliers.sum() == len(view) - 1 and not sol.inliers[bad]
    out = [w for w in sol.warnings if w.code == "outliers"]
    assert out and out[0].pins == (bad,)
    plain = core.solve_bundle(P0, (view, point, targets), starts, free_points=free, lock_views=(1,))
    e_robust = np.abs(sol.points - P)[free].max()
    assert e_robust < np.abs(plain.points - P)[free].max()


def test_per_view_aspects_and_a_shared_focal_exact():
    """Exact targets: the solve lands on the truth to round-off, each view with its own aspect (and,
    with one aspect, a shared focal)."""
    rng = np.random.default_rng(9)
    for aspects, shared in [((1.0, 1.2, 0.9), ()), (None, ("focal",))]:
        cams, P, obs = ring_scene(rng, 25, 3, 0.0, aspects=aspects)
        if shared:
            cams = [c.replace(focal=cams[0].focal) for c in cams]
            view, point, _ = obs
            obs = (view, point, np.concatenate([c.project(P) for c in cams]))
        free = np.ones(len(P), bool)
        free[::4] = False
        starts = [c.replace(position=tuple(np.asarray(c.position) + 0.05), focal=c.focal * 1.01) for c in cams]
        sol = core.solve_bundle(P + 0.02 * free[:, None], obs, starts, free_points=free, shared=shared)
        assert sol.converged
        assert np.abs(sol.points - P).max() < 1e-7
        assert max(abs(a.focal - b.focal) / b.focal for a, b in zip(sol.cameras, cams, strict=True)) < 1e-8


def test_a_shared_lens_distortion_solved_with_the_points():
    """Exact targets through a lens with k1: the shared focal and k1 solved with the poses and the free
    points land on the truth."""
    from core.distortion import Distortion

    rng = np.random.default_rng(12)
    cams, P, (view, point, _) = ring_scene(rng, 40, 3, 0.0)
    lens = Distortion("POLYNOMIAL", (-0.08, 0.0, 0.0))
    cams = [c.replace(focal=cams[0].focal, distortion=lens) for c in cams]
    targets = np.concatenate([c.project(P) for c in cams])
    free = np.ones(len(P), bool)
    free[::4] = False
    starts = [c.replace(focal=c.focal * 1.02, distortion=Distortion("POLYNOMIAL", (0.0, 0.0, 0.0)),
                        position=tuple(np.asarray(c.position) + 0.05)) for c in cams]  # fmt: skip
    X, valid = core.triangulate(starts, (view, point, targets))
    assert valid.all()
    sol = core.solve_bundle(np.where(free[:, None], X, P), (view, point, targets), starts, free_points=free,
                            shared=("focal", "distortion"), solve_distortion=("k1",))  # fmt: skip
    assert sol.converged, sol.message
    assert abs(sol.cameras[0].distortion.coefficients[0] + 0.08) < 1e-8
    assert np.abs(sol.points - P).max() < 1e-7 and sol.cost < 1e-12


def test_bad_input_refused():
    rng = np.random.default_rng(13)
    cams, P, (view, point, targets) = ring_scene(rng, 10, 3, 0.0)
    free = np.ones(len(P), bool)
    free[:3] = False
    with pytest.raises(ValueError, match="observed twice in one view"):
        core.solve_bundle(P, (np.r_[view, 0], np.r_[point, 0], np.r_[targets, targets[:1]]), cams, free_points=free)
    with pytest.raises(ValueError, match="views outside"):
        core.solve_bundle(P, (view + 1, point, targets), cams, free_points=free)
    with pytest.raises(ValueError, match="free_points must be"):
        core.solve_bundle(P, (view, point, targets), cams, free_points=free[:-1])
    with pytest.raises(ValueError, match="weights must be"):
        core.solve_bundle(P, (view, point, targets), cams, free_points=free, weights=-np.ones(len(view)))
    with pytest.raises(ValueError, match="lock_views takes"):
        core.solve_bundle(P, (view, point, targets), cams, free_points=free, lock_views=(7,))
    bad = targets.copy()
    bad[0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        core.triangulate(cams, (view, point, bad))
    # weights: a pin at weight 0 does not count (here one that is far off)
    far = targets.copy()
    far[5] += 50.0
    w = np.ones(len(view))
    w[5] = 0.0
    sol = core.solve_bundle(P, (view, point, far), cams, free_points=free, weights=w, shared=())
    assert sol.converged and np.abs(sol.points - P).max() < 1e-7
    assert np.hypot(*sol.residuals[5]) == pytest.approx(50.0 * math.sqrt(2), abs=1e-4)
