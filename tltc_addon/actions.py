"""What the operators do, as functions that return an outcome; operators only report it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import bmesh
import numpy as np
from bpy.app.handlers import persistent
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

from .. import core
from ..core import priors as core_priors
from . import bridge, channels, keyframes, line_pins, numbers, pins, plate, refusals, solve_setup
from .refusals import Refusal

# A fit whose rms is above this many pixels is reported as a poor fit, not a success: pins placed
# by hand or tracked sit within a pixel or two of where they belong, so 3 px is past their noise.
POOR_FIT_PX = 3.0
# The camera as written (through Blender's float32 matrices and properties) may miss the pins by
# this much more than the solve did before it counts as a different camera.
WRITE_TOLERANCE_PX = 0.05
WORST_SHOWN = 3


@dataclass
class Outcome:
    ok: bool
    message: str
    level: str = "INFO"  # a Blender report type
    code: str = ""  # a refusal's stable code, or what went wrong ("" when solved)

    @classmethod
    def error(cls, message, code="error"):
        return cls(False, message, "ERROR", code)

    @classmethod
    def refused(cls, refusal: Refusal):
        return cls(False, refusal.message, "ERROR", refusal.code)


def add_pins(context) -> Outcome:
    """One pin per selected vertex (Edit Mode) or per selected object's origin (Object Mode), its
    target where it projects now, so adding pins never moves the camera."""
    try:
        cam = refusals.active_camera(context.scene)
    except Refusal as e:
        return Outcome.refused(e)
    candidates = []  # (object, vertex index)
    if context.mode == "EDIT_MESH":
        for obj in context.objects_in_mode:
            if obj.type != "MESH":
                continue
            bm = bmesh.from_edit_mesh(obj.data)
            candidates += [(obj, v.index) for v in bm.verts if v.select]
            obj.update_from_editmode()
    else:
        candidates = [(obj, -1) for obj in context.selected_objects if obj != cam]
    if not candidates:
        what = "vertices" if context.mode == "EDIT_MESH" else "objects (other than the camera)"
        return Outcome.error(f"Nothing to pin: select some {what} first", "nothing_selected")
    return _add(context, cam, candidates)


def add_pin(context, obj, index: int) -> Outcome:
    """Pin one vertex (-1: the origin) of obj where it projects now (a click with the tool)."""
    try:
        cam = refusals.active_camera(context.scene)
    except Refusal as e:
        return Outcome.refused(e)
    return _add(context, cam, [(obj, index)])


def _add(context, cam, candidates) -> Outcome:
    scene = context.scene
    vertices = pins.EvaluatedVertices(context.evaluated_depsgraph_get())
    collection = cam.tltc.pins
    existing = {(p.object.name_full if p.object else None, p.vertex) for p in collection}
    lens = _lens_now(scene, cam)
    added = skipped_behind = duplicates = 0
    for obj, index in candidates:
        if (obj.name_full, index) in existing:
            duplicates += 1
            continue
        world = vertices.position(obj, index)
        if world is None:
            continue
        view = world_to_camera_view(scene, cam, Vector(tuple(world)))
        if view.z <= 0.0:
            skipped_behind += 1
            continue
        pin = collection.add()
        pin.name = obj.name if index < 0 else f"{obj.name}:{index}"
        pin.object = obj
        pin.vertex = index
        target = (view.x, view.y)
        if lens is not None:  # where the clip's lens puts it, on the plate as it is
            try:
                target = tuple(float(c) for c in bridge.frame_through_lens(lens[0], lens[1], target)[0])
            except ValueError:
                pass  # past where the lens folds: where a pinhole puts it
        pin.target = target
        pin.error = 0.0
        added += 1
    cam.tltc.active_pin_index = max(0, len(collection) - 1)
    notes = []
    if skipped_behind:
        notes.append(f"{skipped_behind} behind the camera skipped")
    if duplicates:
        notes.append(f"{duplicates} already pinned")
    tail = f" ({', '.join(notes)})" if notes else ""
    if not added:
        return Outcome.error(f"No pins added{tail}", "no_pins_added")
    return Outcome(True, f"Added {added} pin{'s' * (added != 1)} to '{cam.name}'{tail}")


def _lens_now(scene, cam):
    """(intrinsics, core camera with the clip's lens) of the camera as it is, or None without a lens."""
    lens = plate.lens_now(scene, cam)
    return None if lens is None else plate.camera_now(scene, cam, lens)


def worst_pins(setup, errors, count=WORST_SHOWN, line_errors=None) -> str:
    """'Pin 'a' 12.3 px, Line 'b' 8.1 px' for the pins (and lines, with their errors) with the largest errors."""
    errors = np.asarray(errors, dtype=float)
    labels = [setup.pins.label(k) for k in range(len(errors))]
    if line_errors is not None and len(line_errors):
        errors = np.concatenate([errors, np.asarray(line_errors, dtype=float)])
        labels += [setup.lines.label(k) for k in range(len(line_errors))]
    order = np.argsort(-np.where(np.isfinite(errors), errors, np.inf))[:count]
    return ", ".join(f"{labels[int(k)]} {_px(errors[k])}" for k in order)


def _line_errors(setup, sol):
    """(n,) the lines' errors in a solution, or None without lines."""
    lines = setup.line_arrays
    return lines.errors(sol) if lines is not None and len(lines) else None


def _px(value) -> str:
    return numbers.pixels(value) if math.isfinite(value) else "behind the camera"


# What a result that left core's envelope means, by its code (core.envelope).
ASTRAY = {
    "camera_too_far": "the camera ended thousands of times farther away than the pins are across",
    "focal_out_of_range": "it asks for a focal length (or orthographic scale) the pins' spread cannot mean",
    "pins_collapsed": "every pin would land on nearly one spot of the frame",
    "not_finite": "its numbers are not finite",
    "camera_on_pin": "the camera ended on one of the pinned points, which it cannot see from there",
}


def astray(setup, degenerate) -> str:
    """The report's sentence for a solve whose result left core's envelope: what went wrong, and
    the pins core found to disagree most (named as the panel lists them)."""
    what = ASTRAY.get(degenerate.code, "the result is degenerate")
    named = ", ".join(setup.pins.label(int(k)) for k in degenerate.pins)
    tail = f"; the pins that disagree most: {named}, check their targets" if named else "; check the pins' targets"
    return f"The solve went astray ({what}): the camera is unchanged{tail}, or start the camera nearer the shot"


def failure(setup, sol) -> Outcome | None:
    """An error outcome for a solution that must not be written (no convergence, a degenerate
    optimum, points behind the camera), naming the pins that disagree most; None when it may be."""
    if sol.degenerate is not None:
        return Outcome.error(astray(setup, sol.degenerate), sol.degenerate.code)
    if not sol.converged or sol.behind:
        return Outcome.error(
            f"The solve did not converge ({sol.message}; rms {numbers.pixels(sol.rms)}): the camera is unchanged. "
            f"Largest errors: {worst_pins(setup, sol.errors, line_errors=_line_errors(setup, sol))}. Check the pins' "
            "targets, or start the camera nearer "
            "the shot (or Solve from Nothing)",
            "not_converged",
        )
    return None


def written_camera(setup) -> core.Camera:
    """The core camera of the camera as written into Blender: its evaluated world matrix and camera
    data, and its clip's lens distortion, read back."""
    cam = setup.cam
    written = bridge.world_to_core(cam.matrix_world, bridge.camera_data_to_intrinsics(setup.scene.render, cam.data))
    return bridge.with_distortion(written, plate.distortion(setup.scene, cam) if setup.solved.lens else None)


def measure_written_lines(setup, lines=None) -> np.ndarray:
    """(n,) each line's error in pixels through the camera as written into Blender (as
    measure_written measures pins), for the set-up's lines or `lines` (a drag's, as moved)."""
    lines = setup.line_arrays if lines is None else lines
    if lines is None or not len(lines):
        return np.zeros(0)
    return lines.measure(written_camera(setup))


def measure_written(setup, targets=None) -> np.ndarray:
    """(m,) each pin's error in pixels through the camera as written into Blender: its evaluated
    world matrix and camera data, and its clip's lens distortion, read back (inf for a pin behind
    it); from its target in the set-up, or in `targets` (core pixels: a drag's, as moved)."""
    written = written_camera(setup)
    X = written.to_camera(setup.points)
    d = written.project(setup.points) - (setup.targets if targets is None else targets)
    err = np.hypot(d[:, 0], d[:, 1])
    if not written.orthographic:
        err[X[:, 2] <= 0] = np.inf
    return err


def write_checked(context, setup, sol, saved) -> np.ndarray:
    """Write the solved channels, evaluate the scene and measure the pins through the camera as
    written. When it differs from the solve (a constraint that binds now, a value Blender rounds
    away), put everything back and raise Refusal. Returns the measured errors."""
    cam = setup.cam
    wanted = refusals.blender_values(cam, sol.camera, setup.intr, setup.solved)
    lens = refusals.clip_values(cam, sol.camera, setup.solved, setup.targets)
    values = setup.channel_values(sol.camera)
    values.update(wanted)
    channels.write(cam, values, setup.paths)
    if setup.solved.lens:  # the clip's tracking camera: the solved coefficients, and agreeing with the camera
        plate.write(cam.tltc.clip, lens)
        plate.agree(setup.scene, cam)
    context.view_layer.update()
    errors = measure_written(setup)
    active = setup.weights > 0.0
    if sol.inliers is not None:
        active = active & sol.inliers
    gap = np.abs(errors - sol.errors)[active]
    lines = setup.line_arrays
    if lines is not None and len(lines):  # the lines, measured the same way
        line_errors = measure_written_lines(setup)
        on = (lines.weights() > 0.0) & lines.inliers(sol)
        errors_all = np.concatenate([errors[active], line_errors[on]])
        gap = np.concatenate([gap, np.abs(line_errors - lines.errors(sol))[on]])
    else:
        errors_all = errors[active]
    if not np.all(np.isfinite(errors_all)) or (gap.size and float(gap.max()) > WRITE_TOLERANCE_PX):
        channels.restore(cam, saved)
        context.view_layer.update()
        worst = float(np.max(np.where(np.isfinite(gap), gap, np.inf))) if gap.size else math.inf
        why = []
        if any(c.enabled and c.influence > 0.0 for c in cam.constraints):
            why.append("its constraints change it")
        raise Refusal(
            "written_differs",
            f"Camera '{cam.name}' as written into Blender misses the pins by {_px(worst)} more than the solve"
            f"{' (' + ', '.join(why) + ')' if why else ''}: the camera is unchanged. Disable what moves it, or "
            "lock what it sets",
        )
    return errors


def solve_camera(context, *, keyframe: bool, initialize: bool = False) -> Outcome:
    """Solve the scene's active camera at the current frame so its enabled pins land on their
    targets; on any failure the scene is left exactly as it was. initialize: start from the pins
    alone (core.initialize), not from the camera as it is."""
    try:
        setup = solve_setup.build(context, keyframe=keyframe)
    except Refusal as e:
        return Outcome.refused(e)
    cam, settings = setup.cam, setup.settings
    try:
        sol = setup.solve(initialize=initialize, robust=settings.robust, threshold=settings.outlier_threshold)
    except ValueError as e:
        return Outcome.error(f"Cannot solve: {e}", "cannot_solve")
    failed = failure(setup, sol)
    if failed is not None:
        return failed
    saved = channels.snapshot(cam)
    try:
        errors = write_checked(context, setup, sol, saved)
    except Refusal as e:
        if e.code == "out_of_range":
            worst = worst_pins(setup, sol.errors, line_errors=_line_errors(setup, sol))
            return Outcome.error(f"{e.message}. The pins with the largest errors: {worst}", e.code)
        return Outcome.refused(e)
    if keyframe:
        keyframes.key_camera(cam, setup.scene.frame_current, setup.paths)
    inliers = sol.inliers if sol.inliers is not None else np.ones(len(setup.pins), bool)
    set_pin_errors(setup, errors, inliers)
    used = inliers & (setup.weights > 0.0)
    counted = errors[used]
    lines, n_lines, line_outliers, shown_line_errors = setup.line_arrays, 0, [], None
    if lines is not None and len(lines):
        line_errors = measure_written_lines(setup)
        line_inliers = lines.inliers(sol)
        line_pins.set_errors(setup.lines, line_errors, line_inliers)
        on = line_inliers & (lines.weights() > 0.0)
        n_lines = int(np.count_nonzero(on))
        counted = np.concatenate([counted, line_errors[on]])
        line_outliers = [setup.lines.label(int(k)) for k in np.flatnonzero(~line_inliers)]
        shown_line_errors = np.where(on, line_errors, 0.0)
    rms = float(np.sqrt(np.mean(counted**2))) if counted.size else 0.0
    record(settings, sol, setup.intr, rms)
    outliers = [setup.pins.label(int(k)) for k in np.flatnonzero(~inliers)] + line_outliers
    keyed = ", keyed" if keyframe else ""
    start_note = " (started from the pins alone)" if sol.start == "initialize" else ""
    n_used = int(np.count_nonzero(used))
    over = " and ".join([f"{n_used} pin{'s' * (n_used != 1)}"] * bool(n_used or not n_lines)
                        + [f"{n_lines} line{'s' * (n_lines != 1)}"] * bool(n_lines))  # never "0 pins and 3 lines"
    figures = f"rms {numbers.pixels(rms)} over {over}, {sol.iterations} iteration{'s' * (sol.iterations != 1)}{keyed}"
    level = "INFO"
    if rms > POOR_FIT_PX:
        message = (
            f"The pins cannot all be matched: '{cam.name}' is at the best fit{start_note}, {figures}; "
            f"largest errors: {worst_pins(setup, np.where(used, errors, 0.0), line_errors=shown_line_errors)}. "
            "Check those pins' targets and points"
        )
        level = "WARNING"
    else:
        message = f"Solved '{cam.name}'{start_note}: {figures}"
    if outliers:
        message += outliers_text(outliers)
        level = "WARNING"
    elif sol.warnings:
        message += f"; {sol.warnings[0].message}"
        level = "WARNING"
    if cam.data.users > 1 and (setup.solved.focal or setup.solved.shift):
        message += f"; its camera data '{cam.data.name}' is shared, so {cam.data.users - 1} other object(s) changed too"
        level = "WARNING"
    settings.last_message = message
    return Outcome(True, message, level, "poor_fit" if rms > POOR_FIT_PX else "")


def outliers_text(labels, shown=6) -> str:
    """'; 2 outlier pins left out: Pin 'a', Pin 'b'' for the report (the first `shown` named)."""
    n = len(labels)
    more = " …" if n > shown else ""
    return f"; {n} outlier pin{'s' * (n != 1)} left out: {', '.join(labels[:shown])}{more}"


def set_pin_errors(setup, errors, inliers) -> None:
    """Each pin's error and outlier flag after a solve; pins that did not take part are cleared."""
    collection = setup.pins.collection
    n = len(collection)
    err = pins.column(collection, "error")
    outlier = np.zeros(n, dtype=bool)
    err[setup.pins.rows] = errors
    outlier[setup.pins.rows] = ~np.asarray(inliers, dtype=bool)
    collection.foreach_set("error", np.where(np.isfinite(err), err, -1.0))
    collection.foreach_set("is_outlier", outlier)


# The panel's warnings, computed once per change of the scene (handlers bump the generation).
_generation = [0]
_preview_cache: dict = {}


@persistent
def invalidate_preview(*_args) -> None:
    _generation[0] += 1


def preview_warnings(context, cam) -> list[str]:
    """Sentences for what the enabled pins cannot determine, before solving (or what stops a solve),
    recomputed only after the scene changed (a pin, a target, the camera, the frame)."""
    key = _preview_key(context.scene, cam)
    hit = _preview_cache.get(cam.name_full)
    if hit is not None and hit[0] == key:
        return list(hit[1])
    notes = _preview(context, cam)
    _preview_cache[cam.name_full] = (key, tuple(notes))
    return notes


def _preview_key(scene, cam) -> tuple:
    """What the warnings depend on, cheaply: the scene's updates (geometry, transforms, undo, frame)
    and changes of the pins' and settings' values (their update callbacks bump the generation), and
    the camera's own values, which a script may set without an update."""
    data, render = cam.data, scene.render
    return (
        _generation[0], scene.name_full, scene.frame_current, scene.tool_settings.use_keyframe_insert_auto,
        len(cam.tltc.pins), len(cam.tltc.lines), tuple(map(tuple, cam.matrix_world)), data.type, data.lens,
        data.ortho_scale,
        data.shift_x, data.shift_y, data.sensor_width, data.sensor_height, data.sensor_fit, render.resolution_x,
        render.resolution_y, render.resolution_percentage, render.pixel_aspect_x, render.pixel_aspect_y,
        plate.key(cam),
    )  # fmt: skip


def _preview(context, cam) -> list[str]:
    if context.scene.camera != cam:
        return []
    try:
        setup = solve_setup.build(
            context, keyframe=context.scene.tool_settings.use_keyframe_insert_auto, sync=False
        )
    except Refusal as e:
        return [e.message]
    options = setup.solved.core_options()
    lines = setup.line_arrays
    if lines is not None and len(lines):
        found = _diagnose_lines(setup, options)
    else:
        found = core.diagnose(
            setup.points,
            setup.targets,
            setup.start,
            weights=setup.weights,
            lock=options["lock"],
            solve_principal_point=options["solve_principal_point"],
        )
    return [w.message[0].upper() + w.message[1:] for w in found]


def _diagnose_lines(setup, options) -> list:
    """core's warnings for a pin set with lines (what lines can and cannot determine: parallel_lines,
    position_unconstrained, focal_undetermined, ...), before solving: core.diagnose with the lines."""
    try:
        return core.diagnose(
            setup.points, setup.targets, setup.start, weights=setup.weights, lock=options["lock"],
            solve_principal_point=options["solve_principal_point"], **setup.line_arrays.options(),
        )  # fmt: skip
    except ValueError as e:
        return [core.Warning("cannot_solve", f"cannot solve: {e}")]


def record(settings, sol, intr, rms=None) -> None:
    """The solve's figures on cam.tltc for the panel: rms, iterations, start, sigmas, warnings."""
    settings.last_rms = sol.rms if rms is None else rms
    settings.last_iterations = sol.iterations
    settings.last_message = sol.message
    settings.last_start = sol.start
    sigma = sol.sigma
    lens_sigma = (getattr(sigma, "distortion", None) or {}) if sigma is not None else {}
    settings.last_sigma_distortion = (lens_sigma.get("k1", -1.0), lens_sigma.get("k2", -1.0))
    if sigma is None:
        settings.last_sigma_lens = settings.last_sigma_location = settings.last_sigma_rotation = -1.0
    else:
        settings.last_sigma_lens = intr.focal_sigma_to_blender(sigma.focal, sol.camera.focal)
        settings.last_sigma_location = float(np.sqrt(np.sum(sigma.position**2)))
        settings.last_sigma_rotation = sigma.rotation
    priors = sol.problem.priors if sol.problem is not None else {}
    deviation = core_priors.deviations(priors, sol.camera) if priors else {}
    settings.last_prior_deviation = (deviation.get("focal", 0.0), deviation.get("roll", 0.0))
    record_warnings(settings, sol.warnings)


def record_warnings(settings, warnings) -> None:
    """A solve's warnings (code, message) on cam.tltc.warnings, in place of the last solve's."""
    settings.warnings.clear()
    for w in warnings:
        item = settings.warnings.add()
        item.code, item.message = w.code, w.message


def record_joint(settings, sol, intr) -> None:
    """The figures on cam.tltc of a joint solve (core.ViewsSolution) that describe it as a whole:
    the shared focal length's and lens's sigmas, its warnings; no start and no pose sigmas."""
    settings.last_start = ""
    sigma = sol.sigma or {}
    settings.last_sigma_lens = (intr.focal_sigma_to_blender(sigma["focal"], sol.cameras[0].focal)
                                if "focal" in sigma else -1.0)  # fmt: skip
    settings.last_sigma_location = settings.last_sigma_rotation = -1.0
    lens_sigma = sigma.get("distortion") or {}
    settings.last_sigma_distortion = (lens_sigma.get("k1", -1.0), lens_sigma.get("k2", -1.0))
    record_warnings(settings, sol.warnings)
