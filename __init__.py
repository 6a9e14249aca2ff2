"""tltc: through-the-lens camera control for Blender.

This folder is both the extension package and the repository root; pytest imports it as a
plain module, so Blender modules are imported only inside register() / unregister().
"""


def register():
    from .tltc_addon import register as _register

    _register()


def unregister():
    from .tltc_addon import unregister as _unregister

    _unregister()
