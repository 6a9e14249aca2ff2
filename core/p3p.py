"""P3P: the poses of a calibrated camera that see three world points along three given rays, batched
over samples (Persson & Nordberg 2018, "Lambda Twist: An Accurate Fast Robust Perspective Three
Point (P3P) Solver", ECCV; the method as PoseLib's p3p_lambdatwist implements it, with the paper's
two slips corrected there: the cubic's c1 and c2 exchanged, a sign in the eigen step).

The depths lambda_i > 0 along the unit rays y_i satisfy the law of cosines, the three quadrics
Q_ij: lambda_i^2 + lambda_j^2 - 2 b_ij lambda_i lambda_j = a_ij (a_ij = |x_i - x_j|^2, b_ij = y_i .
y_j). Two homogeneous combinations D1 = a23 Q12 - a12 Q23 and D2 = a23 Q13 - a13 Q23 span a pencil;
its degenerate member D0 = D1 + gamma D2 (det = 0: a cubic in gamma, any real root) is a pair of
planes through the origin, each giving one depth linearly in the other two, then one quadratic in
tau (a depth ratio): up to 4 poses. The depths are polished by Gauss-Newton on the three quadrics,
and the rotation follows from two edges of the triangle and their cross product in the world and
in the camera.

Everything is numpy on (B,) and (B, 4) arrays, one operation for all samples at once (the cost of
a batch is a fixed number of numpy calls: RANSAC's hypotheses, core.ransac).
"""

from __future__ import annotations

import numpy as np

from .gufuncs import det as _det
from .gufuncs import eigh as _eigh

SOLUTIONS = 4  # at most, per sample
_NEWTON = 1  # Gauss-Newton steps on the depths (Lambda Twist's refinement)


@np.errstate(all="ignore")
def p3p(rays, points) -> tuple:
    """The poses lambda_i y_i = R x_i + t (lambda_i > 0) for each sample: rays (B, 3, 3), row i the
    unit ray of point i in the camera frame; points (B, 3, 3), row i world point i. Returns (R
    (B, 4, 3, 3) world to camera, t (B, 4, 3), valid (B, 4) bool): the real solutions with the
    three points in front, False where there are fewer (no real root, collinear points, rays
    that coincide, anything not finite)."""
    y = np.asarray(rays, dtype=float)
    X = np.asarray(points, dtype=float)
    B = len(X)
    edges = X[:, [0, 0, 1]] - X[:, [1, 2, 2]]  # x1 - x2, x1 - x3, x2 - x3
    a = np.einsum("bki,bki->kb", edges, edges)
    scale = np.sqrt(a.max(axis=0))  # the law of cosines in units of the largest distance
    a = a / (scale * scale)
    a12, a13, a23 = a
    b12, b13, b23 = np.einsum("bki,bki->kb", y[:, [0, 0, 1]], y[:, [1, 2, 2]])

    # The pencil (Lambda Twist's D1, D2), and det(D1 + g D2) = c0 + c1 g + c2 g^2 + c3 g^3 from its
    # values at g = 0, 1, -1 and its leading coefficient det D2.
    D = np.zeros((4, B, 3, 3))
    D1, D2 = D[0], D[1]
    D1[:, 0, 0], D1[:, 1, 1], D1[:, 2, 2] = a23, a23 - a12, -a12
    D1[:, 0, 1] = D1[:, 1, 0] = -a23 * b12
    D1[:, 1, 2] = D1[:, 2, 1] = a12 * b23
    D2[:, 0, 0], D2[:, 1, 1], D2[:, 2, 2] = a23, -a13, a23 - a13
    D2[:, 0, 2] = D2[:, 2, 0] = -a23 * b13
    D2[:, 1, 2] = D2[:, 2, 1] = a13 * b23
    D[2] = D1 + D2
    D[3] = D1 - D2
    c0, c3, p_plus, p_minus = _det(D)
    c2 = 0.5 * (p_plus + p_minus) - c0
    c1 = 0.5 * (p_plus - p_minus) - c3
    # The better-scaled of det(D1 + g D2) and det(D2 + m D1) = c3 + c2 m + c1 m^2 + c0 m^3.
    swap = np.abs(c3) < np.abs(c0)
    lead = np.where(swap, c0, c3)
    g = cubic_root(np.where(swap, c1, c2) / lead, np.where(swap, c2, c1) / lead, np.where(swap, c3, c0) / lead)
    g = np.where(np.isfinite(g), g, 0.0)[:, None, None]
    D0 = np.where(swap[:, None, None], D2 + g * D1, D1 + g * D2)

    # D0 = w0 e0 e0^T + w2 e2 e2^T, w0 < 0 < w2 (its zero eigenvalue between): the planes (e0 -+ s e2) . L = 0,
    # s^2 = -w2 / w0. Eigenvalues of one sign leave no real plane: no solution.
    w, V = _eigh(D0)
    planes = (w[:, 0] < 0.0) & (w[:, 2] > 0.0)
    s = np.sqrt(np.where(planes, -w[:, 2] / w[:, 0], 0.0))
    u = V[:, None, :, 0] + np.multiply.outer(s, [-1.0, 1.0])[:, :, None] * V[:, None, :, 2]  # (B, 2, 3)
    lam, ok = _depths_on_planes(u, a12, a13, a23, b12, b13, b23)  # (3, B, 4), (B, 4)
    ok &= planes[:, None]
    lam = _polish(lam, a12, a13, a23, b12, b13, b23)
    ok &= (lam > 0.0).all(axis=0) & np.isfinite(lam).all(axis=0)

    # The pose: the triangle's edges x1 - x2, x1 - x3 and their cross product, world and camera.
    lam = lam * scale[:, None]
    Yp = lam[:, :, :, None] * y.transpose(1, 0, 2)[:, :, None, :]  # (3, B, 4, 3): lambda_i y_i
    v1, v2 = Yp[0] - Yp[1], Yp[0] - Yp[2]
    Yc = np.stack([v1, v2, _cross(v1, v2)], axis=3)  # (B, 4, 3, 3), columns
    e1, e2 = edges[:, 0], edges[:, 1]
    n = _cross(e1, e2)
    volume = np.einsum("bi,bi->b", n, n)  # the determinant of [e1, e2, n]
    flat = ~(volume > 1e-24 * scale**4)  # collinear points: no triangle to carry the rotation
    inverse = np.stack([_cross(e2, n), _cross(n, e1), n], axis=1) / np.where(flat, 1.0, volume)[:, None, None]
    R = Yc @ inverse[:, None]
    t = Yp[0] - np.einsum("bkij,bj->bki", R, X[:, 0])
    # a rotation (the depths make the camera's triangle congruent to the world's; where the rays
    # cannot, as three rays in one, R collapses and its determinant says so)
    det = np.einsum("bki,bki->bk", R[..., 0], _cross(R[..., 1], R[..., 2]))
    ok &= ~flat[:, None] & (np.abs(det - 1.0) < 1e-6) & np.isfinite(t).all(axis=2)
    return R, t, ok


def _cross(a, b) -> np.ndarray:
    """a x b over the last axis (np.cross without its axis bookkeeping)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


@np.errstate(all="ignore")
def cubic_root(p2, p1, p0) -> np.ndarray:
    """A real root of t^3 + p2 t^2 + p1 t + p0 (each (B,)): Cardano's where one root is real, else the
    largest of the trigonometric form's three, polished by a Newton step."""
    a = p1 - p2 * p2 / 3.0  # the depressed cubic t^3 + a t + b, t = x + p2 / 3
    b = (2.0 * p2**3 - 9.0 * p2 * p1) / 27.0 + p0
    disc = b * b / 4.0 + a**3 / 27.0
    r = np.sqrt(np.maximum(disc, 0.0))
    one = np.cbrt(-0.5 * b + r) + np.cbrt(-0.5 * b - r)
    arg = np.clip(1.5 * b / a * np.sqrt(-3.0 / a), -1.0, 1.0)
    three = 2.0 * np.sqrt(np.maximum(-a / 3.0, 0.0)) * np.cos(np.arccos(arg) / 3.0)
    x = np.where(disc > 0.0, one, three) - p2 / 3.0
    step = (((x + p2) * x + p1) * x + p0) / ((3.0 * x + 2.0 * p2) * x + p1)
    return np.where(np.isfinite(step), x - step, x)


def _depths_on_planes(u, a12, a13, a23, b12, b13, b23) -> tuple:
    """The depths (3, B, 4) on the two planes u (B, 2, 3) . L = 0, two roots each, and which are real
    and positive (B, 4). On each plane lambda_1 is eliminated linearly (lambda_1 = (w0 + w1 tau)
    lambda_2, tau = lambda_3 / lambda_2) where |u_1| >= |u_2|, else lambda_2, by the same formulas
    with points 1 and 2 exchanged. The pencil's member a13 Q12 - a12 Q13 (its restriction to the
    plane is every member's, up to a factor) is then a quadratic in tau, and the scale comes from
    the distance of points 2 and 3 (Lambda Twist's last step)."""
    swap = np.abs(u[:, :, 0]) < np.abs(u[:, :, 1])  # (B, 2): exchange points 1 and 2 on this plane
    a13, a23, b13, b23 = (v[:, None] for v in (a13, a23, b13, b23))
    a12, b12 = a12[:, None], b12[:, None]
    a13, a23 = np.where(swap, a23, a13), np.where(swap, a13, a23)
    b13, b23 = np.where(swap, b23, b13), np.where(swap, b13, b23)
    u1, u2 = np.where(swap, u[:, :, 1], u[:, :, 0]), np.where(swap, u[:, :, 0], u[:, :, 1])
    w0, w1 = -u2 / u1, -u[:, :, 2] / u1
    d = a13 - a12
    qa = (d * w1 + 2.0 * a12 * b13) * w1 - a12
    qb = 2.0 * (d * w0 * w1 - a13 * b12 * w1 + a12 * b13 * w0)
    qc = (d * w0 - 2.0 * a13 * b12) * w0 + a13
    disc = qb * qb - 4.0 * qa * qc
    tol = 1e-12 * np.maximum(qb * qb, np.abs(4.0 * qa * qc))
    sq = np.sqrt(np.maximum(disc, 0.0))
    tau1 = 2.0 * qc / np.where(qb > 0.0, -qb - sq, -qb + sq)  # the stable one of the two forms
    tau = np.stack([tau1, qc / (qa * tau1)], axis=2)  # (B, 2 planes, 2 roots)
    ok = (disc >= -tol)[:, :, None] & (tau > 0.0)
    ok[:, :, 1] &= disc > tol  # a double root once
    l2 = np.sqrt(a23[:, :, None] / (tau * (tau - 2.0 * b23[:, :, None]) + 1.0))
    l1 = (w0[:, :, None] + w1[:, :, None] * tau) * l2
    s = swap[:, :, None]
    lam = np.stack([np.where(s, l2, l1), np.where(s, l1, l2), tau * l2]).reshape(3, len(u), 4)
    ok = ok.reshape(len(u), 4) & np.isfinite(lam).all(axis=0) & (lam > 0.0).all(axis=0)
    return np.where(ok, lam, 1.0), ok


def _polish(lam, a12, a13, a23, b12, b13, b23) -> np.ndarray:
    """Gauss-Newton on the three quadrics r_ij = l_i^2 + l_j^2 - 2 b_ij l_i l_j - a_ij (Lambda Twist's
    refinement of the depths), the 3 x 3 steps by Cramer's rule; a step is taken where it is finite."""
    a12, a13, a23, b12, b13, b23 = (v[:, None] for v in (a12, a13, a23, b12, b13, b23))
    for _ in range(_NEWTON):
        l1, l2, l3 = lam
        r1 = l1 * l1 + l2 * l2 - 2.0 * b12 * l1 * l2 - a12
        r2 = l1 * l1 + l3 * l3 - 2.0 * b13 * l1 * l3 - a13
        r3 = l2 * l2 + l3 * l3 - 2.0 * b23 * l2 * l3 - a23
        # J = [[p, q, 0], [r, 0, s], [0, v, w]] (half the derivatives; the residuals halved with them)
        p, q = l1 - b12 * l2, l2 - b12 * l1
        r, s = l1 - b13 * l3, l3 - b13 * l1
        v, w = l2 - b23 * l3, l3 - b23 * l2
        det = -p * s * v - q * r * w
        h1, h2, h3 = 0.5 * r1, 0.5 * r2, 0.5 * r3
        step = np.stack([(-s * v * h1 - q * w * h2 + q * s * h3), (-r * w * h1 + p * w * h2 - p * s * h3),
                         (r * v * h1 - p * v * h2 - q * r * h3)]) / det  # fmt: skip
        lam = np.where(np.isfinite(step), lam - step, lam)
    return lam
