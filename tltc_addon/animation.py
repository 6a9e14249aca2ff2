"""What tltc.solve_animation does, as functions: each pin's target and weight at a frame, and a run
that solves the camera frame after frame and keys it in bulk.

A run goes frame by frame through [frame_start, frame_end]: the scene is evaluated at the frame
(so pins on moving and deforming geometry are where the animation, armatures, shape keys and
modifiers put them), each pin's target comes from its source, its weight is its Weight times
its active-interval ramp (Sec. 5.2), and the camera is solved warm-started from the previous
frame's. Each frame is iterated to convergence at that frame's point positions p(t), which takes
in the J p' term of Sec. 4.3 (the first-order change of moving points) and what it leaves out.
The solved lens, location and rotation are kept in arrays and keyed at the end in one bulk write.

A run is a plan built by the one solve set-up (`solve_setup.build` at the first frame) and three
small parts: the warm start carried from frame to frame (`WarmStart`), the channel values held
until they are keyed (`KeyBuffer`) and the tally that writes the report (`Tally`).
`AnimationRun.step` solves one frame, so the modal operator can run it between events and stop
on Esc; `AnimationRun.finish` keys the frames done. A stopped run keeps what it solved (frames
frame_start..last solved are replaced, later keys are left as they were).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import core
from ..core import quaternion as cq
from ..core import schedule
from . import (
    actions,
    bridge,
    channels,
    keyframes,
    line_pins,
    modes,
    numbers,
    pins,
    plate,
    refusals,
    rig,
    solve_setup,
    verify,
)
from .actions import Outcome
from .modes import AUTO, INTERPOLATE, KEYED, LENS_MODES, PER_FRAME, TARGET_MODES
from .refusals import Refusal

PROGRESS_EVERY = 10  # frames between two progress lines in background mode
# A solve that stops short of its convergence test with the pins this close to their targets
# (rms, pixels) is taken: targets are stored in single precision (1e-7 of the frame, 1e-4 px on
# a 1280 px frame), so the fit is as exact as the scene can say it.
ON_TARGET_PX = 1e-3


@dataclass
class AnimationOutcome(Outcome):
    """An Outcome with what the run keyed: frames (first, last) or (), the frames that kept the
    previous frame's camera with why, as (frame, reason), whether Esc stopped it, and the frames
    solved but not kept because Blender's camera missed the pins there (verify.Undone)."""

    frames: tuple = ()
    failures: list = field(default_factory=list)
    stopped: bool = False
    undone: list = field(default_factory=list)


class FrameFailure(Exception):
    """A frame that cannot be solved: it keeps the previous frame's camera, and the run goes on."""


def pin_weights(pinset, frame) -> np.ndarray:
    """(m,) the weight at `frame` of the pins of the set: Weight (0 when disabled) times the
    active-interval ramp (Sec. 5.2)."""
    w = pinset.column("weight") * pinset.column("enabled", dtype=bool)
    ramped = np.flatnonzero(pinset.column("use_interval", dtype=bool) & (w > 0.0))
    if len(ramped):
        start = pinset.column("interval_start", dtype=np.int64)[ramped]
        end = pinset.column("interval_end", dtype=np.int64)[ramped]
        ramp = pinset.column("ramp")[ramped]
        w[ramped] *= schedule.interval_weights(frame, start, end, ramp)
    return w


class Targets:
    """Where each pin should appear at a frame (camera-frame coordinates, (0, 0) bottom-left to
    (1, 1) top-right) and whether it has a target there. A pin with a track follows its marker in
    the scene's active clip (none, or a disabled one, at a frame: no target there); the others take
    their keyed `target` at each frame (KEYED) or the linear schedule of Sec. 6 (INTERPOLATE)."""

    def __init__(self, scene, cam, pinset, mode, clip=None):
        self.scene, self.cam, self.pins, self.mode, self.clip = scene, cam, pinset, mode, clip
        self.tracked = [k for k, p in enumerate(pinset.items) if p.track]
        self.untracked = [k for k, p in enumerate(pinset.items) if not p.track]
        self.tracks = [clip.tracking.tracks.get(pinset.items[k].track) for k in self.tracked] if self.tracked else []
        self.schedule = None  # (start xy, end xy, frame_start, frame_end) for INTERPOLATE

    def keyed(self) -> np.ndarray:
        """(m, 2) the pins' `target` as the scene holds it now (after frame_set: as keyed)."""
        return self.pins.column("target", 2)

    def at(self, frame) -> tuple[np.ndarray, np.ndarray]:
        m = len(self.pins)
        present = np.ones(m, dtype=bool)
        if self.mode == INTERPOLATE and self.untracked:
            xy = np.full((m, 2), np.nan)
            start, end, fs, fe = self.schedule
            xy[self.untracked] = schedule.linear_targets(start, end, fs, fe, frame)
        else:
            xy = self.keyed()
        if self.tracks:
            cf = bridge.clip_frame(self.clip.frame_start, frame)
            rows, co = [], []
            for k, track in zip(self.tracked, self.tracks, strict=True):
                marker = track.markers.find_frame(cf, exact=True)
                if marker is None or marker.mute:
                    present[k] = False
                else:
                    rows.append(k)
                    co.append(tuple(marker.co))
            present_rows = np.array(rows, dtype=int)
            missing = np.setdiff1d(self.tracked, present_rows)
            xy[missing] = np.nan
            if rows:
                clip = self.clip
                render, data = plate.solve_frame(self.scene, self.cam)  # the plate's frame, under overscan
                xy[present_rows] = bridge.clip_to_frame(render, data, tuple(clip.size),
                                                        clip.tracking.camera.pixel_aspect, co)  # fmt: skip
        return xy, present


class WarmStart:
    """The start of each frame's solve: the camera carried on at the velocity of the last two solved
    frames (the first-order prediction of Sec. 4.3), or the last one when there are not two in a
    row. `warm` says whether the previous frame was solved (else the next solve is a one-off)."""

    def __init__(self, camera: core.Camera):
        self.camera, self.before, self.warm = camera, None, False

    def _carried(self) -> tuple:
        """(focal, rotation, position) carried on from the last two frames: the same change again."""
        prev, before = self.camera, self.before
        if before is None:
            return prev.focal, prev.rotation, prev.position
        focal = 2.0 * prev.focal - before.focal
        if focal <= 0.0:
            return prev.focal, prev.rotation, prev.position
        w, x, y, z = before.rotation
        turn = cq.multiply(prev.rotation, (w, -x, -y, -z))  # R_prev R_before^T: the last frame's turn
        rotation = cq.unit(cq.multiply(turn, prev.rotation))
        position = 2.0 * np.asarray(prev.position) - np.asarray(before.position)
        return focal, rotation, position

    def predicted(self) -> core.Camera:
        if self.before is None:
            return self.camera
        focal, rotation, position = self._carried()
        return self.camera.replace(focal=focal, rotation=rotation, position=position)

    def start(self, here: core.Camera, solved) -> core.Camera:
        """A frame's start: in what is solved (a channels.Solved) carried on from the previous
        frames (predicted()); the rest is `here`, the scene's camera at the frame."""
        focal, rotation, position = self._carried()
        return here.replace(
            focal=focal if solved.focal else here.focal,
            position=position if solved.location else here.position,
            rotation=rotation if solved.rotation else here.rotation,
            principal_point=self.camera.principal_point if solved.shift else here.principal_point,
        )

    def solved(self, camera: core.Camera, fresh: bool = False) -> None:
        """`camera` the last frame's (fresh: no motion carried on from the frames before it)."""
        self.before = self.camera if self.warm and not fresh else None
        self.camera, self.warm = camera, True

    @property
    def moving(self) -> bool:
        """Does the prediction carry a motion on (the last two frames solved, or carried, in a row)?"""
        return self.warm and self.before is not None

    def failed(self) -> None:
        self.before, self.warm = None, False


class KeyBuffer:
    """The solved channels' values frame by frame, keyed in one bulk write at the end."""

    SCALARS = {"lens", "ortho_scale", "shift_x", "shift_y"}

    def __init__(self, paths, frames, first: dict):
        self.paths, self.frames = list(paths), np.asarray(frames)
        n = len(self.frames)
        self.values = {p: np.empty((n, 1 if p in self.SCALARS else len(first[p]))) for p in self.paths}
        self.last = dict(first)

    def put(self, index: int, values: dict) -> None:
        for p in self.paths:
            self.values[p][index] = values[p]
        self.last = values

    def write(self, cam, done: int, frame_range, mover=None) -> None:
        keyframes.key_camera_range(
            cam, self.frames[:done], {p: self.values[p][:done] for p in self.paths}, frame_range, mover
        )


class Tally:
    """What the run did, for the report: each pin's squared errors and frame count, the Newton
    iterations, and the frames that failed with why."""

    def __init__(self, m: int):
        self.err2 = np.zeros(m)
        self.seen = np.zeros(m, dtype=int)
        self.iterations = 0
        self.failures = []

    def solved(self, active, errors, iterations) -> None:
        self.err2[active] += errors**2
        self.seen[active] += 1
        self.iterations += iterations

    def failed(self, frame: int, reason: str) -> None:
        self.failures.append((frame, reason))

    def pin_errors(self) -> np.ndarray:
        """(m,) each pin's rms error over the frames where it counted (-1 where it never did)."""
        return np.where(self.seen > 0, np.sqrt(self.err2 / np.maximum(self.seen, 1)), -1.0)

    def write_errors(self, pinset, settings, lines=None) -> None:
        """Each pin's rms error over the frames where it counted, the run's rms over all (and over
        the lines of `lines`, a line_pins.LineTally, as a single solve counts them)."""
        errors = self.pin_errors()
        collection = pinset.collection
        column = pins.column(collection, "error")
        column[pinset.rows] = errors
        collection.foreach_set("error", column)
        err2, total = float(self.err2.sum()), int(self.seen.sum())
        if lines is not None:
            err2, total = err2 + float(lines.err2.sum()), total + int(lines.seen.sum())
        settings.last_rms = math.sqrt(err2 / total) if total else -1.0
        settings.last_iterations = self.iterations

    def failure_text(self) -> str:
        """'; 3 frames kept the previous camera: frames 5, 6: <reason>; frame 9: <reason>'."""
        return failure_text(self.failures)


def failure_text(failures, what: str = "camera") -> str:
    """Tally.failure_text of (frame, reason) failures, what the frames kept named `what`."""
    if not failures:
        return ""
    by_reason = {}
    for frame, reason in failures:
        by_reason.setdefault(reason, []).append(frame)
    parts = []
    for reason, frames in by_reason.items():
        more = f" (+{len(frames) - 12} more)" if len(frames) > 12 else ""
        listed = ", ".join(str(f) for f in frames[:12]) + more
        parts.append(f"frame{'s' * (len(frames) > 1)} {listed}: {reason}")
    n = len(failures)
    return f"; {n} frame{'s' * (n > 1)} kept the previous {what}: " + "; ".join(parts)


def check_clip(scene, cam, pinset):
    """The clip whose tracks pins follow (the camera's Clip, else the scene's active clip), when
    some do (Refusal when it or a track is missing)."""
    tracked = [k for k, p in enumerate(pinset.items) if p.track]
    if not tracked:
        return None
    clip = plate.tracks_clip(scene, cam)
    first = pinset.items[tracked[0]]
    if clip is None:
        raise Refusal(
            "no_clip",
            f"{pinset.label(tracked[0])} follows track '{first.track}' but camera '{cam.name}' has no Clip and the "
            "scene has no active movie clip: set the camera's Clip (TTL Camera > Solve), or the scene's in Scene "
            "Properties > Scene",
        )
    for k in tracked:
        name = pinset.items[k].track
        if clip.tracking.tracks.get(name) is None:
            raise Refusal("no_track", f"{pinset.label(k)}: movie clip '{clip.name}' has no track '{name}'")
    if clip.size[0] <= 0 or clip.size[1] <= 0:
        raise Refusal("clip_unreadable", f"Movie clip '{clip.name}' has no frames Blender can read")
    return clip


@dataclass
class Plan:
    """What a run was asked and what the one solve set-up built for it at its first frame, all
    checked before the scene is touched (plan()); runs.prepare picks the run its lens makes."""

    scene: object
    cam: object
    view_layer: object
    mode: str
    requested: str  # the Lens as asked (AUTO kept, to report what it chose)
    lens_mode: str  # FIXED, ZOOM or PER_FRAME
    setup: object
    frame_start: int
    frame_end: int
    original_frame: tuple
    saved: dict


def plan(context, *, frame_start: int, frame_end: int, mode: str = KEYED, lens_mode=None, part=None) -> Plan:
    """Raises Refusal, with the scene as it was, for anything the user must fix. lens_mode: one of
    modes.LENS_MODES (default the camera's Lens setting), resolved by modes.resolve over the pins
    taking part. part: with Solve For Both, which of its two runs (solve_setup.build's part)."""
    scene = context.scene
    cam = refusals.active_camera(scene)
    lens_mode = cam.tltc.lens_mode if lens_mode is None else lens_mode
    requested = lens_mode
    if lens_mode not in LENS_MODES:
        raise Refusal("unknown_lens_mode", f"Unknown lens mode {lens_mode!r}: use one of {', '.join(LENS_MODES)}")
    if mode not in TARGET_MODES:
        raise Refusal("unknown_mode", f"Unknown target mode {mode!r}: use one of {', '.join(TARGET_MODES)}")
    frame_start, frame_end = int(frame_start), int(frame_end)
    if frame_end < frame_start:
        raise Refusal(
            "empty_range", f"The frame range {frame_start}..{frame_end} is empty: End must not be before Start"
        )
    if mode == INTERPOLATE and frame_end == frame_start:
        raise Refusal("one_frame", "Interpolating targets needs at least two frames: End must be after Start")
    original_frame = (scene.frame_current, scene.frame_subframe)
    mover = rig.tracked(cam) if part == modes.OBJECT else rig.mover_of(cam)
    saved = channels.snapshot(cam, mover)  # as it was, put back when no frame is kept
    rows = pins.taking_part(cam.tltc)
    try:
        scene.frame_set(frame_start)
        setup = solve_setup.build(context, keyframe=True, rows=rows, read_targets=False, part=part)
        lens_mode = resolve_lens_mode(lens_mode, setup)
        refusals.check_lens_mode(cam, lens_mode, setup.solved, setup.intr, len(setup.lines))
    except Refusal:
        scene.frame_set(original_frame[0], subframe=original_frame[1])
        raise
    return Plan(scene, cam, context.view_layer, mode, requested, lens_mode, setup, frame_start, frame_end,
                original_frame, saved)  # fmt: skip


class AnimationRun:
    """One solve over a frame range, a frame at a time (PER_FRAME; shot.ShotRun for a joint lens):
    `start` takes a checked plan, `step` solves the next frame, `finish` keys the frames done and
    reports."""

    @classmethod
    def start(cls, plan: Plan) -> AnimationRun:
        """The run of `plan` (Refusal, with the scene as it was, for a clip or target it cannot use)."""
        self = cls()
        scene, cam, mode, setup = plan.scene, plan.cam, plan.mode, plan.setup
        frame_start, frame_end = plan.frame_start, plan.frame_end
        lens_mode, requested, original_frame, saved = plan.lens_mode, plan.requested, plan.original_frame, plan.saved
        self.lens_mode, self.requested = lens_mode, requested
        self.scene, self.cam, self.mode, self.setup = scene, cam, mode, setup
        self.frame_start, self.frame_end = frame_start, frame_end
        self.frames = np.arange(frame_start, frame_end + 1)
        self.original_frame = original_frame
        self.saved, self.view_layer = saved, plan.view_layer
        self.expected = []  # verify.Expected of every frame solved, checked once keyed
        try:
            clip = check_clip(scene, cam, self.setup.pins)
            self.targets = Targets(scene, cam, self.setup.pins, mode, clip)
            if mode == KEYED and self.targets.untracked:  # as a single solve at the first frame would
                pins.check_targets(self.setup.pins, self.targets.keyed(), self.targets.untracked)
            if mode == INTERPOLATE and self.targets.untracked:
                self.targets.schedule = self._schedule()
        except Refusal:
            self._restore_frame()
            raise
        setup = self.setup
        self.warm = WarmStart(setup.start)
        self.mover = setup.mover  # the camera, or its tracked object (issue 21)
        self.keys = KeyBuffer(setup.paths, self.frames, channels.snapshot(cam, self.mover))
        self.compat = tuple(getattr(self.mover, setup.rig.rotation_path()))
        self.tally = Tally(len(setup.pins))
        self.line_tally = line_pins.LineTally(len(setup.lines))
        self.index = 0
        self.checks_camera = True  # the camera's world matrix checked on each frame read
        self._begin()
        return self

    def _begin(self) -> None:
        """What a run of this kind holds besides the common parts (ShotRun: every frame's views)."""

    def _schedule(self):
        """Sec. 6: from H_fs, where the start camera projects the pins, to H_fe, their targets at frame_end."""
        setup, rows = self.setup, self.targets.untracked
        depth = setup.start.to_camera(setup.points[rows])[:, 2]
        if not setup.start.orthographic and np.any(depth <= 0.0):
            k = rows[int(np.argmax(depth <= 0.0))]
            raise Refusal(
                "behind_at_start",
                f"{setup.pins.label(k)} is behind the camera at frame {self.frame_start}: interpolation starts from "
                "where each pin projects there",
            )
        start = bridge.pixels_to_frame(setup.intr, setup.start.project(setup.points[rows]))
        self.scene.frame_set(self.frame_end)
        end = self.targets.keyed()[rows]
        bad = ~np.all(np.isfinite(end), axis=1)
        if np.any(bad):
            k = rows[int(np.argmax(bad))]
            raise Refusal(
                "target_not_finite",
                f"{setup.pins.label(k)} has a target that is not a number at frame {self.frame_end}",
            )
        self.scene.frame_set(self.frame_start)
        return start, end, self.frame_start, self.frame_end

    @property
    def done(self) -> bool:
        return self.index >= len(self.frames)

    def step(self, context) -> bool:
        """Solve the next frame and hold its channel values; True while frames remain. A frame that
        cannot be solved keeps the previous frame's camera and is noted in the tally."""
        frame = int(self.frames[self.index])
        self.scene.frame_set(frame)
        try:
            values = self._solve(context, frame)
        except (FrameFailure, Refusal, ValueError) as e:
            self.tally.failed(frame, str(e))
            values = self._hold()
            self.warm.failed()
        self.keys.put(self.index, values)
        self.compat = tuple(values[self.setup.rig.rotation_path()])
        self.index += 1
        return not self.done

    def _solve(self, context, frame) -> dict:
        setup = self.setup
        active, points, targets, weights, intr, here = self._frame_problem(context, frame)
        start = self.warm.start(here, setup.solved)
        lines, pose = self.frame_lines, self.frame_pose
        sol = setup.solve(points=points, targets=targets, start=start, weights=weights, restart=not self.warm.warm,
                          lines=lines)  # fmt: skip
        if sol.degenerate is not None:
            what = actions.ASTRAY.get(sol.degenerate.code, sol.degenerate.code)
            raise FrameFailure(f"the solve went astray ({what})")
        if sol.behind or not (sol.converged or sol.rms <= ON_TARGET_PX):
            raise FrameFailure(f"the solve did not converge ({sol.message}; rms {numbers.pixels(sol.rms)})")
        values = setup.channel_values(sol.camera, self.compat, intr, pose)
        values.update(refusals.blender_values(self.cam, sol.camera, intr, setup.solved))
        if not numbers.finite(values, setup.paths):
            raise FrameFailure("the solved camera has channels that are not numbers")
        self.warm.solved(sol.camera)
        self.tally.solved(active, sol.errors, sol.iterations)
        if lines is not None:
            self.line_tally.solved(lines, sol)
        line_solved = line_counted = None
        if lines is not None and len(lines):
            line_solved, line_counted = lines.errors(sol), (lines.weights() > 0.0) & lines.inliers(sol)
        self.expected.append(verify.Expected(  # the points only to tell which moved: single precision
            float(frame), active, points.astype(np.float32), targets, np.asarray(sol.errors, float), weights > 0.0,
            lines if line_solved is not None else None, line_solved, line_counted,
            {p: values[p] for p in setup.paths}, self.index,
        ))  # fmt: skip
        return values

    def _frame_problem(self, context, frame, pose=None, intr=None) -> tuple:
        """The frame's solve, read from the scene at the frame: (active (k,) places in the pin set,
        their points (k, 3), targets (k, 2) core pixels and weights (k,), the intrinsics, the camera as
        the scene has it there: what a start takes its unsolved parts from, WarmStart.start). Raises
        FrameFailure (or Refusal) for a frame that cannot be solved. pose, intr: the set-up's
        pose_now() and intrinsics_now() at this frame, when read already."""
        setup = self.setup
        pinset = setup.pins
        if self.checks_camera:  # (Solve For Both: its camera's part checks it on each frame, before the object's)
            refusals.check_world_matrix(self.cam)  # a parent's keyed scale can shear it on this frame
        if self.mover != self.cam:
            refusals.check_world_matrix(self.mover)
        pose = self.frame_pose = setup.pose_now() if pose is None else pose
        points = setup.frame_points(pins.world_positions(context.evaluated_depsgraph_get(), pinset, self.cam), pose)
        xy, present = self.targets.at(frame)
        w = pin_weights(pinset, frame)
        if not present.all():
            w[~present] = 0.0
        if math.isnan(w.sum()):  # before the active set, which a NaN would silently leave
            k = int(np.argmax(np.isnan(w)))
            raise FrameFailure(f"{pinset.label(k)} has a weight that is not a number: set its weight")
        active = w > 0.0
        lines = setup.read_lines(context) if len(setup.lines) else None  # their ends and segments at this frame
        self.frame_lines = lines
        if not np.any(active) and not (lines is not None and lines.counts()):
            raise FrameFailure("no pin active (intervals, disabled pins, zero weights or missing markers)")
        rows = np.flatnonzero(active)
        pins.check_targets(pinset, xy, rows)
        intr = self.setup.intrinsics_now() if intr is None else intr
        # The clip's lens is the same on every frame: the start of every frame carries it. (Where the run
        # solves the pose, the warm start's stands in for the scene's: WarmStart.start replaces it.)
        solved = setup.solved
        here = setup.start_now(intr, pose, self.warm.camera if solved.location and solved.rotation else None)
        targets = bridge.frame_to_pixels(intr, xy[rows])
        return rows, points[rows], targets, w[rows], intr, here

    def _hold(self) -> dict:
        """The previous frame's camera (its world pose, through this frame's parent) as channel values."""
        try:
            intr = self.setup.intrinsics_now()
            values = self.setup.channel_values(self.warm.camera, self.compat, intr, self.setup.pose_now())
            if numbers.finite(values, self.setup.paths):
                return values
        except (Refusal, ValueError, np.linalg.LinAlgError):
            pass
        return self.keys.last

    def progress_line(self) -> str:
        done = self.index
        return f"tltc: solved frame {int(self.frames[done - 1])} ({done}/{len(self.frames)})"

    def _restore_frame(self):
        frame, subframe = self.original_frame
        self.scene.frame_set(frame, subframe=subframe)

    def _check(self, keys, frame_range) -> tuple[list, list]:
        """Once the keys are written: every frame solved measured as Blender evaluates it, the
        frames that miss put back (verify.check_run); the tallies from what was measured. Returns
        (verify.Measured per frame solved, None where not kept; verify.Undone)."""
        return self.tallied(*verify.check_run(self.scene, self.view_layer, self.setup, self.expected, keys,
                                               frame_range))  # fmt: skip

    def tallied(self, measured, undone) -> tuple[list, list]:
        """The tallies from what the check after writing measured (AnimationRun._check's)."""
        tally, lines = self.tally, self.line_tally
        tally.err2[:], tally.seen[:], lines.err2[:], lines.seen[:] = 0.0, 0, 0.0, 0
        for e, m in zip(self.expected, measured, strict=True):
            if m is None:
                continue
            tally.solved(e.active[e.counted], m.errors[e.counted], 0)
            if e.lines is not None:
                lines.err2[e.line_counted] += m.line_errors[e.line_counted] ** 2
                lines.seen[e.line_counted] += 1
        return measured, undone

    def _none_kept(self, keys, undone) -> AnimationOutcome:
        """Every frame solved missed once keyed: everything put back, refused."""
        keys.restore()
        channels.restore(self.cam, self.saved, self.mover)
        self._restore_frame()
        text = (f"Solve Animation kept no frame: {actions.unchanged(self.setup)}"
                + verify.undone_text(self.mover, undone) + self.tally.failure_text())  # fmt: skip
        outcome = AnimationOutcome.error(text, "written_differs")
        outcome.failures, outcome.undone = list(self.tally.failures), list(undone)
        actions.clear_record(self.cam, text)
        return outcome

    def finish(self, *, stopped: bool = False) -> AnimationOutcome:
        """Key the frames solved so far (all of them unless stopped) and report. Keys outside
        frame_start..last frame solved are left as they were."""
        cam, settings, done, tally = self.cam, self.cam.tltc, self.index, self.tally
        failed = {f for f, _ in tally.failures}
        solved = done - len(failed)
        if solved == 0:
            self._restore_frame()
            what = "was stopped before solving a frame" if stopped else "solved no frame"
            outcome = AnimationOutcome.error(
                f"Solve Animation {what}: {actions.unchanged(self.setup)}" + tally.failure_text(), "no_frame_solved"
            )
            outcome.failures, outcome.stopped = list(tally.failures), stopped
            actions.clear_record(cam, outcome.message)
            return outcome
        last = int(self.frames[done - 1])
        keys = verify.Keys(cam, self.setup.paths, self.mover)
        self.keys.write(cam, done, (self.frame_start, last), self.mover)
        measured, undone = self._check(keys, (self.frame_start, last))
        if all(m is None for m in measured):
            return self._none_kept(keys, undone)
        solved -= len(undone)
        tally.write_errors(self.setup.pins, settings, self.line_tally)
        self.line_tally.write(self.setup.lines)
        clear_outlier_frames(self.setup.pins)
        # The single-frame figures (start, sigmas, warnings) do not describe a run: clear them.
        settings.last_start = ""
        settings.last_sigma_lens = settings.last_sigma_location = settings.last_sigma_rotation = -1.0
        settings.last_sigma_distortion = (-1.0, -1.0)
        settings.warnings.clear()
        self._restore_frame()
        if self.setup.solved.lens:  # the clip's tracking camera agrees with the frame shown
            plate.agree(self.scene, cam, self.setup.clip_parts)
        if self.requested == AUTO:  # what Auto chose, and why (the panel shows it)
            settings.auto_lens, settings.auto_lens_reason = PER_FRAME, modes.auto_reason(self.setup.intr.orthographic)
        rms = numbers.pixels(settings.last_rms)
        text = f"Solved {actions.solved_name(self.setup)} on {solved} of frames {self.frame_start}-{last}, rms {rms}"
        if self.requested == AUTO:  # as a Fixed or Zoom run names its lens
            text += f", with a Per Frame lens (Auto: {settings.auto_lens_reason})"
        if stopped:
            text = stopped_text(text, self.frame_start, last, self.frame_end)
        text += tally.failure_text() + verify.undone_text(self.mover, undone) + run_notes(self.setup)
        poor = actions.poor_fit(settings.last_rms, self.scene, cam)
        if poor:  # keyed, as a single solve writes its best fit, but not called solved
            worst = actions.worst_pins(self.setup, tally.pin_errors(), line_errors=self.line_tally.errors())
            text = (f"The pins cannot all be matched: {text[0].lower() + text[1:]}; largest errors (rms over the "
                    f"frames): {worst}. Check those pins' targets and points")  # fmt: skip
        settings.last_message = text
        level = "WARNING" if (tally.failures or stopped or poor or undone or actions.shared_data_note(self.setup)) \
            else "INFO"  # fmt: skip
        return AnimationOutcome(
            True, text, level, "poor_fit" if poor else "", frames=(self.frame_start, last),
            failures=list(tally.failures), stopped=stopped, undone=list(undone),
        )  # fmt: skip


def stopped_text(text: str, frame_start: int, last: int, frame_end: int) -> str:
    """A run's report when it was stopped at frame `last`: 'Stopped at frame 12: kept frames 1-12; solved
    ...; frames 13-24 untouched'."""
    kept = pins.frames_to_text(range(frame_start, last + 1))
    text = f"Stopped at frame {last}: kept frame{'s' * (last > frame_start)} {kept}; " + text[0].lower() + text[1:]
    if last < frame_end:
        rest = pins.frames_to_text(range(last + 1, frame_end + 1))
        text += f"; frame{'s' * (frame_end > last + 1)} {rest} untouched"
    return text


def run_notes(setup) -> str:
    """What a run changed besides its keys: the camera data's lens and shift taken from a calibrated
    clip, other objects sharing the camera data ('; ...' each, or '')."""
    notes = [n for n in (setup.from_clip_note, actions.shared_data_note(setup)) if n]
    return "".join(f"; {n}" for n in notes)


def resolve_lens_mode(lens_mode: str, setup) -> str:
    """The run's lens: modes.resolve over the pins the run takes part with (setup.pins), the rule
    the panel shows."""
    pinset = setup.pins
    tracked = pins.follows_tracks(pinset.collection, pinset.rows)
    return modes.resolve(lens_mode, tracked=tracked, orthographic=setup.intr.orthographic)


def clear_outlier_frames(pinset) -> None:
    """No pin was left out on any frame (a run that does not classify pins per frame)."""
    collection = pinset.collection
    collection.foreach_set("outlier_frames", np.zeros(len(collection), dtype=np.int32))
    for pin in pinset.items:
        if pin.outlier_frame_list:
            pin.outlier_frame_list = ""
