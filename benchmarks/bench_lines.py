"""Benchmark: line pins (issue 12). Side by side with scipy.optimize.least_squares(method="lm") on
the same residuals (points, edge pins, direction pins: core.lines' value functions), as a Python
user would write it (absolute rotation vector, the default numerical Jacobian).

    .venv/bin/python -m benchmarks.bench_lines

Rows:
- refine: 20 edge pins + 10 direction segments (three axes) + 10 point pins, 0.5 px noise, refined
  from a camera 1 degree, 2% focal and 2% distance off (a warm solve, restart=False). Target
  <= 0.6 ms.
- drag step: one edge pin's image point moved 5 px, solved warm from the solution (issue 12's
  "a drag step with lines": at most 2 ms).
- one-off: the same pins solved from nothing (the closed forms and the DLT with edge pins, then
  both refinements; the default one-off solve).
- reference: 20 point pins refined on the fast pinhole path (bench_solve's row, 0.157 ms in the
  README's table): the machine's pace, to scale the others by when it is loaded.
- closed form: core.vanishing.start_from_directions from three directions of two segments each
  (focal, rotation, the sign rule; the position from two point pins). Target <= 0.2 ms.
"""

from __future__ import annotations

import math
import sys

import numpy as np

import core
from benchmarks.harness import time_interleaved
from benchmarks.scenes import camera_rotation as look_at
from core import lines, quaternion, vanishing

REFINE_MS = 0.6
DRAG_MS = 2.0
CLOSED_FORM_MS = 0.2


def scene(rng):
    eye = np.array([7.0, -6.0, 3.0])
    truth = core.Camera(1200.0, (640.0, 360.0), look_at(eye, (0.0, 0.0, 0.5)), tuple(eye))
    points = rng.uniform(-2, 2, (10, 3))
    ends = rng.uniform(-2, 2, (20, 2, 3))
    seg = truth.project(ends.reshape(-1, 3)).reshape(-1, 2, 2)
    edge_lines = seg + rng.normal(scale=0.5, size=seg.shape)
    dirs = np.repeat(np.eye(3), [4, 3, 3], axis=0)
    starts = rng.uniform(-2, 2, (10, 3))
    stops = starts + dirs * rng.uniform(0.8, 2.0, (10, 1))
    segments = truth.project(np.stack([starts, stops], 1).reshape(-1, 3)).reshape(-1, 2, 2)
    segments += rng.normal(scale=0.5, size=segments.shape)
    targets = truth.project(points) + rng.normal(scale=0.5, size=(10, 2))
    q = quaternion.multiply(quaternion.exp_map(np.radians([0.6, -0.6, 0.5])), truth.rotation)
    start = truth.replace(focal=1.02 * truth.focal, rotation=q, position=tuple(eye * 1.02))
    return truth, start, points, targets, (ends, edge_lines), (dirs, segments)


def scipy_peer(points, targets, edges, directions, start):
    """least_squares over x = (f, C, rotation vector), the stacked residuals of core.lines."""
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    pp, a = np.asarray(start.principal_point), start.aspect
    L = lines.image_lines(edges[1])
    dirs, segs = directions

    def residual(x):
        R = Rotation.from_rotvec(x[4:7]).as_matrix()
        X = (points - x[1:4]) @ R.T
        r_points = (x[0] * X[:, :2] / X[:, 2:3] + pp - targets).ravel()
        r_edges = lines.edge_block(edges[0], L, R, x[1:4], x[0], pp, a, None, jacobian=False)[0].ravel()
        r_dirs = lines.direction_block(dirs, segs, R, x[0], pp, a, 9, jacobian=False)[0].ravel()
        return np.concatenate([r_points, r_edges, r_dirs])

    x0 = np.concatenate([[start.focal], start.position, Rotation.from_matrix(start.rotation_matrix).as_rotvec()])
    return lambda: least_squares(residual, x0, method="lm"), residual


def main():
    rng = np.random.default_rng(7)
    truth, start, points, targets, edges, directions = scene(rng)
    kw = dict(edges=edges, directions=directions)
    ref = core.solve(points, targets, truth, restart=False, tolerance=1e-15, **kw)
    peer = None
    try:
        peer, residual = scipy_peer(points, targets, edges, directions, start)
    except ImportError:  # the peer is optional
        pass
    # The machine's pace: the 20-point warm refinement of bench_solve (README: 0.157 ms on the
    # machine its table was measured on), on the fast pinhole path.
    ref_points = rng.uniform(-2, 2, (20, 3))
    ref_targets = truth.project(ref_points) + rng.normal(scale=0.5, size=(20, 2))
    # A drag step: one edge pin's image point moved 5 px, solved warm from the last solution.
    dragged = (edges[0], edges[1].copy())
    dragged[1][3, 1] += (3.0, 4.0)
    drag_kw = dict(edges=dragged, directions=directions)
    runs = {
        "core refine": lambda: core.solve(points, targets, start, restart=False, **kw),
        "core drag step": lambda: core.solve(points, targets, ref.camera, restart=False, **drag_kw),
        "core one-off": lambda: core.solve(points, targets, start, **kw),
        "reference: 20 points refined": lambda: core.solve(ref_points, ref_targets, start, restart=False),
    }
    if peer is not None:
        runs["scipy lm"] = peer
    for run in runs.values():
        run()
    times = time_interleaved(runs, 300)
    print("40 pins: 10 points, 20 edge pins, 10 direction segments (three axes), 0.5 px noise (best of repeats)\n")
    print("| solver | ms | median ms | rms px | rms - optimum px | converged |")
    print("|---|---:|---:|---:|---:|---|")
    failed = []
    for name, t in times.items():
        out = t.output
        if name.startswith("reference"):
            print(f"| {name} (pinhole fast path) | {t.best * 1e3:.3f} | {t.median * 1e3:.3f} | | | {out.converged} |")
            continue
        if name == "core drag step":
            print(f"| {name} | {t.best * 1e3:.3f} | {t.median * 1e3:.3f} | {out.rms:.6f} | | {out.converged} |")
            continue
        if name.startswith("core"):
            rms, ok = out.rms, out.converged
        else:
            r = residual(out.x)
            rms, ok = math.sqrt(float(r @ r) / 40), bool(out.success)
        print(f"| {name} | {t.best * 1e3:.3f} | {t.median * 1e3:.3f} | {rms:.6f} | {rms - ref.rms:.1e} | {ok} |")
    if times["core refine"].best * 1e3 > REFINE_MS:
        failed.append("refine")
    if times["core drag step"].best * 1e3 > DRAG_MS:
        failed.append("drag step")

    # The closed form from three directions, two segments each, and two point pins for the position.
    eye = np.array([6.0, -8.0, 3.0])
    cam = core.Camera(1000.0, (640.0, 360.0), look_at(eye, (1.0, 1.5, 0.5)), tuple(eye))
    seg3 = np.array(
        [[[0, 0, 0], [2, 0, 0]], [[0, 3, 0], [2, 3, 0]], [[0, 0, 0], [0, 3, 0]], [[2, 0, 0], [2, 3, 0]],
         [[0, 0, 0], [0, 0, 2]], [[2, 3, 0], [2, 3, 2]]], dtype=float,
    )  # fmt: skip
    px = cam.project(seg3.reshape(-1, 3)).reshape(-1, 2, 2)
    dirs = np.repeat(np.eye(3), 2, axis=0)
    pts = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    tg = cam.project(pts)
    closed = {
        "closed form (3 directions)": lambda: vanishing.start_from_directions(dirs, px, cam.principal_point),
        "closed form + 2 point pins": lambda: vanishing.start_from_directions(
            dirs, px, cam.principal_point, points=pts, targets=tg
        ),  # fmt: skip
    }
    for run in closed.values():
        run()
    ct = time_interleaved(closed, 1000)
    print("\n| closed form | ms | median ms | focal error |")
    print("|---|---:|---:|---:|")
    for name, t in ct.items():
        print(f"| {name} | {t.best * 1e3:.3f} | {t.median * 1e3:.3f} | {abs(t.output.focal / cam.focal - 1):.1e} |")
    if ct["closed form (3 directions)"].best * 1e3 > CLOSED_FORM_MS:
        failed.append("closed form")
    print(f"\n{'FAIL' if failed else 'PASS'}  refine <= {REFINE_MS} ms, drag step <= {DRAG_MS} ms, closed form <= "
          f"{CLOSED_FORM_MS} ms"
          + (f" (failed: {', '.join(failed)})" if failed else ""))  # fmt: skip
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
