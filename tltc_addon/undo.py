"""Undo steps that hold the camera in Edit Mode too.

In Edit Mode an operator's undo step is the mesh's (Blender's edit-mesh undo), which holds nothing
else: a camera moved, a pin added, a solve written all survive Ctrl+Z. Blender writes a global
(memfile) step before an Edit Mode step when a data-block was added or removed since its last one
(undo_system.cc, WITH_GLOBAL_UNDO_ENSURE_UPDATED: "MemFile Internal (pre)", hidden), so undoing to
the step before loads the whole scene as it was then and redoing loads it as the operator left it.
`include_scene` makes that happen by adding and removing an empty text data-block, nothing else."""

import bpy

_NAME = ".tltc-undo"


def include_scene(context) -> None:
    """Call in an operator that changes the scene (not only the edited mesh) before its undo step is
    pushed: outside Object Mode the step then holds the scene too. Nothing is left behind."""
    if context.mode == "OBJECT":
        return  # Object Mode's steps are global already
    text = bpy.data.texts.new(_NAME)
    bpy.data.texts.remove(text)


def push(context, message: str) -> None:
    """An undo step named `message` (for operators that name their step after what they did, not after
    themselves), holding the scene in Edit Mode too."""
    include_scene(context)
    bpy.ops.ed.undo_push(message=message)


def holds_scene(cls):
    """A class decorator for an operator with UNDO: its execute (and a modal's end) leaves the undo step
    holding the scene in Edit Mode too, whenever it finished."""
    for name in ("execute", "modal"):
        method = cls.__dict__.get(name)
        if method is not None:
            setattr(cls, name, _including_scene(method))
    return cls


def _including_scene(method):
    # Blender checks the number of arguments of an operator's methods: execute(self, context), modal(self,
    # context, event); each wrapper has exactly those.
    if method.__code__.co_argcount == 2:

        def wrapped(self, context):
            result = method(self, context)
            if "FINISHED" in result:
                include_scene(context)
            return result

    else:

        def wrapped(self, context, event):
            result = method(self, context, event)
            if "FINISHED" in result:
                include_scene(context)
            return result

    wrapped.__name__, wrapped.__doc__ = method.__name__, method.__doc__
    return wrapped
