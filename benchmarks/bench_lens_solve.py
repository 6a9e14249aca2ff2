"""Benchmark: one view of 50 pins solved through a lens with k1 and k2 free (POLYNOMIAL, OpenCV's
k1, k2), core.solve side by side with OpenCV's cv2.calibrateCamera on the same view with the same
free parameters (focal with fixed aspect, k1, k2 and the pose; principal point fixed; no
tangential terms, no k3), from the same intrinsic guess.

    .venv/bin/python -m benchmarks.bench_lens_solve

Target (issue "Lens distortion, end to end"): at most 0.6 ms. core is timed as a refinement from
a start 5% off (what a drag or a re-solve does), from a start 20% off, and as a one-off solve
(restart: also from the pins alone, as Solve Camera does). calibrateCamera initialises the pose
itself from the intrinsic guess.
"""

from __future__ import annotations

import math

import numpy as np

from benchmarks.harness import time_interleaved
from core import Camera, Distortion, solve
from core.quaternion import from_matrix

M = 50
W, H = 1280, 720
TRUTH_F = 1000.0
PP = (640.0, 360.0)
LENS = (-0.12, 0.03, 0.0)
NOISE = 0.3
TARGET_MS = 0.6


def scene(rng):
    R = np.array([[0.995, 0.0, -0.0998], [0.0, 1.0, 0.0], [0.0998, 0.0, 0.995]])
    R = np.linalg.svd(R)[0] @ np.linalg.svd(R)[2]
    lens = Distortion("POLYNOMIAL", LENS, (W, H))
    truth = Camera(TRUTH_F, PP, from_matrix(R), (0.4, -0.3, -9.0), distortion=lens)
    uv = rng.uniform((30, 30), (W - 30, H - 30), (M, 2))
    depth = rng.uniform(7.0, 11.0, M)
    X = np.column_stack([(uv - PP) / TRUTH_F, np.ones(M)]) * depth[:, None]
    P = X @ truth.rotation_matrix + np.asarray(truth.position)
    T = truth.project(P) + rng.normal(0.0, NOISE, (M, 2))
    return truth, P, T


def off(truth, frac):
    turn = 0.25 * frac
    c, s = math.cos(turn), math.sin(turn)
    R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) @ truth.rotation_matrix
    pinhole = Distortion("POLYNOMIAL", (0.0, 0.0, 0.0), (W, H))
    position = tuple(np.asarray(truth.position) * (1 - frac))
    return truth.replace(focal=truth.focal * (1 + frac), position=position, rotation=from_matrix(R), distortion=pinhole)


def main():
    try:
        import cv2
    except ImportError:
        cv2 = None
    rng = np.random.default_rng(7)
    truth, P, T = scene(rng)
    runs = {
        "core, refine from 5% off": lambda: solve(P, T, off(truth, 0.05), solve_distortion=("k1", "k2"), restart=False),
        "core, refine from 20% off": lambda: solve(P, T, off(truth, 0.2), solve_distortion=("k1", "k2"), restart=False),
        "core, one-off (both starts)": lambda: solve(P, T, off(truth, 0.2), solve_distortion=("k1", "k2")),
    }
    if cv2 is not None:
        obj = P.astype(np.float32).reshape(-1, 1, 3)
        img = T.astype(np.float32).reshape(-1, 1, 2)
        flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_PRINCIPAL_POINT | cv2.CALIB_FIX_ASPECT_RATIO
                 | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3)  # fmt: skip
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)

        def opencv(guess):
            K0 = np.array([[guess, 0, PP[0]], [0, guess, PP[1]], [0, 0, 1]], dtype=float)
            return cv2.calibrateCamera([obj], [img], (W, H), K0, np.zeros(5), flags=flags, criteria=crit)

        runs["cv2.calibrateCamera, guess 5% off"] = lambda: opencv(TRUTH_F * 1.05)
        runs["cv2.calibrateCamera, guess 20% off"] = lambda: opencv(TRUTH_F * 1.2)
    for _ in range(3):
        for run in runs.values():
            run()
    timings = time_interleaved(runs, 300)
    print(f"one view, {M} pins over {W}x{H}, POLYNOMIAL k1={LENS[0]}, k2={LENS[1]}, {NOISE} px noise; "
          f"k1, k2, focal and pose free (best / median of repeats)\n")  # fmt: skip
    print("| solver | best ms | median ms | rms px | focal | k1 | k2 |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, t in timings.items():
        out = t.output
        if name.startswith("core"):
            rms, f, k = out.rms, out.camera.focal, out.camera.distortion.coefficients
        else:
            err, K, dist = out[0], out[1], out[2].ravel()
            rms, f, k = err, K[0, 0], dist
        print(f"| {name} | {1e3 * t.best:.3f} | {1e3 * t.median:.3f} | {rms:.4f} | {f:.2f} | {k[0]:.5f} | "
              f"{k[1]:.5f} |")  # fmt: skip
    core_t = timings["core, refine from 5% off"].median * 1e3
    print(f"\ntarget: at most {TARGET_MS} ms: core's refinement from 5% off {core_t:.3f} ms "
          f"({'met' if core_t <= TARGET_MS else 'missed'})")  # fmt: skip


if __name__ == "__main__":
    main()
