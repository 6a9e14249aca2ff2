"""P4Pf: the poses and focal lengths of a camera with a known principal point and square pixels that
see four world points at four image points, batched over samples. As in Larsson, Kukelova & Zheng
2017 ("Making minimal solvers for absolute pose estimation compact and robust", ICCV, Sec. 4; PoseLib's
p4pf), the camera matrix is solved linearly up to three unknowns and R's orthogonality gives three
quadrics in them (core.quadrics); the linear part here is written with projective depths.

P = diag(f, f, 1) [R t] up to scale, with rows P1, P2, P3, sees X_i at (x_i, y_i) when P X_i = s_i
(x_i, y_i, 1) for some s_i (homogeneous X_i; s_i is the depth, times the scale). For four points
off one plane the 4 x 4 matrix of the X_i is invertible, K its inverse, and every such P is
P1 = K diag(x) s, P2 = K diag(y) s, P3 = K s (read as columns: P1^T = K diag(x) s): all eight
projection equations hold for any s, four unknowns up to scale. The first three entries of
the rows, m1, m2, m3, must be orthogonal: with G = K3^T K3 (K3 = K's first three rows),
  m1 . m2 = s^T diag(x) G diag(y) s,  m1 . m3 = s^T diag(x) G s,  m2 . m3 = s^T diag(y) G s,
three quadrics in s = (a, b, c, 1) (each symmetrised), up to 8 real solutions. The fourth
condition, |m1| = |m2|, is left over: f_x = |m1| / |m3| and f_y = |m2| / |m3| agree at the true
solution of exact data and f is their mean; a sample's solutions are told apart by how well they
agree (`focal_ratio`). Points on one plane (K does not exist) are core.homography's.

Image points are centred on the principal point with square pixels (x = u - cx, y = (v - cy) /
aspect), conditioned by their mean distance; the world points by their centroid and rms spread.
"""

from __future__ import annotations

import numpy as np

from .gufuncs import det as _det
from .gufuncs import solve as _solve
from .quadrics import SOLUTIONS, solve_quadrics

__all__ = ["SOLUTIONS", "p4pf"]


@np.errstate(all="ignore")
def p4pf(image, points) -> tuple:
    """The cameras of each sample: image (B, 4, 2) centred square-pixel image points, points (B, 4, 3)
    world. Returns (f (B, 8), R (B, 8, 3, 3) world to camera, t (B, 8, 3) with (x, y) = f (R X +
    t)_xy / (R X + t)_z, focal_ratio (B, 8) = f_x / f_y, valid (B, 8)): the real solutions with a
    positive focal length and the four points in front; invalid where there are fewer, and for
    points on one plane (or otherwise degenerate samples)."""
    x = np.asarray(image, dtype=float)
    X = np.asarray(points, dtype=float)
    B = len(X)
    centre = X.mean(axis=1)
    d = X - centre[:, None]
    spread = np.sqrt((d * d).sum(axis=(1, 2)) / 4.0)
    spread = np.where(spread > 0.0, spread, 1.0)
    Xh = np.ones((B, 4, 4))
    Xh[:, :, :3] = d / spread[:, None, None]  # rows: the homogeneous points
    f0 = np.sqrt((x * x).sum(axis=2)).mean(axis=1)
    f0 = np.where(f0 > 0.0, f0, 1.0)
    u, v = x[:, :, 0] / f0[:, None], x[:, :, 1] / f0[:, None]

    # K = Xh^-1 (P X_i = s_i (x_i, y_i, 1) for every s), its columns solved one by one.
    flat = ~(np.abs(_det(Xh)) > 1e-9)  # the points on one plane, conditioned to unit spread
    Xh[flat] = np.eye(4)
    K = _solve(Xh[:, None], np.broadcast_to(np.eye(4), (B, 4, 4))).transpose(0, 2, 1)
    K3 = K[:, :3]
    G = np.einsum("bki,bkj->bij", K3, K3)
    # the three quadrics s^T Q s in s = (a, b, c, 1), Q symmetric
    Q = np.stack([G * (u[:, :, None] * v[:, None, :] + v[:, :, None] * u[:, None, :]) / 2.0,
                  G * (u[:, :, None] + u[:, None, :]) / 2.0,
                  G * (v[:, :, None] + v[:, None, :]) / 2.0], axis=1)  # fmt: skip
    coefficients = np.stack([Q[..., 0, 0], 2 * Q[..., 0, 1], 2 * Q[..., 0, 2], Q[..., 1, 1], 2 * Q[..., 1, 2],
                             Q[..., 2, 2], 2 * Q[..., 0, 3], 2 * Q[..., 1, 3], 2 * Q[..., 2, 3], Q[..., 3, 3]],
                            axis=2)  # fmt: skip
    abc, real = solve_quadrics(coefficients)  # (B, 8, 3)
    s = np.concatenate([abc, np.ones((B, SOLUTIONS, 1))], axis=2)

    # P's rows (B, 8, 3, 4): P1 = K diag(x) s, P2 = K diag(y) s, P3 = K s
    P = np.einsum("bij,bskj->bski", K, np.stack([s * u[:, None], s * v[:, None], s], axis=2))
    M = P[..., :3]
    sign = np.where(np.linalg.det(M) < 0.0, -1.0, 1.0)
    norms = np.sqrt((M * M).sum(axis=3))  # (B, 8, 3): f_x k, f_y k, k
    fx, fy = norms[..., 0] / norms[..., 2], norms[..., 1] / norms[..., 2]
    rows = np.stack([fx, fy, np.ones_like(fx)], axis=2) * norms[..., 2:3] * sign[..., None]
    R = M / rows[..., None]
    t = P[..., 3] / rows
    f = 0.5 * (fx + fy) * f0[:, None]
    # back to the world: X_n = (X - centre) / spread, so t_world = spread t - R centre
    t = spread[:, None, None] * t - np.einsum("bsij,bj->bsi", R, centre)
    depth = np.einsum("bsj,bkj->bsk", R[..., 2, :], X) + t[..., 2:3]
    valid = real & ~flat[:, None] & (f > 0.0) & np.isfinite(f) & (depth > 0.0).all(axis=2)
    valid &= np.isfinite(R).all(axis=(2, 3)) & np.isfinite(t).all(axis=2)
    return f, R, t, fx / fy, valid
