"""Solve Animation's runs, chosen by the lens: a frame at a time (animation.AnimationRun, Per Frame)
or every frame as one problem (shot.ShotRun, Fixed and Zoom). Above both, so neither imports the
other's way back."""

from __future__ import annotations

from . import actions, animation, both_run, shot
from .modes import BOTH, JOINT, KEYED
from .refusals import Refusal


def prepare(context, *, frame_start: int, frame_end: int, mode: str = KEYED, lens_mode=None):
    """The run Solve Animation makes of the scene (animation.plan's Refusal, with the scene as it
    was, for anything the user must fix): `step` it, then `finish`."""
    cam = context.scene.camera
    if cam is not None and cam.type == "CAMERA" and cam.tltc.solve_for == BOTH:  # issue 21
        return both_run.BothRun.prepare(context, frame_start=frame_start, frame_end=frame_end, mode=mode,
                                        lens_mode=lens_mode)  # fmt: skip
    plan = animation.plan(context, frame_start=frame_start, frame_end=frame_end, mode=mode, lens_mode=lens_mode)
    run = shot.ShotRun if plan.lens_mode in JOINT else animation.AnimationRun
    return run.start(plan)


def solve_animation(context, *, frame_start, frame_end, mode=KEYED, lens_mode=None,
                    progress=None) -> animation.AnimationOutcome:  # fmt: skip
    """The whole run at once (background scripts, execute()): progress(run) after every frame."""
    try:
        run = prepare(context, frame_start=frame_start, frame_end=frame_end, mode=mode, lens_mode=lens_mode)
    except Refusal as e:
        return actions.not_done(context.scene, animation.AnimationOutcome.error(e.message, e.code))
    while run.step(context):
        if progress is not None:
            progress(run)
    if progress is not None:
        progress(run)
    return run.finish()
