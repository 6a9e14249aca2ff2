"""Blender scenes for the benchmarks that drive the add-on: n pins on the vertices of one mesh,
seen by the scene's camera, each target where its vertex projects (plus optional noise); a plate
with a lens as the camera's Clip, and where that lens puts points."""

import importlib
import tempfile
from pathlib import Path

import bpy
import numpy as np
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector


def scene_with_pins(n, *, seed=7, noise_px=0.0, name=lambda i: f"P{i}"):
    """(scene, camera): a 1920 x 1080 render, n points in a 6 x 6 x 3 box, the camera 13 units off."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 1920, 1080
    rng = np.random.default_rng(seed)
    mesh = bpy.data.meshes.new("Points")
    mesh.from_pydata([tuple(p) for p in rng.uniform(-1, 1, (n, 3)) * (3, 3, 1.5)], [], [])
    obj = bpy.data.objects.new("Points", mesh)
    scene.collection.objects.link(obj)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location = (9.0, -8.0, 5.0)
    cam.rotation_euler = (Vector((0, 0, 0)) - cam.location).to_track_quat("-Z", "Y").to_euler()
    bpy.context.view_layer.update()
    offsets = rng.normal(size=(n, 2)) * noise_px / np.array([1920.0, 1080.0])
    pins = cam.tltc.pins
    for i, v in enumerate(mesh.vertices):
        pin = pins.add()
        pin.name, pin.object, pin.vertex = name(i), obj, i
        view = world_to_camera_view(scene, cam, obj.matrix_world @ v.co)
        pin.target = (view.x + offsets[i, 0], view.y + offsets[i, 1])
    return scene, cam


LENS = ("POLYNOMIAL", {"k1": -0.1, "k2": 0.02})


def add_plate(scene, cam):
    """A one-frame clip of the render's size with LENS, as the camera's Clip."""
    w, h = scene.render.resolution_x, scene.render.resolution_y
    img = bpy.data.images.new("Plate", w // 8, h // 8)
    img.pixels.foreach_set(np.ones((h // 8) * (w // 8) * 4, dtype=np.float32))
    img.filepath_raw = str(Path(tempfile.mkdtemp()) / "plate.png")
    img.file_format = "PNG"
    img.save()
    clip = bpy.data.movieclips.load(img.filepath_raw)
    model, values = LENS
    clip.tracking.camera.distortion_model = model
    for name, value in values.items():
        setattr(clip.tracking.camera, name, value)
    cam.tltc.clip = clip


def lens_targets(scene, cam):
    """Put every pin's target where the camera's Clip's lens puts its vertex."""
    pins = cam.tltc.pins
    world = [tuple(p.object.matrix_world @ p.object.data.vertices[p.vertex].co) for p in pins]
    for pin, xy in zip(pins, plate_xy(scene, cam, world), strict=True):
        pin.target = tuple(xy)


def plate_xy(scene, cam, world):
    """Camera-frame coordinates where the camera, through its clip's lens, puts the world points."""
    bridge = importlib.import_module("bl_ext.user_default.tltc.tltc_addon.bridge")
    plate = importlib.import_module("bl_ext.user_default.tltc.tltc_addon.plate")
    intr = bridge.camera_data_to_intrinsics(scene.render, cam.data)
    camera = bridge.with_distortion(bridge.world_to_core(cam.matrix_world, intr), plate.distortion(scene, cam))
    return bridge.pixels_to_frame(intr, camera.project(np.asarray(world, dtype=float)))
