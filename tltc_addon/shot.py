"""A run with one lens for the whole shot (cam.tltc.lens_mode FIXED, or AUTO on footage) or a zoom
(ZOOM): tltc.solve_animation solving the range as one problem (core.solve_views).

It goes in three parts, so nothing is keyed half-way:
1. `step` reads one frame after the other (frame_set, the pins' points, targets and weights, as a
   per-frame run does) with a start camera from a warm-started per-frame solve (a one-off from the
   pins alone, core.initialize, where the warm chain breaks); progress shows and Esc stops here,
   leaving the scene as it was;
2. `finish` solves every frame read as one joint least-squares problem: with a FIXED lens one focal
   length, and the clip's distortion coefficients and the lens shift when they are solved, shared
   by every frame; with a ZOOM a focal length per frame kept smooth by cam.tltc.focal_smoothing;
   camera motion smoothed by cam.tltc.smoothing (both in core.solve_views' units); with
   cam.tltc.robust, each frame's outlying pins (a track that jumps there) left out on that frame;
3. then keys every frame at once (KeyBuffer), writes the solved distortion into the clip's tracking
   camera and each pin's outlier frames, in the one undo step of the operator.
A frame that cannot be read (no pin active, too few pins for a pose, a vertex a modifier removes)
keeps the previous frame's camera and is reported, as in a per-frame run.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .. import core
from ..core import significance
from . import actions, channels, numbers, pins, plate, refusals, verify
from .animation import (
    ON_TARGET_PX,
    AnimationOutcome,
    AnimationRun,
    FrameFailure,
    run_notes,
)
from .modes import AUTO, FIXED, LENS_NAMES, ZOOM
from .refusals import Refusal

# The joint solve's warnings a run reports (as a single solve reports its own): what the pins
# cannot determine of the lens, and a prior they disagree with.
REPORTED = ("distortion_unconstrained", "focal_prior_disagrees", "roll_prior_disagrees")
OUTLIERS_SHOWN = 6
BATCH = 16  # frames read through a lens before their start solves: their targets undistorted in one call
# A zoom is taken (Auto) or one focal length called rejected (Fixed) when the zoom fits better at
# this level of the F test on the two costs (core.significance).
ZOOM_LEVEL = 0.99
# A zoom must also leave this much less rms than one focal length (px): below it no one could see the
# difference, and on exact targets both fits are at float32 round-off, where F is noise.
ZOOM_MIN_GAIN_PX = 0.02
# A frame whose pins all agree with the start carried on from the frames before (within AGREE of the
# outlier threshold, in front) starts the joint solve there, without its own solve, up to CARRIED frames in
# a row (ShotRun.start_view): the joint solve is the exact one, and the frames' own solves keep the carried
# start from drifting.
# Half the threshold: a pin just over it (an outlier the frame's own robust solve leaves out) is then over
# the bound too unless the carried start is off by half the threshold towards it; within the whole
# threshold, a start a pixel or two off let a 9.5 px outlier in, and the joint solve bent the frame to it.
CARRIED = 16
AGREE = 0.5


@dataclass
class View:
    """One frame read for the joint solve: its place in the run's frames, the pins active there
    (places in the pin set), their points (k, 3), targets (k, 2 core pixels) and weights, and the
    frame's start camera."""

    index: int
    active: np.ndarray
    points: np.ndarray
    targets: np.ndarray
    weights: np.ndarray
    start: core.Camera
    inliers: np.ndarray  # (k,) bool: the pins the frame's own robust solve kept (all when not robust)


class ShotRun(AnimationRun):
    """AnimationRun's contract (start, step, done, finish, progress_line) for a joint run."""

    def _begin(self) -> None:
        self.own = self._own(self.lens_mode)
        self.views: list[View] = []  # the frames read, with their start cameras
        self.pending: list[View] = []  # read, their start cameras not yet solved
        lens = self.setup.distortion
        self.batch = BATCH if lens is not None and not lens.identity else 1
        n = len(self.frames)
        self.poses = [None] * n  # rig.Pose at each frame: what its channels are written through
        self.intrs = [None] * n
        self.carried = 0  # frames in a row that start where the frames before carry them (start_view)

    def step(self, context, evaluated: bool = False, intr=None) -> bool:
        """Read the next frame (and solve the start cameras of the frames read); True while frames remain.
        evaluated: the scene is at that frame already (Solve For Both's second run, in step), and intr the
        camera's intrinsics there when read already (or None)."""
        view = self.read(context, evaluated, intr)
        if view is not None:
            self.pending.append(view)
        if len(self.pending) >= self.batch or self.done:
            self._flush()
        return not self.done

    def read(self, context, evaluated: bool = False, intr=None) -> View | None:
        """Read the next frame (its start camera not solved): its View, or None for a frame that cannot be
        solved (noted in the tally)."""
        frame = int(self.frames[self.index])
        if not evaluated:
            self.scene.frame_set(frame)
        view = None
        try:
            pose = self.poses[self.index] = self.setup.pose_now()
            intr = self.intrs[self.index] = self.setup.intrinsics_now() if intr is None else intr
            view = self._read(context, frame, pose, intr)
        except (FrameFailure, Refusal, ValueError) as e:
            self._flush()  # the frames before this one carry the warm start up to it
            self.tally.failed(frame, str(e))
            self.warm.failed()
        self.index += 1
        return view

    def _read(self, context, frame, pose, intr) -> View:
        active, points, targets, weights, intr, start = self._frame_problem(context, frame, pose, intr)
        if 2 * len(active) < self.own:
            need = (self.own + 1) // 2
            raise FrameFailure(f"{len(active)} pin{'s' * (len(active) != 1)} active, a frame's pose needs {need}")
        return View(self.index, active, points, targets, weights, start, np.ones(len(active), bool))

    def _flush(self) -> None:
        """Solve the start cameras of the frames read since the last flush, in order (through a
        lens, their targets undistorted in one call: the lens is the same, and the focal length
        it is normalised by barely moves over BATCH frames)."""
        pending, self.pending = self.pending, []
        if not pending:
            return
        lens, parts = self.setup.distortion, [None] * len(pending)
        if lens is not None and not lens.identity:
            prev = self.warm.predicted()
            try:
                pinhole = lens.undistort(np.concatenate([v.targets for v in pending]), prev.focal,
                                         prev.principal_point, prev.aspect)  # fmt: skip
                parts = np.split(pinhole, np.cumsum([len(v.targets) for v in pending])[:-1])
            except ValueError:  # outside where the lens can be inverted: each frame on its own
                pass
        for view, pinhole in zip(pending, parts, strict=True):
            self.start_view(view, pinhole)
            self.views.append(view)

    def start_view(self, view: View, pinhole=None) -> None:
        """The frame's start camera and first inliers, from its own solve warm-started by the frames
        before (in what is solved; the rest is the scene's at the frame, as read); or that warm start
        itself, every pin its inlier, where it carries on a motion (two frames solved or carried in a row),
        every pin agrees with it (AGREE) and the last CARRIED frames did not all start so."""
        start = self.warm.start(view.start, self.setup.solved)
        if self.warm.moving and self.carried < CARRIED and \
                agrees(start, view, AGREE * self.cam.tltc.outlier_threshold):  # fmt: skip
            self.carried += 1
            view.start, view.inliers = start, np.ones(len(view.active), bool)
            self.warm.solved(start)
            return
        after_carried, self.carried = self.carried > 0, 0
        try:
            sol = self._start_solve(view.points, view.targets, start, view.weights, pinhole)
        except ValueError:
            sol = None
        view.start = start
        if sol is not None and sol.degenerate is None and not sol.behind and (sol.converged or sol.rms <= ON_TARGET_PX):
            # after carried frames the motion is measured again from two frames solved in a row (a carried
            # start's drift would otherwise pass into the speed, and grow with every round)
            self.warm.solved(sol.camera, fresh=after_carried)
            view.start = sol.camera.replace(distortion=start.distortion)
            if sol.inliers is not None and 2 * int(np.count_nonzero(sol.inliers)) >= self.own:
                view.inliers = np.asarray(sol.inliers, bool)
        else:  # the frame on its own cannot settle the camera (the lens shared with the others may):
            self.warm.failed()  # it starts where the previous frames carry it, the next from anywhere

    def _start_solve(self, points, targets, start, weights, pinhole=None) -> core.Solution:
        """The frame solved on its own, for the joint solve's start, its lens held (the joint solve
        solves it): through the clip's lens, the targets undistorted by the lens (`pinhole`, or
        here) and solved as a pinhole (core's fast path; the joint solve is the exact one)."""
        options = self.setup.solved.core_options()
        options.pop("solve_distortion", None)
        options.pop("priors", None)
        options["lock"] = tuple(dict.fromkeys((*options["lock"], "distortion")))
        lens = start.distortion
        if lens is not None and not lens.identity:
            try:
                if pinhole is None:
                    pinhole = lens.undistort(targets, start.focal, start.principal_point, start.aspect)
                targets, start = pinhole, start.replace(distortion=None)
            except ValueError:  # outside where the lens can be inverted: through the lens
                pass
        settings = self.cam.tltc
        return core.solve(points, targets, start, weights=weights, restart=not self.warm.warm,
                          robust=settings.robust, threshold=settings.outlier_threshold, **options)  # fmt: skip

    def _own(self, lens_mode) -> int:
        """The unknowns of each frame's own: its pose, and with a zoom its focal (and shift)."""
        solved, zoom = self.setup.solved, lens_mode == ZOOM
        return 3 * solved.location + 3 * solved.rotation + (zoom and solved.focal) + 2 * (zoom and solved.shift)

    def progress_line(self) -> str:
        done = self.index
        return f"tltc: read frame {int(self.frames[done - 1])} ({done}/{len(self.frames)})"

    def finish(self, *, stopped: bool = False) -> AnimationOutcome:
        """Solve every frame read as one problem and key them all; stopped: key nothing."""
        cam, settings, tally = self.cam, self.cam.tltc, self.tally
        name = LENS_NAMES[self.lens_mode]
        if stopped:
            self._restore_frame()
            where = int(self.frames[self.index - 1]) if self.index else self.frame_start
            text = (
                f"Stopped at frame {where} while reading frames {self.frame_start}-{self.frame_end}: nothing keyed, "
                f"{actions.unchanged(self.setup)} (a {name} lens is solved over the whole range at once)"
            )
            outcome = AnimationOutcome(False, text, "WARNING", "stopped", stopped=True)
            outcome.failures = list(tally.failures)
            actions.clear_record(cam, text)
            return outcome
        unchanged = actions.unchanged(self.setup)
        sol, inliers, refused = self.solved_jointly(
            self._solve_joint, bool(self.views), tally.failure_text(), f"frames {self.frame_start}-{self.frame_end}",
            unchanged, f"{unchanged}. Check the pins' targets, or set the Lens to Per Frame",
        )  # fmt: skip
        if refused is not None:
            return refused
        verdict = self._zoom_test(sol, inliers) if self.lens_mode == FIXED else None
        rejected = verdict is not None and verdict[0].better
        if rejected and self.requested == AUTO:  # the data ask for a zoom: the run is one
            zoom = self._solve_joint(ZOOM, starts=list(verdict[1].cameras))
            if zoom[0].converged:
                self.lens_mode, self.own, (sol, inliers), rejected = ZOOM, self._own(ZOOM), zoom, False
                name = LENS_NAMES[ZOOM]
        try:
            lens = refusals.clip_values(cam, sol.cameras[0], self.setup.solved,
                                        np.concatenate([v.targets for v in self.views]))  # fmt: skip
            self._key_values(sol)
        except (Refusal, FrameFailure) as e:
            return self._error(str(e), getattr(e, "code", "not_finite"))
        # Everything checked: write it, then measure every frame as Blender evaluates it.
        keys = verify.Keys(cam, self.setup.paths, self.mover)
        self.keys.write(cam, len(self.frames), (self.frame_start, self.frame_end), self.mover)
        if lens:
            plate.write(settings.clip, lens)
        self.expected = self._expected(sol, inliers)
        measured, undone = self._check(keys, (self.frame_start, self.frame_end))
        if all(m is None for m in measured):
            return self._none_kept(keys, undone)
        outliers = self._tally(sol, inliers, measured)
        tally.iterations = sol.iterations  # of the joint solve
        tally.write_errors(self.setup.pins, settings)
        self._record(sol)
        self._restore_frame()
        if self.setup.solved.lens:  # the clip's tracking camera agrees with the frame shown
            plate.agree(self.scene, cam, self.setup.clip_parts)
        evidence = self._evidence(verdict)
        if self.requested == AUTO:
            self._record_auto(verdict, evidence)
        verb = "Keyed" if rejected else "Solved"
        kept = len(self.views) - len(undone)
        text = (f"{verb} {actions.solved_name(self.setup)} on {kept} of frames {self.frame_start}-{self.frame_end} "
                f"with a {name} lens{self._lens_text(sol)}, rms {numbers.pixels(settings.last_rms)}")  # fmt: skip
        if self.requested == AUTO and self.lens_mode == ZOOM:
            text += f"; Auto chose a zoom: {evidence}"
        text += outliers + tally.failure_text() + verify.undone_text(self.mover, undone) + run_notes(self.setup)
        said = [w.message for w in sol.warnings if w.code in REPORTED]
        text += "".join(f"; {m}" for m in said)
        poor = actions.poor_fit(settings.last_rms, self.scene, cam)
        code = "poor_fit" if poor else ""
        if poor:  # keyed, as a single solve writes its best fit, but not called solved
            zoom = " (a zooming lens? set the Lens to Zoom)" if self.lens_mode == FIXED else ""
            tail = f" ({evidence})" if rejected else ""
            text = f"The pins cannot all be matched{zoom}{tail}: " + text[0].lower() + text[1:]
        elif rejected:  # keyed as asked, but the data reject one focal length
            text = f"A zoom fits the shot better: {evidence}; set the Lens to Zoom or Auto. " + text
            code = "zoom_fits_better"
        settings.last_message = text
        shared = actions.shared_data_note(self.setup)
        level = "WARNING" if (tally.failures or outliers or poor or rejected or said or undone or shared) else "INFO"
        return AnimationOutcome(
            True, text, level, code, frames=(self.frame_start, self.frame_end), failures=list(tally.failures),
            undone=list(undone),
        )

    def solved_jointly(self, solve, any_frame: bool, failed: str, what: str, unchanged: str, stuck: str) -> tuple:
        """(solution, inliers, None) of solve(), the joint solve of the frames read, or (None, None, the
        refusal) when no frame was read (any_frame False; `failed` the frames' failures), core refuses the
        problem, or it does not converge; `what` the frames solved, `unchanged` what stays as it was, `stuck`
        what the refusal of a joint solve that did not converge ends with."""
        if not any_frame:
            return None, None, self._error(f"Solve Animation solved no frame: {unchanged}" + failed, "no_frame_solved")
        try:
            sol, inliers = solve()
        except ValueError as e:
            return None, None, self._error(f"Cannot solve the frames together: {e}; {unchanged}", "cannot_solve")
        if not sol.converged:
            text = (f"The joint solve of {what} did not converge ({sol.message}; rms {numbers.pixels(sol.rms)}): "
                    f"{stuck}")  # fmt: skip
            return None, None, self._error(text, "not_converged")
        return sol, inliers, None

    def _error(self, text, code) -> AnimationOutcome:
        self._restore_frame()
        outcome = AnimationOutcome.error(text, code)
        outcome.failures = list(self.tally.failures)
        actions.clear_record(self.cam, text)
        return outcome

    def _expected(self, sol, inliers) -> list:
        """What every frame read must show once keyed (verify.Expected): its pins, points, targets,
        the joint solve's errors there, and the channel values keyed."""
        out = []
        for view, r, inl in zip(self.views, sol.residuals, inliers, strict=True):
            values = {p: self.keys.values[p][view.index] for p in self.setup.paths}
            out.append(verify.Expected(
                float(self.frames[view.index]), view.active, view.points, view.targets, np.hypot(r[:, 0], r[:, 1]),
                np.asarray(inl, bool) & (view.weights > 0.0), values=values, index=view.index,
            ))  # fmt: skip
        return out

    def _solve_joint(self, lens_mode=None, *, starts=None, inliers=None, once=False, plain=False) -> tuple:
        """(core.ViewsSolution, per view (k,) bool inliers) with the run's lens (or `lens_mode`).
        Robust: each frame's own RANSAC (in its start solve) gives its first inliers, which
        core.solve_views(robust=True, inliers=...) starts from: the joint solve runs on them, then
        every pin is classified again against the joint result while that changes the sets.
        starts, inliers: per view, in place of the frames' start cameras and first inliers; once: one
        joint solve on the inliers, no classifying again; plain: the pins alone, without the
        smoothing and the priors (a least-squares fit the F test can judge)."""
        settings, solved = self.cam.tltc, self.setup.solved
        lens_mode = self.lens_mode if lens_mode is None else lens_mode
        options = solved.core_options()
        smoothing, focal_smoothing = settings.smoothing, settings.focal_smoothing if lens_mode == ZOOM else 0.0
        if plain:
            options.pop("priors", None)
            smoothing = focal_smoothing = 0.0
        shared = ()
        if lens_mode == FIXED:
            shared = ("focal",) + ("principal_point",) * solved.shift + ("distortion",) * bool(solved.distortion)
        views = self.views
        points, targets = [v.points for v in views], [v.targets for v in views]
        starts = [v.start for v in views] if starts is None else starts
        if inliers is None:
            inliers = [v.inliers if settings.robust else np.ones(len(v.active), bool) for v in views]
        if settings.robust and not once:
            sol = core.solve_views(points, targets, starts, shared=shared, weights=[v.weights for v in views],
                                   smoothing=smoothing, focal_smoothing=focal_smoothing, robust=True,
                                   threshold=settings.outlier_threshold, inliers=inliers, **options)  # fmt: skip
            return sol, list(sol.inliers)
        sol = core.solve_views(
            points, targets, starts, shared=shared,
            weights=[np.where(inl, v.weights, 0.0) for v, inl in zip(views, inliers, strict=True)],
            smoothing=smoothing, focal_smoothing=focal_smoothing, **options,
        )  # fmt: skip
        return sol, inliers

    def _zoom_test(self, sol, inliers):
        """(core.significance.FTest, the zoom's ViewsSolution): one focal length and a zoom fitted
        to the pins alone (no smoothing, no priors: least squares the F test can judge) on the pins
        the Fixed lens's solve `sol` counted, from its cameras, and the zoom tested against one
        focal length (F on the two costs, at ZOOM_LEVEL); None when a zoom cannot be solved here
        (the focal held, the lens's distortion solved, a frame with too few pins for its own focal)
        or a fit did not converge."""
        solved, settings = self.setup.solved, self.cam.tltc
        if "focal" in solved.lock or solved.distortion:
            return None
        if any(2 * int(np.count_nonzero(inl)) < self._own(ZOOM) + 1 for inl in inliers):
            return None
        starts = list(sol.cameras)
        try:
            fixed = sol
            if settings.smoothing > 0.0 or solved.priors:
                fixed, _ = self._solve_joint(FIXED, starts=starts, inliers=inliers, once=True, plain=True)
            zoom, _ = self._solve_joint(ZOOM, starts=starts, inliers=inliers, once=True, plain=True)
        except ValueError:
            return None
        if not (fixed.converged and zoom.converged):
            return None
        test = significance.nested_f_test(fixed.pin_cost, fixed.dof, zoom.pin_cost, zoom.dof, ZOOM_LEVEL)
        if test is None:
            return None
        if test.better and fixed.rms - zoom.rms < ZOOM_MIN_GAIN_PX:
            test = dataclasses.replace(test, better=False)
        self.fixed_rms, self.zoom_rms = fixed.rms, zoom.rms
        return test, zoom

    def _evidence(self, verdict) -> str:
        """'one focal length leaves 1.4 px, a zoom 0.36 px' (the zoom test's), or ''."""
        if verdict is None:
            return ""
        test = verdict[0]
        f = ("F inf" if math.isinf(test.f) else "F over 10000" if test.f > 1e4 else f"F {test.f:.0f}"
             if test.f >= 100.0 else f"F {test.f:.3g}")  # fmt: skip
        where = "above" if test.better else "within"
        return (f"one focal length leaves {numbers.pixels(self.fixed_rms)}, a zoom {numbers.pixels(self.zoom_rms)} "
                f"({f} {where} its {100 * test.level:g}% point {test.point:.3g})")  # fmt: skip

    def _record_auto(self, verdict, evidence) -> None:
        """What Auto chose and why, on cam.tltc (the panel shows it)."""
        settings = self.cam.tltc
        settings.auto_lens = self.lens_mode
        if self.lens_mode == ZOOM:
            why = f"a zoom fits better: {evidence}"
        elif verdict is None:
            why = "pins follow tracks (footage); a zoom cannot be tested here (the focal held, the lens solved, " \
                  "or too few pins on a frame)"
        else:
            why = f"a zoom fits no better: {evidence}"
        settings.auto_lens_reason = why

    def _key_values(self, sol) -> None:
        """Every frame's channel values into the key buffer: a frame read gets its solved camera, one
        that could not be read the previous frame's (through its own parent), or the camera as it
        is before the first. Refusal for a lens Blender cannot hold."""
        cam, setup = self.cam, self.setup
        solved_at = {v.index: camera for v, camera in zip(self.views, sol.cameras, strict=True)}
        path = setup.rig.rotation_path()
        compat, previous = self.compat, None
        lens = any(p in channels.DATA_PATHS for p in self.keys.paths)  # (Solve For Both's object part: none)
        for i in range(len(self.frames)):
            camera = solved_at.get(i, previous)
            intr, pose = self.intrs[i], self.poses[i]
            if camera is None or intr is None or pose is None:
                values = self.keys.last
            else:
                values = setup.channel_values(camera, compat, intr, pose)
                if i in solved_at and lens:
                    values.update(refusals.blender_values(cam, camera, intr, setup.solved))
                if not numbers.finite(values, setup.paths):
                    raise FrameFailure(f"The solved camera has channels that are not numbers at frame "
                                       f"{int(self.frames[i])}: {actions.unchanged(setup)}")  # fmt: skip
                previous = camera
            self.keys.put(i, values)
            compat = tuple(values[path])

    def _tally(self, sol, inliers, measured) -> str:
        """Each pin's errors (as measured once keyed) over the frames kept where it counted, and the
        frames it was left out on (pin.outlier_frames, pin.outlier_frame_list); the report's sentence
        on those."""
        pinset = self.setup.pins
        m = len(pinset)
        out_frames = [[] for _ in range(m)]
        self.tally.err2[:], self.tally.seen[:] = 0.0, 0
        for view, inl, got in zip(self.views, inliers, measured, strict=True):
            if got is None:  # not kept
                continue
            self.tally.solved(view.active[inl], got.errors[inl], 0)
            frame = int(self.frames[view.index])
            for j in view.active[~inl]:
                out_frames[int(j)].append(frame)
        collection = pinset.collection
        counts = pins.column(collection, "outlier_frames", dtype=np.int32) * 0
        counts[pinset.rows] = [len(f) for f in out_frames]
        collection.foreach_set("outlier_frames", counts)
        collection.foreach_set("is_outlier", np.zeros(len(collection), dtype=bool))
        for pin, frames in zip(pinset.items, out_frames, strict=True):
            text = pins.frames_to_text(frames)
            if pin.outlier_frame_list != text:
                pin.outlier_frame_list = text
        left = [(k, len(f)) for k, f in enumerate(out_frames) if f]
        if not left:
            return ""
        left.sort(key=lambda kn: -kn[1])
        shown = ", ".join(f"{_named(pinset, k)} on {n} frame{'s' * (n != 1)}" for k, n in left[:OUTLIERS_SHOWN])
        more = " …" if len(left) > OUTLIERS_SHOWN else ""
        n = len(left)
        where = "they" if n != 1 else "it"
        return f"; {n} pin{'s' * (n != 1)} left out as outliers on the frames where {where} jumped: {shown}{more}"

    def _lens_text(self, sol) -> str:
        """' (35.02 mm ± 0.013)' for a solved Fixed focal length, else ''."""
        if self.lens_mode != FIXED or not self.setup.solved.focal:
            return ""
        intr = self.intrs[self.views[0].index]
        lens = intr.focal_to_blender(sol.cameras[0].focal)
        sd = (sol.sigma or {}).get("focal")
        spread = f" ± {numbers.plain(intr.focal_sigma_to_blender(sd, sol.cameras[0].focal))}" if sd else ""
        return f" ({lens:.4g} mm{spread})"

    def _record(self, sol) -> None:
        """The run's figures on cam.tltc: the shared lens's sigmas (Fixed), its warnings."""
        actions.record_joint(self.cam.tltc, sol, self.intrs[self.views[0].index])


def agrees(camera, view: View, threshold: float) -> bool:
    """Does every pin of the view that counts lie within `threshold` px of where `camera` puts it (and in
    front of it)?"""
    counts = view.weights > 0.0
    points, targets = (view.points, view.targets) if counts.all() else (view.points[counts], view.targets[counts])
    try:
        return bool((verify.pin_errors(camera, points, targets) < threshold).all())
    except ValueError:  # beyond where the lens can be followed
        return False


def _named(pinset, k) -> str:
    """The report's name of a pin, with its track when the pin is named otherwise."""
    pin = pinset.items[k]
    track = f" (track '{pin.track}')" if pin.track and pin.track != pin.name else ""
    return pinset.label(k) + track
