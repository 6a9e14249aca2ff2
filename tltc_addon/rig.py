"""What a solve moves (issue 21, cam.tltc.solve_for): the camera, or the camera's tracked object
seen by the camera held where it is.

A solve runs in the frame of what it moves. For the camera that is the world. For a tracked object it
is the object's own rigid frame F (its world matrix without its scale): there the pins are the object's
points, fixed, and the camera is a view whose pose is the camera's relative to the object, F^-1 C. That
view is what core solves, as it solves a camera; the object's new rigid frame is then C V^-1, its
scale held, and its channels are written through its parent and delta transforms in its own rotation
mode, as the camera's are. Everything here is float64 except what Blender stores.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import core
from . import bridge, channels, pins
from .modes import CAMERA, OBJECT
from .refusals import Refusal, named

_RIGID = 1e-6  # how far from a rotation the object's basis may be, with its scale held
_EYE3 = np.eye(3)


@dataclass(frozen=True)
class Pose:
    """What one frame's channels are written through, read at that frame: the mover's parent space
    and delta transforms, the solve's frame F (4, 4) (identity for the camera), the camera's world
    matrix C (without its scale for an object's solve), the mover's scale (its own times its delta
    scale, as keyed there) and its world matrix's (the parents' included)."""

    space: np.ndarray
    delta: tuple
    frame: np.ndarray
    camera: np.ndarray
    scale: np.ndarray
    world_scale: np.ndarray


def rigid(world) -> np.ndarray:
    """(4, 4) the world matrix without its scale: unit columns (a sheared one is refused before)."""
    M = np.array(world, dtype=float)
    B = M[:3, :3]
    B /= bridge.column_lengths(B)
    return M


def rigid_inverse(F) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = F[:3, :3].T
    out[:3, 3] = -F[:3, :3].T @ F[:3, 3]
    return out


def object_world(camera_rigid, view: core.Camera, scale) -> np.ndarray:
    """(4, 4) the object's world matrix that puts the camera (its rigid world matrix camera_rigid) at
    `view`, the camera's pose in the object's rigid frame: C V^-1, its columns of the object's world
    `scale`."""
    F = camera_rigid @ rigid_inverse(bridge.core_to_world(view))
    F[:3, :3] *= np.asarray(scale, dtype=float)
    return F


class Rig:
    """The camera, and what a solve of it moves: `mover`, the camera itself (CAMERA) or its tracked
    object (OBJECT)."""

    def __init__(self, cam, mode: str = CAMERA):
        if mode not in (CAMERA, OBJECT):
            raise ValueError(f"a rig moves the camera or its tracked object, not {mode!r}")
        self.cam, self.mode = cam, mode
        self.mover = cam if mode == CAMERA else tracked(cam)

    @property
    def moves_object(self) -> bool:
        return self.mode == OBJECT

    def rotation_path(self) -> str:
        return channels.rotation_path(self.mover)

    def pose(self) -> Pose:
        """The frame's Pose, as Blender has it now."""
        mover = self.mover
        camera = np.array(self.cam.matrix_world, dtype=float)
        if not self.moves_object:
            return Pose(channels.parent_space(mover), channels.deltas(mover), np.eye(4), camera, np.ones(3), np.ones(3))
        world = np.array(mover.matrix_world, dtype=float)
        scale = np.asarray(mover.scale, dtype=float) * np.asarray(mover.delta_scale, dtype=float)
        B = world[:3, :3]
        norms = bridge.column_lengths(B)
        world[:3, :3] /= norms
        return Pose(channels.parent_space(mover), channels.deltas(mover), world, rigid(camera), scale, norms)

    def to_frame(self, world_points, pose: Pose) -> np.ndarray:
        """(m, 3) world points in the solve's frame."""
        P = np.asarray(world_points, dtype=float)
        if not self.moves_object:
            return P
        F = pose.frame
        return (P - F[:3, 3]) @ F[:3, :3]

    def view(self, camera_world, intr: bridge.Intrinsics, pose: Pose) -> core.Camera:
        """The core camera of a camera at camera_world (its world matrix) in the solve's frame."""
        if not self.moves_object:
            return bridge.world_to_core(camera_world, intr)
        # F^-1 C: world_to_core takes the camera's scale off its columns (F's rotation keeps their lengths)
        return bridge.world_to_core(rigid_inverse(pose.frame) @ np.asarray(camera_world, dtype=float), intr)

    def start(self, intr: bridge.Intrinsics, pose: Pose) -> core.Camera:
        """The camera as it is at the frame, in the solve's frame: where a solve starts."""
        return self.view(pose.camera, intr, pose)

    def values(self, camera: core.Camera, intr: bridge.Intrinsics, pose: Pose, compat=None) -> dict:
        """Every channel's value for a solved camera (core, in the solve's frame): the mover's location
        and rotation (continuous with `compat`, a previous value of its rotation channel), the camera
        data's lens (or orthographic scale) and shift."""
        if not self.moves_object:
            return channels.all_values(self.cam, camera, intr, pose.space, compat, pose.delta)
        mover = self.mover
        world = object_world(pose.camera, camera, pose.world_scale)
        location, rot3 = bridge.world_to_basis(world, pose.space, *pose.delta, pose.scale)
        if not float(np.abs(rot3.T @ rot3 - _EYE3).max()) <= _RIGID or bridge.det3(rot3.tolist()) < 0.0:
            raise ValueError(f"{named(mover)} cannot take that pose with its scale held")
        out = {"location": tuple(float(c) for c in location),
               self.rotation_path(): channels.rotation_value(mover, rot3, compat)}  # fmt: skip
        out[bridge.lens_path(self.cam.data)] = intr.focal_to_blender(camera.focal)
        out["shift_x"], out["shift_y"] = intr.principal_point_to_shift(camera.principal_point)
        return out


def tracked(cam, scene=None):
    """The camera's tracked object, checked: an object (in `scene`, when given), not a camera, neither
    moving with the camera nor moving it. Raises Refusal."""
    obj = cam.tltc.tracked_object
    if obj is None:
        raise Refusal(
            "no_tracked_object",
            f"Camera '{cam.name}' has no Tracked Object: set it (TTL Camera > Animation) to the object it sees move",
        )
    if obj.type == "CAMERA" or obj == cam:
        raise Refusal("tracked_camera", f"The tracked object '{obj.name}' is a camera: track an object, not a camera")
    if scene is not None and not pins.in_scene(obj, scene):
        raise Refusal(
            "tracked_object_missing",
            f"The tracked object '{obj.name}' is not in the scene (was it deleted?): set Tracked Object again",
        )
    for child, parent in ((obj, cam), (cam, obj)):
        if pins.moves_with(child.parent, parent):
            raise Refusal(
                "moves_with",
                f"{named(child)} is a child of {named(parent)}, so it moves with it: unparent it (keeping its "
                "transform) first",
            )
    return obj


def mover_of(cam):
    """What a solve of the camera moves, as its settings say (the camera when its tracked object cannot
    be solved: the solve's set-up refuses that with its sentence)."""
    try:
        return Rig(cam, OBJECT if cam.tltc.solve_for == OBJECT else CAMERA).mover
    except Refusal:
        return cam

