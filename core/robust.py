"""Robust solving: RANSAC over minimal sets, then refinement on the inliers (calibration notes,
"Robust Linear Method with RANSAC"). Pins whose error stays above the threshold are outliers.

The hypotheses come in batches from minimal solvers, numpy over the whole batch: P3P (core.p3p)
when the focal length is held, P4Pf (core.p4pf) when it is solved, a plane's homography
(core.homography) for pins on one plane with the focal solved; an orthographic camera, or a pose
with its position or rotation held, fits each sample's camera on its own (core.start's linear
start and a Newton step) as before. Every batch is scored at once (core.ransac's MSAC) on at
most SCORE_PINS pins, the best refined on its inliers (LO-RANSAC), and the winner refined on
its inliers while that changes them (core.reclassify).

The solve on every pin (what robust=False gives) is computed only where it is the answer or the
yardstick: when the consensus keeps every pin (then it is returned, as it is), when the
consensus is weak (too few pins, or none sound), and when an outlier is within GUARD times the
threshold of the camera the others agree on (is leaving it out better than fitting it?).
Depends on the solvers (start, refine, restart); nothing depends on it but solve()."""

from __future__ import annotations

import numpy as np

from . import quaternion
from .camera import Camera
from .diagnostics import OUTLIERS, Warning
from .homography import homographies, plane_poses
from .initialize import NEAR_PLANAR, principal_axes, undistorted_targets
from .p3p import p3p
from .p4pf import p4pf
from .problem import Problem
from .ransac import ransac
from .reclassify import reclassify
from .refine import refine
from .restart import solve_problem
from .robust_lines import robust_solve_lines
from .solution import Solution
from .start import initial_camera, sample_camera

SAMPLE_STEPS = 1  # Newton steps that fit a fitted sample's linear start to the known principal point
LOCAL_STEPS = 4  # Newton steps of the local optimisation (LO-RANSAC) on a consensus
FIRST_STEPS = 2  # Newton steps on every pin from their linear start: enough to classify clean pins
SCORE_PINS = 500  # hypotheses are scored on at most this many pins, spread over the set
GUARD = 3.0  # an outlier within this many thresholds: the solve on every pin is compared
FOCAL_RATIO = 2.0  # a P4Pf solution whose two focal lengths differ more is no hypothesis
BATCH = {"p3p": 24, "p4pf": 24, "homography": 24, "fitted": 1}  # samples per round
SIZE = {"p3p": 3, "p4pf": 4, "homography": 4}  # a minimal sample's pins


def robust_solve(problem: Problem, camera: Camera, threshold: float, *, initialize=False, restart=True,
                 restart_rms=4.0, max_iterations=100, tolerance=1e-12, confidence=0.99, max_samples=300,
                 seed=0) -> Solution:  # fmt: skip
    """solve() with robust=True."""
    if not threshold > 0.0:
        raise ValueError(f"threshold must be a positive number of pixels, got {threshold!r}")
    if problem.lined:  # RANSAC over the line pins too (core.robust_lines)
        return robust_solve_lines(problem, camera, threshold, initialize=initialize, restart=restart,
                                  restart_rms=restart_rms, max_iterations=max_iterations, tolerance=tolerance,
                                  confidence=confidence, max_samples=max_samples, seed=seed)  # fmt: skip
    options = dict(restart=restart, restart_rms=restart_rms, max_iterations=max_iterations, tolerance=tolerance)
    w = problem.weights
    active = np.flatnonzero(problem.active)
    m = len(active)
    plain = _Plain(problem, camera, dict(options, initialize=initialize))
    if m < 6:  # too few pins to tell an outlier from the rest
        return plain().replace(inliers=w > 0.0)
    if not initialize and _agree(camera, problem, threshold):
        clean = _clean(plain(), threshold)  # a start every pin agrees with (a warm one): the plain solve, if it does
        if clean is not None:
            return clean
    estimator = PointEstimator(problem, camera, threshold)
    size = estimator.size
    if m < size + 2:
        return plain().replace(inliers=w > 0.0)
    first = [] if initialize else [camera]
    if initialize or restart:  # the start from every pin, refined on them all a little, is a hypothesis
        linear = initial_camera(problem, camera)
        plain.options["start"] = linear  # (and the plain solve's second start)
        first.append(refine(estimator.inside, linear, FIRST_STEPS, 1e-10).camera if linear is not None else None)
    best = ransac(estimator, first, confidence=confidence, max_samples=max_samples, seed=seed)
    if best is None:  # no consensus means anything: every pin counts
        return plain().replace(inliers=w > 0.0)
    everyone = estimator.classify(best.camera).all()
    if everyone:  # the consensus keeps every pin: the solve on them all, when it agrees
        clean = _clean(plain(), threshold)
        if clean is not None:
            return clean
    # Refine on the inliers, re-classify, and repeat while the inlier set changes.
    warm = dict(options, restart=False)  # the refinements on the inliers have their starts
    refined = [0]

    def fit(inliers, previous):
        wi = np.zeros_like(w)
        wi[active[inliers]] = w[active[inliers]]
        kept = problem.with_weights(wi)
        starts = [previous.camera] if previous is not None else [best.camera]
        if previous is None and plain.done:
            starts.insert(0, plain().camera)
        tries = [solve_problem(kept, c, **warm) for c in starts]
        sol = min(tries, key=lambda t: (not t.converged, t.rms))
        refined[0] += sol.iterations
        return sol

    def classify(sol, inliers):
        new = sol.errors[active] < threshold
        return new if np.count_nonzero(new) >= size else None

    sol, used = reclassify(fit, classify, estimator.classify(best.camera))
    if used.all():
        clean = _clean(plain(), threshold)
        if clean is not None:
            return clean
    if _doubtful(sol, estimator, used, threshold):  # the solve on every pin is the yardstick
        if estimator.cost(sol.camera) >= estimator.cost(plain().camera) and plain().converged:
            return plain().replace(inliers=w > 0.0)  # leaving pins out did not help: nothing is an outlier
    mask = np.zeros(len(w), bool)
    mask[active[used]] = True
    outliers = m - int(np.count_nonzero(used))
    warnings = []
    if outliers:
        warnings.append(
            Warning(
                OUTLIERS,
                f"{outliers} of {m} pins are more than {threshold:g} px off the camera the others agree on: "
                "check their targets (they were left out of the solve)",
            )
        )
    # iterations: the Newton iterations of the plain solve (when it ran) and of the refinements on the inliers.
    total = (plain().iterations if plain.done else 0) + refined[0]
    given = best.first == 0 and not initialize  # the winning consensus is the given camera's
    return sol.replace(inliers=mask, outliers=tuple(warnings), start="given" if given else "initialize",
                       iterations=total)


class _Plain:
    """The solve on every pin (solve() without robust), computed on first use."""

    def __init__(self, problem, camera, options):
        self.problem, self.camera, self.options, self.sol = problem, camera, options, None

    @property
    def done(self) -> bool:
        return self.sol is not None

    def __call__(self) -> Solution:
        if self.sol is None:
            self.sol = solve_problem(self.problem, self.camera, **self.options)
        return self.sol


def _clean(plain: Solution, threshold: float) -> Solution | None:
    """The solve on every pin, when every pin is within the threshold of it and it is sane."""
    problem = plain.problem
    if plain.degenerate is not None:
        return None
    if plain.behind == 0 and not plain.camera.distorted and not problem.lined:  # its residuals are the errors
        h = plain.residuals[problem.active]
        agree = bool(((h * h).sum(axis=1) < threshold * threshold).all())
    else:
        agree = _agree(plain.camera, problem, threshold)
    return plain.replace(inliers=problem.weights > 0.0) if agree else None


def _agree(camera: Camera, problem: Problem, threshold: float) -> bool:
    """Is every pin that counts within the threshold of `camera` (and in front of it)."""
    return bool((_errors2(camera, problem.active_points, problem.active_targets) < threshold * threshold).all())


def _doubtful(sol: Solution, estimator, used, threshold) -> bool:
    """Must the solve on the inliers be compared with the solve on every pin: it did not converge or
    left the sane envelope, or a pin it leaves out is within GUARD thresholds of it."""
    if not sol.converged or sol.degenerate is not None:
        return True
    errors = sol.errors[estimator.rows]
    return bool((errors[~used] < GUARD * threshold).any())


class PointEstimator:
    """RANSAC's hypotheses and scores for point pins (core.ransac's Estimator): the active pins, the
    minimal solver (`kind`) and its sample size, the pins hypotheses are scored on."""

    local_first = True  # the start from every pin, a few steps on them all, refined on its inliers

    def __init__(self, problem: Problem, camera: Camera, threshold: float):
        self.problem, self.camera = problem, camera
        self.rows = np.flatnonzero(problem.active)  # the active pins
        m = len(self.rows)
        self.P = problem.points[self.rows]
        self.T = problem.targets[self.rows]
        self.cap = threshold * threshold
        self.threshold = threshold
        centred = self.P - self.P.mean(axis=0)
        spread, axes = principal_axes(centred)
        planar = spread[-1] <= NEAR_PLANAR * max(spread[0], 1e-300)
        # A consensus must have the pins a solve from nothing needs: a plane 4, space 6, orthographic 4.
        self.size = 4 if camera.orthographic or planar else 6
        locked = problem.locked
        pose = "position" not in locked and "rotation" not in locked and not camera.orthographic
        if pose and "focal" in locked:
            self.kind = "p3p"
        elif pose:
            self.kind = "homography" if planar else "p4pf"
        else:
            self.kind = "fitted"
        self.batch = BATCH[self.kind]
        self.sample_size = SIZE.get(self.kind, self.size)
        # the pins hypotheses are scored on: all of them, or SCORE_PINS spread over the set
        self.scored = np.arange(m) if m <= SCORE_PINS else np.linspace(0, m - 1, SCORE_PINS).astype(int)
        self.inside = problem.subset(self.rows[self.scored])
        self.Ps, self.Ts = self.P[self.scored], self.T[self.scored]
        pp = np.asarray(camera.principal_point)
        if self.kind != "fitted":
            # the minimal solvers are pinhole: the start's lens taken out of the targets, square pixels
            pinhole = undistorted_targets(self.T, camera.distortion, camera.focal, camera.principal_point,
                                          camera.aspect)  # fmt: skip
            self.image = (pinhole - pp) / (1.0, camera.aspect)
        if self.kind == "homography":
            self.centre, self.plane = self.P.mean(axis=0), np.stack([axes[0], axes[1], np.cross(axes[0], axes[1])])
            self.ab = centred @ self.plane[:2].T
            self.extent = max(float(np.abs(self.image).max()), 1.0)
        self.err2 = None

    # -- core.ransac's Estimator ----------------------------------------------------------------

    def draw(self, rng, n: int) -> dict:
        """The cameras (f (H,), R (H, 3, 3), C (H, 3)) of n random samples."""
        if self.kind == "fitted":
            return self._fitted(rng, n)
        idx = _samples(rng, n, len(self.rows), self.sample_size)
        P, x = self.P[idx], self.image[idx]
        if self.kind == "p3p":
            f = self.camera.focal
            rays = np.concatenate([x / f, np.ones(x.shape[:2] + (1,))], axis=2)
            rays /= np.sqrt((rays * rays).sum(axis=2, keepdims=True))
            R, t, ok = p3p(rays, P)
            focal = np.full(ok.shape, f)
        elif self.kind == "p4pf":
            focal, R, t, ratio, ok = p4pf(x, P)
            ok &= (ratio < FOCAL_RATIO) & (ratio > 1.0 / FOCAL_RATIO)
        else:
            H, good = homographies(self.ab[idx], x)
            focal, Rp, t, ok = plane_poses(H, None, self.extent)  # the focal from eq. 12 (held: P3P)
            ok &= good
            R = Rp @ self.plane  # plane frame -> world: (a, b, 0) = E (X - centre)
            t = t - np.einsum("bij,j->bi", R, self.centre)
        R, t, focal = R[ok], t[ok], focal[ok]
        C = -np.einsum("hji,hj->hi", R, t)
        return dict(f=focal, R=R, C=C)

    def score(self, hypotheses) -> np.ndarray:
        """The MSAC cost of every hypothesis at once, on the scored pins (H,)."""
        f, R, C = hypotheses["f"], hypotheses["R"], hypotheses["C"]
        if not len(f):
            self.err2 = np.zeros((0, len(self.Ps)))
            return np.zeros(0)
        X = (self.Ps[None] - C[:, None]) @ R.transpose(0, 2, 1)  # (H, m, 3) in each camera's frame
        cam = self.camera
        with np.errstate(all="ignore"):
            if cam.orthographic:
                xy, behind = X[:, :, :2], None
            else:
                behind = ~(X[:, :, 2] > 0.0)
                xy = X[:, :, :2] / X[:, :, 2:3]
                if cam.distorted:
                    xy[behind] = 0.0
                    xy = _through_lens(cam, xy, f)
            du = f[:, None] * xy[:, :, 0] + (cam.principal_point[0] - self.Ts[:, 0])
            dv = cam.aspect * f[:, None] * xy[:, :, 1] + (cam.principal_point[1] - self.Ts[:, 1])
            err2 = du * du + dv * dv
        if behind is not None:
            err2[behind] = np.inf
        err2[~np.isfinite(err2)] = np.inf
        self.err2 = err2
        return np.minimum(err2, self.cap).sum(axis=1)

    def pick(self, hypotheses, i: int) -> tuple:
        f, R, C = hypotheses["f"][i], hypotheses["R"][i], hypotheses["C"][i]
        cam = self.camera
        camera = Camera(float(f), cam.principal_point, quaternion.from_matrix(R), tuple(C), cam.aspect,
                        cam.projection, cam.distortion)  # fmt: skip
        return camera, self.err2[i] < self.cap

    def consensus(self, camera: Camera) -> tuple:
        """(inliers, MSAC cost) of one camera on the scored pins."""
        err2 = _errors2(camera, self.Ps, self.Ts)
        return err2 < self.cap, float(np.minimum(err2, self.cap).sum())

    def sound(self, inliers, camera) -> bool:
        return int(np.count_nonzero(inliers)) >= self.size

    def local(self, inliers, camera) -> Camera:
        """LO-RANSAC: a few Newton steps on the consensus."""
        return refine(self.inside.with_weights(inliers * self.inside.weights), camera, LOCAL_STEPS, 1e-10).camera

    def chance(self, inliers) -> float:
        return max(np.count_nonzero(inliers) / max(len(inliers), 1), 1e-3) ** self.sample_size

    # -- on every active pin --------------------------------------------------------------------

    def classify(self, camera: Camera) -> np.ndarray:
        """(m,) which active pins are within the threshold of `camera`."""
        return _errors2(camera, self.P, self.T) < self.cap

    def cost(self, camera: Camera) -> float:
        """The MSAC cost of `camera` on every active pin."""
        return float(np.minimum(_errors2(camera, self.P, self.T), self.cap).sum())

    def _fitted(self, rng, n: int) -> dict:
        """Cameras fitted to samples of `size` pins one at a time (core.start's sample_camera, then
        Newton steps on the sample for the known principal point)."""
        cams = []
        inside, k = self.problem.subset(self.rows), self.size
        for _ in range(n):
            sample = inside.subset(rng.choice(len(self.rows), k, replace=False)).with_weights(np.ones(k))
            start = sample_camera(sample, self.camera, planar=k == 4)
            if start is not None:
                cams.append(refine(sample, start, SAMPLE_STEPS, 1e-8).camera)
        R = np.array([c.rotation_matrix for c in cams]).reshape(-1, 3, 3)
        return dict(f=np.array([c.focal for c in cams]), R=R, C=np.array([c.position for c in cams]).reshape(-1, 3))


def _errors2(camera: Camera, P, T) -> np.ndarray:
    """(m,) squared pixel errors of `camera` at the pins, inf for a pin at or behind a perspective one
    (camera.project's projection, once)."""
    X = camera.to_camera(P)
    with np.errstate(all="ignore"):
        if camera.orthographic:
            xy, behind = X[:, :2], None
        else:
            behind = ~(X[:, 2] > 0.0)
            xy = X[:, :2] / X[:, 2:3]
            if camera.distorted:
                xy[behind] = 0.0
                try:
                    xy = camera.distortion.apply(xy, camera.focal, camera.aspect)
                except ValueError:  # beyond where the lens folds: each pin on its own
                    xy = np.array([_one_through(camera, p) for p in xy])
        du = camera.focal * xy[:, 0] + (camera.principal_point[0] - T[:, 0])
        dv = camera.aspect * camera.focal * xy[:, 1] + (camera.principal_point[1] - T[:, 1])
        err2 = du * du + dv * dv
    if behind is not None:
        err2[behind] = np.inf
    err2[~np.isfinite(err2)] = np.inf
    return err2


def _one_through(camera: Camera, xy) -> np.ndarray:
    try:
        return camera.distortion.apply(xy[None], camera.focal, camera.aspect)[0]
    except ValueError:
        return np.full(2, np.nan)


def _through_lens(camera: Camera, xy, focal) -> np.ndarray:
    """Normalised points (H, m, 2) through the camera's lens (each hypothesis's focal for the models
    that use it), NaN where the lens has no value there."""
    H, m, _ = xy.shape
    lens = camera.distortion
    xy = np.where(np.isfinite(xy), xy, 0.0)
    try:
        return lens.apply(xy.reshape(-1, 2), np.repeat(focal, m), camera.aspect).reshape(H, m, 2)
    except ValueError:  # some hypothesis puts a pin beyond where the lens folds: each on its own
        out = np.full((H, m, 2), np.nan)
        for h in range(H):
            try:
                out[h] = lens.apply(xy[h], focal[h], camera.aspect)
            except ValueError:
                pass
        return out


def _samples(rng, n: int, m: int, k: int) -> np.ndarray:
    """(n, k) random samples of k distinct indices below m (rows with a repeat drawn again)."""
    idx = rng.integers(0, m, (n, k))
    while True:
        s = np.sort(idx, axis=1)
        bad = (s[:, 1:] == s[:, :-1]).any(axis=1)
        if not bad.any():
            return idx
        idx[bad] = rng.integers(0, m, (int(np.count_nonzero(bad)), k))
