"""The Through-the-Lens tool in the 3D viewport's toolbar (Object and Edit Mode)."""

import bpy

from .draw import TOOL_ID

_KEYMAP = (
    ("tltc.drag", {"type": "LEFTMOUSE", "value": "PRESS"}, None),
    ("tltc.drag", {"type": "LEFTMOUSE", "value": "PRESS", "shift": True}, None),
    ("tltc.drag", {"type": "LEFTMOUSE", "value": "PRESS", "ctrl": True}, None),
)


class _Tool:
    bl_space_type = "VIEW_3D"
    bl_idname = TOOL_ID
    bl_label = "Through-the-Lens"
    bl_description = (
        "Looking through the active camera: drag a pin and the camera follows so it stays under the mouse; "
        "click a vertex to pin it; Ctrl-drag draws a segment for the active direction"
    )
    bl_icon = "ops.transform.transform"
    bl_keymap = _KEYMAP


class TLTC_TL_object(_Tool, bpy.types.WorkSpaceTool):
    bl_context_mode = "OBJECT"


class TLTC_TL_edit(_Tool, bpy.types.WorkSpaceTool):
    bl_context_mode = "EDIT_MESH"


tools = (TLTC_TL_object, TLTC_TL_edit)


def register():
    for t in tools:
        bpy.utils.register_tool(t, separator=True, group=False)


def unregister():
    for t in reversed(tools):
        bpy.utils.unregister_tool(t)
