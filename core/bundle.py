"""Cameras and unknown points solved jointly: bundle adjustment with the known points fixing the frame
(issue 22; Triggs, McLauchlan, Hartley & Fitzgibbon, "Bundle Adjustment: A Modern Synthesis", 1999).

The unknowns are each view's own block (its pose, and its focal length when that is not shared),
the lens the views share (focal, principal point, distortion coefficients, as core.views) and one
3-vector block per free point. A pin's residual involves its view's block, the shared block and its
point's block only, so the normal equations are

    [ H_pp   H_pc ] [dp]   [-g_p]
    [ H_cp   H_cc ] [dc] = [-g_c]

with H_pp block diagonal in 3 x 3 point blocks. The points are eliminated by their Schur complement
(Triggs et al. Sec. 6.1, the reduced camera system): S = H_cc - H_cp H_pp^-1 H_pc over the cameras'
unknowns (views and shared lens), a matrix of their size only, then dp = H_pp^-1 (-g_p - H_pc dc). No
matrix over all points is formed beyond the (points, 3, camera unknowns) coupling, so a step is linear
in the points. The iteration is core.damped's, the one every solve in core shares; with no free point
the problem is core.views' (`solve_views` is the case with no free points).

The point's covariance is the point block of the inverse of the normal equations at the optimum,
H_pp^-1 + H_pp^-1 H_pc S^-1 H_cp H_pp^-1 (Triggs et al. Sec. 6.1 / the block inverse), times the
residual variance per coordinate (core.uncertainty's misfit and small-sample factors, as core.views).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import quaternion
from .blocks import COLUMNS, POSITION, Layout, coefficient_column, width
from .camera import Camera, trusted_camera
from .damped import Model, Trial, iterate
from .diagnostics import OUTLIERS, Warning, view_warnings
from .distortion import trusted_distortion
from .gufuncs import cholesky, cholesky_solve
from .problem import check_distortion, check_lock
from .projection import project_points
from .reclassify import reclassify, refitting
from .triangulation import CONDITION, Observations, largest_eigenvalue3, observations_of, ray_angles
from .triangulation import inverse3 as inverse3_checked
from .uncertainty import misfit_scale, small_sample
from .views import SHARED, moved

FREE_GAUGE = "free_gauge"
POINT_UNSEEN = "point_unseen"
POINT_POORLY_PLACED = "point_poorly_placed"
NOT_CONVERGED = "not_converged"
# Known points whose spread across their line is under this fraction of their extent fix no rotation about
# it that a solve can find (Triggs et al. Sec. 9: the gauge): refused as on one line.
NEARLY_ON_A_LINE = 1e-3
# The relative change of the cost at which the iteration stops (core.damped): a bundle's cost sums thousands of
# squares, so a step that changes it by 1e-10 moves nothing a pixel can show (scipy's default stops at 1e-8).
TOLERANCE = 1e-10
POORLY_PLACED = 2.0  # degrees: a point whose rays meet at less than this is poorly placed (issue 22)


class Refusal(ValueError):
    """A problem core will not solve, with a stable code (FREE_GAUGE) and a sentence for people."""

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class BundleSolution:
    """cameras: one solved core.Camera per view; points (n, 3) (held and unseen points as given);
    point_covariance (n, 3, 3) scene units^2 (zeros for held points, inf on the diagonal for a free
    point that was not solved or is not determined); sigma (n,) the square root of each covariance's
    largest eigenvalue; angle (n,) the widest angle (degrees) between the rays that see each point;
    point_rms (n,) px over each point's pins that count; valid (n,) the free points solved; rms (F,)
    per view, px; residuals (k, 2) projected minus target per observation; inliers (k,) bool when
    robust, else None; warnings; converged, iterations, message; cost, dof."""

    cameras: tuple
    points: np.ndarray
    point_covariance: np.ndarray
    sigma: np.ndarray
    angle: np.ndarray
    point_rms: np.ndarray
    valid: np.ndarray
    rms: np.ndarray
    residuals: np.ndarray
    inliers: np.ndarray | None
    warnings: tuple
    converged: bool
    iterations: int
    message: str = ""
    cost: float = 0.0
    dof: int = 0


def solve_bundle(points, observations, cameras, *, free_points, shared=("focal",), solve_distortion=(), lock=(),
                 lock_views=(), weights=None, robust=False, threshold=8.0, max_iterations=100,
                 tolerance=TOLERANCE) -> BundleSolution:  # fmt: skip
    """Solve the cameras and the free points jointly so every observation projects onto its target.

    points (n, 3): the known points, and the starts of the free ones (core.triangulate gives them);
    observations: view (k,), point (k,), targets (k, 2) (core.triangulation.Observations); cameras:
    one core.Camera per view, the start. free_points (n,) bool: the points solved; the others are
    held, and with the held views they fix the frame (else Refusal FREE_GAUGE).
    shared: from "focal", "principal_point", "distortion", as core.solve_views: what is not shared is
    each view's own; a focal not shared is solved per view, a principal point not shared is held at
    each camera's (so is its pixel aspect). A shared focal needs one aspect, a lens one distortion.
    solve_distortion: the shared lens's coefficients solved; lock: "focal", "position", "rotation",
    "principal_point", "distortion" held in every view; lock_views: views whose pose is held.
    weights (k,) >= 0 per observation; robust: every observation classified against the joint
    result (errors < threshold px) while that changes the set (core.reclassify), the outliers left
    out and named in a warning.
    A free point seen by fewer than two views (or not placed in front of them) is left as given and
    named in a `point_unseen` warning. Raises ValueError (Refusal with a code) for bad input; never
    returns NaN.
    """
    setup = _Setup(points, observations, cameras, free_points, shared, solve_distortion, lock, lock_views, weights,
                   int(max_iterations), float(tolerance))  # fmt: skip
    if not robust:
        state = _iterate(setup, setup.start(), setup.weights)
        return setup.solution(state, setup.weights, None)
    if not float(threshold) > 0.0:
        raise ValueError(f"threshold must be a positive number of pixels, got {threshold!r}")
    threshold = float(threshold)
    w0 = setup.weights
    total = [0]
    fit = refitting(lambda x, w: _iterate(setup, x, w), setup.start, w0, total)

    def classify(state, inl):
        if not state["converged"]:
            return None
        h = state["eval"]["h"]
        return _classified(setup, np.hypot(h[:, 0], h[:, 1]), threshold, inl, w0 > 0.0)

    state, used = reclassify(fit, classify, w0 > 0.0)
    inl = used & (w0 > 0.0)
    w = np.where(inl, w0, 0.0)
    out = np.flatnonzero((w0 > 0.0) & ~inl)
    warnings = []
    if len(out):
        text = (f"{len(out)} pin(s) are more than {threshold:g} px off the cameras and points the others agree on: "
                "check their targets (they were left out)")  # fmt: skip
        warnings.append(Warning(OUTLIERS, text, tuple(np.sort(setup.order[out]).tolist())))
    return setup.solution(state, w, inl, iterations=total[0], extra_warnings=warnings)


def _classified(setup, error, threshold, inl, on) -> np.ndarray:
    """The observations that are inliers against a fit: an error below the threshold; of a free
    point's pins over it, only the worst is left out in one round (one wrong pin pulls its point, and
    with it the point's other pins, off: they are judged again once it is out), and none where that
    would leave the point fewer than two pins; a pin already out stays out while it is over."""
    obs = setup.obs
    over = (error >= threshold) & on
    free = setup.free[obs.point]
    out = over & (~free | ~inl)
    cand = over & free & inl
    if cand.any():
        worst = np.zeros(setup.n)
        np.maximum.at(worst, obs.point[cand], error[cand])
        left = np.bincount(obs.point[inl & on], minlength=setup.n)
        out |= cand & (error == worst[obs.point]) & (left[obs.point] > 2)
    return on & ~out


class _Setup:
    """The checked problem: the observations, the parameter blocks (core.blocks: each view's own, the
    shared lens, a 3-vector per free point) and their column scaling (Sec. 5.2's column weights)."""

    def __init__(self, points, observations, cameras, free_points, shared, solve_distortion, lock, lock_views,
                 weights, max_iterations, tolerance):  # fmt: skip
        cameras = list(cameras)
        F = len(cameras)
        if F == 0:
            raise ValueError("solve_bundle needs at least one view")
        for c in cameras:
            if not isinstance(c, Camera) or c.orthographic:
                raise ValueError("solve_bundle needs perspective core.Camera objects, one per view")
        P = np.array(points, dtype=float)
        if P.ndim != 2 or P.shape[1] != 3 or not np.isfinite(P).all():
            raise ValueError(f"points must be finite (n, 3), got {P.shape}")
        n = len(P)
        free = np.asarray(free_points)
        if free.shape != (n,) or free.dtype != bool:
            raise ValueError(f"free_points must be {n} booleans, got {free.dtype} {free.shape}")
        obs = observations_of(observations, F, n)
        k = len(obs)
        if weights is None:
            w = np.ones(k)
        else:
            w = np.asarray(weights, dtype=float)
            if w.shape != (k,) or not np.isfinite(w).all() or (w < 0.0).any():
                raise ValueError(f"weights must be {k} finite numbers >= 0, one per observation")
        # the observations in the order of their views (each view's pins one slice), the caller's order kept
        self.order = np.argsort(obs.view, kind="stable")
        obs = Observations(obs.view[self.order], obs.point[self.order], obs.targets[self.order])
        w = w[self.order]
        shared = {shared} if isinstance(shared, str) else set(shared)
        if shared - set(SHARED):
            raise ValueError(f"shared takes {SHARED}, got {sorted(shared - set(SHARED))}")
        locked = check_lock(lock)
        held_views = np.zeros(F, bool)
        for v in lock_views:
            if not (isinstance(v, (int, np.integer)) and 0 <= int(v) < F):
                raise ValueError(f"lock_views takes view indices 0 .. {F - 1}, got {v!r}")
            held_views[int(v)] = True
        aspects = np.array([c.aspect for c in cameras])
        one_aspect = bool((aspects == aspects[0]).all())
        dist = cameras[0].distortion
        if any((c.distortion is None) != (dist is None) for c in cameras) or (
            dist is not None and any(c.distortion.model != dist.model for c in cameras)
        ):
            raise ValueError("all views must have one lens distortion model (one lens)")
        coefficients = check_distortion(solve_distortion, dist.names if dist is not None else ())
        if "distortion" in locked:
            coefficients = ()
        if dist is not None and not one_aspect:
            raise ValueError("views with a lens distortion must have one pixel aspect (one lens)")
        if dist is not None and not coefficients and not all(dist.same_lens(c.distortion, aspects[0]) for c in cameras):
            raise ValueError("the views' distortion differs: one lens has one distortion (solve or set it)")
        focal_free = "focal" not in locked
        focal_shared = focal_free and "focal" in shared
        pp_shared = "principal_point" in shared and "principal_point" not in locked
        if (focal_shared or pp_shared) and not one_aspect:
            raise ValueError("a shared focal length or principal point needs one pixel aspect (one camera)")

        # the points: a free point is solved where it is valid (triangulable); the others are held
        start_valid = np.zeros(n, bool)
        if free.any():
            start_valid = free & _placeable(P, cameras, obs, w)
        self.unseen = np.flatnonzero(free & ~start_valid)
        solved = free & start_valid
        w = np.where(free[obs.point] & ~solved[obs.point], 0.0, w)  # an unseen free point's pins do not count

        self.F, self.n, self.k, self.obs, self.weights = F, n, k, obs, w
        self.P0, self.cameras, self.dist, self.aspects, self.one_aspect = P, cameras, dist, aspects, one_aspect
        self.names = tuple(dist.names[i] for i in coefficients) if dist is not None else ()
        self.locked, self.held_views, self.free = locked, held_views, solved
        self.max_iterations, self.tolerance = max_iterations, tolerance
        self.point_index = np.full(n, -1)
        self.point_index[solved] = np.arange(int(solved.sum()))
        self.n_free = int(solved.sum())
        pi = self.point_index[obs.point]
        self.obs_free = np.flatnonzero(pi >= 0)  # the pins of the free points, their point and view
        self.obs_free_point, self.obs_free_view = pi[pi >= 0], obs.view[pi >= 0]

        # the parameter blocks (core.blocks), as core.views': each view's pose and own focal, the shared lens
        own = ["focal"] if focal_free and not focal_shared else []  # first: the view's columns one run (0 .. 6)
        own += [name for name in ("position", "rotation") if name not in locked]
        lens = (["focal"] if focal_shared else []) + (["principal_point"] if pp_shared else [])
        self.own = Layout(sum((COLUMNS[name] for name in own), ()))
        lens_columns = sum((COLUMNS[name] for name in lens), ()) + tuple(coefficient_column(i) for i in coefficients)
        self.shared = Layout(lens_columns)
        self.view_cols, self.shared_cols = list(self.own.columns), list(self.shared.columns)
        self.b, self.ks = len(self.own), len(self.shared)
        run = self.view_cols == list(range(self.view_cols[0], self.view_cols[0] + self.b)) if self.b else False
        self.view_span = slice(self.view_cols[0], self.view_cols[0] + self.b) if run else None
        pose = np.array([name in ("position", "rotation") for name in self.own.per_unknown(
            {"focal": "focal", "position": "position", "rotation": "rotation", "principal_point": "pp",
             "distortion": "d"})], dtype=bool)  # fmt: skip
        keep = ~(held_views[:, None] & pose[None, :])  # (F, b): a held view's pose columns are not unknowns
        self.view_free = np.flatnonzero(keep.ravel())  # of the F * b view columns, the unknowns
        self.nv = len(self.view_free)
        self.keep = np.concatenate([self.view_free, self.F * self.b + np.arange(self.ks)])
        ends = np.searchsorted(obs.view, np.arange(F + 1))
        self.by_view = [slice(int(ends[i]), int(ends[i + 1])) for i in range(F)]
        self.c = self.nv + self.ks
        self._check_gauge()

        # column weights (Sec. 5.2): y = D dx, D^-1 per view (F, b), shared (ks,), per point (n,)
        self.f0 = np.array([c.focal for c in cameras])
        self.C0 = np.array([c.position for c in cameras])
        on = w > 0.0
        d2 = ((P[obs.point] - self.C0[obs.view]) ** 2).sum(axis=1)
        count = np.maximum(np.bincount(obs.view[on], minlength=F), 1)
        dist_view = np.sqrt(np.bincount(obs.view[on], d2[on], minlength=F) / count)
        dist_view[dist_view == 0.0] = 1.0
        pcount = np.bincount(obs.point[on], minlength=n)
        dist_point = np.sqrt(np.bincount(obs.point[on], d2[on], minlength=n) / np.maximum(pcount, 1))
        dist_point[dist_point == 0.0] = float(np.median(dist_view))
        self.distance = dist_view
        self.floor = 1e-9 * float(dist_view.min())
        col = dict(focal=self.f0, principal_point=self.f0, position=dist_view, rotation=np.ones(F))
        self.inv_view = np.stack(self.own.per_unknown(col), axis=1) if self.b else np.zeros((F, 0))
        f_ref = float(np.median(self.f0))
        self.inv_shared = np.array(self.shared.per_unknown(dict(focal=f_ref, principal_point=f_ref, distortion=1.0)),
                                   dtype=float)  # fmt: skip
        self.inv_point = dist_point[solved]
        self.n_frames = 0  # core.views.moved's frames' focal lengths: none here (each view its own or one)

    def _check_gauge(self) -> None:
        """Refuse (FREE_GAUGE) when nothing held fixes the frame the free views and points move in:
        three known points not on one line, or a held view and a known point off its centre, or two
        held views apart (a similarity has 7 degrees of freedom, Triggs et al. Sec. 9)."""
        pose_free = not {"position", "rotation"} <= self.locked and not self.held_views.all()
        if not pose_free or self.n_free == 0:
            return  # the views are held (triangulation), or each view is fixed by its known pins alone
        on = self.weights > 0.0
        known = np.unique(self.obs.point[on & ~self.free[self.obs.point]])
        K = self.P0[known]
        extent = float(np.sqrt(((K.max(axis=0) - K.min(axis=0)) ** 2).sum())) if len(K) else 0.0
        held_C = np.array([c.position for c, h in zip(self.cameras, self.held_views, strict=True) if h]).reshape(-1, 3)
        if len(K) >= 3:
            s = np.linalg.svd(K - K.mean(axis=0), compute_uv=False)
            if s[1] > NEARLY_ON_A_LINE * max(s[0], 1e-300):
                return
        if len(held_C) >= 2 and np.ptp(held_C, axis=0).max() > 0.0:
            return
        if len(held_C) >= 1 and len(K) and np.linalg.norm(K - held_C[0], axis=1).max() > 1e-9 * max(extent, 1.0):
            return
        lined = " (those seen lie on one line, or within 0.1% of it)" if len(K) >= 3 else ""
        raise Refusal(FREE_GAUGE, f"the known points do not fix the frame: {len(K)} known point(s) are seen{lined}; "
                                  "pin at least three known points that are not on one line")  # fmt: skip

    def start(self) -> dict:
        f = self.f0.copy()
        if self.shared.at("focal") is not None:
            f[:] = float(np.median(f))
        pp = np.array([c.principal_point for c in self.cameras])
        if self.shared.at("principal_point") is not None:
            pp[:] = pp.mean(axis=0)
        q = np.array([c.rotation for c in self.cameras])
        coefficients = np.array(self.dist.coefficients if self.dist is not None else ())
        return dict(f=f, pp=pp, q=q, C=self.C0.copy(), coefficients=coefficients, P=self.P0.copy())

    def distortion(self, coefficients):
        if self.dist is None or not self.names:
            return self.dist
        if not np.isfinite(coefficients).all():
            return type(self.dist)(self.dist.model, tuple(coefficients.tolist()), self.dist.image_size)
        return trusted_distortion(self.dist, coefficients)

    def project(self, x, jacobian: bool):
        """(pixels (k, 2), depth (k,), J (k, 2, width) or None): every observation through its view
        (core.projection, one call per view on its slice of the pins: the one-camera path)."""
        R = quaternion.to_matrices(x["q"])
        dist = self.distortion(x["coefficients"])
        P = x["P"][self.obs.point]
        k = len(P)
        pixels, depth = np.empty((k, 2)), np.empty(k)
        J = np.empty((k, 2, width(dist))) if jacobian else None
        f, C, pp = x["f"], x["C"], x["pp"]
        for i, at in enumerate(self.by_view):  # a loop over the views, each batched over its pins
            if at.stop == at.start:
                continue
            pr = project_points(P[at], R[i], C[i], float(f[i]), pp[i], float(self.aspects[i]), dist, jacobian=jacobian,
                                floor=self.floor)  # fmt: skip
            pixels[at], depth[at] = pr.pixels, pr.depth
            if jacobian:
                J[at] = pr.J
        return pixels, depth, J

    def unsorted(self, a) -> np.ndarray:
        """a per observation (in the views' order) in the caller's order."""
        out = np.empty_like(a)
        out[self.order] = a
        return out

    def solution(self, state, weights, inliers, iterations=None, extra_warnings=()) -> BundleSolution:
        x, ev = state["x"], state["eval"]
        F, n, obs = self.F, self.n, self.obs
        dist = self.distortion(x["coefficients"])
        R = quaternion.to_matrices(x["q"])
        cams = tuple(trusted_camera(float(x["f"][i]), tuple(x["pp"][i].tolist()), tuple(x["q"][i].tolist()),
                                    tuple(x["C"][i].tolist()), float(self.aspects[i]), "perspective", R[i],
                                    distortion=dist) for i in range(F))  # fmt: skip
        h = ev["h"]
        on = weights > 0.0
        e2 = (h * h).sum(axis=1)
        count = np.bincount(obs.view[on], minlength=F)
        rms = np.sqrt(np.bincount(obs.view[on], e2[on], minlength=F) / np.maximum(count, 1))
        pcount = np.bincount(obs.point[on], minlength=n)
        point_rms = np.sqrt(np.bincount(obs.point[on], e2[on], minlength=n) / np.maximum(pcount, 1))
        angle = ray_angles(x["P"], x["C"], obs, on, self.free)
        dof = self.dof(weights)
        cov = np.zeros((n, 3, 3))
        if self.n_free:
            cov[self.free] = self.covariance(state, weights, dof)
        cov[(self.free & (pcount < 2)) | np.isin(np.arange(n), self.unseen)] = np.diag(np.full(3, np.inf))
        finite = np.isfinite(cov).all(axis=(1, 2))
        top = np.full(n, np.inf)
        top[finite] = largest_eigenvalue3(cov[finite])
        sigma = np.sqrt(np.clip(top, 0.0, None))
        warnings = list(extra_warnings)
        if len(self.unseen):
            text = (f"{len(self.unseen)} unknown point(s) are seen in fewer than two views (or not in front of them): "
                    "they were left as they were; pin each in a second view")  # fmt: skip
            warnings.append(Warning(POINT_UNSEEN, text, tuple(self.unseen.tolist())))
        poor = np.flatnonzero(self.free & (angle < POORLY_PLACED))
        if len(poor):
            text = (f"{len(poor)} unknown point(s) are poorly placed: the rays that see them meet at less than "
                    f"{POORLY_PLACED:g} degrees, so their depth is weak; pin them in views further apart")  # fmt: skip
            warnings.append(Warning(POINT_POORLY_PLACED, text, tuple(poor.tolist())))
        needed = np.bincount(self.view_free // max(self.b, 1), minlength=F) if self.b else np.zeros(F, int)
        warnings += view_warnings(np.flatnonzero(2 * count < needed), ev["behind"])
        if not state["converged"]:
            warnings.append(Warning(NOT_CONVERGED, f"the joint solve did not converge: {state['message']}"))
        return BundleSolution(
            cameras=cams, points=x["P"].copy(), point_covariance=cov, sigma=sigma, angle=angle, point_rms=point_rms,
            valid=self.free.copy(), rms=rms, residuals=self.unsorted(h), inliers=None if inliers is None else
            self.unsorted(inliers), warnings=tuple(warnings),
            converged=bool(state["converged"]), iterations=state["iterations"] if iterations is None else iterations,
            message=state["message"], cost=float(ev["cost"]), dof=dof,
        )  # fmt: skip

    def dof(self, weights) -> int:
        """The pins' equations (2 per pin that counts) minus the unknowns."""
        return 2 * int(np.count_nonzero(weights > 0.0)) - self.c - 3 * self.n_free

    def covariance(self, state, weights, dof) -> np.ndarray:
        """(n_free, 3, 3) each free point's covariance in scene units^2: the point block of the inverse
        normal equations (the module's docstring), times the residual variance per coordinate."""
        system = state["eval"].get("system") or _evaluate(self, state["x"], weights, True)["system"]
        infinite = np.broadcast_to(np.diag(np.full(3, np.inf)), (self.n_free, 3, 3))
        Hpp = system.Hpp.copy()
        _, ok = inverse3_checked(Hpp)  # a point its pins do not fix: its covariance is inf, it fixes nothing
        Hpp[~ok] = np.eye(3)
        M = cholesky3_inverse(Hpp)  # H_pp = L L^T, M = L^-1 (BundleSystem.solve)
        inner = np.broadcast_to(np.eye(3), (self.n_free, 3, 3))
        if self.c:
            Wc = system.coupling()
            if not ok.all():
                Wc = np.where(ok[:, None, None], Wc, 0.0)
            Q = (M @ Wc).reshape(-1, self.c)
            try:
                # S^-1 = U U^T (spd_inverse's factor); the point block M^T (I + Q_p S^-1 Q_p^T) M
                U = spd_inverse(system.Hcc - Q.T @ Q, factor=True)
            except np.linalg.LinAlgError:
                return infinite.copy()
            V = (Q @ U).reshape(self.n_free, 3, self.c)
            inner = inner + V @ np.swapaxes(V, 1, 2)
        cov = np.swapaxes(M, 1, 2) @ inner @ M
        cov[~ok] = np.inf
        cov = cov * (self.inv_point**2)[:, None, None]
        h = state["eval"]["h"] * weights[:, None]
        s2 = float((h * h).sum()) / dof if dof > 0 else 0.0
        if dof <= 0:
            return np.broadcast_to(np.diag(np.full(3, np.inf)), (self.n_free, 3, 3)).copy()
        return cov * (s2 * misfit_scale(s2) ** 2 * small_sample(dof) ** 2)


def _placeable(P, cameras, obs: Observations, w) -> np.ndarray:
    """(n,) bool: can each point be solved from its pins that count (core.triangulate's valid, at the
    start given): seen in two views or more, in front of every camera that sees it, and its rays from
    those cameras not all on one line (sum (I - d d^T) over the unit rays d not singular: the same
    test as core.triangulation's)."""
    R = np.stack([quaternion.to_matrix(c.rotation) for c in cameras])
    C = np.array([c.position for c in cameras])
    on = w > 0.0
    p = obs.point[on]
    d = P[p] - C[obs.view[on]]
    depth = np.einsum("kj,kj->k", d, R[obs.view[on], 2])
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
    n = len(P)
    N = np.empty((n, 3, 3))
    for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):
        N[:, i, j] = N[:, j, i] = np.bincount(p, (i == j) - d[:, i] * d[:, j], minlength=n)
    _, fixed = inverse3_checked(N, CONDITION)
    seen = np.bincount(p, minlength=n) >= 2
    return seen & fixed & (np.bincount(p, depth <= 0.0, minlength=n) == 0)


class BundleSystem:
    """The scaled normal equations of a bundle (the module's docstring): Hpp (n_free, 3, 3) the point
    blocks, the coupling of each observation's point to its view's columns Hpv (k_free, 3, b) and to
    the shared ones Hps (n_free, 3, ks), Hcc (c, c) the cameras' unknowns (free view columns, then the
    shared), gp (n_free, 3), gc (c,). A step is (the points' unknowns, raveled, then the cameras')."""

    __slots__ = ("setup", "Hpp", "Hpv", "Hps", "Hcc", "gp", "gc", "g", "diagonal", "diag_max", "_W")

    def __init__(self, setup, Hpp, Hpv, Hps, Hcc, gp, gc):
        self.setup, self.Hpp, self.Hpv, self.Hps, self.Hcc, self.gp, self.gc = setup, Hpp, Hpv, Hps, Hcc, gp, gc
        self.g = np.concatenate([gp.ravel(), gc])
        self.diagonal = np.concatenate([np.diagonal(Hpp, axis1=1, axis2=2).ravel(), Hcc.diagonal()])
        self.diag_max = max(float(self.diagonal.max()) if self.diagonal.size else 0.0, 1e-300)
        self._W = None

    def coupling(self) -> np.ndarray:
        """(n_free, 3, c): H_pc, each point's rows over the cameras' unknowns (dense over the cameras only)."""
        if self._W is None:
            s = self.setup
            W4 = np.zeros((s.n_free, 3, s.F, s.b))
            W4[s.obs_free_point, :, s.obs_free_view, :] = self.Hpv
            W = W4.reshape(s.n_free, 3, s.F * s.b)
            if s.nv < s.F * s.b:
                W = W[:, :, s.view_free]
            self._W = np.concatenate([W, self.Hps], axis=2) if s.ks else W
        return self._W

    def solve(self, lam):
        s = self.setup
        c, m = s.c, s.n_free
        try:
            # H_pp + lam I = L L^T per point: with M = L^-1, Q = M H_pc and q = M g_p the points' part
            # of the reduced system is Q^T Q (Triggs et al. Sec. 6.1) and dp = -M^T (q + Q dc)
            M = cholesky3_inverse(self.Hpp + lam * np.eye(3))
            q = (M @ self.gp[:, :, None])[:, :, 0]
            if c == 0:
                return -(np.swapaxes(M, 1, 2) @ q[:, :, None]).ravel()
            S = self.Hcc + lam * np.eye(c)
            rhs = -self.gc
            if m:
                Q = (M @ self.coupling()).reshape(-1, c)
                S = S - Q.T @ Q  # the reduced camera system (one symmetric rank-k update)
                rhs = rhs + Q.T @ q.ravel()
            dc = spd_solve(S, rhs)
        except np.linalg.LinAlgError:
            return None
        if not m:
            return dc
        dp = -(np.swapaxes(M, 1, 2) @ (q + (Q @ dc).reshape(m, 3))[:, :, None])[:, :, 0]
        return np.concatenate([dp.ravel(), dc])


def cholesky3_inverse(A) -> np.ndarray:
    """(m, 3, 3) M = L^-1 for each symmetric positive definite 3 x 3 block A = L L^T (L lower
    triangular), in closed form: A^-1 = M^T M. Raises numpy.linalg.LinAlgError when a block is not
    positive definite to the arithmetic (a pivot below 1e-14 of the block's trace)."""
    a, b, c = A[:, 0, 0], A[:, 0, 1], A[:, 0, 2]
    d, e, f = A[:, 1, 1], A[:, 1, 2], A[:, 2, 2]
    tiny = 1e-14 * (a + d + f)
    l00 = np.sqrt(np.maximum(a, 0.0))
    ok = a > tiny
    with np.errstate(divide="ignore", invalid="ignore"):
        l10, l20 = b / l00, c / l00
        p11 = d - l10 * l10
        l11 = np.sqrt(np.maximum(p11, 0.0))
        l21 = (e - l20 * l10) / l11
        p22 = f - l20 * l20 - l21 * l21
        l22 = np.sqrt(np.maximum(p22, 0.0))
        ok &= (p11 > tiny) & (p22 > tiny)
        if not ok.all():
            raise np.linalg.LinAlgError("a point block is not positive definite")
        M = np.zeros(A.shape)
        M[:, 0, 0], M[:, 1, 1], M[:, 2, 2] = 1.0 / l00, 1.0 / l11, 1.0 / l22
        M[:, 1, 0] = -l10 / (l00 * l11)
        M[:, 2, 1] = -l21 / (l11 * l22)
        M[:, 2, 0] = (l10 * l21 - l20 * l11) / (l00 * l11 * l22)
    return M


def spd_solve(A, g) -> np.ndarray:
    """x with A x = g for the symmetric positive definite reduced camera system (core.gufuncs'
    Cholesky without LAPACK's threaded solves). Raises numpy.linalg.LinAlgError when A is not."""
    x = cholesky_solve(A, g)
    if not np.isfinite(x).all():
        raise np.linalg.LinAlgError("the reduced camera system is not positive definite")
    return x


def spd_inverse(A, factor=False) -> np.ndarray:
    """A^-1 of a symmetric positive definite A (or with `factor` W, A^-1 = W W^T): the Cholesky
    factor of [[A, I], [I, c I]] holds W = L^-T below (core.gufuncs.cholesky_solve). Raises
    numpy.linalg.LinAlgError when A is not positive definite."""
    n = len(A)
    B = np.zeros((2 * n, 2 * n))
    B[:n, :n] = A
    i = np.arange(n)
    B[i + n, i] = 1.0
    B[i + n, i + n] = 1e300
    with np.errstate(invalid="ignore"):
        W = cholesky(B)[n:, :n]
    if not np.isfinite(W).all():
        raise np.linalg.LinAlgError("not positive definite")
    return W if factor else W @ W.T


def _scales(setup: _Setup, weights) -> tuple:
    """The column scaling (Sec. 5.2) times the row weights, per pin, for the views' columns (k, 1, b),
    the shared ones (k, 1, ks) and the free points' (k_free, 1, 1) (the sign of d/dP = -d/dC in it):
    once per set of weights."""
    cached = setup.__dict__.get("_scales")
    if cached is not None and cached[0] is weights:
        return cached[1]
    v = setup.obs.view
    fo = setup.obs_free
    out = (setup.inv_view[v][:, None, :] * weights[:, None, None], setup.inv_shared * weights[:, None, None],
           (-(setup.inv_point[setup.point_index[setup.obs.point[fo]]] * weights[fo]))[:, None, None])  # fmt: skip
    setup._scales = (weights, out)
    return out


def _evaluate(setup: _Setup, x, weights, jacobian: bool) -> dict:
    """The cost at x, the pins that count at or behind their camera, the residuals h (k, 2) and with
    `jacobian` the scaled normal equations (a BundleSystem)."""
    pixels, depth, J = setup.project(x, jacobian)
    h = pixels - setup.obs.targets
    r = h * weights[:, None]
    cost = float((r * r).sum())
    behind = int(np.count_nonzero((depth <= setup.floor) & (weights > 0.0)))
    out = dict(cost=cost, behind=behind, h=h)
    if not jacobian:
        return out
    F, b, ks, m, obs = setup.F, setup.b, setup.ks, setup.n_free, setup.obs
    nc = b + ks
    # the cameras' columns, scaled (Sec. 5.2) and weighed, with the residual beside them: [J_c r]
    scale_view, scale_shared, scale_point = _scales(setup, weights)
    G = np.empty((len(h), 2, nc + 1))
    Jv = J[:, :, setup.view_span] if setup.view_span is not None else np.take(J, setup.view_cols, axis=2)
    G[:, :, :b] = Jv * scale_view
    G[:, :, b:nc] = np.take(J, setup.shared_cols, axis=2) * scale_shared
    G[:, :, nc] = r
    # per view [[J_v^T J_v, J_v^T J_s, J_v^T r], ...]: one product per view over its pins
    per_view = np.stack([Gi.T @ Gi for Gi in (G[at].reshape(-1, nc + 1) for at in setup.by_view)])  # (F, ., .)
    Fb = F * b
    Hcc = np.zeros((Fb + ks, Fb + ks))
    for i in range(F):  # the views' blocks on the diagonal, the shared lens's rows beside them
        Hcc[i * b : (i + 1) * b, i * b : (i + 1) * b] = per_view[i, :b, :b]
        Hcc[i * b : (i + 1) * b, Fb:] = per_view[i, :b, b:nc]
    Hcc[Fb:, :Fb] = Hcc[:Fb, Fb:].T
    Hcc[Fb:, Fb:] = per_view[:, b:nc, b:nc].sum(axis=0)
    gc = np.concatenate([per_view[:, :b, nc].ravel(), per_view[:, b:nc, nc].sum(axis=0)])
    keep = setup.keep
    if len(keep) < Fb + ks:
        Hcc, gc = Hcc[np.ix_(keep, keep)], gc[keep]
    # the points: d(u, v)/dP = -d(u, v)/dC (X = R (P - C), Sec. 3.2), over the free points' pins
    fo = setup.obs_free
    pi = setup.point_index[obs.point[fo]]
    Gp = np.empty((len(fo), 2, 3 + nc + 1))
    Gp[:, :, :3] = J[fo, :, POSITION : POSITION + 3] * scale_point
    Gp[:, :, 3:] = G[fo]
    Op = np.swapaxes(Gp[:, :, :3], 1, 2) @ Gp  # per pin Jp^T [Jp J_c r], then summed per point (np.bincount)
    Hpp = np.empty((m, 3, 3))
    for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):
        Hpp[:, i, j] = Hpp[:, j, i] = np.bincount(pi, Op[:, i, j], minlength=m)
    tail = np.empty((m, 3, ks + 1))
    for i in range(3):
        for j in range(ks + 1):
            tail[:, i, j] = np.bincount(pi, Op[:, i, 3 + b + j], minlength=m)
    Hpc = Op[:, :, 3:]
    out["system"] = BundleSystem(setup, Hpp, Hpc[:, :, :b], tail[:, :, :ks], Hcc, tail[:, :, ks], gc)
    return out


def _iterate(setup: _Setup, x, weights) -> dict:
    """The one damped iteration (core.damped) on the bundle, its linear system the points' Schur
    complement (BundleSystem)."""
    F, b, m = setup.F, setup.b, setup.n_free
    obs = setup.obs

    def evaluate(x, linear=True):
        ev = _evaluate(setup, x, weights, linear)
        return Trial(ev["cost"], ev["behind"], ev.get("system"), ev)

    def step(x, s, linear):
        dp = s[: 3 * m].reshape(m, 3) * setup.inv_point[:, None]
        yv = np.zeros(F * b)
        yv[setup.view_free] = s[3 * m : 3 * m + setup.nv]
        new = moved(setup, x, yv.reshape(F, b), s[3 * m + setup.nv :])
        if new is None or not np.isfinite(dp).all():
            return None
        new["P"][setup.free] += dp
        return new, evaluate(new, linear)

    on = weights > 0.0
    n_pins = int(np.count_nonzero(on))
    extent = float(np.abs(obs.targets[on]).max(initial=0.0)) + float(np.median(setup.f0))
    unknowns = setup.c + 3 * m
    model = Model(evaluate, step, lambda x, trial: None, 2 * n_pins, extent, float(weights.max(initial=1.0)),
                  unknowns=max(unknowns, 1), weak=True)  # fmt: skip
    out = iterate(model, x, setup.max_iterations, setup.tolerance, unknowns > 0)
    ev, message, converged = out.trial.data, out.message, out.converged
    if ev["behind"]:
        converged = False
        message += f"; {ev['behind']} pin(s) behind their camera"
    if "system" not in ev and out.trial.normal is not None:  # the system a step below round-off away (core.damped)
        ev = dict(ev, system=out.trial.normal.data["system"])
    return dict(x=out.x, eval=ev, converged=converged, iterations=out.iterations, message=message)

