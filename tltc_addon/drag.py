"""tltc.drag: grab a pin in the camera view and drag it; the camera follows on every mouse move."""

from __future__ import annotations

import math

import bpy
import numpy as np

from .. import core
from . import (
    actions,
    bridge,
    channels,
    drag_state,
    keyframes,
    line_actions,
    line_pins,
    line_view,
    pins,
    plate,
    refusals,
    solve_setup,
    verify,
    viewport,
)
from .refusals import Refusal

DRAGGED_WEIGHT = 100.0  # the dragged pin counts this much more, so it stays under the mouse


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
        self.setup = solve_setup.build(
            context, keyframe=context.scene.tool_settings.use_keyframe_insert_auto, rows=rows
        )
        self.end = end
        self.line_index = None
        if end is None:
            index = list(collection).index(pin)
            where = np.flatnonzero(rows == index)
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
        if self.index is not None:
            self.weights[self.index] *= DRAGGED_WEIGHT
        self.lines = self.setup.line_arrays
        if len(self.lines):  # lines too: outliers stay out, the dragged one counts more
            line_out = self.setup.lines.column("is_outlier", dtype=bool)
            w = self.lines.weights()
            if self.line_index is not None:
                line_out[self.line_index] = False
            w = np.where(line_out, 0.0, w)
            if self.line_index is not None:
                w[self.line_index] *= DRAGGED_WEIGHT
            self.lines = self.lines.with_weights(w)
        self.targets = self.setup.targets.copy()
        # The overlay shows the pins undistorted when the background shows the clip so: the mouse
        # is then on the undistorted plate, and a target is put back through the lens.
        self.undistorted = self.setup.distortion is not None and plate.shows_undistorted(context.scene, cam)
        self.saved = channels.snapshot(cam)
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
        channels.write(self.cam, values, setup.paths)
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
                keyframes.key_camera(cam, frame, setup.paths)
            return actions.Outcome(True, f"'{cam.name}' unchanged")
        if setup.solved.lens:
            plate.agree(self.scene, cam, setup.clip_parts)
        targets, lines, values = self.solved
        written = verify.Written(setup, keyframe, saved=self.saved)
        if keyframe:
            keyframes.key_camera(cam, frame, setup.paths)
        expected = verify.expected_single(setup, self.solution, values, frame, targets=targets, weights=self.weights,
                                          lines=lines, held=written.held())  # fmt: skip
        try:
            measured = verify.check_written(context, [written], [expected])[0]
        except Refusal as e:
            self.cancel()
            return actions.not_done(self.scene, actions.Outcome.refused(e), [cam])
        errors = measured.errors_for(self.targets)  # the dragged pin's target as it is now
        setup.pins.collection.foreach_set("error", _errors_with(self.saved_errors, setup.pins.rows, errors))
        counted = errors
        if len(self.lines):
            line_errors = measured.line_errors if len(measured.line_errors) else actions.measure_written_lines(
                setup, self.lines)  # fmt: skip
            setup.lines.collection.foreach_set(
                "error", _errors_with(self.saved_line_errors, setup.lines.rows, line_errors)
            )
            counted = np.concatenate([errors, line_errors])
        self.rms = float(np.sqrt(np.mean(counted**2))) if counted.size else 0.0
        actions.record(cam.tltc, self.solution, setup.intr, self.rms)  # unweighted: the dragged pin as one
        message = f"Dragged '{self.name}': rms {self.rms:.3g} px" + (", keyed" if keyframe else "")
        level, code = "INFO", ""
        if written.unkeyed:  # shown now, put back by the next frame change
            message += "; " + verify.not_stored_text(cam, written.unkeyed)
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
        channels.restore(self.cam, self.saved)
        self._set_grabbed(self.saved_target)
        self.setup.pins.collection.foreach_set("error", self.saved_errors)
        if len(self.saved_line_errors):
            self.setup.lines.collection.foreach_set("error", self.saved_line_errors)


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
SEGMENT_STATUS = "Through-the-Lens: drawing a segment along {axis}   Release: add it   Esc / Right-click: cancel"
STATUS = "Through-the-Lens: rms {rms} px   Release / Enter: confirm   Esc / Right-click: cancel   Shift: fine"


class TLTC_OT_drag(bpy.types.Operator):
    """Drag a pin or a line's end in the camera view: the camera follows so it stays under the mouse.
    Click a vertex where there is no pin to pin it; Ctrl-drag in empty space draws a segment for the
    active direction"""

    bl_idname = "tltc.drag"
    bl_label = "Through-the-Lens Drag"
    bl_options = {"REGISTER", "UNDO", "BLOCKING"}

    @classmethod
    def poll(cls, context):
        if viewport.camera_view(context) is None:
            cls.poll_message_set("Look through the active camera (Numpad 0) in a 3D viewport")
            return False
        return True

    def invoke(self, context, event):
        view = viewport.camera_view(context)
        if view is None:
            return {"PASS_THROUGH"}
        region, rv3d = view
        scene, cam = context.scene, context.scene.camera
        rect = viewport.frame_rect(scene, cam, region, rv3d)
        if not rect.valid:
            return {"PASS_THROUGH"}
        mouse = (event.mouse_region_x, event.mouse_region_y)
        shown = [p for p in cam.tltc.pins if p.enabled]
        depsgraph = context.evaluated_depsgraph_get()
        dots, rings, _errors = viewport.pin_marks(scene, cam, depsgraph, rect, shown)
        hit = drag_state.pick(mouse, dots, rings)
        self.drawing = None
        if hit is not None:
            pin, end = shown[hit], None
        else:
            lines = [ln for ln in cam.tltc.lines if ln.enabled]
            marks = line_view.line_marks(scene, cam, depsgraph, rect, lines)
            grabbed = line_view.pick_end(mouse, marks, drag_state.PICK_RADIUS)
            if grabbed is None:
                if event.ctrl:
                    return self.start_segment(context, rect, mouse)
                return self.add_pin_at(context, mouse)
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
        self.drag = drag_state.Drag(self.session.to_display(self.session.grabbed()), mouse, rect, fine=event.shift)
        self.status(context)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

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
        context.workspace.status_text_set(SEGMENT_STATUS.format(axis=axis))
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal_segment(self, context, event):
        line, rect, here, pressed = self.drawing
        action = drag_state.step(event.type, event.value)
        if action == drag_state.UPDATE:
            line.end = here.to_plate(rect.to_frame(event.mouse_region_x, event.mouse_region_y))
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
        return {"FINISHED"}

    def modal(self, context, event):
        if self.drawing is not None:
            return self.modal_segment(context, event)
        action = drag_state.step(event.type, event.value)
        if action == drag_state.UPDATE:
            target = self.drag.target((event.mouse_region_x, event.mouse_region_y), event.shift)
            self.session.move_to(self.session.from_display(target))
            self.status(context)
            context.area.tag_redraw()
            return {"RUNNING_MODAL"}
        if action == drag_state.CONFIRM:
            outcome = self.session.confirm(context, keyframe=context.scene.tool_settings.use_keyframe_insert_auto)
            self.finish(context)
            if outcome.level != "INFO":
                self.report({outcome.level}, outcome.message)
            return {"FINISHED"} if outcome.ok else {"CANCELLED"}
        if action == drag_state.CANCEL:
            self.session.cancel()
            self.finish(context)
            return {"CANCELLED"}
        return {"RUNNING_MODAL"}

    def status(self, context):
        rms = self.session.rms
        text = STATUS.format(rms=f"{rms:.2f}" if math.isfinite(rms) else "—")
        context.workspace.status_text_set(text)
        context.area.header_text_set(f"Dragging '{self.session.name}': rms {rms:.2f} px")

    def finish(self, context):
        context.workspace.status_text_set(None)
        context.area.header_text_set(None)
        context.area.tag_redraw()

    def add_pin_at(self, context, mouse):
        found = viewport.vertex_under_mouse(context, mouse)
        if found is None:
            return {"PASS_THROUGH"}
        obj, index = found
        outcome = actions.add_pin(context, obj, index)
        self.report({outcome.level}, outcome.message)
        context.area.tag_redraw()
        return {"FINISHED"} if outcome.ok else {"CANCELLED"}


classes = (TLTC_OT_drag,)
