"""The start from the pins alone: core.initialize on the active pins, keeping what is locked."""

from __future__ import annotations

import numpy as np

from .camera import Camera
from .initialize import dlt_camera, initialize, initialize_lines, initialize_orthographic, undistorted_targets
from .lines import pinhole_pixels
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


def line_start(problem: Problem, camera: Camera) -> tuple:
    """(a start from the point, edge and direction pins alone, or None; the Warning items it
    found, e.g. direction_sign_ambiguous): core.initialize's initialize_lines on the active pins,
    `camera` the start the direction sign rule measures against, its locked parameters kept."""
    active, locked = problem.active, problem.locked
    E = None if not problem.edges else problem.edges
    D = None if not problem.directions else problem.directions
    T = problem.targets[active]
    if camera.distorted:  # the closed forms are pinhole: the lens taken out of every pixel first
        try:
            T = pinhole_pixels(camera, T)
            E = None if E is None else (E[0], pinhole_pixels(camera, E[1]), E[2])
            D = None if D is None else (D[0], pinhole_pixels(camera, D[1]), D[2])
        except ValueError:
            return None, ()
    try:
        start, notes = initialize_lines(
            problem.points[active], T, camera.principal_point, camera.aspect,
            camera.focal if "focal" in locked else None,
            edges=None if E is None else E[:2], directions=None if D is None else D[:2],
            edge_weights=None if E is None else E[2], direction_weights=None if D is None else D[2],
            start=camera, solve_principal_point="principal_point" not in locked,
        )  # fmt: skip
    except (ValueError, np.linalg.LinAlgError):
        return None, ()
    return _keep_locked(start.replace(distortion=camera.distortion), camera, locked), notes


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
