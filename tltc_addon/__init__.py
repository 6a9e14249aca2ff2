"""Blender glue: properties, operators, the viewport tool and the panel around the numpy core.

Nothing is imported here at module level, so the modules that need no Blender (bridge,
drag_state) import and are tested without it; register() brings in the rest.
"""


def _modules():
    from . import changes, drag, draw, operators, panel, properties, tool

    return changes, drag, draw, operators, panel, properties, tool


def _classes(properties, operators, drag, panel) -> tuple:
    """The classes to register, in their order (unregistered in reverse)."""
    return properties.classes + operators.classes + drag.classes + panel.classes


_HANDLERS = ("depsgraph_update_post", "frame_change_post", "undo_post", "redo_post", "load_post")


def register():
    import bpy

    changes, drag, draw, operators, panel, properties, tool = _modules()
    for cls in _classes(properties, operators, drag, panel):
        bpy.utils.register_class(cls)
    properties.register()
    from . import match_photo

    match_photo.register()
    tool.register()
    draw.register()
    operators.register()
    from . import lock_view

    lock_view.register()
    from . import survey_ops

    survey_ops.register()
    for name in _HANDLERS:  # the panel's warnings are recomputed after any of these
        getattr(bpy.app.handlers, name).append(changes.scene_changed)


def unregister():
    import bpy

    changes, drag, draw, operators, panel, properties, tool = _modules()
    for name in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if changes.scene_changed in handlers:
            handlers.remove(changes.scene_changed)
    from . import survey_ops

    survey_ops.unregister()
    from . import lock_view

    lock_view.unregister()
    operators.unregister()
    draw.unregister()
    tool.unregister()
    from . import match_photo

    match_photo.unregister()
    properties.unregister()
    for cls in reversed(_classes(properties, operators, drag, panel)):
        bpy.utils.unregister_class(cls)
