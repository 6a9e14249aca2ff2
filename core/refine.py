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

A lens takes it as well, held or its coefficients solved: each point's (u, v) rows are the pinhole's
through the lens's 2 x 2 derivative (the chain rule), the focal column, the coefficients' columns and
the residual the lens's own.

Edge pins (core.edges) take this path too: an endpoint is one more point, its target its line's
foot point, and its row is its (u, v) rows projected on the line's normal, from the same monomials
([n_x F, n_y F] against the u and v halves of M). Direction pins and priors (and a lens with edge pins,
a solved principal point or more than _DIRECT pins) take core.newton's general path (`takes_problem`).
"""

from __future__ import annotations

import math

import numpy as np

from . import edges, kinds, quaternion, residuals
from .alignment import align_rotation, target_rays
from .blocks import BASE, FOCAL, PRINCIPAL_POINT
from .camera import Camera, trusted_camera
from .damped import REAIMED, DenseSystem, Model, Trial, iterate, svd_basis
from .distortion import trusted_distortion
from .jacobian import PROJECTION as _H
from .jacobian import moment_normal_equations
from .jacobian import selector_for as _selector_for
from .newton import refine_general, run_watch
from .problem import Problem
from .projection import project_points
from .solution import Solution

_DIRECT = 256  # pins up to which the scaled Jacobian itself is formed


_SCATTERS: dict = {}


def _scatter_for(free: tuple) -> np.ndarray:
    """(9, n) the 0/1 map of the n free columns onto the 9 parameters (cached, like the selector)."""
    E = _SCATTERS.get(free)
    if E is None:
        E = _SCATTERS[free] = np.zeros((9, len(free)))
        E[list(free), range(len(free))] = 1.0
    return E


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


def takes_problem(problem: Problem, camera: Camera) -> bool:
    """Does this path model the problem: point pins and edge pins through a pinhole (the edge pins through
    a perspective one, up to _DIRECT points and endpoints), or point pins alone through a lens it holds (a
    perspective camera, its principal point held, up to _DIRECT pins); else core.newton's general path
    (direction pins, priors). The lens's coefficients may be solved too."""
    if problem.priors or problem.directions:
        return False
    if camera.distorted or any(c >= BASE for c in problem.free):
        return not (problem.edges or camera.orthographic or PRINCIPAL_POINT in problem.free
                    or len(problem.points) > _DIRECT)  # fmt: skip
    return not problem.edges or (not camera.orthographic and len(problem.points) + 2 * len(problem.edges[0]) <= _DIRECT)


def edge_rows(problem: Problem) -> tuple:
    """The points and the edge pins' endpoints as this path stacks them, once per problem: [P 1] (m + 2k, 4),
    their targets (m + 2k, 2), each endpoint's line's unit normal n (2k, 2), which of them count, and every
    row's weight (two per point, one per endpoint). An endpoint's target is its line's foot point -c n:
    n . (uv - (-c n)) = n . uv + c, its distance from the line (core.edges' residual)."""
    cached = problem.__dict__.get("_stacked_ends")
    if cached is None:
        normal, c, on = edges.line_rows(problem)
        ends = edges.world(problem)
        P1 = np.empty((len(problem.points) + len(ends), 4))
        P1[: len(problem.points), :3] = problem.points
        P1[len(problem.points) :, :3] = ends
        P1[:, 3] = 1.0
        targets = np.vstack([problem.targets, normal * -c[:, None]])
        cached = problem.__dict__["_stacked_ends"] = (P1, targets, normal, np.concatenate([problem.active, on]),
                                                   kinds.row_weights(problem))  # fmt: skip
    return cached


def refine(problem: Problem, camera: Camera, max_iterations=100, tolerance=1e-12, start_name="given") -> Solution:
    """The damped Newton iteration from `camera` on `problem` (through the lens, with lens coefficients
    solved, with direction pins or priors: core.newton's general path)."""
    if not takes_problem(problem, camera):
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
    pp_free = PRINCIPAL_POINT in free
    m = len(P)
    # Equal weights do not change the least-squares solution: skip the row scaling then.
    uniform = problem.uniform
    w_pts = None if uniform else w
    rows_w = None if uniform else np.repeat(w, 2)
    everyone = uniform or problem.m == m
    lined = bool(problem.edges)  # edge pins: their endpoints stacked after the points (edge_rows)
    # Through a lens: a pinhole's rows, through it (_through_lens); its coefficients' columns last (weak:
    # core.damped), after the pinhole's, which the selector makes.
    lens_columns = [c - BASE for c in free if c >= BASE]
    weak = bool(lens_columns)
    lens = camera.distortion if camera.distorted or weak else None
    n_s = n - len(lens_columns)
    pinhole = free[:n_s]
    if lined:
        P1, targets, normal, active_all, rows_all = edge_rows(problem)
        everyone = uniform or bool(active_all.all())
        rows_w = None if uniform else rows_all
        offset0 = np.subtract(pp, targets)
    else:
        P1, active_all = problem.homogeneous, active
        offset0 = problem.offset(pp)  # principal point minus targets
    pp0 = pp
    scale = problem.rms_distance(C)  # rms distance to the points
    if ortho:
        scale = problem.spread or scale
    floor = 1e-9 * scale  # a depth below this counts as behind the camera
    # Column weights (Sec. 5.2): scaled unknowns y = D dx, so J_s = J D^-1.
    d_pp = stiff["principal_point"] / (f * (scale if ortho else 1.0))
    D = (stiff["focal"] / f, *[stiff["position"] / scale] * 3, *[stiff["rotation"]] * 3, d_pp, d_pp)
    inv_l = [1.0 / D[k] for k in pinhole]
    inv_d = np.array(inv_l)
    scatter = _scatter_for(pinhole) * inv_d  # the scaled free changes -> the 9 parameter changes
    if weak:  # ... and the lens's coefficients' changes (as they are, over their stiffness)
        scatter = np.block([[scatter, np.zeros((9, n - n_s))], [np.zeros((n - n_s, n_s)),
                                                                 np.eye(n - n_s) / stiff["distortion"]]])  # fmt: skip
    rows = len(P1)  # the points (and the endpoints of edge pins)
    direct = rows <= _DIRECT or m < n
    if not ortho:
        # the selector with the column weights on M's (du, dv) columns (not on the projection's)
        m_scale = np.array(inv_l + [1.0] + inv_l + [1.0] if direct else inv_l + inv_l)
        S = _selector_for(pinhole + (_H,) if direct else pinhole, a).reshape(12, len(m_scale), 11)
        S = (S * m_scale[:, None]).reshape(-1, 11)
        # Buffers each evaluation writes into (numpy's call overhead, not its arithmetic, is the cost
        # at a few dozen pins): X = (R (P - C), f), K = (x, y, 1, f/Z), and their views.
        Xb = np.empty((rows, 4))
        Kb = np.empty((rows, 4))
        zb, zcol, Kv, Uv, xy = Xb[:, 2], Xb[:, 2:3], Kb[:, :, None], Kb[:, None, :3], Kb[:, :2]
        if direct:
            # [J_s r] = [F off] @ [M; E] in one product: the monomials with the offsets beside them
            # (kept in one buffer), and M = S p with two rows that carry the offsets into the residual column.
            k = n_s + 1
            Faug = np.empty((rows, 14))
            Faug[:, 12:] = offset0
            F3 = Faug[:, :12].reshape(rows, 4, 3)  # a view: the monomials are written into Faug
            Maug = np.zeros((14, 2 * k))
            Maug[12, n_s] = Maug[13, k + n_s] = 1.0
            M12 = Maug[:12].reshape(-1)  # a view: S p is written into Maug
            held = [pp0]  # the principal point whose offsets Faug holds
            M28 = Maug.reshape(28, k)  # the u and v halves of M interleaved, a view (edge pins' and a lens's rows)
            if lined:
                # An endpoint's row is n . its (u, v) rows: [n_x F, n_y F] @ [the u half of M; the v half],
                # the two halves interleaved as Maug's rows are (a view). [J_s r] of the points, then of
                # the endpoints, in one array for one Gram product (a new one each evaluation: a system's
                # SVD basis reads its J_s after later evaluations, core.damped.DenseSystem).
                Fn = np.empty((rows - m, 14, 2))
                Fends = Faug[m:, :, None]
                Fn_flat = Fn.reshape(rows - m, 28)
                normal3 = normal[:, None, :]
            if lens is not None:
                # Through the lens each point's (u, v) rows are the pinhole's through d(u_d, v_d)/d(u, v)
                # = diag(1, a) d xd/d xy diag(1, 1/a) (the chain rule of core.projection's): [W_i0 F, W_i1 F]
                # against the two halves of M, as an edge's normal; the focal column and the residual are
                # the lens's own (u = f xd + cx).
                Fw = np.empty((m, 2, 14, 2))
                Fpts = Faug[:, None, :, None]
                Fw_flat = Fw.reshape(2 * m, 28)
                skew = None if a == 1.0 else np.array([[1.0, 1.0 / a], [a, 1.0]])
                focal_free = FOCAL in free
                pixel_scale = np.array((1.0, a)) * (inv_l[0] if focal_free else 1.0)
                if weak:  # [J_s r] with the coefficients' columns between the pinhole's and the residual
                    solved = lens_columns if lens_columns != list(range(lens_columns[0], lens_columns[-1] + 1)) \
                        else slice(lens_columns[0], lens_columns[-1] + 1)  # fmt: skip
                    lens_scale = np.array([[1.0], [a]]) / stiff["distortion"]

    def evaluate(x, linear=True):
        """The Trial at x = (f, q, R, C, pp): the cost, how many active points are at or behind the
        lens (their depth is clamped, never divided by), the scaled system J_s y = -r of Sec. 5.1
        (None when not `linear`), and F(x) = V_P(x) - H_0 (Sec. 4.2), the (m, 2) residuals. The
        system (core.damped.DenseSystem): A = J_s^T J_s and g = J_s^T r from J_s when m is small,
        else from the 12 x 12 moments F^T F (O(m)); the eigen- or singular-value basis only when
        a step fails (from the SVD of J_s itself where there are fewer equations than unknowns or
        J^T J is numerically singular, for the minimum-norm step)."""
        f, q, rot, C, pp, coefficients = x
        p, H = _parameters(f, rot, C)  # [P 1] H = (R (P - C), f)
        off = offset0 if pp is pp0 else offset0 + (pp[0] - pp0[0], pp[1] - pp0[1])
        if ortho:
            X = np.dot(P1, H)[:, :3]
            h = X[:, :2] * np.array((f, a * f)) + off
            r = h.reshape(-1) if rows_w is None else h.reshape(-1) * rows_w
            Js = _orthographic_jacobian(P, rot, C, f, pp, a, rows_w, free, inv_d)
            return Trial(float(r @ r), 0, DenseSystem(Js.T @ Js, Js.T @ r, False, basis=svd_basis(Js, r)), h)
        np.dot(P1, H, out=Xb)
        behind = 0
        if zb.min() <= floor:
            behind = int(np.count_nonzero((zb if everyone else zb[active_all]) <= floor))
            np.maximum(zb, floor, out=zb)
        K = np.divide(Xb, zcol, out=Kb)  # (x, y, 1, f/Z)
        if lens is not None:
            return _through_lens(f, p, off, behind, linear, lens if coefficients is None else
                                 trusted_distortion(lens, coefficients))  # fmt: skip
        if not linear:  # the cost alone (a step expected to end the iteration)
            h = xy * np.array((f, a * f)) + off
            if lined:  # the points' (u, v) rows, then each endpoint's distance from its line
                h, ends = h[:m], np.einsum("ij,ij->i", normal, h[m:])
                r = np.concatenate([h.reshape(-1), ends])
                r = r if rows_w is None else r * rows_w
                return Trial(float(r.dot(r)), behind, None, (h, ends))
            r = h.reshape(-1) if rows_w is None else h.reshape(-1) * rows_w
            return Trial(float(r.dot(r)), behind, None, h)
        if direct:
            # [J_s r] in one product: the scaled Jacobian rows (u, v per point) and the residual.
            if pp is not held[0]:
                Faug[:, 12:] = off
                held[0] = pp
            np.multiply(Kv, Uv, out=F3)  # the monomials (x, y, 1, f/Z) (x) (x, y, 1)
            np.dot(S, p, out=M12)
            if lined:
                Jr = np.empty((2 * m + rows - m, k))
                np.dot(Faug[:m], Maug, out=Jr[: 2 * m].reshape(m, 2 * k))
                np.multiply(Fends, normal3, out=Fn)
                np.dot(Fn_flat, M28, out=Jr[2 * m :])  # each endpoint's row: n . its (u, v) rows
                h, data = Jr[: 2 * m, n].reshape(m, 2), Jr[2 * m :, n]
            else:
                Jr = np.dot(Faug, Maug).reshape(2 * m, k)
                h = data = Jr[:, n].reshape(m, 2)
            if rows_w is not None:
                h, data = h.copy(), data.copy()
                Jr *= rows_w[:, None]
            G = np.dot(Jr.T, Jr)  # [[J_s^T J_s, J_s^T r], [r^T J_s, r^T r]]
            return Trial(float(G[n, n]), behind, DenseSystem(G[:n, :n], G[:n, n], m >= n or lined,
                                                             lambda: (Jr[:, :n], Jr[:, n])),
                         (h, data) if lined else h)  # fmt: skip
        U = K[:, :3]
        F = (K[:, :, None] * U[:, None, :]).reshape(m, 12)  # the monomials (x, y, 1, f/Z) (x) (x, y, 1)
        h = U[:, :2] * np.array((f, a * f)) + off
        r = h.reshape(-1) if rows_w is None else h.reshape(-1) * rows_w
        M = (S @ p).reshape(12, 2 * n)
        Fw, hw = (F, h) if w_pts is None else (F * w_pts[:, None], h * w_pts[:, None])
        A, g = moment_normal_equations(Fw, M, hw)
        return Trial(float(r @ r), behind, DenseSystem(A, g, False, lambda: ((Fw @ M).reshape(2 * m, n), r)), h)

    def _through_lens(f, p, off, behind, linear, lens):
        """evaluate's Trial through the lens (the pinhole's monomials are in Kb)."""
        if not linear:
            h = lens.apply(xy, f, a) * (f, a * f) + off  # u = f xd + cx  (core.projection's)
            r = h.reshape(-1) if rows_w is None else h.reshape(-1) * rows_w
            return Trial(float(r.dot(r)), behind, None, h)
        xd, W, Dk, Df = lens.derivatives(xy, f, a, coefficients=weak)
        if skew is not None:
            W = W * skew
        h = xd * (f, a * f) + off
        np.multiply(Kv, Uv, out=F3)  # the monomials (x, y, 1, f/Z) (x) (x, y, 1)
        np.dot(S, p, out=M12)
        np.multiply(Fpts, W[:, :, None, :], out=Fw)
        Jr = np.dot(Fw_flat, M28)  # (2m, k): the pose's columns through the lens
        if focal_free:  # d(f xd)/df (NUKE: its normalisation moves with f)
            Jr[:, 0] = ((xd if Df is None else xd + Df * f) * pixel_scale).reshape(-1)
        if weak:  # d(f xd)/d k, scaled (a new array: a system's SVD basis reads it later, core.damped.DenseSystem)
            Jr_pinhole, Jr = Jr, np.empty((2 * m, n + 1))
            Jr[:, :n_s] = Jr_pinhole[:, :n_s]
            np.multiply(Dk[:, :, solved], lens_scale * f, out=Jr[:, n_s:n].reshape(m, 2, n - n_s))
        Jr[:, n] = h.reshape(-1)
        if rows_w is not None:
            Jr *= rows_w[:, None]
        G = np.dot(Jr.T, Jr)
        # (the first damped step by a solve even with fewer pins than unknowns, as core.newton's)
        return Trial(float(G[n, n]), behind, DenseSystem(G[:n, :n], G[:n, n], True,
                                                         lambda: (Jr[:, :n], Jr[:, n])), h)  # fmt: skip

    def step(x, s, linear):
        f, q, rot, C, pp, coefficients = x
        changes = np.dot(scatter, s)
        df, cx, cy, cz, ox, oy, oz, px, py = changes[:9].tolist()  # the 9 parameter changes (core.blocks' order)
        if weak:  # the lens's coefficients (kept as they were where that is not finite, as core.newton)
            moved = coefficients.copy()
            moved[lens_columns] += changes[9:]
            coefficients = moved if np.isfinite(moved).all() else coefficients
        f_new = f + df
        if not (f_new > 0.0 and math.isfinite(f_new)):
            return None
        # x_{k+1} = (f + df, t + dt, exp(omega / 2) . q)  (Sec. 4.1)
        q_new, rot_new = _turned(q, (ox, oy, oz))
        C_new = (C[0] + cx, C[1] + cy, C[2] + cz)
        new = f_new, q_new, rot_new, C_new, (pp[0] + px, pp[1] + py) if pp_free else pp, coefficients
        if lens is None:
            return new, evaluate(new, linear)
        try:
            return new, evaluate(new, linear)
        except ValueError:  # a lens pushed where it cannot be evaluated (core.newton's step)
            return new, Trial(math.inf, 0)

    def reaim(x, trial):
        if "rotation" in locked:
            return None
        f, q, rot, C, pp, coefficients = x
        Tu = T
        if lens is not None:
            try:
                Tu = lens.undistort(T, f, pp, a)
            except ValueError:
                pass
        R_try = align_rotation(P[active], C, target_rays(Tu[active], f, pp, a), w[active])
        if R_try is None:
            return None
        q_try = quaternion.from_matrix(R_try)
        return (f, q_try, _rotation(q_try), C, pp, coefficients), REAIMED

    # A cost this small is zero to the arithmetic: pixels carry ~1e-16 relative round-off.
    model = Model(evaluate, step, reaim, problem.residual_rows, f * (scale if ortho else 1.0) + problem.extent,
                  problem.largest_weight, cost_first=not (ortho or weak), unknowns=n, weak=weak,
                  watch=run_watch(problem, at=3) if lined else None)  # fmt: skip
    start = np.array(lens.coefficients) if weak else None
    out = iterate(model, (f, q, _rotation(q), C, pp, start), max_iterations, tolerance, bool(free))
    f, q, rot, C, pp, coefficients = out.x
    behind, h, iterations, converged, message = out.trial.behind, out.trial.data, out.iterations, out.converged, \
        out.message  # fmt: skip
    cost = out.trial.cost
    if behind:
        converged = False
        message += f"; {behind} point(s) still behind the camera"
    R = np.array(rot).reshape(3, 3)
    if ortho:
        # An orthographic image cannot see the distance along the view axis: keep it as it was.
        axis = R[2]
        along = float(np.subtract(C, camera.position) @ axis)
        C = tuple((np.asarray(C) - along * axis).tolist())
    result = trusted_camera(f, (float(pp[0]), float(pp[1])), q, C, a, camera.projection, R,
                            camera.distortion if coefficients is None else trusted_distortion(lens, coefficients))
    if lined:
        h, ends = h
        found = {residuals.NAME: h, edges.NAME: ends.reshape(-1, 2)}
        return Solution(result, kinds.pin_rms(problem, found), iterations, bool(converged), h, message, start_name,
                        behind=behind, problem=problem, edge_residuals=found[edges.NAME],
                        direction_residuals=np.zeros((0, 2)))  # fmt: skip
    if uniform:  # the cost is the plain sum of squares then
        rms = math.sqrt(cost / m)
    else:
        err2 = np.einsum("ij,ij->i", h, h)
        rms = math.sqrt(float(err2.mean()) if everyone else float(err2[active].mean()))
    return Solution(result, rms, iterations, bool(converged), h, message, start_name, behind=behind, problem=problem)


def _orthographic_jacobian(P, rot, C, f, pp, a, rows_w, free, inv_d):
    """The scaled J_s of the orthographic camera (core.projection's; the distance along the view is
    not seen, so J_s is rank-deficient: its steps come from its SVD)."""
    J = project_points(P, np.array(rot).reshape(3, 3), C, f, pp, a, orthographic=True, jacobian=True).J
    J = J.reshape(2 * len(P), -1)[:, list(free)] * inv_d
    if rows_w is not None:
        J *= rows_w[:, None]
    return J
