"""The minimal solvers RANSAC's hypotheses come from (core.p3p, core.quadrics, core.p4pf,
core.homography): exact on noise-free random configurations (every real solution found, the true
one among them to 1e-9), and degenerate samples refused rather than answered with garbage."""

import numpy as np

from core import quaternion
from core.homography import homographies, plane_poses
from core.p3p import p3p
from core.p4pf import p4pf
from core.quadrics import solve_quadrics

B = 400  # random configurations per test


def rotations(rng, n):
    return np.array([quaternion.to_matrix(quaternion.normalize(rng.normal(size=4))) for _ in range(n)])


def poses(rng, n, k):
    """n random poses, each seeing k world points in a unit box about 5 units in front of it."""
    R = rotations(rng, n)
    t = rng.uniform(-0.5, 0.5, (n, 3))
    t[:, 2] += 5.0
    X = rng.uniform(-1.0, 1.0, (n, k, 3))
    return R, t, X


def in_camera(R, t, X):
    return np.einsum("bij,bkj->bki", R, X) + t[:, None]


def pose_error(R, t, R0, t0):
    """(B, S) the largest entry difference of R and of t relative to |t0|."""
    return np.maximum(np.abs(R - R0[:, None]).max(axis=(2, 3)),
                      np.abs(t - t0[:, None]).max(axis=2) / np.linalg.norm(t0, axis=1)[:, None])  # fmt: skip


def law_of_cosines_solutions(rays, X, starts):
    """Every real positive solution of the three depth equations, by Newton from many starts (an
    independent count for P3P)."""
    a = [np.sum((X[i] - X[j]) ** 2) for i, j in ((0, 1), (0, 2), (1, 2))]
    b = [rays[i] @ rays[j] for i, j in ((0, 1), (0, 2), (1, 2))]
    lam = starts.copy()
    for _ in range(60):
        l1, l2, l3 = lam.T
        r = np.stack([l1**2 + l2**2 - 2 * b[0] * l1 * l2 - a[0], l1**2 + l3**2 - 2 * b[1] * l1 * l3 - a[1],
                      l2**2 + l3**2 - 2 * b[2] * l2 * l3 - a[2]], axis=1)  # fmt: skip
        z = np.zeros_like(l1)
        J = np.stack([np.stack([2 * (l1 - b[0] * l2), 2 * (l2 - b[0] * l1), z], 1),
                      np.stack([2 * (l1 - b[1] * l3), z, 2 * (l3 - b[1] * l1)], 1),
                      np.stack([z, 2 * (l2 - b[2] * l3), 2 * (l3 - b[2] * l2)], 1)], 1)  # fmt: skip
        ok = np.abs(np.linalg.det(J)) > 1e-12
        step = np.zeros_like(lam)
        step[ok] = np.linalg.solve(J[ok], r[ok][:, :, None])[:, :, 0]
        lam = lam - np.clip(step, -1.0, 1.0)
    l1, l2, l3 = lam.T
    r = np.abs(np.stack([l1**2 + l2**2 - 2 * b[0] * l1 * l2 - a[0], l1**2 + l3**2 - 2 * b[1] * l1 * l3 - a[1],
                         l2**2 + l3**2 - 2 * b[2] * l2 * l3 - a[2]], axis=1)).max(axis=1)  # fmt: skip
    found = []
    for s in lam[(r < 1e-10) & (lam > 0).all(axis=1)]:
        if not any(np.abs(s - q).max() < 1e-6 for q in found):
            found.append(s)
    return found


def test_p3p_finds_the_true_pose_and_only_real_ones(rng):
    R0, t0, X = poses(rng, B, 3)
    Xc = in_camera(R0, t0, X)
    rays = Xc / np.linalg.norm(Xc, axis=2, keepdims=True)
    R, t, ok = p3p(rays, X)
    err = np.where(ok, pose_error(R, t, R0, t0), np.inf)
    assert (err.min(axis=1) < 1e-9).all()
    # every solution given is one: a rotation, and the three points seen along their rays in front
    assert np.abs(np.einsum("bsji,bsjk->bsik", R, R) - np.eye(3))[ok].max() < 1e-9
    assert np.abs(np.linalg.det(R)[ok] - 1.0).max() < 1e-9
    seen = np.einsum("bsij,bkj->bski", R, X) + t[:, :, None]
    assert (seen[..., 2][ok] > 0).all()
    along = seen / np.linalg.norm(seen, axis=3, keepdims=True)
    assert np.abs(along - rays[:, None])[ok].max() < 1e-9


def test_p3p_finds_every_real_solution(rng):
    R0, t0, X = poses(rng, 60, 3)
    Xc = in_camera(R0, t0, X)
    rays = Xc / np.linalg.norm(Xc, axis=2, keepdims=True)
    R, t, ok = p3p(rays, X)
    for b in range(60):
        depths = [np.linalg.norm(X[b] @ R[b, s].T + t[b, s], axis=1) for s in np.flatnonzero(ok[b])]
        starts = rng.uniform(0.0, 12.0, (1500, 3))
        for truth in law_of_cosines_solutions(rays[b], X[b], starts):
            assert any(np.abs(d - truth).max() < 1e-6 for d in depths), (b, truth, depths)


def test_p3p_refuses_collinear_points_and_rays_that_coincide(rng):
    R0, t0, X = poses(rng, 50, 3)
    X[:, 2] = 0.3 * X[:, 0] + 0.7 * X[:, 1]  # on the line through the other two
    Xc = in_camera(R0, t0, X)
    rays = Xc / np.linalg.norm(Xc, axis=2, keepdims=True)
    assert not p3p(rays, X)[2].any()
    R0, t0, X = poses(rng, 50, 3)
    Xc = in_camera(R0, t0, X)
    rays = Xc / np.linalg.norm(Xc, axis=2, keepdims=True)
    rays[:, 1] = rays[:, 2] = rays[:, 0]  # three points not on a line seen along one ray: no pose sees them
    assert not p3p(rays, X)[2].any()


def test_three_quadrics_every_real_solution_and_a_planted_one(rng):
    C = rng.normal(size=(B, 3, 10))
    v0 = rng.normal(size=(B, 3))
    x, y, z = v0.T
    monomials = np.stack([x * x, x * y, x * z, y * y, y * z, z * z, x, y, z, np.ones(B)], axis=1)
    C[:, :, 9] -= np.einsum("bkm,bm->bk", C, monomials)  # v0 is a root of all three
    S, ok = solve_quadrics(C)
    assert (np.where(ok, np.abs(S - v0[:, None]).max(axis=2), np.inf).min(axis=1) < 1e-9).all()
    for b in range(40):  # Newton from many starts finds no real root the solver missed
        for root in _newton_roots(C[b], rng.normal(size=(2000, 3)) * 3.0):
            assert (np.abs(S[b][ok[b]] - root).max(axis=1) < 1e-6).any(), (b, root)


def _newton_roots(C, starts):
    v = starts.copy()
    for _ in range(60):
        x, y, z = v.T
        one, zero = np.ones_like(x), np.zeros_like(x)
        mon = np.stack([x * x, x * y, x * z, y * y, y * z, z * z, x, y, z, one], axis=1)
        r = mon @ C.T
        J = np.stack([np.stack([2 * x, y, z, zero, zero, zero, one, zero, zero, zero], 1) @ C.T,
                      np.stack([zero, x, zero, 2 * y, z, zero, zero, one, zero, zero], 1) @ C.T,
                      np.stack([zero, zero, x, zero, y, 2 * z, zero, zero, one, zero], 1) @ C.T], axis=2)  # fmt: skip
        ok = np.abs(np.linalg.det(J)) > 1e-12
        step = np.zeros_like(v)
        step[ok] = np.linalg.solve(J[ok], r[ok][:, :, None])[:, :, 0]
        v = v - np.clip(step, -1.0, 1.0)
    x, y, z = v.T
    mon = np.stack([x * x, x * y, x * z, y * y, y * z, z * z, x, y, z, np.ones_like(x)], axis=1)
    good = v[np.abs(mon @ C.T).max(axis=1) < 1e-10 * np.abs(C).max()]
    found = []
    for s in good:
        if not any(np.abs(s - q).max() < 1e-6 for q in found):
            found.append(s)
    return found


def test_p4pf_finds_the_true_camera(rng):
    R0, t0, X = poses(rng, B, 4)
    f0 = rng.uniform(300.0, 3000.0, B)
    Xc = in_camera(R0, t0, X)
    x = f0[:, None, None] * Xc[:, :, :2] / Xc[:, :, 2:]
    f, R, t, ratio, ok = p4pf(x, X)
    # four points close to one plane condition any P4Pf badly: the well-conditioned configurations
    Xh = np.concatenate([X - X.mean(axis=1, keepdims=True), np.ones((B, 4, 1))], axis=2)
    fine = np.linalg.cond(Xh) < 100.0
    assert fine.mean() > 0.8
    err = np.maximum(pose_error(R, t, R0, t0), np.abs(f / f0[:, None] - 1.0))
    best = np.where(ok, err, np.inf).min(axis=1)
    assert (best[fine] < 1e-9).all()
    assert (best < 1e-6).all()
    # the true one has f_x = f_y; every solution given is a rotation (as orthogonal as the quadrics
    # are solved) with the four points in front
    assert (np.abs(np.where(ok & (err < 1e-9), ratio, 1.0) - 1.0) < 1e-9).all()
    assert np.abs(np.einsum("bsji,bsjk->bsik", R, R) - np.eye(3))[ok].max() < 1e-7
    assert np.abs(np.linalg.det(R)[ok] - 1.0).max() < 1e-7
    depth = np.einsum("bsj,bkj->bsk", R[..., 2, :], X) + t[..., 2:3]
    assert (depth[ok] > 0).all()


def test_p4pf_refuses_four_points_on_a_plane(rng):
    R0, t0, X = poses(rng, 50, 4)
    X[:, :, 2] = 0.2 * X[:, :, 0] - 0.4 * X[:, :, 1] + 0.1
    Xc = in_camera(R0, t0, X)
    x = 1000.0 * Xc[:, :, :2] / Xc[:, :, 2:]
    f, R, t, ratio, ok = p4pf(x, X)
    assert not ok.any()


def test_homography_pose_and_focal_of_a_plane(rng):
    R0, t0, _ = poses(rng, B, 0)
    ab = rng.uniform(-1.0, 1.0, (B, 4, 2))
    X = np.concatenate([ab, np.zeros((B, 4, 1))], axis=2)
    f0 = rng.uniform(300.0, 3000.0, B)
    Xc = in_camera(R0, t0, X)
    x = f0[:, None, None] * Xc[:, :, :2] / Xc[:, :, 2:]
    H, good = homographies(ab, x)
    assert good.all()
    f, R, t, ok = plane_poses(H)
    assert ok.all()
    assert np.abs(R - R0).max() < 1e-8 and np.abs(f / f0 - 1.0).max() < 1e-8
    assert (np.abs(t - t0).max(axis=1) / np.linalg.norm(t0, axis=1)).max() < 1e-8
    f, R, t, ok = plane_poses(H, f0)  # the focal known
    assert ok.all() and np.abs(R - R0).max() < 1e-9 and np.abs(t - t0).max() < 1e-8


def test_homography_refuses_three_points_on_a_line_and_a_face_on_plane_leaves_the_focal(rng):
    R0, t0, _ = poses(rng, 50, 0)
    ab = rng.uniform(-1.0, 1.0, (50, 4, 2))
    ab[:, 2] = 0.5 * (ab[:, 0] + ab[:, 1])
    X = np.concatenate([ab, np.zeros((50, 4, 1))], axis=2)
    Xc = in_camera(R0, t0, X)
    assert not homographies(ab, 1000.0 * Xc[:, :, :2] / Xc[:, :, 2:])[1].any()
    # seen face-on (R = I): the focal is undetermined, with it known the pose is exact
    ab = rng.uniform(-1.0, 1.0, (50, 4, 2))
    X = np.concatenate([ab, np.zeros((50, 4, 1))], axis=2)
    t0 = np.tile([0.1, -0.2, 5.0], (50, 1))
    Xc = X + t0[:, None]
    H, good = homographies(ab, 1000.0 * Xc[:, :, :2] / Xc[:, :, 2:])
    assert good.all()
    assert not plane_poses(H, extent=1000.0)[3].any()
    f, R, t, ok = plane_poses(H, 1000.0)
    assert ok.all() and np.abs(R - np.eye(3)).max() < 1e-9 and np.abs(t - t0).max() < 1e-8
