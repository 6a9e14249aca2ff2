"""Benchmark: starting from nothing and surviving bad pins, side by side with OpenCV.

    .venv/bin/python -m benchmarks.bench_robust

1. From nothing, 10 pins (noisy, 1 px): core.initialize + core.solve (7 DOF: focal too, and 6 DOF
   with the focal known) against OpenCV's solvePnP started by EPnP and by SQPnP and refined by
   its iterative LM (6 DOF: OpenCV's PnP needs the focal length). Target: under 2 ms.
2. RANSAC, 50 pins of which 30% are outliers (40-300 px off): core.solve(robust=True) against
   cv2.solvePnPRansac (6 DOF) on the same data, and the core of 9ca1863 (before the batched
   minimal solvers, loaded from git) in the same run. Targets: 6 DOF (the focal held) at most 3x
   solvePnPRansac, 7 DOF at most 6x it, no pin misclassified.
3. Robust on clean data (no outliers, 1 px noise), 8, 20 and 10,000 pins: core.solve(robust=True)
   against the plain core.solve on the same data. Target: at most 2x the plain solve.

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
from devtools.reference_core import load_or_why as load

REFERENCE = "9ca1863"  # main when issue 20 was filed: RANSAC's hypotheses one at a time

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


def with_outliers(rng, old=None):
    names = ["core7 robust", "core6 robust", "solvePnPRansac"]
    if old is not None:
        names += [f"core7 robust {REFERENCE}", f"core6 robust {REFERENCE}"]
    rows = {k: ([], [], []) for k in names}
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

        def robust(lib, dof):
            camera = start if dof == 7 else start.replace(focal=truth.focal)
            if lib is not core:
                camera = lib.Camera(camera.focal, camera.principal_point, camera.rotation, camera.position)
            lock = () if dof == 7 else ("focal",)

            def run():
                s = lib.solve(points, targets, camera, robust=True, threshold=THRESHOLD, lock=lock)
                return s.camera, s.inliers

            return run

        def opencv():
            ok, rvec, tvec, idx = cv2.solvePnPRansac(obj, img, K, None, reprojectionError=THRESHOLD,
                                                     confidence=0.99, iterationsCount=1000)  # fmt: skip
            inl = np.zeros(m, bool)
            if idx is not None:
                inl[idx.ravel()] = True
            return camera_from_cv(rvec, tvec, K), inl

        runs = {"core7 robust": robust(core, 7), "core6 robust": robust(core, 6), "solvePnPRansac": opencv}
        if old is not None:
            runs[f"core7 robust {REFERENCE}"] = robust(old, 7)
            runs[f"core6 robust {REFERENCE}"] = robust(old, 6)
        best = dict.fromkeys(runs, math.inf)
        for _ in range(REPEATS):  # interleaved: a slow spell of the machine falls on every solver alike
            for name, fn in runs.items():
                t0 = time.perf_counter()
                cam, inl = fn()
                best[name] = min(best[name], (time.perf_counter() - t0) * 1e3)
        for name, fn in runs.items():
            cam, inl = fn()
            rows[name][0].append(best[name])
            rows[name][1].append(rms_of(cam, points[truly], targets[truly]))
            rows[name][2].append(int(np.count_nonzero(inl != truly)))
    return rows


def clean(rng):
    """(m, plain ms, robust ms, robust flagged pins) on outlier-free scenes."""
    out = []
    for m in (8, 20, 10_000):
        plain_ms, robust_ms, flagged = [], [], 0
        for _ in range(SCENES if m < 1000 else 3):
            truth, start = scenes.cameras(rng)
            points = rng.uniform(-1.0, 1.0, (m, 3)) * (2.0, 2.0, 1.0)
            targets = truth.project(points) + rng.normal(scale=scenes.NOISE, size=(m, 2))
            plain_ms.append(timed(lambda: core.solve(points, targets, start))[0])
            ms, sol = timed(lambda: core.solve(points, targets, start, robust=True, threshold=THRESHOLD))
            robust_ms.append(ms)
            flagged += int(np.count_nonzero(~sol.inliers))
        out.append((m, statistics.median(plain_ms), statistics.median(robust_ms), flagged))
    return out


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
    old, why = load(REFERENCE)
    b = with_outliers(rng, old)
    print(f"\nRANSAC, 50 pins, 30% outliers, threshold {THRESHOLD:g} px, {SCENES} scenes (median):")
    if old is None:
        print(f"({why}: no {REFERENCE} rows)")
    print("| solver | DOF | ms | / solvePnPRansac | rms on true inliers px | misclassified pins (total) |")
    print("|---|---:|---:|---:|---:|---:|")
    peer = statistics.median(b["solvePnPRansac"][0])
    for name, (ms, rms, wrong) in b.items():
        dof = 7 if name.startswith("core7") else 6
        t = statistics.median(ms)
        print(f"| {name} | {dof} | {t:.3f} | {t / peer:.2f} | {statistics.median(rms):.3f} | {sum(wrong)} |")
    c = clean(rng)
    print("\nRobust on clean data (no outliers), 7 DOF (median):")
    print("| pins | plain ms | robust ms | robust / plain | pins flagged (total) |")
    print("|---:|---:|---:|---:|---:|")
    for m, p_ms, r_ms, flagged in c:
        print(f"| {m} | {p_ms:.3f} | {r_ms:.3f} | {r_ms / p_ms:.2f} | {flagged} |")
    init_ms = statistics.median(a["core7"][0])
    ransac_ms = statistics.median(b["core7 robust"][0])
    print()
    print(("PASS" if init_ms < 2.0 else "FAIL") + f"  initialize + refine, 10 pins, under 2 ms: {init_ms:.3f} ms")
    ransac6_ms = statistics.median(b["core6 robust"][0])
    six, seven = ransac6_ms / peer, ransac_ms / peer
    print(("PASS" if six <= 3.0 else "FAIL") + f"  RANSAC 6 DOF at most 3x solvePnPRansac: {six:.2f}x "
          f"({ransac6_ms:.3f} ms against {peer:.3f} ms)")  # fmt: skip
    print(("PASS" if seven <= 6.0 else "FAIL") + f"  RANSAC 7 DOF at most 6x solvePnPRansac: {seven:.2f}x "
          f"({ransac_ms:.3f} ms)")  # fmt: skip
    wrong = sum(b["core7 robust"][2]) + sum(b["core6 robust"][2])
    print(("PASS" if wrong == 0 else "FAIL") + f"  RANSAC, no pin misclassified: {wrong}")
    worst = max(r_ms / p_ms for _, p_ms, r_ms, _ in c)
    ratios = ", ".join(f"{m}: {r_ms / p_ms:.2f}" for m, p_ms, r_ms, _ in c)
    print(("PASS" if worst <= 2.0 else "FAIL") + f"  robust on clean data at most 2x the plain solve: {ratios}")
    print(f"total {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
