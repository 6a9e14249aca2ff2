"""The start from the pins alone: core.initialize on the active pins, keeping what is locked."""

from __future__ import annotations

import numpy as np

from .camera import Camera
from .initialize import dlt_camera, initialize, initialize_orthographic, undistorted_targets
from .problem import Problem

# A start is rough and the refinement that follows uses every pin: the linear solve of a large
# pin set runs on this many of them, spread over the set (falling back to all of them).
START_POINTS = 500


def initial_camera(problem: Problem, camera: Camera) -> Camera | None:
    """A start from the correspondences alone (calibration notes, "Compute P: Linear Method" and
    "Calibration with Planar Object"; for an orthographic camera "Camera Calibration under Weak
    Perspective Projection"), with the locked parameters, principal point, aspect and projection
    of `camera`; None when the pins cannot fix one."""
    active = problem.active
    P, T, locked = problem.points[active], problem.targets[active], problem.locked
    T = undistorted_targets(T, camera.distortion, camera.focal, camera.principal_point, camera.aspect)
    try:
        if camera.orthographic:
            start = initialize_orthographic(P, T, camera.principal_point, camera.aspect, position=camera.position)
        else:
            start = _perspective_start(P, T, camera, locked)
    except (ValueError, np.linalg.LinAlgError):
        return None
    return _keep_locked(start, camera, locked)


def _perspective_start(P, T, camera: Camera, locked) -> Camera:
    """initialize on at most START_POINTS pins spread over the set, or on all of them when that fails."""
    known = camera.focal if "focal" in locked else None
    if len(P) > START_POINTS:
        rows = np.linspace(0, len(P) - 1, START_POINTS).astype(int)
        try:
            return initialize(P[rows], T[rows], camera.principal_point, camera.aspect, focal=known)
        except (ValueError, np.linalg.LinAlgError):
            pass
    return initialize(P, T, camera.principal_point, camera.aspect, focal=known)


def _keep_locked(start: Camera, camera: Camera, locked) -> Camera:
    """start with the locked parameters (and the lens distortion) taken from camera."""
    keep = {} if camera.distortion is None else {"distortion": camera.distortion}
    if "position" in locked:
        keep["position"] = camera.position
    if "rotation" in locked:
        keep["rotation"] = camera.rotation
    if "focal" in locked:
        keep["focal"] = camera.focal
    return start.replace(**keep) if keep else start


def sample_camera(sample: Problem, camera: Camera, planar: bool) -> Camera | None:
    """A start from a RANSAC sample (all its pins count): the DLT alone for a sample in space,
    else as initial_camera; the locked parameters of `camera` kept."""
    if camera.orthographic or planar or len(sample.points) < 6:
        return initial_camera(sample, camera)
    try:
        known = camera.focal if "focal" in sample.locked else None
        T = undistorted_targets(sample.targets, camera.distortion, camera.focal, camera.principal_point, camera.aspect)
        start = dlt_camera(sample.points, T, camera.principal_point, camera.aspect, focal=known)
    except (ValueError, np.linalg.LinAlgError):
        return None
    return _keep_locked(start, camera, sample.locked)
