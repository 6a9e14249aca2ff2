"""tltc.drag: grab a pin in the camera view and drag it; the camera follows on every mouse move."""

from __future__ import annotations

import dataclasses
import functools
import math

import bpy
import numpy as np

from .. import core
from . import (
    actions,
    bridge,
    channels,
    drag_state,
    draw,
    keyframes,
    line_actions,
    line_pins,
    line_view,
    lock_view,
    loupe,
    modes,
    numbers,
    pins,
    plate,
    refusals,
    reports,
    solve_setup,
    undo,
    verify,
    viewport,
)
from .refusals import Refusal

DRAGGED_WEIGHT = 100.0  # the dragged pin counts this much more, so it stays under the mouse
# A drag changes the focal length only where the pins determine it: its standard deviation at 1 px of
# pin noise under this fraction of its value. Else pins at nearly one depth cannot tell a longer lens
# from a farther camera, and a small drag would throw both far off (the drag is a minimal change).
FOCAL_DETERMINED = 0.01
FOCAL_HELD = "focal held: the pins cannot tell focal from distance well enough"
LENS_HELD = "lens held: the pins left out of this drag would move with it"


class DragSession:
    """A drag's state in the scene: the solve set up once at the start (the scene does not change
    while dragging), the camera of the last mouse move (each solve starts from it), and the exact
    values to restore on cancel."""

    def __init__(self, context, pin, end=None):
        """pin: the pin dragged, or with `end` (0 its start, 1 its end) a line of cam.tltc.lines."""
        cam = refusals.active_camera(context.scene)
        settings = cam.tltc
        collection = settings.pins
        rows = pins.enabled_rows(collection)
        part = None  # Solve For Both (issue 21): a pin on the tracked object moves it, any other the camera
        if settings.solve_for == modes.BOTH and end is None and settings.tracked_object is not None:
            part = modes.OBJECT if pins.moves_with(pin.object, settings.tracked_object) else modes.CAMERA
        self.setup = solve_setup.build(
            context, keyframe=context.scene.tool_settings.use_keyframe_insert_auto, rows=rows, part=part
        )
        self.other = None  # Both: the other part's pins, measured again once the drag is kept
        if part is not None:
            try:
                self.other = solve_setup.build(context, keyframe=False, rows=rows, sync=False,
                                               part=modes.CAMERA if part == modes.OBJECT else modes.OBJECT)  # fmt: skip
            except Refusal:
                pass
        self.end = end
        self.line_index = None
        if end is None:
            index = list(collection).index(pin)
            where = np.flatnonzero(self.setup.pins.rows == index)
            if len(where) == 0 and index in rows:  # not on the tracked object (issue 21)
                raise Refusal(
                    "pin_not_on_object",
                    f"{pins.label(pin, index)} is not on '{self.setup.mover.name}', which Solve For Object moves: "
                    "drag a pin on it, or set Solve For to Camera",
                )
            if len(where) == 0:
                raise Refusal(
                    "pin_disabled", f"{pins.label(pin, index)} is disabled or has no weight: enable it to drag it"
                )
            self.index = int(where[0])
        else:
            index = list(settings.lines).index(pin)
            where = np.flatnonzero(self.setup.lines.rows == index)
            if len(where) == 0:
                raise Refusal(
                    "line_disabled",
                    f"{line_pins.label(pin, index)} is disabled or has no weight: enable it to drag it",
                )
            self.index, self.line_index = None, int(where[0])
        self.scene, self.cam, self.pin = context.scene, cam, pin
        self.camera = self.setup.start
        # Pins the last robust solve left out stay out, unless it is the one being dragged.
        outlier = self.setup.pins.column("is_outlier", dtype=bool)
        if self.index is not None:
            outlier[self.index] = False
        self.weights = np.where(outlier, 0.0, self.setup.weights)
        self.lines = self.setup.line_arrays
        line_w = None
        if len(self.lines):  # lines too: outliers stay out, the dragged one counts more
            line_out = self.setup.lines.column("is_outlier", dtype=bool)
            if self.line_index is not None:
                line_out[self.line_index] = False
            line_w = np.where(line_out, 0.0, self.lines.weights())
            self.lines = self.lines.with_weights(line_w)
        self.solving, self.focal_held = self.setup.solved, focal_loose(self.setup, self.weights, self.lines)
        self.held_why = FOCAL_HELD if self.focal_held else ""  # the header's note
        if self.focal_held:  # the lens stays as it is; Solve Camera still solves it
            self.solving = dataclasses.replace(self.setup.solved, hold_focal=True)
        solved = self.setup.solved
        if (self.setup.left_out or self.other is not None) and (solved.focal or solved.shift):
            # issue 21: the lens is the camera's, and pins left out of this drag (off the tracked object, or
            # the other part of Both) would move with it
            self.focal_held, self.held_why = True, LENS_HELD
            self.solving = dataclasses.replace(self.solving, hold_focal=True, shift=False)
        if self.index is not None:
            self.weights[self.index] *= DRAGGED_WEIGHT
        if line_w is not None and self.line_index is not None:
            line_w = line_w.copy()
            line_w[self.line_index] *= DRAGGED_WEIGHT
            self.lines = self.lines.with_weights(line_w)
        self.targets = self.setup.targets.copy()
        # The overlay shows the pins undistorted when the background shows the clip so: the mouse
        # is then on the undistorted plate, and a target is put back through the lens.
        self.undistorted = self.setup.distortion is not None and plate.shows_undistorted(context.scene, cam)
        self.saved = channels.snapshot(cam, self.setup.mover)
        self.saved_target = tuple(pin.target) if end is None else tuple(pin.end if end else pin.start)
        self.saved_errors = pins.column(collection, "error")
        self.saved_line_errors = pins.column(settings.lines, "error") if len(settings.lines) else np.zeros(0)
        self.rms = float("nan")
        self.solution = None
        self.solved = None  # (targets, lines, channel values) of the last solve written

    @property
    def name(self) -> str:
        return self.pin.name

    def grabbed(self) -> tuple:
        """Where the dragged pin's target (or line's end) is now, in frame coordinates on the plate."""
        if self.end is None:
            return tuple(self.pin.target)
        return tuple(self.pin.end if self.end else self.pin.start)

    def to_display(self, target_frame) -> tuple:
        """A target (camera-frame coordinates on the plate as it is) where the overlay draws it."""
        if not self.undistorted:
            return tuple(target_frame)
        try:
            xy = bridge.frame_through_lens(self.setup.intr, self.camera, target_frame, undistort=True)
        except ValueError:
            return tuple(target_frame)
        return tuple(float(c) for c in xy[0])

    def from_display(self, display_frame) -> tuple:
        """The target on the plate as it is for a point of the overlay (the inverse of to_display)."""
        if not self.undistorted:
            return tuple(display_frame)
        try:
            xy = bridge.frame_through_lens(self.setup.intr, self.camera, display_frame)
        except ValueError:  # past where the lens folds: the target stays where the mouse is
            return tuple(display_frame)
        return tuple(float(c) for c in xy[0])

    def move_to(self, target_frame) -> core.Solution:
        """Put the dragged pin's target at target_frame (camera-frame coordinates) and re-solve from
        the last camera. A solve that fails leaves the camera where it was."""
        setup = self.setup
        if self.end is None:
            self.pin.target = target_frame
            self.targets[self.index] = bridge.frame_to_pixels(setup.intr, target_frame)[0]
        else:
            line = self.pin
            if self.end:
                line.end = target_frame
            else:
                line.start = target_frame
            px = bridge.frame_to_pixels(setup.intr, [tuple(line.start), tuple(line.end)])
            if np.hypot(*(px[1] - px[0])) < 1e-6:  # both ends on one spot: no line, no solve
                return None
            self.lines = self.lines.with_segment(self.line_index, px)
        sol = setup.solve(
            targets=self.targets,
            start=self.camera,
            weights=self.weights,
            lines=self.lines,
            solved=self.solving,  # the focal held where the pins cannot determine it
            restart=False,  # a drag moves on from the last camera: never jump to a fresh start
            max_iterations=30,
        )
        finite = math.isfinite(sol.rms) and np.all(np.isfinite(sol.residuals))
        if sol.behind or sol.degenerate is not None or not finite:
            return sol  # stay at the last camera
        try:
            wanted = refusals.blender_values(self.cam, sol.camera, setup.intr, setup.solved)
            lens = refusals.clip_values(self.cam, sol.camera, setup.solved, self.targets)
        except Refusal:
            return sol  # the pins ask for a lens Blender cannot hold: stay at the last camera
        values = setup.channel_values(sol.camera)
        values.update(wanted)
        channels.write(self.cam, values, setup.paths, setup.mover)
        if lens:
            plate.write(self.cam.tltc.clip, lens)
        self.camera = sol.camera
        self.solved = (self.targets.copy(), self.lines, values)
        errors = sol.errors
        setup.pins.collection.foreach_set("error", _errors_with(self.saved_errors, setup.pins.rows, errors))
        counted = errors
        if len(self.lines):
            line_errors = self.lines.errors(sol)
            setup.lines.collection.foreach_set(
                "error", _errors_with(self.saved_line_errors, setup.lines.rows, line_errors)
            )
            counted = np.concatenate([errors, line_errors])
        self.rms = float(np.sqrt(np.mean(counted**2))) if counted.size else 0.0
        self.solution = sol
        return sol

    def confirm(self, context, keyframe: bool) -> actions.Outcome:
        """Keep the camera, keyed when asked, once measured as Blender evaluates it (verify): its
        errors recorded. When Blender's camera misses by more than the solve (a pinned object that
        follows the camera, an F-curve modifier on a key), everything is put back as cancel() does
        and the outcome is refused."""
        self.pin.is_outlier = False  # placed by hand now
        setup, cam = self.setup, self.cam
        frame = verify.frame_now(self.scene)
        if self.solution is None:  # the camera did not move
            if keyframe:
                keyframes.key_camera(cam, frame, setup.paths, setup.mover)
            return actions.Outcome(True, f"'{cam.name}' unchanged")
        if setup.solved.lens:
            plate.agree(self.scene, cam, setup.clip_parts)
        targets, lines, values = self.solved
        written = verify.Written(setup, keyframe, saved=self.saved)
        if keyframe:
            keyframes.key_camera(cam, frame, setup.paths, setup.mover)
        expected = verify.expected_single(setup, self.solution, values, frame, targets=targets, weights=self.weights,
                                          lines=lines, held=written.held())  # fmt: skip
        try:
            measured = verify.check_written(context, [written], [expected])[0]
        except Refusal as e:
            self.cancel()
            return actions.not_done(self.scene, actions.Outcome.refused(e), [cam])
        errors = measured.errors_for(self.targets)  # the dragged pin's target as it is now
        saved = self.saved_errors
        if self.other is not None:  # Both: the other part's pins, where they are now (they did not take part)
            saved = _errors_with(saved, self.other.pins.rows, actions.measure_written(self.other))
        setup.pins.collection.foreach_set("error", _errors_with(saved, setup.pins.rows, errors))
        counted = errors
        if len(self.lines):
            line_errors = measured.line_errors if len(measured.line_errors) else actions.measure_written_lines(
                setup, self.lines)  # fmt: skip
            setup.lines.collection.foreach_set(
                "error", _errors_with(self.saved_line_errors, setup.lines.rows, line_errors)
            )
            counted = np.concatenate([errors, line_errors])
        self.rms = float(np.sqrt(np.mean(counted**2))) if counted.size else 0.0
        # unweighted: the dragged pin as one
        actions.record(cam.tltc, self.solution, setup.intr, self.rms, setup.rig.moves_object)
        message = f"Dragged '{self.name}': rms {numbers.pixels(self.rms)}" + (", keyed" if keyframe else "")
        level, code = "INFO", ""
        if written.unkeyed:  # shown now, put back by the next frame change
            message += "; " + verify.not_stored_text(setup.mover, written.unkeyed)
            level, code = "WARNING", "not_keyed"
        moved = verify.store_inputs([written], frame)  # the dragged target keyed with the camera
        if moved:
            message += "; " + moved
            level, code = "WARNING", code or "targets_not_keyed"
        if actions.poor_fit(self.rms, self.scene, cam):
            message = f"The pins cannot all be matched: {message}; largest errors: " \
                      f"{actions.worst_pins(setup, errors)}"  # fmt: skip
            level, code = "WARNING", code or "poor_fit"
        cam.tltc.last_message = message
        return actions.Outcome(True, message, level, code)

    def _set_grabbed(self, xy) -> None:
        if self.end is None:
            self.pin.target = xy
        elif self.end:
            self.pin.end = xy
        else:
            self.pin.start = xy

    def cancel(self):
        channels.restore(self.cam, self.saved, self.setup.mover)
        self._set_grabbed(self.saved_target)
        self.setup.pins.collection.foreach_set("error", self.saved_errors)
        if len(self.saved_line_errors):
            self.setup.lines.collection.foreach_set("error", self.saved_line_errors)


def focal_loose(setup, weights, lines=None) -> bool:
    """Should a drag hold the lens: the focal length solved, the pins more than fix the camera, but the
    focal's standard deviation at 1 px of pin noise (weights as they count, before the dragged pin's
    boost) not under FOCAL_DETERMINED of its value? Not with fewer equations than unknowns: the
    minimum-norm step then moves the focal as little as any change that puts the pins under the mouse
    can (no more than holding it would), and the pins land exactly. Never when the focal is all there
    is to solve."""
    solved = setup.solved
    if not solved.focal or solved.hold_focal or setup.intr.orthographic:
        return False
    if not (solved.location or solved.rotation or solved.shift or solved.distortion):
        return False
    spread = setup.focal_spread(weights=weights, lines=lines, noise=1.0)
    return spread.redundancy > 0 and not spread.sigma < FOCAL_DETERMINED * setup.start.focal


def _errors_with(saved, rows, errors) -> np.ndarray:
    out = np.array(saved, dtype=float)
    out[rows] = np.where(np.isfinite(errors), errors, -1.0)
    return out


class _SegmentPlate:
    """Where a point of the overlay is on the plate as it is: through the clip's lens when the
    background shows the clip undistorted (as a dragged target is), else as it is."""

    def __init__(self, scene, cam):
        self.intr, self.camera = plate.camera_now(scene, cam)
        self.through = self.camera.distortion is not None and plate.shows_undistorted(scene, cam)

    def to_plate(self, xy) -> tuple:
        if not self.through:
            return tuple(xy)
        try:
            return tuple(float(c) for c in bridge.frame_through_lens(self.intr, self.camera, xy)[0])
        except ValueError:
            return tuple(xy)


MIN_SEGMENT_PX = 5.0  # a Ctrl-drag shorter than this is a click: no segment
CLICK_PX = 4.0  # a press released within this of where it was is a click
VERTEX_RADIUS = 12.0  # pixels: how near a vertex a click must be to pin it
FINE = "Shift: fine drag (1/10 speed)"
SEGMENT_STATUS = (
    "Through-the-Lens: drawing a segment along {axis}   Release: add it   Esc / Right-click: cancel   " + FINE
)
STATUS = "Through-the-Lens: rms {rms} px   " + FINE + "   Release / Enter: confirm   Esc / Right-click: cancel"
NOT_CAMERA_VIEW = "Look through the camera (Numpad 0): the Through-the-Lens tool works in the camera view"


class TLTC_OT_drag(bpy.types.Operator):
    """Drag a pin or a line's end in the camera view: the camera follows so it stays under the mouse \
(Shift: finer). Click a vertex where there is no pin to pin it; Ctrl-drag in empty space draws a segment for \
the active direction. Off a pin nothing moves"""

    bl_idname = "tltc.drag"
    bl_label = "Through-the-Lens Drag"
    # No UNDO: each outcome pushes its own step, named for what it did (Add Pin, Drag Pin, Draw Line),
    # holding the scene in Edit Mode too (undo.push).
    bl_options = {"REGISTER", "BLOCKING"}

    @classmethod
    def poll(cls, context):
        # Any 3D viewport: the tool takes every press there, so none reaches Blender's select or move.
        area = context.area
        return area is not None and area.type == "VIEW_3D"

    def invoke(self, context, event):
        self.drawing = self.missed = None
        view = viewport.camera_view(context)
        if view is None:
            self.report({"INFO"}, NOT_CAMERA_VIEW)
            return {"CANCELLED"}
        region, rv3d = view
        scene, cam = context.scene, context.scene.camera
        rect = viewport.frame_rect(scene, cam, region, rv3d)
        if not rect.valid:
            return {"CANCELLED"}
        mouse = (event.mouse_region_x, event.mouse_region_y)
        shown = [p for p in cam.tltc.pins if p.enabled]
        depsgraph = context.evaluated_depsgraph_get()
        dots, rings, _errors = viewport.pin_marks(scene, cam, depsgraph, rect, shown)
        hit = drag_state.pick(mouse, dots, rings)
        if hit is not None:
            pin, end = shown[hit], None
        else:
            lines = [ln for ln in cam.tltc.lines if ln.enabled]
            marks = line_view.line_marks(scene, cam, depsgraph, rect, lines)
            grabbed = line_view.pick_end(mouse, marks, drag_state.PICK_RADIUS)
            if grabbed is None:
                if event.ctrl:
                    return self.start_segment(context, rect, mouse)
                return self.press_off_pin(context, mouse)
            pin, end = lines[grabbed[0]], grabbed[1]
        try:
            self.session = DragSession(context, pin, end)
        except Refusal as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        if end is None:
            cam.tltc.active_pin_index = list(cam.tltc.pins).index(pin)
        else:
            cam.tltc.active_line_index = list(cam.tltc.lines).index(pin)
        self.rect = rect
        self.drag = drag_state.Drag(self.session.to_display(self.session.grabbed()), mouse, rect, fine=event.shift)
        lock_view.hold(True)  # the view holds still under the mouse while dragging
        self.status(context)
        self.magnify(context, mouse)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def magnify(self, context, mouse):
        """The loupe at the mouse (where the grabbed pin's target is)."""
        try:
            loupe.render(context, self.rect, mouse, functools.partial(draw.marks_in, context))
        except Exception as e:  # never let the loupe break a drag
            print(f"tltc: no loupe ({e})")
            loupe.clear()

    def start_segment(self, context, rect, mouse):
        """Ctrl-drag in empty space: a new segment for the active direction, from where the mouse was
        pressed to where it is released (on the plate as it is, through the clip's lens when the
        background shows the clip undistorted)."""
        scene, cam = context.scene, context.scene.camera
        if cam.data.type != "PERSP":
            self.report({"ERROR"}, f"Camera '{cam.name}' is orthographic: lines need a perspective camera")
            return {"CANCELLED"}
        axis = line_actions.active_axis(cam.tltc)
        here = _SegmentPlate(scene, cam)
        xy = here.to_plate(rect.to_frame(*mouse))
        line_actions.add_segment(context, axis, xy, xy)
        self.drawing = (cam.tltc.lines[-1], rect, here, mouse)
        self.rect = rect
        lock_view.hold(True)
        context.workspace.status_text_set(SEGMENT_STATUS.format(axis=axis))
        self.magnify(context, mouse)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal_segment(self, context, event):
        line, rect, here, pressed = self.drawing
        action = drag_state.step(event.type, event.value)
        if action == drag_state.UPDATE:
            mouse = (event.mouse_region_x, event.mouse_region_y)
            line.end = here.to_plate(rect.to_frame(*mouse))
            self.magnify(context, mouse)
            context.area.tag_redraw()
            return {"RUNNING_MODAL"}
        if action == drag_state.IGNORE:
            return {"RUNNING_MODAL"}
        moved = math.hypot(event.mouse_region_x - pressed[0], event.mouse_region_y - pressed[1])
        settings = context.scene.camera.tltc
        if action == drag_state.CANCEL or moved < MIN_SEGMENT_PX:
            settings.lines.remove(len(settings.lines) - 1)
            settings.active_line_index = max(0, len(settings.lines) - 1)
            self.finish(context)
            return {"CANCELLED"}
        self.report({"INFO"}, f"Added direction line '{line.name}' along {line.axis}: drag its ends, or Solve Camera")
        self.finish(context)
        undo.push(context, f"Draw Line '{line.name}'")
        return {"FINISHED"}

    def press_off_pin(self, context, mouse):
        """A press on no pin and no line's end: a vertex there is pinned at once; otherwise the press is
        held until its release, so nothing else (selecting, tweak-moving the model) gets it."""
        found = viewport.vertex_under_mouse(context, mouse, VERTEX_RADIUS)
        if found is not None:
            return self.add_pin(context, *found)
        self.missed = mouse
        context.workspace.status_text_set("Through-the-Lens: no pin here   Drag a pin's dot or ring, or click a vertex "
                                          "to pin it   Ctrl-drag: draw a segment")  # fmt: skip
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal_missed(self, context, event):
        """Until the release of a press that hit nothing: then say why nothing happened."""
        if event.type in {"LEFTMOUSE", "RIGHTMOUSE", "ESC"} and event.value == "RELEASE" or (
            event.type in {"RIGHTMOUSE", "ESC"} and event.value == "PRESS"
        ):
            pressed = self.missed
            moved = math.hypot(event.mouse_region_x - pressed[0], event.mouse_region_y - pressed[1])
            context.workspace.status_text_set(None)
            if event.type == "LEFTMOUSE":
                if moved > CLICK_PX:
                    self.report({"INFO"}, "Nothing moved: the drag started on no pin. Drag a pin's dot or ring "
                                "(within 10 px), or Ctrl-drag to draw a segment")  # fmt: skip
                else:
                    obj = viewport.object_under_mouse(context, pressed)
                    if obj is not None:
                        self.report({"INFO"}, f"No vertex of '{obj.name}' within {VERTEX_RADIUS:g} px of the click: "
                                    "click on a vertex (a corner of the model) to pin it")  # fmt: skip
            return {"CANCELLED"}
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if self.missed is not None:
            return self.modal_missed(context, event)
        if self.drawing is not None:
            return self.modal_segment(context, event)
        action = drag_state.step(event.type, event.value)
        if action == drag_state.UPDATE:
            mouse = (event.mouse_region_x, event.mouse_region_y)
            target = self.drag.target(mouse, event.shift)
            self.session.move_to(self.session.from_display(target))
            self.status(context)
            self.magnify(context, mouse)
            context.area.tag_redraw()
            return {"RUNNING_MODAL"}
        if action == drag_state.CONFIRM:
            outcome = self.session.confirm(context, keyframe=context.scene.tool_settings.use_keyframe_insert_auto)
            self.finish(context)
            if outcome.level != "INFO":
                reports.report(self, outcome.level, outcome.message)
            if not outcome.ok:
                return {"CANCELLED"}
            what = "Pin" if self.session.end is None else "Line"
            undo.push(context, f"Drag {what} '{self.session.name}'")
            return {"FINISHED"}
        if action == drag_state.CANCEL:
            self.session.cancel()
            self.finish(context)
            return {"CANCELLED"}
        return {"RUNNING_MODAL"}

    def status(self, context):
        rms = self.session.rms
        text = STATUS.format(rms=f"{rms:.2f}" if math.isfinite(rms) else "—")
        context.workspace.status_text_set(text)
        shown = f"{rms:.2f} px" if math.isfinite(rms) else "—"
        held = f"   ({self.session.held_why})" if self.session.held_why else ""
        context.area.header_text_set(f"Dragging '{self.session.name}': rms {shown}{held}")

    def finish(self, context):
        context.workspace.status_text_set(None)
        context.area.header_text_set(None)
        loupe.clear()
        lock_view.hold(False)
        lock_view.follow()
        context.area.tag_redraw()

    def add_pin(self, context, obj, index):
        outcome = actions.add_pin(context, obj, index)
        reports.report(self, outcome.level, outcome.message)
        context.area.tag_redraw()
        if not outcome.ok:
            return {"CANCELLED"}
        settings = context.scene.camera.tltc
        undo.push(context, f"Add Pin '{settings.pins[settings.active_pin_index].name}'")
        return {"FINISHED"}


class TLTC_OT_lock_view(bpy.types.Operator):
    """Lock View: keep the selected pin at the centre of a zoomed camera view as the camera moves (frame \
changes, solves), so drift between the model and the plate shows; again to unlock"""

    bl_idname = "tltc.lock_view"
    bl_label = "Lock View"
    bl_options = {"REGISTER"}

    def execute(self, context):
        view = context.window_manager.tltc_view
        view.lock_view = not view.lock_view
        cam = context.scene.camera
        if view.lock_view and (cam is None or cam.type != "CAMERA" or not cam.tltc.pins):
            self.report({"INFO"}, "Lock View is on: select a pin to keep at the centre")
        else:
            self.report({"INFO"}, "Lock View " + ("on: the selected pin stays at the centre" if view.lock_view
                                                  else "off"))  # fmt: skip
        return {"FINISHED"}


classes = (TLTC_OT_drag, TLTC_OT_lock_view)
