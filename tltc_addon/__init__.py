"""Blender glue: properties, operators, the viewport tool and the panel around the numpy core."""

import bpy

from . import drag, draw, operators, panel, properties, tool

_classes = properties.classes + operators.classes + drag.classes + panel.classes


def register():
    for cls in _classes:
        bpy.utils.register_class(cls)
    properties.register()
    tool.register()
    draw.register()


def unregister():
    draw.unregister()
    tool.unregister()
    properties.unregister()
    for cls in reversed(_classes):
        bpy.utils.unregister_class(cls)
