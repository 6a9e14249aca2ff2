"""Solve For Both (issue 21): the pins on the tracked object (and its children) solve the object's
location and rotation, every other pin the camera's, as one problem with one lens. They are two views
of one camera at one moment: the camera in the world, seen through its pins on the rest of the scene,
and the camera in the object's frame (tltc_addon.rig), seen through the pins on the object. Both views
share the focal length (and the shift, and the clip's distortion when solved): core.solve_views with
two views, the shared lens of a photo set (shared_lens) for two parts of one shot. Each part is set up
by the one set-up (solve_setup.build(part=...)), so each refuses what it would refuse alone; both are
written, then both measured as Blender evaluates them (verify.check_written): when one misses, both are
put back."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np

from .. import core
from . import actions, bridge, modes, numbers, solve_setup, verify
from .actions import Outcome
from .refusals import Refusal


def setups(context, *, keyframe: bool, rows=None, read_targets: bool = True) -> tuple:
    """(the camera's part, the object's part): each the set-up of its own pins (the camera's held
    location or rotation its view's alone: the object's view moves freely)."""
    camera = solve_setup.build(context, keyframe=keyframe, rows=rows, read_targets=read_targets, part=modes.CAMERA)
    obj = solve_setup.build(context, keyframe=keyframe, rows=rows, read_targets=read_targets, part=modes.OBJECT)
    return camera, obj


def shared_names(solved) -> tuple:
    """What the two views share: the lens of the one camera."""
    return ("focal",) + ("principal_point",) * solved.shift + ("distortion",) * bool(solved.distortion)


def joint_options(solved, counts) -> dict:
    """core.solve_views' options for views of the camera (counts[0] of them) then of the object
    (counts[1]): what the camera holds of its pose held on its views alone (view_lock)."""
    options = solved.core_options()
    options.pop("priors", None)  # a roll prior is the camera's alone: not on the object's view
    held = tuple(n for n in ("position", "rotation") if n in options["lock"])
    options["lock"] = tuple(n for n in options["lock"] if n not in held)
    options["view_lock"] = [held] * counts[0] + [()] * counts[1]
    return options


def joint(parts, starts, settings):
    """core.solve_views over the parts, one lens shared."""
    solved = parts[0].solved
    return core.solve_views(
        [p.points for p in parts], [p.targets for p in parts], list(starts), shared=shared_names(solved),
        weights=[p.weights for p in parts], robust=settings.robust, threshold=settings.outlier_threshold,
        **joint_options(solved, (1, 1)),
    )  # fmt: skip


def errors_and_inliers(sol) -> tuple:
    errors = [np.hypot(r[:, 0], r[:, 1]) for r in sol.residuals]
    inliers = [np.ones(len(e), bool) if sol.inliers is None else np.asarray(sol.inliers[i], bool)
               for i, e in enumerate(errors)]  # fmt: skip
    return errors, inliers


def write_checked(context, parts, cameras, errors, inliers, *, keyframe: bool) -> tuple:
    """Write (and key) both parts at the current frame, then measure both as Blender evaluates them:
    (the verify.Written of each, their verify.Measured). Refusal, with both put back, when one misses."""
    frame = verify.frame_now(context.scene)
    parts = moved_with(parts, cameras[0])
    writes, expected = [], []
    try:
        for part, camera, e, inl in zip(parts, cameras, errors, inliers, strict=True):
            one = SimpleNamespace(camera=camera, errors=e, inliers=inl)
            written, exp = actions.write_solution(part, one, keyframe=keyframe, frame=frame)
            writes.append(written)
            expected.append(exp)
        return writes, verify.check_written(context, writes, expected)
    except Refusal:
        for written in reversed(writes):
            written.undo(context.view_layer)
        context.view_layer.update()
        raise


def moved_with(parts, camera: core.Camera) -> list:
    """The parts with the object's written through the camera as solved: the object's world is the
    solved camera's times the view's inverse (rig.object_world), not the camera's as it was."""
    camera_part, obj = parts
    pose = dataclasses.replace(obj.pose, camera=bridge.core_to_world(camera))
    return [camera_part, dataclasses.replace(obj, pose=pose)]


def solve(context, *, keyframe: bool) -> Outcome:
    """Solve the camera and its tracked object as one problem at the current frame; on any failure
    the scene is left exactly as it was."""
    scene = context.scene
    try:
        parts = setups(context, keyframe=keyframe)
    except Refusal as e:
        return actions.not_done(scene, Outcome.refused(e))
    camera, obj = parts
    settings = camera.settings
    starts = [p.own_start(settings.robust, settings.outlier_threshold) for p in parts]
    try:
        sol = joint(parts, starts, settings)
    except ValueError as e:
        return actions.not_done(scene, Outcome.error(f"Cannot solve the camera and '{obj.mover.name}' together: {e}",
                                                     "cannot_solve"))  # fmt: skip
    errors, inliers = errors_and_inliers(sol)
    if not sol.converged:
        return actions.not_done(scene, Outcome.error(
            f"The joint solve of camera '{camera.cam.name}' and '{obj.mover.name}' did not converge ({sol.message}; "
            f"rms {numbers.pixels(sol.rms)}): both are unchanged. Check the pins' targets, or start nearer the shot",
            "not_converged",
        ))  # fmt: skip
    try:
        writes, measured = write_checked(context, parts, sol.cameras, errors, inliers, keyframe=keyframe)
    except Refusal as e:
        return actions.not_done(scene, Outcome.refused(e))
    found = [m.errors for m in measured]
    actions.set_parts_pin_errors(parts, found, inliers)
    used = [inl & (p.weights > 0.0) for p, inl in zip(parts, inliers, strict=True)]
    counted = np.concatenate([e[u] for e, u in zip(found, used, strict=True)])
    rms = float(np.sqrt(np.mean(counted**2))) if counted.size else 0.0
    actions.record_joint(settings, sol, camera.intr)
    settings.last_rms, settings.last_iterations = rms, sol.iterations
    n = [int(np.count_nonzero(u)) for u in used]
    lens = ""
    if camera.solved.focal:
        sd = (sol.sigma or {}).get("focal")
        focal = sol.cameras[0].focal
        lens = f", lens {camera.intr.focal_to_blender(focal):.4g} mm"
        lens += f" ± {numbers.plain(camera.intr.focal_sigma_to_blender(sd, focal))}" if sd else ""
    figures = (f"rms {numbers.pixels(rms)} over {n[0]} pin{'s' * (n[0] != 1)} of the scene and {n[1]} of "
               f"'{obj.mover.name}'{lens}, {sol.iterations} iteration{'s' * (sol.iterations != 1)}"
               f"{', keyed' if keyframe else ''}")  # fmt: skip
    level, code = "INFO", ""
    if actions.poor_fit(rms, scene, camera.cam):
        worst = []
        for p, e, u in zip(parts, found, used, strict=True):
            worst += [(float(x), p.pins.label(int(j))) for j, x in enumerate(np.where(u, e, 0.0))]
        worst.sort(key=lambda t: -t[0])
        named = ", ".join(f"{label} {numbers.pixels(e)}" for e, label in worst[: actions.WORST_SHOWN])
        message = (f"The pins cannot all be matched: camera '{camera.cam.name}' and '{obj.mover.name}' are at the "
                   f"best fit, {figures}; largest errors: {named}. Check those pins' targets and points")  # fmt: skip
        level, code = "WARNING", "poor_fit"
    else:
        message = f"Solved camera '{camera.cam.name}' and '{obj.mover.name}' together: {figures}"
    outliers = [p.pins.label(int(j)) for p, inl in zip(parts, inliers, strict=True) for j in np.flatnonzero(~inl)]
    if outliers:
        message += actions.outliers_text(outliers)
        level = "WARNING"
    if camera.left_out:
        message += f"; {camera.left_out} line{'s' * (camera.left_out != 1)} left out (Solve For Both takes pins only)"
        level = "WARNING"
    if camera.from_clip_note:
        message += f"; {camera.from_clip_note}"
    unkeyed = [w for w in writes if w.unkeyed]
    if unkeyed:
        message += "; " + verify.not_stored_text(unkeyed[0].setup.mover, unkeyed[0].unkeyed)
        level, code = "WARNING", code or "not_keyed"
    moved = verify.store_inputs(writes, verify.frame_now(scene))
    if moved:
        message += "; " + moved
        level, code = "WARNING", code or "targets_not_keyed"
    settings.last_message = message
    return Outcome(True, message, level, code)
