"""Benchmark: core.solve against OpenCV, scipy and the Gleicher-Witkin formulation.

Run from the repository root:

    PYTHONPATH=. .venv/bin/python benchmarks/bench_solve.py

For each number of points m it builds one noisy scene (points in a 4 x 4 x 2 box about the
origin, a 1280 x 720 camera with focal ~1200 px about 8 units away, sigma = 1 px gaussian pixel
noise) and times every solver from the same perturbed start camera (10 degrees, 10% focal, 5%
of the distance off the truth). Each time is the best of several repeats (time.perf_counter,
garbage collector off, as timeit does), in blocks of back-to-back calls that take turns across
the solvers so that machine noise hits them alike; only the solver call is timed, the input
arrays are prepared beforehand in the layout each library wants.

Solvers, 7 DOF = focal + position + rotation, 6 DOF = focal held at the start's:
    core7     core.solve(points, targets, start)
    core6     core.solve(points, targets, start, lock=("focal",))
    cv7       cv2.calibrateCamera, one view, everything but the focal fixed (computes its own
              initial pose: it takes no extrinsic guess, only the start's focal)
    pnp6      cv2.solvePnP(SOLVEPNP_ITERATIVE, useExtrinsicGuess=True) from the start pose
    scipy7    scipy.optimize.least_squares(method="lm"), numerical (2-point) jacobian
    gw8       Gleicher & Witkin's formulation: (f, t, q), q a non-unit quaternion, the step
              dx = J^T lambda with (J J^T) lambda = -F, a 2m x 2m system (m <= 1000 only)

rms is sqrt(mean over points of the squared pixel distance), evaluated the same way (float64)
for every solver's final camera. The results go to stdout, benchmarks/results.md and a log-log
plot benchmarks/solve_time.png. The target checks at the end are a report: the exit status is 0.
"""

from __future__ import annotations

import gc
import math
import os
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import matplotlib
import numpy as np
import scipy
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

import core
from core import quaternion

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)

HERE = Path(__file__).resolve().parent
SEED = 20240611
SIZES = (20, 100, 1000, 10000, 100000)
# Most repeats per size, and the wall-clock budget of one (solver, m) cell: a solver stops
# repeating once it has done MIN_REPEATS and spent the budget, so a slow one is not run dozens
# of times.
REPEATS = {20: 300, 100: 200, 1000: 50, 10000: 15, 100000: 7}
MIN_REPEATS = 5
CELL_BUDGET = 4.0  # seconds
ROUNDS = 3  # the repeats of each size are split into this many interleaved blocks per solver
GW_MAX_M = 1000  # the 2m x 2m solve: 2000 x 2000 at m = 1000, 3.2 GB at m = 10000

IMAGE = (1280, 720)  # width, height in pixels
FOCAL = 1200.0
DISTANCE = 8.0
NOISE = 1.0  # pixels
START_DEGREES, START_FOCAL, START_DISTANCE = 10.0, 0.10, 0.05

# Termination for the iterative peers, comparable to core's (stop when the cost changes by less
# than 1e-12 of itself, at most 100 iterations). OpenCV's EPS test is on the relative change of
# the parameter vector.
MAX_ITERATIONS = 100
CV_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, MAX_ITERATIONS, 1e-12)
CV7_FLAGS = (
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
GW_TOLERANCE = 1e-12  # the same relative change of the cost as core's default stop


# ---------------------------------------------------------------------------------------------
# Scenes


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """World-to-camera rotation of a CV camera (x right, y down, z forward) at eye facing target."""
    eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z])


def cameras(rng) -> tuple[core.Camera, core.Camera]:
    """The true camera (DISTANCE from the origin, looking at it, a little from above) and the
    start: rotated START_DEGREES about a random axis, focal off by START_FOCAL, moved by
    START_DISTANCE of the distance in a random direction."""
    direction = rng.normal(size=3)
    direction[2] = abs(direction[2]) + 0.3
    eye = direction / np.linalg.norm(direction) * DISTANCE
    principal = (IMAGE[0] / 2.0, IMAGE[1] / 2.0)
    truth = core.Camera(FOCAL, principal, quaternion.from_matrix(look_at(eye, (0.0, 0.0, 0.0))), eye)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    turn = quaternion.exp_map(axis * math.radians(START_DEGREES))
    shift = rng.normal(size=3)
    shift /= np.linalg.norm(shift)
    start = truth.replace(
        focal=FOCAL * (1.0 - START_FOCAL),
        rotation=quaternion.multiply(turn, truth.rotation),
        position=eye + shift * START_DISTANCE * DISTANCE,
    )
    return truth, start


def scene(m: int, truth: core.Camera) -> tuple[np.ndarray, np.ndarray]:
    """m points in the 4 x 4 x 2 box about the origin and their noisy pixel targets."""
    rng = np.random.default_rng([SEED, m])  # each size its own stream, independent of the others
    points = rng.uniform(-1.0, 1.0, (m, 3)) * (2.0, 2.0, 1.0)
    targets = truth.project(points) + rng.normal(scale=NOISE, size=(m, 2))
    return points, targets


def rms(focal, R, C, pp, points, targets) -> float:
    """sqrt(mean over points of |projection - target|^2), pixels, in float64 for every solver."""
    X = (points - C) @ np.asarray(R).T
    e = focal * X[:, :2] / X[:, 2:3] + pp - targets
    return math.sqrt(float(np.mean(np.einsum("ij,ij->i", e, e))))


# ---------------------------------------------------------------------------------------------
# Solvers. Each `make_*` gets the scene and the start camera, does all the data preparation
# (not timed) and returns (run, finish): run() is the timed call; finish(run's output) turns it
# into an Outcome.


@dataclass
class Outcome:
    focal: float
    R: np.ndarray  # world to camera
    C: np.ndarray  # camera centre in the world
    converged: bool | None  # the solver's own verdict; None when it gives none
    iterations: int | None = None


def make_core7(points, targets, start):
    def run():
        return core.solve(points, targets, start)

    return run, _finish_core


def make_core6(points, targets, start):
    def run():
        return core.solve(points, targets, start, lock=("focal",))

    return run, _finish_core


def _finish_core(sol):
    cam = sol.camera
    return Outcome(cam.focal, cam.rotation_matrix, np.array(cam.position), sol.converged, sol.iterations)


def _intrinsics(cam: core.Camera) -> np.ndarray:
    return np.array(
        [
            [cam.focal, 0.0, cam.principal_point[0]],
            [0.0, cam.aspect * cam.focal, cam.principal_point[1]],
            [0.0, 0.0, 1.0],
        ]
    )


def _extrinsics(cam: core.Camera) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV's (rvec, tvec) of a core camera: X_cam = R (P - C) = R P + t with t = -R C."""
    R = cam.rotation_matrix
    rvec, _ = cv2.Rodrigues(R)
    return rvec, (-R @ np.asarray(cam.position)).reshape(3, 1)


def _from_opencv(K, rvec, tvec, converged):
    R, _ = cv2.Rodrigues(np.asarray(rvec, float))
    C = -R.T @ np.asarray(tvec, float).reshape(3)
    return Outcome(float(K[0, 0]), R, C, converged)


def make_cv7(points, targets, start):
    # calibrateCamera wants float32, one view: (1, m, 3) object and (1, m, 2) image points.
    obj = points.astype(np.float32).reshape(1, -1, 3)
    img = targets.astype(np.float32).reshape(1, -1, 2)
    K0 = _intrinsics(start)
    dist0 = np.zeros(5)

    def run():
        # cameraMatrix and distCoeffs are input/output: fresh copies so every repeat starts alike.
        return cv2.calibrateCamera(obj, img, IMAGE, K0.copy(), dist0.copy(), flags=CV7_FLAGS, criteria=CV_CRITERIA)

    def finish(out):
        _, K, _, rvecs, tvecs = out
        return _from_opencv(K, rvecs[0], tvecs[0], None)  # it reports no convergence

    return run, finish


def make_pnp6(points, targets, start):
    # solvePnP takes float64 (m, 3) / (m, 2) as is (the more precise input, in OpenCV's favour).
    obj = np.ascontiguousarray(points)
    img = np.ascontiguousarray(targets)
    K = _intrinsics(start)
    rvec0, tvec0 = _extrinsics(start)

    def run():
        # rvec/tvec are refined in place when the guess is used: copies keep the start fixed.
        return cv2.solvePnP(obj, img, K, None, rvec0.copy(), tvec0.copy(), True, cv2.SOLVEPNP_ITERATIVE)

    def finish(out):
        ok, rvec, tvec = out
        return _from_opencv(K, rvec, tvec, bool(ok))

    return run, finish


def make_scipy7(points, targets, start):
    """What a Python user would write: x = (f, C, rotation vector of R), absolute, the default
    numerical jacobian and tolerances."""
    pp = np.asarray(start.principal_point)

    def residual(x):
        R = Rotation.from_rotvec(x[4:7]).as_matrix()
        X = (points - x[1:4]) @ R.T
        return (x[0] * X[:, :2] / X[:, 2:3] + pp - targets).ravel()

    x0 = np.concatenate([[start.focal], start.position, Rotation.from_matrix(start.rotation_matrix).as_rotvec()])

    def run():
        return least_squares(residual, x0, method="lm")

    def finish(res):
        x = res.x
        R = Rotation.from_rotvec(x[4:7]).as_matrix()
        return Outcome(float(x[0]), R, x[1:4].copy(), bool(res.success), res.nfev)

    return run, finish


# --- Gleicher & Witkin (1992): parameters (f, t, q), X = R(q / |q|) (P + t), t = -C ------------


def _quaternion_matrix(q):
    """R(q / |q|) of a non-unit quaternion (w, x, y, z), and dR/dq_k for k = w, x, y, z.

    R = M(q) / |q|^2 with M the homogeneous quadratic form, so dR/dq_k = (dM/dq_k - 2 q_k R) / |q|^2.
    """
    w, x, y, z = q
    n2 = w * w + x * x + y * y + z * z
    M = np.array(
        [
            [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
        ]
    )
    R = M / n2
    dM = 2.0 * np.array(
        [
            [[w, -z, y], [z, w, -x], [-y, x, w]],
            [[x, y, z], [y, -x, -w], [z, w, -x]],
            [[-y, x, w], [x, y, z], [-w, z, -y]],
            [[-z, -w, x], [w, -z, y], [x, y, z]],
        ]
    )
    dR = (dM - 2.0 * np.asarray(q)[:, None, None] * R) / n2
    return R, dR


def gw_residual_and_jacobian(params, points, targets, pp):
    """F = projection - target as (2m,), rows (u_1, v_1, u_2, ...), and the 2m x 8 Jacobian over
    (f, t_x, t_y, t_z, q_w, q_x, q_y, q_z)."""
    f, t, q = params[0], params[1:4], params[4:8]
    R, dR = _quaternion_matrix(q)
    Pt = points + t
    X = Pt @ R.T
    iz = 1.0 / X[:, 2]
    x, y = X[:, 0] * iz, X[:, 1] * iz
    F = np.empty((len(points), 2))
    F[:, 0] = f * x + pp[0] - targets[:, 0]
    F[:, 1] = f * y + pp[1] - targets[:, 1]

    # d(u, v) = f / Z (dX - x dZ, dY - y dZ) for a change dX of the camera-frame point.
    def image_rows(dX):  # dX: (m, 3) -> (m, 2)
        return (f * iz)[:, None] * (dX[:, :2] - np.stack([x, y], axis=1) * dX[:, 2:3])

    J = np.empty((len(points), 2, 8))
    J[:, 0, 0], J[:, 1, 0] = x, y
    for j in range(3):  # dX/dt_j = column j of R, the same for every point
        J[:, :, 1 + j] = image_rows(np.broadcast_to(R[:, j], X.shape))
    for k in range(4):  # dX/dq_k = dR/dq_k (P + t)
        J[:, :, 4 + k] = image_rows(Pt @ dR[k].T)
    return F.reshape(-1), J.reshape(-1, 8)


def make_gw8(points, targets, start):
    pp = np.asarray(start.principal_point)
    x0 = np.concatenate([[start.focal], -np.asarray(start.position), start.rotation])

    def run():
        x = x0.copy()
        F, J = gw_residual_and_jacobian(x, points, targets, pp)
        cost = float(F @ F)
        converged = False
        iterations = 0
        while iterations < MAX_ITERATIONS:
            iterations += 1
            # Eq. (3) with x0_dot = 0: dx = J^T lambda, (J J^T) lambda = -F. J J^T is 2m x 2m of
            # rank <= 7 (8 parameters, |q| does not matter), singular for m >= 4: least squares.
            lam = np.linalg.lstsq(J @ J.T, -F, rcond=None)[0]
            x = x + J.T @ lam
            F, J = gw_residual_and_jacobian(x, points, targets, pp)
            new = float(F @ F)
            if not math.isfinite(new):
                break
            # The stop core uses too: the error no longer changes.
            converged = abs(cost - new) <= GW_TOLERANCE * cost
            cost = new
            if converged:
                break
        return x, converged, iterations

    def finish(out):
        x, converged, iterations = out
        R, _ = _quaternion_matrix(x[4:8])
        return Outcome(float(x[0]), R, -x[1:4], converged, iterations)

    return run, finish


def _check_gw_jacobian():
    """The hand-written GW Jacobian against central differences on a small scene (a guard)."""
    truth, start = cameras(np.random.default_rng(SEED))
    points, targets = scene(5, truth)
    pp = np.asarray(start.principal_point)
    x = np.concatenate([[start.focal], -np.asarray(start.position), 1.3 * np.asarray(start.rotation)])
    _, J = gw_residual_and_jacobian(x, points, targets, pp)
    num = np.empty_like(J)
    for k in range(8):
        h = 1e-6 * max(1.0, abs(x[k]))
        e = np.zeros(8)
        e[k] = h
        plus = gw_residual_and_jacobian(x + e, points, targets, pp)[0]
        minus = gw_residual_and_jacobian(x - e, points, targets, pp)[0]
        num[:, k] = (plus - minus) / (2 * h)
    err = np.max(np.abs(J - num)) / np.max(np.abs(J))
    if err > 1e-6:
        raise RuntimeError(f"Gleicher-Witkin Jacobian disagrees with finite differences ({err:.2e})")


# name, label, factory, dof, largest m
SOLVERS = [
    ("core7", "core 7-DOF", make_core7, 7, None),
    ("core6", "core 6-DOF", make_core6, 6, None),
    ("cv7", "OpenCV calibrateCamera 7-DOF", make_cv7, 7, None),
    ("pnp6", "OpenCV solvePnP 6-DOF", make_pnp6, 6, None),
    ("scipy7", "scipy least_squares lm 7-DOF", make_scipy7, 7, None),
    ("gw8", "Gleicher-Witkin 2m x 2m (f, t, q)", make_gw8, 7, GW_MAX_M),
]


# ---------------------------------------------------------------------------------------------
# Timing


def time_interleaved(runs, max_repeats):
    """{name: (best seconds, repeats done, last output)} for the runs of one size.

    Like timeit.repeat: each solver runs in blocks of back-to-back calls (warm caches, as in a
    tight loop) and the best single call counts. The blocks take turns across the solvers over
    ROUNDS rounds, so that a slow spell of the machine does not land on one solver only. A
    solver drops out after max_repeats calls, or once it has done MIN_REPEATS and spent
    CELL_BUDGET seconds (a single call longer than the budget is made only once). The garbage
    collector is off while timing, as in timeit.
    """
    block = max(1, math.ceil(max_repeats / ROUNDS))
    state = {name: [math.inf, 0, 0.0, None] for name in runs}  # best, calls, spent, output
    active = list(runs)
    enabled = gc.isenabled()
    gc.disable()
    try:
        while active:
            for name in list(active):
                s = state[name]
                for _ in range(block):
                    t0 = time.perf_counter()
                    out = runs[name]()
                    dt = time.perf_counter() - t0
                    s[0], s[1], s[2], s[3] = min(s[0], dt), s[1] + 1, s[2] + dt, out
                    done = s[1] >= max_repeats or (s[2] > CELL_BUDGET and (s[1] >= MIN_REPEATS or dt > CELL_BUDGET))
                    if done:
                        active.remove(name)
                        break
    finally:
        if enabled:
            gc.enable()
    return {name: (s[0], s[1], s[3]) for name, s in state.items()}


def warm_up(truth, start):
    """One untimed run of each solver on a small scene: imports, caches, first-call costs."""
    points, targets = scene(SIZES[0], truth)
    for _, _, make, _, _ in SOLVERS:
        run, finish = make(points, targets, start)
        finish(run())


# ---------------------------------------------------------------------------------------------
# Report


def fmt_ms(seconds):
    return "—" if seconds is None else f"{seconds * 1e3:.3g}" if seconds < 1 else f"{seconds * 1e3:.0f}"


def fmt_rms(value):
    return "—" if value is None else f"{value:.9f}"


def fmt_ratio(a, b):
    return "—" if a is None or b is None else f"{a / b:.2f}"


def tables(results):
    """The markdown tables: times and rms side by side, and the convergence of each run."""
    names = [s[0] for s in SOLVERS]
    head = ["m"]
    for name in names:
        head += [f"{name} ms", f"{name} rms"]
    head += ["OpenCV7/core7", "solvePnP/core6"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---:|" * len(head)]
    for m in SIZES:
        row = [str(m)]
        for name in names:
            r = results[m].get(name)
            row += [fmt_ms(r and r["time"]), fmt_rms(r and r["rms"])]
        t = {n: results[m][n]["time"] for n in names if n in results[m]}
        row += [fmt_ratio(t.get("cv7"), t.get("core7")), fmt_ratio(t.get("pnp6"), t.get("core6"))]
        lines.append("| " + " | ".join(row) + " |")

    conv = ["| m | " + " | ".join(names) + " |", "|" + "---:|" * (len(names) + 1)]
    for m in SIZES:
        row = [str(m)]
        for name in names:
            r = results[m].get(name)
            if r is None:
                row.append("—")
                continue
            own = {True: "yes", False: "NO", None: "n/a"}[r["converged"]]
            opt = "opt" if r["at_optimum"] else "NOT opt"
            it = "" if r["iterations"] is None else f", {r['iterations']} {'fev' if name == 'scipy7' else 'it'}"
            row.append(f"{own}/{opt}{it}, x{r['repeats']}")
        conv.append("| " + " | ".join(row) + " |")
    return "\n".join(lines), "\n".join(conv)


def target_checks(results):
    """(label, passed, detail) for each target."""
    checks = []
    small, big = SIZES[0], SIZES[-1]
    c7, o7 = results[small]["core7"], results[small]["cv7"]
    checks.append(
        (
            f"m={small}: core 7-DOF < 0.5 ms and <= OpenCV 7-DOF",
            c7["time"] < 0.5e-3 and c7["time"] <= o7["time"],
            f"core7 {fmt_ms(c7['time'])} ms, OpenCV7 {fmt_ms(o7['time'])} ms",
        )
    )
    c7, o7 = results[big]["core7"], results[big]["cv7"]
    checks.append(
        (
            f"m={big}: core 7-DOF at least 3x faster than OpenCV 7-DOF",
            o7["time"] >= 3.0 * c7["time"],
            f"OpenCV7/core7 = {o7['time'] / c7['time']:.2f}",
        )
    )
    # The target is at m = 100,000; below that solvePnP's C++ loop beats numpy's per-call
    # overhead, and the ratios at every m are printed so that stays visible.
    ratios = ", ".join(f"{m}: {results[m]['pnp6']['time'] / results[m]['core6']['time']:.2f}" for m in SIZES)
    checks.append(
        (
            f"m={big}: core 6-DOF no slower than solvePnP",
            results[big]["core6"]["time"] <= results[big]["pnp6"]["time"],
            f"solvePnP/core6 = {ratios}",
        )
    )
    lo = SIZES[2]
    slope = math.log(results[big]["core7"]["time"] / results[lo]["core7"]["time"]) / math.log(big / lo)
    checks.append(
        (
            f"core 7-DOF time grows linearly in m (log-log slope from m={lo} to {big} at most 1.1)",
            slope <= 1.1,
            f"slope {slope:.2f}",
        )
    )
    for ours, theirs in (("core7", "cv7"), ("core6", "pnp6")):
        worse = [m for m in SIZES if results[m][ours]["rms"] > results[m][theirs]["rms"] * (1 + 1e-9)]
        rel = ", ".join(
            f"{m}: {(results[m][ours]['rms'] - results[m][theirs]['rms']) / results[m][theirs]['rms']:+.1e}"
            for m in SIZES
        )
        checks.append(
            (
                f"{ours} rms <= {theirs} rms (+1e-9 relative, every m)",
                not worse,
                f"(ours - theirs) / theirs = {rel}" + (f"; worse at m = {worse}" if worse else ""),
            )
        )
    return checks


def plot(results, path):
    fig, ax = plt.subplots(figsize=(8, 5.5))
    markers = "osD^vx"
    for (name, label, _, dof, _), marker in zip(SOLVERS, markers, strict=True):
        ms = [m for m in SIZES if name in results[m]]
        style = "--" if dof == 6 else "-"
        ax.loglog(ms, [results[m][name]["time"] * 1e3 for m in ms], style, marker=marker, label=f"{name}: {label}")
    ax.set_xlabel("points m")
    ax.set_ylabel("time per solve (ms, best of repeats)")
    ax.set_title("Camera solve time from a 10°, 10% focal, 5% distance start (σ = 1 px)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> int:
    t_start = time.perf_counter()
    _check_gw_jacobian()
    truth, start = cameras(np.random.default_rng(SEED))
    warm_up(truth, start)

    results = {}
    for m in SIZES:
        points, targets = scene(m, truth)
        results[m] = {}
        runs, finishers = {}, {}
        for name, _, make, _, max_m in SOLVERS:
            if max_m is None or m <= max_m:
                runs[name], finishers[name] = make(points, targets, start)
        timed = time_interleaved(runs, REPEATS[m])
        for name, (seconds, repeats, out) in timed.items():
            o = finishers[name](out)
            results[m][name] = dict(
                time=seconds,
                repeats=repeats,
                rms=rms(o.focal, o.R, o.C, start.principal_point, points, targets),
                converged=o.converged,
                iterations=o.iterations,
            )
            print(
                f"  m={m:>6} {name:>6}: {seconds * 1e3:10.3f} ms  rms {results[m][name]['rms']:.9f}  (x{repeats})",
                file=sys.stderr,
                flush=True,
            )
        # "At the optimum": within 1e-6 relative of the best rms among the solvers of equal DOF.
        for dof in (6, 7):
            group = [s[0] for s in SOLVERS if s[3] == dof and s[0] in results[m]]
            best = min(results[m][n]["rms"] for n in group)
            for n in group:
                results[m][n]["at_optimum"] = results[m][n]["rms"] <= best * (1 + 1e-6)

    main_table, conv_table = tables(results)
    checks = target_checks(results)
    elapsed = time.perf_counter() - t_start

    env = (
        f"Python {platform.python_version()}, numpy {np.__version__}, OpenCV {cv2.__version__} "
        f"({cv2.getNumThreads()} threads), scipy {scipy.__version__}; {platform.machine()}, "
        f"{platform.processor() or 'cpu'}, {os.cpu_count()} cores"
    )
    notes = [
        f"Scene: m points uniform in a 4 x 4 x 2 box, camera {DISTANCE:g} units away, focal {FOCAL:g} px, "
        f"principal point at the centre of {IMAGE[0]} x {IMAGE[1]}, gaussian noise σ = {NOISE:g} px, seed {SEED}. "
        f"Start: {START_DEGREES:g}° rotation, focal {START_FOCAL:.0%} low, position {START_DISTANCE:.0%} "
        f"of the distance off; the same start for every solver.",
        "Times: best of repeats (up to "
        + ", ".join(f"{REPEATS[m]} at m={m}" for m in SIZES)
        + f"; at least {MIN_REPEATS} unless one run exceeds the {CELL_BUDGET:g} s cell budget), in back-to-back "
        f"blocks taking turns across the solvers ({ROUNDS} rounds), solver call only (inputs prepared beforehand).",
        "cv7 (calibrateCamera) takes no extrinsic guess: it computes its own initial pose (DLT + LM) from "
        "the start's focal, then refines all 7 parameters; criteria (COUNT+EPS, 100, 1e-12).",
        "pnp6 (solvePnP ITERATIVE) uses OpenCV's fixed internal LM termination (20 iterations).",
        "scipy7: least_squares(method='lm'), 2-point numerical jacobian, default tolerances (1e-8).",
        f"gw8: the Gleicher-Witkin 2m x 2m Lagrange system, solved with np.linalg.lstsq (J J^T is singular); "
        f"m <= {GW_MAX_M} only.",
        "rms: sqrt(mean over points of squared pixel distance), float64, same function for all solvers.",
        "Convergence: solver's own verdict (n/a: calibrateCamera reports none) / 'opt' when its rms is "
        "within 1e-6 relative of the best of the solvers with the same DOF; iterations (it) or "
        "function evaluations (fev); xN = repeats timed.",
    ]
    check_lines = [f"{'PASS' if ok else 'FAIL'}  {label}: {detail}" for label, ok, detail in checks]
    report = "\n".join(
        [
            "# core.solve benchmark",
            "",
            env,
            "",
            "## Time (ms) and rms (px)",
            "",
            main_table,
            "",
            "## Convergence",
            "",
            conv_table,
            "",
            "## Targets",
            "",
            *[f"- {line}" for line in check_lines],
            "",
            "## Notes",
            "",
            *[f"- {n}" for n in notes],
            "",
            f"Total benchmark runtime: {elapsed:.1f} s.",
            "",
        ]
    )

    print(main_table)
    print()
    print(conv_table)
    print()
    for line in check_lines:
        print(line)
    print()
    for n in notes:
        print("note:", n)
    (HERE / "results.md").write_text(report, encoding="utf-8")
    plot(results, HERE / "solve_time.png")
    print(f"\nwrote {HERE / 'results.md'} and {HERE / 'solve_time.png'}; total {time.perf_counter() - t_start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
