"""One lens for many views: the frames of one shot, or several photos of one set taken with one
camera, solved as one joint least-squares problem (the calibration notes' "Calibration with Planar
Object": several views sharing one set of intrinsics, refined jointly as Zhang does).

Each view keeps its own position and rotation (and its own focal length or principal point when
those are not shared); the shared block (focal, principal point, distortion coefficients) is one
set of unknowns for all views. The iteration is the damped Newton of core.refine (Levenberg-
Marquardt with step acceptance, Sec. 4-6 of the paper made dependable) on the stacked pixel
residuals of every view (core.residuals.project_points, vectorised over points and cameras) and,
for frames of a shot, on second differences of position, rotation and focal from frame to frame.
The normal equations are block-arrowhead and solved by core.arrowhead, O(F) in the views.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import envelope, quaternion
from .alignment import align_rotation, target_rays
from .arrowhead import schur_complement
from .blocks import COLUMNS, FOCAL, Layout, coefficient_column
from .camera import Camera, trusted_camera
from .damped import ArrowheadSystem, Model, Trial, iterate
from .diagnostics import (
    OUTLIERS,
    PRIOR_DISAGREES,
    Warning,
    corner_bend,
    unconstrained_lens,
    view_warnings,
)
from .distortion import trusted_distortion
from .priors import DISAGREES, check_priors, deviations, joint_rows
from .problem import PARAMETERS, check_arrays, check_distortion, check_lock, check_stiffness
from .reclassify import reclassify, refitting
from .residuals import project_points
from .smoothing import UNIT as SMOOTH_UNIT
from .smoothing import rows as smoothing_rows
from .solver import solve
from .uncertainty import misfit_scale, small_sample

SHARED = ("focal", "principal_point", "distortion")
LOCKABLE = PARAMETERS  # focal, position, rotation, principal_point, distortion
NOT_CONVERGED = "not_converged"
_ASTRAY = {
    envelope.NOT_FINITE: "the joint solve ran off to numbers that are not finite",
    envelope.CAMERA_TOO_FAR: f"cameras ended more than {envelope.FAR:g} times the pins' extent away from them",
    envelope.FOCAL_OUT_OF_RANGE: "the focal length is one the pins' spread on the image cannot mean",
    envelope.CAMERA_ON_PIN: "cameras ended on one of their pinned points, where a pin fits any target",
    envelope.PINS_COLLAPSED: "every pin of the view would land on nearly one spot of its frame",
}


@dataclass(frozen=True)
class ViewsSolution:
    """cameras: one solved core.Camera per view; rms (pixels, over every pin that counts) and
    rms_views (F,) per view; residuals: per view (m_i, 2) projected minus target, pixels; sigma:
    standard deviations of the solved shared parameters, {"focal": px, "principal_point": (2,) px,
    "distortion": {name: sd}} (only those solved), None without redundancy; warnings:
    core.diagnostics.Warning items; inliers: per view (m_i,) bool when robust, else None;
    converged, iterations (of the joint iteration, all rounds), message (for people); cost: the
    least-squares cost solved (the pins' weighted squared pixels, and the smoothing's and priors'
    rows), pin_cost: the pins' part of it, dof: the pins' equations minus the unknowns (for the
    F test of one model against another, core.significance)."""

    cameras: tuple
    rms: float
    rms_views: np.ndarray
    residuals: tuple
    sigma: dict | None
    warnings: tuple
    inliers: tuple | None
    converged: bool
    iterations: int
    message: str = ""
    cost: float = 0.0
    pin_cost: float = 0.0
    dof: int = 0


def solve_views(
    points,
    targets,
    cameras,
    *,
    shared=("focal",),
    solve_distortion=(),
    solve_principal_point: bool = False,
    weights=None,
    lock=(),
    stiffness=None,
    smoothing: float = 0.0,
    focal_smoothing: float = 0.0,
    robust: bool = False,
    threshold: float = 8.0,
    priors=None,
    max_iterations: int = 100,
    tolerance: float = 1e-12,
    inliers=None,
    chains=None,
    frames=None,
    view_lock=None,
) -> ViewsSolution:
    """Solve every view's pose and the lens they share so each view's points project onto its targets.

    points[i] (m_i, 3) world, targets[i] (m_i, 2) pixels and cameras[i] (a core.Camera, the start)
        for each view i; all views share one pixel aspect and one distortion model (the cameras'
        `distortion`, a core.Distortion, or None for a pinhole).
    shared: what all views have in common, from "focal", "principal_point" and "distortion":
        a shared focal starts at the median of the cameras' focals, a shared principal point at
        their mean. What is not shared is each view's own (solved per view when free).
    solve_distortion: names of the distortion model's coefficients to solve (one set for all
        views: one lens; the first camera's coefficients are the start), as in core.solve.
    solve_principal_point: also solve the principal point (shared when named in `shared`).
    weights: per view (m_i,) row weights >= 0, or None; lock: any of "focal", "position",
        "rotation", "principal_point", "distortion", held at each camera's values; stiffness:
        column weights as in core.solve, a mapping that may also name "distortion" (the
        coefficients in their own units).
    smoothing: for views that are frames of one shot, in order: weighs the second differences
        of position, s x d2 position / (0.001 x the distance to the pins) and of rotation,
        s x d2 rotation / (0.001 rad), as residuals of 1 px. focal_smoothing: the same for
        d2 focal / (0.001 focal) when focal is not shared (a zoom).
    robust: per view RANSAC (core.solve's) finds each view's inliers, the joint solve runs on
        them, and every pin is classified again against the joint result (errors < threshold px),
        while that changes the sets (core.reclassify; a view keeps its set where the new one would
        leave it fewer pins than its own unknowns need, and a joint solve that did not converge
        classifies nothing).
    inliers: with robust, each view's (m_i,) bool start inliers in place of the per view RANSAC
        (frames whose own robust solves found them already, as a shot's start solves do).
    chains: an int per view, which moving thing it sees (issue 21: the camera's frames one chain, a
        tracked object's another), each chain's views consecutive and in frame order; smoothing
        runs along each chain and never across two (default: every view one chain).
    frames: an int per view, the frame it belongs to (issue 21: a camera and a tracked object seen at
        one moment are two views of one frame). When the focal length is solved and not shared, the
        views of one frame share that frame's focal length (it starts at the mean of theirs); not
        with focal_smoothing or a focal prior. Default: every view its own frame.
    view_lock: per view, names from "position" and "rotation" that view holds (issue 21: a tripod
        camera's views beside a tracked object's, which move freely), on top of `lock`.
    priors: as core.solve's (core.priors), {"focal": (f0, sigma px), "roll": (radians, sigma)}: one
        residual on the shared focal (on each view's focal when not shared) and one on each view's
        roll, weighed like a pin's pixel residual of 1 px.
    Raises ValueError for bad input. Never returns NaN: when the iteration cannot converge it
    returns its best iterate with converged False.
    """
    setup = _Setup(points, targets, cameras, shared, solve_distortion, solve_principal_point, weights, lock,
                   stiffness, smoothing, focal_smoothing, int(max_iterations), float(tolerance), priors,
                   chains, frames, view_lock)  # fmt: skip
    if not robust:
        if inliers is not None:
            raise ValueError("inliers are the start of a robust solve: give robust=True with them")
        state = _iterate(setup, setup.start(), setup.weights)
        return setup.solution(state, setup.weights, None)
    if not float(threshold) > 0.0:
        raise ValueError(f"threshold must be a positive number of pixels, got {threshold!r}")
    return _robust(setup, float(threshold), inliers)


def _columns(columns):
    """Columns of core.blocks' layout as a slice where they run on (numpy then takes a view, not a copy)."""
    columns = list(columns)
    if columns and columns == list(range(columns[0], columns[-1] + 1)):
        return slice(columns[0], columns[-1] + 1)
    return columns


def _view_arrays(points, targets, weights) -> list:
    """[(points, targets, weights)] of each view, checked as core.problem.check_arrays checks one view's
    (its errors, view by view, where a check fails), in one pass over all the views when each view's
    arrays are float arrays of their shapes already (many frames of a shot)."""
    F = len(points)
    ws = [None] * F if weights is None else weights
    arrays = [(p, t, w) for p, t, w in zip(points, targets, ws, strict=True)]
    if all(type(p) is np.ndarray and p.dtype == np.float64 and p.ndim == 2 and p.shape[1] == 3 and len(p)
           and type(t) is np.ndarray and t.dtype == np.float64 and t.shape == (len(p), 2)
           and (w is None or (type(w) is np.ndarray and w.dtype == np.float64 and w.shape == (len(p),)))
           for p, t, w in arrays):  # fmt: skip
        finite = np.isfinite(np.concatenate(points)).all() and np.isfinite(np.concatenate(targets)).all()
        if weights is None:
            if finite:
                return [(p, t, np.ones(len(p))) for p, t, _ in arrays]
        elif finite:
            w = np.concatenate(ws)
            at = np.cumsum([0] + [len(x) for x in ws])[:-1]
            if np.isfinite(w).all() and (w >= 0.0).all() and np.logical_or.reduceat(w > 0.0, at).all():
                return arrays
    return [check_arrays(p, t, w) for p, t, w in arrays]


def _held(view_lock, F: int, own) -> np.ndarray:
    """(F, b) bool: the unknowns each view holds (view_lock's names), checked."""
    held = np.zeros((F, len(own)), bool)
    if view_lock is None:
        return held
    view_lock = list(view_lock)
    if len(view_lock) != F:
        raise ValueError(f"view_lock must name what each of the {F} views holds, got {len(view_lock)}")
    for i, names in enumerate(view_lock):
        names = (names,) if isinstance(names, str) else tuple(names)
        bad = [n for n in names if n not in ("position", "rotation")]
        if bad:
            raise ValueError(f"view_lock takes 'position' and 'rotation', got {bad}")
        for name in names:
            if own.at(name) is not None:
                held[i, own.span(name)] = True
    return held


def _frame_index(frames, F: int):
    """(F,) each view's frame as 0..n-1 in the order frames first appear; None without frames."""
    if frames is None:
        return None
    f = np.asarray(frames)
    if f.shape != (F,) or not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"frames must be one int per view ({F}), got {f.dtype} {f.shape}")
    _, first, index = np.unique(f, return_index=True, return_inverse=True)
    order = np.argsort(np.argsort(first))  # frames numbered as they first appear
    return order[index.reshape(-1)]


def _chain_mask(chains, F: int):
    """(F - 2,) floats, 1 for the inner views whose neighbours are of their chain (smoothing's rows),
    0 across two chains; None for one chain. ValueError unless each chain's views are consecutive."""
    if chains is None:
        return None
    c = np.asarray(chains)
    if c.shape != (F,) or not np.issubdtype(c.dtype, np.integer):
        raise ValueError(f"chains must be one int per view ({F}), got {c.dtype} {c.shape}")
    starts = np.flatnonzero(np.diff(c) != 0) + 1
    firsts = c[np.concatenate([[0], starts])]
    if len(set(firsts.tolist())) != len(firsts):
        raise ValueError("each chain's views must be consecutive (in frame order): sort the views by chain")
    if F < 3:
        return np.zeros(0)
    return ((c[:-2] == c[1:-1]) & (c[1:-1] == c[2:])).astype(float)


class _Setup:
    """The checked problem in a padded (F, M) layout: every view's pins in one row of M (short
    views padded with copies of their first pin at weight 0), the parameter blocks and their
    column scaling (Sec. 5.2's column weights)."""

    def __init__(self, points, targets, cameras, shared, solve_distortion, solve_pp, weights, lock, stiffness,
                 smoothing, focal_smoothing, max_iterations, tolerance, priors=None, chains=None,
                 frames=None, view_lock=None):  # fmt: skip
        cameras = list(cameras)
        F = len(cameras)
        if F == 0:
            raise ValueError("solve_views needs at least one view")
        points, targets = list(points), list(targets)
        if len(points) != F or len(targets) != F:
            raise ValueError(f"one points and one targets array per view: {F} cameras, {len(points)} points, "
                             f"{len(targets)} targets")  # fmt: skip
        if weights is not None:
            weights = list(weights)
            if len(weights) != F:
                raise ValueError(f"weights must hold one array per view ({F}), got {len(weights)}")
        for c in cameras:
            if not isinstance(c, Camera):
                raise ValueError("cameras must be core.Camera objects")
            if c.orthographic:
                raise ValueError("solve_views solves perspective cameras only")
        first = cameras[0]
        if any(c.aspect != first.aspect for c in cameras):
            raise ValueError("all views must have one pixel aspect (one camera)")
        dist = first.distortion
        if any((c.distortion is None) != (dist is None) for c in cameras) or (
            dist is not None and any(c.distortion.model != dist.model for c in cameras)
        ):
            raise ValueError("all views must have one lens distortion model (one lens)")
        shared = {shared} if isinstance(shared, str) else set(shared)
        if shared - set(SHARED):
            raise ValueError(f"shared takes {SHARED}, got {sorted(shared - set(SHARED))}")
        locked = check_lock(lock)  # core.problem's checks, one wording for one solve and many
        coefficients = check_distortion(solve_distortion, dist.names if dist is not None else ())
        if "distortion" in locked:
            coefficients = ()
        names = tuple(dist.names[i] for i in coefficients)
        if dist is not None and not names and not all(dist.same_lens(c.distortion, first.aspect) for c in cameras):
            raise ValueError("the views' distortion differs: one lens has one distortion (solve or set it)")
        self.stiff = check_stiffness(stiffness)
        self.priors = check_priors(priors)
        for name, value in (("smoothing", smoothing), ("focal_smoothing", focal_smoothing)):
            if not (math.isfinite(float(value)) and float(value) >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if max_iterations < 0:
            raise ValueError("max_iterations must be >= 0")

        arrays = _view_arrays(points, targets, weights)
        sizes = np.array([len(a[0]) for a in arrays])
        M = int(sizes.max())
        self.F, self.M, self.sizes = F, M, sizes
        if (sizes == M).all():  # every view as long: no padding
            P, T, w = (np.stack([a[j] for a in arrays]) for j in range(3))
        else:
            P = np.empty((F, M, 3))
            T = np.empty((F, M, 2))
            w = np.zeros((F, M))
            for i, (p, t, wi) in enumerate(arrays):  # once, before the iteration
                m = len(p)
                P[i, :m], T[i, :m], w[i, :m] = p, t, wi
                P[i, m:], T[i, m:] = p[0], t[0]
        self.real = np.arange(M)[None, :] < sizes[:, None]
        self.P, self.T, self.weights = P.reshape(-1, 3), T.reshape(-1, 2), w
        self.view = np.repeat(np.arange(F), M)
        self.cameras, self.dist, self.aspect = cameras, dist, first.aspect
        self.names, self.locked = names, locked
        self.max_iterations, self.tolerance = max_iterations, tolerance

        # the parameter blocks (core.blocks): each view's pose (and its own focal or principal
        # point when not shared), and the lens the views share
        focal_free = "focal" not in locked
        pp_free = bool(solve_pp) and "principal_point" not in locked
        self.focal_shared = focal_free and "focal" in shared
        self.pp_shared = pp_free and "principal_point" in shared
        own = [n for n in ("position", "rotation") if n not in locked]
        self.frame_of = _frame_index(frames, F) if focal_free and not self.focal_shared else None
        if self.frame_of is not None and (float(focal_smoothing) > 0.0 or "focal" in self.priors):
            raise ValueError("frames share a focal length per frame without focal_smoothing or a focal prior")
        own += ["focal"] if focal_free and not self.focal_shared and self.frame_of is None else []
        own += ["principal_point"] if pp_free and not self.pp_shared else []
        lens = (["focal"] if self.focal_shared else []) + (["principal_point"] if self.pp_shared else [])
        self.own = Layout(sum((COLUMNS[n] for n in own), ()))
        self.shared = Layout(sum((COLUMNS[n] for n in lens), ()) + tuple(coefficient_column(i) for i in coefficients))
        self.view_cols, self.shared_cols = _columns(self.own.columns), _columns(self.shared.columns)
        self.b, self.k = len(self.own), len(self.shared)
        # the frames' focal lengths after the shared block: view i's focal is unknown k0 + frame_of[i]
        self.k0 = self.k
        self.n_frames = 0 if self.frame_of is None else int(self.frame_of.max()) + 1
        self.k += self.n_frames

        # start values
        self.f0 = np.array([c.focal for c in cameras])
        self.C0 = np.array([c.position for c in cameras])
        Pv = P.reshape(F, M, 3)
        d2 = ((Pv - self.C0[:, None, :]) ** 2).sum(axis=2)
        active = w > 0.0
        count = np.maximum(active.sum(axis=1), 1)
        self.distance = np.sqrt((d2 * active).sum(axis=1) / count)  # rms distance to the pins, per view
        self.distance[self.distance == 0.0] = 1.0
        self.floor = 1e-9 * float(self.distance.min())

        # column weights (Sec. 5.2), the scaled unknowns y = D dx: D^-1 per view (F, b) and shared (k,)
        f_ref = float(np.median(self.f0))
        st = self.stiff
        col = dict(focal=st["focal"] / self.f0, principal_point=st["principal_point"] / self.f0,
                   position=st["position"] / self.distance, rotation=np.full(F, st["rotation"]))  # fmt: skip
        self.inv_view = np.stack([1.0 / c for c in self.own.per_unknown(col)], axis=1) if self.b else np.zeros((F, 0))
        # a view's held unknowns: their columns scaled to zero, their diagonal 1 (_evaluate), so they never move
        self.held = _held(view_lock, F, self.own)
        self.inv_view[self.held] = 0.0
        self.inv_view_pins = self.inv_view[self.view]  # each pin's view's (F M, b), for _evaluate
        shared_scale = dict(focal=st["focal"] / f_ref, principal_point=st["principal_point"] / f_ref,
                            distortion=st["distortion"])  # fmt: skip
        self.inv_shared = 1.0 / np.array(self.shared.per_unknown(shared_scale), dtype=float)
        if self.n_frames:
            f_frame = np.bincount(self.frame_of, self.f0) / np.bincount(self.frame_of)
            self.inv_shared = np.concatenate([self.inv_shared, f_frame / st["focal"]])

        # smoothing of frames (issue 11's units): rows on the second differences at views 1 .. F - 2
        s, sf = float(smoothing), float(focal_smoothing)
        self.smooth = F >= 3 and (s > 0.0 or (sf > 0.0 and self.own.at("focal") is not None))
        self.k_position = s / (SMOOTH_UNIT * self.distance[1:-1])
        self.k_rotation = s / SMOOTH_UNIT
        self.k_focal = sf / (SMOOTH_UNIT * self.f0[1:-1])
        self.smooth_position = s > 0.0
        self.smooth_focal = sf > 0.0 and not self.focal_shared and focal_free
        self.chain_mask = _chain_mask(chains, F)  # (F - 2,) 1 where views i - 1, i, i + 1 are of one chain

    def start(self) -> dict:
        c = self.cameras
        f = self.f0.copy()
        if self.focal_shared:
            f[:] = float(np.median(f))
        if self.n_frames:  # each frame's views at the mean of their focal lengths
            f = (np.bincount(self.frame_of, f) / np.bincount(self.frame_of))[self.frame_of]
        pp = np.array([cam.principal_point for cam in c])
        if self.pp_shared:
            pp[:] = pp.mean(axis=0)
        q = np.array([cam.rotation for cam in c])
        coefficients = np.array(self.dist.coefficients if self.dist is not None else ())
        return dict(f=f, pp=pp, q=q, C=self.C0.copy(), coefficients=coefficients)

    def reaimed(self, x, weights) -> tuple:
        """x with each view that sees pins that count at or behind its start camera re-aimed
        (core.alignment's closed form, the rotation about the held centre that best points the
        rays at the targets) when that leaves fewer of them behind (core.refine does the same for
        one camera), and how many views were re-aimed. A loop over those views only, once."""
        if "rotation" in self.locked:
            return x, 0
        F, M = self.F, self.M
        R = quaternion.to_matrices(x["q"])
        P = self.P.reshape(F, M, 3)
        depth = np.einsum("fmj,fj->fm", P - x["C"][:, None, :], R[:, 2])
        behind = ((depth <= self.floor) & (weights > 0.0)).sum(axis=1)
        rotation = self.own.at("rotation")
        if rotation is not None:
            behind[self.held[:, rotation]] = 0  # a view holding its rotation is not re-aimed
        turned = 0
        q = x["q"].copy()
        for i in np.flatnonzero(behind):
            on = weights[i] > 0.0
            Pi, Ti = P[i][on], self.T.reshape(F, M, 2)[i][on]
            R_try = align_rotation(Pi, x["C"][i], target_rays(Ti, x["f"][i], x["pp"][i], self.aspect), weights[i][on])
            if R_try is None:
                continue
            if np.count_nonzero((Pi - x["C"][i]) @ R_try[2] <= self.floor) < behind[i]:
                q[i] = quaternion.from_matrix(R_try)
                turned += 1
        return (dict(x, q=q) if turned else x), turned

    def astray(self, x, h, active, rms) -> list:
        """core.envelope's one envelope (judge) on every view at once: a Warning for each way some
        views left it (their indices in `pins`; a view under the first check it fails, as
        envelope.check names one code), the joint solve then counting as failed. Views without a
        pin that counts are not judged."""
        F, M = self.F, self.M
        P, T = self.P.reshape(F, M, 3), self.T.reshape(F, M, 2)
        seen = active.any(axis=1)
        found = envelope.judge(P, active, T, active, T, h, active, x["f"], x["C"], rms)
        out, done = [], ~seen
        for code, bad, _ in found:  # each view under the first check it fails, as a single solve's
            views = np.flatnonzero(bad & ~done)
            done = done | bad
            if len(views):
                out.append(Warning(code, f"{len(views)} view(s) went astray ({_ASTRAY[code]}): the joint solve is not "
                                         "taken", tuple(views.tolist())))  # fmt: skip
        return out

    def distortion(self, coefficients):
        if self.dist is None:
            return None
        if not self.names:
            return self.dist
        if not np.isfinite(coefficients).all():  # the constructor's own refusal
            return type(self.dist)(self.dist.model, tuple(coefficients.tolist()), self.dist.image_size)
        return trusted_distortion(self.dist, coefficients)  # per trial: not validated again

    def solution(self, state, weights, inliers, iterations=None, extra_warnings=()) -> ViewsSolution:
        """The ViewsSolution at the final state of _iterate."""
        x, e = state["x"], state["eval"]
        F, M = self.F, self.M
        dist = self.distortion(x["coefficients"])
        R = quaternion.to_matrices(x["q"])
        f, pp, q, C = x["f"].tolist(), x["pp"].tolist(), x["q"].tolist(), x["C"].tolist()  # (one call each)
        cams = tuple(
            trusted_camera(f[i], tuple(pp[i]), tuple(q[i]), tuple(C[i]), self.aspect, "perspective", R[i],
                           distortion=dist)
            for i in range(F)
        )  # fmt: skip
        h = e["h"].reshape(F, M, 2)
        active = weights > 0.0
        err2 = (h * h).sum(axis=2)
        count = active.sum(axis=1)
        rms_views = np.sqrt((err2 * active).sum(axis=1) / np.maximum(count, 1))
        rms = math.sqrt(float((err2 * active).sum()) / max(int(count.sum()), 1))
        residuals = tuple(h[i, : self.sizes[i]].copy() for i in range(F))
        warnings = list(extra_warnings)
        warnings += view_warnings(np.flatnonzero(2 * count < self.b), state["behind"], f" ({(self.b + 1) // 2})")
        z = [deviations(self.priors, c) for c in cams] if self.priors else ()
        for name, (value, sd) in self.priors.items():
            off = np.flatnonzero(np.abs([d[name] for d in z]) > DISAGREES)
            if len(off):
                what, shown = ("focal length", (value, sd)) if name == "focal" else ("roll", np.degrees((value, sd)))
                text = (f"in {len(off)} view(s) the pins pull the {what} more than {DISAGREES:g} sigma away from its "
                        f"prior ({shown[0]:.4g} +- {shown[1]:.3g}): check the prior, or the pins")  # fmt: skip
                warnings.append(Warning(PRIOR_DISAGREES[name], text, tuple(off.tolist())))
        cov = _shared_covariance(self, state, weights)
        lens = _lens_warning(self, cams[0], cov) if dist is not None else None
        if lens is not None:
            warnings.append(lens)
        astray = self.astray(x, h, active, rms_views)
        warnings += astray
        converged = bool(state["converged"]) and not astray
        if not state["converged"]:
            warnings.append(Warning(NOT_CONVERGED, f"the joint solve did not converge: {state['message']}"))
        wh = h * weights[:, :, None]
        return ViewsSolution(
            cameras=cams, rms=rms, rms_views=rms_views, residuals=residuals, sigma=_sigma(self, state, weights, cov),
            warnings=tuple(warnings), inliers=inliers, converged=converged,
            iterations=state["iterations"] if iterations is None else iterations,
            message="; ".join([state["message"], *(w.message for w in astray)]),
            cost=float(e["cost"]), pin_cost=float((wh * wh).sum()), dof=self.dof(weights),
        )  # fmt: skip

    def dof(self, weights) -> int:
        """The pins' equations (2 per pin that counts) minus the unknowns."""
        return 2 * int(np.count_nonzero(weights > 0.0)) - self.F * self.b - self.k + int(self.held.sum())


# The joint iteration.


def _evaluate(setup: _Setup, x, weights, jacobian: bool):
    """The cost at x (pins and smoothing), how many pins that count are at or behind their camera,
    and with `jacobian` the scaled normal equations: D (F, b, b), E1, E2 (the smoothing's bands,
    or None), W (F, b, k; compact over frames, core.arrowhead's, with frames), Hss (k, k), gv (F, b),
    gs (k,)."""
    F, M, b, k = setup.F, setup.M, setup.b, setup.k
    R = quaternion.to_matrices(x["q"])
    view = setup.view
    dist = setup.distortion(x["coefficients"])
    pr = project_points(setup.P, R[view], x["C"][view], x["f"][view], x["pp"][view], setup.aspect, dist,
                        jacobian=jacobian, floor=setup.floor)  # fmt: skip
    h = pr.pixels - setup.T  # F(x) = V_P(x) - H_0 (Sec. 4.2), per pin
    wf = weights.reshape(-1)
    r = h * wf[:, None]
    cost = float((r * r).sum())
    behind = int(np.count_nonzero((pr.depth <= setup.floor) & (wf > 0.0)))
    smooth = smoothing_rows(setup, x, jacobian) if setup.smooth else None
    if smooth is not None:
        cost += smooth[0]
    prior = joint_rows(setup, x, R, jacobian) if setup.priors else None
    if prior is not None:
        cost += prior[0]
    out = dict(cost=cost, behind=behind, h=h)
    if not jacobian:
        return out
    J = pr.J  # its rows scaled by the weight (Sec. 5.2) with the columns' scales, into G
    k0, nf = setup.k0, setup.n_frames
    kc = k0 + (1 if nf else 0)  # the shared columns a view touches: k0, and its frame's focal (compact)
    n1 = b + kc + 1
    G = np.empty((F * M, 2, n1))
    np.multiply(J[:, :, setup.view_cols], (setup.inv_view_pins * wf[:, None])[:, None, :], out=G[:, :, :b])
    if k0:
        np.multiply(J[:, :, setup.shared_cols], (wf[:, None] * setup.inv_shared[:k0])[:, None, :],
                    out=G[:, :, b : b + k0])  # fmt: skip
    if nf:  # a frame's focal: the views of that frame only (core.arrowhead's compact W)
        G[:, :, b + k0] = J[:, :, FOCAL] * (setup.inv_shared[k0 + setup.frame_of[view]] * wf)[:, None]
    G[:, :, b + kc] = r
    Gv = G.reshape(F, 2 * M, n1)
    O = np.swapaxes(Gv, 1, 2) @ Gv  # per view [[J_v^T J_v, J_v^T J_s, J_v^T r], ...], one batched product
    D = O[:, :b, :b].copy()
    W = O[:, :b, b : b + kc].copy()
    gv = O[:, :b, b + kc].copy()
    tail = O[:, b:, b:].sum(axis=0)
    if nf:  # the frames' focals: each from its own views' rows (H_ss's frame block is diagonal)
        fo = setup.frame_of
        Hss = np.zeros((k, k))
        Hss[:k0, :k0] = tail[:k0, :k0]
        for j in range(k0):
            Hss[j, k0:] = Hss[k0:, j] = np.bincount(fo, O[:, b + j, b + k0], minlength=nf)
        Hss[range(k0, k), range(k0, k)] = np.bincount(fo, O[:, b + k0, b + k0], minlength=nf)
        gs = np.concatenate([tail[:k0, kc], np.bincount(fo, O[:, b + k0, b + kc], minlength=nf)])
    else:
        Hss, gs = tail[:k, :k], tail[:k, k]
    E1 = E2 = None
    if smooth is not None:
        _, (Ja, Jb, Jc, e) = smooth
        D[:-2] += np.swapaxes(Ja, 1, 2) @ Ja
        D[1:-1] += np.swapaxes(Jb, 1, 2) @ Jb
        D[2:] += np.swapaxes(Jc, 1, 2) @ Jc
        E1 = np.zeros((F - 1, b, b))
        E1[:-1] += np.swapaxes(Ja, 1, 2) @ Jb  # H[i - 1, i]
        E1[1:] += np.swapaxes(Jb, 1, 2) @ Jc  # H[i, i + 1]
        E2 = np.swapaxes(Ja, 1, 2) @ Jc  # H[i - 1, i + 1]
        gv[:-2] += np.einsum("nrb,nr->nb", Ja, e)
        gv[1:-1] += np.einsum("nrb,nr->nb", Jb, e)
        gv[2:] += np.einsum("nrb,nr->nb", Jc, e)
    if prior is not None:
        for rows in prior[1]:  # a loop over the (at most two) priors, each batched over the views
            rows(D, gv, Hss, gs)
    if setup.held.any():  # held unknowns: a zero column, made an identity row, its step 0
        views, cols = np.nonzero(setup.held)
        D[views, cols, cols] = 1.0
    out.update(D=D, W=W, Hss=Hss, gv=gv, gs=gs, E1=E1, E2=E2)
    return out


def moved(setup: _Setup, x, y_view, y_shared):
    """x moved by the scaled step (y_view (F, b), y_shared (k,)): position added, rotation turned
    by exp(omega / 2) (Sec. 4.1), focal, principal point and coefficients added; None when the
    step leaves the finite, positive-focal domain."""
    dv = y_view * setup.inv_view
    ds = y_shared * setup.inv_shared
    if not (np.isfinite(dv).all() and np.isfinite(ds).all()):
        return None
    own, shared = setup.own, setup.shared
    new = {key: value.copy() for key, value in x.items()}
    if own.at("position") is not None:
        new["C"] += dv[:, own.span("position")]
    if own.at("rotation") is not None:
        new["q"] = quaternion.turned_stacks(x["q"], dv[:, own.span("rotation")])
    if own.at("focal") is not None:
        new["f"] += dv[:, own.at("focal")]
    elif shared.at("focal") is not None:
        new["f"] += ds[shared.at("focal")]
    elif setup.n_frames:
        new["f"] += ds[setup.k0 + setup.frame_of]
    if own.at("principal_point") is not None:
        new["pp"] += dv[:, own.span("principal_point")]
    elif shared.at("principal_point") is not None:
        new["pp"] += ds[shared.span("principal_point")]
    for i, j in zip(shared.coefficients, shared.coefficient_at, strict=True):
        new["coefficients"][i] += ds[j]
    if not (new["f"] > 0.0).all():
        return None
    return new


def _iterate(setup: _Setup, x, weights) -> dict:
    """The one damped iteration (core.damped) on the joint problem, its linear system block-
    arrowhead (core.arrowhead): a step is taken only when it lowers the cost (or the number of
    pins behind the cameras)."""
    F, b, k = setup.F, setup.b, setup.k

    def evaluate(x, linear=True):
        ev = _evaluate(setup, x, weights, linear)
        system = None
        if linear:
            system = ArrowheadSystem(ev["D"], ev["W"], ev["Hss"], ev["gv"], ev["gs"], ev["E1"], ev["E2"],
                                     setup.frame_of if setup.n_frames else None)  # fmt: skip
        return Trial(ev["cost"], ev["behind"], system, ev)

    def step(x, s, linear):
        new = moved(setup, x, s[: F * b].reshape(F, b), s[F * b :])
        return None if new is None else (new, evaluate(new, linear))

    def reaim(x, trial):
        x_new, turned = setup.reaimed(x, weights)
        return (x_new, f"re-aimed {turned} start camera(s) (pins were behind them); ") if turned else None

    n_pins = int(np.count_nonzero(weights > 0.0))
    extent = float(np.abs(setup.T).max()) + float(np.median(setup.f0))
    # weak: many views' small gains add up (a shared lens's k1 against k2): settled on quadratic convergence
    model = Model(evaluate, step, reaim, 2 * n_pins, extent, float(weights.max()), unknowns=F * b + k, weak=True)
    out = iterate(model, x, setup.max_iterations, setup.tolerance, b + k > 0)
    ev, message, converged = out.trial.data, out.message, out.converged
    if ev["behind"]:
        converged = False
        message += f"; {ev['behind']} pin(s) behind their camera"
    normal = out.trial.normal.data if out.trial.normal is not None else None
    return dict(x=out.x, eval=ev, converged=converged, iterations=out.iterations, message=message,
                behind=ev["behind"], normal=normal)  # fmt: skip


def _shared_covariance(setup: _Setup, state, weights):
    """The covariance of the solved shared parameters at 1 px of pin noise, in their own units:
    S^-1, S the Schur complement of the views' blocks in J^T W^2 J (the shared block of
    (J^T W^2 J)^-1); None when nothing is shared, or inf on its diagonal when S is singular."""
    if setup.k == 0:
        return None
    ev = state["eval"]
    if "D" not in ev:
        # the normal equations a step before the last (a step below round-off away, core.damped) or fresh ones
        ev = state["normal"] or _evaluate(setup, state["x"], weights, True)
    try:
        cov = np.linalg.inv(schur_complement(ev["D"], ev["W"], ev["Hss"], ev["E1"], ev["E2"],
                                             setup.frame_of if setup.n_frames else None))  # fmt: skip
    except np.linalg.LinAlgError:
        return np.diag(np.full(setup.k, np.inf))
    return cov * np.outer(setup.inv_shared, setup.inv_shared)


def _sigma(setup: _Setup, state, weights, cov) -> dict | None:
    """Standard deviations of the solved shared parameters: s^2 S^-1 (cov, _shared_covariance),
    s^2 the residual variance, grown by core.uncertainty.misfit_scale when the fit leaves more than
    the pins' noise and by its small_sample factor."""
    dof = setup.dof(weights)
    if cov is None or dof <= 0 or not np.isfinite(np.diag(cov)).all():
        return None
    h = state["eval"]["h"] * weights.reshape(-1)[:, None]
    s2 = float((h * h).sum()) / dof
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None) * s2) * misfit_scale(s2) * small_sample(dof)
    out, shared = {}, setup.shared
    if shared.at("focal") is not None:
        out["focal"] = float(sd[shared.at("focal")])
    if shared.at("principal_point") is not None:
        out["principal_point"] = sd[shared.span("principal_point")].copy()
    if shared.coefficients:
        out["distortion"] = {setup.dist.names[i]: float(sd[j])
                             for i, j in zip(shared.coefficients, shared.coefficient_at, strict=True)}  # fmt: skip
    return out


def _lens_warning(setup: _Setup, camera, cov) -> Warning | None:
    """core.diagnostics' distortion_unconstrained for the shared lens: its bend at the image corner
    uncertain by more than _BEND px at 1 px of pin noise (the same rule as a single solve's)."""
    where = list(setup.shared.coefficient_at)
    if not where or cov is None:
        return None
    coefficients = list(setup.shared.coefficients)
    block = cov[np.ix_(where, where)]
    bend = corner_bend(camera, block, coefficients) if np.isfinite(block).all() else math.inf
    return unconstrained_lens(camera, bend, coefficients)


def _robust(setup: _Setup, threshold: float, start=None) -> ViewsSolution:
    """Per view RANSAC (core.solve's robust machinery, on the targets undistorted by the start
    lens) for the inlier sets, or the sets `start`; the joint solve on the inliers, then every pin
    classified again against the joint result while that changes the sets (core.reclassify)."""
    F, M = setup.F, setup.M
    w0 = setup.weights
    inl = _start_inliers(setup, threshold) if start is None else _given_inliers(setup, start)
    total = [0]
    fit = refitting(lambda x, w: _iterate(setup, x, w), setup.start, w0, total)

    def classify(state, inl):
        if not state["converged"]:  # a joint solve that did not converge classifies nothing
            return None
        h = state["eval"]["h"].reshape(F, M, 2)
        new = (np.hypot(h[:, :, 0], h[:, :, 1]) < threshold) & (w0 > 0.0)
        few = 2 * new.sum(axis=1) < setup.b  # too few left for the view's own unknowns: its set stays
        new[few] = inl[few]
        return new

    state, used = reclassify(fit, classify, inl)
    inl = used & (w0 > 0.0)  # the sets the last joint solve ran on
    w = np.where(inl, w0, 0.0)
    left_out = outliers_warning((w0 > 0.0) & ~inl, threshold)
    warnings = [left_out] if left_out is not None else []
    inliers = tuple(inl[i, : setup.sizes[i]].copy() for i in range(F))
    return setup.solution(state, w, inliers, iterations=total[0], extra_warnings=warnings)


def outliers_warning(left_out, threshold: float) -> Warning | None:
    """The Warning of a robust joint solve for the pins it left out (None when it left out none):
    left_out, per view, (m_i,) bool of its pins that count and were left out."""
    counts = [int(np.count_nonzero(v)) for v in left_out]
    views = [i for i, c in enumerate(counts) if c]
    if not views:
        return None
    text = (f"{sum(counts)} pins in {len(views)} view(s) are more than {threshold:g} px off the cameras the "
            "others agree on: check their targets (they were left out)")  # fmt: skip
    return Warning(OUTLIERS, text, tuple(views))


def _start_inliers(setup: _Setup, threshold: float) -> np.ndarray:
    """(F, M) each view's inliers from its own robust solve (core.solve's RANSAC on the targets
    undistorted by the start lens, the locked parameters held), all its pins where that fails."""
    M, w0 = setup.M, setup.weights
    inl = np.zeros((setup.F, M), bool)
    dist = setup.distortion(setup.start()["coefficients"])
    lock = [name for name in ("focal", "position", "rotation") if name in setup.locked]
    own = setup.own
    for i, cam in enumerate(setup.cameras):  # once per view, before the joint iteration
        held = [n for n in ("position", "rotation") if own.at(n) is not None and setup.held[i, own.at(n)]]
        m = setup.sizes[i]
        Pi, Ti, wi = setup.P[i * M : i * M + m], setup.T[i * M : i * M + m], w0[i, :m]
        if dist is not None and not dist.identity:
            Ti = dist.undistort(Ti, cam.focal, cam.principal_point, setup.aspect)
        pinhole = cam.replace(distortion=None) if cam.distortion is not None else cam
        try:
            sol = solve(Pi, Ti, pinhole, weights=wi, lock=lock + held, robust=True, threshold=threshold, restart=False,
                        priors=setup.priors or None)  # fmt: skip
            inl[i, :m] = sol.inliers if sol.inliers is not None else wi > 0.0
        except ValueError:
            inl[i, :m] = wi > 0.0
    return inl


def _given_inliers(setup: _Setup, start) -> np.ndarray:
    """(F, M) the start inliers given, one (m_i,) bool array per view, checked."""
    start = list(start)
    if len(start) != setup.F:
        raise ValueError(f"inliers must hold one array per view ({setup.F}), got {len(start)}")
    inl = np.zeros((setup.F, setup.M), bool)
    for i, view in enumerate(start):
        view = np.asarray(view)
        if view.shape != (setup.sizes[i],) or view.dtype != bool:
            raise ValueError(f"inliers of view {i} must be {setup.sizes[i]} booleans, got {view.dtype} {view.shape}")
        inl[i, : setup.sizes[i]] = view
    return inl & (setup.weights > 0.0)
