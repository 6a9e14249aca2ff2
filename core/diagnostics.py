"""Warnings for pin sets that cannot determine what is being solved, each with a stable code
and a plain sentence."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .jacobian import full_jacobian
from .problem import Problem

COLLINEAR = "collinear"
TOO_FEW_POINTS = "too_few_points"
FOCAL_DEPTH_AMBIGUITY = "focal_depth_ambiguity"
OUTLIERS = "outliers"
PARALLEL_LINES = "parallel_lines"  # the segments of a direction pin are parallel in the image
DIRECTION_SIGN_AMBIGUOUS = "direction_sign_ambiguous"  # lines fit several rotations (half turns)
POSITION_UNCONSTRAINED = "position_unconstrained"  # only direction pins: the position cannot be seen
FOCAL_UNDETERMINED = "focal_undetermined"  # the lines leave the focal length undetermined

_LINE = 1e-3  # second / first spread of the points below which they count as one line
_DEPTH = 0.03  # depth spread / mean depth below which focal length and distance trade off
_CORRELATION = 0.9999  # |correlation| of focal and distance along the view above which they do


@dataclass(frozen=True)
class Warning:
    """code: stable, for code to test; message: a sentence for people; pins: the indices of the
    pins it is about, when it is about some (e.g. those that disagree most)."""

    code: str
    message: str
    pins: tuple = ()


def diagnose(points, targets, camera, *, weights=None, lock=(), solve_principal_point=False) -> list[Warning]:
    """What the active pins cannot determine, for a solve of the unlocked parameters at `camera`
    (the same lock and solve_principal_point as core.solve)."""
    P = np.asarray(points, dtype=float)
    w = np.ones(len(P)) if weights is None else np.asarray(weights, dtype=float)
    locked = {lock} if isinstance(lock, str) else set(lock)
    if not solve_principal_point:
        locked.add("principal_point")
    return diagnose_problem(Problem(P, np.asarray(targets, dtype=float), w, frozenset(locked)), camera)


def diagnose_problem(problem: Problem, camera) -> list[Warning]:
    """diagnose() for a Problem."""
    P = np.unique(problem.points[problem.active], axis=0)  # pins on one point count once
    locked = problem.locked
    n_free = len(problem.free)
    out = []
    m = len(P)
    if 2 * m < n_free:
        out.append(
            Warning(
                TOO_FEW_POINTS,
                f"{m} pin{'s' * (m != 1)} give{'s' * (m == 1)} {2 * m} equations for {n_free} free parameters: the "
                "camera is not determined and moves as little as it can; add pins or lock what you know",
            )
        )
    if m >= 3:
        s = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)
        if s[0] > 0 and s[1] <= _LINE * s[0]:
            out.append(
                Warning(
                    COLLINEAR,
                    "the pins lie on one line in the scene, which leaves the camera free to turn about it: "
                    "pin a point off that line",
                )
            )
    if "focal" not in locked and "position" not in locked and m >= 2 and not camera.orthographic:
        z = camera.to_camera(P)[:, 2]
        if np.all(z > 0):
            spread = (float(z.max()) - float(z.min())) / float(z.mean())
            if spread < _DEPTH or _focal_distance_correlation(P, camera) > _CORRELATION:
                out.append(
                    Warning(
                        FOCAL_DEPTH_AMBIGUITY,
                        f"all pins are at nearly one depth (within {100 * spread:.1f}%), so focal length and "
                        "distance trade off: pin points nearer and farther, or lock the focal length",
                    )
                )
    return out


def _focal_distance_correlation(P, camera) -> float:
    """|correlation| of the focal length and the camera's distance along its view axis in
    (J^T J)^-1 at `camera`: near 1, the pins cannot tell a longer lens from a nearer camera."""
    if len(P) < 4:
        return 0.0
    X = camera.to_camera(P)
    J = full_jacobian(X, camera.rotation_matrix, camera.focal, camera.aspect, False, 7)
    try:
        cov = np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return 1.0
    axis = camera.rotation_matrix[2]
    var_f, var_d, c = cov[0, 0], axis @ cov[1:4, 1:4] @ axis, cov[0, 1:4] @ axis
    return float(abs(c) / np.sqrt(var_f * var_d)) if var_f > 0 and var_d > 0 else 1.0
