"""Benchmark: the least-squares engine (issue 20) against the core it replaced, in the same run.

    .venv/bin/python -m benchmarks.bench_engine [commit]

The previous core is loaded from git (devtools.reference_core; default 9ca1863, main when issue 20
was filed, or the commit given) and every case is timed for today's core and that one in
interleaved blocks (benchmarks.harness), with the peer or the reference the issue names beside
them in the same blocks. Rule: no case slower than 1.1x the previous core (medians). Targets:
- the 20-pin warm refinement (restart=False), 7-DOF and 6-DOF (focal locked): at most 2x
  solvePnP (SOLVEPNP_ITERATIVE with useExtrinsicGuess, from the same start);
- 50 pins with k1, k2 (the dense path): no slower than calibrateCamera with the same free
  parameters (focal, pose, k1, k2; its own start of the pose);
- 30 line pins + 10 points: at most 2.2x the 20-point refinement;
- the closed-form start from three directions of two segments: at most 0.75x the 20-point
  refinement;
- an animation through a lens: at most 1 ms per frame over reading the frames. That one runs in
  Blender (benchmarks.bench_animation); here the core's part of it, a warm 20-pin solve through a
  held lens per frame, is compared with the previous core.
The table goes to stdout and benchmarks/results.md (section bench_engine), with the machine's load
average; against a commit given on the command line (a before/after) to stdout only. Exit status 0.
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import numpy as np

import core
from benchmarks import scenes, sections
from benchmarks.harness import time_interleaved
from core import quaternion, vanishing
from devtools import reference_core

HERE = Path(__file__).resolve().parent
SLOWER = 1.1  # no case slower than this times the previous core


def _nudged(rng, cam, degrees=1.0, focal=0.02, distance=0.02):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    q = quaternion.multiply(quaternion.exp_map(axis * math.radians(degrees)), cam.rotation)
    shift = rng.normal(size=3)
    shift /= np.linalg.norm(shift)
    d = float(np.linalg.norm(cam.position)) * distance
    return cam.replace(focal=cam.focal * (1.0 + focal), rotation=q, position=np.asarray(cam.position) + shift * d)


def cases(old, cv2):
    """[(name, {run name: callable}, target (run, reference run, ratio) or None)]."""
    rng = np.random.default_rng(scenes.SEED)
    truth, start = scenes.cameras(rng)
    o = lambda cam: reference_core.camera_in(old, cam)  # noqa: E731
    out = []

    # The 20-pin warm refinement, 7 and 6 DOF, beside solvePnP from the same start.
    P20, T20 = scenes.scene(20, truth)
    s_old = o(start)
    pnp = None
    if cv2 is not None:
        from benchmarks.peers import opencv

        pnp, _ = opencv.make_pnp6(P20, T20, start)
    for name, kw in (("20 pins warm, 7 DOF", {}), ("20 pins warm, 6 DOF", dict(lock=("focal",)))):
        runs = {"today": lambda kw=kw: core.solve(P20, T20, start, restart=False, **kw),
                "previous": lambda kw=kw: old.solve(P20, T20, s_old, restart=False, **kw)}  # fmt: skip
        if pnp is not None:
            runs["solvePnP"] = pnp
        out.append((name, runs, ("today", "solvePnP", 2.0) if pnp is not None else None))
    refine20 = {"20-pin refinement": lambda: core.solve(P20, T20, start, restart=False)}

    # m = 10^5.
    P5, T5 = scenes.scene(100_000, truth)
    runs = {"today": lambda: core.solve(P5, T5, start, restart=False),
            "previous": lambda: old.solve(P5, T5, s_old, restart=False)}
    out.append(("m = 100000 warm, 7 DOF", runs, None))

    # 50 pins with k1, k2: the dense path, beside calibrateCamera with the same free parameters.
    P50, _ = scenes.scene(50, truth)
    lens = core.Distortion("POLYNOMIAL", (-0.1, 0.02, 0.0))
    T50 = truth.replace(distortion=lens).project(P50) + rng.normal(scale=0.5, size=(50, 2))
    s50 = _nudged(rng, truth).replace(distortion=core.Distortion("POLYNOMIAL", (0.0, 0.0, 0.0)))
    s50_old = o(s50)
    kw = dict(restart=False, solve_distortion=("k1", "k2"))
    runs = {"today": lambda: core.solve(P50, T50, s50, **kw), "previous": lambda: old.solve(P50, T50, s50_old, **kw)}
    target = None
    if cv2 is not None:
        from benchmarks.peers import opencv

        flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_PRINCIPAL_POINT | cv2.CALIB_FIX_ASPECT_RATIO
                 | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3 | cv2.CALIB_FIX_K4 | cv2.CALIB_FIX_K5
                 | cv2.CALIB_FIX_K6)  # fmt: skip
        obj, img = P50.astype(np.float32).reshape(1, -1, 3), T50.astype(np.float32).reshape(1, -1, 2)
        K0 = opencv.intrinsics(s50)
        runs["calibrateCamera"] = lambda: cv2.calibrateCamera(obj, img, scenes.IMAGE, K0.copy(), np.zeros(5),
                                                              flags=flags, criteria=opencv.CRITERIA)  # fmt: skip
        target = ("today", "calibrateCamera", 1.0)
    out.append(("50 pins with k1, k2", runs, target))

    # 30 line pins + 10 points, warm, beside the 20-point refinement.
    eye = np.array([7.0, -6.0, 3.0])
    lt = core.Camera(1200.0, (640.0, 360.0), scenes.camera_rotation(eye, (0.0, 0.0, 0.5)), tuple(eye))
    P10 = rng.uniform(-2, 2, (10, 3))
    T10 = lt.project(P10) + rng.normal(scale=0.5, size=(10, 2))
    ends = rng.uniform(-2, 2, (30, 2, 3))
    lines = lt.project(ends.reshape(-1, 3)).reshape(-1, 2, 2) + rng.normal(scale=0.5, size=(30, 2, 2))
    ls = _nudged(rng, lt)
    ls_old = o(ls)
    runs = {"today": lambda: core.solve(P10, T10, ls, restart=False, edges=(ends, lines)),
            "previous": lambda: old.solve(P10, T10, ls_old, restart=False, edges=(ends, lines)),
            **refine20}
    out.append(("30 line pins + 10 points warm", runs, ("today", "20-pin refinement", 2.2)))

    # 1,000 frames x 20 tracks jointly (one focal, smoothing).
    frames, tracks = 1000, 20
    pts = rng.uniform(-1.0, 1.0, (tracks, 3)) * (3.0, 3.0, 1.5)
    vt, vs = [], []
    for i in range(frames):
        s = i / (frames - 1)
        e = np.array([10.0 * math.cos(0.6 * s), 10.0 * math.sin(0.6 * s), 2.0 + s])
        cam = core.Camera(1500.0, (960.0, 540.0), scenes.camera_rotation(e, (0.2 * s, 0.0, 0.0)), tuple(e))
        vt.append(cam.project(pts) + rng.normal(scale=0.5, size=(tracks, 2)))
        vs.append(_nudged(rng, cam, 0.3, 0.01, 0.005))
    vp = [pts] * frames
    vs_old = [o(c) for c in vs]
    out.append((f"{frames} frames x {tracks} tracks jointly", {
        "today": lambda: core.solve_views(vp, vt, vs, smoothing=1.0),
        "previous": lambda: old.solve_views(vp, vt, vs_old, smoothing=1.0)}, None))  # fmt: skip

    # A drag step: one target moved 5 px, solved warm from the solution.
    sol = core.solve(P20, T20, start)
    dragged = T20.copy()
    dragged[3] += (3.0, 4.0)
    d_old = o(sol.camera)
    runs = {"today": lambda: core.solve(P20, dragged, sol.camera, restart=False),
            "previous": lambda: old.solve(P20, dragged, d_old, restart=False)}
    out.append(("drag step (20 pins)", runs, None))

    # The closed-form start from three directions of two segments each, beside the 20-point refinement.
    e3 = np.array([6.0, -8.0, 3.0])
    c3 = core.Camera(1000.0, (640.0, 360.0), scenes.camera_rotation(e3, (1.0, 1.5, 0.5)), tuple(e3))
    seg3 = np.array([[[0, 0, 0], [2, 0, 0]], [[0, 3, 0], [2, 3, 0]], [[0, 0, 0], [0, 3, 0]], [[2, 0, 0], [2, 3, 0]],
                     [[0, 0, 0], [0, 0, 2]], [[2, 3, 0], [2, 3, 2]]], dtype=float)  # fmt: skip
    px = c3.project(seg3.reshape(-1, 3)).reshape(-1, 2, 2)
    dirs = np.repeat(np.eye(3), 2, axis=0)
    pp = c3.principal_point
    out.append(("closed form, 3 directions", {
        "today": lambda: vanishing.start_from_directions(dirs, px, pp),
        "previous": lambda: old.vanishing.start_from_directions(dirs, px, pp), **refine20},
        ("today", "20-pin refinement", 0.75)))  # fmt: skip

    # An animation through a lens, the core's part: each frame a warm 20-pin solve through a held lens.
    held = core.Distortion("POLYNOMIAL", (-0.1, 0.02, 0.0))
    lens_cam = truth.replace(distortion=held)
    T_lens = lens_cam.replace(focal=1210.0).project(P20) + rng.normal(scale=0.3, size=(20, 2))
    a_old = o(lens_cam)
    out.append(("animation frame through a lens (core)", {
        "today": lambda: core.solve(P20, T_lens, lens_cam, restart=False),
        "previous": lambda: old.solve(P20, T_lens, a_old, restart=False)}, None))  # fmt: skip
    return out


REPEATS = {"m = 100000 warm, 7 DOF": 9, "1000 frames x 20 tracks jointly": 5}
ROUNDS = 15  # interleaved rounds per case (blocks of 20 calls at 300 repeats): the machine is shared


def main(argv=()) -> int:
    t0 = time.perf_counter()
    load0 = _load()
    commit = argv[0] if argv else reference_core.REFERENCE
    old = reference_core.load(commit)
    if old is None:
        print(f"skipped: {reference_core.why}")
        return 0
    try:
        import cv2
    except ImportError:  # the peers are optional
        cv2 = None
    rows, failed = [], []
    for name, runs, target in cases(old, cv2):
        for run in runs.values():  # first calls: imports, caches
            run()
        t = time_interleaved(runs, REPEATS.get(name, 300), rounds=min(ROUNDS, REPEATS.get(name, 300)))
        ratio = t["today"].median / t["previous"].median
        slow = ratio > SLOWER
        others = [k for k in runs if k not in ("today", "previous")]
        peer = "; ".join(f"{k} {t[k].median * 1e3:.3g} ms" for k in others)
        verdict = "slower" if slow else "ok"
        if slow:
            failed.append(f"{name}: {ratio:.2f}x the previous core")
        goal = ""
        if target is not None:
            a, b, limit = target
            r = t[a].median / t[b].median
            met = r <= limit
            goal = f"{r:.2f}x {b} (target <= {limit:g}x): {'PASS' if met else 'FAIL'}"
            if not met:
                failed.append(f"{name}: {r:.2f}x {b}, target {limit:g}x")
        rows.append(f"| {name} | {t['today'].median * 1e3:.3g} | {t['previous'].median * 1e3:.3g} | {ratio:.2f} "
                    f"({verdict}) | {peer} | {goal} |")  # fmt: skip
        print(rows[-1], flush=True)
    head = [f"# The engine against the core of {commit} (same run, medians)", "",
            f"Python {sys.version.split()[0]}, numpy {np.__version__}; {ROUNDS} interleaved rounds per case; load "
            f"average (1, 5, 15 min) {load0} at the start, {_load()} at the end, on {os.cpu_count()} cores", "",
            "| case | today ms | previous ms | today / previous | peers, same blocks | target |",
            "|---|---:|---:|---:|---|---|"]  # fmt: skip
    verdict = "PASS  every case" if not failed else "FAIL  " + "; ".join(failed)
    text = "\n".join(head + rows + ["", verdict, "", f"Total benchmark runtime: {time.perf_counter() - t0:.1f} s."])
    print("\n" + verdict)
    print(head[2])
    if commit == reference_core.REFERENCE:  # (against another commit: a before/after, printed only)
        sections.write_section(HERE / "results.md", "bench_engine", text)
    return 0


def _load() -> str:
    """The machine's load average, (1, 5, 15 minutes), or "unknown"."""
    try:
        return "(" + ", ".join(f"{x:.2f}" for x in os.getloadavg()) + ")"
    except OSError:
        return "unknown"


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
