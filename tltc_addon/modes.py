"""The words of Solve Animation, in one place below everything else: where the pins' targets come
from (KEYED, INTERPOLATE), the lens over a run (AUTO, FIXED, ZOOM, PER_FRAME), which of those solve
every frame as one problem (JOINT), and what AUTO means, one rule for the panel and the run.

It imports nothing of the add-on: the settings take their items from here, and the panel, the
refusals and the runs their constants and the rule.
"""

from __future__ import annotations

KEYED = "KEYED"
INTERPOLATE = "INTERPOLATE"
TARGET_MODES = (KEYED, INTERPOLATE)
TARGET_ITEMS = (
    (KEYED, "Keyed", "Each pin's target as keyed (or set) at each frame"),
    (INTERPOLATE, "Interpolate", "From where each pin projects at the first frame to its target at the last, linearly"),
)

AUTO, FIXED, ZOOM, PER_FRAME = "AUTO", "FIXED", "ZOOM", "PER_FRAME"
LENS_MODES = (AUTO, FIXED, ZOOM, PER_FRAME)
JOINT = (FIXED, ZOOM)  # solved over the whole range as one problem (core.solve_views)
LENS_NAMES = {AUTO: "Auto", FIXED: "Fixed", ZOOM: "Zoom", PER_FRAME: "Per Frame"}
LENS_MODE_ITEMS = (
    (AUTO, LENS_NAMES[AUTO], "Fixed when a pin follows a clip track (footage), Per Frame otherwise"),
    (FIXED, LENS_NAMES[FIXED], "One focal length (and lens distortion, and shift when solved) for the whole run"),
    (ZOOM, LENS_NAMES[ZOOM], "A focal length on every frame, solved together with the others and kept smooth by "
     "Focal Smoothing"),
    (PER_FRAME, LENS_NAMES[PER_FRAME], "Every frame solved on its own, with its own focal length"),
)  # fmt: skip


# What the pins move (issue 21, cam.tltc.solve_for; tltc_addon.rig).
CAMERA, OBJECT, BOTH = "CAMERA", "OBJECT", "BOTH"
SOLVE_FOR = (CAMERA, OBJECT, BOTH)
SOLVE_FOR_ITEMS = (
    (CAMERA, "Camera", "The pins solve the camera"),
    (OBJECT, "Object", "The camera holds its pose; the pins on the Tracked Object (and its children) solve the "
     "object's location and rotation"),
    (BOTH, "Both", "The pins on the Tracked Object (and its children) solve its location and rotation, every other "
     "pin the camera's: one problem with one lens"),
)  # fmt: skip


def resolve(lens_mode: str, *, tracked: bool, orthographic: bool) -> str:
    """A run's lens before the data are read. AUTO is FIXED for footage (a pin taking part follows a
    clip track: one lens filmed it) on a perspective camera, and PER_FRAME otherwise (a camera
    animated through keyed targets keeps the paper's focal length solved on every frame); a FIXED
    run from AUTO then decides from the data whether the shot zooms (the run's verdict, recorded on
    the camera for the panel). Any other mode is itself."""
    if lens_mode != AUTO:
        return lens_mode
    return FIXED if tracked and not orthographic else PER_FRAME


def auto_reason(orthographic: bool) -> str:
    """Why AUTO runs Per Frame."""
    if orthographic:
        return "the camera is orthographic: a focal length (scale) on every frame"
    return "no pin follows a clip track (keyed targets): a focal length on every frame"
