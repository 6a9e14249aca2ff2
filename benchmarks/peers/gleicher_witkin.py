"""Gleicher & Witkin (1992), "Through-the-lens camera control": parameters (f, t, q), q a non-unit
quaternion, X = R(q / |q|) (P + t), t = -C; the step dx = J^T lambda with (J J^T) lambda = -F, a
2m x 2m system (so m <= MAX_M only)."""

from __future__ import annotations

import math

import numpy as np

from benchmarks import scenes
from benchmarks.peers import MAX_ITERATIONS, Outcome

MAX_M = 1000  # the 2m x 2m solve: 2000 x 2000 at m = 1000, 3.2 GB at m = 10000
TOLERANCE = 1e-12  # the same relative change of the cost as core's default stop


def _quaternion_matrix(q):
    """R(q / |q|) of a non-unit quaternion (w, x, y, z), and dR/dq_k for k = w, x, y, z.

    R = M(q) / |q|^2 with M the homogeneous quadratic form, so dR/dq_k = (dM/dq_k - 2 q_k R) / |q|^2.
    """
    w, x, y, z = q
    n2 = w * w + x * x + y * y + z * z
    M = np.array(
        [
            [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
        ]
    )
    R = M / n2
    dM = 2.0 * np.array(
        [
            [[w, -z, y], [z, w, -x], [-y, x, w]],
            [[x, y, z], [y, -x, -w], [z, w, -x]],
            [[-y, x, w], [x, y, z], [-w, z, -y]],
            [[-z, -w, x], [w, -z, y], [x, y, z]],
        ]
    )
    dR = (dM - 2.0 * np.asarray(q)[:, None, None] * R) / n2
    return R, dR


def residual_and_jacobian(params, points, targets, pp):
    """F = projection - target as (2m,), rows (u_1, v_1, u_2, ...), and the 2m x 8 Jacobian over
    (f, t_x, t_y, t_z, q_w, q_x, q_y, q_z)."""
    f, t, q = params[0], params[1:4], params[4:8]
    R, dR = _quaternion_matrix(q)
    Pt = points + t
    X = Pt @ R.T
    iz = 1.0 / X[:, 2]
    x, y = X[:, 0] * iz, X[:, 1] * iz
    F = np.empty((len(points), 2))
    F[:, 0] = f * x + pp[0] - targets[:, 0]
    F[:, 1] = f * y + pp[1] - targets[:, 1]

    # d(u, v) = f / Z (dX - x dZ, dY - y dZ) for a change dX of the camera-frame point.
    def image_rows(dX):  # dX: (m, 3) -> (m, 2)
        return (f * iz)[:, None] * (dX[:, :2] - np.stack([x, y], axis=1) * dX[:, 2:3])

    J = np.empty((len(points), 2, 8))
    J[:, 0, 0], J[:, 1, 0] = x, y
    for j in range(3):  # dX/dt_j = column j of R, the same for every point
        J[:, :, 1 + j] = image_rows(np.broadcast_to(R[:, j], X.shape))
    for k in range(4):  # dX/dq_k = dR/dq_k (P + t)
        J[:, :, 4 + k] = image_rows(Pt @ dR[k].T)
    return F.reshape(-1), J.reshape(-1, 8)


def make8(points, targets, start):
    pp = np.asarray(start.principal_point)
    x0 = np.concatenate([[start.focal], -np.asarray(start.position), start.rotation])

    def run():
        x = x0.copy()
        F, J = residual_and_jacobian(x, points, targets, pp)
        cost = float(F @ F)
        converged = False
        iterations = 0
        while iterations < MAX_ITERATIONS:
            iterations += 1
            # Eq. (3) with x0_dot = 0: dx = J^T lambda, (J J^T) lambda = -F. J J^T is 2m x 2m of
            # rank <= 7 (8 parameters, |q| does not matter), singular for m >= 4: least squares.
            lam = np.linalg.lstsq(J @ J.T, -F, rcond=None)[0]
            x = x + J.T @ lam
            F, J = residual_and_jacobian(x, points, targets, pp)
            new = float(F @ F)
            if not math.isfinite(new):
                break
            # The stop core uses too: the error no longer changes.
            converged = abs(cost - new) <= TOLERANCE * cost
            cost = new
            if converged:
                break
        return x, converged, iterations

    def finish(out):
        x, converged, iterations = out
        R, _ = _quaternion_matrix(x[4:8])
        return Outcome(float(x[0]), R, -x[1:4], converged, iterations)

    return run, finish


def check_jacobian():
    """The hand-written Jacobian against central differences on a small scene (a guard)."""
    truth, start = scenes.cameras(np.random.default_rng(scenes.SEED))
    points, targets = scenes.scene(5, truth)
    pp = np.asarray(start.principal_point)
    x = np.concatenate([[start.focal], -np.asarray(start.position), 1.3 * np.asarray(start.rotation)])
    _, J = residual_and_jacobian(x, points, targets, pp)
    num = np.empty_like(J)
    for k in range(8):
        h = 1e-6 * max(1.0, abs(x[k]))
        e = np.zeros(8)
        e[k] = h
        plus = residual_and_jacobian(x + e, points, targets, pp)[0]
        minus = residual_and_jacobian(x - e, points, targets, pp)[0]
        num[:, k] = (plus - minus) / (2 * h)
    err = np.max(np.abs(J - num)) / np.max(np.abs(J))
    if err > 1e-6:
        raise RuntimeError(f"Gleicher-Witkin Jacobian disagrees with finite differences ({err:.2e})")
