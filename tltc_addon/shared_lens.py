"""Photos of one set (tltc.solve(shared=True)): every camera object that uses the active camera's
camera data shares its lens in Blender already (the data holds the focal length and the shift), so
they are solved as one problem (core.solve_views): one focal length (and the lens shift, and the
clips' distortion when solved) shared by all, each camera with its own pins (and its own Clip) and
keeping its own pose. What is solved, and how, is the active camera's setting; each camera's own
set-up is the one every solve goes through (solve_setup.build), so each refuses what it would refuse
alone. Every camera is written (and keyed), then measured as Blender evaluates it
(verify.check_written): when one misses, all are put back."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np

from .. import core
from . import actions, channels, keyframes, refusals, solve_setup, verify
from .actions import Outcome
from .refusals import Refusal


def set_cameras(scene, cam) -> list:
    """The scene's camera objects that use cam's camera data, cam first."""
    others = [o for o in scene.objects if o.type == "CAMERA" and o.data == cam.data and o != cam]
    return [cam, *sorted(others, key=lambda o: o.name)]


def _setups(context, cameras, keyframe):
    """(set-ups, the cameras left out for having no enabled pins): each camera's own set-up with
    the active camera's choice of what is solved. Raises Refusal."""
    first = solve_setup.build(context, keyframe=keyframe)
    solved = first.solved
    refusals.check_shared(first.cam, solved, first.intr)
    setups, skipped = [first], []
    for cam in cameras[1:]:
        try:
            setup = solve_setup.build(context, keyframe=keyframe, camera=cam)
        except Refusal as e:
            if e.code == "no_pins":
                skipped.append(cam.name)
                continue
            raise
        mine = dataclasses.replace(solved, lens=setup.solved.lens)
        refusals.check_camera(cam, mine)
        refusals.check_writable(cam, mine, channels.is_constrained(cam, setup.space))
        paths = channels.solved_paths(cam, mine)
        if keyframe:
            refusals.check_keyable(cam, keyframes.locked_channels(cam, paths))
        setups.append(dataclasses.replace(setup, solved=mine, paths=paths))
    return setups, skipped


def solve_shared(context, *, keyframe: bool) -> Outcome:
    """Solve every camera that uses the active camera's data as one problem; on any failure the
    scene is left exactly as it was."""
    try:
        cam = refusals.active_camera(context.scene)
    except Refusal as e:
        return actions.not_done(context.scene, Outcome.refused(e))

    def refused(outcome):  # the record of every camera of the set says what failed
        return actions.not_done(context.scene, outcome, set_cameras(context.scene, cam))

    try:
        setups, skipped = _setups(context, set_cameras(context.scene, cam), keyframe)
    except Refusal as e:
        return refused(Outcome.refused(e))
    first = setups[0]
    settings = first.settings
    robust, threshold = settings.robust, settings.outlier_threshold
    starts = []
    for setup in setups:  # each camera from anywhere first (its own camera, or from its pins alone)
        try:
            sol = setup.solve(robust=robust, threshold=threshold)
            good = sol.degenerate is None and sol.converged and not sol.behind
        except ValueError:
            good = False
        starts.append(sol.camera if good else setup.start)
    options = first.solved.core_options()
    shared = ("focal",) + ("principal_point",) * first.solved.shift + ("distortion",) * bool(first.solved.distortion)
    try:
        sol = core.solve_views([s.points for s in setups], [s.targets for s in setups], starts, shared=shared,
                               weights=[s.weights for s in setups], robust=robust, threshold=threshold,
                               **options)  # fmt: skip
    except ValueError as e:
        return refused(Outcome.error(f"Cannot solve the cameras of '{cam.data.name}' together: {e}", "cannot_solve"))
    if not sol.converged:
        return refused(Outcome.error(
            f"The joint solve of the cameras of '{cam.data.name}' did not converge ({sol.message}; rms {sol.rms:.3g} "
            "px): the cameras are unchanged. Check the pins' targets, or solve each camera on its own",
            "not_converged",
        ))
    frame = verify.frame_now(context.scene)
    writes, expected = [], []
    try:  # every camera written (and keyed), then every one measured as Blender evaluates it
        for k, setup in enumerate(setups):
            inliers = None if sol.inliers is None else np.asarray(sol.inliers[k], bool)
            r = sol.residuals[k]
            one = SimpleNamespace(camera=sol.cameras[k], errors=np.hypot(r[:, 0], r[:, 1]), inliers=inliers)
            written, e = actions.write_solution(setup, one, keyframe=keyframe, frame=frame)
            writes.append(written)
            expected.append(e)
        measured = [m.errors for m in verify.check_written(context, writes, expected)]
    except Refusal as e:
        for written in reversed(writes):
            written.undo(context.view_layer)
        context.view_layer.update()
        return refused(Outcome.refused(e))
    total2, count, outliers = 0.0, 0, []
    for k, (setup, errors) in enumerate(zip(setups, measured, strict=True)):
        inliers = np.ones(len(errors), bool) if sol.inliers is None else np.asarray(sol.inliers[k], bool)
        actions.set_pin_errors(setup, errors, inliers)
        used = inliers & (setup.weights > 0.0)
        total2 += float(np.sum(errors[used] ** 2))
        count += int(np.count_nonzero(used))
        rms = float(np.sqrt(np.mean(errors[used] ** 2))) if np.any(used) else 0.0
        _record(setup, sol, rms)
        outliers += [f"{setup.pins.label(int(j))} of '{setup.cam.name}'" for j in np.flatnonzero(~inliers)]
    rms = math.sqrt(total2 / count) if count else 0.0
    intr = first.intr
    lens = ""
    if first.solved.focal:
        sd = (sol.sigma or {}).get("focal")
        lens = f" {intr.focal_to_blender(sol.cameras[0].focal):.4g} mm"
        lens += f" ± {intr.focal_sigma_to_blender(sd, sol.cameras[0].focal):.2g}" if sd else ""
    n = len(setups)
    message = (f"Solved {n} camera{'s' * (n != 1)} sharing '{cam.data.name}' with one lens{lens}: rms {rms:.3g} px "
               f"over {count} pins, {sol.iterations} iterations{', keyed' if keyframe else ''}")  # fmt: skip
    level = "INFO"
    if skipped:
        message += f"; {', '.join(repr(s) for s in skipped)} left as {'they are' if len(skipped) > 1 else 'it is'} "
        message += "(no enabled pins)"
        level = "WARNING"
    if outliers:
        message += actions.outliers_text(outliers)
        level = "WARNING"
    if rms > actions.POOR_FIT_PX:
        message = "The pins cannot all be matched: " + message
        level = "WARNING"
    code = "poor_fit" if rms > actions.POOR_FIT_PX else ""
    unkeyed = [w for w in writes if w.unkeyed]
    if unkeyed:  # shown now, put back by the next frame change
        message += "; " + verify.not_stored_text(unkeyed[0].setup.cam, unkeyed[0].unkeyed)
        if len(unkeyed) > 1:
            message += f" (and the same for {len(unkeyed) - 1} other camera{'s' * (len(unkeyed) > 2)})"
        level, code = "WARNING", code or "not_keyed"
    for setup in setups:
        setup.settings.last_message = message
    return Outcome(True, message, level, code)


def _record(setup, sol, rms) -> None:
    """A camera's figures after the joint solve: its rms as written, the shared lens's sigmas."""
    settings = setup.settings
    settings.last_rms = rms
    settings.last_iterations = sol.iterations
    actions.record_joint(settings, sol, setup.intr)
    settings.last_prior_deviation = (0.0, 0.0)
