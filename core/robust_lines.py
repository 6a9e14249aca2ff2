"""Robust solving with line pins (issue 12): RANSAC over point, edge and direction pins together
(calibration notes, "Robust Linear Method with RANSAC"). Hypotheses, taking turns: the DLT of 6
pins drawn from the points and edges (2 equations each, 12 >= 11: core.initialize's
from_dlt_lines), and, with two or more directions, two segments of each direction (their
vanishing points: the focal length and rotation in closed form, core.vanishing) with up to two
point or edge pins for the position. Every pin is scored by its error in pixels (a point's
distance from its target, an edge's or a direction segment's larger endpoint distance); MSAC
keeps the best sound consensus (one that determines everything all the pins determine, with an
equation to spare: `sound`; a few segments fit any camera, and segments alone leave the
position unseen, so neither may call the point pins outliers), LO-RANSAC refines it on its
inliers, and the refinement on the inliers is repeated while the inlier set changes. Pins whose
error stays above the threshold are outliers. The search is core.ransac's, over LineEstimator
(hypotheses fitted one at a time, each that beats the best refined as it comes), the repetition
core.reclassify's."""

from __future__ import annotations

import numpy as np

from . import kinds
from . import lines as line_pins
from .camera import Camera
from .diagnostics import OUTLIERS, Warning
from .initialize import from_dlt_lines
from .problem import Problem
from .quaternion import from_matrix
from .ransac import ransac
from .reclassify import reclassify, same
from .refine import refine
from .restart import solve_problem
from .solution import Solution
from .vanishing import group_directions, start_from_directions

SAMPLE = 6  # pins (points or edges) a hypothesis is drawn from


def pin_errors(problem: Problem, camera: Camera) -> tuple:
    """(points (m,), edges (k,), direction segments (j,)) errors in pixels at `camera`, inf for a
    point or an edge endpoint at or behind it."""
    P = problem.points
    out = []
    X = camera.to_camera(P)
    e = np.full(len(P), np.inf)
    ok = X[:, 2] > 0.0
    if ok.any():
        e[ok] = np.hypot(*(camera.project(P[ok]) - problem.targets[ok]).T)
    out.append(e)
    if problem.edges:
        ends = problem.edges[0]
        depth = camera.to_camera(ends.reshape(-1, 3))[:, 2].reshape(-1, 2)
        d = np.abs(line_pins.edge_distances(camera, ends, problem.edges[1])).max(axis=1)
        out.append(np.where((depth > 0.0).all(axis=1), d, np.inf))
    else:
        out.append(np.zeros(0))
    if problem.directions:
        held = line_pins.held_segments(problem, camera)
        R, f, pp, a = camera.rotation_matrix, camera.focal, camera.principal_point, camera.aspect
        out.append(np.abs(line_pins.direction_block(problem.directions[0], held, R, f, pp, a, 9, False)[0]).max(axis=1))
    else:
        out.append(np.zeros(0))
    return tuple(out)


def robust_solve_lines(problem: Problem, camera: Camera, threshold: float, *, initialize=False, restart=True,
                       restart_rms=4.0, max_iterations=100, tolerance=1e-12, confidence=0.99, max_samples=300,
                       seed=0) -> Solution:  # fmt: skip
    """solve() with robust=True and line pins."""
    options = dict(restart=restart, restart_rms=restart_rms, max_iterations=max_iterations, tolerance=tolerance)
    warm = dict(options, restart=False)
    estimator = LineEstimator(problem, camera, threshold)
    active = estimator.active
    total = sum(int(np.count_nonzero(a)) for a in active)
    plain = solve_problem(problem, camera, initialize=initialize, **options)
    all_in = tuple(a.copy() for a in active)
    inl, _ = estimator.consensus(plain.camera)
    if plain.degenerate is None and all(np.array_equal(i, a) for i, a in zip(inl, active, strict=True)):
        return _with_inliers(plain, all_in)
    best = ransac(estimator, [plain.camera], confidence=confidence, max_samples=max_samples, seed=seed)
    if best is None:  # no consensus means anything: every pin counts
        return _with_inliers(plain, all_in)
    fresh = None if best.first is not None else best.camera
    refined = [0]

    def fit(inliers, previous):
        starts = [plain.camera] if previous is None else [previous.camera]
        if previous is None and fresh is not None:
            starts.append(fresh)
        try:
            tries = [solve_problem(estimator.kept(inliers), c, **warm) for c in starts]
        except ValueError:
            return None
        sol = min(tries, key=lambda t: (t.degenerate is not None, not t.converged, t.rms))
        refined[0] += sol.iterations
        return sol

    def classify(sol, inliers):
        new, _ = estimator.consensus(sol.camera)
        return new if same(new, inliers) or sound(problem, new, sol.camera) else None

    sol, used = reclassify(fit, classify, best.inliers)
    # Leaving pins out must not make the capped cost worse (by more than its round-off and noise:
    # 1%; at equal cost the solve without the pins beyond the threshold is the unbiased one).
    if sol is None or sol.degenerate is not None or not sound(problem, used, sol.camera):
        return _with_inliers(plain, all_in)
    worse = estimator.consensus(sol.camera)[1] > 1.01 * estimator.consensus(plain.camera)[1]
    if plain.converged and (worse or not sol.converged):
        return _with_inliers(plain, all_in)
    outliers = total - sum(int(np.count_nonzero(u)) for u in used)
    warnings = []
    if outliers:
        off = [int(np.count_nonzero(a & ~u)) for u, a in zip(used, active, strict=True)]  # points, edges, directions
        of = [int(np.count_nonzero(a)) for a in active]
        counted = [f"{off[0]} of {of[0]} pins"] * bool(off[0])
        if off[1] + off[2]:
            kinds = " and ".join(n for n, c in (("edge", off[1]), ("direction", off[2])) if c)
            counted.append(f"{off[1] + off[2]} of {of[1] + of[2]} lines ({kinds})")
        warnings.append(
            Warning(
                OUTLIERS,
                f"{' and '.join(counted)} {'is' if sum(off) == 1 else 'are'} more than {threshold:g} px off the "
                "camera the others agree on: check them (they were left out of the solve)",
                tuple(int(i) for i in np.flatnonzero(active[0] & ~used[0])),
            )
        )
    full = sol.replace(problem=problem)
    return _with_inliers(full, used).replace(outliers=tuple(warnings), iterations=plain.iterations + refined[0],
                                             start="initialize" if fresh is not None else plain.start)  # fmt: skip


class LineEstimator:
    """RANSAC's hypotheses and scores for point, edge and direction pins together (core.ransac's
    Estimator): hypotheses fitted one at a time, taking turns between the DLT of SAMPLE point and
    edge pins and two segments of each direction with up to two point or edge pins."""

    batch = 1
    local_first = False  # the plain solve's consensus stands as it is (it is a solve on every pin)

    def __init__(self, problem: Problem, camera: Camera, threshold: float):
        self.problem, self.camera, self.threshold = problem, camera, threshold
        self.weights = [problem.weights, problem.edges[2] if problem.edges else np.zeros(0),
                        problem.directions[2] if problem.directions else np.zeros(0)]  # fmt: skip
        self.active = [w > 0.0 for w in self.weights]
        self.cap = threshold * threshold
        self.pins = [("p", i) for i in np.flatnonzero(self.active[0])]
        self.pins += [("e", i) for i in np.flatnonzero(self.active[1])]
        self.groups = _direction_groups(problem, self.active[2])
        self.pinhole = _pinhole_pins(problem, camera)
        self.dlt = len(self.pins) >= SAMPLE + 2
        self.kinds = (["dlt"] if self.dlt else []) + (["directions"] if self.groups else [])
        self.focal = camera.focal if "focal" in problem.locked else None
        self.drawn = 0
        self.scored = []

    def draw(self, rng, n: int) -> list | None:
        if not self.kinds:
            return None  # no kind of sample fixes a camera here
        out = []
        for _ in range(n):
            kind = self.kinds[self.drawn % len(self.kinds)]
            self.drawn += 1
            if kind == "dlt":
                start = _dlt_hypothesis(self.problem, self.camera, self.pins,
                                        rng.choice(len(self.pins), SAMPLE, replace=False), self.focal)  # fmt: skip
            else:
                start = _direction_hypothesis(self.problem, self.camera, self.pinhole, self.groups, self.pins, rng,
                                              self.focal)  # fmt: skip
            if start is not None:
                out.append(start)
        return out

    def score(self, hypotheses) -> np.ndarray:
        self.scored = [self.consensus(c) for c in hypotheses]
        return np.array([cost for _, cost in self.scored])

    def pick(self, hypotheses, i: int) -> tuple:
        return hypotheses[i], self.scored[i][0]

    def consensus(self, camera: Camera) -> tuple:
        """(inliers of each kind, MSAC cost) of one camera."""
        errs = pin_errors(self.problem, camera)
        inl = tuple((e < self.threshold) & a for e, a in zip(errs, self.active, strict=True))
        cost = sum(float(np.minimum(e[a] ** 2, self.cap).sum()) for e, a in zip(errs, self.active, strict=True))
        return inl, cost

    def sound(self, inliers, camera) -> bool:
        return sound(self.problem, inliers, camera)

    def local(self, inliers, camera) -> Camera:
        return refine(self.kept(inliers), camera, 10, 1e-10).camera  # LO-RANSAC

    def chance(self, inliers) -> float:
        """The chance of one all-inlier sample of the kinds drawn, at this consensus's inlier ratios."""
        n_pins = len(self.pins)
        ratios = [max(int(np.count_nonzero(i & a)) / max(int(np.count_nonzero(a)), 1), 1e-3)
                  for i, a in zip(inliers, self.active, strict=True)]  # fmt: skip
        good = max(sum(int(np.count_nonzero(i)) for i in inliers[:2]) / max(n_pins, 1), 1e-3)
        chances = []
        if self.dlt:
            chances.append(good**SAMPLE)
        if self.groups:
            chances.append(ratios[2] ** (2 * len(self.groups)) * good ** min(2, n_pins))
        return max(chances) if chances else 1.0

    def kept(self, inliers) -> Problem:
        """The problem with the pins outside `inliers` left out (weight 0)."""
        w = [np.where(i, w, 0.0) for i, w in zip(inliers, self.weights, strict=True)]
        return self.problem.with_weights(w[0]).with_line_weights(w[1] if self.problem.edges else None,
                                                                 w[2] if self.problem.directions else None)  # fmt: skip


def sound(problem: Problem, inliers, camera: Camera) -> bool:
    """Can a consensus (inlier masks of the points, edges and direction segments) mean anything:
    does it determine at `camera` every parameter that all the active pins determine (the rank of
    its rows of the Jacobian, columns scaled as core.newton scales them, Sec. 5.2, equals that of
    all the active pins' rows) with at least one equation to spare (Sec. 5.1's redundancy: 2 per
    point and edge pin, 1 per direction segment)? A few segments that fit some camera exactly,
    or segments alone where point pins see the position, fit whatever chance gave them."""
    count = [int(np.count_nonzero(i)) for i in inliers]
    equations = 2 * count[0] + 2 * count[1] + count[2]
    free = list(problem.free)
    if equations <= 0 or not free:
        return bool(equations > 0)
    f, C = camera.focal, np.asarray(camera.position, dtype=float)
    scale = problem.rms_distance(C)
    view = kinds.View(f, camera.rotation_matrix, C, camera.principal_point, camera.aspect, camera.distortion,
                      1e-9 * scale, True)  # fmt: skip
    J = kinds.stack(problem, view, kinds.prepare(problem, camera))[1][: problem.residual_rows_all]
    if not np.isfinite(J).all():
        return False
    # Columns as core.newton scales them: focal and principal point relative to f, position to the distance.
    D = np.array([f, scale, scale, scale, 1.0, 1.0, 1.0, f, f] + [1.0] * (J.shape[1] - 9))
    Js = J[:, free] * D[free]
    rows_all = np.concatenate([np.repeat(a, 2) for a in _masks(problem, None)])
    rows_in = np.concatenate([np.repeat(a, 2) for a in _masks(problem, inliers)])
    s_all = np.linalg.svd(Js[rows_all], compute_uv=False)
    if not len(s_all) or not s_all[0] > 0.0:
        return False
    tol = 1e-8 * s_all[0]
    rank_all = int(np.count_nonzero(s_all > tol))
    rank_in = int(np.count_nonzero(np.linalg.svd(Js[rows_in], compute_uv=False) > tol)) if rows_in.any() else 0
    return rank_in == rank_all and equations > rank_in


def _masks(problem: Problem, inliers) -> list:
    """The active pins of each kind (points, edges, direction segments), within `inliers` when given."""
    out = [problem.weights > 0.0]
    out.append(problem.edges[2] > 0.0 if problem.edges else np.zeros(0, bool))
    out.append(problem.directions[2] > 0.0 if problem.directions else np.zeros(0, bool))
    return out if inliers is None else [a & i for a, i in zip(out, inliers, strict=True)]


def _direction_groups(problem: Problem, active) -> list:
    """The active direction segments' rows grouped by direction, the groups with 2 or more (a
    vanishing point each, core.vanishing), or [] when fewer than two such groups fix no rotation."""
    if not problem.directions:
        return []
    rows = np.flatnonzero(active)
    groups = [rows[g] for _, g in group_directions(problem.directions[0][rows])] if len(rows) else []
    groups = [g for g in groups if len(g) >= 2]
    return groups if len(groups) >= 2 else []


def _pinhole_pins(problem: Problem, camera: Camera) -> tuple:
    """(targets, edge lines, direction segments) in pixels with `camera`'s lens taken out (the
    closed forms are pinhole), or as they are where the lens cannot be inverted."""
    T = problem.targets
    E = problem.edges[1] if problem.edges else None
    S = problem.directions[1] if problem.directions else None
    if camera.distorted:
        try:
            T = line_pins.pinhole_pixels(camera, T)
            E = None if E is None else line_pins.pinhole_pixels(camera, E)
            S = None if S is None else line_pins.pinhole_pixels(camera, S)
        except ValueError:
            pass
    return T, E, S


def _dlt_hypothesis(problem: Problem, camera: Camera, pins, chosen, focal) -> Camera | None:
    """A camera from the DLT of 6 point and edge pins (core.initialize's from_dlt_lines), or None."""
    ip = np.array([pins[c][1] for c in chosen if pins[c][0] == "p"], dtype=int)
    ie = np.array([pins[c][1] for c in chosen if pins[c][0] == "e"], dtype=int)
    E = (problem.edges[0][ie], problem.edges[1][ie]) if len(ie) else (np.zeros((0, 2, 3)), np.zeros((0, 2, 2)))
    try:
        f, R, C = from_dlt_lines(problem.points[ip], problem.targets[ip], E, camera.principal_point, camera.aspect,
                                  focal)  # fmt: skip
        return Camera(f, camera.principal_point, from_matrix(R), tuple(C), camera.aspect,
                      distortion=camera.distortion)  # fmt: skip
    except (ValueError, np.linalg.LinAlgError):
        return None


def _direction_hypothesis(problem: Problem, camera: Camera, pinhole, groups, pins, rng, focal) -> Camera | None:
    """A camera from two segments of each direction (their vanishing points: the focal length and
    rotation in closed form, core.vanishing) and up to two point or edge pins for its position
    (with the rotation held, position_for_rotation), or None when they fix none."""
    T, E, S = pinhole
    rows = np.concatenate([rng.choice(g, 2, replace=False) for g in groups])
    chosen = rng.choice(len(pins), min(2, len(pins)), replace=False) if pins else []
    ip = np.array([pins[c][1] for c in chosen if pins[c][0] == "p"], dtype=int)
    ie = np.array([pins[c][1] for c in chosen if pins[c][0] == "e"], dtype=int)
    edges = (problem.edges[0][ie], E[ie]) if len(ie) else None
    try:
        s = start_from_directions(problem.directions[0][rows], S[rows], camera.principal_point, camera.aspect,
                                  focal=focal, solve_principal_point="principal_point" not in problem.locked,
                                  points=problem.points[ip], targets=T[ip], edges=edges, start=camera)  # fmt: skip
        return Camera(s.focal, s.principal_point, from_matrix(s.rotation), tuple(s.position), camera.aspect,
                      distortion=camera.distortion)  # fmt: skip
    except (ValueError, np.linalg.LinAlgError):
        return None


def _with_inliers(sol: Solution, masks) -> Solution:
    points, edges, directions = masks
    return sol.replace(inliers=points, edge_inliers=edges, direction_inliers=directions)
