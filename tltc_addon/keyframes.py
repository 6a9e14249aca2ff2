"""Keyframes of the solved camera channels: lens, location, and the rotation of its mode."""

from __future__ import annotations

from . import bridge


def key_camera(cam_obj, frame: float):
    """Key lens, location and rotation (the property that matches rotation_mode) at `frame`."""
    cam_obj.keyframe_insert("location", frame=frame, group="Object Transforms")
    cam_obj.keyframe_insert(bridge.rotation_path(cam_obj), frame=frame, group="Object Transforms")
    cam_obj.data.keyframe_insert("lens", frame=frame)
