"""The reports say what happened, in the user's words and units: each message found wrong in a user
test, reproduced and checked here."""

import math
from pathlib import Path

import bpy
import numpy as np
import pytest
from test_lines_addon import photo_only
from test_match_photo import jpeg, picture

from scenes import add_camera, addon, camera_state, pinned_rig

FLT_MAX = 3.4028234663852886e38


def test_a_focal_prior_set_in_mm_is_reported_in_mm(empty_scene, rng):
    """12 pins in depth put the lens at 35 mm; a prior of 28 +- 1 mm (995.6 +- 35.6 px) leaves the
    solve at 32 mm, 4 sigma off."""
    obj, cam = pinned_rig(rng, 12)
    cam.tltc.robust = False
    cam.tltc.use_focal_prior, cam.tltc.focal_prior, cam.tltc.focal_prior_sigma = True, 28.0, 1.0
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok and outcome.level == "WARNING", outcome.message
    assert "the focal length prior (28 ± 1 mm): the pins alone put the focal length at 35" in outcome.message
    assert "the prior holds the solve at 32.02 mm" in outcome.message and "e-0" not in outcome.message
    assert "995.6" not in outcome.message and "+-" not in outcome.message
    (warning,) = [w for w in cam.tltc.warnings if w.code == "focal_prior_disagrees"]
    assert "(28 ± 1 mm)" in warning.message and "995.6" not in warning.message


def test_a_per_frame_run_with_lines_only_reports_their_rms(empty_scene):
    cam, truth = photo_only(empty_scene)
    for p in cam.tltc.pins:
        p.enabled = False
    outcome = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=2, lens_mode="PER_FRAME")
    assert outcome.ok, outcome.message
    assert "rms -1" not in outcome.message, outcome.message
    errors = np.array([line.error for line in cam.tltc.lines])
    assert cam.tltc.last_rms == pytest.approx(math.sqrt(np.mean(errors**2)), rel=1e-3, abs=1e-6)
    assert f"rms {addon('numbers').pixels(cam.tltc.last_rms)}" in outcome.message


def test_outlier_lines_are_called_lines(empty_scene):
    cam, truth = photo_only(empty_scene)
    line = cam.tltc.lines.add()  # a seventh X segment, far off every X edge
    line.kind, line.axis, line.name = "DIRECTION", "X", "Stray"
    line.start, line.end = (0.2, 0.2), (0.5, 0.23)
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok and outcome.level == "WARNING", outcome.message
    assert "1 outlier line left out: Line 'Stray'" in outcome.message, outcome.message
    assert "outlier pin" not in outcome.message
    (warning,) = [w for w in cam.tltc.warnings if w.code == "outliers"]
    assert "1 of 7 lines (direction) is more than" in warning.message and "pins" not in warning.message, warning.message


def test_a_numbered_photos_copy_is_called_a_one_frame_copy(empty_scene, tmp_path):
    add_camera()
    first = jpeg(tmp_path / "IMG_0007.jpg", picture(64, 48))
    jpeg(tmp_path / "IMG_0008.jpg", picture(48, 64))
    outcome = addon("match_photo").match(bpy.context, first)
    assert outcome.ok, outcome.message
    assert "so the clip is a one-frame copy, 'IMG_0007.still.jpg'" in outcome.message, outcome.message
    assert "upright" not in outcome.message


def test_make_active_names_a_camera_that_is_not_there(empty_scene):
    with pytest.raises(RuntimeError, match="There is no object named 'Nowhere'"):
        bpy.ops.tltc.make_active(camera="Nowhere")
    empty = bpy.data.objects.new("Empty", None)
    empty_scene.collection.objects.link(empty)
    with pytest.raises(RuntimeError, match="'Empty' is not a camera"):
        bpy.ops.tltc.make_active(camera="Empty")


def test_a_truncated_jpeg_is_matched_with_a_warning_that_it_is_damaged(empty_scene, tmp_path):
    cam = add_camera()
    path = jpeg(tmp_path / "cut.jpg", picture(640, 480), focal=24, focal35=36)
    whole = addon("match_photo").match(bpy.context, path)
    assert whole.ok and whole.level == "INFO" and "damaged" not in whole.message, whole.message
    data = Path(path).read_bytes()
    Path(path).write_bytes(data[: int(len(data) * 0.6)])  # a download cut short
    outcome = addon("match_photo").match(bpy.context, path)
    assert outcome.ok and outcome.level == "WARNING", outcome.message
    assert outcome.message.startswith("'cut.jpg' is damaged: the file ends before its image data does (truncated)")
    assert tuple(cam.tltc.clip.size) == (640, 480)


@pytest.mark.parametrize("where", [(FLT_MAX, 0.0, 0.0), (1e30, -2e30, 0.0), (math.nan, 0.0, 0.0)])
def test_a_vertex_at_flt_max_is_named(empty_scene, rng, where):
    obj, cam = pinned_rig(rng, 8)
    obj.data.vertices[3].co = where
    bpy.context.view_layer.update()
    before = repr(camera_state(cam))
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert not outcome.ok and outcome.code == "pin_position_unusable", outcome.message
    assert outcome.message.startswith("Pin 'Points:3': the position of vertex 3 of 'Points' is not usable")
    assert "one line" not in outcome.message
    assert repr(camera_state(cam)) == before
    assert addon("actions").preview_warnings(bpy.context, cam) == [outcome.message]
