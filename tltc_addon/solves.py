"""Solve Camera's solves, chosen by the camera's settings: one camera (actions.solve_camera), its
tracked object with it (both.solve, Solve For Both), or the cameras of one camera data (shared_lens).
Above all three, so none imports another's way back; the operator, the panel's buttons and scripts
come through here."""

from __future__ import annotations

from . import actions, both, shared_lens
from .modes import BOTH


def solve(context, *, keyframe: bool, initialize: bool = False, shared: bool = False) -> actions.Outcome:
    """The solve the settings ask for at the current frame (an Outcome; the scene as it was on failure)."""
    if shared:
        return shared_lens.solve_shared(context, keyframe=keyframe)
    cam = context.scene.camera
    if cam is not None and cam.type == "CAMERA" and cam.tltc.solve_for == BOTH:  # issue 21
        return both.solve(context, keyframe=keyframe)
    return actions.solve_camera(context, keyframe=keyframe, initialize=initialize)
