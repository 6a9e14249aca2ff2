"""Lens distortion in the add-on: a camera whose Clip has a lens is solved through that lens (pin
targets are positions on the plate as it is, distorted), its solved coefficients and its agreement
with the Blender camera (focal length in pixels, principal point) are written into the clip's
tracking camera in the same step as the camera, and taken back with it; the drag, the panel's
preview and animation runs take the same set-up."""

import math

import bpy
import numpy as np
import pytest

from scenes import add_camera, add_mesh, addon, aim, camera_state, nudge_camera

# Each of Blender's four models with a moderate lens (tens of pixels at the frame's corners).
LENSES = {
    "POLYNOMIAL": (-0.12, 0.04, 0.0),
    "DIVISION": (-0.10, 0.02),
    "NUKE": (-0.06, 0.01),
    "BROWN": (-0.10, 0.03, 0.0, 0.0, 0.002, -0.001),
}
LENS_MM = 35.0


def make_plate(path, size):
    """A one-frame clip of `size` (w, h) from a PNG written from a numpy image."""
    w, h = size
    img = bpy.data.images.new("Plate", w, h)
    px = np.zeros((h, w, 4), dtype=np.float32)
    px[..., 0] = np.linspace(0.0, 1.0, w)[None, :]
    px[::16, :, 1] = px[:, ::16, 1] = 1.0
    px[..., 3] = 1.0
    img.pixels.foreach_set(px.ravel())
    img.filepath_raw = str(path)
    img.file_format = "PNG"
    img.save()
    bpy.data.images.remove(img)
    clip = bpy.data.movieclips.load(str(path))
    assert tuple(clip.size) == (w, h)
    return clip


def set_lens(clip, model, values):
    tc = clip.tracking.camera
    tc.distortion_model = model
    for name, value in zip(addon("plate").coefficient_names(model), values, strict=True):
        setattr(tc, name, value)


def lens_values(clip):
    tc = clip.tracking.camera
    return tuple(getattr(tc, n) for n in addon("plate").coefficient_names(tc.distortion_model))


def clip_state(clip):
    tc = clip.tracking.camera
    names = ("sensor_width", "focal_length_pixels", "k1", "k2", "k3", "division_k1", "division_k2", "nuke_k1",
             "nuke_k2", "brown_k1", "brown_k2", "brown_k3", "brown_k4", "brown_p1", "brown_p2")  # fmt: skip
    return repr((tuple(getattr(tc, n) for n in names), tuple(tc.principal_point), tc.distortion_model))


def grid_points(scene, cam, nx=7, ny=5, seed=3):
    """World points that the camera sees spread over its whole frame (a pixel grid at 92% of the
    frame, at depths from 7 to 13), so the lens's radial terms and the focal length are told apart."""
    bridge = addon("bridge")
    intr = bridge.camera_data_to_intrinsics(scene.render, cam.data)
    rng = np.random.default_rng(seed)
    u, v = np.meshgrid(np.linspace(0.04, 0.96, nx) * intr.width, np.linspace(0.04, 0.96, ny) * intr.height)
    uv = np.stack([u.ravel(), v.ravel()], axis=1)
    depth = rng.uniform(7.0, 13.0, len(uv))
    cx, cy = intr.principal_point
    x_cv = np.stack([(uv[:, 0] - cx) / intr.focal * depth, (uv[:, 1] - cy) / (intr.focal * intr.aspect) * depth,
                     depth], axis=1)  # fmt: skip
    x_bl = x_cv * (1.0, -1.0, -1.0)
    M = np.array(cam.matrix_world)
    return x_bl @ M[:3, :3].T + M[:3, 3]


def plate_targets(scene, cam, world):
    """Where the camera, through its clip's lens, puts world points: camera-frame coordinates."""
    bridge, plate = addon("bridge"), addon("plate")
    intr = bridge.camera_data_to_intrinsics(scene.render, cam.data)
    camera = bridge.with_distortion(bridge.world_to_core(cam.matrix_world, intr), plate.distortion(scene, cam))
    return bridge.pixels_to_frame(intr, camera.project(world))


def lens_rig(scene, tmp_path, model, render=(1280, 720), clip_size=(640, 360)):
    """A camera with a Clip whose lens is `model`, pins on points over the whole frame with targets
    where the lens puts them; returns (camera, clip, points mesh, truth: (lens, world matrix))."""
    scene.render.resolution_x, scene.render.resolution_y = render
    clip = make_plate(tmp_path / "plate.png", clip_size)
    cam = add_camera(lens=LENS_MM)
    aim(cam, (7.0, -6.0, 4.0), roll=0.1)
    cam.tltc.clip = clip
    set_lens(clip, model, LENSES[model])
    world = grid_points(scene, cam)
    obj = add_mesh("Points", world)
    targets = plate_targets(scene, cam, world)
    for i, xy in enumerate(targets):
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex, pin.target = f"P{i}", obj, i, tuple(xy)
    truth = (cam.data.lens, np.array(cam.matrix_world))
    return cam, clip, obj, truth


def assert_clip_agrees(cam, clip):
    """The tracking camera agrees with the Blender camera in the clip's pixels (by hand: AUTO fit on
    the longer side, the sensor width across it, no shift: the clip's centre); its sensor width is
    the user's, left as a new clip has it."""
    w, h = clip.size
    tc = clip.tracking.camera
    assert cam.data.shift_x == 0.0 and cam.data.shift_y == 0.0 and cam.data.sensor_fit == "AUTO"
    assert tc.focal_length_pixels == pytest.approx(cam.data.lens / cam.data.sensor_width * max(w, h), rel=1e-6)
    assert tuple(tc.principal_point_pixels) == pytest.approx((w / 2.0, h / 2.0), abs=1e-3)
    assert tc.sensor_width == 35.0
    assert tc.focal_length == pytest.approx(tc.focal_length_pixels * 35.0 / w, rel=1e-5)  # in mm, on its sensor


def pin_errors(cam):
    return np.array([p.error for p in cam.tltc.pins])


@pytest.mark.parametrize("model", sorted(LENSES))
@pytest.mark.parametrize("solve_distortion", ["NONE", "K1_K2"])
def test_solve_camera_recovers_camera_and_lens(empty_scene, tmp_path, model, solve_distortion):
    scene = empty_scene
    cam, clip, obj, (lens, world) = lens_rig(scene, tmp_path, model)
    true_lens = lens_values(clip)
    cam.tltc.solve_distortion = solve_distortion
    cam.tltc.robust = False
    nudge_camera(cam, degrees=3.0, move=0.3, lens_factor=1.2)  # 20% off in focal length
    if solve_distortion != "NONE":
        set_lens(clip, model, [v * 0.8 if k < 2 else v for k, v in enumerate(true_lens)])
    clip.tracking.camera.focal_length_pixels = 100.0  # disagreeing: the solve puts it right
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok and outcome.level == "INFO", outcome.message
    assert cam.data.lens == pytest.approx(lens, rel=1e-4)
    assert np.abs(np.array(cam.matrix_world) - world).max() < 1e-4
    assert lens_values(clip) == pytest.approx(true_lens, rel=1e-3, abs=1e-6)
    assert pin_errors(cam).max() < 1e-2 and cam.tltc.last_rms < 1e-2
    assert_clip_agrees(cam, clip)
    solved_sigma = tuple(cam.tltc.last_sigma_distortion)
    assert (min(solved_sigma) >= 0.0) if solve_distortion == "K1_K2" else solved_sigma == (-1.0, -1.0)


def test_lens_shift_and_k1_together_and_the_clip_follows_the_principal_point(empty_scene, tmp_path):
    """An off-centre principal point (lens shift) is the lens's centre: solved with k1, and written
    into the clip camera (by hand, as BKE_tracking_camera_shift_get has it under horizontal fit:
    shift_x = (w/2 - cx) / w, shift_y = (h/2 - cy_up) / w)."""
    scene = empty_scene
    scene.render.resolution_x, scene.render.resolution_y = 1280, 720
    clip = make_plate(tmp_path / "plate.png", (640, 360))
    cam = add_camera(lens=LENS_MM)
    aim(cam, (7.0, -6.0, 4.0), roll=0.1)
    cam.data.shift_x, cam.data.shift_y = 0.04, -0.03
    bpy.context.view_layer.update()
    cam.tltc.clip = clip
    set_lens(clip, "BROWN", LENSES["BROWN"])
    world = grid_points(scene, cam)
    obj = add_mesh("Points", world)
    for i, xy in enumerate(plate_targets(scene, cam, world)):
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex, pin.target = f"P{i}", obj, i, tuple(xy)
    truth = np.array(cam.matrix_world)
    cam.data.shift_x = cam.data.shift_y = 0.0
    set_lens(clip, "BROWN", [v * 0.8 if k == 0 else v for k, v in enumerate(LENSES["BROWN"])])
    cam.tltc.solve_shift, cam.tltc.solve_distortion, cam.tltc.robust = True, "K1", False
    nudge_camera(cam, degrees=1.0, move=0.1, lens_factor=1.1)
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok and outcome.level == "INFO", outcome.message
    assert (cam.data.shift_x, cam.data.shift_y) == pytest.approx((0.04, -0.03), abs=1e-5)
    assert cam.data.lens == pytest.approx(LENS_MM, rel=1e-4) and np.abs(np.array(cam.matrix_world) - truth).max() < 1e-4
    assert lens_values(clip)[0] == pytest.approx(LENSES["BROWN"][0], rel=1e-3)
    pp = tuple(clip.tracking.camera.principal_point_pixels)
    assert pp == pytest.approx((320.0 - cam.data.shift_x * 640.0, 180.0 - cam.data.shift_y * 640.0), abs=1e-3)


def test_a_4_3_clip_on_a_16_9_render(empty_scene, tmp_path):
    """The clip keeps its width and loses the top and bottom (clip_to_frame's mapping): the lens acts
    in the clip's own pixels, and the clip camera agrees in them."""
    scene = empty_scene
    cam, clip, obj, (lens, world) = lens_rig(scene, tmp_path, "NUKE", render=(1280, 720), clip_size=(640, 480))
    cam.tltc.solve_distortion, cam.tltc.robust = "K1_K2", False
    true_lens = lens_values(clip)
    set_lens(clip, "NUKE", [0.8 * v for v in true_lens])
    nudge_camera(cam, degrees=2.0, move=0.2, lens_factor=1.2)
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok and outcome.level == "INFO", outcome.message
    assert cam.data.lens == pytest.approx(lens, rel=1e-4)
    assert lens_values(clip) == pytest.approx(true_lens, rel=1e-3)
    assert_clip_agrees(cam, clip)


def test_an_orthographic_camera_with_a_clip_without_a_lens_solves_as_today(empty_scene, tmp_path):
    scene = empty_scene
    cam, clip, obj, _ = lens_rig(scene, tmp_path, "POLYNOMIAL")
    set_lens(clip, "POLYNOMIAL", (0.0, 0.0, 0.0))
    cam.data.type, cam.data.ortho_scale = "ORTHO", 9.0
    bpy.context.view_layer.update()
    for pin, xy in zip(cam.tltc.pins, plate_targets(scene, cam, grid_points(scene, cam)), strict=True):
        pin.target = tuple(xy)
    setup = addon("solve_setup").build(bpy.context, keyframe=False)
    assert setup.distortion is None and "distortion" not in setup.solved.lock


def test_priors_and_the_lens_together(empty_scene, tmp_path):
    """A focal prior at the true lens and a level horizon do not stop k1 being solved through the lens."""
    scene = empty_scene
    cam, clip, obj, (lens, world) = lens_rig(scene, tmp_path, "DIVISION")
    cam.tltc.solve_distortion, cam.tltc.robust = "K1", False
    cam.tltc.use_focal_prior, cam.tltc.focal_prior, cam.tltc.focal_prior_sigma = True, LENS_MM, 1.0
    true_k1 = lens_values(clip)[0]
    set_lens(clip, "DIVISION", (0.8 * true_k1, LENSES["DIVISION"][1]))
    nudge_camera(cam, degrees=2.0, move=0.2, lens_factor=1.2)
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok, outcome.message
    assert cam.data.lens == pytest.approx(lens, rel=1e-4) and lens_values(clip)[0] == pytest.approx(true_k1, rel=1e-3)


def test_without_the_lens_the_same_pins_miss(empty_scene, tmp_path):
    """The plate is bent: the same pins solved as a pinhole (no Clip) fit far worse."""
    scene = empty_scene
    cam, clip, obj, _ = lens_rig(scene, tmp_path, "POLYNOMIAL")
    cam.tltc.robust = False
    cam.tltc.clip = None
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert cam.tltc.last_rms > 1.0, outcome.message


@pytest.mark.parametrize("model", ["POLYNOMIAL", "NUKE"])
def test_a_portrait_clip_agrees(empty_scene, tmp_path, model):
    scene = empty_scene
    cam, clip, obj, (lens, world) = lens_rig(scene, tmp_path, model, render=(720, 1280), clip_size=(360, 640))
    cam.tltc.solve_distortion, cam.tltc.robust = "K1", False
    true_lens = lens_values(clip)
    nudge_camera(cam, degrees=2.0, move=0.2, lens_factor=1.2)
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok and outcome.level == "INFO", outcome.message
    assert cam.data.lens == pytest.approx(lens, rel=1e-4)
    assert lens_values(clip)[0] == pytest.approx(true_lens[0], rel=1e-3)
    assert_clip_agrees(cam, clip)


def test_the_lens_is_measured_as_written(empty_scene, tmp_path):
    """Pin errors after a solve are measured through the camera and the clip as written into
    Blender: nudge one target by 2 px and its error says 2 px."""
    scene = empty_scene
    cam, clip, obj, _ = lens_rig(scene, tmp_path, "BROWN")
    cam.tltc.robust = False
    cam.tltc.solve_focal = cam.tltc.solve_location = False  # the rotation alone cannot meet a moved pin
    pin = cam.tltc.pins[0]
    pin.target = (pin.target[0] + 2.0 / 1280.0, pin.target[1])
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok, outcome.message
    xy = plate_targets(scene, cam, np.array([pin_world(obj, i) for i in range(len(cam.tltc.pins))]))
    gaps = np.hypot(*((xy - np.array([p.target for p in cam.tltc.pins])) * (1280.0, 720.0)).T)
    assert gaps.max() > 0.5  # the moved pin is not met exactly...
    assert pin_errors(cam) == pytest.approx(gaps, abs=1e-3)  # ...and its error says by how much


def pin_world(obj, i):
    return np.array(obj.matrix_world @ obj.data.vertices[i].co)


def test_refused_or_failed_writes_leave_the_clip_as_it_was(empty_scene, tmp_path):
    scene = empty_scene
    cam, clip, obj, _ = lens_rig(scene, tmp_path, "POLYNOMIAL")
    cam.tltc.solve_distortion, cam.tltc.robust = "K1_K2", False
    set_lens(clip, "POLYNOMIAL", (-0.05, 0.0, 0.0))
    nudge_camera(cam)
    x = cam.matrix_world.translation.x
    limit = cam.constraints.new("LIMIT_LOCATION")  # binds only where the solved camera goes
    limit.use_min_x = limit.use_max_x = True
    limit.min_x, limit.max_x = x - 1e-3, x + 1e-3
    bpy.context.view_layer.update()
    before, before_clip = repr(camera_state(cam)), clip_state(clip)
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert not outcome.ok and outcome.code == "written_differs", outcome.message
    assert repr(camera_state(cam)) == before and clip_state(clip) == before_clip


def every_path_refuses(scene, cam, code):
    """Solve Camera, the panel's preview, the drag and Solve Animation refuse alike, camera and clip unchanged."""
    actions, drag, animation, refusals = (addon(n) for n in ("actions", "drag", "animation", "refusals"))
    clip = cam.tltc.clip
    before = repr(camera_state(cam)), clip_state(clip) if clip else None
    outcome = actions.solve_camera(bpy.context, keyframe=False)
    assert not outcome.ok and outcome.code == code, outcome.message
    assert actions.preview_warnings(bpy.context, cam) == [outcome.message]
    with pytest.raises(refusals.Refusal) as refused:
        drag.DragSession(bpy.context, cam.tltc.pins[0])
    assert (refused.value.code, refused.value.message) == (code, outcome.message)
    with pytest.raises(refusals.Refusal) as refused:
        addon("runs").prepare(bpy.context, frame_start=1, frame_end=3)
    assert (refused.value.code, refused.value.message) == (code, outcome.message)
    assert (repr(camera_state(cam)), clip_state(clip) if clip else None) == before
    return outcome.message


def test_refusals(empty_scene, tmp_path):
    scene = empty_scene
    cam, clip, obj, _ = lens_rig(scene, tmp_path, "DIVISION")
    cam.tltc.clip = None
    cam.tltc.solve_distortion = "K1"
    assert "Clip" in every_path_refuses(scene, cam, "distortion_without_clip")
    cam.tltc.clip = clip
    clip.tracking.camera.division_k1 = math.nan
    every_path_refuses(scene, cam, "distortion_not_finite")
    clip.tracking.camera.division_k1 = -0.1
    cam.data.type = "ORTHO"
    every_path_refuses(scene, cam, "distortion_orthographic")
    cam.data.type = "PERSP"
    # Solve Animation cannot solve one lens over the run yet: refused before its first frame.
    before, frame = repr(camera_state(cam)), scene.frame_current
    with pytest.raises(addon("refusals").Refusal) as refused:
        addon("runs").prepare(bpy.context, frame_start=1, frame_end=3)
    assert refused.value.code == "animation_distortion"
    with pytest.raises(RuntimeError, match="cannot solve lens distortion"):
        bpy.ops.tltc.solve_animation(frame_start=1, frame_end=3)
    assert repr(camera_state(cam)) == before and scene.frame_current == frame


def test_a_lens_that_folds_inside_the_frame_is_not_written(empty_scene, tmp_path):
    scene = empty_scene
    cam, clip, obj, _ = lens_rig(scene, tmp_path, "POLYNOMIAL")
    cam.tltc.solve_distortion = "K1"
    setup = addon("solve_setup").build(bpy.context, keyframe=False)
    folding = setup.start.replace(distortion=setup.distortion.with_values({"k1": -1.5}))  # turns back at r = 0.47
    with pytest.raises(addon("refusals").Refusal) as refused:
        addon("refusals").clip_values(cam, folding, setup.solved, setup.targets)
    assert refused.value.code == "distortion_folds" and "k1 -1.5" in refused.value.message
    fine = setup.start.replace(distortion=setup.distortion.with_values({"k1": -0.2}))
    assert addon("refusals").clip_values(cam, fine, setup.solved, setup.targets)["k1"] == -0.2


def test_robust_solve_through_the_lens_finds_the_outlier(empty_scene, tmp_path):
    scene = empty_scene
    cam, clip, obj, (lens, world) = lens_rig(scene, tmp_path, "DIVISION")
    cam.tltc.solve_distortion = "K1"
    assert cam.tltc.robust
    bad = cam.tltc.pins[7]
    bad.target = (bad.target[0] + 40.0 / 1280.0, bad.target[1])
    nudge_camera(cam, degrees=3.0, move=0.3, lens_factor=1.2)
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok and [p.name for p in cam.tltc.pins if p.is_outlier] == [bad.name], outcome.message
    assert cam.data.lens == pytest.approx(lens, rel=1e-4)
    assert lens_values(clip)[0] == pytest.approx(LENSES["DIVISION"][0], rel=1e-3)


def test_pins_added_with_a_lens_start_on_the_plate(empty_scene, tmp_path):
    """Add Pins puts each target where the lens puts the point, so adding pins never moves the camera."""
    scene = empty_scene
    cam, clip, obj, (lens, world) = lens_rig(scene, tmp_path, "BROWN")
    expected = np.array([p.target for p in cam.tltc.pins])
    cam.tltc.pins.clear()
    for v in obj.data.vertices:
        v.select = True
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    assert bpy.ops.tltc.pin_add() == {"FINISHED"}
    bpy.ops.object.mode_set(mode="OBJECT")
    targets = np.array([p.target for p in cam.tltc.pins])
    assert np.abs((targets - expected) * (1280, 720)).max() < 1e-3
    cam.tltc.robust = False
    assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}
    assert cam.data.lens == pytest.approx(lens, rel=1e-6) and np.abs(np.array(cam.matrix_world) - world).max() < 1e-5


def test_what_core_is_asked_to_solve(empty_scene, tmp_path):
    """Distortion None holds the clip's lens (lock "distortion"); K1 / K1 and K2 name the coefficients;
    without a Clip the options are today's."""
    scene = empty_scene
    cam, clip, obj, _ = lens_rig(scene, tmp_path, "NUKE")
    build = addon("solve_setup").build
    expected = {"NONE": ((), True), "K1": (("k1",), False), "K1_K2": (("k1", "k2"), False)}
    for setting, (names, locked) in expected.items():
        cam.tltc.solve_distortion = setting
        options = build(bpy.context, keyframe=False).solved.core_options()
        assert options.get("solve_distortion", ()) == names and ("distortion" in options["lock"]) == locked
    cam.tltc.clip, cam.tltc.solve_distortion = None, "NONE"
    setup = build(bpy.context, keyframe=False)
    assert setup.distortion is None and "distortion" not in setup.solved.lock
    assert "solve_distortion" not in setup.solved.core_options()


def test_undo_takes_back_camera_and_clip_in_one_step(empty_scene, tmp_path):
    scene = empty_scene
    cam, clip, obj, _ = lens_rig(scene, tmp_path, "POLYNOMIAL")
    cam.tltc.solve_distortion, cam.tltc.robust = "K1_K2", False
    set_lens(clip, "POLYNOMIAL", (-0.08, 0.02, 0.0))
    nudge_camera(cam)
    lens, k = cam.data.lens, lens_values(clip)
    assert "UNDO" in bpy.types.TLTC_OT_solve.bl_options
    bpy.ops.ed.undo_push(message="before the solve")
    assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}
    assert cam.data.lens != lens and lens_values(clip) != k
    bpy.ops.ed.undo_push(message="after the solve")
    bpy.ops.ed.undo()
    cam, clip = bpy.data.objects["Camera"], bpy.data.movieclips["plate.png"]
    assert cam.data.lens == lens and lens_values(clip) == k


def test_the_drag_takes_the_same_setup_and_draws_on_the_plate(empty_scene, tmp_path):
    scene = empty_scene
    cam, clip, obj, _ = lens_rig(scene, tmp_path, "POLYNOMIAL")
    cam.tltc.solve_distortion = "K1"
    set_lens(clip, "POLYNOMIAL", (-0.1, 0.04, 0.0))
    before, before_clip = repr(camera_state(cam)), clip_state(clip)
    drag, plate = addon("drag"), addon("plate")
    s = drag.DragSession(bpy.context, cam.tltc.pins[0])
    assert s.setup.solved.distortion == ("k1",) and "distortion" not in s.setup.solved.lock
    assert s.setup.distortion == plate.distortion(scene, cam) and not s.undistorted
    start = tuple(cam.tltc.pins[0].target)
    for k in range(1, 6):
        s.move_to((start[0] + 0.01 * k, start[1] - 0.005 * k))
    assert lens_values(clip)[0] != pytest.approx(-0.1)  # k1 follows the drag
    bpy.context.view_layer.update()
    errors = addon("actions").measure_written(s.setup, s.targets)
    assert errors[0] < 0.5  # under the mouse, the others holding as well as they can
    s.cancel()
    bpy.context.view_layer.update()
    assert repr(camera_state(cam)) == before and clip_state(clip) == before_clip
    # Undistorted background: the overlay is undistorted, and a point of it maps back onto the plate.
    bg = cam.data.background_images.new()
    bg.source, bg.clip = "MOVIE_CLIP", clip
    bg.clip_user.use_render_undistorted = True
    cam.data.show_background_images = True
    s = drag.DragSession(bpy.context, cam.tltc.pins[0])
    assert s.undistorted
    shown = s.to_display(start)
    assert np.hypot(*((np.array(shown) - start) * (1280, 720))) > 1.0  # the lens moves it
    assert s.from_display(shown) == pytest.approx(start, abs=1e-9)
    moved = s.from_display((shown[0] + 0.02, shown[1]))
    s.move_to(moved)
    assert tuple(cam.tltc.pins[0].target) == pytest.approx(moved, abs=1e-6)  # on the plate
    s.confirm(bpy.context, keyframe=False)
    assert cam.tltc.pins[0].error < 0.5  # measured from where it was dragged to, as written
    assert not math.isclose(lens_values(clip)[0], -0.1)


def test_overlay_marks_sit_on_the_plate(empty_scene, tmp_path):
    """The overlay's dots are where the lens puts the pins (on their targets after a solve), drawn
    undistorted when the background is."""
    scene = empty_scene
    cam, clip, obj, _ = lens_rig(scene, tmp_path, "NUKE")
    viewport, drag_state = addon("viewport"), addon("drag_state")
    rect = drag_state.FrameRect(0.0, 0.0, 1280.0, 720.0)
    shown = list(cam.tltc.pins)
    dots, rings, errors = viewport.pin_marks(scene, cam, bpy.context.evaluated_depsgraph_get(), rect, shown)
    assert max(errors) < 1e-2
    assert np.abs(np.array(dots) - np.array(rings)).max() < 1e-2
    bg = cam.data.background_images.new()
    bg.source, bg.clip = "MOVIE_CLIP", clip
    bg.clip_user.use_render_undistorted = True
    cam.data.show_background_images = True
    dots_u, rings_u, errors_u = viewport.pin_marks(scene, cam, bpy.context.evaluated_depsgraph_get(), rect, shown)
    assert errors_u == pytest.approx(errors, abs=1e-9)
    assert np.abs(np.array(dots_u) - np.array(rings_u)).max() < 1e-2
    assert np.abs(np.array(dots_u) - np.array(dots)).max() > 1.0  # drawn elsewhere: undistorted


def test_animation_undistorts_every_frame_and_follows_the_cameras_clip(empty_scene, tmp_path):
    """Tracks on the camera's Clip (no active clip in the scene) at the plate's distorted positions,
    three frames: each frame solves the camera that filmed it."""
    scene = empty_scene
    cam, clip, obj, (lens, world) = lens_rig(scene, tmp_path, "BROWN", clip_size=(1280, 720))
    assert scene.active_clip is None
    for pin in cam.tltc.pins:
        pin.track = pin.name
        track = clip.tracking.tracks.new(name=pin.name, frame=1)
        for f in (1, 2, 3):
            track.markers.insert_frame(f, co=tuple(pin.target))  # same shape as the render: same coordinates
        pin.target = (0.5, 0.5)  # ignored: the tracks are the targets
    nudge_camera(cam, degrees=2.0, move=0.2, lens_factor=1.1)
    outcome = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=3)
    assert outcome.ok and not outcome.failures, outcome.message
    for f in (1, 2, 3):
        scene.frame_set(f)
        assert cam.data.lens == pytest.approx(lens, rel=1e-4)
        assert np.abs(np.array(cam.matrix_world) - world).max() < 1e-4
    assert cam.tltc.last_rms < 1e-2
    assert_clip_agrees(cam, clip)


class Layout:
    """Records what a panel draws (headless Blender has no UI to draw into)."""

    def __init__(self, log=None, enabled=True):
        self.log, self.enabled, self.active = ([] if log is None else log), enabled, True

    def row(self, **_):
        return Layout(self.log, self.enabled)

    column = row

    def separator(self, **_):
        pass

    def label(self, **_):
        pass

    def prop(self, data, name, **_):
        self.log.append((name, self.enabled))


def test_panel_shows_clip_and_lens(empty_scene, tmp_path):
    scene = empty_scene
    cam, clip, obj, _ = lens_rig(scene, tmp_path, "BROWN")
    panel = addon("panel")
    layout = Layout()
    panel._draw_lens(layout, cam.tltc)
    shown = dict(layout.log)
    assert shown["clip"] and shown["solve_distortion"]  # editable
    names = addon("plate").coefficient_names("BROWN")
    assert not shown["distortion_model"] and all(n in shown and not shown[n] for n in names)  # read-only
    cam.tltc.clip = None
    layout = Layout()
    panel._draw_lens(layout, cam.tltc)
    assert [n for n, _ in layout.log] == ["clip", "solve_distortion"]
    # The panel's live preview takes the one set-up: its sentence is Solve Camera's.
    assert addon("actions").preview_warnings(bpy.context, cam) == []
    cam.tltc.solve_distortion = "K1"
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert addon("actions").preview_warnings(bpy.context, cam) == [outcome.message]
