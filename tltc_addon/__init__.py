"""Blender glue: properties, operators and the panel around the numpy core."""

import bpy

from . import operators, panel, properties

_classes = properties.classes + operators.classes + panel.classes


def register():
    for cls in _classes:
        bpy.utils.register_class(cls)
    properties.register()


def unregister():
    properties.unregister()
    for cls in reversed(_classes):
        bpy.utils.unregister_class(cls)
