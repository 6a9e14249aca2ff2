"""Keyframes of the solved camera channels: one frame as keyframe_insert keys it, or a range in bulk."""

from __future__ import annotations

import bpy
import numpy as np

from . import versions
from .channels import DATA_PATHS

GROUP = "Object Transforms"
_DATA_PATHS = set(DATA_PATHS)  # on the camera data, not the object
_EPS = 1e-4  # frames: a key this close to the range's ends counts as inside


def key_camera(cam_obj, frame: float, paths, mover=None):
    """Key the solved channels `paths` (channels.solved_paths()) at `frame`, as keyframe_insert does
    (object channels in the Object Transforms group, on `mover` when given: a tracked object)."""
    for path in paths:
        if path in _DATA_PATHS:
            cam_obj.data.keyframe_insert(path, frame=frame)
        else:
            (cam_obj if mover is None else mover).keyframe_insert(path, frame=frame, group=GROUP)


def key_camera_range(cam_obj, frames, channels: dict, frame_range, mover=None):
    """Key the camera on every frame of `frames` in bulk, replacing its keys of those channels
    inside frame_range (inclusive) and leaving the keys outside it alone.

    channels: data path -> (n,) or (n, k) values, one row per frame; "lens" and "ortho_scale" go
    to the camera data, the others ("location", "rotation_euler", ...) to the object (`mover` when
    given: a tracked object, keyed in its own action)."""
    for path, values in channels.items():
        values = np.asarray(values, dtype=float)
        values = values.reshape(len(values), -1)
        if path in _DATA_PATHS:
            replace_keys(cam_obj.data, path, frames, values, frame_range, partner=cam_obj)
        else:
            if mover is None or mover == cam_obj:
                replace_keys(cam_obj, path, frames, values, frame_range, group=GROUP, partner=cam_obj.data)
            else:
                replace_keys(mover, path, frames, values, frame_range, group=GROUP)


def replace_keys(id_data, data_path, frames, values, frame_range, *, group="", partner=None):
    """values (n, k): F-curve `data_path`[i] of id_data gets a key (frames[j], values[j, i]) for
    every j, after its keys inside frame_range are removed (keyframe_points.add + foreach_set,
    not one keyframe_insert per key). New keys take the interpolation and handle type of
    Preferences > Animation, like keyframe_insert."""
    frames = np.asarray(frames, dtype=float)
    values = np.asarray(values, dtype=float).reshape(len(frames), -1)
    if not np.all(np.isfinite(values)) or not np.all(np.isfinite(frames)):
        raise ValueError(f"refusing to key {data_path} with values that are not finite")
    lo, hi = float(frame_range[0]) - _EPS, float(frame_range[1]) + _EPS
    fcurves = versions.ensure_fcurves(id_data, partner)
    edit = bpy.context.preferences.edit
    for index in range(values.shape[1]):
        fc = fcurves.find(data_path, index=index)
        if fc is None:
            fc = _new_fcurve(id_data, fcurves, data_path, index, group)
        points = fc.keyframe_points
        co = _get(points, "co")
        inside = np.flatnonzero((co[:, 0] >= lo) & (co[:, 0] <= hi))
        for i in inside[::-1]:
            points.remove(points[int(i)], fast=True)
        kept = len(points)
        n = len(frames)
        points.add(n)
        new = np.stack([frames, values[:, index]], axis=1)
        third = np.array([1.0 / 3.0, 0.0])
        for attr, offset in (("co", 0.0), ("handle_left", -third), ("handle_right", third)):
            arr = _get(points, attr)
            arr[kept:] = new + offset
            points.foreach_set(attr, arr.ravel())
        if edit.keyframe_new_interpolation_type != "BEZIER" or edit.keyframe_new_handle_type != "AUTO_CLAMPED":
            for j in range(kept, kept + n):
                kp = points[j]
                kp.interpolation = edit.keyframe_new_interpolation_type
                kp.handle_left_type = kp.handle_right_type = edit.keyframe_new_handle_type
        fc.update()  # sorts the keys and recomputes the automatic handles


def locked_channels(cam_obj, paths, mover=None) -> list:
    """The existing F-curves of the camera's `paths` that are locked, or in a locked group
    (keyframe_insert refuses those; a bulk write would go through)."""
    return _channels_where(cam_obj, paths, lambda fc: fc.lock or (fc.group is not None and fc.group.lock), mover)


def muted_channels(cam_obj, paths, mover=None) -> list:
    """The existing F-curves of the camera's `paths` that are muted, or in a muted group: Blender
    does not evaluate them, so keys written there never show."""
    return _channels_where(cam_obj, paths, lambda fc: fc.mute or (fc.group is not None and fc.group.mute), mover)


def _channels_where(cam_obj, paths, test, mover=None) -> list:
    out = []
    on_data = set(paths) & _DATA_PATHS
    obj = cam_obj if mover is None else mover
    for id_data, wanted in ((obj, set(paths) - on_data), (cam_obj.data, on_data)):
        if id_data is None or not wanted:  # an empty has no data
            continue
        out += [f"{fc.data_path}[{fc.array_index}]" for fc in versions.fcurves(id_data)
                if fc.data_path in wanted and test(fc)]  # fmt: skip
    return out


def _get(points, attr) -> np.ndarray:
    arr = np.empty(2 * len(points))
    points.foreach_get(attr, arr)
    return arr.reshape(-1, 2)


def _new_fcurve(id_data, fcurves, data_path, index, group):
    fc = versions.new_fcurve(id_data, fcurves, data_path, index, group)
    if data_path in ("location", "rotation_euler") and bpy.context.preferences.edit.use_insertkey_xyz_to_rgb:
        fc.color_mode = "AUTO_RGB"  # as keyframe_insert colours X, Y, Z
    return fc
