"""The general damped Newton refinement: one dense least-squares system over stacked residual
blocks, for what core.refine's fast pinhole path does not model (lens distortion, solved or held).

The same iteration as core.refine (Sec. 4-6 of the paper made dependable): J dx = -F solved in the
least-squares sense with Levenberg-Marquardt damping and step acceptance, the rotation integrated
with the exponential map (Sec. 4.1), the columns weighted by their stiffness (Sec. 5.2) and the
step taken in the eigenbasis of the scaled normal equations so that a rank-deficient system takes
the minimum-norm step of Sec. 5.1. The blocks are evaluated by `residual_blocks`: the point pins
through the lens (core.residuals) now; further kinds of pin stack their rows there.
"""

from __future__ import annotations

import math

import numpy as np

from . import lines
from .alignment import align_rotation, target_rays
from .camera import Camera, trusted_camera
from .distortion import trusted_distortion
from .gufuncs import solve as _solve
from .priors import prior_rows
from .problem import Problem
from .quaternion import exp_map, from_matrix, multiply, normalize, to_matrix
from .residuals import BASE, project_points
from .solution import Solution

_EYE = [np.eye(k) for k in range(32)]
# With line pins the fit can improve without end as the camera backs away with an ever longer lens
# (toward a parallel projection: a stray segment's large residual then shrinks), by Gauss-Newton
# steps of a few % of the distance (J^T J overstates the curvature where residuals are large), for
# hundreds of iterations. RUN_STEPS accepted steps in a row that each grow the focal length and the
# distance by 1% or more, alike, and gain less than RUN_GAIN of the cost, end the solve as stalled.
RUN_STEPS = 10
RUN_GAIN = 0.01


def residual_blocks(problem: Problem, f, R, C, pp, aspect, distortion, floor, jacobian):
    """(h, J, behind): the point pins' residuals h (m, 2), projected minus target, pixels; J
    (2m, 9 + K) their Jacobian in core.residuals' layout (None unless asked); how many active
    pins are at or behind the camera."""
    pr = project_points(problem.points, R, C, f, pp, aspect, distortion, jacobian=jacobian, floor=floor)
    h = pr.pixels - problem.targets  # F(x) = V_P(x) - H_0 (Sec. 4.2)
    behind = int(np.count_nonzero(pr.depth[problem.active] <= floor))
    J = None if pr.J is None else pr.J.reshape(2 * len(h), pr.J.shape[2])  # (points may be empty)
    return h, J, behind


def stationary(g, diagonal, cost, behind, exact) -> tuple:
    """When no damped step lowers the cost: (converged, message). Converged at a stationary point
    (the cosine between the residual and every column, g / sqrt(diag(A) cost), vanishes: MINPACK's
    gtol) or at a cost zero to the arithmetic, with nothing behind the camera."""
    gcos = float(np.max(np.abs(g) / np.sqrt(diagonal * cost + 1e-300))) if g.size else 0.0
    converged = behind == 0 and (gcos <= 1e-6 or cost <= exact)
    return converged, "converged (no further decrease)" if converged else "stalled before the optimum"


def refine_general(problem: Problem, camera: Camera, max_iterations=100, tolerance=1e-12,
                   start_name="given") -> Solution:  # fmt: skip
    """The damped Newton iteration from `camera` on `problem`, with dense J (perspective only)."""
    if camera.orthographic:
        raise ValueError("the general refinement needs a perspective camera")
    P, T, w, stiff = problem.points, problem.targets, problem.weights, problem.stiffness
    free = list(problem.free)
    n = len(free)
    active = problem.active
    a = camera.aspect
    dist = camera.distortion
    K = 0 if dist is None else len(dist.names)
    f = camera.focal
    q = tuple(float(c) for c in camera.rotation)  # Python floats: the quaternion algebra is scalar
    C = np.asarray(camera.position, dtype=float)
    pp = np.asarray(camera.principal_point, dtype=float)
    k = np.asarray(dist.coefficients if dist is not None else (), dtype=float)
    m = problem.m
    rows_w = problem.row_weights if problem.lined else np.repeat(w, 2)
    unit_rows = bool((rows_w == 1.0).all())
    # Direction pins: their segments with this start's lens taken out, held through the iteration.
    held = lines.held_segments(problem, camera)
    scale = problem.rms_distance(C)
    floor = 1e-9 * scale  # a depth below this counts as behind the camera
    # Column weights (Sec. 5.2): scaled unknowns y = D dx; distortion coefficients as they are.
    D = np.array(
        [stiff["focal"] / f, *[stiff["position"] / scale] * 3, *[stiff["rotation"]] * 3,
         *[stiff["principal_point"] / f] * 2, *[stiff["distortion"]] * K]
    )  # fmt: skip
    inv_d = 1.0 / D[free]
    # Without a lens the pixels are the same products with or without the Jacobian: a step likely
    # to be the last is tried by its cost alone (its Jacobian is computed only if the iteration goes on).
    cost_first = dist is None

    def trial(f, q, C, pp, k, linear=True):
        R = to_matrix(q)
        lens = trusted_distortion(dist, k)
        if held is None:
            h, J, behind = residual_blocks(problem, f, R, C, pp, a, lens, floor, linear)
            r = h.reshape(-1)
        else:  # with the line pins' rows (core.lines) stacked after the points'
            h, r, J, behind = lines.stacked_blocks(problem, f, R, C, pp, a, lens, floor, linear, held)
            h = (h, r[2 * len(h) :])  # the points' residuals, and the lines' (unweighted)
        if not unit_rows:  # (weights of exactly 1 leave every row as it is)
            r = r * rows_w
        Js = None
        if J is not None:  # the free columns (a copy), scaled in place: J[:, free] * w * (1 / D)
            Js = J[:, free]
            if not unit_rows:
                Js *= rows_w[:, None]
            Js *= inv_d
        if problem.priors:  # the priors' rows, in sigmas, weighed like pixels (core.priors)
            r_p, J_p = prior_rows(problem.priors, f, R, BASE + K, linear)
            r = np.concatenate([r, r_p])
            Js = None if Js is None else np.vstack([Js, J_p[:, free] * inv_d])
        return float(r @ r), behind, (r, Js), h

    cost, behind, state, h = trial(f, q, C, pp, k)
    message = ""
    if behind and "rotation" not in problem.locked:
        # Points behind the start camera: re-aim it first (closed form), then iterate.
        Tu = T
        if camera.distorted:
            try:
                Tu = dist.undistort(T, f, pp, a)
            except ValueError:
                pass
        R_try = align_rotation(P[active], C, target_rays(Tu[active], f, pp, a), w[active])
        if R_try is not None:
            q_try = tuple(float(c) for c in from_matrix(R_try))
            tried = trial(f, q_try, C, pp, k)
            if tried[1] < behind or (tried[1] == behind and tried[0] < cost):
                q = q_try
                cost, behind, state, h = tried
                message = "re-aimed the start camera (points were behind it); "

    extent = problem.extent
    exact = (len(rows_w) if held is not None else 2 * m) * (1e-13 * (f + extent) * problem.largest_weight) ** 2
    lam = None
    nu = 2.0
    iterations = 0
    converged = False
    # Line pins and something in 3D: watch for the camera running off (RUN_STEPS).
    watch = held is not None and len(problem.world_points) > 0 and problem.extent_3d[0] > 0.0
    run, runaway = 0, False
    if not free:
        converged, message = True, message + "everything is locked"
    elif cost <= exact:
        converged, message = True, message + "already on target"
    while not converged and iterations < max_iterations:
        iterations += 1
        r, Js = state
        A = Js.T @ Js
        g = Js.T @ r
        s2max = float(A.diagonal().max()) if n else 1.0  # between s^2_max / n and s^2_max
        if not s2max > 0.0:
            s2max = 1.0
        if lam is None:
            lam = 1e-8 * s2max  # start as the paper's undamped Newton step; damp only when it fails
        accepted = False
        while True:
            # the damped step (A + lam I) y = -g (Sec. 5.1 with LM damping): the damping keeps a
            # rank-deficient system's step in the directions the pins see (the minimum norm)
            try:
                y = -_solve(A + lam * _EYE[n], g)
            except np.linalg.LinAlgError:
                y = np.full(n, np.nan)
            yy = float(y @ y)
            predicted = lam * yy - float(g @ y)  # the linear model's drop of the cost
            dx = np.zeros(BASE + K)
            dx[free] = y * inv_d
            step = dx.tolist()
            f_new = f + step[0]
            finite = better = still = False
            if f_new > 0.0 and math.isfinite(f_new) and math.isfinite(predicted):
                # x_{k+1} = (f + df, t + dt, exp(omega / 2) . q)  (Sec. 4.1)
                q_new = normalize(multiply(exp_map(step[4:7]), q))
                C_new, pp_new, k_new = C + dx[1:4], pp + dx[7:9], k + dx[BASE:]
                if K and not np.isfinite(k_new).all():
                    k_new = k
                last = cost_first and 0.0 < predicted <= 10.0 * tolerance * cost and yy <= 1e-12
                try:
                    tried = trial(f_new, q_new, C_new, pp_new, k_new, not last)
                except ValueError:  # e.g. a lens model pushed where it cannot be evaluated
                    tried = (math.inf, behind, None, h)
                cost_new, behind_new = tried[0], tried[1]
                finite = math.isfinite(cost_new)
                better = finite and (behind_new < behind or (behind_new == behind and cost_new < cost))
                # The paper's stop (Sec. 6, step 6): the error no longer changes.
                still = finite and behind_new == behind == 0 and abs(cost - cost_new) <= tolerance * cost
            if finite and (better or still):
                rho = (cost - cost_new) / predicted if predicted > 0 else 0.0
                # Stop on the step, not on the cost alone: a lens coefficient moves the cost by 1e-12
                # of itself where it is still 1e-6 of itself from the optimum.
                small = yy <= 1e-20 * (1.0 + n)
                settled = better and behind_new == behind == 0 and rho > 0.5 and small
                still = still and yy <= 1e-12
                if better:
                    if watch:  # the dolly zoom: the camera backing away with a lens growing as fast
                        gf = f_new / f - 1.0
                        if gf > 0.01 and cost - cost_new < RUN_GAIN * cost:
                            d_new = problem.rms_distance(C_new)
                            gd = d_new / problem.rms_distance(C) - 1.0
                            run = run + 1 if gd > 0.01 and 0.5 < math.log1p(gf) / math.log1p(gd) < 2.0 else 0
                        else:
                            run = 0
                    f, q, C, pp, k = f_new, q_new, C_new, pp_new, k_new
                    cost, behind, state, h = tried
                    if watch and run >= RUN_STEPS:
                        runaway = accepted = True
                        break
                lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                nu = 2.0
                accepted = True
                if still or settled or (behind == 0 and cost <= exact):
                    converged, message = True, message + "converged"
                elif better and last:  # it was not the last: the system there after all
                    cost, behind, state, h = trial(f, q, C, pp, k)
                break
            lam = max(lam * nu, 1e-4 * s2max)
            nu *= 2.0
            if lam > 1e30 * s2max:
                break
        if runaway:
            message += (f"stalled: for {RUN_STEPS} iterations the camera only backed away with a longer lens, the fit "
                        f"improving by less than {RUN_GAIN:.0%} a step (it runs off toward an infinitely distant "
                        "camera): no best fit near here")  # fmt: skip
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
    if held is not None:
        h, line_r = h
    err2 = np.einsum("ij,ij->i", h, h)
    q = tuple(float(c) for c in q)
    result = trusted_camera(f, (float(pp[0]), float(pp[1])), q, tuple(C.tolist()), a, camera.projection,
                            to_matrix(q), trusted_distortion(dist, k))  # fmt: skip
    if held is None:
        rms = math.sqrt(float(err2[active].mean()))
        return Solution(result, rms, iterations, bool(converged), h, message, start_name, behind=behind,
                        problem=problem)  # fmt: skip
    edge_r, direction_r, rms = lines.final_residuals(problem, line_r, err2[active])
    return Solution(result, rms, iterations, bool(converged), h, message, start_name, behind=behind, problem=problem,
                    edge_residuals=edge_r, direction_residuals=direction_r)  # fmt: skip
