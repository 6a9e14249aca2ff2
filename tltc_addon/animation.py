"""What tltc.solve_animation does, as functions: each pin's target and weight at a frame, and a run
that solves the camera frame after frame and keys it in bulk.

A run goes frame by frame through [frame_start, frame_end]: the scene is evaluated at the frame
(so pins on moving and deforming geometry are where the animation, armatures, shape keys and
modifiers put them), each pin's target comes from its source, its weight is its Weight times
its active-interval ramp (Sec. 5.2), and the camera is solved warm-started from the previous
frame's. Each frame is iterated to convergence at that frame's point positions p(t), which takes
in the J p' term of Sec. 4.3 (the first-order change of moving points) and what it leaves out.
The solved lens, location and rotation are kept in arrays and keyed at the end in one bulk write.

`AnimationRun.step` solves one frame, so the modal operator can run it between events and
stop on Esc; `AnimationRun.finish` keys the frames done. A stopped run keeps what it solved
(frames frame_start..last solved are replaced, later keys are left as they were).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import core
from ..core import quaternion as cq
from ..core import schedule
from . import bridge, keyframes
from .actions import Outcome, active_camera, solve_options

KEYED = "KEYED"
INTERPOLATE = "INTERPOLATE"
MODES = (KEYED, INTERPOLATE)
PROGRESS_EVERY = 10  # frames between two progress lines in background mode
# A solve that stops short of its convergence test with the pins this close to their targets
# (rms, pixels) is taken: targets are stored in single precision (1e-7 of the frame, 1e-4 px on
# a 1280 px frame), so the fit is as exact as the scene can say it.
ON_TARGET_PX = 1e-3


@dataclass
class AnimationOutcome(Outcome):
    """An Outcome with what the run keyed: frames (first, last) or (), the frames that kept the
    previous frame's camera with why, as (frame, reason), and whether Esc stopped it."""

    frames: tuple = ()
    failures: list = field(default_factory=list)
    stopped: bool = False


def pin_weights(collection, rows, frame) -> np.ndarray:
    """(len(rows),) the weight at `frame` of the pins collection[rows]: Weight (0 when disabled)
    times the active-interval ramp (Sec. 5.2)."""
    w = column(collection, rows, "weight") * column(collection, rows, "enabled", dtype=bool)
    for i in np.flatnonzero(column(collection, rows, "use_interval", dtype=bool) & (w > 0.0)):
        p = collection[int(rows[i])]
        w[i] *= float(schedule.interval_weight(frame, p.interval_start, p.interval_end, p.ramp))
    return w


def column(collection, rows, attr, width=1, dtype=float) -> np.ndarray:
    """A property of collection[rows] as an array, read in one foreach_get ((n,) or (n, width))."""
    buf = np.empty(len(collection) * width, dtype=dtype)
    collection.foreach_get(attr, buf)
    return (buf if width == 1 else buf.reshape(-1, width))[rows]


class Targets:
    """Where each pin should appear at a frame (camera-frame coordinates, (0, 0) bottom-left to
    (1, 1) top-right) and whether it has a target there. A pin with a track follows its marker in
    the scene's active clip (none, or a disabled one, at a frame: no target there); the others take
    their keyed `target` at each frame (KEYED) or the linear schedule of Sec. 6 (INTERPOLATE)."""

    def __init__(self, scene, cam, rows, mode, clip=None):
        self.collection = cam.tltc.pins
        self.rows = rows
        pins = [self.collection[int(i)] for i in rows]
        self.scene, self.cam, self.pins, self.mode, self.clip = scene, cam, pins, mode, clip
        self.tracked = [i for i, p in enumerate(pins) if p.track]
        self.untracked = [i for i, p in enumerate(pins) if not p.track]
        self.tracks = [clip.tracking.tracks.get(pins[i].track) for i in self.tracked] if self.tracked else []
        self.schedule = None  # (start xy, end xy, frame_start, frame_end) for INTERPOLATE

    def keyed(self) -> np.ndarray:
        """(m, 2) the pins' `target` as the scene holds it now (after frame_set: as keyed)."""
        return column(self.collection, self.rows, "target", 2)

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
            cf = bridge.clip_frame(self.clip, frame)
            rows, co = [], []
            for i, track in zip(self.tracked, self.tracks, strict=True):
                marker = track.markers.find_frame(cf, exact=True)
                if marker is None or marker.mute:
                    present[i] = False
                else:
                    rows.append(i)
                    co.append(tuple(marker.co))
            present_rows = np.array(rows, dtype=int)
            missing = np.setdiff1d(self.tracked, present_rows)
            xy[missing] = np.nan
            if rows:
                xy[present_rows] = bridge.clip_to_frame(self.scene, self.cam.data, self.clip, co)
        return xy, present


class AnimationRun:
    """One solve over a frame range: `prepare` checks everything before the scene is touched,
    `step` solves the next frame, `finish` keys the frames done and reports."""

    @classmethod
    def prepare(cls, context, *, frame_start: int, frame_end: int, mode: str = KEYED) -> AnimationRun:
        """Raises bridge.BridgeError, with the scene as it was, for anything the user must fix."""
        self = cls()
        scene = context.scene
        cam = active_camera(scene)
        settings = cam.tltc
        if mode not in MODES:
            raise bridge.BridgeError(f"Unknown target mode {mode!r}: use one of {', '.join(MODES)}")
        frame_start, frame_end = int(frame_start), int(frame_end)
        if frame_end < frame_start:
            raise bridge.BridgeError(
                f"The frame range {frame_start}..{frame_end} is empty: End must not be before Start"
            )
        if mode == INTERPOLATE and frame_end == frame_start:
            raise bridge.BridgeError("Interpolating targets needs at least two frames: End must be after Start")
        # Pins enabled now, and those whose Enabled is keyed or driven (read at every frame).
        animated = keyframes.animated_paths(cam)
        rows = np.array(
            [i for i, p in enumerate(settings.pins) if p.enabled or p.path_from_id("enabled") in animated], dtype=int
        )
        pins = [settings.pins[int(i)] for i in rows]
        if not pins:
            raise bridge.BridgeError(f"Camera '{cam.name}' has no enabled pins: add pins (Add Pins) or enable some")
        lock, stiffness, channels = solve_options(settings)
        solved = {"focal": channels["focal"], "position": channels["location"], "rotation": channels["rotation"],
                  "shift": channels["shift"]}  # fmt: skip
        bridge.check_writable(cam, settings.solve_focal, settings.solve_shift)
        if cam.data.type == "ORTHO" and solved["shift"] and solved["position"]:
            raise bridge.BridgeError(
                "An orthographic camera's lens shift and location both slide the view: solve one of them"
            )
        path = bridge.rotation_path(cam)
        paths = [p for p, on in (("location", solved["position"]), (path, solved["rotation"])) if on]
        lens = bridge.lens_path(cam.data)
        paths += [lens] if solved["focal"] else []
        paths += ["shift_x", "shift_y"] if solved["shift"] else []
        locked = keyframes.locked_channels(cam, paths)
        if locked:
            raise bridge.BridgeError(f"Camera '{cam.name}': its F-curves {', '.join(locked)} are locked: unlock them")
        clip = None
        tracked = [p for p in pins if p.track]
        if tracked:
            clip = scene.active_clip
            if clip is None:
                raise bridge.BridgeError(
                    f"Pin '{tracked[0].name}' follows track '{tracked[0].track}' but the scene has no active movie "
                    "clip: set one in Scene Properties > Scene"
                )
            for p in tracked:
                if clip.tracking.tracks.get(p.track) is None:
                    raise bridge.BridgeError(f"Pin '{p.name}': movie clip '{clip.name}' has no track '{p.track}'")
            if clip.size[0] <= 0 or clip.size[1] <= 0:
                raise bridge.BridgeError(f"Movie clip '{clip.name}' has no frames Blender can read")
        for obj in {p.object for p in pins if p.object is not None and p.object.mode == "EDIT"}:
            obj.update_from_editmode()

        self.scene, self.cam, self.settings, self.pins, self.mode = scene, cam, settings, pins, mode
        self.solved, self.lock, self.path = solved, lock, path
        self.keyed_paths = paths
        self.stiffness = stiffness
        self.frames = np.arange(frame_start, frame_end + 1)
        self.frame_start, self.frame_end = frame_start, frame_end
        self.original_frame = (scene.frame_current, scene.frame_subframe)
        self.rows = rows
        self.targets = Targets(scene, cam, rows, mode, clip)
        try:
            scene.frame_set(frame_start)
            points = bridge.pin_world_positions(context.evaluated_depsgraph_get(), pins, cam)  # every pin readable
            self.camera, intr = bridge.core_camera(scene, cam)
            self.compat = tuple(getattr(cam, path))
            lens = bridge.lens_path(cam.data)
            self.previous = {lens: getattr(cam.data, lens), "location": tuple(cam.location), path: self.compat,
                             "shift_x": cam.data.shift_x, "shift_y": cam.data.shift_y}  # fmt: skip
            if mode == INTERPOLATE and self.targets.untracked:
                self.targets.schedule = self._schedule(points, intr)
        except bridge.BridgeError:
            self._restore_frame()
            raise
        n = len(self.frames)
        scalar = {lens, "shift_x", "shift_y"}
        self.values = {p: np.empty((n, 1 if p in scalar else len(self.previous[p]))) for p in paths}
        self.index = 0
        self.before, self.last_ok = None, False
        self.failures = []
        self.err2 = np.zeros(len(pins))
        self.seen = np.zeros(len(pins), dtype=int)
        self.iterations = 0
        return self

    def _schedule(self, points, intr):
        """Sec. 6: from H_fs, where the start camera projects the pins, to H_fe, their targets at frame_end."""
        rows = self.targets.untracked
        depth = self.camera.to_camera(points[rows])[:, 2]
        if np.any(depth <= 0.0):
            pin = self.pins[rows[int(np.argmax(depth <= 0.0))]]
            raise bridge.BridgeError(
                f"Pin '{pin.name}' is behind the camera at frame {self.frame_start}: interpolation starts from "
                "where each pin projects there"
            )
        start = bridge.pixels_to_frame(intr, self.camera.project(points[rows]))
        self.scene.frame_set(self.frame_end)
        end = self.targets.keyed()[rows]
        bad = ~np.all(np.isfinite(end), axis=1)
        if np.any(bad):
            pin = self.pins[rows[int(np.argmax(bad))]]
            raise bridge.BridgeError(f"Pin '{pin.name}' has a target that is not a number at frame {self.frame_end}")
        self.scene.frame_set(self.frame_start)
        return start, end, self.frame_start, self.frame_end

    @property
    def done(self) -> bool:
        return self.index >= len(self.frames)

    def step(self, context) -> bool:
        """Solve the next frame and hold its channel values; True while frames remain. A frame that
        cannot be solved keeps the previous frame's camera and is noted in `failures`."""
        frame = int(self.frames[self.index])
        self.scene.frame_set(frame)
        try:
            values = self._solve(context, frame)
        except (bridge.BridgeError, ValueError) as e:
            self.failures.append((frame, str(e)))
            values = self._hold()
            self.before, self.last_ok = None, False
        for p in self.keyed_paths:
            self.values[p][self.index] = values[p]
        self.previous = values
        self.compat = tuple(values[self.path])
        self.index += 1
        return not self.done

    def _solve(self, context, frame) -> dict:
        pins = self.pins
        points = bridge.pin_world_positions(context.evaluated_depsgraph_get(), pins, self.cam)
        xy, present = self.targets.at(frame)
        w = pin_weights(self.settings.pins, self.rows, frame)
        w[~present] = 0.0
        active = w > 0.0
        if not np.any(active):
            raise bridge.BridgeError("no pin active (intervals, disabled pins, zero weights or missing markers)")
        bad = active & ~np.all(np.isfinite(xy), axis=1)
        if np.any(bad):
            raise bridge.BridgeError(f"pin '{pins[int(np.argmax(bad))].name}' has a target that is not a number")
        prev = self.predicted()  # warm start: in what is solved, from the previous frames; the scene's in the rest
        if self.lock:
            here, intr = bridge.core_camera(self.scene, self.cam)
            start = here.replace(
                focal=prev.focal if self.solved["focal"] else here.focal,
                position=prev.position if self.solved["position"] else here.position,
                rotation=prev.rotation if self.solved["rotation"] else here.rotation,
                principal_point=prev.principal_point if self.solved["shift"] else here.principal_point,
            )
        else:
            intr = bridge.intrinsics(self.scene, self.cam.data)
            pp = prev.principal_point if self.solved["shift"] else intr.principal_point
            start = prev.replace(principal_point=pp, aspect=intr.aspect)
        targets = bridge.frame_to_pixels(intr, xy[active])
        sol = core.solve(
            points[active],
            targets,
            start,
            weights=w[active],
            lock=self.lock,
            stiffness=self.stiffness,
            solve_principal_point=self.solved["shift"],
            restart=False,
        )
        if not (sol.converged or sol.rms <= ON_TARGET_PX):
            raise bridge.BridgeError(f"the solve did not converge ({sol.message}; rms {sol.rms:.3g} px)")
        values = bridge.animation_channels(self.cam, sol.camera, intr, self.compat)
        if not all(math.isfinite(v) for p in self.keyed_paths for v in np.ravel(values[p])):
            raise bridge.BridgeError("the solved camera has channels that are not numbers")
        self.before, self.camera = (self.camera if self.index > 0 and self.last_ok else None), sol.camera
        self.last_ok = True
        self.err2[active] += sol.errors**2
        self.seen[active] += 1
        self.iterations += sol.iterations
        return values

    def predicted(self) -> core.Camera:
        """The camera carried on at the velocity of the last two solved frames (the first-order
        prediction of Sec. 4.3), or the last one when there are not two in a row."""
        prev, before = self.camera, self.before
        if before is None:
            return prev
        focal = 2.0 * prev.focal - before.focal
        if focal <= 0.0:
            return prev
        w, x, y, z = before.rotation
        turn = cq.multiply(prev.rotation, (w, -x, -y, -z))  # R_prev R_before^T: the last frame's turn
        rotation = cq.unit(cq.multiply(turn, prev.rotation))
        position = 2.0 * np.asarray(prev.position) - np.asarray(before.position)
        return prev.replace(focal=focal, rotation=rotation, position=position)

    def _hold(self) -> dict:
        """The previous frame's camera (its world pose, through this frame's parent) as channel values."""
        try:
            intr = bridge.intrinsics(self.scene, self.cam.data)
            values = bridge.animation_channels(self.cam, self.camera, intr, self.compat)
            if all(math.isfinite(v) for p in self.keyed_paths for v in np.ravel(values[p])):
                return values
        except (bridge.BridgeError, ValueError):
            pass
        return self.previous

    def progress_line(self) -> str:
        done = self.index
        return f"tltc: solved frame {int(self.frames[done - 1])} ({done}/{len(self.frames)})"

    def _restore_frame(self):
        frame, subframe = self.original_frame
        self.scene.frame_set(frame, subframe=subframe)

    def finish(self, *, stopped: bool = False) -> AnimationOutcome:
        """Key the frames solved so far (all of them unless stopped) and report. Keys outside
        frame_start..last frame solved are left as they were."""
        cam, settings, done = self.cam, self.settings, self.index
        failed = {f for f, _ in self.failures}
        solved = done - len(failed)
        if solved == 0:
            self._restore_frame()
            what = "was stopped before solving a frame" if stopped else "solved no frame"
            outcome = AnimationOutcome.error(
                f"Solve Animation {what}: the camera is unchanged" + _failure_text(self.failures)
            )
            outcome.failures, outcome.stopped = list(self.failures), stopped
            return outcome
        frames = self.frames[:done]
        last = int(frames[-1])
        keyframes.key_camera_range(
            cam, frames, {p: self.values[p][:done] for p in self.keyed_paths}, (self.frame_start, last)
        )
        for pin, e2, n in zip(self.pins, self.err2, self.seen, strict=True):
            pin.error = math.sqrt(e2 / n) if n else -1.0
        total = int(self.seen.sum())
        settings.last_rms = math.sqrt(float(self.err2.sum()) / total) if total else -1.0
        settings.last_iterations = self.iterations
        # The single-frame figures (start, sigmas, warnings) do not describe a run: clear them.
        settings.last_start = ""
        settings.last_sigma_lens = settings.last_sigma_location = settings.last_sigma_rotation = -1.0
        settings.warnings.clear()
        self._restore_frame()
        text = f"Solved '{cam.name}' on {solved} of frames {self.frame_start}-{last}, rms {settings.last_rms:.3g} px"
        if stopped:
            text = f"Stopped at frame {last}: kept frames {self.frame_start}-{last}; " + text[0].lower() + text[1:]
            if last < self.frame_end:
                text += f"; frames {last + 1}-{self.frame_end} untouched"
        text += _failure_text(self.failures)
        settings.last_message = text
        level = "WARNING" if (self.failures or stopped) else "INFO"
        return AnimationOutcome(
            True, text, level, frames=(self.frame_start, last), failures=list(self.failures), stopped=stopped
        )


def _failure_text(failures) -> str:
    """'; frames 5, 6 kept the previous camera: <reason>; frame 9: <reason>', grouped by reason."""
    if not failures:
        return ""
    by_reason = {}
    for frame, reason in failures:
        by_reason.setdefault(reason, []).append(frame)
    parts = []
    for reason, frames in by_reason.items():
        listed = ", ".join(str(f) for f in frames[:12]) + (f" (+{len(frames) - 12} more)" if len(frames) > 12 else "")
        parts.append(f"frame{'s' * (len(frames) > 1)} {listed}: {reason}")
    return f"; {len(failures)} frame{'s' * (len(failures) > 1)} kept the previous camera: " + "; ".join(parts)


def solve_animation(context, *, frame_start, frame_end, mode=KEYED, progress=None) -> AnimationOutcome:
    """The whole run at once (background scripts, execute()): progress(run) after every frame."""
    try:
        run = AnimationRun.prepare(context, frame_start=frame_start, frame_end=frame_end, mode=mode)
    except bridge.BridgeError as e:
        return AnimationOutcome.error(str(e))
    while run.step(context):
        if progress is not None:
            progress(run)
    if progress is not None:
        progress(run)
    return run.finish()
