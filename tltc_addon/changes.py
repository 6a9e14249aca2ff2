"""What the settings set off when they change, without knowing who acts on it: a count of the
scene's changes (bumped by every setting's update and by Blender's handlers; the panel's caches are
keyed on it), and named toggles that the module acting on them binds when it registers (Lock View
binds 'lock_view'). The settings import this and nothing else of the add-on: they hold values, and
the behaviour lives in the modules above them."""

from __future__ import annotations

from bpy.app.handlers import persistent

_generation = [0]
_bound: dict = {}


@persistent
def scene_changed(*_args) -> None:
    """Something the panel shows may have changed (a handler, or a setting's update callback)."""
    _generation[0] += 1


def generation() -> int:
    """How many changes have been seen: a cache made at another count is stale."""
    return _generation[0]


def setting_changed(_settings, _context) -> None:
    """The update callback of a setting the panel's warnings depend on."""
    scene_changed()


def toggle(name: str):
    """The update callback of a setting that acts on the window: it calls what `bind(name, ...)`
    bound (nothing before the acting module registers)."""

    def changed(settings, context) -> None:
        act = _bound.get(name)
        if act is not None:
            act(settings, context)

    return changed


def bind(name: str, act) -> None:
    """Have act(settings, context) run when the setting of toggle(name) changes (None: nothing)."""
    if act is None:
        _bound.pop(name, None)
    else:
        _bound[name] = act
