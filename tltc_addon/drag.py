"""tltc.drag: grab a pin in the camera view and drag it; the camera follows on every mouse move."""

from __future__ import annotations

import math

import bpy
import numpy as np

from .. import core
from . import actions, bridge, drag_state, keyframes, viewport

DRAGGED_WEIGHT = 100.0  # the dragged pin counts this much more, so it stays under the mouse


class DragSession:
    """A drag's state in the scene: the pins' 3D positions and the camera at the start (the scene
    does not change while dragging, so they are read once), the camera of the last mouse move
    (each solve starts from it), and the exact values to restore on cancel."""

    def __init__(self, scene, depsgraph, cam, pin):
        settings = cam.tltc
        self.scene, self.cam, self.pin = scene, cam, pin
        self.pins = [p for p in settings.pins if p.enabled and p.weight > 0.0]
        if pin not in self.pins:
            raise bridge.BridgeError(f"Pin '{pin.name}' is disabled or has no weight: enable it to drag it")
        self.index = self.pins.index(pin)
        self.lock, self.stiffness, self.solved = actions.solve_options(settings)
        bridge.check_writable(cam, settings.solve_focal, settings.solve_shift)
        if scene.tool_settings.use_keyframe_insert_auto:
            actions.check_keyable(cam, settings.solve_shift)
        self.points = bridge.pin_world_positions(depsgraph, self.pins, cam)
        self.camera, self.intr = bridge.core_camera(scene, cam)
        self.targets = bridge.pin_targets(self.intr, self.pins)
        # Pins the last robust solve left out stay out, unless it is the one being dragged.
        self.weights = np.array([0.0 if p.is_outlier and p != pin else p.weight for p in self.pins])
        self.weights[self.index] *= DRAGGED_WEIGHT
        self.space = bridge.parent_space(cam)
        self.saved = bridge.camera_channels(cam)
        self.saved_target = tuple(pin.target)
        self.saved_errors = [p.error for p in settings.pins]
        self.rms = float("nan")
        self.solution = None

    def move_to(self, target_frame) -> core.Solution:
        """Put the dragged pin's target at target_frame (camera-frame coordinates) and re-solve from
        the last camera. A solve that fails leaves the camera where it was."""
        self.pin.target = target_frame
        self.targets[self.index] = bridge.frame_to_pixels(self.intr, target_frame)[0]
        sol = core.solve(
            self.points,
            self.targets,
            self.camera,
            weights=self.weights,
            lock=self.lock,
            stiffness=self.stiffness,
            solve_principal_point=self.solved["shift"],
            restart=False,  # a drag moves on from the last camera: never jump to a fresh start
            max_iterations=30,
        )
        try:
            bridge.check_values(self.cam, sol.camera, self.intr, focal=self.solved["focal"], shift=self.solved["shift"])
            writable = True
        except bridge.BridgeError:
            writable = False  # the pins ask for a lens Blender cannot hold: stay at the last camera
        if writable and np.all(np.isfinite(sol.residuals)) and math.isfinite(sol.rms) and "behind" not in sol.message:
            self.camera = sol.camera
            bridge.write_camera(self.cam, sol.camera, self.intr, parent_space=self.space, **self.solved)
            errors = sol.errors
            for p, e in zip(self.pins, errors, strict=True):
                p.error = float(e)
            self.rms = float(np.sqrt(np.mean(errors**2)))
            self.solution = sol
        return sol

    def confirm(self, keyframe: bool):
        self.pin.is_outlier = False  # placed by hand now
        if self.solution is not None:
            actions.record(self.cam.tltc, self.solution, self.intr)
            self.cam.tltc.last_rms = self.rms  # unweighted: the dragged pin counts as one
        if keyframe:
            keyframes.key_camera(self.cam, self.scene.frame_current, shift=self.solved["shift"])

    def cancel(self):
        bridge.restore_channels(self.cam, self.saved)
        self.pin.target = self.saved_target
        for p, e in zip(self.cam.tltc.pins, self.saved_errors, strict=True):
            p.error = e


STATUS = "Through-the-Lens: rms {rms} px   Release / Enter: confirm   Esc / Right-click: cancel   Shift: fine"


class TLTC_OT_drag(bpy.types.Operator):
    """Drag a pin in the camera view: the camera follows so the pin stays under the mouse. Click a
    vertex where there is no pin to pin it"""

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
        pins = [p for p in cam.tltc.pins if p.enabled]
        depsgraph = context.evaluated_depsgraph_get()
        dots, rings, _errors = viewport.pin_marks(scene, cam, depsgraph, rect, pins)
        hit = drag_state.pick(mouse, dots, rings)
        if hit is None:
            return self.add_pin_at(context, mouse)
        pin = pins[hit]
        try:
            self.session = DragSession(scene, depsgraph, cam, pin)
        except bridge.BridgeError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        cam.tltc.active_pin_index = list(cam.tltc.pins).index(pin)
        self.drag = drag_state.Drag(tuple(pin.target), mouse, rect, fine=event.shift)
        self.status(context)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        action = drag_state.step(event.type, event.value)
        if action == drag_state.UPDATE:
            target = self.drag.target((event.mouse_region_x, event.mouse_region_y), event.shift)
            self.session.move_to(target)
            self.status(context)
            context.area.tag_redraw()
            return {"RUNNING_MODAL"}
        if action == drag_state.CONFIRM:
            self.session.confirm(keyframe=context.scene.tool_settings.use_keyframe_insert_auto)
            self.finish(context)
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
        context.area.header_text_set(f"Dragging '{self.session.pin.name}': rms {rms:.2f} px")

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
