"""The damped Newton refinement from one start (Sec. 4-6 of the paper, made dependable).

J(x) dx = -F(x) solved in the least-squares sense, the rotation integrated with the exponential
map (Sec. 4.1). Added: Levenberg-Marquardt damping with step acceptance (a step is taken only
when it lowers the weighted error), so over-constrained systems descend to the optimum; the damped
step comes from the eigen- or singular-value basis so that a rank-deficient (under-constrained)
system takes the minimum-norm step of Sec. 5.1 and the camera moves as little as it can.

Speed: with m pins an iteration is a fixed number of numpy calls. The perspective Jacobian is
F(points) @ M(f, R) (core.jacobian's factoring, here with the column scaling, the pixel aspect,
the free columns and the principal point folded into the constant selector once per solve), F
built from the projected points themselves; the 3 x 3 and quaternion algebra is done on Python
floats. Up to _DIRECT pins [J_s r] is formed (the projection is one more column of the selector)
and one Gram product gives J^T J, J^T r and the cost; above, only the 12 x 12 moments F^T F are
O(m) (Sec. 5.1's projection method). A step is one solve of the damped normal equations; the
eigen- or singular-value basis is computed only when a step fails and the damping must grow.
"""

from __future__ import annotations

import math

import numpy as np

from . import quaternion
from .alignment import align_rotation, target_rays
from .camera import Camera, trusted_camera
from .gufuncs import eigh as _eigh
from .gufuncs import solve as _solve
from .jacobian import jacobian_orthographic, moment_normal_equations
from .newton import refine_general, stationary
from .problem import Problem
from .solution import Solution

_DIRECT = 256  # pins up to which the scaled Jacobian itself is formed
_min = np.minimum.reduce
_EYE = [np.eye(k) for k in range(10)]
_H = 9  # the selector's extra column: the projection itself, f x and a f y


def _selector() -> np.ndarray:
    """S with M = S @ p, p = (f, r_11 ... r_33, 1): the (12, 2, 10) coefficients of the (du, dv)
    rows over (f, C, omega, cx, cy) on the monomials F = (x, y, 1, f/Z) (x) (x, y, 1) (Sec. 3.2),
    and in column _H the projection (f x, f y) itself (Sec. 3.2's P_f)."""
    S = np.zeros((4, 3, 2, 10, 11))
    x_, y_, one, fz = 0, 1, 2, 3  # factors of the first kind
    X, Y, ONE = 0, 1, 2  # factors of the second kind
    p_f, p_one = 0, 10

    def r(i, j):
        return 1 + 3 * i + j

    S[one, X, 0, 0, p_one] = 1.0  # du/df = x
    S[one, Y, 1, 0, p_one] = 1.0  # dv/df = y
    for j in range(3):  # d/dC_j = f/Z (x r_3j - r_1j), f/Z (y r_3j - r_2j)
        S[fz, X, 0, 1 + j, r(2, j)] = 1.0
        S[fz, ONE, 0, 1 + j, r(0, j)] = -1.0
        S[fz, Y, 1, 1 + j, r(2, j)] = 1.0
        S[fz, ONE, 1, 1 + j, r(1, j)] = -1.0
    S[x_, Y, 0, 4, p_f] = -1.0  # du/domega = (-f x y, f (1 + x^2), -f y)
    S[one, ONE, 0, 5, p_f] = 1.0
    S[x_, X, 0, 5, p_f] = 1.0
    S[one, Y, 0, 6, p_f] = -1.0
    S[one, ONE, 1, 4, p_f] = -1.0  # dv/domega = (-f (1 + y^2), f x y, f x)
    S[y_, Y, 1, 4, p_f] = -1.0
    S[x_, Y, 1, 5, p_f] = 1.0
    S[one, X, 1, 6, p_f] = 1.0
    S[one, ONE, 0, 7, p_one] = 1.0  # du/dcx = 1
    S[one, ONE, 1, 8, p_one] = 1.0  # dv/dcy = 1
    S[one, X, 0, _H, p_f] = 1.0  # u = f x (+ cx)
    S[one, Y, 1, _H, p_f] = 1.0  # v = f y (+ cy, times the aspect)
    return S.reshape(12, 2, 10, 11)


_S = _selector()


_SELECTORS: dict = {}


def _selector_for(columns: tuple, aspect: float) -> np.ndarray:
    """(12 * 2 * k, 11) selector of `columns`, the pixel aspect on the v rows (not on cy's);
    cached, as a drag or an animation asks for the same one at every step."""
    key = (columns, aspect)
    S = _SELECTORS.get(key)
    if S is None:
        uv = np.ones((2, 10))
        uv[1, :7] = aspect
        uv[1, _H] = aspect
        S = (_S[:, :, list(columns), :] * uv[None, :, list(columns), None]).reshape(-1, 11)
        if len(_SELECTORS) >= 64:
            _SELECTORS.clear()
        _SELECTORS[key] = S
    return S


def _rotation(q) -> list:
    """The 9 entries of R(q), row by row, as Python floats (Sec. 2.1)."""
    w, x, y, z = q
    return [
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ]  # fmt: skip


def _turned(q, omega) -> tuple:
    """exp(omega / 2) . q (Sec. 4.1's update; quaternion.exp_map, multiply, unit in one), and the
    9 entries of its rotation."""
    ox, oy, oz = omega
    angle = math.sqrt(ox * ox + oy * oy + oz * oz)
    half = 0.5 * angle
    k = math.sin(half) / angle if angle > 1e-8 else 0.5 - angle * angle / 48.0
    aw, ax, ay, az = math.cos(half), ox * k, oy * k, oz * k
    bw, bx, by, bz = q
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    q = (w / norm, x / norm, y / norm, z / norm)
    return q, _rotation(q)


def _parameters(f, rot, C) -> tuple:
    """p = (f, R, 1) for the selector and the (4, 4) map [[R^T, 0], [-(R C)^T, f]], so that
    [P 1] @ it = (R (P - C), f) (Sec. 3.2's T_t then Q_q), from one array."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rot
    c0, c1, c2 = C
    v = np.array(
        [
            f, r00, r01, r02, r10, r11, r12, r20, r21, r22, 1.0,
            r00, r10, r20, 0.0,
            r01, r11, r21, 0.0,
            r02, r12, r22, 0.0,
            -(r00 * c0 + r01 * c1 + r02 * c2), -(r10 * c0 + r11 * c1 + r12 * c2), -(r20 * c0 + r21 * c1 + r22 * c2), f,
        ]
    )  # fmt: skip
    return v[:11], v[11:].reshape(4, 4)


def refine(problem: Problem, camera: Camera, max_iterations=100, tolerance=1e-12, start_name="given") -> Solution:
    """The damped Newton iteration from `camera` on `problem` (through the lens, and with lens
    coefficients solved, core.newton's general path)."""
    if problem.general or camera.distorted:
        return refine_general(problem, camera, max_iterations, tolerance, start_name)
    P, T, w, locked, stiff = problem.points, problem.targets, problem.weights, problem.locked, problem.stiffness
    free = problem.free
    n = len(free)
    active = problem.active
    ortho = camera.orthographic
    f = camera.focal
    q = camera.rotation
    C = camera.position
    a = camera.aspect
    pp = camera.principal_point
    pp_free = 7 in free
    m = len(P)
    # Equal weights do not change the least-squares solution: skip the row scaling then.
    uniform = problem.uniform
    w_pts = None if uniform else w
    rows_w = None if uniform else np.repeat(w, 2)
    everyone = uniform or problem.m == m
    offset0 = problem.offset(pp)  # principal point minus targets
    pp0 = pp
    P1 = problem.homogeneous
    scale = problem.rms_distance(C)  # rms distance to the points
    if ortho:
        scale = problem.spread or scale
    floor = 1e-9 * scale  # a depth below this counts as behind the camera
    # Column weights (Sec. 5.2): scaled unknowns y = D dx, so J_s = J D^-1.
    d_pp = stiff["principal_point"] / (f * (scale if ortho else 1.0))
    D = (stiff["focal"] / f, *[stiff["position"] / scale] * 3, *[stiff["rotation"]] * 3, d_pp, d_pp)
    inv_l = [1.0 / D[k] for k in free]
    inv_d = np.array(inv_l)
    scatter = np.zeros((9, n))  # the scaled free changes -> minus the 9 parameter changes
    scatter[list(free), range(n)] = [-v for v in inv_l]
    direct = m <= _DIRECT or m < n
    if not ortho:
        # the selector with the column weights on M's (du, dv) columns (not on the projection's)
        m_scale = np.array(inv_l + [1.0] + inv_l + [1.0] if direct else inv_l + inv_l)
        S = _selector_for(free + (_H,) if direct else free, a).reshape(12, len(m_scale), 11)
        S = (S * m_scale[:, None]).reshape(-1, 11)

    def trial(f, rot, C, pp, linear=True):
        """The cost at (f, R, C, pp), how many active points are at or behind the lens (their depth
        is clamped, never divided by), and what the linear system there is built from (None when
        not `linear`); its first item is F(x) = V_P(x) - H_0 (Sec. 4.2), the (m, 2) residuals."""
        p, H = _parameters(f, rot, C)
        X = P1 @ H  # (R (P - C), f)
        off = offset0 if pp is pp0 else offset0 + (pp[0] - pp0[0], pp[1] - pp0[1])
        if ortho:
            X = X[:, :3]
            h = X[:, :2] * np.array((f, a * f)) + off
            r = h.reshape(-1) if rows_w is None else h.reshape(-1) * rows_w
            return float(r @ r), 0, (h, X, r), h
        z = X[:, 2]
        behind = 0
        if _min(z) <= floor:
            behind = int(np.count_nonzero((z if everyone else z[active]) <= floor))
            np.maximum(z, floor, out=z)
        K = X / X[:, 2:3]  # (x, y, 1, f/Z)
        U = K[:, :3]
        if not linear:  # the cost alone (a step expected to end the iteration)
            h = U[:, :2] * np.array((f, a * f)) + off
            r = h.reshape(-1) if rows_w is None else h.reshape(-1) * rows_w
            return float(r @ r), behind, None, h
        F = (K[:, :, None] * U[:, None, :]).reshape(m, 12)  # the monomials (x, y, 1, f/Z) (x) (x, y, 1)
        if direct:
            # [J_s r] in one product: the scaled Jacobian rows (u, v per point) and the residual.
            Jr = (F @ (S @ p).reshape(12, 2 * n + 2)).reshape(2 * m, n + 1)
            Jr[:, n] += off.reshape(-1)
            h = Jr[:, n].reshape(m, 2)
            if rows_w is not None:
                h = h.copy()
                Jr *= rows_w[:, None]
            G = Jr.T @ Jr  # [[J_s^T J_s, J_s^T r], [r^T J_s, r^T r]]
            return float(G[n, n]), behind, (G, Jr), h
        h = U[:, :2] * np.array((f, a * f)) + off
        r = h.reshape(-1) if rows_w is None else h.reshape(-1) * rows_w
        return float(r @ r), behind, (h, F, p, r), h

    def system(state, f):
        """The scaled system J_s y = -r of Sec. 5.1 as (V, s^2, V^T g, A, g), A = J_s^T J_s and
        g = J_s^T r. With at least as many pins as unknowns and well conditioned: from the n x n
        normal equations (from J_s when m is small, else from the 12 x 12 moments F^T F, O(m)).
        Otherwise (fewer equations than unknowns, or J^T J numerically singular): from the SVD of
        J_s itself, for the minimum-norm step."""
        if ortho:
            h, X, r = state
            return _orthographic_system(X, rot, f, a, r, rows_w, free, inv_d)
        if direct:
            G, Jr = state
            if m >= n:
                A, g = G[:n, :n], G[:n, n]
                s2, V = _eigh(A)
                if s2[0] > 1e-11 * s2[-1]:
                    return V, s2, V.T @ g, A, g
            return _svd_system(Jr[:, :n], Jr[:, n])
        h, F, p, r = state
        M = (S @ p).reshape(12, 2 * n)
        if w_pts is not None:
            F = F * w_pts[:, None]
            h = h * w_pts[:, None]
        A, g = moment_normal_equations(F, M, h)
        s2, V = _eigh(A)
        if s2[0] > 1e-11 * s2[-1]:
            return V, s2, V.T @ g, A, g
        return _svd_system((F @ M).reshape(2 * m, n), r)  # F carries the row weights here already

    rot = _rotation(q)
    cost, behind, state, h = trial(f, rot, C, pp)
    message = ""
    if behind and "rotation" not in locked:
        # Points behind the start camera: re-aim it first (closed form), then iterate.
        R_try = align_rotation(P[active], C, target_rays(T[active], f, pp, a), w[active])
        if R_try is not None:
            q_try = quaternion.from_matrix(R_try)
            rot_try = _rotation(q_try)
            cost_try, behind_try, state_try, h_try = trial(f, rot_try, C, pp)
            if behind_try < behind or (behind_try == behind and cost_try < cost):
                q, rot, cost, behind, state, h = q_try, rot_try, cost_try, behind_try, state_try, h_try
                message = "re-aimed the start camera (points were behind it); "

    # A cost this small is zero to the arithmetic: pixels carry ~1e-16 relative round-off.
    exact = 2 * m * (1e-13 * (f * (scale if ortho else 1.0) + problem.extent) * problem.largest_weight) ** 2
    lam = None
    nu = 2.0
    iterations = 0
    converged = False
    if not free:
        converged, message = True, message + "everything is locked"
    elif cost <= exact:
        converged, message = True, message + "already on target"

    # With J_s formed and at least as many pins as unknowns, a step is first tried from the damped
    # normal equations (A + lam I) y = -g by one solve; the eigen- (or singular-value) basis is
    # computed only when that step fails and the damping must grow (the same step: V diag(1 /
    # (s^2 + lam)) V^T g; the damping keeps a rank-deficient A's step to the minimum norm).
    quick = direct and not ortho and m >= n
    while not converged and iterations < max_iterations:
        iterations += 1
        if state is None:  # the point was reached by a step expected to be the last: its system now
            cost, behind, state, h = trial(f, rot, C, pp)
        eigen = None
        if quick:
            A, g = state[0][:n, :n], state[0][:n, n]
            if lam is None:
                s2max = float(A.diagonal().max())  # between s^2_max / n and s^2_max
        else:
            eigen = system(state, f)
            basis, s2, c, A, g = eigen
            s2max = float(s2[-1]) if s2.size else 1.0
        if lam is None:
            lam = 1e-8 * s2max  # start as the paper's undamped Newton step; damp only when it fails
        accepted = False
        while True:
            if eigen is None:
                # the damped step y = -(A + lam I)^-1 g (Sec. 5.1, with LM damping), its sign flipped
                y = _solve(A + lam * _EYE[n], g)
                dx = (scatter @ y).tolist()  # the 9 parameter changes, unscaled
                predicted = lam * float(y @ y) + float(g @ y)  # -(2 g.y + y.A.y)
            else:
                zeta = -c / (s2 + lam)  # damped step in the singular basis; minimum norm (Sec. 5.1)
                dx = (scatter @ (basis @ zeta)).tolist() if zeta.size else [0.0] * 9
                dx = [-v for v in dx]
                predicted = -float((c + c + s2 * zeta) @ zeta)
            f_new = f + dx[0]
            if f_new > 0.0 and math.isfinite(f_new) and math.isfinite(predicted):
                # x_{k+1} = (f + df, t + dt, exp(omega / 2) . q)  (Sec. 4.1)
                q_new, rot_new = _turned(q, dx[4:7])
                C_new = (C[0] + dx[1], C[1] + dx[2], C[2] + dx[3])
                pp_new = (pp[0] + dx[7], pp[1] + dx[8]) if pp_free else pp
                # A step predicted to gain almost nothing is likely the last: its cost alone first.
                last = not ortho and 0.0 < predicted <= 1e-8 * cost
                cost_new, behind_new, state_new, h_new = trial(f_new, rot_new, C_new, pp_new, not last)
                finite = math.isfinite(cost_new)
                better = behind_new < behind or (behind_new == behind and cost_new < cost)
                # The paper's stop (Sec. 6, step 6): the error no longer changes.
                still = behind_new == behind == 0 and abs(cost - cost_new) <= tolerance * cost
            else:
                finite = better = still = False
            if finite and (better or still):
                rho = (cost - cost_new) / predicted if predicted > 0 else 0.0
                # A full Newton step that the linear model predicted to gain almost nothing, and
                # that gained what it predicted: what is left is of second order in that (Sec. 4.1).
                settled = better and behind_new == behind == 0 and rho > 0.5 and predicted <= 1e-8 * cost
                if better:
                    f, q, rot, C, pp = f_new, q_new, rot_new, C_new, pp_new
                    cost, behind, state, h = cost_new, behind_new, state_new, h_new
                lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                nu = 2.0
                accepted = True
                if still or settled or (behind == 0 and cost <= exact):
                    converged, message = True, message + "converged"
                break
            if eigen is None:  # the quick step failed: damp on in the eigen-basis of this system
                eigen = system(state, f)
                basis, s2, c, A, g = eigen
                s2max = float(s2[-1]) if s2.size else 1.0
            lam = max(lam * nu, 1e-4 * s2max)
            nu *= 2.0
            if lam > 1e30 * s2max:
                break
        if not accepted:
            converged, verdict = stationary(g, A.diagonal(), cost, behind, exact)
            message += verdict
            break
    else:
        if not converged:
            message += f"stopped after {iterations} iterations"

    if behind:
        converged = False
        message += f"; {behind} point(s) still behind the camera"
    R = np.array(rot).reshape(3, 3)
    if ortho:
        # An orthographic image cannot see the distance along the view axis: keep it as it was.
        axis = R[2]
        along = float(np.subtract(C, camera.position) @ axis)
        C = tuple((np.asarray(C) - along * axis).tolist())
    if uniform:  # the cost is the plain sum of squares then
        rms = math.sqrt(cost / m)
    else:
        err2 = np.einsum("ij,ij->i", h, h)
        rms = math.sqrt(float(err2.mean()) if everyone else float(err2[active].mean()))
    result = trusted_camera(f, (float(pp[0]), float(pp[1])), q, C, a, camera.projection, R, camera.distortion)
    return Solution(result, rms, iterations, bool(converged), h, message, start_name, behind=behind, problem=problem)


def _orthographic_system(X, rot, f, a, r, rows_w, free, inv_d):
    """The scaled system of the orthographic camera, from the SVD of J_s (Sec. 3.2 without the
    perspective division; the distance along the view is not seen, so J_s is rank-deficient)."""
    J = jacobian_orthographic(X, np.array(rot).reshape(3, 3), f, a)
    if 7 in free:
        J = np.hstack([J, np.tile(np.eye(2), (len(X), 1))])  # d(u, v)/d(cx, cy)
    J = J[:, list(free)] * inv_d
    if rows_w is not None:
        J *= rows_w[:, None]
    return _svd_system(J, r)


def _svd_system(Js, r):
    g = Js.T @ r
    A = Js.T @ Js
    U, s, Vt = np.linalg.svd(Js, full_matrices=False)
    keep = s > 1e-10 * s[0] if s.size and s[0] > 0 else np.zeros(s.shape, bool)
    s, U, V = s[keep][::-1], U[:, keep][:, ::-1], Vt[keep][::-1].T  # ascending, as eigh gives
    return V, s * s, s * (U.T @ r), A, g


def _sq(r) -> float:
    return float(r @ r)
