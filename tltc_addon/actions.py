"""What the operators do, as functions that return an outcome; operators only report it."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import bmesh
import numpy as np

from .. import core
from ..core import priors as core_priors
from ..core import uncertainty as core_uncertainty
from ..core.diagnostics import PRIOR_DISAGREES
from . import (
    bridge,
    changes,
    channels,
    keyframes,
    line_pins,
    modes,
    numbers,
    pins,
    plate,
    refusals,
    solve_setup,
    verify,
)
from .refusals import Refusal

# A fit whose rms is above this many pixels is reported as a poor fit, not a success: pins placed
# by hand or tracked sit within a pixel or two of where they belong, so 3 px is past their noise.
# Pixels of the photo itself, at 100%; on a photo whose long side is below POOR_FIT_SIDE pixels,
# its share of that side (a pin placed to a pixel there is a larger part of the frame).
POOR_FIT_PX = 3.0
POOR_FIT_SIDE = 1000.0
# The camera as written (through Blender's float32 matrices and properties) may miss the pins by
# this much more than the solve did before it counts as a different camera (verify.py checks it).
WRITE_TOLERANCE_PX = verify.TOLERANCE_PX
WORST_SHOWN = 3
# A robust solve with the focal length held that leaves out at least this share of the pins asks
# whether the held lens is the cause (held_lens_note).
HELD_LENS_SHARE = 0.25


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
    try:  # a target set through a stale overscan would be off the plate's frame
        refusals.check_overscan(cam, solve_setup.render_of(scene, cam))
    except Refusal as e:
        return Outcome.refused(e)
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
        view = plate.view_of(scene, cam, world)  # the plate's frame, under overscan
        if view[2] <= 0.0:
            skipped_behind += 1
            continue
        pin = collection.add()
        pin.name = obj.name if index < 0 else f"{obj.name}:{index}"
        pin.object = obj
        pin.vertex = index
        target = (view[0], view[1])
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


def poor_fit_limit(scene, cam) -> float:
    """The rms, in render pixels (what solves measure), above which a fit is poor: POOR_FIT_PX in
    the photo's own pixels at 100% (its matched size, cam.tltc.photo_resolution, else the render's
    at 100%), times long side / POOR_FIT_SIDE below a long side of POOR_FIT_SIDE pixels."""
    r = scene.render
    rendered = max(r.resolution_x, r.resolution_y) * r.resolution_percentage / 100.0
    photo = tuple(cam.tltc.photo_resolution)
    full = float(max(photo) if min(photo) > 0 else max(r.resolution_x, r.resolution_y))
    return POOR_FIT_PX * min(1.0, full / POOR_FIT_SIDE) * rendered / full


def poor_fit(rms, scene, cam) -> bool:
    """Is a fit leaving `rms` render pixels poor (poor_fit_limit)?"""
    return rms > poor_fit_limit(scene, cam)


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
    return f"The solve went astray ({what}): {unchanged(setup)}{tail}, or start the camera nearer the shot"


def failure(setup, sol) -> Outcome | None:
    """An error outcome for a solution that must not be written (no convergence, a degenerate
    optimum, points behind the camera), naming the pins that disagree most; None when it may be."""
    if sol.degenerate is not None:
        return Outcome.error(astray(setup, sol.degenerate), sol.degenerate.code)
    if not sol.converged or sol.behind:
        return Outcome.error(
            f"The solve did not converge ({sol.message}; rms {numbers.pixels(sol.rms)}): {unchanged(setup)}. "
            f"Largest errors: {worst_pins(setup, sol.errors, line_errors=_line_errors(setup, sol))}. Check the pins' "
            "targets, or start the camera nearer "
            "the shot (or Solve from Nothing)",
            "not_converged",
        )
    return None


def written_camera(setup) -> core.Camera:
    """The core camera of the camera as written into Blender: its evaluated world matrix and camera
    data, and its clip's lens distortion, read back."""
    cam = setup.cam  # in the frame it is solved in (its photo's; the plate's under overscan)
    written = setup.rig.view(cam.matrix_world, setup.intrinsics_of(cam.data), setup.pose_now())
    return bridge.with_distortion(written, plate.distortion(setup.scene, cam, setup.frame_render)
                                  if setup.solved.lens else None)  # fmt: skip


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


def write_solution(setup, sol, *, keyframe: bool, frame: float) -> tuple:
    """Write a solved camera's channels (and its clip's lens, when solved), keyed at `frame` when
    asked: (verify.Written to undo it, verify.Expected to check it). Refusal, before anything
    moves, for a lens Blender cannot hold."""
    cam = setup.cam
    wanted = refusals.blender_values(cam, sol.camera, setup.intr, setup.solved)
    lens = refusals.clip_values(cam, sol.camera, setup.solved, setup.targets)
    values = setup.channel_values(sol.camera)
    values.update(wanted)
    written = verify.Written(setup, keyframe)
    channels.write(cam, values, setup.paths, setup.mover)
    if setup.solved.lens:  # the clip's tracking camera: the solved coefficients, and agreeing with the camera
        plate.write(cam.tltc.clip, lens)
        plate.agree(setup.scene, cam, setup.clip_parts)
    if keyframe:
        keyframes.key_camera(cam, frame, setup.paths, setup.mover)
    return written, verify.expected_single(setup, sol, values, frame, held=written.held())


def write_checked(context, setup, sol, *, keyframe: bool = False) -> tuple:
    """Write (and key) the solved camera at the current frame, subframe included, evaluate the
    frame again and measure every pin from scratch (verify.check_written). When Blender's camera
    misses by more than the solve (a constraint, a driver, an F-curve modifier, a pinned object
    that follows the camera), everything is put back and Refusal raised. Returns (verify.Written,
    verify.Measured)."""
    written, expected = write_solution(setup, sol, keyframe=keyframe, frame=verify.frame_now(setup.scene))
    return written, verify.check_written(context, [written], [expected])[0]


def clear_record(cam, message: str) -> None:
    """A solve that was not done (refused, failed, stopped): the camera's record says so, not the
    last success (its message is `message`; pins' and lines' errors, outlier flags, rms, sigmas and
    warnings cleared)."""
    settings = cam.tltc
    settings.last_message = message
    settings.last_rms = -1.0
    settings.last_iterations = 0
    settings.last_start = ""
    settings.last_sigma_lens = settings.last_sigma_location = settings.last_sigma_rotation = -1.0
    settings.last_sigma_distortion = (-1.0, -1.0)
    settings.last_prior_deviation = (0.0, 0.0)
    settings.warnings.clear()
    for collection in (settings.pins, settings.lines):
        n = len(collection)
        if n:
            collection.foreach_set("error", np.full(n, -1.0, dtype=np.float32))
            collection.foreach_set("is_outlier", np.zeros(n, dtype=bool))
    n = len(settings.pins)
    if n:
        settings.pins.foreach_set("outlier_frames", np.zeros(n, dtype=np.int32))
        for pin in settings.pins:
            if pin.outlier_frame_list:
                pin.outlier_frame_list = ""


def not_done(scene, outcome: Outcome, cameras=None) -> Outcome:
    """`outcome` (not ok) with the record of the cameras it concerns (default the scene's active
    camera, when it has one) cleared by clear_record."""
    if outcome.ok:
        return outcome
    if cameras is None:
        cam = scene.camera
        cameras = [cam] if cam is not None and cam.type == "CAMERA" else []
    for cam in cameras:
        clear_record(cam, outcome.message)
    return outcome


def solve_camera(context, *, keyframe: bool, initialize: bool = False) -> Outcome:
    """Solve the scene's active camera at the current frame so its enabled pins land on their
    targets; on any failure the scene is left exactly as it was (the camera's record of the last
    solve says what failed). initialize: start from the pins alone (core.initialize), not from the
    camera as it is."""
    scene = context.scene
    cam = scene.camera
    if cam is not None and cam.type == "CAMERA" and cam.tltc.solve_for == modes.BOTH:
        return not_done(scene, Outcome.error(  # solves.solve takes Both (tltc_addon.both)
            "Solve For Both solves the camera and its tracked object together: solve with bpy.ops.tltc.solve", "both"))
    try:
        setup = solve_setup.build(context, keyframe=keyframe)
    except Refusal as e:
        return not_done(scene, Outcome.refused(e))
    cam, settings = setup.cam, setup.settings
    hint = pins.renumber_suspects(setup.pins)  # said where the pins do not fit: a cause the solve cannot see
    try:
        sol = setup.solve(initialize=initialize, robust=settings.robust, threshold=settings.outlier_threshold)
    except ValueError as e:
        return not_done(scene, _hinted(Outcome.error(f"Cannot solve: {e}", "cannot_solve"), hint))
    failed = failure(setup, sol)
    if failed is not None:
        return not_done(scene, _hinted(failed, hint))
    try:
        written, measured = write_checked(context, setup, sol, keyframe=keyframe)
    except Refusal as e:
        if e.code == "out_of_range":
            worst = worst_pins(setup, sol.errors, line_errors=_line_errors(setup, sol))
            failed = Outcome.error(f"{e.message}. The pins with the largest errors: {worst}", e.code)
            return not_done(scene, _hinted(failed, hint))
        return not_done(scene, Outcome.refused(e))
    errors = measured.errors
    inliers = sol.inliers if sol.inliers is not None else np.ones(len(setup.pins), bool)
    set_pin_errors(setup, errors, inliers)
    used = inliers & (setup.weights > 0.0)
    counted = errors[used]
    lines, n_lines, line_outliers, shown_line_errors = setup.line_arrays, 0, [], None
    if lines is not None and len(lines):
        line_errors = measured.line_errors if len(measured.line_errors) else measure_written_lines(setup)
        line_inliers = lines.inliers(sol)
        line_pins.set_errors(setup.lines, line_errors, line_inliers)
        on = line_inliers & (lines.weights() > 0.0)
        n_lines = int(np.count_nonzero(on))
        counted = np.concatenate([counted, line_errors[on]])
        line_outliers = [setup.lines.label(int(k)) for k in np.flatnonzero(~line_inliers)]
        shown_line_errors = np.where(on, line_errors, 0.0)
    rms = float(np.sqrt(np.mean(counted**2))) if counted.size else 0.0
    record(settings, sol, setup.intr, rms, setup.rig.moves_object)
    outliers = [setup.pins.label(int(k)) for k in np.flatnonzero(~inliers)]
    keyed = ", keyed" if keyframe else ""
    start_note = " (started from the pins alone)" if sol.start == "initialize" else ""
    n_used = int(np.count_nonzero(used))
    over = " and ".join([f"{n_used} pin{'s' * (n_used != 1)}"] * bool(n_used or not n_lines)
                        + [f"{n_lines} line{'s' * (n_lines != 1)}"] * bool(n_lines))  # never "0 pins and 3 lines"
    figures = f"rms {numbers.pixels(rms)} over {over}, {sol.iterations} iteration{'s' * (sol.iterations != 1)}{keyed}"
    level = "INFO"
    poor = poor_fit(rms, setup.scene, cam)
    if poor:
        message = (
            f"The pins cannot all be matched: '{cam.name}' is at the best fit{start_note}, {figures}; "
            f"largest errors: {worst_pins(setup, np.where(used, errors, 0.0), line_errors=shown_line_errors)}. "
            "Check those pins' targets and points"
        )
        level = "WARNING"
    else:
        message = f"Solved {solved_name(setup)}{start_note}: {figures}"
    if setup.left_out:
        message += f"; {left_out_text(setup)}"
    if setup.from_clip_note:
        message += f"; {setup.from_clip_note}"
    code = "poor_fit" if poor else ""
    held = held_lens_note(setup, sol)
    if held:
        message = f"The held focal length is the likely cause of the outliers: {held}. " + message
        record_warnings(settings, (*sol.warnings, core.Warning("held_lens", held)))
        code = code or "held_lens"
    if outliers or line_outliers:
        message += outliers_text(outliers, line_outliers)
        level = "WARNING"
    if hint and (poor or outliers):
        message += f"; {hint}"
    elif sol.warnings:
        lens = setup.intr.focal_to_blender(sol.camera.focal)
        message += f"; {warning_text(settings, sol.warnings[0], lens, pins_alone_lens(sol, setup.intr))}"
        level = "WARNING"
    shared = shared_data_note(setup)
    if shared:
        message += f"; {shared}"
        level = "WARNING"
    if written.unkeyed:  # shown now, put back by the next frame change
        message += "; " + verify.not_stored_text(setup.mover, written.unkeyed)
        level, code = "WARNING", code or "not_keyed"
    moved = verify.store_inputs([written], verify.frame_now(setup.scene))
    if moved:
        message += "; " + moved
        level, code = "WARNING", code or "targets_not_keyed"
    settings.last_message = message
    return Outcome(True, message, level, code)


def unchanged(setup) -> str:
    """'the camera is unchanged', or for a tracked object's solve "'Head' is unchanged" (issue 21)."""
    return "the camera is unchanged" if setup.mover == setup.cam else f"'{setup.mover.name}' is unchanged"


def solved_name(setup) -> str:
    """"'Camera'", or for a tracked object's solve "'Head' (seen by camera 'Camera')"."""
    if setup.mover == setup.cam:
        return f"'{setup.cam.name}'"
    return f"'{setup.mover.name}' (seen by camera '{setup.cam.name}')"


def left_out_text(setup) -> str:
    """'3 pins not on 'Head' left out' for a tracked object's solve."""
    n = setup.left_out
    return (f"{n} pin{'s' * (n != 1)} or line{'s' * (n != 1)} not on '{setup.mover.name}' or its children "
            "left out")  # fmt: skip


def _hinted(outcome: Outcome, hint: str) -> Outcome:
    """outcome with `hint` (pins.renumber_suspects) added to its message, when there is one."""
    if hint:
        outcome.message = f"{outcome.message}; {hint}"
    return outcome


def shared_data_note(setup) -> str:
    """'its camera data 'x' is shared, so 2 other object(s) changed too' when the lens or shift
    solved lives on camera data other objects use, else ''."""
    cam = setup.cam
    if cam.data.users > 1 and (setup.solved.focal or setup.solved.shift):
        return f"its camera data '{cam.data.name}' is shared, so {cam.data.users - 1} other object(s) changed too"
    return ""


def held_lens_note(setup, sol) -> str:
    """For a robust solve with the focal length held (not solved, or a focal prior of sigma 0)
    that left out many pins (HELD_LENS_SHARE of them): when the same solve with the focal length
    free keeps at least half of them, the sentence saying so (the held lens is then the likely
    cause, not the pins); else ''."""
    if sol.inliers is None or "focal" not in setup.solved.lock or setup.intr.orthographic:
        return ""
    used = setup.weights > 0.0
    n, out = int(np.count_nonzero(used)), int(np.count_nonzero(used & ~sol.inliers))
    if out < max(2, HELD_LENS_SHARE * n):
        return ""
    free = dataclasses.replace(setup, solved=dataclasses.replace(setup.solved, focal=True, hold_focal=False))
    try:
        trial = free.solve(robust=True, threshold=setup.settings.outlier_threshold)
    except ValueError:
        return ""
    if failure(setup, trial) is not None or trial.inliers is None:
        return ""
    out_free = int(np.count_nonzero(used & ~trial.inliers))
    if 2 * out_free > out:
        return ""
    held, lens = (setup.intr.focal_to_blender(c.focal) for c in (setup.start, trial.camera))
    return (f"{out} of {n} pins were left out with the focal length held at {held:.4g} mm, {out_free} with it free "
            f"(at {lens:.4g} mm); solve the focal length (Solve > Focal Length), or check the one held")  # fmt: skip


def outliers_text(labels, line_labels=(), shown=6) -> str:
    """'; 2 outlier pins and 1 outlier line left out: Pin 'a', Pin 'b', Line 'c'' for the report
    (the first `shown` named)."""
    counts = [f"{n} outlier {what}{'s' * (n != 1)}" for n, what in ((len(labels), "pin"), (len(line_labels), "line"))
              if n]  # fmt: skip
    named = [*labels, *line_labels]
    more = " …" if len(named) > shown else ""
    return f"; {' and '.join(counts)} left out: {', '.join(named[:shown])}{more}"


def set_pin_errors(setup, errors, inliers) -> None:
    """Each pin's error and outlier flag after a solve; pins that did not take part are cleared."""
    set_parts_pin_errors([setup], [errors], [inliers])


def set_parts_pin_errors(setups, errors, inliers) -> None:
    """set_pin_errors for set-ups of one camera's pins solved together (Solve For Both's two parts), in
    one write: each part's pins their errors and flags, the pins of none cleared."""
    collection = setups[0].pins.collection
    err = pins.column(collection, "error")
    outlier = np.zeros(len(collection), dtype=bool)
    for setup, e, inl in zip(setups, errors, inliers, strict=True):
        err[setup.pins.rows] = e
        outlier[setup.pins.rows] = ~np.asarray(inl, dtype=bool)
    collection.foreach_set("error", np.where(np.isfinite(err), err, -1.0))
    collection.foreach_set("is_outlier", outlier)


# The panel's warnings, computed once per change of the scene (changes.generation).
_preview_cache: dict = {}


def preview_warnings(context, cam) -> list[str]:
    """Sentences for what the enabled pins cannot determine, before solving (or what stops a solve),
    recomputed only after the scene changed (a pin, a target, the camera, the frame)."""
    key = preview_key(context.scene, cam)
    hit = _preview_cache.get(cam.name_full)
    if hit is not None and hit[0] == key:
        return list(hit[1])
    notes = _preview(context, cam)
    _preview_cache[cam.name_full] = (key, tuple(notes))
    return notes


_panel_cache: dict = {}


def panel_cached(context, cam, what: str, compute):
    """compute() for the panel, recomputed only after the scene changed (preview_warnings' key):
    what the panel shows that reads every pin (the Lens on Auto: panel.auto_lens)."""
    key = preview_key(context.scene, cam)
    slot = (cam.name_full, what)
    hit = _panel_cache.get(slot)
    if hit is not None and hit[0] == key:
        return hit[1]
    value = compute()
    _panel_cache[slot] = (key, value)
    return value


def preview_key(scene, cam) -> tuple:
    """What the warnings depend on, cheaply: the scene's updates (geometry, transforms, undo, frame)
    and changes of the pins' and settings' values (their update callbacks count in changes), and
    the camera's own values, which a script may set without an update."""
    data, render = cam.data, scene.render
    return (
        changes.generation(), scene.name_full, scene.frame_current, scene.tool_settings.use_keyframe_insert_auto,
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
    notes = [w.message[0].upper() + w.message[1:] for w in found]
    unkeyed = [] if setup.keyframe else verify.animated(cam, setup.paths, setup.mover)
    if unkeyed:  # auto-keying is off: what a solve writes there lasts until the next frame change
        notes.append("Auto-keying is off, so a solve is " + verify.not_stored_text(setup.mover, unkeyed))
    return notes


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


def record(settings, sol, intr, rms=None, origin=False) -> None:
    """The solve's figures on cam.tltc for the panel: rms, iterations, start, sigmas, warnings. origin:
    the view was solved in a tracked object's frame (issue 21): the location's sigma is the object's
    position as the held camera sees it, not the view's centre."""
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
        if origin and sol.problem is not None and not sol.problem.lined:
            found = core_uncertainty.origin_sigma(sol.camera, sol.problem)
            settings.last_sigma_location = -1.0 if found is None else found
        settings.last_sigma_rotation = sigma.rotation
    priors = sol.problem.priors if sol.problem is not None else {}
    deviation = core_priors.deviations(priors, sol.camera) if priors else {}
    settings.last_prior_deviation = (deviation.get("focal", 0.0), deviation.get("roll", 0.0))
    record_warnings(settings, sol.warnings, intr.focal_to_blender(sol.camera.focal), pins_alone_lens(sol, intr))


def warning_text(settings, warning, lens=None, alone=None) -> str:
    """A core warning's sentence in the camera's units: a focal length prior is cam.tltc's, in mm
    (core has it in pixels); `lens`: the solved lens (mm), when one camera was solved; `alone`:
    (lens, sigma) in mm that the pins alone say (pins_alone_lens), when known."""
    if warning.code == PRIOR_DISAGREES["focal"] and settings.use_focal_prior:
        prior = f"{settings.focal_prior:.4g} ± {settings.focal_prior_sigma:g} mm"
        where = f" in {len(warning.pins)} view(s)" if warning.pins else ""
        if alone is not None and not warning.pins:
            at = f": the pins alone put the focal length at {alone[0]:.4g} ± {plain(alone[1])} mm"
            if lens is not None:
                at += f", and the prior holds the solve at {lens:.4g} mm"
        else:
            at = f": they pull it to {lens:.4g} mm" if lens is not None and not warning.pins else ""
        return f"the pins disagree with the focal length prior ({prior}){where}{at}; check the prior, or the pins"
    return warning.message


def plain(x: float, digits: int = 2) -> str:
    """x to `digits` significant digits without scientific notation (0.000022, 1.5, 4100)."""
    if not math.isfinite(x) or x == 0.0:
        return f"{x:g}"
    decimals = max(0, digits - 1 - int(math.floor(math.log10(abs(x)))))
    return f"{round(x, decimals):.{min(decimals, 9)}f}"


def pins_alone_lens(sol, intr):
    """(lens, sigma) in mm of what a solve's pins alone say of the focal length (core's
    Solution.pins_alone, in pixels), or None."""
    alone = (getattr(sol, "pins_alone", None) or {}).get("focal")
    if alone is None:
        return None
    return intr.focal_to_blender(alone[0]), intr.focal_sigma_to_blender(alone[1], alone[0])


def record_warnings(settings, warnings, lens=None, alone=None) -> None:
    """A solve's warnings (code, message) on cam.tltc.warnings, in place of the last solve's."""
    settings.warnings.clear()
    for w in warnings:
        item = settings.warnings.add()
        item.code, item.message = w.code, warning_text(settings, w, lens, alone)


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
