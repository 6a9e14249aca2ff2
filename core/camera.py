"""The camera in the computer-vision frame: x right, y down, z forward.

Pixel origin is the image's top-left corner. A point P in the world is seen at
X = R (P - C) in the camera frame (R: the world-to-camera rotation of `rotation`,
C: `position`, the camera centre in the world) and at pixel
(f X/Z + cx, a f Y/Z + cy) for a perspective camera, where a = `aspect` (1 for square
pixels), or (f X + cx, a f Y + cy) for an orthographic one, whose `focal` is then its scale
in pixels per world unit. With a lens `distortion` (core.distortion, perspective only) the
normalised point (X/Z, Y/Z) is distorted before it is scaled to pixels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import quaternion
from .projection import image_pixels

PROJECTIONS = ("perspective", "orthographic")


@dataclass(frozen=True)
class Camera:
    """focal (pixels; pixels per world unit when orthographic), principal_point (cx, cy pixels),
    rotation (w, x, y, z world to camera), position (camera centre in world coordinates),
    aspect (fy / fx), projection ("perspective" or "orthographic"), distortion (a
    core.Distortion, or None for an ideal pinhole)."""

    focal: float
    principal_point: tuple = (0.0, 0.0)
    rotation: tuple = (1.0, 0.0, 0.0, 0.0)
    position: tuple = (0.0, 0.0, 0.0)
    aspect: float = 1.0
    projection: str = "perspective"
    distortion: object = None
    _matrix: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        for name in _FIELDS:
            object.__setattr__(self, name, _checked(name, getattr(self, name)))
        object.__setattr__(self, "_matrix", quaternion.to_matrix(self.rotation))
        _check_lens(self)

    @property
    def rotation_matrix(self) -> np.ndarray:
        """R, 3x3, world to camera."""
        return self._matrix.copy()

    def to_camera(self, points) -> np.ndarray:
        """(m, 3) world points in the camera frame: X = R (P - C)."""
        return (np.asarray(points, dtype=float) - self.position) @ self._matrix.T

    @property
    def orthographic(self) -> bool:
        return self.projection == "orthographic"

    def project(self, points) -> np.ndarray:
        """(m, 2) pixel positions of (m, 3) world points (Sec. 3.2, P_f . Q_q . T_t)."""
        return image_pixels(self.to_camera(points), self.focal, self.principal_point, self.aspect, self.distortion,
                            self.orthographic)  # fmt: skip

    def image(self, points) -> tuple[np.ndarray, np.ndarray]:
        """(pixels (m, 2), depth (m,)) of (m, 3) world points: project()'s pixels and each point's Z in the
        camera frame, from one transform."""
        X = self.to_camera(points)
        return image_pixels(X, self.focal, self.principal_point, self.aspect, self.distortion,
                            self.orthographic), X[:, 2]  # fmt: skip

    @property
    def distorted(self) -> bool:
        """Does a lens distortion (not the identity) bend what this camera sees."""
        return self.distortion is not None and not self.distortion.identity

    def replace(self, **changes) -> "Camera":
        """A copy with some fields changed (only those checked again)."""
        unknown = set(changes).difference(_FIELDS)
        if unknown:
            raise TypeError(f"Camera has no field {sorted(unknown)[0]!r}")
        cam = object.__new__(Camera)
        for name in _FIELDS:
            object.__setattr__(cam, name, _checked(name, changes[name]) if name in changes else getattr(self, name))
        if "rotation" not in changes:  # normalised again, as Camera(...) would: the copy is bit for bit its camera
            object.__setattr__(cam, "rotation", quaternion.normalize(cam.rotation))
        object.__setattr__(cam, "_matrix", quaternion.to_matrix(cam.rotation))
        _check_lens(cam)
        return cam


def trusted_camera(focal, principal_point, rotation, position, aspect, projection, matrix, distortion=None) -> Camera:
    """A Camera from values already checked (floats, a unit quaternion and its rotation matrix):
    the solver's hot path, without __post_init__'s validation."""
    cam = object.__new__(Camera)
    for name, value in (
        ("focal", float(focal)),
        ("principal_point", tuple(principal_point)),
        ("rotation", tuple(rotation)),
        ("position", tuple(position)),
        ("aspect", aspect),
        ("projection", projection),
        ("distortion", distortion),
        ("_matrix", matrix),
    ):
        object.__setattr__(cam, name, value)
    return cam


_FIELDS = ("focal", "aspect", "projection", "principal_point", "position", "rotation", "distortion")  # in this order


def _checked(name, value):
    """A field's value as a Camera holds it, or ValueError saying what is wrong with it."""
    if name == "focal":
        focal = float(value)
        if not math.isfinite(focal) or focal <= 0.0:
            raise ValueError(f"focal length must be a positive finite number of pixels, got {value!r}")
        return focal
    if name == "aspect":
        aspect = float(value)
        if not math.isfinite(aspect) or aspect <= 0.0:
            raise ValueError(f"aspect must be positive and finite, got {value!r}")
        return aspect
    if name == "projection":
        if value not in PROJECTIONS:
            raise ValueError(f"projection must be one of {PROJECTIONS}, got {value!r}")
        return value
    if name == "principal_point":
        return _finite_vector(value, 2, "principal_point")
    if name == "position":
        return _finite_vector(value, 3, "position")
    if name == "rotation":
        return quaternion.normalize(_finite_vector(value, 4, "rotation (a quaternion w, x, y, z)"))
    if value is not None and not callable(getattr(value, "apply_derivatives", None)):
        raise ValueError(f"distortion must be a core.Distortion or None, got {value!r}")
    return value


def _check_lens(cam) -> None:
    if cam.distortion is not None and cam.projection != "perspective":
        raise ValueError("lens distortion needs a perspective camera")


def _finite_vector(value, n, name) -> tuple:
    try:
        out = tuple(map(float, value))
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n} numbers, got {value!r}") from None
    if len(out) != n:
        raise ValueError(f"{name} must be {n} numbers, got {len(out)}")
    if not all(map(math.isfinite, out)):
        raise ValueError(f"{name} must be finite, got {out}")
    return out
