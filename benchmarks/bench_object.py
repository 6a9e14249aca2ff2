"""Benchmark: the speed targets of object tracking (issue 21, cam.tltc.solve_for OBJECT), each
against its reference in the same run.

    .venv/bin/python -m benchmarks.bench_object [--profile]

Drag: two scenes in one file, 20 pins each (blender_scenes.scene_with_pins), one with Solve For
Camera, one a copy with Solve For Object (the pins' mesh its tracked object, the camera held). Both
trace bench_drag's mouse path with DragSession.move_to over DRAG_ROUNDS rounds, taking turns at every
mouse move (which goes first alternates); each move's best over the rounds, averaged over the path,
is the best of rounds. Both solve the same problem (the object's rigid frame is the world's, so its
view is the camera), so what differs is what the add-on does around the solve. Target: an object
pin's drag step no slower than 1.2x a camera pin's.

Solve Animation: a camera held at one pose sees a mesh of 20 pinned vertices turn and drift over
bench_animation's 250 frames, the targets keyed where Blender projects them; Solve For Object with
a per frame lens (the truth zooming) and a Fixed lens (robust, the default). Each scene is timed
twice. As bench_animation does: bpy.ops.tltc.solve_animation against its frame loop (frame_set plus
the pins' evaluated world positions), taking turns, best of ROUNDS each ("operator"). And frame by
frame, which judges the target (a shared machine's slow spells fall on both sides alike): the run as
the operator makes it (runs.prepare, run.step for each frame, run.finish), each frame's step timed
next to the frame loop's work for the same frame, taking turns, each frame's best over ROUNDS runs.
Target, for Solve For Object and for Solve For Both (the camera and the object in one problem, half the
pins on a static set): at most 1 ms per frame over the frame loop. The same scenes with Solve For Camera
(the object keyed at its truth, the camera solved) are timed too, for reference.

--profile (to stderr): where the time goes. cProfile (CPU time) of the drag steps of each kind and
of a Solve Animation run of each lens mode in OBJECT and CAMERA, by module and by the functions that
differ; the calls of a frame that differ, each timed alone; then the add-on's calls in a run wrapped
in timers (no profiler overhead), OBJECT against CAMERA. OPENBLAS_NUM_THREADS=1 steadies it on a
shared machine (OpenBLAS's threads otherwise spin on these small problems).

The table goes to stdout and benchmarks/results.md (section bench_object). Exit status 0.
"""

import cProfile
import functools
import gc
import importlib
import math
import os
import pstats
import sys
import tempfile
import time
import timeit
from pathlib import Path

from devtools import blender_extension

USER_FOLDER = blender_extension.isolate_user_folder()

import bpy  # noqa: E402
import numpy as np  # noqa: E402
from bpy_extras.object_utils import world_to_camera_view  # noqa: E402
from mathutils import Euler, Matrix, Vector  # noqa: E402

from benchmarks import bench_animation, bench_drag, blender_scenes, sections  # noqa: E402

# Importing bench_animation and bench_drag pointed Blender's user folder elsewhere (each isolates its
# own): bpy has ours, so the extension installs there.
os.environ["BLENDER_USER_RESOURCES"] = USER_FOLDER

HERE = Path(__file__).resolve().parent
PINS = bench_drag.PINS  # 20
STEPS = bench_drag.STEPS  # mouse moves in one path
DRAG_ROUNDS = 6
DRAG_RATIO = 1.2
FRAMES = bench_animation.FRAMES  # 250
ROUNDS = bench_animation.ROUNDS
TARGET_MS = bench_animation.TARGET_MS  # 1 ms per frame
WORST_POSITION, WORST_DEGREES = 1e-3, 0.01  # the solve is right (no noise: about 1e-5 of either)
ADDON = "bl_ext.user_default.tltc.tltc_addon"


def addon(name):
    return importlib.import_module(f"{ADDON}.{name}")


# ---------------------------------------------------------------- drag


def drag_scenes():
    """(camera scene's camera, object scene's camera): scene_with_pins, then a second scene holding a
    copy of its mesh and camera, the copy's pins on the copied mesh, which it tracks (Solve For Object)."""
    scene, cam = blender_scenes.scene_with_pins(PINS)
    obj = cam.tltc.pins[0].object
    other = bpy.data.scenes.new("Object tracking")
    other.render.resolution_x, other.render.resolution_y = scene.render.resolution_x, scene.render.resolution_y
    obj2 = obj.copy()
    obj2.data = obj.data.copy()
    other.collection.objects.link(obj2)
    cam2 = cam.copy()
    cam2.data = cam.data.copy()
    other.collection.objects.link(cam2)
    other.camera = cam2
    for pin in cam2.tltc.pins:
        pin.object = obj2
    cam2.tltc.tracked_object = obj2
    cam2.tltc.solve_for = "OBJECT"
    return cam, cam2


def session_in(drag, cam):
    """A DragSession on the camera's first pin, in the camera's own scene."""
    scene = cam.users_scene[0]
    with bpy.context.temp_override(scene=scene, view_layer=scene.view_layers[0]):
        return drag.DragSession(bpy.context, cam.tltc.pins[0])


def mouse_path(start):
    """bench_drag's path: a small circle traced in 1-3 pixel steps from `start` and back to it."""
    return [
        (start[0] + 0.04 * math.sin(2 * math.pi * k / STEPS), start[1] + 0.03 * (1 - math.cos(2 * math.pi * k / STEPS)))
        for k in range(1, STEPS + 1)
    ]


def tracer(session, steps):
    """The whole mouse path, each step's ms appended to `steps`; returns the last step's solution
    (for --profile)."""
    path = mouse_path(tuple(session.pin.target))

    def run():
        sol = None
        for target in path:
            t0 = time.perf_counter()
            sol = session.move_to(target)
            steps.append((time.perf_counter() - t0) * 1e3)
        return sol

    return run


def bench_drag_steps():
    """{name: figures} for the camera and the object drag. DRAG_ROUNDS rounds of the whole mouse path,
    the two sessions taking turns at every mouse move (which goes first alternates), so a slow spell
    of the shared machine falls on both; each move's best over the rounds, averaged over the path, is
    the best of rounds (per step); the garbage collector off while timing."""
    drag = addon("drag")
    cam, cam2 = drag_scenes()
    sessions = {"camera": session_in(drag, cam), "object": session_in(drag, cam2)}
    assert sessions["object"].setup.mover == cam2.tltc.tracked_object, "the object session does not move the object"
    assert sessions["camera"].setup.mover == cam
    held = np.array(cam2.matrix_world)
    paths = {name: mouse_path(tuple(s.pin.target)) for name, s in sessions.items()}
    for name, s in sessions.items():  # once, untimed: first calls
        for target in paths[name]:
            s.move_to(target)
    wall = {name: np.empty((DRAG_ROUNDS, STEPS)) for name in sessions}
    cpu = {name: np.empty((DRAG_ROUNDS, STEPS)) for name in sessions}
    last = {}
    gc.disable()
    try:
        for r in range(DRAG_ROUNDS):
            for k in range(STEPS):
                for name in list(sessions)[:: 1 if (r + k) % 2 == 0 else -1]:
                    t0, c0 = time.perf_counter(), time.process_time()
                    last[name] = sessions[name].move_to(paths[name][k])
                    wall[name][r, k] = time.perf_counter() - t0
                    cpu[name][r, k] = time.process_time() - c0
    finally:
        gc.enable()
    assert np.array_equal(np.array(cam2.matrix_world), held), "the object drag moved the camera"
    rows = {}
    for name, s in sessions.items():
        ms = wall[name] * 1e3
        rows[name] = dict(best=float(ms.min(axis=0).mean()), cpu=float(cpu[name].min(axis=0).mean() * 1e3),
                          median=float(np.median(ms)), p95=float(np.percentile(ms, 95)),
                          iterations=last[name].iterations, rms=s.rms, mover=s.setup.mover.name)  # fmt: skip
    return rows


def drag_table(rows, rounds):
    ratio = rows["object"]["best"] / rows["camera"]["best"]
    median_ratio = rows["object"]["median"] / rows["camera"]["median"]
    cpu_ratio = rows["object"]["cpu"] / rows["camera"]["cpu"]
    met = ratio <= DRAG_RATIO
    lines = [
        f"## Drag step, {PINS} pins, {STEPS} mouse moves a round (each move's best of {rounds} rounds, the two "
        "taking turns at every move)",
        "",
        "| Solve For | moves | best of rounds ms/step | best of rounds CPU ms/step | median step ms | p95 step ms | "
        "last step |",
        "|---|---|---:|---:|---:|---:|---|",
    ]
    for name, label in (("camera", "Camera"), ("object", "Object")):
        r = rows[name]
        lines.append(f"| {label} | '{r['mover']}' | {r['best']:.3f} | {r['cpu']:.3f} | {r['median']:.3f} | "
                     f"{r['p95']:.3f} | "
                     f"{r['iterations']} iterations, rms {r['rms']:.1e} px |")  # fmt: skip
    lines += ["", f"Object / Camera: best of rounds {ratio:.2f}, median step {median_ratio:.2f}, CPU {cpu_ratio:.2f} "
                  f"(target <= {DRAG_RATIO}x on best of rounds): {'PASS' if met else 'FAIL'}"]  # fmt: skip
    return "\n".join(lines), met, ratio


# ---------------------------------------------------------------- Solve Animation

CAMERA_POSE = (Vector((0.0, -12.0, 2.0)), Euler((1.4, 0.0, 0.05), "XYZ"))


def lens_at(frame, zoom):
    return 30.0 + 15.0 * (frame - 1) / (FRAMES - 1) if zoom else 35.0


def object_truth(frame) -> Matrix:
    """The tracked object's true world matrix at a frame: turning and drifting in front of the camera."""
    s = (frame - 1) / (FRAMES - 1)
    loc = Vector((1.2 * math.sin(2.0 * s), 0.8 * s, 0.4 * math.cos(3.0 * s)))
    rot = Euler((0.4 * math.sin(2.5 * s), 0.3 * math.sin(1.5 * s), 1.2 * s - 0.5), "XYZ")
    return Matrix.LocRotScale(loc, rot, Vector((1.0, 1.0, 1.0)))


def object_scene(solve_for, zoom):
    """(scene, camera, object): bench_animation's frame range and render, a camera held at CAMERA_POSE
    (its lens keyed to the truth's when the truth zooms) seeing a mesh of PINS pinned vertices move as
    object_truth says; each pin's target keyed on every frame where Blender projects its vertex. For
    Solve For Object the object's keys are then cleared and it is left at its pose of frame 1 (the
    solve keys it); for Solve For Camera it keeps its keys (the camera is solved, and stays)."""
    rng = np.random.default_rng(21)
    scene, obj = blender_scenes.empty_with_mesh("Prop", rng.uniform(-1, 1, (PINS, 3)) * (1.5, 1.5, 1.0), FRAMES)
    obj.rotation_mode = "XYZ"
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location, cam.rotation_euler = CAMERA_POSE
    on_prop = PINS // 2 if solve_for == "BOTH" else PINS  # Both: half the pins on a static set, for the camera
    for i in range(on_prop):
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex = f"Prop:{i}", obj, i
    if solve_for == "BOTH":
        room = bpy.data.meshes.new("Set")
        room.from_pydata([tuple(p) for p in rng.uniform(-1, 1, (PINS - on_prop, 3)) * (5.0, 1.0, 2.5) + (0, 4, 0)],
                         [], [])  # fmt: skip
        wall = bpy.data.objects.new("Set", room)
        scene.collection.objects.link(wall)
        for i in range(PINS - on_prop):
            pin = cam.tltc.pins.add()
            pin.name, pin.object, pin.vertex = f"Set:{i}", wall, i
    for f in range(1, FRAMES + 1):
        obj.matrix_world = object_truth(f)
        obj.keyframe_insert("location", frame=f)
        obj.keyframe_insert("rotation_euler", frame=f)
    for f in range(1, FRAMES + 1):
        scene.frame_set(f)
        cam.data.lens = lens_at(f, zoom)
        bpy.context.view_layer.update()
        for pin in cam.tltc.pins:
            ev = pin.object.evaluated_get(bpy.context.evaluated_depsgraph_get())
            v = world_to_camera_view(scene, cam, ev.matrix_world @ ev.data.vertices[pin.vertex].co)
            pin.target = (v.x, v.y)
            pin.keyframe_insert("target", frame=f)
    scene.frame_set(1)
    cam.data.lens = lens_at(1, zoom)
    if solve_for in ("OBJECT", "BOTH"):
        obj.animation_data_clear()
        obj.matrix_world = object_truth(1)
        cam.tltc.tracked_object = obj
    cam.tltc.solve_for = solve_for
    bpy.context.view_layer.update()
    return scene, cam, obj


def worst_errors(scene, cam, obj):
    """(position, degrees): the worst error of the object's pose relative to the camera, as Blender
    evaluates both after frame_set, against the truth (the camera's truth is CAMERA_POSE)."""
    C_true = Matrix.LocRotScale(CAMERA_POSE[0], CAMERA_POSE[1], Vector((1.0, 1.0, 1.0)))
    pos = rot = 0.0
    for f in range(1, FRAMES + 1, 7):
        scene.frame_set(f)
        got = np.linalg.inv(np.array(cam.matrix_world, dtype=float)) @ np.array(obj.matrix_world, dtype=float)
        want = np.linalg.inv(np.array(C_true, dtype=float)) @ np.array(object_truth(f), dtype=float)
        pos = max(pos, float(np.linalg.norm(got[:3, 3] - want[:3, 3])))
        R = got[:3, :3].T @ want[:3, :3]
        axis = (R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1])  # 2 sin(angle) along the axis
        rot = max(rot, math.degrees(math.atan2(0.5 * float(np.linalg.norm(axis)), 0.5 * (np.trace(R) - 1.0))))
    return pos, rot


def bench_animation_run(label, solve_for, lens_mode, zoom):
    """One scene: bench_animation.bench's timing (the operator and the frame loop taking turns, best of
    ROUNDS), then the same work frame by frame (interleaved), which judges the target."""
    reader, runs = addon("pins"), addon("runs")
    scene, cam, obj = object_scene(solve_for, zoom)
    cam.tltc.lens_mode = lens_mode
    pinset = reader.PinSet(cam.tltc.pins, range(len(cam.tltc.pins)))
    held = np.array(cam.matrix_world)
    bench_animation.solve_run()  # once: the mover keyed over the range, so every timed run sees the same scene
    loops, solves = [], []
    for _ in range(ROUNDS):
        loops.append(bench_animation.frame_loop(scene, pinset, reader))
        scene.frame_set(1)
        solves.append(bench_animation.solve_run())
    timed = bench_animation.interleaved(scene, pinset, reader, runs)
    prepare_s, steps_s, finish_s, loop_frames_s, iterations, outcome = timed
    if solve_for == "OBJECT":
        scene.frame_set(FRAMES // 2)
        assert np.array_equal(np.array(cam.matrix_world), held), "Solve For Object moved the camera"
    pos, rot = worst_errors(scene, cam, obj)
    loop_s, solve_s = min(loops), min(solves)
    return dict(label=label, solve_for=solve_for, loop=loop_s / FRAMES * 1e3, solve=solve_s / FRAMES * 1e3,
                added_op=(solve_s - loop_s) / FRAMES * 1e3, loop_f=loop_frames_s / FRAMES * 1e3,
                added=(prepare_s + steps_s + finish_s - loop_frames_s) / FRAMES * 1e3,
                phases=(prepare_s, steps_s, finish_s), iterations=iterations, pos=pos, rot=rot,
                message=outcome.message)  # fmt: skip


# (label, Solve For, lens mode, the truth zooms)
ANIMATION_RUNS = (
    ("Object, per frame lens", "OBJECT", "PER_FRAME", True),
    ("Object, Fixed lens", "OBJECT", "FIXED", False),
    ("Both, per frame lens", "BOTH", "PER_FRAME", True),
    ("Both, Fixed lens", "BOTH", "FIXED", False),
    ("Camera, per frame lens (reference)", "CAMERA", "PER_FRAME", True),
    ("Camera, Fixed lens (reference)", "CAMERA", "FIXED", False),
)


def both_mode_note():
    """What the run says of Solve For BOTH, from the items the camera's setting has."""
    settings = bpy.types.Object.bl_rna.properties["tltc"].fixed_type.properties["solve_for"]
    items = [item.identifier for item in settings.enum_items]
    if "BOTH" in items:
        return f"BOTH: {PINS // 2} pins on the object and {PINS - PINS // 2} on a static set, the camera solved too."
    return f"BOTH: not measured. It is not a Solve For mode yet (Solve For has {', '.join(items)}): no figure."


def animation_table(rows):
    lines = [
        f"## Solve Animation, {PINS} pins, {FRAMES} frames, the camera held",
        "",
        f"Frame by frame: each frame's run.step next to the frame loop's work for that frame, taking turns, best of "
        f"{ROUNDS} rounds per frame, plus prepare and finish (best of {ROUNDS}); this judges the target. The operator: "
        f"bench_animation's timing (the operator against the frame loop, best of {ROUNDS} runs each).",
        "",
        "| run | frame loop ms/frame | prepare / frames / finish ms | added ms/frame | operator: loop / solve "
        "ms/frame | operator: added ms/frame | Newton iterations a frame | worst error (position, degrees) | target |",
        "|---|---:|---|---:|---|---:|---:|---|---|",
    ]
    failed = []
    for r in rows:
        p, s, k = (x * 1e3 for x in r["phases"])
        if r["solve_for"] in ("OBJECT", "BOTH"):
            met = r["added"] <= TARGET_MS
            verdict = f"<= {TARGET_MS:g} ms: {'PASS' if met else 'FAIL'}"
            if not met:
                failed.append(f"{r['label']} adds {r['added']:.3f} ms a frame")
        else:
            verdict = "reference"
        lines.append(f"| {r['label']} | {r['loop_f']:.3f} | {p:.0f} / {s:.0f} / {k:.0f} | {r['added']:+.3f} | "
                     f"{r['loop']:.3f} / {r['solve']:.3f} | {r['added_op']:+.3f} | {r['iterations']:.2f} | "
                     f"{r['pos']:.1e}, {r['rot']:.1e} | {verdict} |")  # fmt: skip
    by = {(r["solve_for"], r["label"].split(", ")[1].split(" (")[0]): r for r in rows}
    diffs = [f"{lens} {by['OBJECT', lens]['added'] - by['CAMERA', lens]['added']:+.3f}"
             for lens in ("per frame lens", "Fixed lens") if ("OBJECT", lens) in by and ("CAMERA", lens) in by]
    lines += ["", "Object minus Camera in this run, added ms a frame (frame by frame): " + ", ".join(diffs) + ".", "",
              both_mode_note()]  # fmt: skip
    for r in rows:  # a time of a wrong solve means nothing
        if not (r["pos"] <= WORST_POSITION and r["rot"] <= WORST_DEGREES):
            failed.append(f"{r['label']}: the solve is off (position {r['pos']:.1e}, {r['rot']:.1e} degrees)")
    return "\n".join(lines), failed


NOTES = """## Notes

- Drag scenes: blender_scenes.scene_with_pins(20) (1920 x 1080, the camera 13 units off, targets where the
  vertices project), its copy in a second scene of the file with Solve For Object; each session made in its
  own scene (context.temp_override). The mouse path is bench_drag's (a small circle in 1-3 px steps).
  CPU: time.process_time of the same calls (all of this process's threads: above the wall time when
  OpenBLAS's threads spin).
- Animation scene: a camera at (0, -12, 2) held, a mesh of 20 vertices in a 3 x 3 x 2 box turning (up to
  about 70 degrees) and drifting over 250 frames, its targets keyed where world_to_camera_view puts its
  vertices (no noise); the per frame lens truth zooms 30 -> 45 mm, the Fixed one is 35 mm. For Object runs
  the object's keys are cleared and Solve Animation keys it; for Camera runs it keeps its keys.
- Worst error: of the object's pose relative to the camera, as Blender evaluates both after frame_set
  (every 7th frame), against the truth: position in scene units, rotation in degrees; a run off by more
  than WORST_POSITION or WORST_DEGREES fails whatever its time.
- Newton iterations a frame: the per-frame solves' (Fixed: the joint solve's, spread over the frames).
- Frame loop ms/frame: frame by frame it runs between the steps (colder caches) so it is above the
  operator's loop alone; the operator's figures are bench_animation's measure, the frame by frame ones judge
  the target. `--profile` says where the time goes."""


# ---------------------------------------------------------------- profile


def profiled(call):
    """{(file, line, function): (own s, cumulative s)} of one call under cProfile, in this process's CPU
    time (the machine is shared)."""
    prof = cProfile.Profile(time.process_time)
    prof.enable()
    call()
    prof.disable()
    return {key: (v[2], v[3]) for key, v in pstats.Stats(prof).stats.items()}


def _module(path):
    """The add-on's and core's modules by their folder, numpy's Python files as 'numpy', C as one."""
    parts = Path(path).parts
    if path == "~":
        return "builtins and C methods (bpy, numpy)"
    if "numpy" in parts:
        return "numpy (Python)"
    if len(parts) > 1 and parts[-2] in ("core", "tltc_addon"):
        return "/".join(parts[-2:])
    return Path(path).name


def _where(key):
    """'module.py:function' of a pstats key."""
    path, _, func = key
    if path == "~":
        return func
    parts = Path(path).parts
    return f"{'numpy/' if 'numpy' in parts else ''}{_module(path).replace('numpy (Python)', Path(path).name)}:{func}"


def by_module(stats):
    """{module: own s} summed over its functions."""
    out = {}
    for key, (own, _) in stats.items():
        name = _module(key[0])
        out[name] = out.get(name, 0.0) + own
    return out


def compare(title, stats, per, out, top=14):
    """Own time per `per` of each module and the functions that differ most, object against camera."""
    names = list(stats)
    print(f"\n==== {title}: own CPU ms per {per} by module (cProfile; its overhead inflates small calls)", file=out)
    mods = {name: by_module(st) for name, st in stats.items()}
    total = {name: sum(m.values()) for name, m in mods.items()}
    keys = sorted(set().union(*mods.values()), key=lambda k: -max(m.get(k, 0.0) for m in mods.values()))
    print("| module | " + " | ".join(names) + " |", file=out)
    for k in keys[:top]:
        print(f"| {k} | " + " | ".join(f"{mods[n].get(k, 0.0) / DIVISOR[per] * 1e3:.3f}" for n in names) + " |",
              file=out)
    print("| all | " + " | ".join(f"{total[n] / DIVISOR[per] * 1e3:.3f}" for n in names) + " |", file=out)
    a, b = names[0], names[1]
    diff = {}
    for key in set(stats[a]) | set(stats[b]):
        diff[key] = stats[a].get(key, (0.0, 0.0))[0] - stats[b].get(key, (0.0, 0.0))[0]
    print(f"functions by own time, {a} minus {b}, ms per {per}:", file=out)
    for key in sorted(diff, key=lambda k: -abs(diff[k]))[:top]:
        print(f"  {diff[key] / DIVISOR[per] * 1e3:+.4f}  {_where(key)}", file=out)


DIVISOR = {"step": STEPS, "frame": FRAMES}


def frame_parts(out):
    """The calls a Solve Animation frame makes that differ between OBJECT and CAMERA, each timed alone
    at one frame (best of 5 x 1000 calls, microseconds: steadier than a profile on a shared machine)."""
    setup_of, refusals, verify, pins = (addon(n) for n in ("solve_setup", "refusals", "verify", "pins"))
    rows = {}
    for solve_for in ("OBJECT", "CAMERA"):
        scene, cam, _ = object_scene(solve_for, True)
        scene.frame_set(FRAMES // 3)
        setup = setup_of.build(bpy.context, keyframe=False)
        pose, intr = setup.pose_now(), setup.intrinsics_now()
        dg = bpy.context.evaluated_depsgraph_get()
        world = pins.world_positions(dg, setup.pins, cam)
        start = setup.start_now(intr, pose)
        sol = setup.solve(points=setup.frame_points(world, pose), targets=setup.targets, start=start,
                          weights=setup.weights, restart=False)  # fmt: skip
        compat = tuple(getattr(setup.mover, setup.rig.rotation_path()))
        calls = {
            "refusals.check_world_matrix(mover) (the camera's: both)": lambda: refusals.check_world_matrix(setup.mover),
            "setup.pose_now (rig.pose)": setup.pose_now,
            "setup.frame_points (rig.to_frame)": lambda: setup.frame_points(world, pose),
            "setup.start_now (rig.start)": lambda: setup.start_now(intr, pose),
            "setup.channel_values (rig.values)": lambda: setup.channel_values(sol.camera, compat, intr, pose),
            "verify.evaluated_pose (twice a frame in the check)": lambda: verify.evaluated_pose(dg, setup),
            "pins.world_positions (both; the frame loop's)": lambda: pins.world_positions(dg, setup.pins, cam),
        }
        rows[solve_for] = {k: min(timeit.repeat(f, number=1000, repeat=5)) for k, f in calls.items()}  # ms a call
    print("\n==== a frame's calls that differ, microseconds a call (best of 5 x 1000)", file=out)
    print("| call | OBJECT | CAMERA | OBJECT - CAMERA |", file=out)
    extra = 0.0
    for k in rows["OBJECT"]:
        a, b = rows["OBJECT"][k] * 1e3, rows["CAMERA"][k] * 1e3
        print(f"| {k} | {a:.1f} | {b:.1f} | {a - b:+.1f} |", file=out)
        if k.startswith("refusals"):
            extra += a  # made for the camera in both modes, and once more for the object
        else:
            extra += (a - b) * (2 if "twice" in k else 1)
    print(f"OBJECT's own calls: about {extra:.0f} microseconds a frame more than CAMERA's", file=out)


# What timed_calls wraps: (add-on module, class or None, names).
TIMED = (
    ("solve_setup", "SolveSetup",
     ("solve", "channel_values", "pose_now", "start_now", "frame_points", "intrinsics_now")),
    ("animation", "AnimationRun", ("step", "_frame_problem", "_solve", "finish", "_check")),
    ("shot", "ShotRun", ("step", "_read", "_flush", "_start_solve", "finish", "_solve_joint", "_key_values")),
    ("animation", "KeyBuffer", ("put", "write")),
    ("animation", None, ("pin_weights",)),
    ("refusals", None, ("check_world_matrix", "blender_values")),
    ("pins", None, ("world_positions", "check_targets")),
    ("verify", None, ("check_run", "measure", "evaluated_pose")),
    ("rig", None, ("rigid", "rigid_inverse", "object_world")),
)


def timed_calls(out):
    """The add-on's calls in a Solve Animation run, each wrapped in a timer (wall time summed over the
    run, inclusive; no profiler's overhead on the calls between), OBJECT against CAMERA for each lens
    mode, the best of ROUNDS runs; ms per frame. The wrappers stay: call it last."""
    acc = {}

    def wrap(owner, name, label):
        f = getattr(owner, name)

        @functools.wraps(f)
        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return f(*args, **kwargs)
            finally:
                acc[label] = acc.get(label, 0.0) + time.perf_counter() - t0

        setattr(owner, name, timed)

    for module, cls, names in TIMED:
        owner = addon(module) if cls is None else getattr(addon(module), cls)
        for name in names:
            wrap(owner, name, f"{cls or module}.{name}")
    for lens_mode, zoom in (("PER_FRAME", True), ("FIXED", False)):
        res = {}
        for solve_for in ("OBJECT", "CAMERA"):
            scene, cam, _ = object_scene(solve_for, zoom)
            cam.tltc.lens_mode = lens_mode
            bench_animation.solve_run()
            best = None
            for _ in range(ROUNDS):
                scene.frame_set(1)
                acc.clear()
                t = bench_animation.solve_run()
                if best is None or t < best[0]:
                    best = (t, dict(acc))
            res[solve_for] = best
        print(f"\n==== solve_animation, {lens_mode}: the add-on's calls, ms per frame (inclusive, best of {ROUNDS} "
              f"runs: OBJECT {res['OBJECT'][0] / FRAMES * 1e3:.3f}, CAMERA {res['CAMERA'][0] / FRAMES * 1e3:.3f} ms "
              "a frame in all)", file=out)  # fmt: skip
        print("| call | OBJECT | CAMERA | OBJECT - CAMERA |", file=out)
        calls = sorted(set(res["OBJECT"][1]) | set(res["CAMERA"][1]), key=lambda k: -res["OBJECT"][1].get(k, 0.0))
        for k in calls:
            a, c = (res[m][1].get(k, 0.0) / FRAMES * 1e3 for m in ("OBJECT", "CAMERA"))
            print(f"| {k} | {a:.3f} | {c:.3f} | {a - c:+.3f} |", file=out)


def profile(out=sys.stderr):
    """Where the time goes: the drag steps of each kind, and for each lens mode a Solve Animation run
    of OBJECT and of CAMERA next to the frame loop alone, by module and by the functions that differ;
    then frame_parts."""
    drag = addon("drag")
    cam, cam2 = drag_scenes()
    stats = {}
    for name, c in (("object", cam2), ("camera", cam)):
        run = tracer(session_in(drag, c), [])
        run()
        stats[name] = profiled(run)
    compare(f"drag, {STEPS} steps", stats, "step", out)
    reader = addon("pins")
    for lens_mode, zoom in (("PER_FRAME", True), ("FIXED", False)):
        stats = {}
        for solve_for in ("OBJECT", "CAMERA"):
            scene, cam, _ = object_scene(solve_for, zoom)
            cam.tltc.lens_mode = lens_mode
            bench_animation.solve_run()
            scene.frame_set(1)
            stats[solve_for.lower()] = profiled(bench_animation.solve_run)
        pinset = reader.PinSet(cam.tltc.pins, range(len(cam.tltc.pins)))
        stats["frame loop"] = profiled(lambda: bench_animation.frame_loop(scene, pinset, reader))  # noqa: B023
        compare(f"solve_animation, {lens_mode}", stats, "frame", out)
    frame_parts(out)
    timed_calls(out)


def main(argv):
    t0, load = time.perf_counter(), os.getloadavg()
    blender_extension.install(blender_extension.build(Path(tempfile.mkdtemp())))
    if "--profile" in argv:
        profile()
        return 0
    drag_rows = bench_drag_steps()
    drag_text, drag_met, ratio = drag_table(drag_rows, DRAG_ROUNDS)
    anim_rows = [bench_animation_run(*run) for run in ANIMATION_RUNS]
    anim_text, failed = animation_table(anim_rows)
    if not drag_met:
        failed.insert(0, f"an object pin's drag step {ratio:.2f}x a camera pin's, target {DRAG_RATIO}x")
    head = ["# Object tracking (issue 21): drag step and Solve Animation, Solve For Object", "",
            f"Python {sys.version.split()[0]}, numpy {np.__version__}, bpy {bpy.app.version_string}; load average "
            f"(1, 5, 15 min) {tuple(round(x, 2) for x in load)} at the start, "
            f"{tuple(round(x, 2) for x in os.getloadavg())} at the end, on {os.cpu_count()} cores", ""]  # fmt: skip
    verdict = "PASS  every target" if not failed else "FAIL  " + "; ".join(failed)
    text = "\n".join(head) + "\n" + drag_text + "\n\n" + anim_text + "\n\n" + verdict + "\n\n" + NOTES
    text += f"\n\nTotal benchmark runtime: {time.perf_counter() - t0:.1f} s."
    print(text)
    sections.write_section(HERE / "results.md", "bench_object", text)
    for r in anim_rows:
        print(f"{r['label']}: {r['message']}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
