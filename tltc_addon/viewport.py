"""Where things are in a 3D viewport looking through the camera: the camera frame's rectangle,
pins' dots and rings in region pixels, and the vertex under the mouse."""

from __future__ import annotations

import numpy as np
from bpy_extras import view3d_utils
from mathutils import Vector

from . import actions, bridge, pins, plate
from .drag_state import FrameRect


def camera_view(context):
    """(region, rv3d) when the context is a 3D viewport looking through the scene camera, else None."""
    area, region = context.area, context.region
    if area is None or area.type != "VIEW_3D" or region is None or region.type != "WINDOW":
        return None
    rv3d = context.space_data.region_3d
    cam = context.scene.camera
    if rv3d is None or rv3d.view_perspective != "CAMERA" or cam is None or cam.type != "CAMERA":
        return None
    return region, rv3d


def frame_rect(scene, cam, region, rv3d) -> FrameRect:
    """The frame the pins live in, in region pixels (zoomed, panned camera views and the passepartout
    included): the camera frame, or under overscan the plate's rectangle inside it (issue 23)."""
    corners = []
    for corner in cam.data.view_frame(scene=scene):
        p = view3d_utils.location_3d_to_region_2d(region, rv3d, cam.matrix_world @ corner)
        if p is None:
            return FrameRect(0.0, 0.0, 0.0, 0.0)
        corners.append((p.x, p.y))
    rect = FrameRect.from_corners(corners)
    frame = plate.overscan(cam)
    if frame is None:
        return rect
    (x0, y0), (x1, y1) = frame.to_full([(0.0, 0.0), (1.0, 1.0)])  # the plate's corners in the render's frame
    return FrameRect(*rect.to_region(x0, y0), *rect.to_region(x1, y1))


def pin_marks(scene, cam, depsgraph, rect: FrameRect, shown, lens=None):
    """Per pin: its dot (where it projects now, region pixels, None when behind the camera, unreadable
    or its object is missing), its ring (its target), and its error in render pixels (inf when unknown). With the
    camera's clip, the dot is where the pin projects through the clip's lens, on the plate as it is;
    when the background shows the clip undistorted, dots and rings are drawn undistorted instead
    (the error is the same either way: measured on the plate). `lens`: plate.lens_now(scene, cam),
    when the caller has it."""
    W, H = bridge.render_to_frame_size(plate.solve_frame(scene, cam)[0])  # the plate's, under overscan
    vertices = pins.EvaluatedVertices(depsgraph)
    lens = plate.lens_now(scene, cam) if lens is None else lens  # unreadable coefficients: drawn as a pinhole
    if lens is not None:
        return _marks_through_lens(scene, cam, vertices, rect, shown, *plate.camera_now(scene, cam, lens))
    dots, rings, errors = [], [], []
    for pin in shown:
        rings.append(rect.to_region(pin.target[0], pin.target[1]))
        world = None if pins.missing(pin, scene) else vertices.position(pin.object, pin.vertex)
        if world is None:
            dots.append(None)
            errors.append(float("inf"))
            continue
        x, y, depth = plate.view_of(scene, cam, world)
        if depth <= 0.0:
            dots.append(None)
            errors.append(float("inf"))
            continue
        dots.append(rect.to_region(x, y))
        errors.append(((x - pin.target[0]) ** 2 * W * W + (y - pin.target[1]) ** 2 * H * H) ** 0.5)
    return dots, rings, errors


def _marks_through_lens(scene, cam, vertices, rect, shown, intr, camera):
    """pin_marks() for a camera whose clip has a lens distortion (`camera`, plate.camera_now's)."""
    undistorted = plate.shows_undistorted(scene, cam)
    dots, rings, errors = [], [], []
    for pin in shown:
        target = tuple(pin.target)
        ring = target
        if undistorted:
            try:
                ring = tuple(bridge.frame_through_lens(intr, camera, target, undistort=True)[0])
            except ValueError:  # outside where the lens can be inverted: drawn where it is on the plate
                pass
        rings.append(rect.to_region(*ring))
        world = None if pins.missing(pin, scene) else vertices.position(pin.object, pin.vertex)
        v = None if world is None else plate.view_of(scene, cam, world)
        if v is None or v[2] <= 0.0:
            dots.append(None)
            errors.append(float("inf"))
            continue
        try:
            on_plate = bridge.frame_through_lens(intr, camera, v[:2])[0]
        except ValueError:  # past where the lens folds: nowhere on the plate
            dots.append(None)
            errors.append(float("inf"))
            continue
        dots.append(rect.to_region(v[0], v[1]) if undistorted else rect.to_region(*on_plate))
        du, dv = (on_plate - target) * (intr.width, intr.height)
        errors.append(float(np.hypot(du, dv)))
    return dots, rings, errors


_live_cache: dict = {}


def live_errors(context, cam) -> list:
    """Each pin's error in render pixels through the camera as the scene is now (inf when it cannot be
    read: behind the camera, its object missing), as the overlay draws it; recomputed only after the
    scene changed (the key of the panel's warnings: a pin, the model, the camera, the frame)."""
    key = actions.preview_key(context.scene, cam)
    hit = _live_cache.get(cam.name_full)
    if hit is not None and hit[0] == key:
        return hit[1]
    _dots, _rings, errors = pin_marks(context.scene, cam, context.evaluated_depsgraph_get(),
                                      FrameRect(0.0, 0.0, 1.0, 1.0), list(cam.tltc.pins))  # fmt: skip
    _live_cache[cam.name_full] = (key, errors)
    return errors


def vertex_under_mouse(context, mouse, radius: float = 12.0):
    """(object, vertex index) of the nearest vertex of the mesh face under the mouse, within radius
    pixels, or None."""
    region, rv3d = context.region, context.space_data.region_3d
    if context.mode == "EDIT_MESH":  # scene.ray_cast skips meshes in Edit Mode
        return _edit_vertex_near(context, region, rv3d, mouse, radius)
    origin = view3d_utils.region_2d_to_origin_3d(region, rv3d, mouse)
    direction = view3d_utils.region_2d_to_vector_3d(region, rv3d, mouse)
    depsgraph = context.evaluated_depsgraph_get()
    hit, _loc, _normal, face, obj, matrix = context.scene.ray_cast(depsgraph, origin, direction)
    if hit and obj is not None and obj.type == "MESH" and obj != context.scene.camera:
        obj = obj.original
        corners = _face_corners(obj, obj.evaluated_get(depsgraph), face)
        best, best_d = None, radius
        for index, co in corners or ():
            p = view3d_utils.location_3d_to_region_2d(region, rv3d, matrix @ co)
            if p is None:
                continue
            d = ((p.x - mouse[0]) ** 2 + (p.y - mouse[1]) ** 2) ** 0.5
            if d <= best_d:
                best, best_d = index, d
        if best is not None:
            return obj, best
    # Off the model, or on a face whose corners are all farther: the nearest vertex the eye sees (a
    # corner of the silhouette is clicked just outside it as often as inside).
    return _visible_vertex_near(context, depsgraph, region, rv3d, mouse, radius)


def object_under_mouse(context, mouse):
    """The mesh object under the mouse (scene.ray_cast through the evaluated scene), or None."""
    region, rv3d = context.region, context.space_data.region_3d
    origin = view3d_utils.region_2d_to_origin_3d(region, rv3d, mouse)
    direction = view3d_utils.region_2d_to_vector_3d(region, rv3d, mouse)
    hit, _loc, _normal, _face, obj, _matrix = context.scene.ray_cast(context.evaluated_depsgraph_get(), origin,
                                                                      direction)  # fmt: skip
    if not hit or obj is None or obj.type != "MESH" or obj == context.scene.camera:
        return None
    return obj.original


def _visible_vertex_near(context, depsgraph, region, rv3d, mouse, radius):
    """(object, vertex index) of the vertex of a visible mesh (Object Mode) nearest the mouse within
    radius pixels that nothing hides from the eye (the nearest to the eye among equals), or None."""
    eye = np.array(view3d_utils.region_2d_to_origin_3d(region, rv3d, mouse))
    P = np.array(rv3d.perspective_matrix)
    half = np.array([region.width / 2.0, region.height / 2.0])
    found = []
    for obj in context.visible_objects:
        if obj.type != "MESH" or obj == context.scene.camera:
            continue
        ev = obj.evaluated_get(depsgraph)
        M = np.array(ev.matrix_world)
        box = np.c_[np.array(ev.bound_box), np.ones(8)] @ (P @ M).T
        if np.any(box[:, 3] <= 1e-9):
            box_px = None  # partly behind the eye: test every vertex
        else:
            box_px = (box[:, :2] / box[:, 3:4] + 1.0) * half
            lo, hi = box_px.min(axis=0) - radius, box_px.max(axis=0) + radius
            if not (lo[0] <= mouse[0] <= hi[0] and lo[1] <= mouse[1] <= hi[1]):
                continue
        co = pins.column(ev.data.vertices, "co", 3)
        if not len(co):
            continue
        world = co @ M[:3, :3].T + M[:3, 3]
        clip = np.c_[world, np.ones(len(world))] @ P.T
        front = clip[:, 3] > 1e-9
        px = np.full((len(world), 2), np.inf)
        px[front] = (clip[front, :2] / clip[front, 3:4] + 1.0) * half
        d = np.hypot(px[:, 0] - mouse[0], px[:, 1] - mouse[1])
        for i in np.flatnonzero(d <= radius):
            found.append((round(float(d[i])), float(np.linalg.norm(world[i] - eye)), obj, int(i), world[i]))
    for _d, dist, obj, index, world in sorted(found, key=lambda f: (f[0], f[1])):
        if _seen_from(context, depsgraph, eye, world, dist):
            return obj, index
    return None


def _seen_from(context, depsgraph, eye, world, dist) -> bool:
    """Does nothing stand between the eye and a point `dist` away (a ray cast stopping just short)?"""
    direction = Vector(tuple((world - eye) / max(dist, 1e-12)))
    hit, *_ = context.scene.ray_cast(depsgraph, Vector(tuple(eye)), direction, distance=max(0.0, dist * (1 - 1e-4)
                                                                                             - 1e-5))  # fmt: skip
    return not hit


def _face_corners(obj, ev, face):
    """[(vertex index, local position)] of a face the ray hit, or None when the index does not
    name a face of the mesh as pinned (modifiers that change the topology)."""
    if obj.mode == "EDIT":  # the evaluated edit mesh holds no arrays: read the BMesh
        import bmesh

        bm = bmesh.from_edit_mesh(obj.data)
        bm.faces.ensure_lookup_table()
        if not 0 <= face < len(bm.faces):
            return None
        return [(v.index, v.co.copy()) for v in bm.faces[face].verts]
    mesh = ev.data
    if not 0 <= face < len(mesh.polygons) or len(mesh.vertices) != len(obj.data.vertices):
        return None
    return [(i, mesh.vertices[i].co) for i in mesh.polygons[face].vertices]


def _edit_vertex_near(context, region, rv3d, mouse, radius):
    """The vertex of a mesh in Edit Mode nearest the mouse within radius pixels (the nearest to the
    eye among equals), or None."""
    import bmesh

    eye = view3d_utils.region_2d_to_origin_3d(region, rv3d, mouse)
    best, best_key = None, None
    for obj in context.objects_in_mode:
        if obj.type != "MESH":
            continue
        mw = obj.matrix_world
        for v in bmesh.from_edit_mesh(obj.data).verts:
            if v.hide:
                continue
            world = mw @ v.co
            p = view3d_utils.location_3d_to_region_2d(region, rv3d, world)
            if p is None:
                continue
            d = ((p.x - mouse[0]) ** 2 + (p.y - mouse[1]) ** 2) ** 0.5
            if d > radius:
                continue
            key = (round(d), (world - eye).length)
            if best_key is None or key < best_key:
                best, best_key = (obj, v.index), key
    return best
