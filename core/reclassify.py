"""The refinement on a robust solve's inliers, repeated while it changes them: fit on the inliers,
classify every pin again against the fit (its error below the threshold), and fit again on the new
set, at most ROUNDS times (calibration notes, "Robust Linear Method with RANSAC", step 4, made a
fixed point). One loop for every robust solve: one camera's points (core.robust), points with lines
(core.robust_lines) and many views (core.views, the add-on's joint solve of a shot through it)."""

from __future__ import annotations

from typing import Callable

import numpy as np

ROUNDS = 4  # fits at most


def refitting(iterate: Callable, start: Callable, weights, total: list) -> Callable:
    """reclassify's fit for a solve whose state is a dict with "x" and "iterations": iterate(x,
    weights) from start() (or the previous fit's x) with the pins left out weighted 0, its
    iterations added to total[0]."""

    def fit(inliers, previous):
        state = iterate(start() if previous is None else previous["x"], np.where(inliers, weights, 0.0))
        total[0] += state["iterations"]
        return state

    return fit


def reclassify(fit: Callable, classify: Callable, inliers, rounds: int = ROUNDS) -> tuple:
    """(the last fit, the inliers it ran on). fit(inliers, previous fit or None) -> a fit, or None to
    stop (the previous one stays); classify(fit, inliers) -> the new inliers, or None to stop (a fit
    that cannot be trusted to classify, a set that would mean nothing). Inliers are a bool array
    or a tuple (or list) of them."""
    result, used = None, inliers
    for _ in range(rounds):
        attempt = fit(inliers, result)
        if attempt is None:
            break
        result, used = attempt, inliers
        new = classify(result, inliers)
        if new is None or same(new, inliers):
            break
        inliers = new
    return result, used


def same(a, b) -> bool:
    """Are two inlier sets equal (bool arrays, or tuples or lists of them)."""
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    return bool(np.array_equal(a, b))
