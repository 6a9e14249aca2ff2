"""Robust solving: RANSAC over minimal sets, then refinement on the inliers (calibration notes,
"Robust Linear Method with RANSAC"). Pins whose error stays above the threshold are outliers.
Depends on the solvers (start, refine, restart); nothing depends on it but solve()."""

from __future__ import annotations

import math

import numpy as np

from .camera import Camera
from .diagnostics import OUTLIERS, Warning
from .problem import Problem
from .refine import refine
from .restart import solve_problem
from .robust_lines import ransac_lines
from .solution import Solution
from .start import sample_camera

SAMPLE_STEPS = 1  # Newton steps that fit a sample's linear start to the known principal point


def ransac(problem: Problem, camera: Camera, threshold: float, *, initialize=False, restart=True, restart_rms=4.0,
           max_iterations=100, tolerance=1e-12, confidence=0.99, max_samples=300, seed=0) -> Solution:  # fmt: skip
    """solve() with robust=True."""
    if not threshold > 0.0:
        raise ValueError(f"threshold must be a positive number of pixels, got {threshold!r}")
    if problem.lined:  # RANSAC over the line pins too (core.robust_lines)
        return ransac_lines(problem, camera, threshold, initialize=initialize, restart=restart,
                            restart_rms=restart_rms, max_iterations=max_iterations, tolerance=tolerance,
                            confidence=confidence, max_samples=max_samples, seed=seed)  # fmt: skip
    options = dict(restart=restart, restart_rms=restart_rms, max_iterations=max_iterations, tolerance=tolerance)
    warm = dict(options, restart=False)  # the refinements on the inliers have their starts
    P, w = problem.points, problem.weights
    active = np.flatnonzero(problem.active)
    m = len(active)
    inside = problem.subset(active)
    Pa, Ta = inside.points, inside.targets
    spread = np.linalg.svd(Pa - Pa.mean(axis=0), compute_uv=False) if m >= 3 else np.zeros(3)
    # A minimal-ish set: a plane needs 4 pins, space 6; an orthographic view (6 unknowns) 4.
    size = 4 if camera.orthographic or spread[-1] <= 1e-2 * max(spread[0], 1e-300) else 6
    plain = solve_problem(problem, camera, initialize=initialize, **options)
    if m < size + 2:  # too few pins to tell an outlier from the rest
        return plain.replace(inliers=w > 0.0)
    cap = threshold * threshold

    def score(cam):
        """MSAC: inliers and the sum of errors^2 capped at threshold^2 (lower is better)."""
        X = cam.to_camera(Pa)
        err2 = np.full(m, np.inf)
        ok = X[:, 2] > 0 if not cam.orthographic else np.ones(m, bool)
        if np.any(ok):
            d = cam.project(Pa[ok]) - Ta[ok]
            err2[ok] = np.einsum("ij,ij->i", d, d)
        return err2 < cap, float(np.minimum(err2, cap).sum())

    best_inl, best_cost = score(plain.camera)
    if plain.degenerate is None and best_inl.all():
        return plain.replace(inliers=w > 0.0)  # every pin within the threshold: nothing is an outlier
    best_from = plain.start  # which start the winning hypothesis came from
    fresh = None
    rng = np.random.default_rng(seed)

    def samples_for(inliers) -> int:
        """Samples for `confidence` of drawing one all-inlier set at this inlier ratio (the
        standard adaptive count; log1p: the chance of one all-inlier sample can be ~1e-18)."""
        good = max(np.count_nonzero(inliers) / m, 1e-3) ** size
        return math.ceil(math.log(1 - confidence) / math.log1p(-good)) if 0 < good < 1 else 1

    needed, k = samples_for(best_inl), 0
    while k < min(needed, max_samples):
        k += 1
        sample = inside.subset(rng.choice(m, size, replace=False)).with_weights(np.ones(size))
        start = sample_camera(sample, camera, planar=size == 4)
        if start is None:
            continue
        # The linear start ignores the known principal point: Newton steps on the sample fix that.
        start = refine(sample, start, SAMPLE_STEPS, 1e-8).camera
        inl, cost = score(start)
        if cost < best_cost:
            if np.count_nonzero(inl) >= size:
                # Local optimization (LO-RANSAC): refine the hypothesis on its inliers, score again.
                better = refine(inside.with_weights(inl * inside.weights), start, 10, 1e-10).camera
                inl_lo, cost_lo = score(better)
                if cost_lo < cost:
                    start, inl, cost = better, inl_lo, cost_lo
            best_inl, best_cost, fresh = inl, cost, start
            best_from = "initialize"
            needed = samples_for(inl)
    if np.count_nonzero(best_inl) < size:
        return plain.replace(inliers=w > 0.0)
    # Refine on the inliers, re-classify, and repeat while the inlier set changes.
    inliers, sol, refined = best_inl, None, 0
    for _ in range(4):
        wi = np.zeros_like(w)
        wi[active[inliers]] = w[active[inliers]]
        kept = problem.with_weights(wi)
        starts = [plain.camera] if sol is None else [sol.camera]
        if sol is None and fresh is not None:
            starts.append(fresh)
        tries = [solve_problem(kept, c, **warm) for c in starts]
        sol = min(tries, key=lambda t: (not t.converged, t.rms))
        refined += sol.iterations
        used = inliers
        new = sol.errors[active] < threshold
        if np.array_equal(new, inliers) or np.count_nonzero(new) < size:
            break
        inliers = new
    if score(sol.camera)[1] >= score(plain.camera)[1] and plain.converged:
        return plain.replace(inliers=w > 0.0)  # leaving pins out did not help: nothing is an outlier
    mask = np.zeros(len(P), bool)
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
    # iterations: the Newton iterations of the plain solve and of the refinements on the inliers.
    total = plain.iterations + refined
    return sol.replace(inliers=mask, outliers=tuple(warnings), start=best_from, iterations=total)
