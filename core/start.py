"""The start from the pins alone: core.initialize on the active pins, keeping what is locked."""

from __future__ import annotations

import numpy as np

from .camera import Camera
from .initialize import initialize
from .problem import Problem

# A start is rough and the refinement that follows uses every pin: the linear solve of a large
# pin set runs on this many of them, spread over the set (the DLT's SVD grows with the pins).
START_POINTS = 500


def initial_camera(problem: Problem, camera: Camera) -> Camera | None:
    """A start from the correspondences alone (calibration notes, "Compute P: Linear Method" and
    "Calibration with Planar Object"), with the locked parameters, principal point, aspect and
    projection of `camera`; None when the pins cannot fix one."""
    active = problem.active
    P, T, locked = problem.points[active], problem.targets[active], problem.locked
    if camera.orthographic:
        return None
    known = camera.focal if "focal" in locked else None
    subsets = [np.linspace(0, len(P) - 1, START_POINTS).astype(int)] if len(P) > START_POINTS else []
    start = None
    for rows in subsets + [slice(None)]:
        try:
            start = initialize(P[rows], T[rows], camera.principal_point, camera.aspect, focal=known)
            break
        except (ValueError, np.linalg.LinAlgError):
            continue
    if start is None:
        return None
    keep = {}
    if "position" in locked:
        keep["position"] = camera.position
    if "rotation" in locked:
        keep["rotation"] = camera.rotation
    if "focal" in locked:
        keep["focal"] = camera.focal
    return start.replace(**keep) if keep else start
