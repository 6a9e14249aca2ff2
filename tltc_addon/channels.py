"""The camera's channels a solve writes: which paths they are, the space they are written through
(parent and delta transforms, in float64), their values for a solved camera (continuous with the
previous ones), writing them, and a snapshot to put them back bit for bit."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from mathutils import Euler, Matrix

from .. import core
from ..core import quaternion as cq
from . import bridge, plate

ROTATION_PATHS = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}
DATA_PATHS = ("lens", "ortho_scale", "shift_x", "shift_y")  # on the camera data, not the object
# The cosine of the middle Euler angle below which a single-precision decomposition's error (1e-7 rad,
# grown as 1 / cos of it) is refined in float64: within about 14 degrees of a gimbal lock.
GIMBAL_COS = 0.25
CLIP = "clip"  # snapshot(): the clip's tracking camera, not a channel of the camera


@dataclass(frozen=True)
class Solved:
    """What a solve may change, in Blender's words (focal, location, rotation, shift) and core's
    (lock, stiffness, solve_principal_point)."""

    focal: bool
    location: bool
    rotation: bool
    shift: bool
    stiffness: tuple = (1.0, 1.0, 1.0, 1.0)  # focal, location, rotation, shift
    distortion: tuple = ()  # the coefficients of the clip's lens solved, in core's names ("k1", "k2")
    lens: bool = False  # the start camera carries the clip's distortion
    hold_focal: bool = False  # written at the start's focal length (a focal prior of sigma 0), not solved
    priors: tuple = ()  # core.priors as ((name, value, sigma), ...) in core's units (pixels, radians)

    @property
    def lock(self) -> tuple:
        names = (("focal", self.focal and not self.hold_focal), ("position", self.location),
                 ("rotation", self.rotation), ("distortion", not self.lens or bool(self.distortion)))  # fmt: skip
        return tuple(name for name, on in names if not on)

    def core_options(self) -> dict:
        """The keyword arguments of core.solve for what is solved."""
        f, loc, rot, shift = self.stiffness
        options = {
            "lock": self.lock,
            "stiffness": {"focal": f, "position": loc, "rotation": rot, "principal_point": shift},
            "solve_principal_point": self.shift,
        }
        if self.distortion:
            options["solve_distortion"] = tuple(self.distortion)
        if self.priors:
            options["priors"] = {name: (value, sd) for name, value, sd in self.priors}
        return options


def rotation_path(cam) -> str:
    """The object channel of the camera's rotation mode."""
    return ROTATION_PATHS.get(cam.rotation_mode, "rotation_euler")


def solved_paths(cam, solved: Solved, mover=None) -> list:
    """The data paths of the channels a solve writes and keys (object channels, of `mover` when it is
    not the camera (a tracked object, issue 21), then camera data)."""
    paths = []
    if solved.location:
        paths.append("location")
    if solved.rotation:
        paths.append(rotation_path(cam if mover is None else mover))
    if solved.focal:
        paths.append(bridge.lens_path(cam.data))
    if solved.shift:
        paths += ["shift_x", "shift_y"]
    return paths


def snapshot(cam, mover=None) -> dict:
    """The exact values of every channel a solve may write, by data path (to put back bit for bit,
    or to hold when a frame cannot be solved), and under CLIP the camera's clip with the values of
    its tracking camera a solve may write. The object channels are `mover`'s when it is given (a
    tracked object, issue 21)."""
    obj = cam if mover is None else mover
    path = rotation_path(obj)
    saved = {"location": tuple(obj.location), path: tuple(getattr(obj, path))}
    saved.update((name, getattr(cam.data, name)) for name in DATA_PATHS)
    clip = cam.tltc.clip
    if plate.readable(clip):
        saved[CLIP] = (clip, plate.snapshot(clip))
    return saved


def restore(cam, saved: dict, mover=None) -> None:
    """Put back a snapshot() (of the same `mover`), setting only the channels that changed."""
    for path, value in saved.items():
        if path == CLIP:
            plate.restore(*value)
            continue
        owner = cam.data if path in DATA_PATHS else (cam if mover is None else mover)
        now = getattr(owner, path)
        if (tuple(now) if isinstance(value, tuple) else now) != value:
            setattr(owner, path, value)


def _matrix(m) -> np.ndarray:
    return np.array(m, dtype=float)


def delta_rotation(cam) -> np.ndarray:
    """(3, 3) the camera's delta rotation in its rotation mode (Python exposes no delta axis-angle:
    Blender's is no rotation)."""
    mode = cam.rotation_mode
    if mode == "QUATERNION":
        return _matrix(cam.delta_rotation_quaternion.normalized().to_matrix())
    if mode == "AXIS_ANGLE":
        return np.eye(3)
    return _matrix(Euler(cam.delta_rotation_euler, mode).to_matrix())


def parent_space(cam) -> np.ndarray:
    """(4, 4) float64 S with world = S @ basis: the parent chain's matrix times the parent inverse,
    read from the parent, so it does not depend on where the camera is now (the world matrix of a
    camera 1e5 units away carries 1e-2 units of float32 round-off). Parent types other than an
    object (bones, vertices) are taken from the camera's own matrices."""
    parent = cam.parent
    if parent is None:
        return bridge.IDENTITY
    if cam.parent_type == "OBJECT":
        return _matrix(parent.matrix_world) @ _matrix(cam.matrix_parent_inverse)
    return _matrix(cam.matrix_world) @ np.linalg.inv(_matrix(cam.matrix_basis))


def is_constrained(cam, space=None) -> bool:
    """Do the camera's constraints change its world matrix now (compared with what its channels and
    parent make it)? Muted ones, ones of zero influence and ones that do not bind do not."""
    if not any(c.enabled and c.influence > 0.0 for c in cam.constraints):
        return False
    if cam.parent is not None and cam.parent_type != "OBJECT":
        return True  # the parent space is read through the constrained matrix: cannot tell
    space = parent_space(cam) if space is None else space
    unconstrained = space @ _matrix(cam.matrix_basis)
    world = _matrix(cam.matrix_world)
    tol = 1e-5 * max(1.0, float(np.abs(world[:3, 3]).max()))
    return not np.allclose(unconstrained, world, rtol=0.0, atol=tol)


def deltas(cam) -> tuple:
    """(delta location, (3, 3) delta rotation) as they are at the frame shown (keyed delta
    transforms differ from frame to frame: a run keeps each frame's)."""
    return tuple(cam.delta_location), delta_rotation(cam)


def values(cam, camera: core.Camera, space, compat=None, delta=None) -> dict:
    """Location and rotation channel values (in the camera's rotation mode) that put the object at
    the core camera's world pose through `space` (parent_space()) and the delta transforms. The
    rotation stays continuous with `compat`, a previous value of that channel (default: the current
    one): Euler angles as Euler.make_compatible keeps them, quaternions and axis-angles on the same
    side. `delta`: deltas() at the frame the values are for (default: as they are now). Keys:
    "location" and rotation_path(cam); values are tuples of floats."""
    world = bridge.core_to_world(camera)
    delta_location, delta_rot = deltas(cam) if delta is None else delta
    location, rot3 = bridge.world_to_basis(world, space, delta_location, delta_rot)
    out = {"location": tuple(float(c) for c in location)}
    out[rotation_path(cam)] = rotation_value(cam, rot3, compat)
    return out


def rotation_value(obj, rot3, compat=None) -> tuple:
    """The value of obj's rotation channel (in its rotation mode) for the (3, 3) rotation rot3,
    continuous with `compat` (default: the channel's current value): Euler angles as
    Euler.make_compatible keeps them, quaternions and axis-angles on the same side."""
    path = rotation_path(obj)
    compat = tuple(getattr(obj, path)) if compat is None else tuple(compat)
    mode = obj.rotation_mode
    if mode == "QUATERNION":
        return bridge.quaternion_near(cq.from_matrix(rot3), compat)
    if mode == "AXIS_ANGLE":
        return bridge.quaternion_to_axis_angle(cq.from_matrix(rot3), compat)
    rough = tuple(Matrix(rot3.tolist()).to_euler(mode, Euler(compat, mode)))  # continuity, in single precision
    if abs(math.cos(rough["XYZ".index(mode[1])])) >= GIMBAL_COS:
        return rough
    return bridge.euler_refined(rough, mode, rot3)  # near a gimbal lock: refined in float64 (0.3 ms: rare)


def all_values(cam, camera: core.Camera, intr: bridge.Intrinsics, space, compat=None, delta=None) -> dict:
    """values() plus the lens (or orthographic scale) and shift of the camera data."""
    out = values(cam, camera, space, compat, delta)
    out[bridge.lens_path(cam.data)] = intr.focal_to_blender(camera.focal)
    out["shift_x"], out["shift_y"] = intr.principal_point_to_shift(camera.principal_point)
    return out


def write(cam, channel_values: dict, paths, mover=None) -> None:
    """Set the channels `paths` (solved_paths()) to channel_values (the object channels on `mover`
    when given)."""
    for path in paths:
        value = channel_values[path]
        if path in DATA_PATHS:
            setattr(cam.data, path, value)
        else:
            setattr(cam if mover is None else mover, path, value)
