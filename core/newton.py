"""The general damped Newton refinement: one dense least-squares system over stacked residual
blocks, for what core.refine's fast pinhole path does not model (lens distortion, solved or held).

The same iteration as core.refine (Sec. 4-6 of the paper made dependable): J dx = -F solved in the
least-squares sense with Levenberg-Marquardt damping and step acceptance, the rotation integrated
with the exponential map (Sec. 4.1), the columns weighted by their stiffness (Sec. 5.2) and the
step taken in the eigenbasis of the scaled normal equations so that a rank-deficient system takes
the minimum-norm step of Sec. 5.1. The rows are every residual kind's (core.kinds: point pins
through the lens, edge and direction pins, priors), stacked over one projection; the iteration is
core.damped's.
"""

from __future__ import annotations

import math

import numpy as np

from . import directions, edges, kinds, residuals
from .alignment import align_rotation, target_rays
from .blocks import BASE, FOCAL, SPAN
from .camera import Camera, trusted_camera
from .damped import REAIMED, DenseSystem, Model, Trial, iterate
from .distortion import trusted_distortion
from .problem import Problem
from .quaternion import exp_map, from_matrix, multiply, normalize, to_matrix
from .solution import Solution

# With line pins the fit can improve without end as the camera backs away with an ever longer lens
# (toward a parallel projection: a stray segment's large residual then shrinks), by Gauss-Newton
# steps of a few % of the distance (J^T J overstates the curvature where residuals are large), for
# hundreds of iterations. RUN_STEPS accepted steps in a row that each grow the focal length and the
# distance by 1% or more, alike, and gain less than RUN_GAIN of the cost, end the solve as stalled.
RUN_STEPS = 10
RUN_GAIN = 0.01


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
    # every pin of weight 1 (a prior's row weighs 1 too): the rows stay as they are
    unit_rows = bool(problem.uniform and problem.largest_weight == 1.0)
    rows_w = None if unit_rows else kinds.row_weights(problem)
    # What the kinds hold through the iteration (direction pins: their segments, this start's lens taken out).
    contexts = kinds.prepare(problem, camera)
    scale = problem.rms_distance(C)
    floor = 1e-9 * scale  # a depth below this counts as behind the camera
    # Column weights (Sec. 5.2): scaled unknowns y = D dx; distortion coefficients as they are.
    D = np.array(
        [stiff["focal"] / f, *[stiff["position"] / scale] * 3, *[stiff["rotation"]] * 3,
         *[stiff["principal_point"] / f] * 2, *[stiff["distortion"]] * K]
    )  # fmt: skip
    inv_d = 1.0 / D[free]
    # the free columns: a slice where they are consecutive (a view, no gather)
    columns = slice(free[0], free[-1] + 1) if free and free == list(range(free[0], free[-1] + 1)) else free
    # A step likely to be the last is tried by its cost alone (its Jacobian is computed only if the
    # iteration goes on), unless the lens is solved: its coefficients are weakly determined, and such a
    # step is seldom the last. (Through a lens the pixels are the same products with or without the
    # Jacobian, core.distortion's one formula.)
    weak = any(c >= BASE for c in free)
    cost_first = not weak

    def evaluate(x, linear=True):
        """The Trial at x = (f, q, C, pp, k): the cost of every row (points, lines, priors), the
        pins behind the camera, the dense scaled system, and the residuals (the points', or with
        line pins (the points', the lines' unweighted))."""
        f, q, C, pp, k = x
        R = to_matrix(q)
        view = kinds.View(f, R, C, pp, a, trusted_distortion(dist, k), floor, linear, weak)
        r, J, behind, parts = kinds.stack(problem, view, contexts)  # every kind's rows (core.kinds)
        if not unit_rows:  # (weights of exactly 1 leave every row as it is)
            r = r * rows_w
        system = None
        if J is not None:  # the free columns (a copy), scaled: J[:, free] * w * (1 / D)
            Js = np.multiply(J[:, columns], inv_d)
            if not unit_rows:
                Js *= rows_w[:, None]
            system = DenseSystem(np.dot(Js.T, Js), np.dot(r, Js), True, lambda: (Js, r))
        return Trial(float(r.dot(r)), behind, system, parts)

    def step(x, s, linear):
        f, q, C, pp, k = x
        dx = np.zeros(BASE + K)
        dx[free] = s * inv_d
        d = dx.tolist()
        f_new = f + d[FOCAL]
        if not (f_new > 0.0 and math.isfinite(f_new)):
            return None
        # x_{k+1} = (f + df, t + dt, exp(omega / 2) . q)  (Sec. 4.1)
        k_new = k + dx[BASE:]  # the lens's coefficients
        if K and not np.isfinite(k_new).all():
            k_new = k
        turn = exp_map(d[SPAN["rotation"]])
        new = (f_new, normalize(multiply(turn, q)), C + dx[SPAN["position"]], pp + dx[SPAN["principal_point"]], k_new)
        try:
            return new, evaluate(new, linear)
        except ValueError:  # e.g. a lens model pushed where it cannot be evaluated
            return new, Trial(math.inf, 0)

    def reaim(x, trial):
        if "rotation" in problem.locked:
            return None
        f, q, C, pp, k = x
        Tu = T
        if camera.distorted:
            try:
                Tu = dist.undistort(T, f, pp, a)
            except ValueError:
                pass
        R_try = align_rotation(P[active], C, target_rays(Tu[active], f, pp, a), w[active])
        if R_try is None:
            return None
        return (f, tuple(float(c) for c in from_matrix(R_try)), C, pp, k), REAIMED

    watch = run_watch(problem) if problem.lined else None
    model = Model(evaluate, step, reaim, problem.residual_rows, f + problem.extent, problem.largest_weight,
                  cost_first=cost_first, unknowns=n, weak=weak, watch=watch)  # fmt: skip
    out = iterate(model, (f, q, C, pp, k), max_iterations, tolerance, bool(free))
    f, q, C, pp, k = out.x
    behind, h, iterations, converged, message = out.trial.behind, out.trial.data, out.iterations, out.converged, \
        out.message  # fmt: skip
    if behind:
        converged = False
        message += f"; {behind} point(s) still behind the camera"
    found = kinds.residuals_of(problem, h)
    h = found[residuals.NAME]
    q = tuple(float(c) for c in q)
    result = trusted_camera(f, (float(pp[0]), float(pp[1])), q, tuple(C.tolist()), a, camera.projection,
                            to_matrix(q), trusted_distortion(dist, k))  # fmt: skip
    if not problem.lined:
        err2 = np.einsum("ij,ij->i", h, h)
        rms = math.sqrt(float(err2[active].mean()))
        return Solution(result, rms, iterations, bool(converged), h, message, start_name, behind=behind,
                        problem=problem)  # fmt: skip
    return Solution(result, kinds.pin_rms(problem, found), iterations, bool(converged), h, message, start_name,
                    behind=behind, problem=problem, edge_residuals=found.get(edges.NAME, np.zeros((0, 2))),
                    direction_residuals=found.get(directions.NAME, np.zeros((0, 2))))  # fmt: skip


def run_watch(problem: Problem, at=2):
    """With line pins and something in 3D, the check on each step taken that ends the iteration as
    stalled when the camera runs off (RUN_STEPS: the dolly zoom, backing away with a lens growing as
    fast); else None (core.damped's `watch`). The iterates are tuples (focal, ...) with the position
    at `at`."""
    if not (len(problem.world_points) > 0 and problem.extent_3d[0] > 0.0):
        return None
    run = [0]

    def watch(x, new, cost, cost_new):
        gf = new[0] / x[0] - 1.0
        if gf > 0.01 and cost - cost_new < RUN_GAIN * cost:
            gd = problem.rms_distance(new[at]) / problem.rms_distance(x[at]) - 1.0
            run[0] = run[0] + 1 if gd > 0.01 and 0.5 < math.log1p(gf) / math.log1p(gd) < 2.0 else 0
        else:
            run[0] = 0
        if run[0] < RUN_STEPS:
            return ""
        return (f"stalled: for {RUN_STEPS} iterations the camera only backed away with a longer lens, the fit "
                f"improving by less than {RUN_GAIN:.0%} a step (it runs off toward an infinitely distant "
                "camera): no best fit near here")  # fmt: skip

    return watch
