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
        focal = float(self.focal)
        if not math.isfinite(focal) or focal <= 0.0:
            raise ValueError(f"focal length must be a positive finite number of pixels, got {self.focal!r}")
        aspect = float(self.aspect)
        if not math.isfinite(aspect) or aspect <= 0.0:
            raise ValueError(f"aspect must be positive and finite, got {self.aspect!r}")
        if self.projection not in PROJECTIONS:
            raise ValueError(f"projection must be one of {PROJECTIONS}, got {self.projection!r}")
        pp = _finite_vector(self.principal_point, 2, "principal_point")
        pos = _finite_vector(self.position, 3, "position")
        q = _finite_vector(self.rotation, 4, "rotation (a quaternion w, x, y, z)")
        q = quaternion.normalize(q)
        object.__setattr__(self, "focal", focal)
        object.__setattr__(self, "aspect", aspect)
        object.__setattr__(self, "principal_point", pp)
        object.__setattr__(self, "position", pos)
        object.__setattr__(self, "rotation", q)
        object.__setattr__(self, "_matrix", quaternion.to_matrix(q))
        if self.distortion is not None:
            if not callable(getattr(self.distortion, "apply_derivatives", None)):
                raise ValueError(f"distortion must be a core.Distortion or None, got {self.distortion!r}")
            if self.projection != "perspective":
                raise ValueError("lens distortion needs a perspective camera")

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

    @property
    def distorted(self) -> bool:
        """Does a lens distortion (not the identity) bend what this camera sees."""
        return self.distortion is not None and not self.distortion.identity

    def replace(self, **changes) -> "Camera":
        """A copy with some fields changed."""
        kw = dict(
            focal=self.focal,
            principal_point=self.principal_point,
            rotation=self.rotation,
            position=self.position,
            aspect=self.aspect,
            projection=self.projection,
            distortion=self.distortion,
        )
        kw.update(changes)
        return Camera(**kw)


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


def _finite_vector(value, n, name) -> tuple:
    try:
        out = tuple(float(c) for c in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n} numbers, got {value!r}") from None
    if len(out) != n:
        raise ValueError(f"{name} must be {n} numbers, got {len(out)}")
    if not all(math.isfinite(c) for c in out):
        raise ValueError(f"{name} must be finite, got {out}")
    return out
