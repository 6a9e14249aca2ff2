"""Through-the-lens solving: Newton steps on the 2m x 7 Jacobian, made dependable.

Sec. 4-6 of the paper: J(x) dx = -F(x) solved in the least-squares sense with the SVD, the
rotation integrated with the exponential map. What this adds to make it reach the
least-squares optimum every time (the paper's Fig. 2b shows the plain iteration failing):
Levenberg-Marquardt damping with step acceptance (a step is taken only when it lowers the
weighted error), so over-constrained systems descend to the optimum; the damped step is
computed from the SVD so that a rank-deficient (under-constrained) system takes the
minimum-norm step of Sec. 5.1 and the camera moves as little as it can. When the given start
fails, the solve restarts from `initialize` (a camera from the correspondences alone).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from . import quaternion
from .alignment import align_rotation, target_rays
from .camera import Camera
from .jacobian import jacobian, jacobian_orthographic, normal_equations, principal_point_columns

PARAMETERS = ("focal", "position", "rotation", "principal_point")
_COLUMNS = {"focal": (0,), "position": (1, 2, 3), "rotation": (4, 5, 6), "principal_point": (7, 8)}


@dataclass(frozen=True)
class Solution:
    """What `solve` found: the camera, its rms and per-point residuals (projected - target, pixels).

    start: which start won ("given" or "initialize"); inliers: (m,) bool when solved robustly;
    warnings: core.diagnostics.Warning items for a pin set that cannot determine the camera."""

    camera: Camera
    rms: float
    iterations: int
    converged: bool
    residuals: np.ndarray
    message: str = ""
    start: str = "given"
    inliers: np.ndarray | None = None
    behind: int = 0
    degenerate: object = None
    _extra_warnings: tuple = field(default=(), repr=False)
    _problem: tuple | None = field(default=None, repr=False, compare=False)
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def errors(self) -> np.ndarray:
        """(m,) distance in pixels between each point's projection and its target."""
        return np.hypot(self.residuals[:, 0], self.residuals[:, 1])

    @property
    def warnings(self) -> tuple:
        """core.diagnostics.Warning items: what the pins cannot determine, and outliers found."""
        if "warnings" not in self._cache:
            found = []
            if self._problem is not None:
                from .diagnostics import diagnose

                P, T, w, locked = self._problem
                found = diagnose(
                    P, T, self.camera, weights=w, lock=locked, solve_principal_point="principal_point" not in locked
                )
            self._cache["warnings"] = tuple(found) + tuple(self._extra_warnings)
        return self._cache["warnings"]

    @property
    def sigma(self):
        """core.uncertainty.Sigma: standard deviations of the solved parameters, or None when the
        pins leave no redundancy to estimate them from (computed on first use)."""
        if "sigma" not in self._cache:
            from .uncertainty import sigma

            self._cache["sigma"] = None if self._problem is None else sigma(self.camera, *self._problem)
        return self._cache["sigma"]


def solve(
    points,
    targets,
    camera: Camera,
    *,
    weights=None,
    lock=(),
    stiffness=None,
    solve_principal_point: bool = False,
    initialize: bool = False,
    restart: bool = True,
    restart_rms: float = 4.0,
    robust: bool = False,
    threshold: float = 8.0,
    max_iterations: int = 100,
    tolerance: float = 1e-12,
) -> Solution:
    """Solve focal, position and rotation so the points project onto their targets.

    points: (m, 3) world coordinates; targets: (m, 2) pixels; camera: the start (its principal
        point, aspect and projection are kept; locked parameters are taken from it).
    weights: (m,) per-point row weights >= 0 (Sec. 5.2: rows scaled by the weight).
    lock: any of "focal", "position", "rotation", held exactly.
    stiffness: per-parameter column weights (Sec. 5.2), a mapping with keys from PARAMETERS or a
        sequence in that order; higher means that parameter changes less. Focal and principal
        point are measured relative to the start focal, position relative to the distance to the
        points, rotation in radians, so stiffness 1 treats 10% of focal, 10% of distance and
        0.1 rad alike.
    solve_principal_point: also solve the principal point (cx, cy).
    initialize: start from `core.initialize` (the correspondences alone), not from camera.
    restart: when the given start fails (points stay behind it, no convergence, or an rms above
        restart_rms pixels), also try a start from `initialize` and keep the better optimum.
    robust: RANSAC over minimal sets, then refinement on the inliers (errors below threshold px).
    Raises ValueError for bad input. Never returns NaN: when it cannot converge it returns its
    best iterate with converged=False.
    """
    P, T, w = _check_arrays(points, targets, weights)
    if not isinstance(camera, Camera):
        raise ValueError("camera must be a core.Camera")
    locked = _check_lock(lock)
    if not solve_principal_point:
        locked.add("principal_point")
    stiff = _check_stiffness(stiffness)
    max_iterations = int(max_iterations)
    if max_iterations < 0:
        raise ValueError("max_iterations must be >= 0")
    if not np.any(w > 0.0):
        raise ValueError("all weights are zero: at least one point must count")
    if robust:
        from .robust import ransac

        args = (P, T, camera, w, locked, stiff, float(threshold), max_iterations, tolerance)
        return ransac(*args, initialize=initialize, restart=restart, restart_rms=restart_rms)
    return solve_checked(
        P, T, camera, w, locked, stiff, max_iterations, tolerance, initialize=initialize,
        restart=restart, restart_rms=restart_rms,
    )  # fmt: skip


def solve_checked(P, T, camera, w, locked, stiff, max_iterations, tolerance, *, initialize=False, restart=True,
                  restart_rms=4.0):  # fmt: skip
    """solve() after its argument checks: choose the start, refine, restart when the start fails."""
    active = w > 0.0
    n_free = sum(len(_COLUMNS[k]) for k in PARAMETERS if k not in locked)
    sol = None
    if not initialize:
        sol = refine(P, T, camera, w, locked, stiff, max_iterations, tolerance)
    if initialize or (restart and _failed(sol, restart_rms) and 2 * np.count_nonzero(active) > n_free):
        start = _initialized(P[active], T[active], camera, locked)
        if start is None and sol is None:
            if camera.orthographic:
                raise ValueError("an orthographic camera cannot start from nothing: place it roughly first")
            raise ValueError("cannot start from nothing: initialize needs 6 pins, or 4 on one plane")
        if start is not None:
            other = refine(P, T, start, w, locked, stiff, max_iterations, tolerance, start_name="initialize")
            if sol is None or _better(other, sol):
                sol = other
    return _with(sol, _problem=(P, T, w, locked))


def _failed(sol, restart_rms) -> bool:
    return (not sol.converged) or sol.rms > restart_rms


def _better(a, b) -> bool:
    """Is solution a better than b: converged beats not converged, then the lower rms."""
    if a.converged != b.converged:
        return a.converged
    return a.rms < b.rms * (1.0 - 1e-9)


def _with(sol, **changes):
    """A copy of sol with some fields changed (and its own cache of sigma and warnings)."""
    return dataclasses.replace(sol, _cache={}, **changes)


def _initialized(P, T, camera, locked):
    """A start from the correspondences alone, keeping what is locked from `camera`."""
    from .initialize import initialize

    if camera.orthographic:
        return None
    try:
        known = camera.focal if "focal" in locked else None
        start = initialize(P, T, camera.principal_point, camera.aspect, focal=known)
    except (ValueError, np.linalg.LinAlgError):
        return None
    keep = {}
    if "position" in locked:
        keep["position"] = camera.position
    if "rotation" in locked:
        keep["rotation"] = camera.rotation
    if "focal" in locked:
        keep["focal"] = camera.focal
    return start.replace(**keep) if keep else start


def refine(P, T, camera, w, locked, stiff, max_iterations, tolerance, start_name="given") -> Solution:
    """The damped Newton iteration from `camera` (arguments already checked)."""
    free = [c for name in PARAMETERS if name not in locked for c in _COLUMNS[name]]
    active = w > 0.0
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
    return Solution(result, rms, iterations, bool(converged), h, message, start_name)


def full_jacobian(X, R, f, a, ortho, n_params) -> np.ndarray:
    """(2m, 7 or 9) Jacobian over (f, C, omega[, cx, cy]) at camera-frame points X."""
    J = jacobian_orthographic(X, R, f, a) if ortho else jacobian(X, R, f, a)
    if n_params == 9:
        J = np.hstack([J, principal_point_columns(len(X))])
    return J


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


def _check_arrays(points, targets, weights):
    P = _as_array(points, "points", 3)
    T = _as_array(targets, "targets", 2)
    if len(P) != len(T):
        raise ValueError(f"points and targets must match: {len(P)} points but {len(T)} targets")
    if weights is None:
        w = np.ones(len(P))
    else:
        w = np.asarray(weights, dtype=float).reshape(-1)
        if w.shape != (len(P),):
            raise ValueError(f"weights must hold one number per point ({len(P)}), got {w.size}")
        if not np.all(np.isfinite(w)):
            raise ValueError("weights must be finite")
        if np.any(w < 0):
            raise ValueError("weights must be >= 0")
    return P, T, w


def _as_array(value, name, n):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an (m, {n}) array of numbers") from None
    if arr.ndim != 2 or arr.shape[1] != n:
        raise ValueError(f"{name} must be an (m, {n}) array, got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise ValueError(f"{name} is empty: at least one point is needed")
    if not np.all(np.isfinite(arr)):
        bad = int(np.argmax(~np.all(np.isfinite(arr), axis=1)))
        raise ValueError(f"{name} must be finite: row {bad} is {arr[bad].tolist()}")
    return arr


def _check_lock(lock):
    if isinstance(lock, str):
        lock = (lock,)
    locked = set(lock)
    unknown = locked - set(PARAMETERS)
    if unknown:
        raise ValueError(f"lock takes {PARAMETERS}, got {sorted(unknown)}")
    return locked


def _check_stiffness(stiffness):
    out = dict.fromkeys(PARAMETERS, 1.0)
    if stiffness is None:
        return out
    if isinstance(stiffness, Mapping):
        unknown = set(stiffness) - set(PARAMETERS)
        if unknown:
            raise ValueError(f"stiffness takes {PARAMETERS}, got {sorted(unknown)}")
        out.update(stiffness)
    else:
        values = list(stiffness)
        if len(values) not in (3, 4):
            raise ValueError("stiffness must be a mapping or 3 or 4 numbers in the order of PARAMETERS")
        out.update(zip(PARAMETERS, values, strict=False))
    for k, v in out.items():
        v = float(v)
        if not math.isfinite(v) or v <= 0.0:
            raise ValueError(f"stiffness of {k} must be positive and finite, got {v!r}")
        out[k] = v
    return out
