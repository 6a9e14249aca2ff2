"""The Through-the-Lens tool in the 3D viewport's toolbar (Object and Edit Mode), just below the
transform tools so it is on screen in either mode, with its own icon (icons/pin_tool.dat, the
overlay's mark of a pin; devtools/make_icon.py writes it)."""

import os

import bpy

from .draw import TOOL_ID

# Every press of the left button goes to tltc.drag, which takes it whatever it hits: off a pin it does
# nothing to the scene (no press reaches Blender's select or tweak-move, so the model never moves).
_KEYMAP = (
    ("tltc.drag", {"type": "LEFTMOUSE", "value": "PRESS"}, None),
    ("tltc.drag", {"type": "LEFTMOUSE", "value": "PRESS", "shift": True}, None),
    ("tltc.drag", {"type": "LEFTMOUSE", "value": "PRESS", "ctrl": True}, None),
    ("tltc.lock_view", {"type": "L", "value": "PRESS"}, None),
)
ICON = os.path.join(os.path.dirname(__file__), "icons", "pin_tool")  # a path: Blender adds ".dat"
AFTER = {"builtin.transform"}  # the last of the transform tools, in Object and Edit Mode alike


class _Tool:
    bl_space_type = "VIEW_3D"
    bl_idname = TOOL_ID
    bl_label = "Through-the-Lens"
    bl_description = (
        "Looking through the active camera (Numpad 0): drag a pin and the camera follows so it stays under the "
        "mouse (Shift: finer); click a vertex to pin it; Ctrl-drag draws a segment for the active direction; "
        "L locks the view on the selected pin"
    )
    bl_icon = ICON
    bl_keymap = _KEYMAP


class TLTC_TL_object(_Tool, bpy.types.WorkSpaceTool):
    bl_context_mode = "OBJECT"


class TLTC_TL_edit(_Tool, bpy.types.WorkSpaceTool):
    bl_context_mode = "EDIT_MESH"


tools = (TLTC_TL_object, TLTC_TL_edit)


def register():
    for t in tools:
        bpy.utils.register_tool(t, after=AFTER, separator=True, group=False)


def unregister():
    for t in reversed(tools):
        bpy.utils.unregister_tool(t)
