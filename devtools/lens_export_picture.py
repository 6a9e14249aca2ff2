"""docs/lens-export.png: the lens export in one picture (issue 23), made with Blender and the extension.

    .venv/bin/python -m devtools.lens_export_picture

A checkerboard floor and a few boxes are rendered through a pinhole, then bent by a strong barrel
lens (POLYNOMIAL k1 -0.15, k2 0.02) through tltc's own REDISTORT STMap: that is the plate, a clip with
that lens. Left: the plate. Middle: the plate written undistorted at the overscan size
(tltc.export_undistorted after tltc.setup_overscan(margin=8)): straight lines, the plate's border
bowed. Right: green spheres rendered at the overscan size and redistorted onto the plate by
tltc.setup_compositing (Map UV and the STMap): they sit on the board's corners, and the plate's
edges are covered.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from devtools import blender_extension

blender_extension.isolate_user_folder()

import bpy  # noqa: E402
import numpy as np  # noqa: E402
from mathutils import Vector  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
W, H = 640, 360
FOCAL = 430.0
PP_CORE = (330.0, 176.0)
LENS = {"k1": -0.15, "k2": 0.02, "k3": 0.0}


def read(path):
    image = bpy.data.images.load(str(path), check_existing=False)
    w, h = image.size
    px = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(px)
    bpy.data.images.remove(image)
    return px.reshape(h, w, 4)[::-1].copy()  # top-down


def material(name, rgb):
    m = bpy.data.materials.new(name)
    m.diffuse_color = (*rgb, 1.0)
    return m


def board(n=12, size=0.5):
    import bmesh

    mesh = bpy.data.meshes.new("Board")
    bm = bmesh.new()
    for i in range(n):
        for j in range(n):
            x0, y0 = (i - n / 2) * size, (j - n / 2) * size
            vs = [bm.verts.new((x0 + dx, y0 + dy, 0.0)) for dx, dy in ((0, 0), (size, 0), (size, size), (0, size))]
            bm.faces.new(vs).material_index = (i + j) % 2
    bm.to_mesh(mesh)
    bm.free()
    mesh.materials.append(material("Light", (0.85, 0.85, 0.8)))
    mesh.materials.append(material("Dark", (0.12, 0.12, 0.15)))
    obj = bpy.data.objects.new("Board", mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj, [((i - n / 2) * size, (j - n / 2) * size) for i in range(1, n) for j in range(1, n)]


def main():
    blender_extension.install(blender_extension.build(Path(tempfile.mkdtemp())))
    from bl_ext.user_default.tltc.core import stmap
    from bl_ext.user_default.tltc.core.distortion import Distortion
    from bl_ext.user_default.tltc.tltc_addon import bridge

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    folder = Path(tempfile.mkdtemp(prefix="tltc-picture-"))
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = W, H, 100
    r.engine = "BLENDER_WORKBENCH"
    scene.display.shading.light = "FLAT"
    scene.display.shading.color_type = "MATERIAL"
    scene.display.render_aa = "16"
    scene.view_settings.view_transform = "Standard"
    r.image_settings.file_format = "PNG"
    r.image_settings.color_mode = "RGBA"
    scene.world = bpy.data.worlds.new("Sky")
    scene.world.color = (0.32, 0.42, 0.58)
    _, corners = board()
    for k, (x, y) in enumerate([(-1.0, 0.5), (1.0, -0.5), (0.0, 1.5)]):
        bpy.ops.mesh.primitive_cube_add(size=0.5, location=(x, y, 0.25))
        bpy.context.active_object.data.materials.append(material(f"Box{k}", (0.8, 0.3 + 0.2 * k, 0.2)))
    data = bpy.data.cameras.new("Camera")
    data.sensor_fit, data.sensor_width = "HORIZONTAL", 36.0
    data.lens = FOCAL * 36.0 / W
    intr = bridge.camera_data_to_intrinsics(r, data)
    data.shift_x, data.shift_y = intr.principal_point_to_shift(PP_CORE)
    cam = bpy.data.objects.new("Camera", data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location = (3.2, -3.6, 2.4)
    direction = Vector((0.0, 0.3, 0.0)) - cam.location
    cam.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()
    bpy.context.view_layer.update()

    # The plate: the world through the lens (a pinhole render at the overscan size, redistorted by core).
    lens = Distortion("POLYNOMIAL", tuple(LENS.values()))
    frame = stmap.overscan_frame(lens, FOCAL, PP_CORE, 1.0, (W, H), 8)
    saved = (data.sensor_width, data.shift_x, data.shift_y)
    from bl_ext.user_default.tltc.tltc_addon import lens_export

    for name, value in lens_export.overscan_values(r, data, frame).items():
        setattr(r if name.startswith("resolution") else data, name, value)
    r.image_settings.file_format = "OPEN_EXR"
    r.filepath = str(folder / "world.exr")
    bpy.ops.render.render(write_still=True)
    world = read(folder / "world.exr")[::-1]  # rows from the bottom
    remap = stmap.Remap.of(stmap.stmap("REDISTORT", lens, FOCAL, PP_CORE, 1.0, (W, H), frame), frame.size)
    plate = remap(world)
    plate[..., 3] = 1.0
    image = bpy.data.images.new("plate", W, H, float_buffer=True, alpha=True)
    image.pixels.foreach_set(plate.astype(np.float32).ravel())
    (folder / "plate").mkdir()
    image.filepath_raw = str(folder / "plate" / "plate_0001.png")
    image.file_format = "PNG"
    image.save()
    r.resolution_x, r.resolution_y = W, H
    data.sensor_width, data.shift_x, data.shift_y = saved

    clip = bpy.data.movieclips.load(str(folder / "plate" / "plate_0001.png"))
    tc = clip.tracking.camera
    tc.units = "PIXELS"
    tc.focal_length_pixels = FOCAL
    tc.principal_point_pixels = bridge.core_principal_point_to_clip(PP_CORE, clip.size)
    tc.distortion_model = "POLYNOMIAL"
    tc.k1, tc.k2, tc.k3 = LENS.values()
    cam.tltc.clip = clip
    scene.frame_start = scene.frame_end = 1
    r.image_settings.file_format = "PNG"

    # The two commands of the README.
    assert bpy.ops.tltc.setup_overscan(margin=8) == {"FINISHED"}
    (folder / "undistorted").mkdir()
    assert bpy.ops.tltc.export_undistorted(directory=str(folder / "undistorted"), frame_start=1, frame_end=1) == {
        "FINISHED"}  # fmt: skip
    undistorted = read(folder / "undistorted" / "plate_undistorted_0001.png")
    for obj in list(scene.objects):
        if obj.type == "MESH":
            obj.hide_render = True
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.06, location=(0.0, 0.0, 0.0))
    proto = bpy.context.active_object
    proto.data.materials.append(material("CG", (0.1, 0.95, 0.2)))
    for x, y in corners[::3]:
        copy = proto.copy()
        copy.location = (x, y, 0.06)
        scene.collection.objects.link(copy)
    proto.hide_render = True
    assert bpy.ops.tltc.setup_compositing() == {"FINISHED"}
    r.filepath = str(folder / "composite.png")
    bpy.ops.render.render(write_still=True)
    composite = read(folder / "composite.png")
    fw, fh = frame.size
    y0, x0 = (fh - H) // 2, (fw - W) // 2
    composite = composite[y0 : y0 + H, x0 : x0 + W]

    plate_shown = read(folder / "plate" / "plate_0001.png")
    gap = 12
    out_h = fh + 40
    canvas = np.ones((out_h, W + fw + W + 4 * gap, 4), np.float32)
    canvas[..., :3] = 0.18
    top = 40

    def paste(img, y, x):
        h, w = img.shape[:2]
        a = img[..., 3:4]
        canvas[y : y + h, x : x + w, :3] = img[..., :3] * a + canvas[y : y + h, x : x + w, :3] * (1.0 - a)

    paste(plate_shown, top + (fh - H) // 2, gap)
    paste(undistorted, top, 2 * gap + W)
    paste(composite, top + (fh - H) // 2, 3 * gap + W + fw)
    canvas[..., 3] = 1.0
    try:
        from PIL import Image, ImageDraw

        pil = Image.fromarray((np.clip(canvas[..., :3], 0, 1) * 255).astype(np.uint8))
        draw = ImageDraw.Draw(pil)
        labels = ["The plate (a barrel lens)", f"Undistorted, overscan {fw}x{fh}",
                  "Overscan CG redistorted over the plate"]  # fmt: skip
        for text, x in zip(labels, (gap, 2 * gap + W, 3 * gap + W + fw), strict=True):
            draw.text((x + 4, 12), text, fill=(235, 235, 235))
        target = ROOT / "docs" / "lens-export.png"
        pil.save(target)
        print(f"wrote {target}")
    except ImportError:
        sys.exit("Pillow (requirements-test.txt) writes the picture's labels")


if __name__ == "__main__":
    main()
