"""Benchmark: one through-the-lens drag step (re-solve from the previous mouse move's camera and
write the camera into the scene) with 20 pins, the latency the viewport tool adds per mouse move.

    .venv/bin/python -m benchmarks.bench_drag

Target: at most 2 ms a step, so dragging stays smooth at 60 Hz. Reported next to the solve alone
(core.solve on the same arrays) so the Blender-side cost is visible. Then the same through a lens
(the camera's Clip with a POLYNOMIAL distortion, targets where it puts the pins): the lens held,
and its k1 solved with every step (written into the clip too).
"""

import importlib
import math
import statistics
import tempfile
import time
from pathlib import Path

from devtools import blender_extension

blender_extension.isolate_user_folder()

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks import blender_scenes  # noqa: E402

PINS = 20
STEPS = 400


def main():
    blender_extension.install(blender_extension.build(Path(tempfile.mkdtemp())))
    for lens in ("", "NONE", "K1"):
        bench(lens)


def bench(lens):
    drag = importlib.import_module("bl_ext.user_default.tltc.tltc_addon.drag")
    scene, cam = blender_scenes.scene_with_pins(PINS)
    if lens:
        blender_scenes.add_plate(scene, cam)
        blender_scenes.lens_targets(scene, cam)
        cam.tltc.solve_distortion = lens
    session = drag.DragSession(bpy.context, cam.tltc.pins[0])
    start = tuple(cam.tltc.pins[0].target)
    # A mouse path: a small circle traced in 1-3 pixel steps, as a 60 Hz drag would send.
    path = [
        (start[0] + 0.04 * math.sin(2 * math.pi * k / STEPS), start[1] + 0.03 * (1 - math.cos(2 * math.pi * k / STEPS)))
        for k in range(1, STEPS + 1)
    ]
    step_ms, solve_ms = [], []
    for target in path:
        t0 = time.perf_counter()
        sol = session.move_to(target)
        step_ms.append((time.perf_counter() - t0) * 1e3)
        t0 = time.perf_counter()
        session.setup.solve(targets=session.targets, start=session.camera, weights=session.weights, restart=False,
                            max_iterations=30)  # fmt: skip
        solve_ms.append((time.perf_counter() - t0) * 1e3)
    iters = sol.iterations
    p = lambda xs, q: float(np.percentile(xs, q))  # noqa: E731
    through = {"": "", "NONE": ", through a lens", "K1": ", through a lens, its k1 solved"}[lens]
    print(f"\ndrag step with {PINS} pins over {STEPS} mouse moves{through} (bpy {bpy.app.version_string})")
    print("| | median ms | p95 ms | max ms |")
    print("|---|---:|---:|---:|")
    for label, xs in (("drag step (solve + write camera)", step_ms), ("core.solve alone (warm start)", solve_ms)):
        print(f"| {label} | {statistics.median(xs):.3f} | {p(xs, 95):.3f} | {max(xs):.3f} |")
    print(f"last step: {iters} iterations, rms {session.rms:.2e} px")
    ok = p(step_ms, 95) <= 2.0
    print(("PASS" if ok else "FAIL") + f"  drag step p95 <= 2 ms: {p(step_ms, 95):.3f} ms")


if __name__ == "__main__":
    main()
