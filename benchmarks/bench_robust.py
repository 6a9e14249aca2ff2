"""Benchmark: starting from nothing and surviving bad pins, side by side with OpenCV.

    .venv/bin/python -m benchmarks.bench_robust

1. From nothing, 10 pins (noisy, 1 px): core.initialize + core.solve (7 DOF: focal too, and 6 DOF
   with the focal known) against OpenCV's solvePnP started by EPnP and by SQPnP and refined by
   its iterative LM (6 DOF: OpenCV's PnP needs the focal length). Target: under 2 ms.
2. RANSAC, 50 pins of which 30% are outliers (40-300 px off): core.solve(robust=True) against
   cv2.solvePnPRansac (6 DOF). Target: under 50 ms. Also how many outliers each finds.

Times are the median of repeated runs over 20 random scenes (time.perf_counter).
"""

from __future__ import annotations

import math
import statistics
import time

import cv2
import numpy as np

import core
from benchmarks import scenes
from benchmarks.peers.opencv import intrinsics

SCENES = 20
REPEATS = 5
THRESHOLD = 8.0


def timed(fn):
    best = math.inf
    out = None
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best * 1e3, out


def rms_of(cam, points, targets):
    d = cam.project(points) - targets
    return math.sqrt(float(np.mean(np.sum(d * d, axis=1))))


def camera_from_cv(rvec, tvec, K):
    R = cv2.Rodrigues(rvec)[0]
    C = -R.T @ tvec.reshape(3)
    return core.Camera(K[0, 0], (K[0, 2], K[1, 2]), core.quaternion.from_matrix(R), tuple(C))


def from_nothing(rng):
    rows = {k: ([], []) for k in ("core7", "core6", "epnp+lm", "sqpnp+lm")}
    for _ in range(SCENES):
        truth, _ = scenes.cameras(rng)
        points = rng.uniform(-1.0, 1.0, (10, 3)) * (2.0, 2.0, 1.0)
        targets = truth.project(points) + rng.normal(scale=scenes.NOISE, size=(10, 2))
        guess = truth.replace(focal=truth.focal)  # only its principal point (and, for 6 DOF, focal) is used

        def core7():
            return core.solve(points, targets, guess, initialize=True).camera

        def core6():
            return core.solve(points, targets, guess, initialize=True, lock=("focal",)).camera

        K = intrinsics(truth)
        obj = points.reshape(-1, 1, 3).astype(np.float64)
        img = targets.reshape(-1, 1, 2).astype(np.float64)

        def opencv(flag):
            def run():
                ok, rvec, tvec = cv2.solvePnP(obj, img, K, None, flags=flag)
                rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, None, rvec, tvec)
                return camera_from_cv(rvec, tvec, K)

            return run

        for name, fn in (("core7", core7), ("core6", core6), ("epnp+lm", opencv(cv2.SOLVEPNP_EPNP)),
                         ("sqpnp+lm", opencv(cv2.SOLVEPNP_SQPNP))):  # fmt: skip
            ms, cam = timed(fn)
            rows[name][0].append(ms)
            rows[name][1].append(rms_of(cam, points, targets))
    return rows


def with_outliers(rng):
    rows = {k: ([], [], []) for k in ("core7 robust", "core6 robust", "solvePnPRansac")}
    for _ in range(SCENES):
        truth, start = scenes.cameras(rng)
        m = 50
        points = rng.uniform(-1.0, 1.0, (m, 3)) * (2.0, 2.0, 1.0)
        targets = truth.project(points) + rng.normal(scale=scenes.NOISE, size=(m, 2))
        bad = rng.choice(m, 15, replace=False)
        angle = rng.uniform(0, 2 * math.pi, 15)
        targets[bad] += np.column_stack([np.cos(angle), np.sin(angle)]) * rng.uniform(40, 300, (15, 1))
        truly = np.ones(m, bool)
        truly[bad] = False
        K = intrinsics(truth)
        obj = points.reshape(-1, 1, 3).astype(np.float64)
        img = targets.reshape(-1, 1, 2).astype(np.float64)

        def core7():
            s = core.solve(points, targets, start, robust=True, threshold=THRESHOLD)
            return s.camera, s.inliers

        def core6():
            s = core.solve(points, targets, start.replace(focal=truth.focal), robust=True, threshold=THRESHOLD,
                           lock=("focal",))  # fmt: skip
            return s.camera, s.inliers

        def opencv():
            ok, rvec, tvec, idx = cv2.solvePnPRansac(obj, img, K, None, reprojectionError=THRESHOLD,
                                                     confidence=0.99, iterationsCount=1000)  # fmt: skip
            inl = np.zeros(m, bool)
            if idx is not None:
                inl[idx.ravel()] = True
            return camera_from_cv(rvec, tvec, K), inl

        for name, fn in (("core7 robust", core7), ("core6 robust", core6), ("solvePnPRansac", opencv)):
            ms, (cam, inl) = timed(fn)
            rows[name][0].append(ms)
            rows[name][1].append(rms_of(cam, points[truly], targets[truly]))
            rows[name][2].append(int(np.count_nonzero(inl != truly)))
    return rows


def main():
    rng = np.random.default_rng(scenes.SEED)
    t0 = time.perf_counter()
    a = from_nothing(rng)
    print(f"From nothing, 10 pins, {SCENES} scenes (median):")
    print("| solver | DOF | ms | rms px |")
    print("|---|---:|---:|---:|")
    for name, (ms, rms) in a.items():
        dof = 7 if name == "core7" else 6
        print(f"| {name} | {dof} | {statistics.median(ms):.3f} | {statistics.median(rms):.3f} |")
    b = with_outliers(rng)
    print(f"\nRANSAC, 50 pins, 30% outliers, threshold {THRESHOLD:g} px, {SCENES} scenes (median):")
    print("| solver | DOF | ms | rms on true inliers px | misclassified pins (total) |")
    print("|---|---:|---:|---:|---:|")
    for name, (ms, rms, wrong) in b.items():
        dof = 7 if name.startswith("core7") else 6
        print(f"| {name} | {dof} | {statistics.median(ms):.3f} | {statistics.median(rms):.3f} | {sum(wrong)} |")
    init_ms = statistics.median(a["core7"][0])
    ransac_ms = statistics.median(b["core7 robust"][0])
    print()
    print(("PASS" if init_ms < 2.0 else "FAIL") + f"  initialize + refine, 10 pins, under 2 ms: {init_ms:.3f} ms")
    verdict = "PASS" if ransac_ms < 50.0 else "FAIL"
    print(f"{verdict}  RANSAC, 50 pins, 30% outliers, under 50 ms: {ransac_ms:.3f} ms")
    print(f"total {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
