"""tltc.setup_compositing: a render put through the clip's lens lands on the plate.

The plate is what a real lens saw: red dots where the distorted projection of known 3D points
falls (core.Distortion, checked against Blender's own node in test_distortion_compositor.py), plus
a few red dots that nothing renders over. The scene renders small green spheres at those points
through a pinhole camera matching the clip's camera (focal length, principal point off centre).
After the set-up, each green sphere must sit on its red dot, on 4.2 and on 5.0 (whose Movie
Distortion shift the set-up takes back), and the plate must come through unmoved.
"""

import os
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest
from addon import module
from mathutils import Vector

from scenes import addon, dot_centroid, dot_image

W, H = 360, 240
FOCAL = 300.0
PP_CORE = (196.0, 108.0)  # off centre, y down
SIGMA = 1.4
TOL_PX = 0.2  # every release lands within 0.12 px; a half pixel off fails
OUT = Path(__file__).resolve().parents[2] / "out"

LENSES = {
    "POLYNOMIAL": {"k1": -0.12, "k2": 0.02, "k3": 0.0},
    "DIVISION": {"division_k1": -0.06, "division_k2": 0.0},
    "NUKE": {"nuke_k1": 0.05, "nuke_k2": 0.0},
    "BROWN": {"brown_k1": -0.1, "brown_k2": 0.01, "brown_k3": 0.0, "brown_k4": 0.0, "brown_p1": 0.008,
              "brown_p2": -0.01},  # fmt: skip
}
# Points in the camera's frame (core's: x right, y down, z forward), spread to the frame's edges.
CAMERA_POINTS = np.array([[x, y, 10.0] for x in (-4.6, -2.0, 0.0, 2.3, 4.5) for y in (-2.9, 0.4, 2.8)])
PLATE_ONLY = np.array([[30.0, 25.0], [330.0, 215.0], [40.0, 210.0]])  # core pixels no sphere covers


def module_versions():
    return addon("versions")  # the installed extension's


def plate_clip(tmp_path, dots, model, values):
    rgba = np.zeros((H, W, 4), np.float32)
    rgba[..., 3] = 1.0
    rgba[..., 0] = dot_image(dots, (W, H), SIGMA)[::-1]
    rgba[..., 2] = 0.15  # a dim blue plate, so the composite shows where it is
    image = bpy.data.images.new("plate", W, H, float_buffer=True)
    image.pixels.foreach_set(rgba.ravel())
    image.filepath_raw = str(tmp_path / f"plate_{model}.exr")
    image.file_format = "OPEN_EXR"
    image.save()
    clip = bpy.data.movieclips.load(image.filepath_raw)
    cam = clip.tracking.camera
    cam.units = "PIXELS"
    cam.focal_length_pixels = FOCAL
    cam.principal_point_pixels = module("bridge").core_principal_point_to_clip(PP_CORE, clip.size)
    cam.distortion_model = model
    for name, value in values.items():
        setattr(cam, name, value)
    return clip


def pinhole_camera(scene):
    data = bpy.data.cameras.new("Camera")
    data.sensor_fit = "HORIZONTAL"
    data.sensor_width = 36.0
    data.lens = FOCAL * 36.0 / W
    bridge = module("bridge")
    intr = bridge.camera_data_to_intrinsics(scene.render, data)
    data.shift_x, data.shift_y = intr.principal_point_to_shift(PP_CORE)
    cam = bpy.data.objects.new("Camera", data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location = (0.3, -0.2, 0.5)
    cam.rotation_euler = (1.3, 0.05, 0.2)
    bpy.context.view_layer.update()
    return cam


def spheres_at(scene, cam):
    """Small green spheres at CAMERA_POINTS; their world positions."""
    to_world = np.array(cam.matrix_world) @ np.diag([1.0, -1.0, -1.0, 1.0])  # core's camera frame -> world
    world = (to_world @ np.column_stack([CAMERA_POINTS, np.ones(len(CAMERA_POINTS))]).T).T[:, :3]
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.06, segments=32, ring_count=16)
    proto = bpy.context.active_object
    proto.color = (0.0, 1.0, 0.0, 1.0)
    proto.location = Vector(world[0])
    for p in world[1:]:
        copy = proto.copy()
        copy.location = Vector(p)
        scene.collection.objects.link(copy)
    bpy.context.view_layer.update()
    return world


def render(scene, path):
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(str(path), check_existing=False)
    pixels = np.empty(W * H * 4, np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(H, W, 4)[::-1].astype(float)


@pytest.fixture
def shot_scene(empty_scene):
    scene = empty_scene
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = W, H, 100
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.light = "FLAT"
    scene.display.shading.color_type = "OBJECT"
    scene.display.render_aa = "16"
    scene.view_settings.view_transform = "Standard"
    return scene


# A second frame, where Blender 5.2's Movie Distortion output is an odd number of pixels larger than
# the frame for some of these lenses (tests/blender/test_distortion_compositor.py's frame and lenses):
# its translation is then a half pixel, which the set-up must take back as well as whole ones.
SMALL = {
    "W": 240, "H": 160, "FOCAL": 200.0, "PP_CORE": (131.0, 83.0),
    "PLATE_ONLY": np.array([[12.0, 60.0], [65.0, 60.0], [155.0, 120.0]]),
    "LENSES": dict(LENSES, POLYNOMIAL={"k1": -0.15, "k2": 0.03, "k3": -0.004}),
}  # fmt: skip


@pytest.fixture(params=["360x240", "240x160"])
def frame(request, monkeypatch):
    """The frame the plate and the render have: this module's constants, or SMALL's."""
    if request.param == "240x160":
        for name, value in SMALL.items():
            monkeypatch.setattr(sys.modules[__name__], name, value)
    return request.param


@pytest.mark.parametrize("model", list(LENSES))
def test_the_render_lands_on_the_plate(frame, shot_scene, tmp_path, model):
    scene = shot_scene
    scene.render.resolution_x, scene.render.resolution_y = W, H
    cam = pinhole_camera(scene)
    world = spheres_at(scene, cam)
    bridge = module("bridge")
    intr = bridge.camera_data_to_intrinsics(scene.render, cam.data)
    ideal = bridge.world_to_core(np.array(cam.matrix_world), intr).project(world)
    lens = bridge.clip_camera_to_distortion(model, LENSES[model], (W, H))
    seen = lens.distort(ideal, FOCAL, PP_CORE)  # where the lens put them on the plate
    assert np.abs(seen - ideal).max() > 1.5
    clip = plate_clip(tmp_path, np.vstack([seen, PLATE_ONLY]), model, LENSES[model])
    cam.tltc.clip = clip

    assert bpy.ops.tltc.setup_compositing() == {"FINISHED"}
    out = render(scene, tmp_path / "composite.exr")
    green, red = out[..., 1], out[..., 0]
    landed = np.array([dot_centroid(green, p, search=6, radius=5) for p in seen])
    miss = np.hypot(*(landed - seen).T)
    plate = np.array([dot_centroid(red, p, search=6, radius=5) for p in PLATE_ONLY])
    print(f"Blender {bpy.app.version_string} {model}: render vs plate worst {miss.max():.3f} px, "
          f"median {np.median(miss):.3f} px; plate moved {np.abs(plate - PLATE_ONLY).max():.3f} px")  # fmt: skip
    assert miss.max() < TOL_PX
    assert np.abs(plate - PLATE_ONLY).max() < 0.05
    # the plate shows through where nothing is rendered
    assert out[5, 5, 2] > 0.1 and out[5, 5, 1] < 0.01
    if model == "BROWN":
        OUT.mkdir(exist_ok=True)
        scene.render.image_settings.file_format = "PNG"
        bpy.data.images["Render Result"].save_render(str(OUT / f"compositing_{bpy.app.version_string}.png"))


def test_without_a_clip_it_refuses_and_leaves_the_compositor(shot_scene):
    scene = shot_scene
    pinhole_camera(scene)
    versions = module_versions()
    before = versions.compositor(scene)
    with pytest.raises(RuntimeError, match="has no clip"):
        bpy.ops.tltc.setup_compositing()
    assert versions.compositor(scene) == before
    assert not scene.render.film_transparent


def test_a_second_set_up_rebuilds_in_place(shot_scene, tmp_path):
    scene = shot_scene
    cam = pinhole_camera(scene)
    cam.tltc.clip = plate_clip(tmp_path, PLATE_ONLY, "POLYNOMIAL", LENSES["POLYNOMIAL"])
    assert bpy.ops.tltc.setup_compositing() == {"FINISHED"}
    assert bpy.ops.tltc.setup_compositing() == {"FINISHED"}
    versions = module_versions()
    tree = versions.compositor(scene)
    kinds = sorted(n.bl_idname for n in tree.nodes)
    assert kinds.count("CompositorNodeMovieDistortion") == 1 and kinds.count("CompositorNodeAlphaOver") == 1
    if versions.COMPOSITOR_GROUP:
        assert sum(g.name.startswith("TLTC Through the Lens") for g in bpy.data.node_groups) == 1
    assert not any(s.name.startswith("TLTC lens probe") for s in bpy.data.scenes)
    assert not any(i.name.startswith("TLTC lens probe") for i in bpy.data.images)
    assert not any(g.name.startswith("TLTC lens probe") for g in bpy.data.node_groups)
    assert os.path.isdir(tmp_path)


def users_compositor(scene):
    """A compositor of the user's own: Render Layers -> Blur -> output; the Blur node's name."""
    versions = module_versions()
    if versions.COMPOSITOR_GROUP:
        tree = bpy.data.node_groups.new("My Grade", "CompositorNodeTree")
        versions.set_compositor(scene, tree)
    else:
        tree = versions.scene_tree(scene)
        tree.nodes.clear()
    out = versions.output_node(tree)
    layers = tree.nodes.new("CompositorNodeRLayers")
    blur = tree.nodes.new("CompositorNodeBlur")
    blur.name = "My Blur"
    tree.links.new(layers.outputs["Image"], blur.inputs["Image"])
    tree.links.new(blur.outputs["Image"], out.inputs[0])
    return tree


def test_the_users_compositor_is_kept(shot_scene, tmp_path):
    """5.0+: the user's node group keeps a fake user and survives save and reload; 4.x: the user's
    nodes stay in the scene's tree beside ours, and a second set-up replaces only ours."""
    scene = shot_scene
    versions = module_versions()
    cam = pinhole_camera(scene)
    cam.tltc.clip = plate_clip(tmp_path, PLATE_ONLY, "POLYNOMIAL", LENSES["POLYNOMIAL"])
    mine = users_compositor(scene)
    assert bpy.ops.tltc.setup_compositing() == {"FINISHED"}
    assert bpy.ops.tltc.setup_compositing() == {"FINISHED"}
    path = str(tmp_path / "kept.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    scene = bpy.context.scene
    tree = versions.compositor(scene)
    if versions.COMPOSITOR_GROUP:
        assert "My Grade" in bpy.data.node_groups and bpy.data.node_groups["My Grade"].use_fake_user
        assert "My Blur" in bpy.data.node_groups["My Grade"].nodes
        assert tree.name.startswith("TLTC Through the Lens")
        assert sum(g.name.startswith("TLTC Through the Lens") for g in bpy.data.node_groups) == 1
    else:
        assert tree == scene.node_tree and "My Blur" in tree.nodes and mine is not None
        kinds = sorted(n.bl_idname for n in tree.nodes)
        assert kinds.count("CompositorNodeMovieDistortion") == 1 and kinds.count("CompositorNodeComposite") == 1
        out = next(n for n in tree.nodes if n.bl_idname == "CompositorNodeComposite")
        assert out.inputs[0].links[0].from_node.bl_idname == "CompositorNodeAlphaOver"
