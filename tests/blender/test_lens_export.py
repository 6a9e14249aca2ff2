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
from scenes import addon, dot_centroid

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
    image.colorspace_settings.name = "Non-Color"  # saved as it is (4.2 encodes a colour image's floats)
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
    camera_on(scene, make_clip(tmp_path, model, aspect=aspect))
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
    refused("not saved yet: save the file first", filepath="//x.exr")
    locked = tmp_path / "locked"
    locked.mkdir()
    os.chmod(locked, 0o500)
    try:
        if not os.access(locked, os.W_OK):  # root may write anywhere
            refused("cannot be written", filepath=str(locked / "x.exr"))
    finally:
        os.chmod(locked, 0o700)
    assert not path.exists() and len(bpy.data.images) == 0


# --- overscan ---------------------------------------------------------------------------------------


def matching_camera(scene, clip, fit="HORIZONTAL", percentage=100):
    """The scene's camera, through `clip`, a pinhole with the clip's focal length and principal point."""
    cam = camera_on(scene, clip)
    scene.render.resolution_percentage = percentage
    data = cam.data
    data.sensor_fit = fit
    data.sensor_width, data.sensor_height = 36.0, 24.0
    bridge = module("bridge")
    intr = bridge.camera_data_to_intrinsics(scene.render, data)
    data.lens *= FOCAL * percentage / 100.0 / intr.focal
    intr = bridge.camera_data_to_intrinsics(scene.render, data)
    data.shift_x, data.shift_y = intr.principal_point_to_shift(np.array(PP_CORE) * percentage / 100.0)
    cam.location = (0.2, -0.3, 0.4)
    cam.rotation_euler = (1.2, 0.05, 0.3)
    bpy.context.view_layer.update()
    return cam


def render_pixels(scene, cam, world):
    """Blender's own projection of world points, in core pixels of the render as it is."""
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    s = scene.render.resolution_percentage / 100.0
    w, h = scene.render.resolution_x * s, scene.render.resolution_y * s
    out = [world_to_camera_view(scene, cam, Vector(p)) for p in world]
    return np.array([[v.x * w, (1.0 - v.y) * h] for v in out])


def state(scene, cam):
    r, d = scene.render, cam.data
    return (r.resolution_x, r.resolution_y, r.resolution_percentage, r.pixel_aspect_x, r.pixel_aspect_y, d.lens,
            d.sensor_fit, d.sensor_width, d.sensor_height, d.shift_x, d.shift_y)  # fmt: skip


def points_in_view(cam, n=30):
    rng = np.random.default_rng(3)
    local = np.column_stack([rng.uniform(-2.5, 2.5, n), rng.uniform(-1.6, 1.6, n), -np.full(n, 5.0)])
    M = np.array(cam.matrix_world)
    return (M @ np.column_stack([local, np.ones(n)]).T).T[:, :3]


@pytest.mark.parametrize("fit, percentage, aspect", [("HORIZONTAL", 100, 1.0), ("AUTO", 50, 1.0),
                                                     ("VERTICAL", 100, 1.0), ("AUTO", 100, 1.2)])  # fmt: skip
def test_overscan_keeps_the_plates_pixels_and_clear_puts_everything_back(scene, tmp_path, fit, percentage, aspect):
    cam = matching_camera(scene, make_clip(tmp_path, aspect=aspect), fit, percentage)
    if aspect != 1.0:  # the render's pixels as the clip's (fy = aspect fx)
        scene.render.pixel_aspect_x, scene.render.pixel_aspect_y = 1.0, aspect
    before_state = state(scene, cam)
    world = points_in_view(cam)
    before = render_pixels(scene, cam, world)
    assert bpy.ops.tltc.setup_overscan(margin=8) == {"FINISHED"}
    s = percentage / 100.0
    w, h, ox, oy = cam.tltc.overscan_frame
    assert cam.tltc.overscan == 8 and (scene.render.resolution_x, scene.render.resolution_y) == (w, h)
    assert w > W + 16 and h > H + 16  # a barrel lens: the undistorted plate reaches beyond it
    after = render_pixels(scene, cam, world)
    assert np.abs(after - before - np.array([ox, oy]) * s).max() < 2e-3  # the same focal length in pixels, moved
    assert cam.data.lens == before_state[5]
    assert bpy.ops.tltc.setup_overscan(margin=12) == {"FINISHED"}  # a new margin starts from the plate again
    assert cam.tltc.overscan_frame[0] == w + 8
    assert bpy.ops.tltc.setup_overscan(clear=True) == {"FINISHED"}
    assert state(scene, cam) == before_state and cam.tltc.overscan == 0 and cam.tltc.overscan_saved == ""
    assert np.abs(render_pixels(scene, cam, world) - before).max() < 1e-4


def test_overscan_refusals_leave_the_scene_as_it_was(scene, tmp_path):
    cam = matching_camera(scene, make_clip(tmp_path))
    scene.render.resolution_x = W + 2
    before = state(scene, cam)
    with pytest.raises(RuntimeError, match="is not the size of clip"):
        bpy.ops.tltc.setup_overscan(margin=8)
    scene.render.resolution_x = W
    cam.data.keyframe_insert("shift_x", frame=1)
    with pytest.raises(RuntimeError, match="shift_x animated"):
        bpy.ops.tltc.setup_overscan(margin=8)
    cam.data.animation_data_clear()
    with pytest.raises(RuntimeError, match="no overscan to clear"):
        bpy.ops.tltc.setup_overscan(clear=True)
    scene.render.resolution_x = before[0]
    assert state(scene, cam) == before and cam.tltc.overscan == 0


def _nudge(cam):
    cam.location = tuple(np.array(cam.location) + (0.15, -0.1, 0.08))
    cam.rotation_euler = tuple(np.array(cam.rotation_euler) + (0.03, -0.02, 0.04))
    cam.data.lens *= 1.08
    bpy.context.view_layer.update()


@pytest.mark.parametrize("fit, percentage", [("HORIZONTAL", 100), ("AUTO", 50)])
def test_a_camera_set_up_for_overscan_is_solved_in_the_plates_frame(scene, tmp_path, fit, percentage):
    """Pins added on the plate, then overscan set up: pins, targets and the solve keep the plate's frame.
    Judged by Blender's own projection into the overscan render: after a nudge and Solve Camera, every
    vertex projects where it did with the true camera; the clip's focal length is not rewritten from
    the larger sensor; pins added under overscan get the plate's targets."""
    cam = matching_camera(scene, make_clip(tmp_path), fit, percentage)
    clip = cam.tltc.clip
    mesh = bpy.data.meshes.new("Set")
    depth = np.linspace(4.0, 7.0, 12)[:, None]  # nearer and farther: the focal length is determined
    rng = np.random.default_rng(8)
    local = np.column_stack([rng.uniform(-0.45, 0.45, 12), rng.uniform(-0.3, 0.3, 12), -np.ones(12)]) * depth
    M = np.array(cam.matrix_world)
    mesh.from_pydata([tuple(p) for p in (M @ np.column_stack([local, np.ones(12)]).T).T[:, :3]], [], [])
    obj = bpy.data.objects.new("Set", mesh)
    scene.collection.objects.link(obj)
    bpy.context.view_layer.update()
    cam.tltc.solve_focal = True
    actions = module("actions")
    for i in range(11):  # targets where the camera sees the vertices through the clip's lens, on the plate
        assert actions.add_pin(bpy.context, obj, i).ok
    plate_targets = [tuple(p.target) for p in cam.tltc.pins]
    cam.tltc.pins.remove(10)
    focal_px = clip.tracking.camera.focal_length_pixels
    assert bpy.ops.tltc.setup_overscan(margin=8) == {"FINISHED"}
    assert actions.add_pin(bpy.context, obj, 10).ok  # added under overscan: the plate's frame
    assert np.abs(np.array(cam.tltc.pins[10].target) - plate_targets[10]).max() < 1e-6
    truth = render_pixels(scene, cam, [obj.matrix_world @ v.co for v in obj.data.vertices])
    truth_lens = cam.data.lens
    _nudge(cam)
    assert bpy.ops.tltc.solve() == {"FINISHED"}, cam.tltc.last_message
    now = render_pixels(scene, cam, [obj.matrix_world @ v.co for v in obj.data.vertices])
    assert np.abs(now - truth).max() < 2e-3, np.abs(now - truth).max()
    assert cam.data.lens == pytest.approx(truth_lens, rel=1e-5)
    assert clip.tracking.camera.focal_length_pixels == pytest.approx(focal_px, rel=1e-5)
    assert np.abs(np.array([tuple(p.target) for p in cam.tltc.pins]) - plate_targets).max() < 1e-6  # kept
    assert max(p.error for p in cam.tltc.pins) < 0.01


def test_solve_animation_under_overscan_keys_the_plates_camera(scene, tmp_path):
    """A run over three frames under overscan: every frame's camera, as Blender evaluates it after
    frame_set, projects the vertices where the true camera does in the overscan render."""
    cam = matching_camera(scene, make_clip(tmp_path))
    depth = np.linspace(4.0, 7.0, 12)[:, None]
    rng = np.random.default_rng(9)
    local = np.column_stack([rng.uniform(-0.45, 0.45, 12), rng.uniform(-0.3, 0.3, 12), -np.ones(12)]) * depth
    M = np.array(cam.matrix_world)
    mesh = bpy.data.meshes.new("Set")
    mesh.from_pydata([tuple(p) for p in (M @ np.column_stack([local, np.ones(12)]).T).T[:, :3]], [], [])
    obj = bpy.data.objects.new("Set", mesh)
    scene.collection.objects.link(obj)
    bpy.context.view_layer.update()
    for i in range(12):
        assert module("actions").add_pin(bpy.context, obj, i).ok
    assert bpy.ops.tltc.setup_overscan(margin=8) == {"FINISHED"}
    world = [obj.matrix_world @ v.co for v in obj.data.vertices]
    truth = render_pixels(scene, cam, world)
    _nudge(cam)
    cam.tltc.lens_mode = "PER_FRAME"
    scene.frame_start, scene.frame_end = 1, 3
    assert bpy.ops.tltc.solve_animation(frame_start=1, frame_end=3) == {"FINISHED"}, cam.tltc.last_message
    for f in (1, 2, 3):
        scene.frame_set(f)
        assert np.abs(render_pixels(scene, cam, world) - truth).max() < 2e-3


def test_under_overscan_lens_shift_is_not_solved_and_make_active_keeps_it(scene, tmp_path):
    cam = matching_camera(scene, make_clip(tmp_path))
    bpy.ops.mesh.primitive_cube_add()
    cube = bpy.context.active_object
    scene.camera = cam
    for i in range(6):
        pin = cam.tltc.pins.add()
        pin.object, pin.vertex = cube, i
    assert bpy.ops.tltc.setup_overscan(margin=8) == {"FINISHED"}
    size = (scene.render.resolution_x, scene.render.resolution_y)
    cam.tltc.solve_shift = True
    before = state(scene, cam)
    with pytest.raises(RuntimeError, match="to solve Lens Shift"):
        bpy.ops.tltc.solve()
    assert state(scene, cam) == before
    cam.tltc.solve_shift = False
    scene.render.resolution_x += 2  # changed since: stale, for the solve and for new pins and lines alike
    with pytest.raises(RuntimeError, match="run Set Up Overscan again"):
        bpy.ops.tltc.solve()
    n = len(cam.tltc.pins)
    bpy.ops.object.select_all(action="DESELECT")
    cube.select_set(True)
    with pytest.raises(RuntimeError, match="the render is .* not the overscan's .* since: run Set Up Overscan"):
        bpy.ops.tltc.pin_add()
    with pytest.raises(RuntimeError, match="run Set Up Overscan again"):
        bpy.ops.tltc.line_add_direction(axis="X")
    assert len(cam.tltc.pins) == n and len(cam.tltc.lines) == 0
    scene.render.resolution_x -= 2
    k1 = cam.tltc.clip.tracking.camera.k1
    cam.tltc.clip.tracking.camera.k1 = 2.0 * k1  # a lens that now reaches beyond the frame set up for it
    with pytest.raises(RuntimeError, match="reaches beyond the overscan frame it was set up for"):
        bpy.ops.tltc.solve()
    cam.tltc.clip.tracking.camera.k1 = k1
    refusals = module("refusals")  # a clip that would set the camera's lens or shift again: said so plainly
    with pytest.raises(refusals.Refusal, match="no longer agrees with its clip as it did at Set Up Overscan") as e:
        refusals.check_overscan_calibration(cam, {"shift_x": 0.01, "shift_y": 0.0})
    assert e.value.code == "overscan_stale" and "''s" not in e.value.message and "shift_x" not in e.value.message
    cam.tltc.photo_resolution = (W, H)
    scene.render.resolution_x = 100
    assert bpy.ops.tltc.make_active(camera=cam.name) == {"FINISHED"}
    assert (scene.render.resolution_x, scene.render.resolution_y) == size


# --- truth: an overscan render redistorted onto the plate ---------------------------------------------

DOT_DEPTH = 5.0
DOTS_CAMERA = np.array([[x, y, DOT_DEPTH] for x in (-2.3, -1.1, 0.1, 1.3, 2.3) for y in (-1.3, -0.4, 0.5, 1.2)])


def object_scene(scene, cam):
    """Green spheres at DOTS_CAMERA (core's camera frame) before a blue plane that fills the whole
    (overscan) view; returns the spheres' world positions."""
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.light = "FLAT"
    scene.display.shading.color_type = "OBJECT"
    scene.display.render_aa = "16"
    scene.view_settings.view_transform = "Standard"
    scene.render.film_transparent = True
    to_world = np.array(cam.matrix_world) @ np.diag([1.0, -1.0, -1.0, 1.0])
    world = (to_world @ np.column_stack([DOTS_CAMERA, np.ones(len(DOTS_CAMERA))]).T).T[:, :3]
    from mathutils import Vector

    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.07, segments=48, ring_count=24)
    proto = bpy.context.active_object
    proto.color = (0.0, 1.0, 0.0, 1.0)
    proto.location = Vector(world[0])
    for p in world[1:]:
        copy = proto.copy()
        copy.location = Vector(p)
        scene.collection.objects.link(copy)
    back = (to_world @ np.array([0.0, 0.0, 9.0, 1.0]))[:3]
    bpy.ops.mesh.primitive_plane_add(size=60.0, location=Vector(back), rotation=cam.rotation_euler)
    bpy.context.active_object.color = (0.0, 0.0, 1.0, 1.0)
    bpy.context.view_layer.update()
    return world


def render_bottom_up(scene, path):
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    return read_exr(path).astype(float)


def redistort(render, stmap_rgba):
    """The render sampled through a REDISTORT map (bilinear, nothing outside the render): the plate."""
    h, w = render.shape[:2]
    x, y = stmap_rgba[..., 0].ravel() * w - 0.5, stmap_rgba[..., 1].ravel() * h - 0.5
    i0, j0 = np.floor(x).astype(int), np.floor(y).astype(int)
    tx, ty = (x - i0)[:, None], (y - j0)[:, None]
    padded = np.zeros((h + 2, w + 2, render.shape[2]))
    padded[1:-1, 1:-1] = render
    i0, j0 = np.clip(i0, -1, w - 1) + 1, np.clip(j0, -1, h - 1) + 1
    a, b = padded[j0, i0], padded[j0, np.minimum(i0 + 1, w + 1)]
    c, d = padded[np.minimum(j0 + 1, h + 1), i0], padded[np.minimum(j0 + 1, h + 1), np.minimum(i0 + 1, w + 1)]
    out = (a * (1 - tx) + b * tx) * (1 - ty) + (c * (1 - tx) + d * tx) * ty
    return out.reshape(*stmap_rgba.shape[:2], render.shape[2])


def green_centroids(image_bottom_up, guesses):
    top_down = image_bottom_up[::-1, :, 1]
    return np.array([dot_centroid(top_down, g, 3, 8) for g in guesses])


@pytest.mark.parametrize("model", list(LENSES))
def test_an_overscan_render_redistorted_covers_the_plate_and_lands_where_the_lens_puts_it(scene, tmp_path, model):
    cam = matching_camera(scene, make_clip(tmp_path, model))
    world = object_scene(scene, cam)
    pinhole = render_pixels(scene, cam, world)  # the plate's pinhole pixels, before overscan
    lens = core_lens(model)
    want = lens.distort(pinhole, FOCAL, PP_CORE)
    assert bpy.ops.tltc.setup_overscan(margin=8) == {"FINISHED"}
    offset = np.array(cam.tltc.overscan_frame[2:])
    bpy.ops.tltc.export_stmap(filepath=str(tmp_path / "r.exr"), direction="REDISTORT")
    render = render_bottom_up(scene, tmp_path / "render.exr")
    plate = redistort(render, read_exr(tmp_path / "r.exr"))
    assert plate.shape[:2] == (H, W)
    assert plate[..., 3].min() > 0.99  # every plate pixel has render data (the plane renders at alpha 0.9956)
    # Each dot as rendered lands where core.Distortion puts it. Workbench's spheres sit up to 0.09 px
    # off Blender's projection of their centres, and a hard-edged disc 3 px across moves by up to
    # 0.06 px through a bilinear resample (4.2's render): the render's own noise, not the lens's.
    rendered = green_centroids(render, pinhole + offset) - offset
    want = lens.distort(rendered, FOCAL, PP_CORE)
    err = np.hypot(*(green_centroids(plate, want) - want).T)
    assert err.max() < 0.08, err
    assert np.abs(rendered - pinhole).max() < 0.15  # the overscan render sees the plate's pinhole
    # Without the render's noise: Blender's own projection of the dots' centres into the overscan
    # render, and where the map (sampled bilinearly) sends the plate pixels core.Distortion puts them
    # at, agree to 0.01 px.
    seen = render_pixels(scene, cam, world)  # the overscan render's pixels, Blender's projection
    exact = lens.distort(pinhole, FOCAL, PP_CORE)  # on the plate
    rmap = read_exr(tmp_path / "r.exr")
    fw, fh = cam.tltc.overscan_frame[:2]
    uv = redistort(rmap[..., :2], np.stack([exact[:, 0] / W, 1.0 - exact[:, 1] / H], axis=-1)[None])[0]
    there = np.column_stack([uv[:, 0] * fw, (1.0 - uv[:, 1]) * fh])
    off = np.abs(there - seen).max()
    print(f"Blender {bpy.app.version_string} {model}: the map against the overscan projection, {off:.4f} px")
    assert off < 0.01, off
    # without the overscan the same lens leaves the plate's corners empty
    assert bpy.ops.tltc.setup_overscan(clear=True) == {"FINISHED"}
    bpy.ops.tltc.export_stmap(filepath=str(tmp_path / "r0.exr"), direction="REDISTORT")
    bare = redistort(render_bottom_up(scene, tmp_path / "render0.exr"), read_exr(tmp_path / "r0.exr"))
    if model != "NUKE" and model != "DIVISION":  # these two pull the plate's border in: nothing is missing
        assert bare[..., 3].min() < 0.5



def checker_scene(scene, cam, square=0.3, n=(26, 18), depth=5.0):
    """A flat black-and-white checkerboard facing the camera at `depth`, larger than the overscan view
    (Workbench, flat, one mesh with two materials). Returns its inner corners' world positions."""
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.light = "FLAT"
    scene.display.shading.color_type = "MATERIAL"
    scene.display.render_aa = "32"
    scene.view_settings.view_transform = "Standard"
    to_world = np.array(cam.matrix_world) @ np.diag([1.0, -1.0, -1.0, 1.0])  # core's camera frame to the world
    nx, ny = n
    xs = (np.arange(nx + 1) - nx / 2) * square
    ys = (np.arange(ny + 1) - ny / 2) * square
    grid = np.array([(x, y, depth) for y in ys for x in xs])
    world = (to_world @ np.column_stack([grid, np.ones(len(grid))]).T).T[:, :3]
    faces = [(j * (nx + 1) + i, j * (nx + 1) + i + 1, (j + 1) * (nx + 1) + i + 1, (j + 1) * (nx + 1) + i)
             for j in range(ny) for i in range(nx)]  # fmt: skip
    mesh = bpy.data.meshes.new("Board")
    mesh.from_pydata([tuple(p) for p in world], [], faces)
    for colour in ((0.0, 0.0, 0.0, 1.0), (1.0, 1.0, 1.0, 1.0)):
        material = bpy.data.materials.new("Board")
        material.diffuse_color = colour
        mesh.materials.append(material)
    mesh.polygons.foreach_set("material_index", [(i + j) % 2 for j in range(ny) for i in range(nx)])
    board = bpy.data.objects.new("Board", mesh)
    scene.collection.objects.link(board)
    bpy.context.view_layer.update()
    inner = [j * (nx + 1) + i for j in range(1, ny) for i in range(1, nx)]
    return world[inner]


def saddle_points(image, guesses, half=5, rounds=8):
    """Checkerboard corners to a fraction of a pixel: where the image's gradients in a window are
    orthogonal to the rays from the corner (Sum g g^T (p - q) = 0, the condition OpenCV's cornerSubPix
    solves), from each guess (core pixels, y down; pixel centres at +0.5), Gaussian-weighted."""
    kernel = np.exp(-0.5 * (np.arange(-3, 4) / 1.0) ** 2)  # smoothed first: a resampled edge's aliasing averages out
    kernel /= kernel.sum()
    image = np.apply_along_axis(np.convolve, 0, np.apply_along_axis(np.convolve, 1, image, kernel, "same"), kernel,
                                "same")  # fmt: skip
    gy, gx = np.gradient(image)
    out = []
    for q in np.asarray(guesses, dtype=float):
        for _ in range(rounds):
            ci, cj = int(np.floor(q[0])), int(np.floor(q[1]))
            j, i = np.mgrid[cj - half : cj + half + 1, ci - half : ci + half + 1]
            g = np.stack([gx[j, i], gy[j, i]], axis=-1).reshape(-1, 2)
            p = np.stack([i + 0.5, j + 0.5], axis=-1).reshape(-1, 2)
            w = np.exp(-((p - q) ** 2).sum(axis=1) / (2.0 * (0.6 * half) ** 2))
            A = np.einsum("k,ki,kj->ij", w, g, g)
            b = np.einsum("k,ki,kj,kj->i", w, g, g, p)
            q = np.linalg.solve(A, b)
        out.append(q)
    return np.array(out)


@pytest.mark.parametrize("model", list(LENSES))
def test_a_rendered_checkerboard_redistorted_has_its_corners_where_the_lens_puts_them(scene, tmp_path, model):
    """The issue's truth test: a checkerboard rendered at the overscan size (8 px margin) and redistorted
    through the REDISTORT map covers every pixel of the plate, and each inner corner lands within
    0.05 px (rms) of where core.Distortion puts it as rendered."""
    cam = matching_camera(scene, make_clip(tmp_path, model))
    corners = checker_scene(scene, cam)
    lens = core_lens(model)
    assert bpy.ops.tltc.setup_overscan(margin=8) == {"FINISHED"}
    offset = np.array(cam.tltc.overscan_frame[2:], dtype=float)
    seen = render_pixels(scene, cam, corners)  # Blender's own projection into the overscan render
    bpy.ops.tltc.export_stmap(filepath=str(tmp_path / "r.exr"), direction="REDISTORT")
    render = render_bottom_up(scene, tmp_path / "board.exr")
    plate = redistort(render, read_exr(tmp_path / "r.exr"))
    assert plate[..., 3].min() > 0.99  # no pixel without render data anywhere on the plate
    # The corners as rendered: Workbench puts them up to 0.16 px off Blender's projection of the board
    # (a bias of about (0.05, -0.11) px, the renderer's own, measured here too); where core.Distortion
    # puts those rendered corners is where the redistorted plate must have them.
    fw, fh = cam.tltc.overscan_frame[:2]
    seen = seen[(seen[:, 0] > 8) & (seen[:, 0] < fw - 8) & (seen[:, 1] > 8) & (seen[:, 1] < fh - 8)]
    rendered = saddle_points(render[::-1, :, :3].mean(axis=2), seen)
    bias = rendered - seen
    assert np.abs(bias).max() < 0.25, np.abs(bias).max()  # the render sees the board where Blender projects it
    want = lens.distort(rendered - offset, FOCAL, PP_CORE)
    inside = (want[:, 0] > 8) & (want[:, 0] < W - 8) & (want[:, 1] > 8) & (want[:, 1] < H - 8)
    assert inside.sum() >= 40
    found = saddle_points(plate[::-1, :, :3].mean(axis=2), want[inside])  # rows from the top: core's pixels
    err = np.hypot(*(found - want[inside]).T)
    print(f"Blender {bpy.app.version_string} {model}: {inside.sum()} corners, worst {err.max():.3f} px, "
          f"rms {np.sqrt(np.mean(err ** 2)):.3f} px (the render's own bias {np.abs(bias).max():.3f} px)")
    # rms within the 0.05 px; the worst corner (0.03-0.07 px measured, 4.2 and 5.0) is the corner
    # detector's on a board the lens bends (the map itself: 0.0004 px, the test above)
    assert np.sqrt(np.mean(err**2)) < 0.05 and err.max() < 0.1, err.max()


@pytest.mark.parametrize("model", ["POLYNOMIAL", "BROWN"])
def test_composite_over_the_plate_redistorts_the_overscan_render(scene, tmp_path, model):
    """setup_compositing with overscan: Map UV through the REDISTORT map, over the clip. Its output
    is the plate's size, which the compositor centres in the larger render frame."""
    cam = matching_camera(scene, make_clip(tmp_path, model))
    world = object_scene(scene, cam)
    bpy.data.objects["Plane"].hide_render = True  # the plate shows where nothing is rendered
    pinhole = render_pixels(scene, cam, world)
    assert bpy.ops.tltc.setup_overscan(margin=8) == {"FINISHED"}
    offset = np.array(cam.tltc.overscan_frame[2:])
    fw, fh = cam.tltc.overscan_frame[:2]
    scene.render.use_compositing = False
    render = render_bottom_up(scene, tmp_path / "render.exr")
    rendered = green_centroids(render, pinhole + offset) - offset
    want = core_lens(model).distort(rendered, FOCAL, PP_CORE)
    assert bpy.ops.tltc.setup_compositing() == {"FINISHED"}
    out = render_bottom_up(scene, tmp_path / "composite.exr")
    assert out.shape[:2] == (fh, fw)
    top_down = out[::-1]
    rows, cols = np.nonzero(top_down[..., 0] > 0.25)  # the plate (red 0.5), centred by the compositor
    corner = np.array([cols.min(), rows.min()])
    assert (cols.max() - cols.min() + 1, rows.max() - rows.min() + 1) == (W, H)
    assert np.abs(corner - np.array([fw - W, fh - H]) / 2.0).max() <= 0.5  # centred, rounded either way
    plate = top_down[corner[1] : corner[1] + H, corner[0] : corner[0] + W][::-1]
    assert np.abs(plate[..., 0] - 0.5).min() < 1e-3  # the plate (red 0.5) under the render
    err = np.hypot(*(green_centroids(plate, want) - want).T)
    print(bpy.app.version, "composite err", err.max(), np.median(err))
    assert err.max() < 0.08, err  # the rendered dots' own noise (0.06 px on 4.2), as without the compositor
    # Pixel by pixel, the composite is the render through the exported map (a bilinear sample written
    # here) over the plate: Map UV's Bilinear on 5.0, four Nearest ones mixed on 4.x (versions.py 7).
    bpy.ops.tltc.export_stmap(filepath=str(tmp_path / "r.exr"), direction="REDISTORT")
    fg = redistort(render, read_exr(tmp_path / "r.exr"))
    expected = fg + (1.0 - fg[..., 3:4]) * np.array([0.5, 0.0, 0.0, 1.0])
    diff = np.abs(plate - expected).max()
    print(bpy.app.version, "composite against the map", diff)
    assert diff < 2e-3, diff


# --- undistorted plates ----------------------------------------------------------------------------

PINHOLE_DOTS = np.array([[x, y] for x in np.linspace(22.0, W - 22.0, 7) for y in np.linspace(20.0, H - 20.0, 5)])


def dot_sequence(folder, model, frames=3, first=101):
    """An image sequence plate_0101.exr, ... of Gaussian dots where the clip's lens puts PINHOLE_DOTS
    (moved by a pixel more on each frame), as a clip with that lens."""
    from scenes import dot_image

    lens = core_lens(model)
    for k in range(frames):
        seen = lens.distort(PINHOLE_DOTS + [k, 0.5 * k], FOCAL, PP_CORE)
        rgba = np.ones((H, W, 4), np.float32)
        rgba[..., :3] = dot_image(seen, (W, H), 1.4)[::-1, :, None]
        image = bpy.data.images.new("dots", W, H, float_buffer=True)
        image.colorspace_settings.name = "Non-Color"  # saved as it is (4.2 encodes a colour image's floats)
        image.pixels.foreach_set(rgba.ravel())
        image.filepath_raw = os.path.join(str(folder), f"plate_{first + k:04d}.exr")
        image.file_format = "OPEN_EXR"
        image.save()
        bpy.data.images.remove(image)
    clip = bpy.data.movieclips.load(os.path.join(str(folder), f"plate_{first:04d}.exr"))
    assert clip.source == "SEQUENCE" and clip.frame_duration == frames
    tc = clip.tracking.camera
    tc.units = "PIXELS"
    tc.focal_length_pixels = FOCAL
    tc.principal_point_pixels = module("bridge").core_principal_point_to_clip(PP_CORE, clip.size)
    tc.distortion_model = model
    for n, v in LENSES[model].items():
        setattr(tc, n, v)
    return clip


def dots_found(path, want):
    from scenes import dot_centroid

    img = read_exr(path)[::-1, :, 0].astype(float)  # top-down
    return np.array([dot_centroid(img, g, 3, 5) for g in want])


@pytest.mark.parametrize("overscan", [0, 8])
@pytest.mark.parametrize("model", list(LENSES))
def test_an_undistorted_plate_puts_every_dot_where_the_pinhole_does(scene, tmp_path, model, overscan):
    (tmp_path / "plate").mkdir()
    (tmp_path / "out").mkdir()
    cam = matching_camera(scene, dot_sequence(tmp_path / "plate", model))
    scene.frame_start, scene.frame_end = 1, 3
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    offset = np.zeros(2)
    size = (W, H)
    if overscan:
        bpy.ops.tltc.setup_overscan(margin=overscan)
        offset, size = np.array(cam.tltc.overscan_frame[2:]), tuple(cam.tltc.overscan_frame[:2])
    before = (len(bpy.data.scenes), len(bpy.data.images), len(bpy.data.node_groups), scene.frame_current)
    assert bpy.ops.tltc.export_undistorted(directory=str(tmp_path / "out"), frame_start=1, frame_end=3) == {"FINISHED"}
    assert (len(bpy.data.scenes), len(bpy.data.images), len(bpy.data.node_groups), scene.frame_current) == before
    names = sorted(os.listdir(tmp_path / "out"))
    assert names == ["plate_undistorted_0101.exr", "plate_undistorted_0102.exr", "plate_undistorted_0103.exr"]
    for k, name in enumerate(names):
        want = PINHOLE_DOTS + [k, 0.5 * k] + offset
        assert read_exr(tmp_path / "out" / name).shape[:2] == (size[1], size[0])
        err = np.hypot(*(dots_found(tmp_path / "out" / name, want) - want).T)
        assert err.max() < 0.1, (name, err.max())


def test_undistorted_frames_follow_the_scenes_format_and_refusals_write_nothing(scene, tmp_path):
    (tmp_path / "plate").mkdir()
    (tmp_path / "out").mkdir()
    matching_camera(scene, dot_sequence(tmp_path / "plate", "POLYNOMIAL", frames=2))
    scene.render.image_settings.file_format = "PNG"
    assert bpy.ops.tltc.export_undistorted(directory=str(tmp_path / "out"), frame_start=2, frame_end=2) == {"FINISHED"}
    assert os.listdir(tmp_path / "out") == ["plate_undistorted_0102.png"]
    with pytest.raises(RuntimeError, match="choose frames within them"):
        bpy.ops.tltc.export_undistorted(directory=str(tmp_path / "out"), frame_start=1, frame_end=5)
    with pytest.raises(RuntimeError, match="choose frames within them"):  # refused: no new folder left behind
        bpy.ops.tltc.export_undistorted(directory=str(tmp_path / "refused"), frame_start=1, frame_end=5)
    assert not (tmp_path / "refused").exists()
    with pytest.raises(RuntimeError, match="does not exist"):
        bpy.ops.tltc.export_undistorted(directory=str(tmp_path / "nowhere" / "deeper"), frame_start=1, frame_end=1)
    assert os.listdir(tmp_path / "out") == ["plate_undistorted_0102.png"] and len(bpy.data.scenes) == 1
    # a new folder in one that exists is made, as a file browser makes it
    assert bpy.ops.tltc.export_undistorted(directory=str(tmp_path / "new"), frame_start=2, frame_end=2) == {"FINISHED"}
    assert os.listdir(tmp_path / "new") == ["plate_undistorted_0102.png"]
    # a folder that takes nothing though os.access says it may (/proc, as root): a sentence, not a traceback
    if os.access("/proc", os.W_OK):
        with pytest.raises(RuntimeError) as raised:
            bpy.ops.tltc.export_undistorted(directory="/proc", frame_start=2, frame_end=2)
        assert "could not be written" in str(raised.value) and "Traceback" not in str(raised.value)
        assert len(bpy.data.scenes) == 1
    # '//' is the .blend file's folder: refused in a file not saved yet, with what to do
    with pytest.raises(RuntimeError, match="not saved yet: save the file first"):
        bpy.ops.tltc.export_undistorted(directory="//frames/", frame_start=2, frame_end=2)


def test_a_movie_clip_frame_is_named_by_its_number(scene, tmp_path):
    clip = make_clip(tmp_path, name="shot")
    assert addon("lens_export").undistorted_name(clip, 12, ".png") == "shot_undistorted_0012.png"


class Recorder:
    """A layout that records the operators a panel function draws, with what they set."""

    def __init__(self, log=None):
        self.log = [] if log is None else log
        self.enabled = True

    def row(self, **_):
        return Recorder(self.log)

    column = row

    def label(self, text="", **_):
        self.log.append(("label", text))

    def operator(self, idname, text="", **_):
        props = type("Props", (), {})()
        self.log.append((idname, text, props))
        return props


def test_the_panel_has_a_lens_export_row_with_the_three(scene, tmp_path):
    cam = matching_camera(scene, make_clip(tmp_path))
    panel = addon("panel")
    layout = Recorder()
    panel._draw_lens_export(layout, cam.tltc)
    ops = [(e[0], e[1], vars(e[2])) for e in layout.log if e[0] != "label"]
    assert ("label", "Lens Export") in layout.log
    assert ops == [("tltc.export_stmap", "STMap Undistort", {"direction": "UNDISTORT"}),
                   ("tltc.export_stmap", "STMap Redistort", {"direction": "REDISTORT"}),
                   ("tltc.setup_overscan", "Set Up Overscan", {}),
                   ("tltc.export_undistorted", "Undistorted Plate", {})]  # fmt: skip
    bpy.ops.tltc.setup_overscan(margin=8)
    layout = Recorder()
    panel._draw_lens_export(layout, cam.tltc)
    clear = [e for e in layout.log if e[0] == "tltc.setup_overscan"][0]
    assert clear[1].startswith("Overscan 8 px (") and vars(clear[2]) == {"clear": True}


# --- truth: Blender's Movie Distortion node as the reference ------------------------------------------


@pytest.mark.parametrize("aspect", [1.0, 1.25])
@pytest.mark.parametrize("direction", ["UNDISTORT", "REDISTORT"])
@pytest.mark.parametrize("model", list(LENSES))
def test_the_stmap_agrees_with_movie_distortion(installed, model, direction, aspect):
    """Dots rendered through Movie Distortion (Undistort for UNDISTORT, Distort for REDISTORT), and the
    same image resampled through the exported STMap (a bilinear sample written here): the centroids
    agree to 0.1 px (after the node's own whole-pixel shift from 4.4), and the STMap's land where
    core.Distortion puts them, with no shift. With a pixel aspect of 1.25 the node follows libmv on
    4.2 only; the STMap does everywhere."""
    import test_distortion_compositor as node_test

    from scenes import dot_centroid, dot_image

    nw, nh, focal, pp = node_test.W, node_test.H, node_test.FOCAL, node_test.PP_CORE
    values = dict(node_test.LENSES[model], pixel_aspect=aspect)
    node_mode = "UNDISTORT" if direction == "UNDISTORT" else "DISTORT"
    points = node_test.dots()
    node_img = node_test.render_through_the_node(points, model, values, node_mode)  # top-down
    scene = bpy.context.scene
    clip = bpy.data.movieclips[0]
    camera_on(scene, clip)
    scene.render.resolution_x, scene.render.resolution_y = nw, nh
    path = os.path.join(os.path.dirname(clip.filepath), f"{direction}.exr")
    assert bpy.ops.tltc.export_stmap(filepath=path, direction=direction) == {"FINISHED"}
    source = dot_image(points, (nw, nh), node_test.SIGMA)[::-1, :, None]  # rows from the bottom
    mapped = redistort(source, read_exr(path))[::-1, :, 0]  # top-down
    lens = Distortion(model, tuple(node_test.LENSES[model][n] for n in node_test.ORDER[model]), (nw, nh))
    predicted = (lens.undistort if direction == "UNDISTORT" else lens.distort)(points, focal, pp, aspect)
    inside = np.all((predicted > 16.0) & (predicted < np.array([nw, nh]) - 16.0), axis=1)
    assert inside.sum() >= 20
    ours = np.array([dot_centroid(mapped, p, search=8, radius=6) for p in predicted[inside]])
    assert np.abs(ours - predicted[inside]).max() < 0.05  # libmv's formulas, no shift
    theirs = np.array([dot_centroid(node_img, p, search=8, radius=6) for p in predicted[inside]])
    step = addon("versions").DISTORTION_NODE_STEP
    shift = np.round((theirs - ours).mean(axis=0) / step) * step if step else np.zeros(2)
    off = np.abs(theirs - shift - ours).max()
    print(f"Blender {bpy.app.version_string} {model} {direction} aspect {aspect}: node shift {shift}, {off:.3f} px")
    if aspect != 1.0 and not addon("versions").DISTORTION_NODE_PIXEL_ASPECT:
        assert off > 0.25  # 4.5 and 5.x's node is off with non-square pixels (versions.py, 5.)
    else:
        assert off < 0.1


def test_a_run_stopped_midway_keeps_the_frames_written_and_leaves_nothing_else(scene, tmp_path):
    """What Esc does in the modal operator (which needs a window): finish() after some step()s."""
    (tmp_path / "plate").mkdir()
    (tmp_path / "out").mkdir()
    matching_camera(scene, dot_sequence(tmp_path / "plate", "BROWN", frames=3))
    scene.render.image_settings.file_format = "OPEN_EXR"
    before = (set(bpy.data.scenes), set(bpy.data.images), set(bpy.data.node_groups))
    run = addon("lens_export").UndistortRun.prepare(scene, str(tmp_path / "out"), 1, 3)
    assert run.step() and not run.done
    folder = run.folder
    run.finish()
    run.finish()  # a second finish (Blender's cancel after Esc) does nothing
    assert os.listdir(tmp_path / "out") == ["plate_undistorted_0101.exr"] and len(run.written) == 1
    assert (set(bpy.data.scenes), set(bpy.data.images), set(bpy.data.node_groups)) == before
    assert not os.path.exists(folder)


def test_a_stale_overscan_is_refused_before_anything_is_written(scene, tmp_path):
    cam = matching_camera(scene, make_clip(tmp_path))
    assert bpy.ops.tltc.setup_overscan(margin=8) == {"FINISHED"}
    cam.tltc.clip.tracking.camera.k1 = -0.2  # a stronger lens needs a larger frame
    with pytest.raises(RuntimeError, match="changed since the overscan was set up"):
        bpy.ops.tltc.export_stmap(filepath=str(tmp_path / "r.exr"), direction="REDISTORT")
    groups = set(bpy.data.node_groups)
    with pytest.raises(RuntimeError, match="changed since the overscan was set up"):
        bpy.ops.tltc.setup_compositing()
    assert set(bpy.data.node_groups) == groups and not (tmp_path / "r.exr").exists()
    assert bpy.ops.tltc.setup_overscan(margin=8) == {"FINISHED"}  # again, from the plate's values
    scene.render.resolution_x += 10
    with pytest.raises(RuntimeError, match="not the overscan's"):
        bpy.ops.tltc.export_stmap(filepath=str(tmp_path / "r.exr"), direction="UNDISTORT")


def test_map_uv_samples_as_versions_says(scene, tmp_path):
    """versions.py 7: Map UV samples an STMap with pixel centres at +0.5 and takes its blue as alpha;
    bilinear and exact on 5.0+, filtered (NEAREST or ANISOTROPIC only) on 4.x."""
    versions = addon("versions")
    sw, sh, mw, mh = 64, 48, 40, 30
    j, i = np.mgrid[0:sh, 0:sw]
    src = np.stack([i, j, np.zeros_like(i), np.ones_like(i)], axis=-1).astype(np.float32)  # red = column
    jj, ii = np.mgrid[0:mh, 0:mw]
    u = 8.3 + (ii + 0.5) * 1.13 + 0.004 * (ii - 20.0) ** 2 + 0.05 * jj  # a smooth map, in source pixels
    v = 6.1 + (jj + 0.5) * 1.07 + 0.003 * (jj - 15.0) ** 2 - 0.04 * ii
    results = {}
    for blue in (1.0, 0.0):
        bpy.ops.wm.read_homefile(use_empty=True)
        s = bpy.context.scene
        m = np.stack([u / sw, v / sh, np.full_like(u, blue), np.ones_like(u)], axis=-1).astype(np.float32)
        images = []
        for name, arr in (("src", src), ("map", m)):
            im = bpy.data.images.new(name, arr.shape[1], arr.shape[0], float_buffer=True, alpha=True)
            im.colorspace_settings.name = "Non-Color"
            im.pixels.foreach_set(arr.ravel())
            im.update()
            images.append(im)
        s.render.resolution_x, s.render.resolution_y, s.render.resolution_percentage = mw, mh, 100
        s.render.engine = "BLENDER_WORKBENCH"
        if versions.COMPOSITOR_GROUP:
            tree = bpy.data.node_groups.new("c", "CompositorNodeTree")
            versions.set_compositor(s, tree)
        else:
            tree = versions.scene_tree(s)
            tree.nodes.clear()
        out = versions.output_node(tree)
        a, b = tree.nodes.new("CompositorNodeImage"), tree.nodes.new("CompositorNodeImage")
        a.image, b.image = images
        remap = tree.nodes.new("CompositorNodeMapUV")
        versions.set_map_uv_sampling(remap)
        tree.links.new(a.outputs["Image"], remap.inputs["Image"])
        tree.links.new(b.outputs["Image"], remap.inputs["UV"])
        tree.links.new(remap.outputs["Image"], out.inputs[0])
        results[blue] = render_bottom_up(s, tmp_path / f"mapuv{blue}.exr")
    assert np.abs(results[0.0]).max() == 0.0  # blue 0: nothing sampled
    err = np.abs(results[1.0][..., 0] - (u - 0.5)).max()  # column i's centre at i + 0.5
    print(f"Blender {bpy.app.version_string}: Map UV {err:.3f} px off a bilinear sample")
    if versions.MAP_UV_INTERPOLATION_SOCKET:
        assert err < 1e-3
    else:
        assert 0.05 < err < 0.3
