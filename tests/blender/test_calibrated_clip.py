"""A calibrated clip is the truth about the lens: where the clip's tracking camera and the Blender
camera disagree on what a solve does not solve (the focal length in pixels, the principal point), the
camera takes the clip's values and the report says so; what is solved is written to both; the clip's
sensor width is left as the user set it. Checked with Blender's own projection after frame_set (the
clips here have no distortion, so a pinhole projection is the plate)."""

import bpy
import numpy as np
import pytest
from test_distortion_addon import grid_points, make_plate, plate_targets

from scenes import add_camera, add_mesh, addon, aim, camera_state, nudge_camera, pin_pixel_errors

SIZE = (1280, 720)
CALIBRATED = dict(focal_length_pixels=1300.0, principal_point_pixels=(652.0, 351.0), sensor_width=23.5)


def tracking(clip):
    tc = clip.tracking.camera
    return (tc.sensor_width, tc.focal_length_pixels, tuple(tc.principal_point_pixels), tc.k1)


def calibrated_rig(scene, tmp_path):
    """A camera whose Clip holds a calibration (a focal length of 1300 px, the principal point at
    (652, 351) in the clip's pixels, y up, on a 23.5 mm sensor), pins where the camera agreeing with
    it sees them; then the camera's lens (35 mm) and shift (0) disagree with it and it is pushed off
    its shot. Returns (camera, clip, the true world matrix, the true lens and shift)."""
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    clip = make_plate(tmp_path / "plate.png", SIZE)
    tc = clip.tracking.camera
    for name, value in CALIBRATED.items():
        setattr(tc, name, value)
    cam = add_camera(lens=35.0)
    aim(cam, (7.0, -6.0, 4.0), roll=0.1)
    cam.tltc.clip = clip
    w, h = SIZE  # by hand: AUTO fit on the width, the shift from the centre in widths, y up
    truth = dict(lens=1300.0 * 36.0 / w, shift_x=(w / 2 - 652.0) / w, shift_y=((h - 351.0) - h / 2) / w)
    cam.data.lens, cam.data.shift_x, cam.data.shift_y = truth["lens"], truth["shift_x"], truth["shift_y"]
    bpy.context.view_layer.update()
    world = grid_points(scene, cam)
    obj = add_mesh("Points", world)
    for i, xy in enumerate(plate_targets(scene, cam, world)):
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex, pin.target = f"P{i}", obj, i, tuple(xy)
    matrix = np.array(cam.matrix_world)
    cam.data.lens, cam.data.shift_x, cam.data.shift_y = 35.0, 0.0, 0.0
    nudge_camera(cam, degrees=2.0, move=0.2, lens_factor=1.0)
    return cam, clip, matrix, truth


def blender_errors(scene, cam):
    scene.frame_set(scene.frame_current)
    return pin_pixel_errors(scene, cam)


def test_the_clip_wins_on_what_is_not_solved(empty_scene, tmp_path):
    scene = empty_scene
    cam, clip, matrix, truth = calibrated_rig(scene, tmp_path)
    cam.tltc.solve_focal = cam.tltc.solve_shift = False
    before = tracking(clip)
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok, outcome.message
    assert tracking(clip) == before  # the calibration, and the sensor width, are the user's
    assert cam.data.lens == pytest.approx(truth["lens"], rel=1e-6)
    assert (cam.data.shift_x, cam.data.shift_y) == pytest.approx((truth["shift_x"], truth["shift_y"]), abs=1e-6)
    assert "lens 35 -> 36.56 mm" in outcome.message and "from the calibrated tracking camera" in outcome.message
    assert "shift (0, 0) -> (-0.009375, 0.007031)" in outcome.message, outcome.message
    assert np.abs(np.array(cam.matrix_world) - matrix).max() < 1e-4
    assert blender_errors(scene, cam).max() < 0.01
    # Solved again, nothing changes and nothing is said.
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok and "calibrated" not in outcome.message and tracking(clip) == before, outcome.message


def test_what_is_solved_is_written_to_both(empty_scene, tmp_path):
    scene = empty_scene
    cam, clip, matrix, truth = calibrated_rig(scene, tmp_path)
    clip.tracking.camera.focal_length_pixels = 1100.0  # the focal length is solved: the pins put it right
    cam.tltc.solve_focal, cam.tltc.solve_shift = True, False
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok, outcome.message
    tc = clip.tracking.camera
    assert cam.data.lens == pytest.approx(truth["lens"], rel=1e-5)
    assert tc.focal_length_pixels == pytest.approx(1300.0, rel=1e-5)  # the solved focal length, in the clip too
    assert tuple(tc.principal_point_pixels) == (652.0, 351.0) and tc.sensor_width == 23.5
    assert "lens" not in outcome.message and "shift (0, 0) -> (-0.009375, 0.007031)" in outcome.message
    assert blender_errors(scene, cam).max() < 0.01


def test_a_refused_solve_leaves_the_camera_and_the_clip(empty_scene, tmp_path):
    scene = empty_scene
    cam, clip, matrix, truth = calibrated_rig(scene, tmp_path)
    cam.tltc.solve_focal = cam.tltc.solve_shift = False
    x = cam.matrix_world.translation.x
    limit = cam.constraints.new("LIMIT_LOCATION")  # binds only where the solved camera goes
    limit.use_min_x = limit.use_max_x = True
    limit.min_x, limit.max_x = x - 1e-3, x + 1e-3
    bpy.context.view_layer.update()
    before, clip_before = repr(camera_state(cam)), tracking(clip)
    shift = (cam.data.shift_x, cam.data.shift_y)
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert not outcome.ok and outcome.code == "written_differs", outcome.message
    assert repr(camera_state(cam)) == before and tracking(clip) == clip_before
    assert (cam.data.shift_x, cam.data.shift_y) == shift


def test_a_lens_set_by_hand_after_a_solve_is_kept(empty_scene, tmp_path):
    """A clip that holds what a solve wrote into it from the camera holds no calibration of its own:
    a lens typed afterwards wins, and the clip follows it."""
    scene = empty_scene
    cam, clip, matrix, truth = calibrated_rig(scene, tmp_path)
    cam.tltc.solve_shift = False
    assert addon("actions").solve_camera(bpy.context, keyframe=False).ok  # the focal written into the clip
    cam.data.lens = 40.0
    cam.tltc.solve_focal = False
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok and "lens" not in outcome.message, outcome.message
    assert cam.data.lens == 40.0
    assert clip.tracking.camera.focal_length_pixels == pytest.approx(40.0 / 36.0 * SIZE[0], rel=1e-6)
    assert tuple(clip.tracking.camera.principal_point_pixels) == (652.0, 351.0)


def test_an_animated_lens_is_the_cameras(empty_scene, tmp_path):
    """A keyed lens is the camera's (a clip holds one focal length for the shot): kept, and the
    clip's calibration too."""
    scene = empty_scene
    cam, clip, matrix, truth = calibrated_rig(scene, tmp_path)
    cam.tltc.solve_focal = cam.tltc.solve_shift = False
    cam.data.keyframe_insert("lens", frame=1)
    before = tracking(clip)
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok and "lens 35" not in outcome.message, outcome.message
    assert cam.data.lens == 35.0 and tracking(clip) == before
