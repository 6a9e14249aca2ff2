"""The one module that knows both Blender's camera conventions and core's.

Blender's camera looks down its local -Z with +Y up; core's looks down +Z with +Y down and
counts pixels from the image's top-left (../DESIGN.md has the derivation and the checks).
Everything else in the add-on goes through these functions to convert.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import bmesh
import numpy as np
from mathutils import Euler, Matrix, Quaternion, Vector

from .. import core
from ..core import quaternion as cq

# Blender camera frame <-> computer-vision camera frame (its own inverse).
FLIP = Matrix.Diagonal((1.0, -1.0, -1.0))
_FLIP_NP = np.diag([1.0, -1.0, -1.0])

ROTATION_PATHS = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}
_TRANSFORM_PATHS = ("location", "rotation_euler", "rotation_quaternion", "rotation_axis_angle", "scale")


class BridgeError(Exception):
    """A problem with the scene that the user can fix; the message says how."""


@dataclass(frozen=True)
class Intrinsics:
    """The render frame in pixels and the camera's pinhole parameters (DESIGN.md formulas)."""

    width: float
    height: float
    focal: float  # fx, pixels
    aspect: float  # fy / fx
    principal_point: tuple
    viewfac: float
    sensor: float
    ycor: float = 1.0
    orthographic: bool = False  # then focal is pixels per scene unit

    def lens(self, focal_px: float) -> float:
        """Focal length in millimetres for a focal length in pixels (the inverse of fx)."""
        return focal_px * self.sensor / self.viewfac

    def ortho_scale(self, scale_px: float) -> float:
        """Orthographic scale (scene units across the fitted side) for pixels per scene unit."""
        return self.viewfac / scale_px

    def shift(self, principal_point) -> tuple[float, float]:
        """(shift_x, shift_y) for a principal point in pixels (the inverse of cx, cy)."""
        cx, cy = principal_point
        return ((self.width / 2.0 - cx) / self.viewfac, (cy - self.height / 2.0) * self.ycor / self.viewfac)


def intrinsics(scene, cam_data) -> Intrinsics:
    r = scene.render
    s = r.resolution_percentage / 100.0
    W = r.resolution_x * s
    H = r.resolution_y * s
    ycor = r.pixel_aspect_y / r.pixel_aspect_x
    fit = cam_data.sensor_fit
    if fit == "AUTO":
        sensor = cam_data.sensor_width
        fit = "H" if r.pixel_aspect_x * W >= r.pixel_aspect_y * H else "V"
    elif fit == "HORIZONTAL":
        sensor, fit = cam_data.sensor_width, "H"
    else:
        sensor, fit = cam_data.sensor_height, "V"
    viewfac = W if fit == "H" else ycor * H
    ortho = cam_data.type == "ORTHO"
    # Perspective: pixels per unit of X/Z; orthographic: pixels per scene unit of X.
    fx = viewfac / cam_data.ortho_scale if ortho else cam_data.lens / sensor * viewfac
    cx = W / 2.0 - cam_data.shift_x * viewfac
    cy = H / 2.0 + cam_data.shift_y * viewfac / ycor
    return Intrinsics(W, H, fx, 1.0 / ycor, (cx, cy), viewfac, sensor, ycor, ortho)


def frame_to_pixels(intr: Intrinsics, xy) -> np.ndarray:
    """Camera-frame coordinates ((0, 0) bottom-left, (1, 1) top-right) to core pixels (top-left origin)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    return np.stack([xy[:, 0] * intr.width, (1.0 - xy[:, 1]) * intr.height], axis=1)


def pixels_to_frame(intr: Intrinsics, uv) -> np.ndarray:
    uv = np.asarray(uv, dtype=float).reshape(-1, 2)
    return np.stack([uv[:, 0] / intr.width, 1.0 - uv[:, 1] / intr.height], axis=1)


def core_camera(scene, cam_obj) -> tuple[core.Camera, Intrinsics]:
    """The Blender camera object as a core.Camera (its world pose, lens or orthographic scale,
    sensor, shift, aspect)."""
    if cam_obj is None or cam_obj.type != "CAMERA":
        raise BridgeError("The scene has no active camera: set one in Scene Properties > Camera")
    if cam_obj.data.type not in ("PERSP", "ORTHO"):
        raise BridgeError(
            f"Camera '{cam_obj.name}' is {cam_obj.data.type.title()}: "
            "only perspective and orthographic cameras can be solved"
        )
    intr = intrinsics(scene, cam_obj.data)
    M = cam_obj.matrix_world.normalized()
    _check_rigid(cam_obj, M.to_3x3())
    R_cv = _FLIP_NP @ np.array(M.to_3x3()).T
    projection = "orthographic" if intr.orthographic else "perspective"
    camera = core.Camera(
        intr.focal, intr.principal_point, cq.from_matrix(R_cv), tuple(M.translation), intr.aspect, projection
    )
    return camera, intr


def _check_rigid(cam_obj, m3):
    """Refuse a camera whose world matrix is sheared or mirrored (a parent rotated and scaled
    unevenly, or a negative scale): no rotation can be written back through it."""
    cols = [m3.col[k] for k in range(3)]
    skew = max(abs(cols[a].dot(cols[b])) for a, b in ((0, 1), (0, 2), (1, 2)))
    if skew > 1e-4:
        raise BridgeError(
            f"Camera '{cam_obj.name}' is sheared by its parents (a parent rotated and scaled unevenly): "
            "give the parents uniform scale, or unparent the camera keeping its transform"
        )
    if m3.determinant() < 0.0:
        raise BridgeError(f"Camera '{cam_obj.name}' is mirrored (a negative scale): make its scale positive")


def check_values(cam_obj, camera: core.Camera, intr: Intrinsics, focal=True, shift=False):
    """Refuse a solved camera Blender cannot hold (a lens, orthographic scale or shift outside the
    property's range would be clamped, and the pins would miss their targets)."""
    data = cam_obj.data
    wanted = {}
    if focal:
        if intr.orthographic:
            wanted["ortho_scale"] = intr.ortho_scale(camera.focal)
        else:
            wanted["lens"] = intr.lens(camera.focal)
    if shift:
        wanted["shift_x"], wanted["shift_y"] = intr.shift(camera.principal_point)
    for name, value in wanted.items():
        prop = data.bl_rna.properties[name]
        if not (math.isfinite(value) and prop.hard_min <= value <= prop.hard_max):
            raise BridgeError(
                f"The pins ask for a {prop.name.lower()} of {value:.4g}, outside what Blender allows "
                f"({prop.hard_min:g} to {prop.hard_max:g}): check their targets, or lock it"
            )


class EvaluatedVertices:
    """World positions of vertices of evaluated objects (modifiers, shape keys, armatures,
    animation); meshes in Edit Mode are read through a temporary mesh, as their evaluated
    data holds no vertex array."""

    def __init__(self, depsgraph):
        self.depsgraph = depsgraph
        self._meshes = {}

    def position(self, obj, index: int):
        """World position of vertex `index` of obj (-1: its origin); None when the evaluated
        mesh has no such vertex."""
        ev = obj.evaluated_get(self.depsgraph)
        if index < 0:
            return ev.matrix_world.translation.copy()
        verts = self._meshes.get(obj.name_full)
        if verts is None:
            if obj.mode == "EDIT":
                mesh = ev.to_mesh()
                verts = [v.co.copy() for v in mesh.vertices]
                ev.to_mesh_clear()
            else:
                verts = ev.data.vertices
            self._meshes[obj.name_full] = verts
        if index >= len(verts):
            return None
        co = verts[index] if obj.mode == "EDIT" else verts[index].co
        return ev.matrix_world @ co


def pin_world_positions(depsgraph, pins, camera_object=None) -> np.ndarray:
    """(m, 3) world positions of the pins in the evaluated scene. Raises BridgeError naming the
    first pin that cannot be read, or that moves with the camera being solved."""
    out = np.empty((len(pins), 3))
    vertices = EvaluatedVertices(depsgraph)
    for i, pin in enumerate(pins):
        obj = pin.object
        if obj is None:
            raise BridgeError(f"Pin '{pin.name}' has no object (was it deleted?): remove the pin or set its object")
        if camera_object is not None and _moves_with(obj, camera_object):
            raise BridgeError(
                f"Pin '{pin.name}' is on '{obj.name}', which moves with camera '{camera_object.name}': "
                "pin points of the scene, not of the camera"
            )
        if pin.vertex >= 0:
            if obj.type != "MESH":
                raise BridgeError(f"Pin '{pin.name}' names vertex {pin.vertex} of '{obj.name}', which is not a mesh")
            count = len(bmesh.from_edit_mesh(obj.data).verts) if obj.mode == "EDIT" else len(obj.data.vertices)
            if pin.vertex >= count:
                raise BridgeError(
                    f"Pin '{pin.name}': '{obj.name}' has {count} vertices, no vertex {pin.vertex} "
                    "(was the mesh edited after pinning?): re-pin it"
                )
        world = vertices.position(obj, pin.vertex)
        if world is None:
            raise BridgeError(
                f"Pin '{pin.name}': the modifiers of '{obj.name}' leave no vertex {pin.vertex}: "
                "pin a vertex that survives them"
            )
        out[i] = world
    return out


def _moves_with(obj, camera_object) -> bool:
    """Is obj the camera itself or parented (at any depth) under it?"""
    while obj is not None:
        if obj == camera_object:
            return True
        obj = obj.parent
    return False


def pin_targets(intr: Intrinsics, pins) -> np.ndarray:
    """(m, 2) core pixels of the pins' targets; BridgeError for a target that is not a number."""
    xy = np.array([tuple(p.target) for p in pins], dtype=float).reshape(-1, 2)
    bad = ~np.all(np.isfinite(xy), axis=1)
    if np.any(bad):
        raise BridgeError(f"Pin '{pins[int(np.argmax(bad))].name}' has a target that is not a number: set its target")
    return frame_to_pixels(intr, xy)


def check_writable(cam_obj, solve_focal: bool, solve_shift: bool = False):
    """Refuse cameras whose solved channels something else sets (constraints, drivers)."""
    active = [c for c in cam_obj.constraints if c.enabled and c.influence > 0.0]
    if active:
        raise BridgeError(
            f"Camera '{cam_obj.name}' has constraints ({', '.join(c.name for c in active)}) that set its transform: "
            "disable them (or apply them) before solving"
        )
    data_paths = (("lens", "ortho_scale") if solve_focal else ()) + (("shift_x", "shift_y") if solve_shift else ())
    for owner, paths in ((cam_obj, _TRANSFORM_PATHS), (cam_obj.data, data_paths)):
        ad = owner.animation_data
        if ad is None:
            continue
        for d in ad.drivers:
            if d.data_path in paths or d.data_path.startswith("delta_"):
                raise BridgeError(
                    f"Camera '{cam_obj.name}': its {d.data_path} is driven by a driver: remove the driver to solve it"
                )


def world_matrix(cam_obj, camera: core.Camera) -> Matrix:
    """The camera object's world matrix for a core camera, keeping the object's world scale."""
    R_bl = Matrix((camera.rotation_matrix.T @ _FLIP_NP).tolist())
    scale = cam_obj.matrix_world.to_scale()
    return Matrix.LocRotScale(Vector(camera.position), R_bl, scale)


def write_camera(
    cam_obj,
    camera: core.Camera,
    intr: Intrinsics,
    *,
    focal=True,
    location=True,
    rotation=True,
    shift=False,
    parent_space=None,
):
    """Set lens (or orthographic scale), location, rotation and lens shift so the object sits at
    the core camera's world pose. The pose is written through the parent (and delta transforms):
    a parented camera stays parented. Only the channels asked for are touched. parent_space: from
    parent_space(), taken before a series of writes (matrix_world is stale until the depsgraph
    runs again)."""
    values = basis_values(cam_obj, camera, parent_space)
    if focal:
        if intr.orthographic:
            cam_obj.data.ortho_scale = intr.ortho_scale(camera.focal)
        else:
            cam_obj.data.lens = intr.lens(camera.focal)
    if shift:
        cam_obj.data.shift_x, cam_obj.data.shift_y = intr.shift(camera.principal_point)
    if location:
        cam_obj.location = values["location"]
    if rotation:
        path = rotation_path(cam_obj)
        setattr(cam_obj, path, values[path])


def parent_space(cam_obj) -> Matrix:
    """The matrix between the object's own transform and the world: world = parent_space @ basis,
    whatever the parent type (object, bone, vertex) and parent inverse."""
    return cam_obj.matrix_world @ cam_obj.matrix_basis.inverted_safe()


def basis_values(cam_obj, camera: core.Camera, space=None, compat=None) -> dict:
    """Location and rotation channel values (in the camera's rotation mode) that put the object at
    the core camera's world pose, through the parent and delta transforms. The rotation stays
    continuous with `compat`, a previous value of that channel (default: the current one): Euler
    angles as Euler.make_compatible keeps them, quaternions and axis-angles on the same side of
    the sphere. space: the parent_space() to write through (default: the current one).
    Keys: "location" and rotation_path(cam_obj); values are tuples of floats."""
    space = parent_space(cam_obj) if space is None else space
    basis = space.inverted_safe() @ world_matrix(cam_obj, camera)
    # basis = T(loc + dloc) @ R(drot) @ R(rot) @ S (Blender's object transform).
    loc = basis.translation - cam_obj.delta_location
    rot3 = _rotation_matrix(cam_obj, delta=True).transposed() @ basis.to_3x3().normalized()
    mode = cam_obj.rotation_mode
    path = rotation_path(cam_obj)
    compat = tuple(getattr(cam_obj, path)) if compat is None else tuple(compat)
    out = {"location": tuple(loc)}
    if mode == "QUATERNION":
        q = rot3.to_quaternion()
        if q.dot(Quaternion(compat)) < 0.0:
            q.negate()
        out[path] = tuple(q)
    elif mode == "AXIS_ANGLE":
        out[path] = _compatible_axis_angle(rot3.to_quaternion(), compat)
    else:
        out[path] = tuple(rot3.to_euler(mode, Euler(compat, mode)))
    return out


def camera_channels(cam_obj) -> dict:
    """The exact values a solve may write (to put back bit for bit on cancel)."""
    path = rotation_path(cam_obj)
    data = cam_obj.data
    return {
        "location": tuple(cam_obj.location),
        path: tuple(getattr(cam_obj, path)),
        "data": {"lens": data.lens, "ortho_scale": data.ortho_scale, "shift_x": data.shift_x, "shift_y": data.shift_y},
    }


def restore_channels(cam_obj, saved: dict):
    for key, value in saved.items():
        if key == "data":
            for name, v in value.items():
                setattr(cam_obj.data, name, v)
        else:
            setattr(cam_obj, key, value)


def rotation_path(cam_obj) -> str:
    return ROTATION_PATHS.get(cam_obj.rotation_mode, "rotation_euler")


def _rotation_matrix(obj, delta: bool) -> Matrix:
    mode = obj.rotation_mode
    if mode == "QUATERNION":
        q = obj.delta_rotation_quaternion if delta else obj.rotation_quaternion
        return q.normalized().to_matrix()
    if mode == "AXIS_ANGLE" and not delta:
        angle, x, y, z = obj.rotation_axis_angle
        return Quaternion((x, y, z), angle).to_matrix()
    if mode == "AXIS_ANGLE":  # Python exposes no delta axis-angle; Blender's default is no rotation
        return Matrix.Identity(3)
    e = obj.delta_rotation_euler if delta else obj.rotation_euler
    return Euler(e, mode).to_matrix()


def clip_frame(clip, scene_frame: int) -> int:
    """The clip's own frame number (what its markers are stored at) for a scene frame: Blender's
    BKE_movieclip_remap_scene_to_clip_frame."""
    return int(scene_frame) - clip.frame_start + 1


def clip_to_frame(scene, cam_data, clip, co) -> np.ndarray:
    """Marker positions of `clip` ((m, 2), normalised in the clip's frame from its bottom-left) as
    camera-frame coordinates of the render, for the same camera.

    The footage is taken to be what this camera (its lens, sensor, fit and shift) sees at the
    clip's own resolution and pixel aspect (`clip.tracking.camera.pixel_aspect`), so both frames
    share the optical axis and a marker's ray is the same in both: a clip of another size, pixel
    aspect or shape than the render lands where the render sees that ray (a 4:3 clip on a 16:9
    render keeps its width and loses the top and bottom under AUTO/HORIZONTAL fit).
    """
    from types import SimpleNamespace

    width, height = clip.size
    if width <= 0 or height <= 0:
        raise BridgeError(f"Movie clip '{clip.name}' has no frames Blender can read (size {width} x {height})")
    # intrinsics() reads only scene.render: give it the clip's frame as a render.
    render = SimpleNamespace(
        resolution_x=width,
        resolution_y=height,
        resolution_percentage=100,
        pixel_aspect_x=clip.tracking.camera.pixel_aspect,
        pixel_aspect_y=1.0,
    )
    src = intrinsics(SimpleNamespace(render=render), cam_data)
    dst = intrinsics(scene, cam_data)
    uv = frame_to_pixels(src, co)
    rx = (uv[:, 0] - src.principal_point[0]) / src.focal
    ry = (uv[:, 1] - src.principal_point[1]) / (src.focal * src.aspect)
    out = np.stack(
        [dst.principal_point[0] + dst.focal * rx, dst.principal_point[1] + dst.focal * dst.aspect * ry], axis=1
    )
    return pixels_to_frame(dst, out)


def lens_path(cam_data) -> str:
    """The camera data property a solved focal length goes to."""
    return "ortho_scale" if cam_data.type == "ORTHO" else "lens"


def animation_channels(cam_obj, camera: core.Camera, intr: Intrinsics, compat) -> dict:
    """basis_values() plus the lens (or orthographic scale), for keying a frame of an animation
    solve: the pose in the scene as evaluated now (parent, delta transforms), the rotation
    continuous with `compat`."""
    out = basis_values(cam_obj, camera, compat=compat)
    out[lens_path(cam_obj.data)] = intr.ortho_scale(camera.focal) if intr.orthographic else intr.lens(camera.focal)
    out["shift_x"], out["shift_y"] = intr.shift(camera.principal_point)
    return out


def _compatible_axis_angle(q: Quaternion, compat) -> tuple:
    """(angle, x, y, z) of q nearest to compat among its equivalents (angle + 2 pi k about n, or
    -angle + 2 pi k about -n), so keyed axis-angles never jump (Quaternion.to_axis_angle wraps
    the angle to [-pi, pi], which flips at half a turn)."""
    w, x, y, z = q
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    angle = 2.0 * math.atan2(s, w)  # [0, pi]
    angle0, axis0 = compat[0], np.asarray(compat[1:4], dtype=float)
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
