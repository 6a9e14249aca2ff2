"""make demo: solve a badly placed camera through the lens, headless, with nothing to provide.

Builds a small street of buildings, hides the true camera that defines where pinned corners
should appear, starts the scene camera well off, solves it with the extension's tltc.solve
operator (installed from its zip as a user would), keys it, and writes out/demo.blend and
out/demo.png: the render before solving beside the solved render, each with the targets (green
rings) and where the pinned corners project (red dots).
"""

import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from devtools import blender_extension  # noqa: E402

blender_extension.isolate_user_folder()

import bpy  # noqa: E402
import numpy as np  # noqa: E402
from bpy_extras.object_utils import world_to_camera_view  # noqa: E402
from mathutils import Vector  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
import overlay  # noqa: E402

OUT = ROOT / "out"

BUILDINGS = [  # (x, y, width, depth, height, colour)
    (0.0, 0.0, 3.0, 3.0, 6.0, (0.80, 0.45, 0.30)),
    (4.5, 0.5, 2.5, 2.0, 3.5, (0.35, 0.55, 0.80)),
    (-4.0, 1.0, 2.0, 3.5, 4.5, (0.85, 0.80, 0.55)),
    (1.5, 5.0, 4.0, 2.0, 2.5, (0.50, 0.75, 0.45)),
    (-2.5, -4.0, 1.5, 1.5, 8.0, (0.70, 0.70, 0.75)),
]


def material(name, colour):
    mat = bpy.data.materials.new(name)
    mat.diffuse_color = (*colour, 1.0)
    if mat.node_tree is None:  # Blender < 5 starts materials without nodes
        mat.use_nodes = True
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*colour, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.8
    return mat


def box(name, x, y, w, d, h, colour):
    """A box standing on the ground; its 8 corners are the vertices 0..7."""
    verts = [(x + sx * w / 2, y + sy * d / 2, z) for z in (0.0, h) for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    faces = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    mesh.materials.append(material(name, colour))
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def build_scene():
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 12
    scene.cycles.use_denoising = False
    scene.render.resolution_x, scene.render.resolution_y = 960, 540
    scene.render.film_transparent = False
    scene.view_settings.view_transform = "Standard"  # saturated colours, not a film look
    scene.frame_start, scene.frame_end = 1, 1
    world = bpy.data.worlds.new("Sky")
    if not world.use_nodes:  # Blender < 5 starts worlds without nodes
        world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.55, 0.65, 0.8, 1.0)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.35
    scene.world = world
    mesh = bpy.data.meshes.new("Ground")
    mesh.from_pydata([(-9, -7.5, 0), (9, -7.5, 0), (9, 8.5, 0), (-9, 8.5, 0)], [], [(0, 1, 2, 3)])
    mesh.materials.append(material("Ground", (0.35, 0.33, 0.3)))
    scene.collection.objects.link(bpy.data.objects.new("Ground", mesh))
    sun_data = bpy.data.lights.new("Sun", "SUN")
    sun_data.energy = 4.5
    sun = bpy.data.objects.new("Sun", sun_data)
    sun.rotation_euler = (math.radians(50), math.radians(10), math.radians(35))
    scene.collection.objects.link(sun)
    return scene, [box(f"Building {i + 1}", *b) for i, b in enumerate(BUILDINGS)]


def add_camera(name, lens, location, look_at, roll=0.0):
    data = bpy.data.cameras.new(name)
    data.lens = lens
    data.sensor_width = 36.0
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    direction = Vector(look_at) - Vector(location)
    obj.location = location
    obj.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()
    obj.rotation_euler.rotate_axis("Z", roll)
    return obj


def render(scene, path):
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(str(path))
    w, h = img.size
    rgba = np.array(img.pixels[:], dtype=np.float32).reshape(h, w, 4)[::-1]  # top row first
    bpy.data.images.remove(img)
    return rgba


def pixel_positions(scene, cam, worlds):
    W, H = scene.render.resolution_x, scene.render.resolution_y
    out = []
    for p in worlds:
        v = world_to_camera_view(scene, cam, p)
        out.append((v.x * W, (1.0 - v.y) * H))
    return np.array(out)


def main():
    OUT.mkdir(exist_ok=True)
    blender_extension.install(blender_extension.build(OUT / "dist"))
    scene, buildings = build_scene()

    truth = add_camera("True Camera (hidden)", 28.0, (13.0, -14.0, 6.5), (0.0, 0.5, 2.0), roll=0.03)
    cam = add_camera("Camera", 45.0, (9.0, -18.0, 10.0), (-3.0, 2.0, 0.0), roll=-0.15)
    scene.camera = cam
    bpy.context.view_layer.update()

    # Pins: the top corners of every building and the ground corners of some, where the hidden
    # true camera sees them.
    corners = [(b, i) for b in buildings for i in (4, 5, 6, 7)] + [(buildings[0], 0), (buildings[1], 1)]
    for obj, i in corners:
        world = obj.matrix_world @ obj.data.vertices[i].co
        view = world_to_camera_view(scene, truth, world)
        if view.z <= 0 or not (0 <= view.x <= 1 and 0 <= view.y <= 1):
            continue
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex, pin.target = f"{obj.name}:{i}", obj, i, (view.x, view.y)
    truth.hide_viewport = truth.hide_render = True  # (hidden objects leave the depsgraph: only now)
    pins = list(cam.tltc.pins)
    worlds = [p.object.matrix_world @ p.object.data.vertices[p.vertex].co for p in pins]
    W, H = scene.render.resolution_x, scene.render.resolution_y
    targets = np.array([(p.target[0] * W, (1.0 - p.target[1]) * H) for p in pins])

    before_px = pixel_positions(scene, cam, worlds)
    before_err = np.hypot(*(before_px - targets).T)
    print(f"tltc demo: {len(pins)} pins on {len(buildings)} buildings; camera starts {before_err.mean():.0f} px off")
    before_img = render(scene, OUT / "before.png")

    scene.frame_set(1)
    result = bpy.ops.tltc.solve(keyframe=True)
    assert result == {"FINISHED"}, result
    after_px = pixel_positions(scene, cam, worlds)
    after_err = np.hypot(*(after_px - targets).T)
    after_img = render(scene, OUT / "after.png")

    print(f"{'pin':<16}{'before (px)':>12}{'after (px)':>12}")
    for p, b, a in zip(pins, before_err, after_err, strict=False):
        print(f"{p.name:<16}{b:12.2f}{a:12.4f}")
    print(
        f"solved ({cam.tltc.last_message}; start: {cam.tltc.last_start}): rms {cam.tltc.last_rms:.2g} px; "
        f"lens {cam.data.lens:.3f} mm (true {truth.data.lens:.3f}); "
        f"location error {(cam.matrix_world.translation - truth.matrix_world.translation).length:.2e}"
    )

    panels = [
        overlay.annotate(before_img, targets, before_px, "BEFORE"),
        overlay.annotate(after_img, targets, after_px, "SOLVED"),
    ]
    overlay.save_png(np.concatenate([panels[0], np.ones((H, 8, 4), np.float32), panels[1]], axis=1), OUT / "demo.png")
    for stale in ("before.png", "after.png"):
        (OUT / stale).unlink()
    bpy.ops.wm.save_as_mainfile(filepath=str(OUT / "demo.blend"))
    print(f"wrote {OUT / 'demo.png'} and {OUT / 'demo.blend'} (the camera is keyed at frame 1)")


if __name__ == "__main__":
    main()
