"""One check of what every solve writes, on every path (Solve Camera, every lens mode of Solve
Animation, the shared solve, the end of a drag): after writing and keying, the frame is evaluated
again as Blender evaluates it (scene.frame_set of the frame solved, subframe included), the pins'
points are read again (a pinned object may depend on the camera), the camera is taken as evaluated
(its constraints, drivers, keys and F-curve modifiers) and every pin is measured from scratch.
What misses by more than the solve's own error plus TOLERANCE_PX is undone (the camera's channels
and keys put back), naming what moves it where that can be told: a constraint, a driver, an
F-curve modifier, keys that put another value back, a pinned object that depends on the camera.

A single solve (or a drag, or the shared solve) is refused as a whole; a run undoes the frames
that miss and keeps the others (check_run)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import bpy
import numpy as np

from .. import core
from . import bridge, channels, line_pins, numbers, pins, plate, rig, versions
from .refusals import Refusal

# The camera as written (through Blender's float32 matrices and properties) may miss the pins by
# this much more than the solve did before it counts as a different camera.
TOLERANCE_PX = 0.05
# Keys this close (frames) to a frame are on it.
_EPS = 1e-4
# A run's check passes over its frames at most this many times (a frame undone can change another).
_PASSES = 3
WORST = 3  # names shown in a sentence


@dataclass
class Expected:
    """What one camera written at one frame must show: the pins taking part (places in the set's
    pins), their points as solved (k, 3 world) and targets (k, 2 core pixels), the solve's own
    errors there (k,) and which of them the check holds to the solve (inliers with a weight); the
    same for the lines taking part (None without); the channel values written (by data path) and
    those of the channels not solved, as the solve read them (`held`); `index`: the frame's place in
    a run."""

    frame: float
    active: np.ndarray
    points: np.ndarray
    targets: np.ndarray
    solved: np.ndarray
    counted: np.ndarray
    lines: line_pins.LineArrays | None = None
    line_solved: np.ndarray | None = None
    line_counted: np.ndarray | None = None
    values: dict | None = None
    index: int = 0
    held: dict | None = None


@dataclass
class Measured:
    """One camera measured at one frame as Blender evaluates it: each pin's and line's error in
    pixels (inf: behind the camera, or not readable), the points read again, the camera read back,
    and by how much each counted pin (and line) misses more than the solve did."""

    errors: np.ndarray
    line_errors: np.ndarray
    excess: np.ndarray
    line_excess: np.ndarray
    points: np.ndarray | None
    camera: core.Camera | None
    unreadable: str = ""  # why the pins could not be read again

    @property
    def worst(self) -> float:
        both = np.concatenate([self.excess, self.line_excess]) if self.line_excess.size else self.excess
        if not both.size:
            return 0.0
        worst = float(both.max())
        return math.inf if math.isnan(worst) else worst  # a NaN is as bad as it gets

    @property
    def ok(self) -> bool:
        return self.worst <= TOLERANCE_PX

    def errors_for(self, targets) -> np.ndarray:
        """(k,) the pins' errors against other targets (core pixels), through the camera measured."""
        if self.camera is None or self.points is None:
            return np.full(len(targets), np.inf)
        return pin_errors(self.camera, self.points, targets)


def frame_now(scene) -> float:
    """The scene's frame, subframe included (what a solve at the current frame solves, and keys)."""
    return scene.frame_current + scene.frame_subframe


def evaluate(scene, frame: float) -> None:
    """Evaluate the scene at `frame` (a float: its subframe) as a frame change does."""
    whole = math.floor(frame)
    scene.frame_set(int(whole), subframe=float(frame - whole))


def evaluated_camera(depsgraph, setup, pose=None) -> core.Camera:
    """The core camera of the setup's camera as the depsgraph evaluates it (constraints, drivers,
    keys and F-curve modifiers applied), with its clip's lens read back."""
    cam = setup.cam
    ev = cam.evaluated_get(depsgraph)
    intr = setup.intrinsics_of(ev.data)  # in the frame it is solved in (its photo's; the plate's under overscan)
    pose = evaluated_pose(depsgraph, setup) if pose is None else pose
    camera = setup.rig.view(ev.matrix_world, intr, pose)
    return bridge.with_distortion(camera, plate.distortion(setup.scene, cam, setup.frame_render)
                                  if setup.solved.lens else None)  # fmt: skip


def evaluated_pose(depsgraph, setup):
    """The solve's frame as the depsgraph evaluates it (a tracked object's: where it is now)."""
    if not setup.rig.moves_object:
        return setup.pose
    ev = setup.mover.evaluated_get(depsgraph)
    return replace(setup.pose, frame=rig.rigid(ev.matrix_world))


def pin_errors(camera, points, targets) -> np.ndarray:
    """(m,) each point's distance in pixels from its target through `camera` (inf at or behind a perspective
    camera); ValueError where its lens cannot be followed."""
    pixels, depth = camera.image(points)
    d = pixels - targets
    err = np.sqrt((d * d).sum(axis=1))
    if not camera.orthographic:
        err[depth <= 0.0] = np.inf
    return err


def measure(depsgraph, setup, expected: Expected) -> Measured:
    """Measure one camera's pins (and lines) from scratch in the scene as evaluated now: the points
    read again, the camera as evaluated."""
    k = len(expected.active)
    n = len(expected.lines) if expected.lines is not None else 0
    pose = evaluated_pose(depsgraph, setup)  # once: the camera and the pins in the same frame
    camera = evaluated_camera(depsgraph, setup, pose)
    try:
        points = pins.world_positions(depsgraph, setup.pins, setup.cam)[expected.active]
        points = setup.rig.to_frame(points, pose)
        lines = None
        if n:
            now = line_pins.read(depsgraph, setup.lines, setup.intr, setup.cam)
            lines = replace(expected.lines, ends=now.ends, dirs=now.dirs)  # the segments as solved
    except Refusal as e:
        inf = np.full(k, np.inf)
        return Measured(inf, np.full(n, np.inf), np.where(expected.counted, np.inf, 0.0),
                        np.where(expected.line_counted, np.inf, 0.0) if n else np.zeros(0), None, camera,
                        e.message)  # fmt: skip
    errors = pin_errors(camera, points, expected.targets)
    excess = _excess(errors, expected)
    line_errors, line_excess = np.zeros(0), np.zeros(0)
    if n:
        line_errors = lines.measure(camera)
        line_excess = np.where(expected.line_counted, line_errors - expected.line_solved, 0.0)
    return Measured(errors, line_errors, excess, line_excess, points, camera)


class World:
    """The pins of runs that share one camera (Solve For Both's parts: their setups), measured in the
    world through the camera as evaluated there: the same pixels as in each run's own frame (the world's
    moved rigidly), every part's pins read again in one pass."""

    def __init__(self, setups):
        self.cam = setups[0].cam
        rows = [s.pins.rows for s in setups]
        self.pins = pins.PinSet(setups[0].pins.collection, np.concatenate(rows))
        self.at = np.cumsum([0] + [len(r) for r in rows])[:-1]  # where each part's pins start in self.pins

    def measure(self, depsgraph, camera, items) -> list | None:
        """[Measured] of each (part, Expected) in items through `camera`; None where a part has lines or a
        pin cannot be read (measure() then says why, part by part)."""
        if any(e.lines is not None for _, e in items):
            return None
        try:
            world = pins.world_positions(depsgraph, self.pins, self.cam)
        except Refusal:
            return None
        errors = pin_errors(camera, np.concatenate([world[self.at[p] + e.active] for p, e in items]),
                            np.concatenate([e.targets for _, e in items]))  # fmt: skip
        out, lo = [], 0
        for _, e in items:
            err = errors[lo : lo + len(e.active)]
            lo += len(e.active)
            out.append(Measured(err, np.zeros(0), _excess(err, e), np.zeros(0), None, None))
        return out


def _excess(errors, expected: Expected) -> np.ndarray:
    """By how much each pin that counted misses more than the solve did (0 for the others)."""
    if expected.counted.all():
        return errors - expected.solved
    return np.where(expected.counted, errors - expected.solved, 0.0)


# What moves it -------------------------------------------------------------------------------


def _curves(id_data, path) -> list:
    return [fc for fc in versions.fcurves(id_data) if fc.data_path == path]


def channel_cause(owner, path, frame) -> str:
    """Why a channel of an object does not hold the value written at `frame`."""
    ad = owner.animation_data
    if ad is not None and any(d.data_path == path and not d.mute for d in ad.drivers):
        return f"a driver sets its {path}"
    curves = _curves(owner, path)
    modifiers = [m for fc in curves for m in fc.modifiers if not m.mute]
    if modifiers:
        kinds = ", ".join(dict.fromkeys(m.type.replace("_", " ").title() for m in modifiers))
        return f"an F-curve modifier ({kinds}) on its {path} changes the value keyed"
    if curves and not any(np.any(np.abs(_column(fc.keyframe_points, "co")[:, 0] - frame) < _EPS) for fc in curves):
        return f"its {path} is keyed on other frames, whose keys put their value back at frame {frame:g}"
    return f"its animation sets its {path}"


def _depends(obj, cam) -> str:
    """How a pinned object follows the camera, for the report."""
    for o in _chain(obj):
        for c in o.constraints:
            if c.enabled and getattr(c, "target", None) == cam:
                return f"follows camera '{cam.name}': constraint '{c.name}' of '{o.name}' targets it"
        ad = o.animation_data
        for d in ad.drivers if ad is not None else ():
            if any(t.id in (cam, cam.data) for v in d.driver.variables for t in v.targets):
                return f"follows camera '{cam.name}': a driver on {d.data_path} of '{o.name}' reads it"
    return ("is elsewhere once the frame is evaluated again: it depends on the camera, or it was moved without a key "
            "and its keys put it back (key it first)")


def _chain(obj):
    while obj is not None:
        yield obj
        obj = obj.parent


def causes(setup, expected: Expected, measured: Measured) -> list[str]:
    """What moves the camera (or its pins) away from the solve, where it can be told."""
    if measured.unreadable:
        return [measured.unreadable]
    cam, out = setup.mover, []
    before, now = expected.points, measured.points
    scale = 1.0 + np.abs(before).max(axis=1) if len(before) else np.zeros(0)
    moved = np.flatnonzero(np.linalg.norm(now - before, axis=1) > 1e-5 * scale)
    named = {}
    for j in moved:
        k = int(expected.active[j])
        obj = setup.pins.items[k].object
        named.setdefault(obj.name_full, (obj, k))
    for obj, k in named.values():
        out.append(f"{setup.pins.label(k)} is on '{obj.name}', which {_depends(obj, cam)}")
    on = [c for c in cam.constraints if c.enabled and c.influence > 0.0]
    if on and channels.is_constrained(cam):
        animated = versions.animated_paths(cam)
        names = ", ".join(f"'{c.name}'" + (" with its influence keyed" if c.path_from_id("influence") in animated
                                           else "") for c in on)  # fmt: skip
        out.append(f"its constraints ({names}) change it")
    for written, values in ((True, expected.values), (False, expected.held)):
        for path, value in (values or {}).items():
            owner = setup.cam.data if path in channels.DATA_PATHS else cam
            now_value = np.ravel(np.asarray(getattr(owner, path), dtype=float))
            want = np.ravel(np.asarray(value, dtype=float))
            if not np.allclose(now_value, want, rtol=1e-5, atol=1e-6):
                out.append(channel_cause(owner, path, expected.frame) if written else _held_cause(owner, path))
    return out or ["something else in the scene moves the camera or its pins"]


def _held_cause(owner, path) -> str:
    """Why a channel of the camera that was not solved is not what the solve read."""
    name = _NAMES.get(path, path)
    ad = owner.animation_data
    if ad is not None and any(d.data_path == path and not d.mute for d in ad.drivers):
        return f"a driver sets its {name}"
    if _curves(owner, path):
        return (f"its {name}, not solved, was changed without a key, and its keys put it back once the frame was "
                "evaluated again (key it first)")  # fmt: skip
    return f"something sets its {name}"


def worst_text(setup, expected: Expected, measured: Measured) -> str:
    """'Pin 'a' by 12.3 px' (or a line) for what misses most, beyond the solve's own error."""
    labels = [setup.pins.label(int(k)) for k in expected.active]
    values = list(measured.excess)
    if len(measured.line_excess):
        labels += [setup.lines.label(k) for k in range(len(measured.line_excess))]
        values += list(measured.line_excess)
    values = np.where(np.isnan(values), np.inf, values)
    j = int(np.argmax(values))
    return f"{labels[j]} by {px(float(values[j]))}"


def px(value: float) -> str:
    """A miss in pixels as a person reads it (no scientific notation)."""
    if not math.isfinite(value):
        return "an unknown amount (behind the camera, or not readable)"
    return numbers.pixels(value)


def refusal_text(setup, expected, measured) -> str:
    cam, mover = setup.cam, setup.mover
    who = f"Camera '{cam.name}'" if mover == cam else f"'{mover.name}' seen by camera '{cam.name}'"
    unchanged = "the camera is unchanged" if mover == cam else f"'{mover.name}' is unchanged"
    return (
        f"{who} as Blender evaluates it misses {worst_text(setup, expected, measured)} more than "
        f"the solve ({'; '.join(causes(setup, expected, measured))}): {unchanged}. Disable what moves "
        "it, or lock what it sets"
    )


# Putting keys back ---------------------------------------------------------------------------

_PAIRS = ("co", "handle_left", "handle_right")
_KINDS = (
    ("interpolation", np.int32), ("handle_left_type", np.int32), ("handle_right_type", np.int32),
    ("easing", np.int32), ("type", np.int32), ("amplitude", float), ("back", float), ("period", float),
    ("select_control_point", bool), ("select_left_handle", bool), ("select_right_handle", bool),
)  # fmt: skip


def _column(points, attr, dtype=float) -> np.ndarray:
    width = 2 if attr in _PAIRS else 1
    buf = np.empty(len(points) * width, dtype=dtype)
    points.foreach_get(attr, buf)
    return buf.reshape(-1, 2) if width == 2 else buf


def _read_points(points) -> dict:
    out = {attr: _column(points, attr) for attr in _PAIRS}
    out.update((attr, _column(points, attr, dtype)) for attr, dtype in _KINDS)
    return out


def _add_points(fc, saved: dict, which) -> None:
    """Add the saved keys `which` (a mask) to the F-curve, every property as it was."""
    n = int(np.count_nonzero(which))
    if not n:
        return
    points = fc.keyframe_points
    kept = len(points)
    points.add(n)
    for attr, dtype in [(a, float) for a in _PAIRS] + list(_KINDS):
        arr = _column(points, attr, dtype)
        arr[kept:] = saved[attr][which]
        points.foreach_set(attr, arr.ravel())


def _remove_points(fc, mask) -> None:
    points = fc.keyframe_points
    for i in np.flatnonzero(mask)[::-1]:
        points.remove(points[int(i)], fast=True)


class Keys:
    """The keys of the camera's channels `paths` (channels.solved_paths) as they are, to put back
    after keying: all of them and the animation data they live in (restore), or those on some
    frames of a run (restore_frames)."""

    def __init__(self, cam, paths, mover=None):
        self.cam, self.mover = cam, cam if mover is None else mover
        self.paths = list(paths)
        self.actions = {a.as_pointer() for a in bpy.data.actions}
        self.had = []  # per owner (camera, its data): (animation data?, action or None, its slots' identifiers)
        for owner in self._owners():
            ad = owner.animation_data
            action = ad.action if ad is not None else None
            slots = {s.identifier for s in action.slots} if action is not None and versions.LAYERED_ACTIONS else set()
            self.had.append((ad is not None, action, slots))
        self.groups = [{g.name for g in bag.groups} if bag is not None else set() for bag in map(_bag, self._owners())]
        self.curves = []  # (owner 0 or 1, path, index, saved keys or None when there was no F-curve)
        for path in self.paths:
            k = int(path in channels.DATA_PATHS)
            owner = self._owners()[k]
            value = getattr(owner, path)
            size = len(value) if hasattr(value, "__len__") else 1
            for index in range(size):
                fc = self._find(owner, path, index)
                self.curves.append((k, path, index, None if fc is None else _read_points(fc.keyframe_points)))

    def _owners(self):
        """(the object whose channels are keyed, the camera data); an empty has no data."""
        return (self.mover,) if self.cam.data is None else (self.mover, self.cam.data)

    @staticmethod
    def _find(owner, path, index):
        for fc in versions.fcurves(owner):
            if fc.data_path == path and fc.array_index == index:
                return fc
        return None

    def restore_frames(self, frames, frame_range) -> None:
        """Put back the keys as they were on `frames` (whole frames of a run that keyed
        frame_range, inclusive): the run's keys there removed, the ones it replaced there added."""
        frames = np.asarray(sorted(frames), dtype=float)
        if not len(frames):
            return
        lo, hi = frame_range[0] - _EPS, frame_range[1] + _EPS
        for k, path, index, saved in self.curves:
            fc = self._find(self._owners()[k], path, index)
            if fc is None:
                continue
            co = _column(fc.keyframe_points, "co")[:, 0]
            _remove_points(fc, np.min(np.abs(co[:, None] - frames[None, :]), axis=1) < _EPS)
            if saved is not None:
                s = saved["co"][:, 0]
                _add_points(fc, saved, (s >= lo) & (s <= hi) & np.isin(np.floor(s + 0.5), frames))
            fc.update()

    def restore(self) -> None:
        """Put back every key and the animation data as they were."""
        for k, path, index, saved in self.curves:
            owner = self._owners()[k]
            fc = self._find(owner, path, index)
            if fc is None:
                continue
            if saved is None:
                versions.ensure_fcurves(owner).remove(fc)
                continue
            _remove_points(fc, np.ones(len(fc.keyframe_points), bool))
            _add_points(fc, saved, np.ones(len(saved["co"]), bool))
            fc.update()
        for owner, groups in zip(self._owners(), self.groups, strict=True):  # groups keying made, now empty
            bag = _bag(owner)
            for group in list(bag.groups) if bag is not None else ():
                if group.name not in groups and not len(group.channels):
                    bag.groups.remove(group)
        for owner, (had_data, action, _slots) in zip(self._owners(), self.had, strict=True):
            ad = owner.animation_data
            if ad is None:
                continue
            if action is None and ad.action is not None:
                given, slot = ad.action, ad.action_slot if versions.LAYERED_ACTIONS else None
                ad.action = None
                if slot is not None and given.as_pointer() in self.actions and not self._slot_was(given, slot):
                    given.slots.remove(slot)  # layered actions: the slot keying made in an action that was there
            if not had_data:
                owner.animation_data_clear()
        for action in list(bpy.data.actions):
            if action.as_pointer() not in self.actions and action.users == 0:
                bpy.data.actions.remove(action)

    def _slot_was(self, action, slot) -> bool:
        return any(a is not None and a.as_pointer() == action.as_pointer() and slot.identifier in slots
                   for _h, a, slots in self.had)  # fmt: skip


def _bag(owner):
    """What holds the owner's F-curves and their groups (its action, or on layered actions its
    slot's channelbag), or None when it has none."""
    ad = owner.animation_data
    if ad is None or ad.action is None or (versions.LAYERED_ACTIONS and ad.action_slot is None):
        return None
    return versions.ensure_fcurves(owner).data


def animated(cam, paths, mover=None) -> list[str]:
    """The channels of `paths` that are already animated (keyed): written without a key, the next
    frame change puts their keys back (the object channels `mover`'s when given)."""
    on_object = versions.animated_paths(cam if mover is None else mover)
    on_data = versions.animated_paths(cam.data)
    return [p for p in paths if p in (on_data if p in channels.DATA_PATHS else on_object)]


_NAMES = {"location": "location", "rotation_euler": "rotation", "rotation_quaternion": "rotation",
          "rotation_axis_angle": "rotation", "lens": "focal length", "ortho_scale": "orthographic scale",
          "shift_x": "shift", "shift_y": "shift"}  # fmt: skip


def not_stored_text(cam, paths) -> str:
    """The report's (and the panel's) sentence for a result written on keyed channels without keying.
    cam: the object whose channels were written (the camera, or a tracked object: its location and
    rotation are its own, a focal length or shift is its camera's)."""

    def listed(ps):
        names = list(dict.fromkeys(_NAMES.get(p, p) for p in ps))
        return (names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]), len(names)

    if cam.type == "CAMERA":
        what, n = listed(paths)
        whose = f"the {what} of camera '{cam.name}'"
    else:
        groups = [(ps, who) for ps, who in (([p for p in paths if p not in channels.DATA_PATHS], f"'{cam.name}'"),
                                            ([p for p in paths if p in channels.DATA_PATHS], "its camera")) if ps]
        parts = [(listed(ps), who) for ps, who in groups]
        whose = " and ".join(f"the {what} of {who}" for (what, _), who in parts)
        n = sum(k for (_, k), _ in parts)
    return (
        f"not stored until it is keyed: {whose} {'is' if n == 1 else 'are'} "
        "keyed, and the next frame change puts the keys back (key it, or solve with Keyframe on)"
    )


# A single solve, the shared solve and a drag: one frame, refused as a whole --------------------


class Written:
    """A camera whose solved channels are being written (and keyed) at one frame: what to put back.
    Create it before writing; `values` are the channel values written."""

    def __init__(self, setup, keyframe: bool, saved=None):
        self.setup, self.keyframe = setup, keyframe
        self.saved = channels.snapshot(setup.cam, setup.mover) if saved is None else saved
        self.keys = Keys(setup.cam, setup.paths, setup.mover) if keyframe else None
        self.unkeyed = [] if keyframe else animated(setup.cam, setup.paths, setup.mover)
        self.values = {}
        self.moved = []  # (item, attribute): keyed targets or line ends moved without a key (check_written)

    def held(self) -> dict:
        """The values of the channels not solved, as they were before writing."""
        paths = set(self.setup.paths) | {channels.CLIP}
        return {p: v for p, v in self.saved.items() if p not in paths}

    def undo(self, view_layer) -> None:
        if self.keys is not None:
            self.keys.restore()
            view_layer.update()  # the keys evaluated again first: then the values as they were on top
        channels.restore(self.setup.cam, self.saved, self.setup.mover)


def expected_single(setup, sol, values, frame, targets=None, weights=None, lines=None, held=None) -> Expected:
    """A single solve's Expected (every pin of the set, its targets or `targets`, its weights or
    `weights`; its lines or `lines`, as solved; `held`: the values of the channels not solved)."""
    m = len(setup.pins)
    weights = setup.weights if weights is None else weights
    counted = weights > 0.0
    if getattr(sol, "inliers", None) is not None:
        counted = counted & np.asarray(sol.inliers, bool)
    lines = setup.line_arrays if lines is None else lines
    line_solved = line_counted = None
    if lines is not None and len(lines) and hasattr(sol, "edge_residuals"):
        line_solved = lines.errors(sol)
        line_counted = (lines.weights() > 0.0) & lines.inliers(sol)
    else:
        lines = None
    return Expected(float(frame), np.arange(m), setup.points, setup.targets if targets is None else targets,
                    np.asarray(sol.errors, float), counted, lines, line_solved, line_counted,
                    {p: values[p] for p in setup.paths}, held=held)  # fmt: skip


def check_written(context, written: list, expected: list) -> list:
    """Evaluate the frame again (unless that would put back keys of channels written without a
    key: they are measured as they show now) and measure each camera written. When one misses,
    undo all of them and raise Refusal("written_differs") naming what moves it. Returns the
    Measured of each."""
    scene = context.scene
    if any(w.unkeyed for w in written):
        context.view_layer.update()
    else:
        inputs = [_inputs(w.setup.cam) for w in written]
        evaluate(scene, expected[0].frame)
        for w, saved in zip(written, inputs, strict=True):  # targets set without a key stay as the solve read them
            w.moved = _put_back(w.setup.cam, saved)
    depsgraph = context.evaluated_depsgraph_get()
    measured = [measure(depsgraph, w.setup, e) for w, e in zip(written, expected, strict=True)]
    for w, e, m in zip(written, expected, measured, strict=True):
        if not m.ok:
            text = refusal_text(w.setup, e, m)
            for each in reversed(written):
                each.undo(context.view_layer)
            context.view_layer.update()
            raise Refusal("written_differs", text)
    return measured


def _inputs(cam) -> list:
    """The camera's pins' targets and lines' ends in the image, as they are (frame coordinates)."""
    settings = cam.tltc
    places = ((settings.pins, "target"), (settings.lines, "start"), (settings.lines, "end"))
    return [(collection, attr, pins.column(collection, attr, 2)) for collection, attr in places if len(collection)]


def _put_back(cam, inputs) -> list:
    """Set again the targets and line ends that the frame evaluated again changed (keyed ones that
    were moved without a key: a solve must not lose them); the (item, attribute) of each."""
    moved = []
    for collection, attr, saved in inputs:
        now = pins.column(collection, attr, 2)
        if not np.array_equal(now, saved):
            collection.foreach_set(attr, saved.ravel())
            moved += [(collection[int(i)], attr) for i in np.flatnonzero(np.any(now != saved, axis=1))]
    return moved


def store_inputs(written: list, frame: float) -> str:
    """The keyed targets and line ends that a solve used as moved without a key (check_written
    found them put back by the frame's keys): keyed at `frame` along with the camera when the solve
    keys, so the next frame change keeps both; else the sentence that says they go back ("")."""
    moved = [(w, item, attr) for w in written for item, attr in w.moved]
    if not moved:
        return ""
    if all(w.keyframe for w, _item, _attr in moved):
        for _w, item, attr in moved:
            item.keyframe_insert(attr, frame=frame)
        return ""
    names = sorted({f"'{item.name}'" for _w, item, _attr in moved})
    shown = ", ".join(names[:WORST]) + (f" and {len(names) - WORST} more" if len(names) > WORST else "")
    return (f"the keyed target{'s' * (len(names) > 1)} of {shown} moved without a key: the next frame change puts "
            "back their keys, and the camera no longer matches them (key them, or solve with auto-keying on)")


# A run: every keyed frame, the frames that miss undone -----------------------------------------


@dataclass
class Undone:
    """A frame of a run whose keys were put back: what missed, by how much, and why."""

    frame: int
    worst: float
    what: str  # 'Pin 'a' by 12 px'
    why: str  # the causes, joined


def check_run(scene, view_layer, setup, expected: list, keys: Keys, frame_range) -> tuple[list, list]:
    """Evaluate every frame of a run that was solved (Expected per frame) after its keys were
    written, and put back the keys of the frames that miss (they are as they were before the run).
    Returns (Measured per Expected, None where undone; the Undone frames). When a frame still misses
    after _PASSES passes, every frame is undone."""
    return check_runs(scene, view_layer, [(setup, expected, keys)], frame_range)[0]


def check_runs(scene, view_layer, parts: list, frame_range) -> list[tuple[list, list]]:
    """check_run for runs keyed together over the same frames (Solve For Both: the camera's and its
    tracked object's), `parts` a list of (setup, Expected per frame, Keys): each frame evaluated once
    for all of them. A part that misses at a frame has its keys there put back, and everything kept is
    measured again (one part's keys move what the other's pins are measured through)."""
    results = [([None] * len(expected), set(), []) for _, expected, _ in parts]  # measured, undone indices, Undone
    frames = {}  # frame -> [(part, index)]
    for p, (_, expected, _) in enumerate(parts):
        for i, e in enumerate(expected):
            frames.setdefault(e.frame, []).append((p, i))
    pending = sorted(frames)
    # the part whose frame is the world (the camera's): every part's pins measured through its camera, read
    # in one pass (World)
    world = next((s for s, _, _ in parts if not s.rig.moves_object), None) if len(parts) > 1 else None
    together = World([s for s, _, _ in parts]) if world is not None else None
    for _ in range(_PASSES):
        bad = {}  # part -> its frames that missed in this pass
        for frame in pending:
            if all(i in results[p][1] for p, i in frames[frame]):
                continue  # nothing kept at this frame
            evaluate(scene, frame)
            here = [(p, i) for p, i in frames[frame] if i not in results[p][1]]
            fast = None
            if together is not None:
                fast = together.measure(view_layer.depsgraph, evaluated_camera(view_layer.depsgraph, world),
                                        [(p, parts[p][1][i]) for p, i in here])  # fmt: skip
            for k, (p, i) in enumerate(here):
                setup, expected, _ = parts[p]
                measured, undone, out = results[p]
                e = expected[i]
                m = None if fast is None else fast[k]
                if m is None or not m.ok:  # (a miss is measured again in the part's own frame, for its causes)
                    m = measure(view_layer.depsgraph, setup, e)
                if m.ok:
                    measured[i] = m
                    continue
                measured[i] = None
                bad.setdefault(p, []).append(frame)
                undone.add(i)
                out.append(Undone(int(round(e.frame)), m.worst, worst_text(setup, e, m),
                                  "; ".join(causes(setup, e, m))))  # fmt: skip
        if not bad:
            return [(measured, sorted(out, key=lambda u: u.frame)) for measured, _, out in results]
        for p, missed in bad.items():
            parts[p][2].restore_frames([round(f) for f in missed], frame_range)
    # still missing: nothing kept
    return [([None] * len(expected), sorted(out, key=lambda u: u.frame))
            for (_, expected, _), (_, _, out) in zip(parts, results, strict=True)]  # fmt: skip


def undone_text(cam, undone: list) -> str:  # cam: the object the run keyed (the camera, or a tracked object)
    """'; 11 frames not kept (their keys are as they were before the run), where camera 'Camera' as
    Blender evaluates it misses the pins: frames 2-12: Pin 'a' by 300 px at worst (its constraints
    ('Copy Location') change it)'."""
    if not undone:
        return ""
    groups = {}
    for u in undone:
        groups.setdefault(u.why, []).append(u)
    parts = []
    for why, group in groups.items():
        worst = max(group, key=lambda u: u.worst if math.isfinite(u.worst) else math.inf)
        frames = pins.frames_to_text([u.frame for u in group])
        parts.append(f"frame{'s' * (len(group) > 1)} {frames}: {worst.what}{' at worst' * (len(group) > 1)} ({why})")
    n = len(undone)
    who = f"camera '{cam.name}'" if cam.type == "CAMERA" else f"'{cam.name}'"  # or a tracked object (issue 21)
    return (f"; {n} frame{'s' * (n > 1)} not kept (their keys are as they were before the run), where {who} as "
            "Blender evaluates it misses the pins: " + "; ".join(parts))  # fmt: skip
