"""Scene builders and checks shared by the Blender tests."""

import math

import bpy
import numpy as np
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Euler, Matrix, Vector


def add_mesh(name, verts, location=(0, 0, 0)):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(v) for v in verts], [], [])
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    bpy.context.scene.collection.objects.link(obj)
    return obj


def add_camera(name="Camera", lens=35.0):
    data = bpy.data.cameras.new(name)
    data.lens = lens
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.scene.camera = obj
    return obj


def box_points(rng, n=12):
    return rng.uniform(-1.0, 1.0, (n, 3)) * (2.0, 2.0, 1.0)


def aim(cam, eye, target=(0, 0, 0), roll=0.0):
    direction = Vector(target) - Vector(eye)
    rot = direction.to_track_quat("-Z", "Y").to_matrix().to_4x4() @ Matrix.Rotation(roll, 4, "Z")
    world = Matrix.Translation(eye) @ rot
    cam.matrix_world = world
    bpy.context.view_layer.update()


def pixel_projection(scene, cam, world_points):
    """(m, 2) pixels (x right from the left edge, y up from the bottom) via Blender's own projection."""
    r = scene.render
    s = r.resolution_percentage / 100.0
    W, H = r.resolution_x * s, r.resolution_y * s
    out = []
    for p in world_points:
        v = world_to_camera_view(scene, cam, Vector(p))
        out.append((v.x * W, v.y * H))
    return np.array(out)


def pin_world(obj, index):
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    return np.array(ev.matrix_world @ ev.data.vertices[index].co)


def pin_vertices(cam, obj, indices):
    """Pins on obj's vertices with targets at their current projection."""
    scene = bpy.context.scene
    for i in indices:
        pin = cam.tltc.pins.add()
        pin.name = f"{obj.name}:{i}"
        pin.object = obj
        pin.vertex = i
        v = world_to_camera_view(scene, cam, Vector(pin_world(obj, i)))
        pin.target = (v.x, v.y)


def pin_pixel_errors(scene, cam):
    """Distance in pixels between each enabled pin's projection and its target (Blender's projection)."""
    r = scene.render
    s = r.resolution_percentage / 100.0
    W, H = r.resolution_x * s, r.resolution_y * s
    errs = []
    dg = bpy.context.evaluated_depsgraph_get()
    for pin in cam.tltc.pins:
        if not pin.enabled:
            continue
        ev = pin.object.evaluated_get(dg)
        world = ev.matrix_world.translation if pin.vertex < 0 else ev.matrix_world @ ev.data.vertices[pin.vertex].co
        v = world_to_camera_view(scene, cam, world)
        errs.append(math.hypot((v.x - pin.target[0]) * W, (v.y - pin.target[1]) * H))
    return np.array(errs)


def nudge_camera(cam, degrees=6.0, move=0.4, lens_factor=1.15):
    """Push the camera off its shot, through whatever parent and rotation mode it has."""
    world = cam.matrix_world.copy()
    loc, rot, scale = world.decompose()
    rot = (
        Euler((math.radians(degrees), math.radians(-degrees * 0.7), math.radians(degrees * 0.4))).to_quaternion() @ rot
    )
    cam.matrix_world = Matrix.LocRotScale(loc + Vector((move, -move * 0.5, move * 0.3)), rot, scale)
    cam.data.lens *= lens_factor
    bpy.context.view_layer.update()


def camera_state(cam):
    """Everything of the camera a failed solve must leave exactly as it was (its record of the last
    solve, cam.tltc.last_message and the pins' errors, then says what failed: record_cleared)."""
    return (
        tuple(cam.location),
        tuple(cam.rotation_euler),
        tuple(cam.rotation_quaternion),
        tuple(cam.rotation_axis_angle),
        tuple(cam.scale),
        cam.data.lens,
        tuple(map(tuple, cam.matrix_world)),
        cam.animation_data is not None and cam.animation_data.action is not None,
        cam.data.animation_data is not None and cam.data.animation_data.action is not None,
    )


def record_cleared(cam, message):
    """After a solve that was not done: the camera's record is the failure's, not the last success's."""
    settings = cam.tltc
    return (settings.last_message == message and settings.last_rms == -1.0
            and all(p.error == -1.0 and not p.is_outlier for p in settings.pins))  # fmt: skip


def fcurves(id_data):
    """The F-curves of an ID's action, read as the add-on reads them (tltc_addon.versions)."""
    return addon("versions").fcurves(id_data)


def fcurve_groups(id_data):
    """The names of the F-curve groups of an ID's action (on layered actions, of its slot's channelbag)."""
    ad, versions = id_data.animation_data, addon("versions")
    if ad is None or ad.action is None or (versions.LAYERED_ACTIONS and ad.action_slot is None):
        return ()
    return tuple(g.name for g in versions.ensure_fcurves(id_data).data.groups)


def keyed_value(id_data, path, index, frame):
    for fc in fcurves(id_data):
        if fc.data_path == path and fc.array_index == index:
            for kp in fc.keyframe_points:
                if abs(kp.co[0] - frame) < 1e-6:
                    return kp.co[1]
    return None


def addon(name):
    """A module of the installed extension, e.g. addon("actions")."""
    import importlib

    return importlib.import_module(f"bl_ext.user_default.tltc.tltc_addon.{name}")


def aimed_rig(rng, pins, n=12):
    """(mesh, camera): n box points, a camera aimed at them from (7, -6, 4), pins on the vertices
    `pins` with their targets where they project."""
    obj = add_mesh("Points", box_points(rng, n))
    cam = add_camera()
    aim(cam, (7.0, -6.0, 4.0))
    pin_vertices(cam, obj, pins)
    return obj, cam


def pinned_rig(rng, n):
    """n box points, a camera aimed at them with a pin on each, then pushed off its shot."""
    obj, cam = aimed_rig(rng, range(n), n)
    nudge_camera(cam)
    return obj, cam


def dot_image(points, size, sigma):
    """(h, w) top-down image of a sampled Gaussian (sigma px) at each core pixel position (y down,
    pixel i's centre at i + 0.5)."""
    w, h = size
    xs, ys = np.arange(w) + 0.5, np.arange(h) + 0.5
    img = np.zeros((h, w))
    for x, y in points:
        img += np.outer(np.exp(-0.5 * ((ys - y) / sigma) ** 2), np.exp(-0.5 * ((xs - x) / sigma) ** 2))
    return img


def dot_centroid(img, guess, search, radius):
    """The intensity centroid (core pixels) of the dot nearest `guess`: its brightest pixel within
    `search` px, then the centroid of the window `radius` px around it."""
    x0, y0 = int(np.floor(guess[0])), int(np.floor(guess[1]))
    sub = img[y0 - search : y0 + search + 1, x0 - search : x0 + search + 1]
    j, i = np.unravel_index(np.argmax(sub), sub.shape)
    yc, xc = y0 - search + j, x0 - search + i
    win = np.clip(img[yc - radius : yc + radius + 1, xc - radius : xc + radius + 1], 0.0, None)
    yy, xx = np.mgrid[yc - radius : yc + radius + 1, xc - radius : xc + radius + 1]
    return np.array([(win * (xx + 0.5)).sum() / win.sum(), (win * (yy + 0.5)).sum() / win.sum()])
