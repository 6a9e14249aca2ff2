"""Photos of one set (tltc.solve(shared=True)): every camera object that uses the active camera's
camera data shares its lens in Blender already (the data holds the focal length and the shift), so
they are solved as one problem (core.solve_views): one focal length (and the lens shift, and the
clips' distortion when solved) shared by all, each camera with its own pins (and its own Clip) and
keeping its own pose. What is solved, and how, is the active camera's setting; each camera's own
set-up is the one every solve goes through (solve_setup.build), so each refuses what it would refuse
alone. Each camera is solved in its own photo's frame (its size can differ: a portrait beside a
landscape), brought into the active camera's frame for the joint solve (_Frame). A camera whose
pins cannot place it with the others' lens is left where it was and named. Every camera is written,
then measured as Blender evaluates it (verify.check_written): when one misses, all are put back."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np

from .. import core
from ..core import envelope
from . import actions, channels, keyframes, numbers, refusals, solve_setup, verify
from .actions import Outcome
from .refusals import Refusal


def set_cameras(scene, cam) -> list:
    """The scene's camera objects that use cam's camera data, cam first."""
    others = [o for o in scene.objects if o.type == "CAMERA" and o.data == cam.data and o != cam]
    return [cam, *sorted(others, key=lambda o: o.name)]


def _one(context, cam, keyframe, solved, from_clip):
    """A camera's own set-up (the active camera's when `solved` is None) with the active camera's
    choice of what is solved, and the camera data values the clips' calibrations set."""
    if solved is None:
        return solve_setup.build(context, keyframe=keyframe, from_clip=from_clip)
    setup = solve_setup.build(context, keyframe=keyframe, camera=cam, from_clip=from_clip)
    mine = dataclasses.replace(solved, lens=setup.solved.lens)
    refusals.check_camera(cam, mine)
    refusals.check_writable(cam, mine, channels.is_constrained(cam, setup.space))
    paths = channels.solved_paths(cam, mine) + [p for p in channels.DATA_PATHS if p in setup.from_clip]
    if keyframe:
        refusals.check_keyable(cam, keyframes.locked_channels(cam, paths), keyframes.muted_channels(cam, paths))
    return dataclasses.replace(setup, solved=mine, paths=paths)


def _setups(context, cameras, keyframe):
    """(set-ups, the cameras left out for having no enabled pins): each camera's own set-up with
    the active camera's choice of what is solved. Raises Refusal."""
    first = solve_setup.build(context, keyframe=keyframe)
    solved = first.solved
    refusals.check_shared(first.cam, solved, first.intr)
    setups, skipped = [first], []
    for cam in cameras[1:]:
        try:
            setups.append(_one(context, cam, keyframe, solved, None))
        except Refusal as e:
            if e.code == "no_pins":
                skipped.append(cam.name)
                continue
            raise
    # One camera data: what the clips' calibrations set is one value for every camera.
    merged, source = {}, {}
    for setup in setups:
        for path, value in setup.from_clip.items():
            if path in merged and abs(merged[path] - value) > 1e-6 * max(1.0, abs(value)):
                raise Refusal(
                    "clips_disagree",
                    f"The clips of cameras '{source[path]}' and '{setup.cam.name}' hold different calibrations of "
                    f"their one camera data '{first.cam.data.name}' ({path} {merged[path]:.4g} and {value:.4g}): set "
                    "their tracking cameras alike (Movie Clip Editor > Track > Camera), or solve each camera on its "
                    "own",
                )
            merged.setdefault(path, value)
            source.setdefault(path, setup.cam.name)
    setups = [s if s.from_clip == merged else _one(context, s.cam, keyframe, None if k == 0 else solved, merged)
              for k, s in enumerate(setups)]  # fmt: skip
    moving = [s.cam.name for s in setups if s.settings.solve_for != "CAMERA"]
    if moving:  # issue 21: the shared lens solves the cameras of one camera data
        raise Refusal(
            "shared_object",
            f"Camera '{moving[0]}' solves its tracked object (Solve For: Object or Both), and Solve Shared Lens solves "
            "cameras: set Solve For to Camera on each, or solve that camera on its own",
        )
    return setups, skipped


@dataclasses.dataclass(frozen=True)
class _Frame:
    """A camera's own photo frame in the active camera's (the joint solve's): pixels about the
    frame's centre scaled by the ratio of the fitted sides, so one focal length in pixels and one
    principal point (the shift, which Blender measures from the centre in units of the fitted
    side) are shared by frames of any size and shape (bridge.camera_data_to_intrinsics)."""

    scale: float
    centre: np.ndarray  # this frame's, core pixels
    common: np.ndarray  # the active camera's frame's centre

    @classmethod
    def of(cls, intr, ref) -> _Frame:
        centre = np.array([intr.width, intr.height]) / 2.0
        return cls(ref.viewfac / intr.viewfac, centre, np.array([ref.width, ref.height]) / 2.0)

    def to_common(self, uv) -> np.ndarray:
        return (np.asarray(uv, dtype=float) - self.centre) * self.scale + self.common

    def from_common(self, uv) -> np.ndarray:
        return (np.asarray(uv, dtype=float) - self.common) / self.scale + self.centre

    def camera_to_common(self, camera: core.Camera) -> core.Camera:
        lens = camera.distortion
        if lens is not None and lens.image_size is not None:  # NUKE's normalising side scales with the frame
            lens = dataclasses.replace(lens, image_size=tuple(self.scale * v for v in lens.image_size))
        pp = tuple(float(v) for v in self.to_common(camera.principal_point))
        return camera.replace(focal=camera.focal * self.scale, principal_point=pp, distortion=lens)

    def camera_from_common(self, camera: core.Camera, own_lens) -> core.Camera:
        """The solved camera in this frame, its lens the solved coefficients on its own frame's lens."""
        lens = None if own_lens is None else dataclasses.replace(own_lens, coefficients=camera.distortion.coefficients)
        pp = tuple(float(v) for v in self.from_common(camera.principal_point))
        return camera.replace(focal=camera.focal / self.scale, principal_point=pp, distortion=lens)


def _joint(setups, frames, starts, settings, options, shared):
    """core.solve_views on the set-ups in the common frame; residuals and errors back in each
    camera's own pixels (a row's weight over its frame's scale, so each pin weighs in its own)."""
    sol = core.solve_views(
        [s.points for s in setups], [fr.to_common(s.targets) for s, fr in zip(setups, frames, strict=True)],
        [fr.camera_to_common(c) for fr, c in zip(frames, starts, strict=True)], shared=shared,
        weights=[s.weights / fr.scale for s, fr in zip(setups, frames, strict=True)], robust=settings.robust,
        threshold=settings.outlier_threshold, **options,
    )  # fmt: skip
    cameras = [fr.camera_from_common(c, s.distortion) for s, fr, c in zip(setups, frames, sol.cameras, strict=True)]
    residuals = [r / fr.scale for r, fr in zip(sol.residuals, frames, strict=True)]
    return sol, cameras, residuals


def _unplaced(setup, errors, inliers, need) -> str:
    """Why the joint solve cannot place this camera ('' when it can): its pins that count are too
    few once the outliers are out, mostly outliers, or far off."""
    counted = setup.weights > 0.0
    n, kept = int(np.count_nonzero(counted)), int(np.count_nonzero(counted & inliers))
    if kept < need or 2 * kept < n:
        return f"{n - kept} of its {n} pins are off by more than the outlier threshold"
    rms = float(np.sqrt(np.mean(errors[counted & inliers] ** 2)))
    if rms > actions.POOR_FIT_PX:
        return f"its pins miss by {numbers.pixels(rms)} rms"
    return ""


def _misfit(setup, errors) -> float:
    """A camera's rms over all its pins that count, outliers too: which camera fits worst."""
    counted = setup.weights > 0.0
    return float(np.sqrt(np.mean(errors[counted] ** 2))) if np.any(counted) else 0.0


def _astray_views(sol) -> dict:
    """{view index: what went wrong} for the views core's envelope names."""
    out = {}
    for w in sol.warnings:
        if w.code in envelope.CODES:
            for k in w.pins:
                out.setdefault(int(k), f"its solve went astray ({actions.ASTRAY.get(w.code, w.code)})")
    return out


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
    settings, data = first.settings, cam.data.name
    frames = [_Frame.of(s.intr, first.intr) for s in setups]
    starts = [s.own_start(settings.robust, settings.outlier_threshold) for s in setups]
    options = first.solved.core_options()
    solved = first.solved
    shared = ("focal",) + ("principal_point",) * solved.shift + ("distortion",) * bool(solved.distortion)
    need = (3 * solved.location + 3 * solved.rotation + 1) // 2  # pins a camera's own pose needs
    placed, left = list(range(len(setups))), {}  # left: {index: why its camera is left where it was}
    while True:  # each round leaves out at least one camera, and the last camera ends it
        chosen = [setups[k] for k in placed]
        try:
            sol, cameras, residuals = _joint(chosen, [frames[k] for k in placed], [starts[k] for k in placed],
                                             settings, options, shared)  # fmt: skip
        except ValueError as e:
            return refused(Outcome.error(f"Cannot solve the cameras of '{data}' together: {e}", "cannot_solve"))
        errors = [np.hypot(r[:, 0], r[:, 1]) for r in residuals]
        inliers = [np.ones(len(e), bool) if sol.inliers is None else np.asarray(sol.inliers[i], bool)
                   for i, e in enumerate(errors)]  # fmt: skip
        if not sol.converged:  # leave out the cameras core names as astray, when some others remain
            why = _astray_views(sol)
            if not why or len(why) == len(chosen):
                break
        else:  # leave out the camera that fits worst of those the lens does not place, while others do
            why = {i: w for i, s in enumerate(chosen) if (w := _unplaced(s, errors[i], inliers[i], need))}
            if len(why) == len(chosen) and not all(w.startswith("its pins miss") for w in why.values()):
                return refused(Outcome.error(
                    f"The pins cannot place the cameras of '{data}' with one lens: "
                    + "; ".join(f"'{s.cam.name}': {why[i]}" for i, s in enumerate(chosen))
                    + ". The cameras are unchanged: check the pins' targets, or solve each camera on its own",
                    "cannot_place",
                ))
            if not why or len(why) == len(chosen):
                break
            worst = max(why, key=lambda i: _misfit(chosen[i], errors[i]))
            why = {worst: why[worst]}
        left.update((placed[i], w) for i, w in why.items())
        placed = [k for i, k in enumerate(placed) if i not in why]
    if not sol.converged:
        astray = [w.message for w in sol.warnings if w.code in envelope.CODES]
        what = f"failed: {'; '.join(astray)}" if astray else f"did not converge ({sol.message})"
        return refused(Outcome.error(
            f"The joint solve of the cameras of '{data}' {what}; rms {numbers.pixels(sol.rms)}. The cameras are "
            "unchanged: check the pins' targets, or solve each camera on its own",
            "not_converged",
        ))
    chosen = [setups[k] for k in placed]
    frame = verify.frame_now(context.scene)
    writes, expected = [], []
    try:  # every camera placed written (and keyed), then every one measured as Blender evaluates it
        for i, setup in enumerate(chosen):
            one = SimpleNamespace(camera=cameras[i], errors=errors[i], inliers=inliers[i])
            written, e = actions.write_solution(setup, one, keyframe=keyframe, frame=frame)
            writes.append(written)
            expected.append(e)
        measured = [m.errors for m in verify.check_written(context, writes, expected)]
    except Refusal as e:
        for written in reversed(writes):
            written.undo(context.view_layer)
        context.view_layer.update()
        return refused(Outcome.refused(e))
    total2, count, outliers, worst = 0.0, 0, [], []
    for i, (setup, err) in enumerate(zip(chosen, measured, strict=True)):
        actions.set_pin_errors(setup, err, inliers[i])
        used = inliers[i] & (setup.weights > 0.0)
        total2 += float(np.sum(err[used] ** 2))
        count += int(np.count_nonzero(used))
        rms = float(np.sqrt(np.mean(err[used] ** 2))) if np.any(used) else 0.0
        _record(setup, sol, rms, first.intr)
        outliers += [f"{setup.pins.label(int(j))} of '{setup.cam.name}'" for j in np.flatnonzero(~inliers[i])]
        worst += [(float(e), f"{setup.pins.label(int(j))} of '{setup.cam.name}'")
                  for j, e in enumerate(np.where(used, err, 0.0))]  # fmt: skip
    for k in left:  # where they were, with the lens they share: their pins measured as they are now
        setup = setups[k]
        err = actions.measure_written(setup)
        actions.set_pin_errors(setup, err, np.ones(len(err), bool))
        used = setup.weights > 0.0
        _record(setup, sol, float(np.sqrt(np.mean(err[used] ** 2))) if np.any(used) else 0.0, first.intr)
    rms = math.sqrt(total2 / count) if count else 0.0
    lens = ""
    if solved.focal:  # in the common frame: the active camera's
        sd = (sol.sigma or {}).get("focal")
        intr, focal = first.intr, sol.cameras[0].focal
        lens = f" {intr.focal_to_blender(focal):.4g} mm"
        lens += f" ± {numbers.plain(intr.focal_sigma_to_blender(sd, focal))}" if sd else ""
    n = len(chosen)
    cameras_text = f"{n} camera{'s' * (n != 1)}" + (f" of the {len(setups)}" if left else "")
    figures = (f"rms {numbers.pixels(rms)} over {count} pins, {sol.iterations} iteration{'s' * (sol.iterations != 1)}"
               f"{', keyed' if keyframe else ''}")  # fmt: skip
    poor = actions.poor_fit(rms, context.scene, cam)  # in the photo's own pixels
    level = "INFO"
    if poor:
        worst.sort(key=lambda t: -t[0])
        named = ", ".join(f"{label} {numbers.pixels(e)}" for e, label in worst[: actions.WORST_SHOWN])
        message = (f"The pins cannot all be matched: {cameras_text} sharing '{data}' are at the best fit with one "
                   f"lens{lens}, {figures}; largest errors: {named}. Check those pins' targets and points")  # fmt: skip
        level = "WARNING"
    else:
        message = f"Solved {cameras_text} sharing '{data}' with one lens{lens}: {figures}"
    if left:
        names = "; ".join(f"'{setups[k].cam.name}' ({w})" for k, w in sorted(left.items()))
        them = "they were" if len(left) > 1 else "it was"
        message += (f"; left where {them}, the others' lens does not place {'them' if len(left) > 1 else 'it'}: "
                    f"{names}. Check {'their' if len(left) > 1 else 'its'} pins' targets, or solve "
                    f"{'each' if len(left) > 1 else 'it'} on its own")  # fmt: skip
        level = "WARNING"
    if skipped:
        message += f"; {', '.join(repr(s) for s in skipped)} left as {'they are' if len(skipped) > 1 else 'it is'} "
        message += "(no enabled pins)"
        level = "WARNING"
    if outliers:
        message += actions.outliers_text(outliers)
        level = "WARNING"
    if first.from_clip_note:
        message += f"; {first.from_clip_note}"
    code = "poor_fit" if poor else ""
    unkeyed = [w for w in writes if w.unkeyed]
    if unkeyed:  # shown now, put back by the next frame change
        message += "; " + verify.not_stored_text(unkeyed[0].setup.cam, unkeyed[0].unkeyed)
        if len(unkeyed) > 1:
            message += f" (and the same for {len(unkeyed) - 1} other camera{'s' * (len(unkeyed) > 2)})"
        level, code = "WARNING", code or "not_keyed"
    moved = verify.store_inputs(writes, frame)
    if moved:
        message += "; " + moved
        level, code = "WARNING", code or "targets_not_keyed"
    for setup in setups:
        setup.settings.last_message = message
    return Outcome(True, message, level, code)


def _record(setup, sol, rms, intr) -> None:
    """A camera's figures after the joint solve: its rms as written, the shared lens's sigmas (in
    the joint solve's frame, whose intrinsics are `intr`)."""
    settings = setup.settings
    settings.last_rms = rms
    settings.last_iterations = sol.iterations
    actions.record_joint(settings, sol, intr)
    settings.last_prior_deviation = (0.0, 0.0)
