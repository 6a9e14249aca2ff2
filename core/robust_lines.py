"""Robust solving with line pins (issue 12): RANSAC over point and edge pins together, the
direction pins scored with them (calibration notes, "Robust Linear Method with RANSAC"). A
hypothesis is the DLT of 6 pins drawn from the points and edges (2 equations each, 12 >= 11:
core.initialize's _from_dlt_lines); every pin is scored by its error in pixels (a point's
distance from its target, an edge's or a direction segment's larger endpoint distance); MSAC
keeps the best, LO-RANSAC refines it on its inliers, and the refinement on the inliers is repeated
while the inlier set changes. Pins whose error stays above the threshold are outliers."""

from __future__ import annotations

import math

import numpy as np

from . import lines as line_pins
from .camera import Camera
from .diagnostics import OUTLIERS, Warning
from .initialize import _from_dlt_lines
from .problem import Problem
from .quaternion import from_matrix
from .refine import refine
from .restart import solve_problem
from .solution import Solution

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


def ransac_lines(problem: Problem, camera: Camera, threshold: float, *, initialize=False, restart=True,
                 restart_rms=4.0, max_iterations=100, tolerance=1e-12, confidence=0.99, max_samples=300,
                 seed=0) -> Solution:  # fmt: skip
    """solve() with robust=True and line pins."""
    options = dict(restart=restart, restart_rms=restart_rms, max_iterations=max_iterations, tolerance=tolerance)
    warm = dict(options, restart=False)
    weights = [problem.weights]
    weights.append(problem.edges[2] if problem.edges else np.zeros(0))
    weights.append(problem.directions[2] if problem.directions else np.zeros(0))
    active = [w > 0.0 for w in weights]
    total = sum(int(np.count_nonzero(a)) for a in active)
    cap = threshold * threshold

    def score(cam):
        errs = pin_errors(problem, cam)
        inl = [(e < threshold) & a for e, a in zip(errs, active, strict=True)]
        cost = sum(float(np.minimum(e[a] ** 2, cap).sum()) for e, a in zip(errs, active, strict=True))
        return inl, cost

    def kept(inl) -> Problem:
        w = [np.where(i, w, 0.0) for i, w in zip(inl, weights, strict=True)]
        return problem.with_weights(w[0]).with_line_weights(w[1] if problem.edges else None,
                                                            w[2] if problem.directions else None)  # fmt: skip

    plain = solve_problem(problem, camera, initialize=initialize, **options)
    all_in = tuple(a.copy() for a in active)
    best_inl, best_cost = score(plain.camera)
    if plain.degenerate is None and all(np.array_equal(i, a) for i, a in zip(best_inl, active, strict=True)):
        return _with_inliers(plain, all_in)
    fresh = None
    pins = [("p", i) for i in np.flatnonzero(active[0])] + [("e", i) for i in np.flatnonzero(active[1])]
    n_pins = len(pins)
    rng = np.random.default_rng(seed)

    def samples_for(inl) -> int:
        good = sum(int(np.count_nonzero(i)) for i in inl[:2])  # point and edge inliers
        ratio = max(good / max(n_pins, 1), 1e-3) ** SAMPLE
        return math.ceil(math.log(1 - confidence) / math.log1p(-ratio)) if 0 < ratio < 1 else 1

    focal = camera.focal if "focal" in problem.locked else None
    if n_pins >= SAMPLE + 2:
        needed, k = samples_for(best_inl), 0
        while k < min(needed, max_samples):
            k += 1
            chosen = rng.choice(n_pins, SAMPLE, replace=False)
            ip = np.array([pins[c][1] for c in chosen if pins[c][0] == "p"], dtype=int)
            ie = np.array([pins[c][1] for c in chosen if pins[c][0] == "e"], dtype=int)
            E = (problem.edges[0][ie], problem.edges[1][ie]) if len(ie) else (np.zeros((0, 2, 3)), np.zeros((0, 2, 2)))
            try:
                f, R, C = _from_dlt_lines(problem.points[ip], problem.targets[ip], E, camera.principal_point,
                                          camera.aspect, focal)  # fmt: skip
                start = Camera(f, camera.principal_point, from_matrix(R), tuple(C), camera.aspect,
                               distortion=camera.distortion)  # fmt: skip
            except (ValueError, np.linalg.LinAlgError):
                continue
            inl, cost = score(start)
            if cost < best_cost:
                if sum(int(np.count_nonzero(i)) for i in inl[:2]) >= SAMPLE:
                    better = refine(kept(inl), start, 10, 1e-10).camera  # LO-RANSAC
                    inl_lo, cost_lo = score(better)
                    if cost_lo < cost:
                        start, inl, cost = better, inl_lo, cost_lo
                best_inl, best_cost, fresh = inl, cost, start
                needed = samples_for(inl)
    inliers, sol, refined = best_inl, None, 0
    used = inliers
    for _ in range(4):
        problem_in = kept(inliers)
        starts = [plain.camera] if sol is None else [sol.camera]
        if sol is None and fresh is not None:
            starts.append(fresh)
        try:
            tries = [solve_problem(problem_in, c, **warm) for c in starts]
        except ValueError:
            break
        sol = min(tries, key=lambda t: (not t.converged, t.rms))
        refined += sol.iterations
        used = inliers
        new, _ = score(sol.camera)
        if all(np.array_equal(a, b) for a, b in zip(new, inliers, strict=True)):
            break
        if sum(int(np.count_nonzero(i)) for i in new) < SAMPLE:
            break
        inliers = new
    # Leaving pins out must not make the capped cost worse (by more than its round-off and noise:
    # 1%; at equal cost the solve without the pins beyond the threshold is the unbiased one).
    if sol is None or (score(sol.camera)[1] > 1.01 * score(plain.camera)[1] and plain.converged):
        return _with_inliers(plain, all_in)
    outliers = total - sum(int(np.count_nonzero(u)) for u in used)
    warnings = []
    if outliers:
        kinds = [n for n, u, a in zip(("point", "edge", "direction"), used, active, strict=True)
                 if np.count_nonzero(a & ~u)]  # fmt: skip
        warnings.append(
            Warning(
                OUTLIERS,
                f"{outliers} of {total} pins ({', '.join(kinds)}) are more than {threshold:g} px off the camera the "
                "others agree on: check them (they were left out of the solve)",
                tuple(int(i) for i in np.flatnonzero(active[0] & ~used[0])),
            )
        )
    full = sol.replace(problem=problem)
    return _with_inliers(full, used).replace(outliers=tuple(warnings), iterations=plain.iterations + refined,
                                             start="initialize" if fresh is not None else plain.start)  # fmt: skip


def _with_inliers(sol: Solution, masks) -> Solution:
    points, edges, directions = masks
    return sol.replace(inliers=points, edge_inliers=edges, direction_inliers=directions)
