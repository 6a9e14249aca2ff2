"""Benchmark: what the add-on adds around the core with 10,000 pins, the cost that grows with the
pin count (reading pins, checks, writing, measuring after writing), each next to the core solve on
the same arrays in the same run.

    .venv/bin/python -m benchmarks.bench_addon

Targets (issue "Trust"): Solve Camera at most 100 ms over the core solve; an animation run's set-up
at most 50 ms and at most 10 ms a frame; a panel redraw (its warnings, cached) at most 1 ms.
"""

import contextlib
import importlib
import io
import statistics
import tempfile
import time
from pathlib import Path

from devtools import blender_extension

blender_extension.isolate_user_folder()

import bpy  # noqa: E402

from benchmarks import blender_scenes  # noqa: E402

PINS = 10_000
FRAMES = 10
ROUNDS = 5
PKG = "bl_ext.user_default.tltc.tltc_addon."


def scene_with_pins(n):
    """The shared scene with half a pixel of noise on the targets, the camera then moved off its shot."""
    scene, cam = blender_scenes.scene_with_pins(n, seed=11, noise_px=0.5, name=lambda i: f"Points:{i}")
    scene.frame_start, scene.frame_end = 1, FRAMES
    cam.location.x += 0.2
    cam.data.lens *= 1.05
    bpy.context.view_layer.update()
    return scene, cam


def best(fn, rounds=ROUNDS):
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def main():
    blender_extension.install(blender_extension.build(Path(tempfile.mkdtemp())))
    actions = importlib.import_module(PKG + "actions")
    changes = importlib.import_module(PKG + "changes")
    runs = importlib.import_module(PKG + "runs")
    panel = importlib.import_module(PKG + "panel")
    solve_setup = importlib.import_module(PKG + "solve_setup")
    channels = importlib.import_module(PKG + "channels")
    core = importlib.import_module("bl_ext.user_default.tltc.core")  # the add-on's own copy
    scene, cam = scene_with_pins(PINS)
    start_state = channels.snapshot(cam)
    rows = []

    for robust in (False, True):
        cam.tltc.robust = robust

        def solve_op():
            channels.restore(cam, start_state)
            bpy.context.view_layer.update()
            with contextlib.redirect_stdout(io.StringIO()):
                assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}

        def core_only():
            channels.restore(cam, start_state)
            bpy.context.view_layer.update()
            setup = solve_setup.build(bpy.context, keyframe=False)
            t0 = time.perf_counter()
            setup.solve(robust=robust, threshold=cam.tltc.outlier_threshold)
            return time.perf_counter() - t0

        op_s, _ = best(solve_op)
        core_s = min(core_only() for _ in range(ROUNDS))
        rows.append((f"Solve Camera{' (robust)' if robust else ''}", op_s, core_s, 0.100))

    cam.tltc.robust = False
    channels.restore(cam, start_state)
    bpy.context.view_layer.update()
    prep_s, _ = best(lambda: runs.prepare(bpy.context, frame_start=1, frame_end=FRAMES))
    run = runs.prepare(bpy.context, frame_start=1, frame_end=FRAMES)
    t0 = time.perf_counter()
    while run.step(bpy.context):
        pass
    frame_s = (time.perf_counter() - t0) / FRAMES
    run.finish()
    setup = run.setup
    targets = setup.pins.targets(setup.intr)
    core_frame = best(lambda: core.solve(setup.points, targets, setup.start, restart=False))[0]

    actions.preview_warnings(bpy.context, cam)  # fill the cache
    panel_s, panel_median = best(lambda: actions.preview_warnings(bpy.context, cam), rounds=50)
    changes.scene_changed()
    fresh_s, _ = best(lambda: (changes.scene_changed(), actions.preview_warnings(bpy.context, cam)), rounds=5)
    cam.tltc.lens_mode = "AUTO"
    panel._draw_lens_mode(_Layout(), cam, bpy.context)  # fill the cache
    lens_s, lens_median = best(lambda: panel._draw_lens_mode(_Layout(), cam, bpy.context), rounds=50)
    rule_s, _ = best(lambda: panel.auto_lens(cam), rounds=5)  # what every redraw did before the cache

    print(f"add-on overhead with {PINS} pins (bpy {bpy.app.version_string}, best of {ROUNDS})")
    print("| what | add-on total ms | core solve ms | over the core ms | target |")
    print("|---|---:|---:|---:|---|")
    checks = []
    for label, total, core_s, limit in rows:
        over = total - core_s
        print(f"| {label} | {total * 1e3:.1f} | {core_s * 1e3:.1f} | {over * 1e3:.1f} | ≤ {limit * 1e3:.0f} ms over |")
        checks.append((f"{label}: {over * 1e3:.1f} ms over the core solve", over <= limit))
    print(f"| animation set-up (prepare) | {prep_s * 1e3:.1f} | — | {prep_s * 1e3:.1f} | ≤ 50 ms |")
    print(f"| animation, a frame | {frame_s * 1e3:.1f} | {core_frame * 1e3:.1f} | {(frame_s - core_frame) * 1e3:.1f} "
          "| ≤ 10 ms a frame |")  # fmt: skip
    print(f"| panel redraw, warnings cached | {panel_s * 1e3:.3f} (median {panel_median * 1e3:.3f}) | — | — | ≤ 1 ms |")
    print(f"| panel warnings after a change | {fresh_s * 1e3:.1f} | — | — | (once per change) |")
    print(f"| panel redraw, Auto lens label cached | {lens_s * 1e3:.3f} (median {lens_median * 1e3:.3f}) | — | — "
          "| ≤ 1 ms |")  # fmt: skip
    print(f"| panel Auto lens rule after a change (every pin's track) | {rule_s * 1e3:.1f} | — | — "
          "| (once per change) |")  # fmt: skip
    checks += [
        (f"animation set-up {prep_s * 1e3:.1f} ms", prep_s <= 0.050),
        (f"animation {frame_s * 1e3:.1f} ms a frame", frame_s <= 0.010),
        (f"panel redraw {panel_median * 1e3:.3f} ms (median, cached)", panel_median <= 0.001),
        (f"panel Auto lens label {lens_median * 1e3:.3f} ms (median, cached)", lens_median <= 0.001),
    ]
    for text, ok in checks:
        print(f"{'PASS' if ok else 'FAIL'}  {text}")


class _Layout:
    """A layout that draws nothing (the panel's draw functions without a window)."""

    active = enabled = use_property_split = use_property_decorate = True

    def row(self, **_):
        return self

    column = row

    def label(self, **_):
        pass

    def prop(self, *_, **__):
        pass


if __name__ == "__main__":
    main()
