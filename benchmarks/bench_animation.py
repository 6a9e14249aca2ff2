"""Benchmark: tltc.solve_animation against the bare frame loop it cannot avoid.

    .venv/bin/python -m benchmarks.bench_animation

One scene, 20 pins on moving and deforming geometry (object animation, an animated shape key and
an animated Simple Deform modifier), their targets keyed on every frame from a ground-truth
camera whose lens, location and rotation are animated. Timed in the same run, taking turns:

    frame loop   for each frame: scene.frame_set, then the 20 pinned vertices' evaluated world
                 positions (pins.world_positions), which any per-frame solve must do
    solve        bpy.ops.tltc.solve_animation over the same frames: the loop above plus reading
                 targets and weights, the warm-started solve, the channel conversion, and the
                 bulk key write at the end

Each is the best of ROUNDS runs (time.perf_counter): the operator's added cost per frame is
(solve - frame loop) / frames. Then the same work frame by frame (`interleaved`, as bench_object
judges): runs.prepare, each frame's run.step next to the frame loop's work for that frame, taking
turns, and run.finish (the bulk keys and the check after writing), each frame's best of ROUNDS runs;
the added cost per frame is (prepare + steps + finish - frame loop) / frames. A whole run's best of
ROUNDS takes one slow spell of this shared machine anywhere in its 250 frames; frame by frame, a
spell costs only the frames it falls on. Target, frame by frame: at most 1 ms per frame with 20 pins.

Then the same with a lens: the camera's Clip (a one-frame plate) has a POLYNOMIAL distortion
(k1 -0.1, k2 0.02) and the keyed targets are where that lens puts the pins, so every frame is
solved through the lens (core.refine's rows through the lens it holds).

Then with one lens for the whole run (cam.tltc.lens_mode FIXED, the truth's lens held at 35 mm):
every frame read first with a warm-started start camera, then the 250 frames solved as one
core.solve_views problem (one focal length, every pose) and keyed; robust (the default: per-frame
RANSAC inside the joint solve) and not; and through the Clip's lens with k1 and k2 solved once for
the whole run. Same floor, same target.
"""

import contextlib
import importlib
import io
import math
import tempfile
import time
from pathlib import Path

from devtools import blender_extension

blender_extension.isolate_user_folder()

import bpy  # noqa: E402
import numpy as np  # noqa: E402
from bpy_extras.object_utils import world_to_camera_view  # noqa: E402
from mathutils import Euler, Vector  # noqa: E402

from benchmarks import blender_scenes  # noqa: E402

PINS = 20
FRAMES = 250
ROUNDS = 5
TARGET_MS = 1.0


def truth(frame, zoom=True):
    s = (frame - 1) / (FRAMES - 1)
    lens = 30.0 + 15.0 * s if zoom else 35.0
    loc = Vector((3.0 * math.sin(2.0 * s), -12.0 + 3.0 * s, 2.0 + 1.5 * s))
    rot = Euler((1.35 + 0.1 * s, 0.05 * math.sin(5.0 * s), 0.25 * math.sin(2.0 * s)), "XYZ")
    return lens, loc, rot


def build_scene(lens=False, zoom=True):
    rng = np.random.default_rng(3)
    scene, obj = blender_scenes.empty_with_mesh("Set", rng.uniform(-1, 1, (PINS, 3)) * (3, 3, 1.5), FRAMES)
    obj.keyframe_insert("location", frame=1)
    obj.keyframe_insert("rotation_euler", frame=1)
    obj.location, obj.rotation_euler = (0.5, 0.8, 0.3), (0.2, -0.1, 0.6)
    obj.keyframe_insert("location", frame=FRAMES)
    obj.keyframe_insert("rotation_euler", frame=FRAMES)
    obj.shape_key_add(name="Basis")
    lift = obj.shape_key_add(name="Lift")
    for v in lift.data:
        v.co = v.co + Vector((0.3, -0.2, 0.7))
    lift.value = 0.0
    lift.keyframe_insert("value", frame=1)
    lift.value = 1.0
    lift.keyframe_insert("value", frame=FRAMES)
    twist = obj.modifiers.new("Twist", "SIMPLE_DEFORM")
    twist.deform_method = "TWIST"
    twist.angle = 0.0
    twist.keyframe_insert("angle", frame=1)
    twist.angle = 0.8
    twist.keyframe_insert("angle", frame=FRAMES)

    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    for i in range(PINS):
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex = f"Set:{i}", obj, i
    if lens:
        blender_scenes.add_plate(scene, cam)
    for f in range(1, FRAMES + 1):
        scene.frame_set(f)
        set_camera(cam, *truth(f, zoom))
        ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        world = [ev.matrix_world @ ev.data.vertices[pin.vertex].co for pin in cam.tltc.pins]
        if lens:
            xy = blender_scenes.plate_xy(scene, cam, [tuple(p) for p in world])
        else:
            xy = [tuple(world_to_camera_view(scene, cam, p))[:2] for p in world]
        for pin, target in zip(cam.tltc.pins, xy, strict=True):
            pin.target = tuple(target)
            pin.keyframe_insert("target", frame=f)
    scene.frame_set(1)
    set_camera(cam, *truth(1, zoom))
    return scene, cam


def set_camera(cam, lens, loc, rot):
    cam.data.lens = lens
    cam.location = loc
    cam.rotation_euler = rot
    bpy.context.view_layer.update()


def frame_loop(scene, pinset, reader):
    t0 = time.perf_counter()
    for f in range(1, FRAMES + 1):
        scene.frame_set(f)
        reader.world_positions(bpy.context.evaluated_depsgraph_get(), pinset)
    return time.perf_counter() - t0


def solve_run():
    with contextlib.redirect_stdout(io.StringIO()):  # its background progress lines
        t0 = time.perf_counter()
        result = bpy.ops.tltc.solve_animation(frame_start=1, frame_end=FRAMES)
        elapsed = time.perf_counter() - t0
    assert result == {"FINISHED"}, result
    return elapsed


def interleaved(scene, pinset, reader, runs):
    """The run in its phases (runs.prepare, run.step per frame, run.finish, as the operator runs them)
    with the frame loop's work for each frame (frame_set, the pins' world positions) timed next to
    each step, taking turns (which goes first alternates), over ROUNDS runs: each frame's best over
    the rounds. (prepare s, steps s, finish s, frame loop s, iterations a frame, outcome); CPU too."""
    ctx = bpy.context
    n = FRAMES
    step, loop = np.empty((ROUNDS, n)), np.empty((ROUNDS, n))
    prep, fin = [], []
    outcome = run = None
    for r in range(ROUNDS):
        scene.frame_set(1)
        t0 = time.perf_counter()
        run = runs.prepare(ctx, frame_start=1, frame_end=n, mode="KEYED")
        prep.append(time.perf_counter() - t0)
        for i in range(n):
            for part in ("loop", "step")[:: 1 if (r + i) % 2 == 0 else -1]:
                t0 = time.perf_counter()
                if part == "loop":
                    scene.frame_set(i + 1)
                    reader.world_positions(ctx.evaluated_depsgraph_get(), pinset)
                    loop[r, i] = time.perf_counter() - t0
                else:
                    run.step(ctx)
                    step[r, i] = time.perf_counter() - t0
        t0 = time.perf_counter()
        outcome = run.finish()
        fin.append(time.perf_counter() - t0)
    return min(prep), float(step.min(axis=0).sum()), min(fin), float(loop.min(axis=0).sum()), \
        (run.runs[0] if hasattr(run, "runs") else run).tally.iterations / n, outcome  # fmt: skip


# (label, through the clip's lens, lens mode, Distortion solved, robust, the truth zooms)
RUNS = (
    ("per frame", False, "PER_FRAME", "NONE", True, True),
    ("per frame, through the lens", True, "PER_FRAME", "NONE", True, True),
    ("per frame, a fixed-lens shot", False, "PER_FRAME", "NONE", True, False),
    ("Fixed lens, robust", False, "FIXED", "NONE", True, False),
    ("Fixed lens, not robust", False, "FIXED", "NONE", False, False),
    ("per frame, a fixed-lens shot through the lens", True, "PER_FRAME", "NONE", True, False),
    ("Fixed lens through the clip, k1 k2 solved, robust", True, "FIXED", "K1_K2", True, False),
)


def main():
    blender_extension.install(blender_extension.build(Path(tempfile.mkdtemp())))
    rows = [bench(*run) for run in RUNS]
    print(f"\nsolve_animation, {PINS} pins, {FRAMES} frames, added ms per frame over the frame loop "
          f"(bpy {bpy.app.version_string}, best of {ROUNDS})")  # fmt: skip
    print("| run | frame loop ms/frame | operator ms/frame | operator: added ms/frame | frame by frame: added "
          "ms/frame | worst position error | target |")  # fmt: skip
    print("|---|---:|---:|---:|---:|---:|---|")
    for label, loop_ms, solve_ms, added_ms, added_f, worst in rows:
        verdict = "PASS" if added_f <= TARGET_MS else "FAIL"
        print(f"| {label} | {loop_ms:.3f} | {solve_ms:.3f} | {added_ms:+.3f} | {added_f:+.3f} | {worst:.1e} | "
              f"<= {TARGET_MS:g} ms: {verdict} |")  # fmt: skip


def bench(label, lens, lens_mode="PER_FRAME", distortion="NONE", robust=True, zoom=True):
    reader = importlib.import_module("bl_ext.user_default.tltc.tltc_addon.pins")
    runs = importlib.import_module("bl_ext.user_default.tltc.tltc_addon.runs")
    scene, cam = build_scene(lens, zoom)
    cam.tltc.lens_mode, cam.tltc.solve_distortion, cam.tltc.robust = lens_mode, distortion, robust
    pinset = reader.PinSet(cam.tltc.pins, range(len(cam.tltc.pins)))
    solve_run()  # once, so every timed run sees the same scene (the camera keyed over the range)
    loops, solves = [], []
    for _ in range(ROUNDS):
        loops.append(frame_loop(scene, pinset, reader))
        scene.frame_set(1)
        set_camera(cam, *truth(1, zoom))
        solves.append(solve_run())
    loop_s, solve_s = min(loops), min(solves)
    prepare_s, steps_s, finish_s, loop_frames_s, iterations, outcome = interleaved(scene, pinset, reader, runs)
    added_f = (prepare_s + steps_s + finish_s - loop_frames_s) / FRAMES * 1e3
    worst = 0.0
    for f in range(1, FRAMES + 1, 7):
        scene.frame_set(f)
        worst = max(worst, (cam.location - truth(f, zoom)[1]).length)
    added_ms = (solve_s - loop_s) / FRAMES * 1e3
    through = f", through a {blender_scenes.LENS[0]} lens (the camera's Clip)" if lens else ""
    print(f"\nsolve_animation, {label}: {PINS} pins, {FRAMES} frames{through} (bpy {bpy.app.version_string}, "
          f"best of {ROUNDS})")  # fmt: skip
    print("| | s | frames/s | ms/frame |")
    print("|---|---:|---:|---:|")
    for what, s in (("frame loop (frame_set + pinned vertices)", loop_s), ("solve_animation (operator)", solve_s)):
        print(f"| {what} | {s:.3f} | {FRAMES / s:.0f} | {s / FRAMES * 1e3:.3f} |")
    print(
        f"frame by frame (each frame's best of {ROUNDS}): prepare {prepare_s * 1e3:.1f} ms, frames "
        f"{steps_s * 1e3:.1f} ms, bulk keys and the check {finish_s * 1e3:.1f} ms, frame loop "
        f"{loop_frames_s * 1e3:.1f} ms; {iterations:.1f} Newton iterations a frame; worst camera position error "
        f"{worst:.2e}; {outcome.message}"
    )
    ok = added_f <= TARGET_MS
    print(("PASS" if ok else "FAIL") + f"  the solver adds {added_f:.3f} ms per frame, frame by frame (target <= "
          f"{TARGET_MS} ms; the operator's best run: {added_ms:+.3f})")  # fmt: skip
    return label, loop_s / FRAMES * 1e3, solve_s / FRAMES * 1e3, added_ms, added_f, worst


if __name__ == "__main__":
    main()
