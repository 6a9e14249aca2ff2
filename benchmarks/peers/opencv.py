"""OpenCV: calibrateCamera on one view for 7 DOF, solvePnP (ITERATIVE, from the start pose) for 6."""

from __future__ import annotations

import cv2
import numpy as np

import core
from benchmarks.peers import MAX_ITERATIONS, Outcome
from benchmarks.scenes import IMAGE

# OpenCV's EPS test is on the relative change of the parameter vector.
CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, MAX_ITERATIONS, 1e-12)
CALIBRATE_FLAGS = (
    cv2.CALIB_USE_INTRINSIC_GUESS  # also what lets calibrateCamera take non-planar points
    | cv2.CALIB_FIX_PRINCIPAL_POINT
    | cv2.CALIB_FIX_ASPECT_RATIO  # fx / fy held: one focal, like core
    | cv2.CALIB_ZERO_TANGENT_DIST
    | cv2.CALIB_FIX_K1
    | cv2.CALIB_FIX_K2
    | cv2.CALIB_FIX_K3
    | cv2.CALIB_FIX_K4
    | cv2.CALIB_FIX_K5
    | cv2.CALIB_FIX_K6
)


def intrinsics(cam: core.Camera) -> np.ndarray:
    """OpenCV's camera matrix K of a core camera."""
    return np.array(
        [
            [cam.focal, 0.0, cam.principal_point[0]],
            [0.0, cam.aspect * cam.focal, cam.principal_point[1]],
            [0.0, 0.0, 1.0],
        ]
    )


def extrinsics(cam: core.Camera) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV's (rvec, tvec) of a core camera: X_cam = R (P - C) = R P + t with t = -R C."""
    R = cam.rotation_matrix
    rvec, _ = cv2.Rodrigues(R)
    return rvec, (-R @ np.asarray(cam.position)).reshape(3, 1)


def outcome(K, rvec, tvec, converged) -> Outcome:
    R, _ = cv2.Rodrigues(np.asarray(rvec, float))
    C = -R.T @ np.asarray(tvec, float).reshape(3)
    return Outcome(float(K[0, 0]), R, C, converged)


def make_calibrate7(points, targets, start):
    # calibrateCamera wants float32, one view: (1, m, 3) object and (1, m, 2) image points.
    obj = points.astype(np.float32).reshape(1, -1, 3)
    img = targets.astype(np.float32).reshape(1, -1, 2)
    K0 = intrinsics(start)
    dist0 = np.zeros(5)

    def run():
        # cameraMatrix and distCoeffs are input/output: fresh copies so every repeat starts alike.
        return cv2.calibrateCamera(obj, img, IMAGE, K0.copy(), dist0.copy(), flags=CALIBRATE_FLAGS, criteria=CRITERIA)

    def finish(out):
        _, K, _, rvecs, tvecs = out
        return outcome(K, rvecs[0], tvecs[0], None)  # it reports no convergence

    return run, finish


def make_pnp6(points, targets, start):
    # solvePnP takes float64 (m, 3) / (m, 2) as is (the more precise input, in OpenCV's favour).
    obj = np.ascontiguousarray(points)
    img = np.ascontiguousarray(targets)
    K = intrinsics(start)
    rvec0, tvec0 = extrinsics(start)

    def run():
        # rvec/tvec are refined in place when the guess is used: copies keep the start fixed.
        return cv2.solvePnP(obj, img, K, None, rvec0.copy(), tvec0.copy(), True, cv2.SOLVEPNP_ITERATIVE)

    def finish(out):
        ok, rvec, tvec = out
        return outcome(K, rvec, tvec, bool(ok))

    return run, finish
