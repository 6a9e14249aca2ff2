"""Solve Animation with Solve For Both (issue 21): the camera's run and its tracked object's, one
problem with one lens. Each part reads its own frames as a Fixed run reads them (shot.ShotRun: its pins,
targets, weights and a warm-started start camera per frame), the two in step; then every frame of both
is solved as one core.solve_views problem, the camera's frames one chain and the object's views (the
camera in the object's frame, tltc_addon.rig) another, with one focal length (and shift, and the clip's
distortion when solved) shared by all. Smoothing runs along each chain: the camera's motion in the
world, and the camera's motion relative to the object. The object is written through the camera as
solved on each frame; both are keyed, then both measured on every frame as Blender evaluates them.
With a focal length per frame (Zoom, Per Frame) a frame's two views share that frame's (core.solve_views'
frames); Per Frame, which ties nothing else between frames, solves each frame's pair alone where all the
frames at once do not converge.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np

from .. import core
from . import actions, bridge, channels, numbers, plate, refusals, verify
from .animation import ON_TARGET_PX, AnimationOutcome, FrameFailure, failure_text, plan, stopped_text
from .both import joint_options, shared_names
from .modes import FIXED, LENS_NAMES, OBJECT, PER_FRAME, ZOOM
from .refusals import Refusal
from .shot import ShotRun


class BothRun:
    """Solve Animation's contract (start, step, done, finish, progress_line) over the two parts."""

    @classmethod
    def prepare(cls, context, *, frame_start: int, frame_end: int, mode: str, lens_mode=None) -> BothRun:
        """The two parts' runs, checked (Refusal, with the scene as it was)."""
        camera = plan(context, frame_start=frame_start, frame_end=frame_end, mode=mode, lens_mode=lens_mode)
        solved = camera.setup.solved
        why = ""
        if camera.lens_mode == ZOOM and camera.cam.tltc.focal_smoothing > 0.0:
            why = "a Zoom with Focal Smoothing (set it to 0)"
        elif camera.lens_mode != FIXED and solved.shift:
            name = LENS_NAMES[camera.lens_mode]
            why = f"a {name} lens with Lens Shift solved (hold the shift, or set the Lens to Fixed)"
        if why:
            camera.scene.frame_set(camera.original_frame[0], subframe=camera.original_frame[1])
            raise Refusal(
                "both_lens_mode",
                f"Solve For Both does not solve {why} in this version: the frame's camera and object views share "
                "one focal length, nothing else per frame",
            )
        try:
            obj = plan(context, frame_start=frame_start, frame_end=frame_end, mode=mode, lens_mode=camera.lens_mode,
                       part=OBJECT)  # fmt: skip
        except Refusal:  # the scene back on the frame it was on before the camera's plan moved it
            camera.scene.frame_set(camera.original_frame[0], subframe=camera.original_frame[1])
            raise
        self = cls()
        self.requested, self.mode = camera.requested, camera.lens_mode
        self.runs = (ShotRun.start(camera), ShotRun.start(obj))
        self.runs[1].checks_camera = False  # the camera's part checks the camera on each frame, before it
        # the lens (and shift) the two parts share is the camera's to key and to put back: a frame the object
        # misses puts back the object's keys there, not the lens the camera's pins are kept through
        obj_keys = self.runs[1].keys
        obj_keys.paths = [p for p in obj_keys.paths if p not in channels.DATA_PATHS]
        self.pair_options = joint_options(camera.setup.solved, (1, 1))
        return self

    @property
    def done(self) -> bool:
        return self.runs[0].done

    @property
    def index(self) -> int:
        return self.runs[0].index

    @property
    def frames(self):
        return self.runs[0].frames

    @property
    def lens_mode(self) -> str:
        return self.mode

    def step(self, context) -> bool:
        cam_run, obj_run = self.runs
        cam_run.step(context)
        # the same frame, evaluated once, the camera's intrinsics as the camera's part read them
        obj_run.step(context, evaluated=True, intr=cam_run.intrs[cam_run.index - 1])
        return not self.done

    def progress_line(self) -> str:
        return self.runs[0].progress_line()

    def finish(self, *, stopped: bool = False) -> AnimationOutcome:
        cam_run, obj_run = self.runs
        cam, settings = cam_run.cam, cam_run.cam.tltc
        obj = obj_run.mover
        what = f"camera '{cam.name}' and '{obj.name}'"
        if stopped and (self.mode != PER_FRAME or self.index == 0):  # Per Frame keeps the frames it read, solved
            cam_run._restore_frame()
            text = (f"Stopped while reading frames {cam_run.frame_start}-{cam_run.frame_end}: nothing keyed, {what} "
                    "are unchanged (the shot is solved as a whole)")  # fmt: skip
            actions.clear_record(cam, text)
            return AnimationOutcome(False, text, "WARNING", "stopped", stopped=True)
        done = self.index  # the frames read (all of them unless stopped)
        last = int(cam_run.frames[done - 1])
        # the frames both parts read: each frame's two views
        frames = sorted({v.index for v in cam_run.views} & {v.index for v in obj_run.views})
        for run in self.runs:  # a frame one part could not read is not solved for the other either
            run.views = [v for v in run.views if v.index in frames]
        failures = self._failures()
        failed = failure_text(failures, "camera and object")
        sol, inliers, refused = cam_run.solved_jointly(
            self._solve_joint, bool(frames), failed, f"{what} over frames {cam_run.frame_start}-{cam_run.frame_end}",
            f"{what} are unchanged", "both are unchanged. Check the pins' targets",
        )  # fmt: skip
        if refused is not None:
            return refused
        if len(cam_run.views) < len(frames):  # Per Frame's pairs left out frames that do not converge
            frames = [v.index for v in cam_run.views]
            failures = self._failures()
            failed = failure_text(failures, "camera and object")
        n = len(frames)
        parts = [_part(sol, 0, n), _part(sol, n, 2 * n)]
        try:
            lens = refusals.clip_values(cam, sol.cameras[0], cam_run.setup.solved,
                                        np.concatenate([v.targets for v in cam_run.views + obj_run.views]))  # fmt: skip
            cam_run._key_values(parts[0])
            self._through_camera(parts[0])
            obj_run._key_values(parts[1])
        except (Refusal, FrameFailure) as e:
            return cam_run._error(str(e), getattr(e, "code", "not_finite"))
        span = (cam_run.frame_start, last)
        keys = [verify.Keys(cam, run.keys.paths, run.mover) for run in self.runs]
        for run in self.runs:
            run.keys.write(cam, done, span, run.mover)
        if lens:
            plate.write(settings.clip, lens)
        for run, part, inl in zip(self.runs, parts, inliers, strict=True):
            run.expected = run._expected(part, inl)
        checked = verify.check_runs(cam_run.scene, cam_run.view_layer,
                                    [(run.setup, run.expected, k) for run, k in zip(self.runs, keys, strict=True)],
                                    span)  # each frame evaluated once for both  # fmt: skip
        tallied = [run.tallied(m, u) for run, (m, u) in zip(self.runs, checked, strict=True)]
        measured, undone = [t[0] for t in tallied], [t[1] for t in tallied]
        if any(all(m is None for m in got) for got in measured):
            for run, k in zip(reversed(self.runs), reversed(keys), strict=True):
                k.restore()
                run.view_layer.update()
                channels.restore(run.cam, run.saved, run.mover)
            cam_run._restore_frame()
            text = (f"Solve Animation kept no frame: {what} are unchanged" + verify.undone_text(cam, undone[0])
                    + verify.undone_text(obj, undone[1]))  # fmt: skip
            actions.clear_record(cam, text)
            return AnimationOutcome.error(text, "written_differs")
        outliers = cam_run._tally(parts[0], inliers[0], measured[0])
        counts = np.array([p.outlier_frames for p in cam_run.setup.pins.collection], dtype=np.int32)
        outliers += obj_run._tally(parts[1], inliers[1], measured[1])
        collection = cam_run.setup.pins.collection
        merged = np.array([p.outlier_frames for p in collection], dtype=np.int32)
        merged[cam_run.setup.pins.rows] = counts[cam_run.setup.pins.rows]  # the second tally cleared the first's
        collection.foreach_set("outlier_frames", merged)
        for run in self.runs:
            run.tally.write_errors(run.setup.pins, settings)
        err2 = sum(float(r.tally.err2.sum()) for r in self.runs)
        seen = sum(int(r.tally.seen.sum()) for r in self.runs)
        settings.last_rms = math.sqrt(err2 / seen) if seen else -1.0
        settings.last_iterations = sol.iterations
        cam_run._record(sol)
        cam_run._restore_frame()
        if cam_run.setup.solved.lens:
            plate.agree(cam_run.scene, cam, cam_run.setup.clip_parts)
        kept = n - len({u.frame for u in undone[0]} | {u.frame for u in undone[1]})
        lens_text = cam_run._lens_text(parts[0])  # a Fixed lens's focal length
        name = LENS_NAMES[self.mode]
        text = (f"Solved {what} on {kept} of frames {span[0]}-{span[1]} with a {name} lens{lens_text}, rms "
                f"{numbers.pixels(settings.last_rms)}")  # fmt: skip
        if stopped:  # as a Per Frame run of the camera says it
            text = stopped_text(text, span[0], last, cam_run.frame_end)
        text += outliers + failed
        text += verify.undone_text(cam, undone[0]) + verify.undone_text(obj, undone[1])
        poor = actions.poor_fit(settings.last_rms, cam_run.scene, cam)
        if poor:
            text = "The pins cannot all be matched: " + text[0].lower() + text[1:]
        settings.last_message = text
        level = "WARNING" if (failures or outliers or poor or any(undone) or stopped) else "INFO"
        return AnimationOutcome(True, text, level, "poor_fit" if poor else "", frames=span, failures=failures,
                                undone=undone[0] + undone[1], stopped=stopped)  # fmt: skip

    def _failures(self) -> list:
        """(frame, reason) once for each frame either part could not read, the reason named by the part."""
        cam_run, obj_run = self.runs
        found = {}
        for run, who in ((cam_run, f"camera '{cam_run.cam.name}'"), (obj_run, f"'{obj_run.mover.name}'")):
            for frame, reason in run.tally.failures:
                found.setdefault(frame, []).append(f"{who}: {reason}")
        return [(frame, "; ".join(reasons)) for frame, reasons in sorted(found.items())]

    def _solve_joint(self) -> tuple:
        """(core.ViewsSolution over the camera's views then the object's, per view inliers)."""
        cam_run, obj_run = self.runs
        settings, solved = cam_run.cam.tltc, cam_run.setup.solved
        views = cam_run.views + obj_run.views
        options = joint_options(solved, (len(cam_run.views), len(obj_run.views)))
        chains = np.repeat([0, 1], len(cam_run.views))
        inliers = [v.inliers if settings.robust else np.ones(len(v.active), bool) for v in views]
        if self.mode == FIXED:  # one lens for every view
            common = dict(shared=shared_names(solved), smoothing=settings.smoothing)
        else:  # each frame's focal, its two views sharing it (core.solve_views' frames; Per Frame: nothing else
            smoothing = settings.smoothing if self.mode == ZOOM else 0.0  # ties the frames, all in one problem)
            common = dict(shared=(), smoothing=smoothing, frames=np.array([v.index for v in views]))
        common.update(chains=chains, **options)
        points, targets, starts = [v.points for v in views], [v.targets for v in views], [v.start for v in views]
        if settings.robust:
            sol = core.solve_views(points, targets, starts, weights=[v.weights for v in views], robust=True,
                                   threshold=settings.outlier_threshold, inliers=inliers, **common)  # fmt: skip
            found = sol, _halves(list(sol.inliers))
        else:
            weights = [np.where(inl, v.weights, 0.0) for v, inl in zip(views, inliers, strict=True)]
            found = core.solve_views(points, targets, starts, weights=weights, **common), _halves(inliers)
        if self.mode == PER_FRAME and not found[0].converged:
            # nothing ties one frame to another: where all of them at once do not converge, each frame's pair
            # alone, so that one frame's trouble is that frame's (as a per-frame run of the camera has it: a
            # frame whose pair does not converge keeps the previous frame, and is named)
            n = len(cam_run.views)  # (the camera's views, then the object's, as `inliers`)
            pairs = [self._pair(a, b, inliers[k], inliers[n + k])
                     for k, (a, b) in enumerate(zip(cam_run.views, obj_run.views, strict=True))]  # fmt: skip
            usable = [_usable(p[0]) for p in pairs]
            if any(usable) and not all(usable):
                for view, (sol, _), ok in zip(cam_run.views, pairs, usable, strict=True):
                    if not ok:
                        obj_run.tally.failed(int(cam_run.frames[view.index]),
                                             f"its pose does not converge with the camera's there ({sol.message})")
                cam_run.views = [v for v, ok in zip(cam_run.views, usable, strict=True) if ok]
                obj_run.views = [v for v, ok in zip(obj_run.views, usable, strict=True) if ok]
                pairs = [p for p, ok in zip(pairs, usable, strict=True) if ok]
            return self._gathered(pairs, cam_run.views + obj_run.views, settings.outlier_threshold)
        return found

    def _pair(self, a, b, ia, ib) -> tuple:
        """Per Frame, where all frames in one problem did not converge: a frame's camera and object views
        solved as one small problem, their focal shared (the same optimum as every frame in one problem with
        frames=, which nothing else couples without smoothing): (core.ViewsSolution, the two views' inliers)."""
        settings, options = self.runs[0].cam.tltc, self.pair_options
        pair = ([a.points, b.points], [a.targets, b.targets], [a.start, b.start])
        if settings.robust:
            sol = core.solve_views(*pair, shared=("focal",), weights=[a.weights, b.weights], robust=True,
                                   threshold=settings.outlier_threshold, inliers=[ia, ib], **options)  # fmt: skip
            return sol, list(sol.inliers)
        sol = core.solve_views(*pair, shared=("focal",), weights=[np.where(ia, a.weights, 0.0),
                                                                  np.where(ib, b.weights, 0.0)], **options)
        return sol, [ia, ib]

    @staticmethod
    def _gathered(pairs, views, threshold) -> tuple:
        """The frames' pairs as one solution (the camera's views, then the object's: `views`) and its
        inliers; the pins they left out in one warning, as one joint solve gives it."""
        found, used = [p[0] for p in pairs], [p[1] for p in pairs]
        inliers = [u[0] for u in used] + [u[1] for u in used]
        left_out = core.outliers_warning([(v.weights > 0.0) & ~np.asarray(inl, bool)
                                          for v, inl in zip(views, inliers, strict=True)], threshold)  # fmt: skip
        warnings = tuple(w for f in found for w in f.warnings if left_out is None or w.code != left_out.code)
        warnings += (left_out,) if left_out is not None else ()
        first = [f.cameras[0] for f in found] + [f.cameras[1] for f in found]
        residuals = [f.residuals[0] for f in found] + [f.residuals[1] for f in found]
        h2 = np.concatenate([(r * r).sum(axis=1) for r in residuals]) if residuals else np.zeros(0)
        bad = [f.message for f in found if not _usable(f)]  # as a per-frame run
        sol = SimpleNamespace(
            cameras=tuple(first), residuals=tuple(residuals), converged=not bad, sigma=None,
            warnings=warnings, iterations=sum(f.iterations for f in found),
            rms=float(np.sqrt(h2.mean())) if h2.size else 0.0, message=bad[0] if bad else "",
        )  # fmt: skip
        return sol, [[u[0] for u in used], [u[1] for u in used]]

    def _through_camera(self, camera_part) -> None:
        """The object's frames written through the camera as solved there (the previous frame's camera
        where the camera's frame was not solved, as the camera's keys hold it)."""
        cam_run, obj_run = self.runs
        solved_at = {v.index: c for v, c in zip(cam_run.views, camera_part.cameras, strict=True)}
        previous = None
        for i, pose in enumerate(obj_run.poses):
            previous = solved_at.get(i, previous)
            if pose is not None and previous is not None:
                obj_run.poses[i] = dataclasses.replace(pose, camera=bridge.core_to_world(previous))


def _usable(sol) -> bool:
    """A pair's solve a frame can take (as a per-frame run takes a frame's)."""
    return sol.converged or sol.rms <= ON_TARGET_PX


def _halves(items) -> list:
    n = len(items) // 2
    return [items[:n], items[n:]]


def _part(sol, lo, hi) -> SimpleNamespace:
    """The views lo..hi of a joint solution, as a run reads one (cameras, residuals, sigma, warnings)."""
    return SimpleNamespace(cameras=sol.cameras[lo:hi], residuals=sol.residuals[lo:hi], sigma=sol.sigma,
                           warnings=sol.warnings, iterations=sol.iterations, rms=sol.rms)  # fmt: skip
