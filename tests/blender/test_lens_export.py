"""The lens export (issue 23): STMaps of the camera's clip written as OpenEXR, read back with OpenEXR's
own Python package (not Blender's loader), checked against core.Distortion's formulas in the
common convention (red = u / W, green = v / H from the bottom-left, pixel centres at +0.5),
written out here again."""

import os

import bpy
import numpy as np
import pytest
from addon import module

from core.distortion import Distortion
from scenes import addon

OpenEXR = pytest.importorskip("OpenEXR", reason="OpenEXR's Python package (requirements-test.txt) reads the maps")

W, H = 240, 160
FOCAL = 210.0
PP_CORE = (127.0, 76.0)  # off centre, y down
LENSES = {
    "POLYNOMIAL": {"k1": -0.12, "k2": 0.02, "k3": -0.003},
    "DIVISION": {"division_k1": -0.06, "division_k2": 0.01},
    "NUKE": {"nuke_k1": 0.05, "nuke_k2": 0.01},
    "BROWN": {"brown_k1": -0.1, "brown_k2": 0.01, "brown_k3": 0.002, "brown_k4": -0.0003, "brown_p1": 0.008,
              "brown_p2": -0.01},  # fmt: skip
}
CORE = {
    "POLYNOMIAL": ("k1", "k2", "k3"),
    "DIVISION": ("division_k1", "division_k2"),
    "NUKE": ("nuke_k1", "nuke_k2"),
    "BROWN": ("brown_k1", "brown_k2", "brown_k3", "brown_k4", "brown_p1", "brown_p2"),
}


def core_lens(model):
    return Distortion(model, tuple(LENSES[model][n] for n in CORE[model]), (W, H))


def make_clip(folder, model="POLYNOMIAL", values=None, aspect=1.0, name="plate"):
    rgba = np.zeros((H, W, 4), np.float32)
    rgba[..., 3] = 1.0
    rgba[..., 0] = 0.5
    image = bpy.data.images.new(name, W, H, float_buffer=True)
    image.pixels.foreach_set(rgba.ravel())
    image.filepath_raw = os.path.join(str(folder), f"{name}.exr")
    image.file_format = "OPEN_EXR"
    image.save()
    bpy.data.images.remove(image)
    clip = bpy.data.movieclips.load(os.path.join(str(folder), f"{name}.exr"))
    tc = clip.tracking.camera
    tc.units = "PIXELS"
    tc.focal_length_pixels = FOCAL
    tc.principal_point_pixels = module("bridge").core_principal_point_to_clip(PP_CORE, clip.size)
    tc.pixel_aspect = aspect
    tc.distortion_model = model
    for n, v in (LENSES[model] if values is None else values).items():
        setattr(tc, n, v)
    return clip


def camera_on(scene, clip):
    data = bpy.data.cameras.new("Camera")
    cam = bpy.data.objects.new("Camera", data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.tltc.clip = clip
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = W, H, 100
    return cam


def read_exr(path):
    """(rows from the bottom, columns, channels) float32 of an RGBA EXR, read by OpenEXR's package."""
    with OpenEXR.File(str(path), separate_channels=True) as f:
        channels = f.channels()
        assert set(channels) == {"R", "G", "B", "A"}
        assert all(channels[c].pixels.dtype == np.float32 for c in "RGBA")  # 32-bit float, not half
        rgba = np.stack([channels[c].pixels for c in "RGBA"], axis=-1)
    return rgba[::-1]  # an EXR stores its top row first


@pytest.fixture
def scene(empty_scene):
    return empty_scene


def centres(size):
    """Core pixels (y down) of every pixel centre of an image of `size`, in the order of its rows from
    the bottom: row j from the bottom is at y = h - (j + 0.5)."""
    w, h = size
    j, i = np.mgrid[0:h, 0:w]
    return np.column_stack([(i + 0.5).ravel(), (h - (j + 0.5)).ravel()])


@pytest.mark.parametrize("aspect", [1.0, 1.2])
@pytest.mark.parametrize("model", list(LENSES))
def test_the_maps_read_elsewhere_are_libmvs_formulas(scene, tmp_path, model, aspect):
    cam = camera_on(scene, make_clip(tmp_path, model, aspect=aspect))
    lens = core_lens(model)
    for direction in ("UNDISTORT", "REDISTORT"):
        path = tmp_path / f"map_{direction}.exr"
        assert bpy.ops.tltc.export_stmap(filepath=str(path), direction=direction) == {"FINISHED"}
        rgba = read_exr(path)
        assert rgba.shape == (H, W, 4)  # no overscan: the plate's size both ways
        assert np.all(rgba[..., 2] == 0.0) and np.all(rgba[..., 3] == 1.0)
        move = lens.distort if direction == "UNDISTORT" else lens.undistort
        want = move(centres((W, H)), FOCAL, PP_CORE, aspect)
        red, green = rgba[..., 0].astype(float).ravel(), rgba[..., 1].astype(float).ravel()
        assert np.abs(red * W - want[:, 0]).max() < 0.01, direction
        assert np.abs((1.0 - green) * H - want[:, 1]).max() < 0.01, direction
    assert len(bpy.data.images) == 0  # the map's image is not left in the file
    assert cam.tltc.clip is not None


def test_the_identity_convention_holds_at_the_principal_point(scene, tmp_path):
    """At the principal point no lens moves a ray: the map there holds the pixel's own centre."""
    camera_on(scene, make_clip(tmp_path))
    path = tmp_path / "u.exr"
    bpy.ops.tltc.export_stmap(filepath=str(path), direction="UNDISTORT")
    rgba = read_exr(path)
    i, j = int(PP_CORE[0]), int(H - PP_CORE[1])  # the pixel whose corner is at the principal point
    assert abs(rgba[j, i, 0] - (i + 0.5) / W) < 0.01 / W and abs(rgba[j, i, 1] - (j + 0.5) / H) < 0.01 / H


def test_the_default_names_say_the_direction(scene, tmp_path):
    clip = make_clip(tmp_path, name="shot_010")
    lens_export = addon("lens_export")
    assert lens_export.default_filename(clip, "UNDISTORT") == "shot_010_undistort.exr"
    assert lens_export.default_filename(clip, "REDISTORT") == "shot_010_redistort.exr"


def refused(message_part, **kwargs):
    with pytest.raises(RuntimeError, match=message_part):
        bpy.ops.tltc.export_stmap(**kwargs)


def test_refusals_say_what_to_fix_and_write_nothing(scene, tmp_path):
    data = bpy.data.cameras.new("Camera")
    cam = bpy.data.objects.new("Camera", data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    path = tmp_path / "x.exr"
    refused("has no clip: set the photo or footage", filepath=str(path))
    cam.tltc.clip = make_clip(tmp_path, "POLYNOMIAL", {"k1": 0.0, "k2": 0.0, "k3": 0.0})
    refused("has no lens distortion", filepath=str(path))
    cam.tltc.clip = make_clip(tmp_path, name="lens")
    refused("does not exist: create it", filepath=str(tmp_path / "missing" / "x.exr"))
    refused("is not a file name", filepath=str(tmp_path))
    locked = tmp_path / "locked"
    locked.mkdir()
    os.chmod(locked, 0o500)
    try:
        if not os.access(locked, os.W_OK):  # root may write anywhere
            refused("cannot be written", filepath=str(locked / "x.exr"))
    finally:
        os.chmod(locked, 0o700)
    assert not path.exists() and len(bpy.data.images) == 0
