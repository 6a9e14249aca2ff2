"""The damped Newton refinement from one start (Sec. 4-6 of the paper, made dependable).

J(x) dx = -F(x) solved in the least-squares sense, the rotation integrated with the exponential
map (Sec. 4.1). Added: Levenberg-Marquardt damping with step acceptance (a step is taken only
when it lowers the weighted error), so over-constrained systems descend to the optimum; the damped
step comes from the eigen- or singular-value basis so that a rank-deficient (under-constrained)
system takes the minimum-norm step of Sec. 5.1 and the camera moves as little as it can.
"""

from __future__ import annotations

import math

import numpy as np

from . import quaternion
from .alignment import align_rotation, target_rays
from .camera import Camera
from .jacobian import full_jacobian, normal_equations
from .problem import Problem
from .solution import Solution


def refine(problem: Problem, camera: Camera, max_iterations=100, tolerance=1e-12, start_name="given") -> Solution:
    """The damped Newton iteration from `camera` on `problem`."""
    P, T, w, locked, stiff = problem.points, problem.targets, problem.weights, problem.locked, problem.stiffness
    free = list(problem.free)
    active = problem.active
    ortho = camera.orthographic
    f = camera.focal
    q = camera.rotation
    C = np.array(camera.position)
    a = camera.aspect
    pp = np.array(camera.principal_point)
    # Equal weights do not change the least-squares solution: skip the row scaling then.
    rows_w = None if np.all(w == w[0]) else np.repeat(w, 2)
    everyone = bool(np.all(active))
    ratio = np.array([1.0, a])
    pp0 = pp
    offset = pp0 - T  # principal point minus targets, while the principal point is not solved

    def evaluate(f, R, C, pp):
        """F(x) = V_P(x) - H_0 (Sec. 4.2) as (m, 2) pixels, the camera-frame points, and how many
        active points are at or behind the lens (their depth is clamped, never divided by)."""
        X = (P - C) @ R.T
        if ortho:
            h = X[:, :2] * f
            behind = 0
        else:
            z = X[:, 2]
            behind = int(np.count_nonzero((z if everyone else z[active]) <= floor))
            if behind:
                X[:, 2] = z = np.maximum(z, floor)
            h = X[:, :2] * (f / z)[:, None]
        if a != 1.0:
            h *= ratio
        h += offset if pp is pp0 else pp - T
        return h, X, behind

    def weighted(h):
        r = h.reshape(-1)
        return r if rows_w is None else r * rows_w

    R = quaternion.to_matrix(q)
    X0 = P[active] - C
    scale = math.sqrt(float(np.einsum("ij,ij->", X0, X0)) / len(X0)) or 1.0  # rms distance to the points
    if ortho:
        spread = P[active] - P[active].mean(axis=0)
        scale = math.sqrt(float(np.einsum("ij,ij->", spread, spread)) / len(X0)) or scale
    floor = 1e-9 * scale  # a depth below this counts as behind the camera
    h, X, behind = evaluate(f, R, C, pp)
    message = ""
    if behind and "rotation" not in locked:
        # Points behind the start camera: re-aim it first (closed form), then iterate.
        R_try = align_rotation(P[active], C, target_rays(T[active], f, pp, a), w[active])
        if R_try is not None:
            q_try = quaternion.from_matrix(R_try)
            R_try = quaternion.to_matrix(q_try)
            h_try, X_try, behind_try = evaluate(f, R_try, C, pp)
            if behind_try < behind or (behind_try == behind and _sq(weighted(h_try)) < _sq(weighted(h))):
                q, R, h, X, behind = q_try, R_try, h_try, X_try, behind_try
                message = "re-aimed the start camera (points were behind it); "

    # Column weights (Sec. 5.2): scaled unknowns y = D dx, so J_s = J D^-1.
    D = np.array(
        [stiff["focal"] / f]
        + [stiff["position"] / scale] * 3
        + [stiff["rotation"]] * 3
        + [stiff["principal_point"] / (f * (scale if ortho else 1.0))] * 2
    )
    inv_d = 1.0 / D[free]
    d_scale = np.outer(inv_d, inv_d)
    w_rows = None if rows_w is None else w
    n_params = 9 if 7 in free else 7
    r = weighted(h)
    cost = _sq(r)
    # A cost this small is zero to the arithmetic: pixels carry ~1e-16 relative round-off.
    exact = len(r) * (1e-13 * (f * (scale if ortho else 1.0) + float(np.max(np.abs(T)))) * float(w.max())) ** 2
    lam = None
    nu = 2.0
    iterations = 0
    converged = False
    if not free:
        converged, message = True, message + "everything is locked"
    elif cost <= exact:
        converged, message = True, message + "already on target"

    while not converged and iterations < max_iterations:
        iterations += 1
        basis, s2, c, A, g = _linear_system(X, R, f, a, ortho, h, r, w_rows, free, n_params, inv_d, d_scale)
        s2max = float(s2[-1]) if s2.size else 1.0
        step_basis = inv_d[:, None] * basis
        if lam is None:
            lam = 1e-8 * s2max  # start as the paper's undamped Newton step; damp only when it fails
        accepted = False
        while True:
            zeta = -c / (s2 + lam)  # damped step in the singular basis; minimum norm (Sec. 5.1)
            if n_params == 7 and len(free) == 7:
                dx = step_basis @ zeta
            else:
                dx = np.zeros(9)
                dx[free] = step_basis @ zeta
            f_new = f + float(dx[0])
            if f_new > 0.0 and math.isfinite(f_new):
                # x_{k+1} = (f + df, t + dt, exp(omega / 2) . q)  (Sec. 4.1)
                q_new = quaternion.unit(quaternion.multiply(quaternion.exp_map(dx[4:7].tolist()), q))
                R_new = quaternion.to_matrix(q_new)
                C_new = C + dx[1:4]
                pp_new = pp + dx[7:9] if n_params == 9 else pp
                h_new, X_new, behind_new = evaluate(f_new, R_new, C_new, pp_new)
                r_new = weighted(h_new)
                cost_new = _sq(r_new)
                finite = math.isfinite(cost_new)
                better = behind_new < behind or (behind_new == behind and cost_new < cost)
                # The paper's stop (Sec. 6, step 6): the error no longer changes.
                still = behind_new == behind == 0 and abs(cost - cost_new) <= tolerance * cost
            else:
                finite = better = still = False
            if finite and (better or still):
                predicted = -float(np.dot(2.0 * c + s2 * zeta, zeta))
                rho = (cost - cost_new) / predicted if predicted > 0 else 0.0
                # A full Newton step that the linear model predicted to gain almost nothing, and
                # that gained what it predicted: what is left is of second order in that (Sec. 4.1).
                settled = better and behind_new == behind == 0 and rho > 0.5 and predicted <= 1e-8 * cost
                if better:
                    f, q, R, C, pp = f_new, q_new, R_new, C_new, pp_new
                    h, r, X, behind, cost = h_new, r_new, X_new, behind_new, cost_new
                lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                nu = 2.0
                accepted = True
                if still or settled or (behind == 0 and cost <= exact):
                    converged, message = True, message + "converged"
                break
            lam = max(lam * nu, 1e-4 * s2max)
            nu *= 2.0
            if lam > 1e30 * s2max:
                break
        if not accepted:
            # No step lowers the error: a stationary point (the cosine between the residual and
            # every column vanishes, MINPACK's gtol), or as close as arithmetic allows.
            gcos = float(np.max(np.abs(g) / np.sqrt(A.diagonal() * cost + 1e-300)))
            converged = behind == 0 and (gcos <= 1e-6 or cost <= exact)
            message += "converged (no further decrease)" if converged else "stalled before the optimum"
            break
    else:
        if not converged:
            message += f"stopped after {iterations} iterations"

    if behind:
        converged = False
        message += f"; {behind} point(s) still behind the camera"
    if ortho:
        # An orthographic image cannot see the distance along the view axis: keep it as it was.
        moved = C - np.asarray(camera.position)
        C = C - (moved @ R[2]) * R[2]
    err2 = np.einsum("ij,ij->i", h, h)
    rms = math.sqrt(float(err2[active].mean()) if not everyone else float(err2.mean()))
    result = Camera(f, (float(pp[0]), float(pp[1])), q, (float(C[0]), float(C[1]), float(C[2])), a, camera.projection)
    return Solution(result, rms, iterations, bool(converged), h, message, start_name, behind=behind, problem=problem)


def _linear_system(X, R, f, a, ortho, h, r, weights, free, n_params, inv_d, scale):
    """The scaled system J_s y = -r of Sec. 5.1 as (V, s^2, V^T g, A, g), with A = J_s^T J_s and
    g = J_s^T r. Over-constrained and well conditioned: from the 7 x 7 normal equations, O(m)
    without forming J (the paper's projection method). Otherwise (fewer equations than unknowns,
    or J^T J numerically singular): from the SVD of J_s itself, for the minimum-norm step."""
    n = len(free)
    if len(r) >= 2 * n and not ortho:
        A, g = normal_equations(X, R, f, a, h, weights, principal_point=n_params == 9)
        if n != n_params:
            A, g = A[np.ix_(free, free)], g[free]
        A = A * scale
        g = g * inv_d
        s2, V = np.linalg.eigh(A)
        if s2[0] > 1e-11 * s2[-1]:
            return V, s2, V.T @ g, A, g
    J = full_jacobian(X, R, f, a, ortho, n_params)
    if n != n_params:
        J = J[:, free]
    Js = J * inv_d if weights is None else J * np.repeat(weights, 2)[:, None] * inv_d
    g = Js.T @ r
    A = Js.T @ Js
    U, s, Vt = np.linalg.svd(Js, full_matrices=False)
    keep = s > 1e-10 * s[0] if s.size and s[0] > 0 else np.zeros(s.shape, bool)
    s, U, V = s[keep][::-1], U[:, keep][:, ::-1], Vt[keep][::-1].T  # ascending, as eigh gives
    return V, s * s, s * (U.T @ r), A, g


def _sq(r) -> float:
    return float(r @ r)
