"""Robust solving: RANSAC over minimal sets, then refinement on the inliers (calibration notes,
"Robust Linear Method with RANSAC"). Pins whose error stays above the threshold are outliers."""

from __future__ import annotations

import math

import numpy as np

from .diagnostics import OUTLIERS, Warning
from .initialize import PLANAR


def ransac(P, T, camera, w, locked, stiff, threshold, max_iterations, tolerance, *, initialize=False,
           confidence=0.99, max_samples=300, seed=0):  # fmt: skip
    """solve() with robust=True (arguments already checked)."""
    from .solver import _initialized, _with, refine, solve_checked

    if not threshold > 0.0:
        raise ValueError(f"threshold must be a positive number of pixels, got {threshold!r}")
    active = np.flatnonzero(w > 0.0)
    m = len(active)
    Pa, Ta = P[active], T[active]
    spread = np.linalg.svd(Pa - Pa.mean(axis=0), compute_uv=False) if m >= 3 else np.zeros(3)
    size = 4 if spread[-1] <= 1e-2 * max(spread[0], 1e-300) else 6  # a plane needs 4, space 6
    plain = solve_checked(P, T, camera, w, locked, stiff, max_iterations, tolerance, initialize=initialize)
    if m < size + 2 or camera.orthographic:  # too few pins to tell an outlier from the rest
        return _with(plain, inliers=w > 0.0)

    def score(cam):
        """MSAC: inliers and the sum of errors^2 capped at threshold^2 (lower is better)."""
        X = cam.to_camera(Pa)
        err2 = np.full(m, np.inf)
        ok = X[:, 2] > 0 if not cam.orthographic else np.ones(m, bool)
        if np.any(ok):
            d = cam.project(Pa[ok]) - Ta[ok]
            err2[ok] = np.einsum("ij,ij->i", d, d)
        inl = err2 < threshold * threshold
        return inl, float(np.minimum(err2, threshold * threshold).sum())

    best_inl, best_cost = score(plain.camera)
    best_from = plain.start  # which start the winning hypothesis came from
    rng = np.random.default_rng(seed)
    ones = np.ones(size)
    needed, k = max_samples, 0
    while k < min(needed, max_samples):
        k += 1
        sample = rng.choice(m, size, replace=False)
        start = _initialized(Pa[sample], Ta[sample], camera, locked)
        if start is None:
            continue
        # The linear start ignores the known principal point: a few Newton steps on the sample fix that.
        start = refine(Pa[sample], Ta[sample], start, ones, locked, stiff, 3, 1e-8).camera
        inl, cost = score(start)
        if cost < best_cost:
            best_inl, best_cost, best_from = inl, cost, "initialize"
            ratio = max(np.count_nonzero(inl) / m, 1e-3)
            good = ratio**size
            needed = math.ceil(math.log(1 - confidence) / math.log(1 - good)) if good < 1 else 1
    if np.count_nonzero(best_inl) < size:
        return _with(plain, inliers=w > 0.0)
    # Refine on the inliers, re-classify, and repeat while the inlier set changes.
    inliers = best_inl
    sol = plain
    for _ in range(4):
        wi = np.zeros_like(w)
        wi[active[inliers]] = w[active[inliers]]
        start = _start_for(sol, best_inl, Pa, Ta, camera, locked) if inliers is best_inl else sol.camera
        sol = solve_checked(P, T, start, wi, locked, stiff, max_iterations, tolerance)
        new = sol.errors[active] < threshold
        if np.array_equal(new, inliers) or np.count_nonzero(new) < size:
            break
        inliers = new
    mask = np.zeros(len(P), bool)
    mask[active[inliers]] = True
    outliers = m - int(np.count_nonzero(inliers))
    warnings = []
    if outliers:
        warnings.append(
            Warning(
                OUTLIERS,
                f"{outliers} of {m} pins are more than {threshold:g} px off the camera the others agree on: "
                "check their targets (they were left out of the solve)",
            )
        )
    return _with(sol, inliers=mask, _extra_warnings=tuple(warnings), start=best_from)


def _start_for(sol, inliers, Pa, Ta, camera, locked):
    """The better start for the first refinement on the inliers: the plain solve's camera, or a
    fresh initialization from the inliers alone."""
    from .solver import _initialized

    fresh = _initialized(Pa[inliers], Ta[inliers], camera, locked)
    return sol.camera if fresh is None else fresh


__all__ = ["ransac", "PLANAR"]
