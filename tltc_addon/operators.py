"""Operators: each runs an action and turns its outcome into a report."""

import bpy
from bpy.props import BoolProperty

from . import actions


def _has_camera(context):
    cam = context.scene.camera if context.scene else None
    return cam is not None and cam.type == "CAMERA"


def _report(op, outcome):
    op.report({outcome.level}, outcome.message)
    return {"FINISHED"} if outcome.ok else {"CANCELLED"}


class TLTC_OT_pin_add(bpy.types.Operator):
    """Pin the selected vertices (Edit Mode) or objects (Object Mode) where they appear in the active camera"""

    bl_idname = "tltc.pin_add"
    bl_label = "Add Pins"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not _has_camera(context):
            cls.poll_message_set("The scene needs an active camera")
            return False
        return True

    def execute(self, context):
        return _report(self, actions.add_pins(context))


class TLTC_OT_pin_remove(bpy.types.Operator):
    """Remove the active pin of the active camera"""

    bl_idname = "tltc.pin_remove"
    bl_label = "Remove Pin"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not _has_camera(context) or not context.scene.camera.tltc.pins:
            cls.poll_message_set("The active camera has no pins")
            return False
        return True

    def execute(self, context):
        settings = context.scene.camera.tltc
        i = min(settings.active_pin_index, len(settings.pins) - 1)
        name = settings.pins[i].name
        settings.pins.remove(i)
        settings.active_pin_index = max(0, min(i, len(settings.pins) - 1))
        self.report({"INFO"}, f"Removed pin '{name}'")
        return {"FINISHED"}


class TLTC_OT_pin_clear(bpy.types.Operator):
    """Remove every pin of the active camera"""

    bl_idname = "tltc.pin_clear"
    bl_label = "Clear Pins"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not _has_camera(context) or not context.scene.camera.tltc.pins:
            cls.poll_message_set("The active camera has no pins")
            return False
        return True

    def invoke(self, context, event):
        return context.window_manager.invoke_confirm(self, event)

    def execute(self, context):
        settings = context.scene.camera.tltc
        n = len(settings.pins)
        settings.pins.clear()
        settings.active_pin_index = 0
        self.report({"INFO"}, f"Removed {n} pins")
        return {"FINISHED"}


class TLTC_OT_solve(bpy.types.Operator):
    """Solve the active camera's focal length, location and rotation so its pins land on their targets"""

    bl_idname = "tltc.solve"
    bl_label = "Solve Camera"
    bl_options = {"REGISTER", "UNDO"}

    keyframe: BoolProperty(
        name="Keyframe",
        description="Key lens, location and rotation at the current frame (default: the scene's auto-keying)",
        options={"SKIP_SAVE"},
    )

    @classmethod
    def poll(cls, context):
        if not _has_camera(context):
            cls.poll_message_set("The scene needs an active camera")
            return False
        return True

    def execute(self, context):
        if self.properties.is_property_set("keyframe"):
            keyframe = self.keyframe
        else:
            keyframe = context.scene.tool_settings.use_keyframe_insert_auto
        return _report(self, actions.solve_camera(context, keyframe=keyframe))


classes = (TLTC_OT_pin_add, TLTC_OT_pin_remove, TLTC_OT_pin_clear, TLTC_OT_solve)
