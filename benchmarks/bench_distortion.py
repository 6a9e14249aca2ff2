"""Benchmark: core.Distortion.undistort of 10^5 pixels for each of Blender's four lens models, side
by side with OpenCV's cv2.undistortPoints on the same points for the models OpenCV has
(POLYNOMIAL = OpenCV's k1, k2, k3; BROWN with k4 = 0 = OpenCV's five coefficients, its p1, p2
being (-p2, p1) of Blender's y-up ones).

    .venv/bin/python -m benchmarks.bench_distortion

Target: at most 20 ms for 10^5 points. OpenCV is timed twice: its default (5 fixed-point
iterations, not converged for a strong lens: its error is printed) and cv2.undistortPointsIter
iterated to 1e-12. The error column is the largest |distort(undistort(p)) - p| in pixels.
"""

from __future__ import annotations

import numpy as np

from benchmarks.harness import time_interleaved
from core.distortion import Distortion

M = 100_000
W, H = 1920, 1080
FOCAL = 1500.0
PP = (1010.0, 520.0)
TARGET_MS = 20.0

LENSES = {
    "POLYNOMIAL": Distortion("POLYNOMIAL", (-0.2, 0.05, -0.01)),
    "DIVISION": Distortion("DIVISION", (-0.1, 0.02)),
    "NUKE": Distortion("NUKE", (0.05, 0.01), (W, H)),
    "BROWN": Distortion("BROWN", (-0.2, 0.05, 0.01, 0.0, 0.003, -0.002)),
}


def opencv_coefficients(lens):
    c = lens.coefficients
    if lens.model == "POLYNOMIAL":
        return np.array([c[0], c[1], 0.0, 0.0, c[2]])
    if lens.model == "BROWN" and c[3] == 0.0:
        return np.array([c[0], c[1], -c[5], c[4], c[2]])
    return None


def main():
    try:
        import cv2
    except ImportError:  # the peer is optional
        cv2 = None
    pixels = np.random.default_rng(1).uniform((0.0, 0.0), (W, H), (M, 2))
    K = np.array([[FOCAL, 0.0, PP[0]], [0.0, FOCAL, PP[1]], [0.0, 0.0, 1.0]])
    print(f"undistort of {M} pixels, {W}x{H}, focal {FOCAL}, principal point {PP} (best of repeats, ms)\n")
    print("| model | core ms | core err px | OpenCV ms | OpenCV err px | OpenCV iter ms | OpenCV iter err px |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    failed = []
    for name, lens in LENSES.items():
        runs = {"core": lambda: lens.undistort(pixels, FOCAL, PP)}
        dist = opencv_coefficients(lens)
        if cv2 is not None and dist is not None:
            src = pixels.reshape(-1, 1, 2)
            crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
            runs["cv"] = lambda: cv2.undistortPoints(src, K, dist, P=K).reshape(-1, 2)
            runs["cv_iter"] = lambda: cv2.undistortPointsIter(src, K, dist, None, K, crit).reshape(-1, 2)
        times = time_interleaved(runs, 15)
        cells = []
        for key in ("core", "cv", "cv_iter"):
            if key not in times:
                cells += ["—", "—"]
                continue
            err = np.abs(lens.distort(times[key].output, FOCAL, PP) - pixels).max()
            cells += [f"{times[key].best * 1e3:.2f}", f"{err:.1e}"]
        print(f"| {name} | " + " | ".join(cells) + " |")
        if times["core"].best * 1e3 > TARGET_MS:
            failed.append(name)
    print(f"\n{'FAIL' if failed else 'PASS'}  undistort of 10^5 points <= {TARGET_MS} ms for every model"
          + (f": over for {failed}" if failed else ""))  # fmt: skip


if __name__ == "__main__":
    main()
