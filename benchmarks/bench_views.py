"""Benchmark: core.solve_views, many views with one lens, side by side with OpenCV's
calibrateCamera (the same joint problem: focal, k1 and every pose) and scipy's least_squares
given the sparse Jacobian structure, in one run.

    .venv-bench-views/bin/python -m benchmarks.bench_views   (make bench: OpenCV 5 on numpy 2)
    .venv/bin/python -m benchmarks.bench_views               (OpenCV 4.10: calibrateCamera at 100 frames only)

1. A shot of F frames x 20 tracks (F = 500, 1000, 2000), FIXED lens with k1 (POLYNOMIAL k1 =
   OpenCV's k1), 0.5 px noise: time (best of repeats, interleaved), rms reached, log-log slope in
   F. Targets (issue 11): 1,000 frames at most 0.2 s and at least 2x faster than calibrateCamera.
2. Zhang's five views (raw points, k1 and k2, principal point free, square pixels): core next to
   calibrateCamera on time and on the optimum reached (rms, and each one's rms evaluated by the
   other's formula).

The table is printed and written into benchmarks/results.md, between this benchmark's markers
(the rest of the file is left as it is).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

import core
from benchmarks import sections
from benchmarks.harness import time_interleaved
from benchmarks.scenes import camera_rotation as look_at
from core import quaternion
from core.distortion import Distortion

HERE = Path(__file__).resolve().parent
FRAMES = (500, 1000, 2000)
TRACKS = 20
FOCAL = 1500.0
K1 = -0.05
SIZE = (1920, 1080)
NOISE = 0.5
SEED = 20261212
BEGIN, END = "<!-- bench_views -->", "<!-- /bench_views -->"
REPEATS = {100: 3, 500: 9, 1000: 7, 2000: 5}
DENSE_OPENCV_FRAMES = 100
TARGET_S = 0.2


def shot(frames, rng):
    """(points (20, 3), targets per frame, true cameras, starts): a dolly arc round a set of 20
    tracked points, one lens (FOCAL, K1); starts 0.5 deg and 1% of the distance off per frame,
    focal 5% long, k1 = 0 (what a per-frame pass would hand over)."""
    points = rng.uniform(-1.0, 1.0, (TRACKS, 3)) * (3.0, 3.0, 1.5)
    lens = Distortion("POLYNOMIAL", (K1, 0.0, 0.0))
    pp = (SIZE[0] / 2, SIZE[1] / 2)
    truth, targets, starts = [], [], []
    for i in range(frames):
        s = i / max(frames - 1, 1)
        eye = np.array([10.0 * math.cos(1.2 * s), 10.0 * math.sin(1.2 * s), 2.0 + s])
        cam = core.Camera(FOCAL, pp, look_at(eye, (0.3 * s, 0.0, 0.0)), eye, distortion=lens)
        truth.append(cam)
        targets.append(cam.project(points) + rng.normal(0.0, NOISE, (TRACKS, 2)))
        turn = quaternion.exp_map(rng.normal(size=3) * math.radians(0.5) / math.sqrt(3))
        starts.append(cam.replace(focal=1.05 * FOCAL, rotation=quaternion.multiply(turn, cam.rotation),
                                  position=eye + rng.normal(size=3) * 0.1 / math.sqrt(3),
                                  distortion=Distortion("POLYNOMIAL", (0.0, 0.0, 0.0))))  # fmt: skip
    return points, targets, truth, starts


def rms_of(points, targets, f, k1, k2, pp, rotations, translations, aspect=1.0):
    """sqrt(mean over points of the squared pixel distance) of X_cam = R X + t through the radial
    lens (x, y)(1 + k1 r^2 + k2 r^4): one formula for every solver."""
    total, n = 0.0, 0
    for P, T, R, t in zip(points, targets, rotations, translations, strict=True):
        X = P @ R.T + t
        x, y = X[:, 0] / X[:, 2], X[:, 1] / X[:, 2]
        r2 = x * x + y * y
        g = 1.0 + k1 * r2 + k2 * r2 * r2
        d = np.column_stack([f * x * g + pp[0], aspect * f * y * g + pp[1]]) - T
        total += float((d * d).sum())
        n += len(P)
    return math.sqrt(total / n)


def core_pose(cams):
    Rs = [c.rotation_matrix for c in cams]
    return Rs, [-R @ np.asarray(c.position) for R, c in zip(Rs, cams, strict=True)]


def make_core(points, targets, starts, **options):
    P = [points] * len(targets) if not isinstance(points, list) else points

    def run():
        return core.solve_views(P, targets, starts, **options)

    def finish(sol):
        c = sol.cameras[0]
        k = c.distortion.coefficients
        Rs, ts = core_pose(sol.cameras)
        return dict(f=c.focal, k1=k[0], k2=k[1], pp=c.principal_point, R=Rs, t=ts, iterations=sol.iterations,
                    converged=sol.converged)  # fmt: skip

    return run, finish


def make_opencv(cv2, points, targets, start, flags, guess=True, criteria=None):
    """calibrateCamera on float32 views (what it takes), from the start's focal when `guess`."""
    P = [points] * len(targets) if not isinstance(points, list) else points
    obj = [p.astype(np.float32) for p in P]
    img = [t.astype(np.float32) for t in targets]
    K0 = np.array([[start.focal, 0.0, start.principal_point[0]], [0.0, start.focal, start.principal_point[1]],
                   [0.0, 0.0, 1.0]]) if guess else np.eye(3)  # fmt: skip
    crit = criteria or (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)

    def run():
        return cv2.calibrateCamera(obj, img, SIZE if guess else (640, 480), K0.copy(), np.zeros(5), flags=flags,
                                   criteria=crit)  # fmt: skip

    def finish(out):
        _, K, dist, rvecs, tvecs = out
        Rs = [cv2.Rodrigues(r)[0] for r in rvecs]
        return dict(f=K[0, 0], fy=K[1, 1], k1=dist.ravel()[0], k2=dist.ravel()[1], pp=(K[0, 2], K[1, 2]), R=Rs,
                    t=[np.asarray(t).ravel() for t in tvecs], iterations=None, converged=None)  # fmt: skip

    return run, finish


def make_scipy(points, targets, starts):
    """least_squares(method='trf') on x = (f, k1, per frame rotation vector and t), the Jacobian
    by differences over its sparse structure (jac_sparsity: each view's rows touch its 6 and the 2
    shared columns), lsmr trust-region solves, x_scale='jac'."""
    from scipy.optimize import least_squares
    from scipy.sparse import lil_matrix
    from scipy.spatial.transform import Rotation

    F, m = len(targets), len(points)
    T = np.stack(targets)  # (F, m, 2)
    pp = np.asarray(starts[0].principal_point)

    def residual(x):
        f, k1 = x[0], x[1]
        v = x[2:].reshape(F, 6)
        R = Rotation.from_rotvec(v[:, :3]).as_matrix()  # (F, 3, 3)
        X = np.einsum("fij,mj->fmi", R, points) + v[:, None, 3:]
        xy = X[:, :, :2] / X[:, :, 2:3]
        g = 1.0 + k1 * (xy * xy).sum(axis=2, keepdims=True)
        return (f * xy * g + pp - T).ravel()

    Rs, ts = core_pose(starts)
    x0 = np.concatenate([[starts[0].focal, 0.0]] + [np.concatenate([Rotation.from_matrix(R).as_rotvec(), t])
                                                     for R, t in zip(Rs, ts, strict=True)])  # fmt: skip
    S = lil_matrix((2 * m * F, 2 + 6 * F), dtype=int)
    S[:, :2] = 1
    for i in range(F):  # structure only, once, not timed
        S[2 * m * i : 2 * m * (i + 1), 2 + 6 * i : 8 + 6 * i] = 1
    S = S.tocsr()

    def run():
        return least_squares(residual, x0, jac_sparsity=S, method="trf", tr_solver="lsmr", x_scale="jac",
                             xtol=1e-12, ftol=1e-12, gtol=1e-12)  # fmt: skip

    def finish(res):
        v = res.x[2:].reshape(F, 6)
        R = Rotation.from_rotvec(v[:, :3]).as_matrix()
        return dict(f=res.x[0], k1=res.x[1], k2=0.0, pp=tuple(pp), R=list(R), t=list(v[:, 3:]), iterations=res.nfev,
                    converged=bool(res.success))  # fmt: skip

    return run, finish


def sparse_opencv(cv2) -> bool:
    """OpenCV 5's calibrateCamera grows about linearly in the views; 4.x's solves its normal
    equations densely (measured here with 4.10: 100 views of 20 points 8.9 s, 200 views 40 s),
    so with 4.x it runs at DENSE_OPENCV_FRAMES frames only."""
    return int(cv2.__version__.split(".")[0]) >= 5


def shot_section(cv2, have_scipy, log):
    rng = np.random.default_rng(SEED)
    flags = 0
    if cv2 is not None:
        flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_PRINCIPAL_POINT | cv2.CALIB_FIX_ASPECT_RATIO
                 | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3)  # fmt: skip
    rows, times = [], {}
    frames = FRAMES if cv2 is None or sparse_opencv(cv2) else (DENSE_OPENCV_FRAMES,) + FRAMES
    for F in frames:
        points, targets, truth, starts = shot(F, rng)
        runs, finishers = {}, {}
        fixed = dict(shared=("focal",), solve_distortion=("k1",))
        runs["core"], finishers["core"] = make_core(points, targets, starts, **fixed)
        if cv2 is not None and (sparse_opencv(cv2) or F <= DENSE_OPENCV_FRAMES):
            runs["cv"], finishers["cv"] = make_opencv(cv2, points, targets, starts[0], flags)
        if have_scipy and F == 1000:
            runs["scipy"], finishers["scipy"] = make_scipy(points, targets, starts)
        for run in runs.values():  # warm: imports and first-call costs, not timed
            if run is not runs.get("scipy"):
                run()
        timing = time_interleaved(runs, REPEATS[F])
        for name, t in timing.items():
            out = finishers[name](t.output)
            rms = rms_of([points] * F, targets, out["f"], out["k1"], 0.0, out["pp"], out["R"], out["t"])
            times[(name, F)] = t
            rows.append((F, name, t.best, t.median, t.repeats, rms, out["f"], out["k1"], out["iterations"],
                         out["converged"]))  # fmt: skip
            print(f"F={F} {name}: best {t.best * 1e3:.1f} ms, median {t.median * 1e3:.1f} ms, x{t.repeats}, "
                  f"rms {rms:.6f}, f {out['f']:.4f}, k1 {out['k1']:.6f}", file=log)  # fmt: skip
    return rows, times


def zhang_section(cv2, log):
    sys.path.insert(0, str(HERE.parent))
    from tests import realdata

    try:
        model, images, published, _ = realdata.zhang_raw()
    except BaseException as e:  # pytest.skip when the data is absent
        print(f"Zhang's data not found ({e}): skipped", file=log)
        return None
    lens = Distortion("POLYNOMIAL", (0.0, 0.0, 0.0))
    options = dict(shared=("focal", "principal_point", "distortion"), solve_distortion=("k1", "k2"),
                   solve_principal_point=True)  # fmt: skip

    def core_full():  # from nothing: each view's start from core.initialize, then the joint solve
        starts = [core.initialize(model, uv, (320.0, 240.0)).replace(distortion=lens) for uv in images]
        return core.solve_views([model] * 5, images, starts, **options)

    starts = [core.initialize(model, uv, (320.0, 240.0)).replace(distortion=lens) for uv in images]
    runs, finishers = {}, {}
    runs["core"], finishers["core"] = make_core([model] * 5, images, starts, **options)
    runs["core+init"] = core_full
    finishers["core+init"] = finishers["core"]
    if cv2 is not None:
        flags = cv2.CALIB_FIX_ASPECT_RATIO | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3  # fx = fy, k1, k2
        runs["cv"], finishers["cv"] = make_opencv(cv2, [model] * 5, images, starts[0], flags, guess=False)
    for run in runs.values():
        run()
    timing = time_interleaved(runs, 50)
    rows = []
    for name, t in timing.items():
        out = finishers[name](t.output)
        rms = rms_of([model] * 5, images, out["f"], out["k1"], out["k2"], out["pp"], out["R"], out["t"])
        rows.append((name, t.best, t.median, t.repeats, rms, out["f"], out.get("fy", out["f"]), out["pp"], out["k1"],
                     out["k2"]))  # fmt: skip
        print(f"Zhang {name}: best {t.best * 1e3:.2f} ms, rms {rms:.8f}, f {out['f']:.4f}, pp {out['pp']}, "
              f"k {out['k1']:.6f} {out['k2']:.6f}", file=log)  # fmt: skip
    return rows, published


def slope(times, name):
    xs = [math.log(F) for F in FRAMES if (name, F) in times]
    ys = [math.log(times[(name, F)].best) for F in FRAMES if (name, F) in times]
    if len(xs) < 2:
        return float("nan")
    return float(np.polyfit(xs, ys, 1)[0])


def markdown(shot_rows, times, zhang, elapsed, versions):
    out = [BEGIN, "# core.solve_views benchmark (issue 11)", "", f"Versions: {versions}.", ""]
    out += [f"## A shot: F frames x {TRACKS} tracks, one lens (focal {FOCAL:g} px, k1 {K1:g}), {NOISE} px noise", "",
            "| F | solver | best ms | median ms | repeats | rms px | focal | k1 | it / fev | converged |",
            "|---:|---|---:|---:|---:|---:|---:|---:|---:|---|"]  # fmt: skip
    for F, name, best, med, rep, rms, f, k1, it, conv in shot_rows:
        verdict = "n/a" if conv is None else ("yes" if conv else "no")
        out.append(f"| {F} | {name} | {best * 1e3:.1f} | {med * 1e3:.1f} | {rep} | {rms:.6f} | {f:.4f} | {k1:.6f} | "
                   f"{'—' if it is None else it} | {verdict} |")  # fmt: skip
    out += ["", f"Log-log slope of the best time over F = {', '.join(map(str, FRAMES))}: core "
            f"{slope(times, 'core'):.2f}, calibrateCamera {slope(times, 'cv'):.2f}.", ""]  # fmt: skip
    checks = []
    c1000 = times.get(("core", 1000))
    cv1000 = times.get(("cv", 1000))
    if c1000 is not None:
        checks.append((c1000.best <= TARGET_S, f"1,000 frames at most {TARGET_S} s: {c1000.best:.3f} s best, "
                       f"{c1000.median:.3f} s median"))  # fmt: skip
    if c1000 is not None and cv1000 is not None:
        ratio = cv1000.best / c1000.best
        checks.append((ratio >= 2.0, f"1,000 frames at least 2x faster than calibrateCamera: {ratio:.2f}x (medians "
                       f"{cv1000.median / c1000.median:.2f}x)"))  # fmt: skip
    elif c1000 is not None:
        text = (f"1,000 frames at least 2x faster than calibrateCamera: not measured (OpenCV 4.x's calibrateCamera is "
                f"dense in the views: run at {DENSE_OPENCV_FRAMES} frames only)")  # fmt: skip
        checks.append((False, text))
    s = slope(times, "core")
    checks.append((0.8 <= s <= 1.2, f"cost linear in the frames (log-log slope about 1): {s:.2f}"))
    by = {(F, name): rms for F, name, _, _, _, rms, *_ in shot_rows}
    for F in FRAMES:
        if (F, "cv") in by:
            rel = (by[(F, "core")] - by[(F, "cv")]) / by[(F, "cv")]
            checks.append((rel <= 1e-9, f"F={F}: core's rms no worse than calibrateCamera's: (ours - theirs) / "
                           f"theirs = {rel:+.1e}"))  # fmt: skip
    if zhang is not None:
        rows, published = zhang
        out += ["## Zhang's five views (raw points; focal, principal point, k1 and k2 shared)", "",
                "| solver | best ms | median ms | repeats | rms px | fx | fy | cx | cy | k1 | k2 |",
                "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
        for name, best, med, rep, rms, f, fy, pp, k1, k2 in rows:
            out.append(f"| {name} | {best * 1e3:.2f} | {med * 1e3:.2f} | {rep} | {rms:.8f} | {f:.4f} | {fy:.4f} | "
                       f"{pp[0]:.4f} | {pp[1]:.4f} | {k1:.6f} | {k2:.6f} |")  # fmt: skip
        p = published
        out.append(f"| Zhang (published, with skew {p['gamma']:.4f}) | | | | 0.3364 | {p['alpha']} | {p['beta']} | "
                   f"{p['u0']} | {p['v0']} | {p['k1']} | {p['k2']} |")  # fmt: skip
        out.append("")
        named = {r[0]: r for r in rows}
        if "cv" in named:
            rel = (named["core"][4] - named["cv"][4]) / named["cv"][4]
            checks.append((rel <= 1e-9, f"Zhang: core's rms no worse than calibrateCamera's (fx = fy): "
                           f"(ours - theirs) / theirs = {rel:+.1e}"))  # fmt: skip
    out += ["## Targets", ""] + [f"- {'PASS' if ok else 'FAIL'}  {text}" for ok, text in checks]
    out += ["", "## Notes", "",
            "- Times: best of repeats (median beside it), the solvers taking turns in interleaved blocks "
            "(benchmarks.harness), the solver call only; the machine is shared, so medians wander more than bests.",
            "- core: core.solve_views(shared=('focal',), solve_distortion=('k1',)) from per-frame starts 0.5 deg and "
            "1% of the distance off, focal 5% long, k1 = 0 (what a per-frame pass hands over).",
            "- calibrateCamera (opencv-python-headless): float32 points (what it takes), "
            "CALIB_USE_INTRINSIC_GUESS (needed for points off a plane; focal 5% long) | FIX_PRINCIPAL_POINT | "
            "FIX_ASPECT_RATIO | ZERO_TANGENT_DIST | FIX_K2 | FIX_K3, criteria (COUNT+EPS, 100, 1e-12); it computes "
            "its own start poses (included in its time).",
            "- scipy: least_squares(method='trf', tr_solver='lsmr', x_scale='jac', tolerances 1e-12), Jacobian by "
            "differences over jac_sparsity (each view's rows touch its 6 columns and the 2 shared ones); F = 1,000 "
            "only; fev = function evaluations.",
            "- OpenCV: 5.x's calibrateCamera grows about linearly in the views; 4.x's (opencv-python-headless "
            "4.10, the pin in requirements-bench.txt) is dense in them: measured here, 100 frames 2.5 s (core 9.4 ms), "
            "200 frames 40 s, so with 4.x it runs at 100 frames only. OpenCV 5 wants numpy >= 2, the project's .venv "
            "has numpy 1.26 (for bpy): this table, if it says opencv 5, came from a separate venv.",
            "- rms: sqrt(mean over points of the squared pixel distance), one formula (benchmarks.bench_views."
            "rms_of) for every solver's result.",
            "- Zhang: core from core.initialize's per-view starts (principal point (320, 240)); 'core+init' times "
            "those starts too, as calibrateCamera (no guess: its own closed-form start, CALIB_FIX_ASPECT_RATIO for "
            "fx = fy, ZERO_TANGENT_DIST, FIX_K3) does. Zhang's published fit has a skew term neither models.",
            "", f"Total benchmark runtime: {elapsed:.1f} s.", END]  # fmt: skip
    return "\n".join(out) + "\n", checks


def write_section(text):
    sections.write_section(HERE / "results.md", "bench_views", text)


def main() -> int:
    t0 = time.perf_counter()
    try:
        import cv2
    except ImportError:  # the peer is optional
        cv2 = None
    try:
        import scipy  # noqa: F401

        have_scipy = True
    except ImportError:
        have_scipy = False
    shot_rows, times = shot_section(cv2, have_scipy, sys.stderr)
    zhang = zhang_section(cv2, sys.stderr)
    import numpy

    versions = f"numpy {numpy.__version__}"
    if cv2 is not None:
        versions += f", opencv {cv2.__version__}"
    if have_scipy:
        import scipy

        versions += f", scipy {scipy.__version__}"
    text, checks = markdown(shot_rows, times, zhang, time.perf_counter() - t0, versions)
    print(text)
    write_section(text)
    print(f"wrote {HERE / 'results.md'} (section {BEGIN})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
