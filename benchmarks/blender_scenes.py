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


def empty_with_mesh(name, points, frames=None):
    """(scene, object): an empty file's scene, a 1920 x 1080 render (frames 1..frames when given), and a
    mesh object `name` of the (n, 3) points as its vertices."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 1920, 1080
    if frames is not None:
        scene.frame_start, scene.frame_end = 1, frames
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(p) for p in points], [], [])
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    return scene, obj


def scene_with_pins(n, *, seed=7, noise_px=0.0, name=lambda i: f"P{i}"):
    """(scene, camera): a 1920 x 1080 render, n points in a 6 x 6 x 3 box, the camera 13 units off."""
    rng = np.random.default_rng(seed)
    scene, obj = empty_with_mesh("Points", rng.uniform(-1, 1, (n, 3)) * (3, 3, 1.5))
    mesh = obj.data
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


def tracked_shot(frames, *, tracks=16, noise_px=0.5, glitched=(0, 1, 2), glitch_px=30.0, glitch_frames=5,
                 lens=None, lens_mm=35.0, seed=5, folder=None):  # fmt: skip
    """(scene, camera, truth world matrices, glitch frames per track): footage of a fixed lens_mm lens
    dollying round a set of `tracks` survey points, as tracks of the camera's Clip (a one-frame plate
    the render's shape) that its pins follow, with noise_px of noise and the `glitched` tracks jumping
    by glitch_px on glitch_frames frames each. lens: (model, {coefficient: value}) for footage
    through a lens, kept on the clip. The camera starts 10% off the lens and off the first pose."""
    import importlib
    import math
    import tempfile
    from pathlib import Path

    from mathutils import Matrix

    bridge = importlib.import_module("bl_ext.user_default.tltc.tltc_addon.bridge")
    plate = importlib.import_module("bl_ext.user_default.tltc.tltc_addon.plate")
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 1280, 720
    scene.frame_start, scene.frame_end = 1, frames
    rng = np.random.default_rng(seed)
    world = rng.uniform(-1.0, 1.0, (tracks, 3)) * (3.0, 3.0, 1.5)
    mesh = bpy.data.meshes.new("Survey")
    mesh.from_pydata([tuple(p) for p in world], [], [])
    obj = bpy.data.objects.new("Survey", mesh)
    scene.collection.objects.link(obj)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.data.lens = lens_mm
    scene.collection.objects.link(cam)
    scene.camera = cam
    img = bpy.data.images.new("Plate", 32, 18)
    img.filepath_raw = str(Path(folder or tempfile.mkdtemp()) / "plate.png")
    img.file_format = "PNG"
    img.save()
    clip = bpy.data.movieclips.load(img.filepath_raw)
    cam.tltc.clip = clip
    if lens is not None:
        model, values = lens
        clip.tracking.camera.distortion_model = model
        for name, value in values.items():
            setattr(clip.tracking.camera, name, value)
    intr = bridge.camera_data_to_intrinsics(scene.render, cam.data)
    distortion = plate.distortion(scene, cam)

    def truth(t):
        eye = Vector((9.0 * math.sin(0.2 + 0.7 * t), -9.0 * math.cos(0.2 + 0.7 * t), 3.0 + 1.2 * t))
        look = Vector((0.3 * t, 0.0, 0.2))
        return Matrix.Translation(eye) @ (look - eye).to_track_quat("-Z", "Y").to_matrix().to_4x4()

    truths = [truth((f - 1) / max(frames - 1, 1)) for f in range(1, frames + 1)]
    glitch_at = {k: sorted(rng.choice(np.arange(3, frames - 3), glitch_frames, replace=False)) for k in glitched}
    made = []
    for k in range(tracks):
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex, pin.track = f"T{k}", obj, k, f"T{k}"
        made.append(clip.tracking.tracks.new(name=pin.track, frame=1))
    for f, M in enumerate(truths, start=1):
        camera = bridge.with_distortion(bridge.world_to_core(M, intr), distortion)
        px = camera.project(world) + rng.normal(0.0, 1.0, (tracks, 2)) * noise_px
        for k, at in glitch_at.items():
            if f in at:
                angle = rng.uniform(0.0, 2.0 * math.pi)
                px[k] += glitch_px * np.array([math.cos(angle), math.sin(angle)])
        for track, co in zip(made, bridge.pixels_to_frame(intr, px), strict=True):
            track.markers.insert_frame(f, co=tuple(co))
    cam.matrix_world = Matrix.Translation((0.4, -0.3, 0.2)) @ truths[0]
    cam.data.lens = lens_mm * 1.1
    bpy.context.view_layer.update()
    return scene, cam, truths, glitch_at
