"""Conversions between Blender's camera and core's, each named for its direction (x_to_y).

Blender's camera looks down its local -Z with +Y up, and a point's place in its frame runs from
(0, 0) at the bottom-left to (1, 1) at the top-right (`world_to_camera_view`). core's camera looks
down +Z with +Y down and counts pixels from the image's top-left. With s the resolution
percentage / 100, W = res_x s, H = res_y s, ycor = pixel_aspect_y / pixel_aspect_x and the fitted
side's length viewfac (W, or ycor H under vertical fit):

    fx = lens / sensor * viewfac          (orthographic: viewfac / ortho_scale pixels per unit)
    fy = fx / ycor
    cx = W / 2 - shift_x viewfac          cy = H / 2 + shift_y viewfac / ycor
    X_core = diag(1, -1, -1) (world_to_local(P))

(checked against Blender's own projection in 55 cases, worst 2.5e-4 px). This module is plain
arithmetic on values read from Blender objects: it imports no Blender module, so it is tested
without Blender, and nothing else in the add-on converts between the two conventions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import core
from ..core import quaternion as cq

# Blender camera frame <-> computer-vision camera frame (its own inverse).
CV_FROM_BLENDER = np.diag([1.0, -1.0, -1.0])
_FLIP = np.array([[1.0], [-1.0], [-1.0]])  # CV_FROM_BLENDER's diagonal: it scales the rows
IDENTITY = np.eye(4)  # the parent space of an object without a parent (read only)
IDENTITY.setflags(write=False)


@dataclass(frozen=True)
class Intrinsics:
    """The render frame in pixels and the camera's pinhole parameters (the formulas above)."""

    width: float
    height: float
    focal: float  # fx, pixels (orthographic: pixels per scene unit)
    aspect: float  # fy / fx
    principal_point: tuple
    viewfac: float
    sensor: float
    ycor: float = 1.0
    orthographic: bool = False

    def lens_to_focal(self, lens_mm: float) -> float:
        """Focal length in pixels for a focal length in millimetres on this sensor (fx)."""
        return lens_mm / self.sensor * self.viewfac

    def focal_to_lens(self, focal_px: float) -> float:
        """Focal length in millimetres for a focal length in pixels (the inverse of fx)."""
        return focal_px * self.sensor / self.viewfac

    def focal_to_ortho_scale(self, scale_px: float) -> float:
        """Orthographic scale (scene units across the fitted side) for pixels per scene unit."""
        return self.viewfac / scale_px

    def focal_to_blender(self, focal_px: float) -> float:
        """The value of the camera data's lens_path() for a core focal length."""
        return self.focal_to_ortho_scale(focal_px) if self.orthographic else self.focal_to_lens(focal_px)

    def focal_sigma_to_blender(self, sigma_px: float, focal_px: float) -> float:
        """A focal length's standard deviation in the units of lens_path(): mm, or orthographic
        scale (d ortho_scale = viewfac / s^2 ds)."""
        if self.orthographic:
            return self.viewfac / focal_px**2 * sigma_px
        return self.focal_to_lens(sigma_px)

    def principal_point_to_shift(self, principal_point) -> tuple[float, float]:
        """(shift_x, shift_y) for a principal point in pixels (the inverse of cx, cy)."""
        cx, cy = principal_point
        return ((self.width / 2.0 - cx) / self.viewfac, (cy - self.height / 2.0) * self.ycor / self.viewfac)


def render_to_frame_size(render) -> tuple[float, float]:
    """(W, H): the rendered frame in pixels, the resolution percentage applied."""
    s = render.resolution_percentage / 100.0
    return render.resolution_x * s, render.resolution_y * s


def camera_data_to_intrinsics(render, cam_data) -> Intrinsics:
    """Intrinsics of a camera data block rendered with `render` (scene.render, or anything with
    its resolution and pixel aspect fields)."""
    W, H = render_to_frame_size(render)
    ycor = render.pixel_aspect_y / render.pixel_aspect_x
    fit = cam_data.sensor_fit
    if fit == "AUTO":
        sensor = cam_data.sensor_width
        fit = "H" if render.pixel_aspect_x * W >= render.pixel_aspect_y * H else "V"
    elif fit == "HORIZONTAL":
        sensor, fit = cam_data.sensor_width, "H"
    else:
        sensor, fit = cam_data.sensor_height, "V"
    viewfac = W if fit == "H" else ycor * H
    ortho = cam_data.type == "ORTHO"
    fx = viewfac / cam_data.ortho_scale if ortho else cam_data.lens / sensor * viewfac
    cx = W / 2.0 - cam_data.shift_x * viewfac
    cy = H / 2.0 + cam_data.shift_y * viewfac / ycor
    return Intrinsics(W, H, fx, 1.0 / ycor, (cx, cy), viewfac, sensor, ycor, ortho)


def lens_path(cam_data) -> str:
    """The camera data property a solved focal length goes to."""
    return "ortho_scale" if cam_data.type == "ORTHO" else "lens"


_FLIP_Y, _UP = np.array((1.0, -1.0)), np.array((0.0, 1.0))


def column_lengths(B) -> np.ndarray:
    """(3,) the lengths of the columns of a 3 x 3 array (numpy.linalg.norm's arithmetic, without its overhead)."""
    return np.sqrt((B * B).sum(axis=0))


def det3(m) -> float:
    """The determinant of a 3 x 3 matrix given as three rows (or columns) of Python floats (numpy.linalg.det's
    LU costs more than its arithmetic)."""
    (a, b, c), (d, e, f), (g, h, i) = m
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def frame_to_pixels(intr: Intrinsics, xy) -> np.ndarray:
    """Camera-frame coordinates ((0, 0) bottom-left, (1, 1) top-right) to core pixels (top-left origin)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    return (xy * _FLIP_Y + _UP) * (intr.width, intr.height)  # (x W, (1 - y) H), the same bits (-y + 1 is 1 - y)


def pixels_to_frame(intr: Intrinsics, uv) -> np.ndarray:
    """core pixels to camera-frame coordinates (the inverse of frame_to_pixels)."""
    uv = np.asarray(uv, dtype=float).reshape(-1, 2)
    return np.stack([uv[:, 0] / intr.width, 1.0 - uv[:, 1] / intr.height], axis=1)


def world_to_core(world, intr: Intrinsics) -> core.Camera:
    """The core camera of a Blender camera whose world matrix is `world` ((4, 4), rigid up to a
    positive scale per axis), in float64."""
    M = np.asarray(world, dtype=float)
    B = M[:3, :3]
    R_cv = (B / column_lengths(B)).T * _FLIP  # CV_FROM_BLENDER @ R_bl^T, its columns made unit
    projection = "orthographic" if intr.orthographic else "perspective"
    return core.Camera(
        intr.focal, intr.principal_point, cq.from_matrix(R_cv), M[:3, 3].tolist(), intr.aspect, projection
    )


def core_to_world(camera: core.Camera, scale=(1.0, 1.0, 1.0)) -> np.ndarray:
    """The (4, 4) world matrix of a Blender camera at the core camera's pose, with world `scale`."""
    M = np.eye(4)
    M[:3, :3] = camera.rotation_matrix.T @ CV_FROM_BLENDER * np.asarray(scale, dtype=float)
    M[:3, 3] = camera.position
    return M


def world_to_basis(world, parent_space, delta_location, delta_rotation, scale=None) -> tuple[np.ndarray, np.ndarray]:
    """(location (3,), rotation (3, 3)) of the object's own channels that put it at `world`:
    world = parent_space @ T(location + delta_location) @ R(delta_rotation) @ R(rotation) @ S,
    Blender's object transform, S the object's `scale` (its own times its delta scale, signs kept;
    default: the scale `world` has, positive). All (4, 4) / (3, 3) arrays, float64."""
    world = np.asarray(world, dtype=float)
    # no parent (channels.parent_space's identity): the basis is the world matrix (as solving with I gives it)
    basis = world if parent_space is IDENTITY else np.linalg.solve(np.asarray(parent_space, dtype=float), world)
    location = basis[:3, 3] - np.asarray(delta_location, dtype=float)
    B = basis[:3, :3]
    m3 = B / (column_lengths(B) if scale is None else np.asarray(scale, float))
    rotation = np.asarray(delta_rotation, dtype=float).T @ m3
    return location, rotation


def euler_to_matrix(angles, order: str) -> np.ndarray:
    """(3, 3) float64 rotation of Blender Euler angles (by axis X, Y, Z) in `order`: the first axis of
    the order turns first (order 'XYZ': Rz Ry Rx)."""
    out = np.eye(3)
    for axis in order:
        a = float(angles["XYZ".index(axis)])
        c, s = math.cos(a), math.sin(a)
        i, j = [(1, 2), (2, 0), (0, 1)]["XYZ".index(axis)]
        turn = np.eye(3)
        turn[i, i], turn[i, j], turn[j, i], turn[j, j] = c, -s, s, c
        out = turn @ out
    return out


def euler_refined(angles, order: str, rotation) -> tuple:
    """Euler angles near `angles` (a decomposition to single precision, mathutils') refined in float64
    so they turn as `rotation` does: Gauss-Newton on the matrix, its minimum-norm step keeping them
    where they are along a gimbal lock's free direction (where a single-precision decomposition's
    error grows as 1 / cos of the middle angle)."""
    x = np.array([float(a) for a in angles])
    target = np.asarray(rotation, dtype=float)
    h = 1e-6
    for _ in range(3):
        r = (euler_to_matrix(x, order) - target).ravel()
        J = np.stack([((euler_to_matrix(x + h * e, order) - euler_to_matrix(x - h * e, order)) / (2 * h)).ravel()
                      for e in np.eye(3)], axis=1)  # fmt: skip
        x = x - np.linalg.lstsq(J, r, rcond=1e-9)[0]
    return tuple(float(a) for a in x)


def quaternion_near(q, compat) -> tuple:
    """The quaternion (w, x, y, z) of the same rotation as q on the side of the sphere nearest
    compat, so keyed quaternions never flip sign."""
    q = np.asarray(q, dtype=float)
    return tuple(float(c) for c in (-q if float(q @ np.asarray(compat, dtype=float)) < 0.0 else q))


def quaternion_to_axis_angle(q, compat) -> tuple:
    """(angle, x, y, z) of unit quaternion q nearest to compat among its equivalents (angle + 2 pi k
    about n, or -angle + 2 pi k about -n), so keyed axis-angles never jump (a plain conversion wraps
    the angle to [-pi, pi], which flips at half a turn)."""
    w, x, y, z = (float(c) for c in q)
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    angle = 2.0 * math.atan2(s, w)  # [0, pi]
    angle0, axis0 = float(compat[0]), np.asarray(compat[1:4], dtype=float)
    axis = np.array([x, y, z]) / s if s > 1e-12 else axis0
    best = None
    for sign in (1.0, -1.0):
        a, n = sign * angle, sign * axis
        a += 2.0 * math.pi * round((angle0 - a) / (2.0 * math.pi))
        score = (a - angle0) ** 2 + float(np.sum((n - axis0) ** 2))
        if best is None or score < best[0]:
            best = (score, a, n)
    _, a, n = best
    return (a, float(n[0]), float(n[1]), float(n[2]))


def axis_angle_to_matrix(axis_angle) -> np.ndarray:
    """(3, 3) rotation of an (angle, x, y, z) channel (a zero axis is no rotation, as Blender has it)."""
    angle, x, y, z = (float(c) for c in axis_angle)
    n = math.sqrt(x * x + y * y + z * z)
    if n == 0.0:
        return np.eye(3)
    half = 0.5 * angle
    s = math.sin(half) / n
    return cq.to_matrix((math.cos(half), x * s, y * s, z * s))


def clip_intrinsics(cam_data, clip_size, clip_pixel_aspect=1.0) -> Intrinsics:
    """The camera seen at the clip's own resolution and pixel aspect (what clip_to_frame takes the
    footage to be), in the clip's pixels."""
    return camera_data_to_intrinsics(_ClipRender(int(clip_size[0]), int(clip_size[1]), clip_pixel_aspect), cam_data)


def intrinsics_to_clip_camera(clip_intr: Intrinsics) -> dict:
    """The tracking camera values ({property: value}, in the order to set them) that agree with the
    camera in the clip's pixels (clip_intrinsics): a sensor_width that makes the tracking camera's
    focal length in mm (focal_length_pixels sensor_width / clip width) the camera's lens,
    focal_length_pixels (set once the clip's size is known, or Blender reads it as mm) and
    principal_point_pixels (y up from the clip's bottom-left: core_principal_point_to_clip)."""
    return {
        "sensor_width": float(clip_intr.sensor * clip_intr.width / clip_intr.viewfac),
        "focal_length_pixels": float(clip_intr.focal),
        "principal_point_pixels": core_principal_point_to_clip(clip_intr.principal_point, (0.0, clip_intr.height)),
    }


def clip_camera_to_camera_data(clip_intr: Intrinsics, focal_length_pixels, principal_point_pixels) -> dict:
    """The camera data's lens and shift ({property: value}) that make the camera agree with a
    tracking camera's focal_length_pixels and principal_point_pixels (y up) in the clip's pixels:
    the inverse of intrinsics_to_clip_camera, the camera's sensor and fit kept (clip_intr:
    clip_intrinsics of the camera data)."""
    principal_point = clip_principal_point_to_core(principal_point_pixels, (0.0, clip_intr.height))
    shift_x, shift_y = clip_intr.principal_point_to_shift(principal_point)
    return {"lens": float(clip_intr.focal_to_lens(float(focal_length_pixels))), "shift_x": shift_x, "shift_y": shift_y}


@dataclass(frozen=True)
class CameraData:
    """A camera data block's lens fields with some values replaced (for camera_data_to_intrinsics)."""

    type: str
    lens: float
    ortho_scale: float
    sensor_fit: str
    sensor_width: float
    sensor_height: float
    shift_x: float
    shift_y: float

    @classmethod
    def of(cls, cam_data, **values) -> CameraData:
        fields = {name: getattr(cam_data, name) for name in cls.__dataclass_fields__}
        fields.update(values)
        return cls(**fields)


@dataclass(frozen=True)
class RenderFrame:
    """A render frame's size and pixel shape, in the shape of scene.render (for camera_data_to_intrinsics)."""

    resolution_x: int
    resolution_y: int
    pixel_aspect_x: float = 1.0
    pixel_aspect_y: float = 1.0
    resolution_percentage: int = 100


@dataclass(frozen=True)
class PlateFrame:
    """Where the plate lies in a larger render (issue 23's overscan): its `size` and the `offset` of its
    top-left corner (x right, y down) in a render of `full` size, all in pixels at 100%. Pins, tracks
    and targets keep the plate's frame: camera-frame coordinates of the plate ((0, 0) its bottom-left,
    (1, 1) its top-right), and core pixels of the plate."""

    size: tuple
    offset: tuple
    full: tuple

    def to_plate(self, xy) -> np.ndarray:
        """Camera-frame coordinates of the full render ((m, 2)) as the plate's."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        (w, h), (ox, oy), (fw, fh) = self.size, self.offset, self.full
        return np.stack([(xy[:, 0] * fw - ox) / w, 1.0 - ((1.0 - xy[:, 1]) * fh - oy) / h], axis=1)

    def to_full(self, xy) -> np.ndarray:
        """The plate's camera-frame coordinates ((m, 2)) as the full render's (to_plate's inverse)."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        (w, h), (ox, oy), (fw, fh) = self.size, self.offset, self.full
        return np.stack([(xy[:, 0] * w + ox) / fw, 1.0 - ((1.0 - xy[:, 1]) * h + oy) / fh], axis=1)

    def render(self, render) -> RenderFrame:
        """The plate's frame in the shape of scene.render: its size, the render's pixel aspect and percentage."""
        return RenderFrame(int(self.size[0]), int(self.size[1]), render.pixel_aspect_x, render.pixel_aspect_y,
                           render.resolution_percentage)  # fmt: skip

    def camera_data(self, render, cam_data) -> CameraData:
        """Camera data that, rendered at the plate's size, sees the plate as `cam_data` in the full
        `render` sees it: the same focal length in pixels (fx = lens / sensor viewfac) and the
        principal point moved by the offset (cx, cy), through a sensor and shift of the plate's."""
        full = camera_data_to_intrinsics(render, cam_data)
        plate = camera_data_to_intrinsics(self.render(render), cam_data)  # its viewfac and centre
        sensor = cam_data.lens * plate.viewfac / full.focal
        s = render.resolution_percentage / 100.0
        pp = (full.principal_point[0] - self.offset[0] * s, full.principal_point[1] - self.offset[1] * s)
        shift_x, shift_y = plate.principal_point_to_shift(pp)
        return CameraData.of(cam_data, sensor_width=sensor, sensor_height=sensor, shift_x=shift_x, shift_y=shift_y)


def clip_size_in_render(render, cam_data, clip_size, clip_pixel_aspect=1.0) -> tuple[float, float]:
    """The clip's (width, height) in render pixels (columns, rows): the footage scaled by the ratio
    of the two frames' focal lengths in pixels across and down (clip_to_frame's mapping), which
    does not depend on the lens. A lens model normalised by the image size (NUKE) takes this size,
    so it bends rays the same in the render's pixels as in the clip's (an anamorphic clip's rows
    count 1 / pixel_aspect of a square row, as Blender's tracker has it)."""
    src = clip_intrinsics(cam_data, clip_size, clip_pixel_aspect)
    dst = camera_data_to_intrinsics(render, cam_data)
    across = dst.focal / src.focal
    down = dst.focal * dst.aspect / (src.focal * src.aspect)
    return float(clip_size[0]) * across, float(clip_size[1]) * down


def with_distortion(camera: core.Camera, distortion) -> core.Camera:
    """The camera with a lens distortion (a core.Distortion), or as it is for None."""
    return camera if distortion is None else camera.replace(distortion=distortion)


def frame_through_lens(intr: Intrinsics, camera: core.Camera, xy, undistort: bool = False) -> np.ndarray:
    """Camera-frame coordinates ((m, 2), (0, 0) bottom-left) moved through the core camera's lens
    distortion: where a pinhole would put them to where the lens does (distort), or back
    (undistort; ValueError where the lens cannot be inverted). As they are without a distortion."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    lens = getattr(camera, "distortion", None)
    if lens is None:
        return xy
    move = lens.undistort if undistort else lens.distort
    uv = move(frame_to_pixels(intr, xy), camera.focal, camera.principal_point, camera.aspect)
    return pixels_to_frame(intr, uv)


def clip_frame(clip_frame_start: int, scene_frame: int) -> int:
    """The clip's own frame number (what its markers are stored at) for a scene frame: Blender's
    BKE_movieclip_remap_scene_to_clip_frame."""
    return int(scene_frame) - int(clip_frame_start) + 1


@dataclass(frozen=True)
class _ClipRender:
    """A clip's frame in the shape of scene.render, for camera_data_to_intrinsics."""

    resolution_x: int
    resolution_y: int
    pixel_aspect_x: float
    resolution_percentage: int = 100
    pixel_aspect_y: float = 1.0


def clip_to_frame(render, cam_data, clip_size, clip_pixel_aspect, co) -> np.ndarray:
    """Marker positions ((m, 2), normalised in the clip's frame from its bottom-left) as camera-frame
    coordinates of the render, for the same camera.

    The footage is taken to be what this camera (its lens, sensor, fit and shift) sees at the clip's
    own resolution and pixel aspect, so both frames share the optical axis and a marker's ray is the
    same in both: a clip of another size, pixel aspect or shape than the render lands where the
    render sees that ray (a 4:3 clip on a 16:9 render keeps its width and loses the top and bottom
    under AUTO/HORIZONTAL fit)."""
    src = camera_data_to_intrinsics(_ClipRender(clip_size[0], clip_size[1], clip_pixel_aspect), cam_data)
    dst = camera_data_to_intrinsics(render, cam_data)
    uv = frame_to_pixels(src, co)
    rx = (uv[:, 0] - src.principal_point[0]) / src.focal
    ry = (uv[:, 1] - src.principal_point[1]) / (src.focal * src.aspect)
    out = np.stack(
        [dst.principal_point[0] + dst.focal * rx, dst.principal_point[1] + dst.focal * dst.aspect * ry], axis=1
    )
    return pixels_to_frame(dst, out)


# Lens distortion: the clip's tracking camera <-> core.Distortion
#
# A movie clip's tracking camera (clip.tracking.camera) keeps its lens as `distortion_model` and one
# attribute per coefficient, named per model (CLIP_COEFFICIENTS, in core.distortion.MODELS' order).
# Its principal point is `principal_point_pixels` (4.2 and 5.0 alike; `principal_point` is the same
# point normalised to -1..1 from the image centre), in Blender's image frame: x right, y up from the
# image's bottom-left corner, continuous, so pixel i's centre is at i + 0.5 as in core's frame. The
# compositor's Movie Distortion node on 4.2 matches core.Distortion to 0.05 px in exactly this
# frame (tests/blender/test_distortion_compositor.py). Blender's pixel_aspect is core's aspect.

CLIP_COEFFICIENTS = {
    "POLYNOMIAL": ("k1", "k2", "k3"),
    "DIVISION": ("division_k1", "division_k2"),
    "NUKE": ("nuke_k1", "nuke_k2"),
    "BROWN": ("brown_k1", "brown_k2", "brown_k3", "brown_k4", "brown_p1", "brown_p2"),
}


def clip_camera_to_distortion(model, values, clip_size) -> core.Distortion:
    """core.Distortion of a tracking camera's `distortion_model` and its coefficient attributes
    (`values`: Blender attribute name -> value, e.g. the camera itself read by name) for a clip of
    `clip_size` (w, h) pixels."""
    if model not in CLIP_COEFFICIENTS:
        raise ValueError(f"unknown distortion model {model!r}; Blender's are {tuple(CLIP_COEFFICIENTS)}")
    names = CLIP_COEFFICIENTS[model]
    get = values.get if hasattr(values, "get") else lambda n: getattr(values, n)
    return core.Distortion(model, tuple(float(get(n)) for n in names), tuple(float(v) for v in clip_size))


def distortion_to_clip_values(distortion: core.Distortion) -> dict:
    """{Blender attribute name: value} of a core.Distortion, `distortion_model` included."""
    out = dict(zip(CLIP_COEFFICIENTS[distortion.model], distortion.coefficients, strict=True))
    out["distortion_model"] = distortion.model
    return out


def clip_principal_point_to_core(principal_point_pixels, clip_size) -> tuple[float, float]:
    """A tracking camera's principal_point_pixels (y up from the bottom-left) as core pixels (y down
    from the top-left); the same continuous coordinates otherwise."""
    x, y = (float(v) for v in principal_point_pixels)
    return (x, float(clip_size[1]) - y)


def core_principal_point_to_clip(principal_point, clip_size) -> tuple[float, float]:
    """core pixels (y down) as a tracking camera's principal_point_pixels (y up): the inverse of
    clip_principal_point_to_core (the same reflection)."""
    x, y = (float(v) for v in principal_point)
    return (x, float(clip_size[1]) - y)


# Lines as pins (issue 12): where a world direction vanishes in core's image.


def direction_to_vanishing(camera: core.Camera, direction) -> np.ndarray:
    """(3,) the homogeneous vanishing point K R d of a world direction in core pixels (its third
    coordinate 0 when the direction is parallel to the image: the point at infinity along it)."""
    u = camera.rotation_matrix @ np.asarray(direction, dtype=float)
    f, (cx, cy), a = camera.focal, camera.principal_point, camera.aspect
    return np.array([f * u[0] + cx * u[2], a * f * u[1] + cy * u[2], u[2]])


def image_direction_through(vanishing, point) -> np.ndarray:
    """(2,) unit direction in core pixels of the image line through `point` (pixels) and a
    homogeneous vanishing point; (0, 0) when the point is the vanishing point."""
    v = np.asarray(vanishing, dtype=float)
    p = np.asarray(point, dtype=float)
    d = v[:2] - p * v[2]
    n = float(np.hypot(d[0], d[1]))
    return d / n if n > 1e-12 * max(1.0, float(np.abs(v).max())) else np.zeros(2)
