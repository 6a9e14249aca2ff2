"""Convert Motion (issue 21): the camera's animation over a range handed to the camera's tracked
object, the camera held at its pose on the current frame (to OBJECT), or the object's animation
handed to the camera, the object held (to CAMERA).

Through the lens nothing changes: on every frame the object's pose relative to the camera,
C^-1 O, is kept (to OBJECT: O' = C_ref C^-1 O and C' = C_ref; to CAMERA: C' = O_ref O^-1 C and
O' = O_ref), so its vertices project to the same pixels. The mover's channels are written through
its parent space and delta transforms on each frame, in its own rotation mode, its scale held; both
objects are keyed over the range in bulk (keys outside it untouched). Then every frame is evaluated
again and the object's corners projected through the camera as Blender evaluates both: a frame off
by more than VERIFY_PX puts every key back and says why.
"""

from __future__ import annotations

import bpy
import numpy as np

from . import bridge, channels, keyframes, numbers, pins, refusals, rig, verify
from .actions import Outcome
from .refusals import Refusal, named

OBJECT, CAMERA = "OBJECT", "CAMERA"
TO_ITEMS = (
    (OBJECT, "To Object", "The camera's motion over the range becomes the tracked object's; the camera holds its "
     "pose on the current frame"),
    (CAMERA, "To Camera", "The tracked object's motion over the range becomes the camera's; the object holds its "
     "pose on the current frame"),
)  # fmt: skip
VERIFY_PX = 0.01  # F-curves are float32: a converted frame lands within about 1e-4 px
_RIGID = 1e-6  # how far from a rotation the mover's basis may be, with its scale held


def convert(context, *, to: str, frame_start: int, frame_end: int) -> Outcome:
    """Convert the motion, or refuse with the scene as it was."""
    scene = context.scene
    original = (scene.frame_current, scene.frame_subframe)
    try:
        cam, obj = _pair(scene)
        mover, holder = (obj, cam) if to == OBJECT else (cam, obj)
        frames = _frames(to, frame_start, frame_end)
        for o in (mover, holder):
            _check_writable(o)
        now = _read(scene, (cam, obj, mover, holder), [original[0] + original[1]])[0]
        read = _read(scene, (cam, obj, mover, holder), frames)
        values = _values(mover, holder, now, read, to)
    except Refusal as e:
        scene.frame_set(original[0], subframe=original[1])
        return Outcome.refused(e)
    keys = [verify.Keys(o, _paths(o)) for o in (mover, holder)]
    saved = [(o, {p: tuple(getattr(o, p)) for p in _paths(o)}) for o in (mover, holder)]  # channels not keyed
    span = (int(frames[0]), int(frames[-1]))
    for o in (mover, holder):
        keyframes.key_camera_range(o, frames, values[o.name_full], span)
    miss = _check(scene, cam, obj, mover, holder, read, values, frames)
    if miss is not None:
        for k in keys:
            k.restore()
        for o, values_now in saved:
            for path, value in values_now.items():
                setattr(o, path, value)
        scene.frame_set(original[0], subframe=original[1])
        return Outcome.error(miss, "convert_missed")
    scene.frame_set(original[0], subframe=original[1])
    frames_text = pins.frames_to_text(range(span[0], span[1] + 1))
    what = (f"the motion of camera '{cam.name}' into '{obj.name}'" if to == OBJECT
            else f"the motion of '{obj.name}' into camera '{cam.name}'")  # fmt: skip
    holds = named(holder)
    text = (f"Converted {what} over frame{'s' * (span[1] > span[0])} {frames_text}; {holds[0].lower()}{holds[1:]} "
            f"holds its pose of frame {original[0]}, and through the lens nothing moved (every frame within "
            f"{numbers.pixels(VERIFY_PX)} of where it was)")  # fmt: skip
    cam.tltc.last_message = text
    return Outcome(True, text)


def _pair(scene):
    cam = refusals.active_camera(scene)
    return cam, rig.tracked(cam, scene)


def _frames(to, frame_start, frame_end) -> np.ndarray:
    if to not in (OBJECT, CAMERA):
        raise Refusal("unknown_direction", f"Unknown direction {to!r}: convert to 'OBJECT' or 'CAMERA'")
    frame_start, frame_end = int(frame_start), int(frame_end)
    if frame_end < frame_start:
        raise Refusal(
            "empty_range", f"The frame range {frame_start}..{frame_end} is empty: End must not be before Start"
        )
    return np.arange(frame_start, frame_end + 1)


def _check_action_single(o) -> None:
    """The keys written go into o's action: refused when another object uses it too (it would move)."""
    ad = o.animation_data
    action = ad.action if ad is not None else None
    if action is None:
        return
    others = [x.name for x in bpy.data.objects if x != o and x.animation_data is not None
              and x.animation_data.action == action]  # fmt: skip
    if others:
        raise Refusal(
            "shared_action",
            f"The action '{action.name}' of {named(o)} is used by '{others[0]}' too: converting would move it as "
            "well. Make the action single-user (the number beside its name in the Action editor), then convert",
        )


def _paths(o) -> list:
    return ["location", channels.rotation_path(o)]


def _check_writable(o) -> None:
    """The refusals of a solve's written channels (linked, constrained, driven, locked or muted
    F-curves, a transform no pose is written through), for the location and rotation of o."""
    solved = channels.Solved(focal=False, location=True, rotation=True, shift=False)
    refusals.check_transform(o)
    _check_action_single(o)
    refusals.check_writable(o, solved, channels.is_constrained(o))
    paths = _paths(o)
    refusals.check_keyable(o, keyframes.locked_channels(o, paths), keyframes.muted_channels(o, paths))


def _read(scene, objects, frames) -> list:
    """Per frame: {name: (world (4, 4), parent space (4, 4), deltas, scale (3,))} of the objects, as
    Blender evaluates them there (each checked: a parent's keyed scale can shear it on some frames);
    the scale is its own times its delta scale, as keyed there."""
    out = []
    for f in frames:
        whole = int(np.floor(f))
        scene.frame_set(whole, subframe=float(f - whole))
        here = {}
        for o in objects:
            refusals.check_world_matrix(o)
            scale = np.asarray(o.scale, dtype=float) * np.asarray(o.delta_scale, dtype=float)
            here[o.name_full] = (np.array(o.matrix_world, dtype=float), channels.parent_space(o), channels.deltas(o),
                                 scale)  # fmt: skip
        out.append(here)
    return out


def _values(mover, holder, now, read, to) -> dict:
    """{name: {path: (n, k) values}} of the mover and the holder on every frame of `read`."""
    held = now[holder.name_full][0]  # the holder's pose on the current frame
    out = {mover.name_full: {p: [] for p in _paths(mover)}, holder.name_full: {p: [] for p in _paths(holder)}}
    compat = {o.name_full: tuple(getattr(o, channels.rotation_path(o))) for o in (mover, holder)}
    for here in read:
        world_m = here[mover.name_full][0]
        world_h = here[holder.name_full][0]
        # Both keep the relative pose: the mover takes the holder's change, H_ref H^-1.
        targets = {mover.name_full: held @ np.linalg.solve(world_h, world_m), holder.name_full: held}
        for o in (mover, holder):
            _, space, delta, scale = here[o.name_full]
            location, rotation = _basis(o, targets[o.name_full], space, delta, scale)
            value = channels.rotation_value(o, rotation, compat[o.name_full])
            compat[o.name_full] = value
            out[o.name_full]["location"].append(location)
            out[o.name_full][channels.rotation_path(o)].append(value)
    return {name: {p: np.asarray(v, dtype=float) for p, v in paths.items()} for name, paths in out.items()}


def _basis(o, world, space, delta, scale) -> tuple:
    """(location (3,), rotation (3, 3)) of o's channels that put it at `world` with its scale (as keyed
    at that frame) held: world = space T(location + delta location) R(delta) R(rotation) S. Refusal
    when no rotation does (the pose asks for another scale: the other object's scale is animated)."""
    location, rotation = bridge.world_to_basis(world, space, *delta, scale)
    if not np.allclose(rotation.T @ rotation, np.eye(3), atol=_RIGID) or np.linalg.det(rotation) < 0.0:
        raise Refusal(
            "not_rigid",
            f"{named(o)} cannot take the motion with its scale held: the other object's scale (or a parent's) "
            "changes over the range. Hold their scales, or convert a range where they do not change",
        )
    return location, rotation


def _corners(obj) -> np.ndarray:
    """(9, 4) homogeneous points of obj: its bounding box's corners and its origin (local)."""
    local = np.array([tuple(c) for c in obj.bound_box] + [(0.0, 0.0, 0.0)], dtype=float)
    return np.hstack([local, np.ones((len(local), 1))])


def _check(scene, cam, obj, mover, holder, read, values, frames) -> tuple:
    """None once every frame, evaluated again, projects the object's corners within VERIFY_PX of
    where they were; else the report's sentence for the first frame that does not."""
    corners = _corners(obj)
    off = None
    for i, f in enumerate(frames):
        scene.frame_set(int(f))
        intr = bridge.camera_data_to_intrinsics(scene.render, cam.data)
        rays = []
        for C, O in ((read[i][cam.name_full][0], read[i][obj.name_full][0]),
                     (np.array(cam.matrix_world, dtype=float), np.array(obj.matrix_world, dtype=float))):  # fmt: skip
            rays.append(bridge.world_to_core(C, intr).to_camera((O @ corners.T).T[:, :3]))
        # The turn of each corner's ray through the camera, in pixels at the centre of the frame (focal x
        # angle): a pixel shift where the corner is in view, and bounded beside or behind the camera.
        a, b = rays
        turn = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), (a * b).sum(axis=1))
        shift = float(intr.focal * np.max(turn))
        if not shift <= VERIFY_PX:
            off = (i, int(f), shift, _unheld(mover, holder, values, i))
            break
    if off is None:
        return None
    _, f, shift, unheld = off
    why = "; ".join(verify.channel_cause(o, path, f) for o, path in unheld)
    return (
        f"Nothing converted: at frame {f}, '{obj.name}' as Blender evaluates it would move by "
        f"{numbers.pixels(shift)} through camera '{cam.name}'" + (f" ({why})" if why else "") + "; every key is as "
        "it was"
    )


def _unheld(mover, holder, values, i) -> list:
    """(object, path) of the channels that do not hold the value keyed at the i-th frame, evaluated now."""
    out = []
    for o in (mover, holder):
        for path in _paths(o):
            keyed = values[o.name_full][path][i]
            now = np.asarray(getattr(o, path), dtype=float)
            if not np.allclose(now, keyed, rtol=1e-5, atol=1e-5):
                out.append((o, path))
    return out
