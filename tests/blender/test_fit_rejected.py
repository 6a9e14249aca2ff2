"""A fit the data reject is not a success (issue 19): the poor-fit rule on every path and in the
photo's own pixels, a held lens that drops correct pins, a lens the pins cannot see, priors the
pins disagree with, and Match Photo's prior without a sensor. Checked with Blender's own
projection after frame_set."""

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

from scenes import (
    add_camera,
    add_mesh,
    addon,
    aim,
    box_points,
    nudge_camera,
    pin_pixel_errors,
    pin_vertices,
    pin_world,
    pinned_rig,
)


def noisy(cam, rng, px, size):
    """Every pin's target moved by `px` of noise per coordinate (pixels of a frame of `size`)."""
    for pin in cam.tltc.pins:
        pin.target = tuple(np.array(pin.target) + rng.normal(0.0, px, 2) / np.array(size))


def test_a_per_frame_run_with_a_pin_far_off_warns_and_names_it(empty_scene, rng):
    scene = empty_scene
    obj, cam = pinned_rig(rng, 12)
    bad = cam.tltc.pins[4]
    bad.target = (bad.target[0] + 65.0 / 1280, bad.target[1])  # 65 px off, on every frame
    scene.frame_start, scene.frame_end = 1, 5
    outcome = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=5, lens_mode="PER_FRAME")
    assert outcome.ok and outcome.level == "WARNING" and outcome.code == "poor_fit", outcome.message
    assert outcome.message.startswith("The pins cannot all be matched") and "Solved" not in outcome.message
    for f in (1, 3, 5):
        scene.frame_set(f)
        errors = pin_pixel_errors(scene, cam)
        assert int(np.argmax(errors)) == 4 and errors[4] > 30.0
    assert f"largest errors (rms over the frames): Pin '{bad.name}'" in outcome.message
    assert cam.tltc.last_rms > 10.0


def _solve_from(cam, state):
    """Solve Camera from the camera as it was (`state`: channels.snapshot)."""
    addon("channels").restore(cam, state)
    bpy.context.view_layer.update()
    return addon("actions").solve_camera(bpy.context, keyframe=False)


def test_the_poor_fit_rule_is_judged_in_the_photos_pixels_at_100_percent(empty_scene, rng):
    scene = empty_scene
    obj, cam = pinned_rig(rng, 20)
    cam.tltc.robust = False
    noisy(cam, rng, 4.5, (1280, 720))
    state = addon("channels").snapshot(cam)
    full = _solve_from(cam, state)
    rms_full = float(np.sqrt(np.mean(pin_pixel_errors(scene, cam) ** 2)))
    assert 4.0 < rms_full < 7.0
    assert full.level == "WARNING" and full.code == "poor_fit", full.message
    scene.render.resolution_percentage = 25
    quarter = _solve_from(cam, state)
    rms_quarter = float(np.sqrt(np.mean(pin_pixel_errors(scene, cam) ** 2)))  # in the 320 x 180 render's pixels
    assert rms_quarter == pytest.approx(rms_full / 4.0, rel=1e-3)
    assert quarter.level == "WARNING" and quarter.code == "poor_fit", quarter.message
    # A photo matched at its own size: its pixels, whatever the render is set to.
    cam.tltc.photo_resolution = (1280, 720)
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 640, 360, 100
    assert _solve_from(cam, state).code == "poor_fit"


def test_on_a_tiny_photo_the_poor_fit_limit_is_its_share_of_the_frame(empty_scene, rng):
    scene = empty_scene
    scene.render.resolution_x, scene.render.resolution_y = 59, 100
    obj, cam = pinned_rig(rng, 20)
    cam.tltc.robust = False
    cam.tltc.photo_resolution = (59, 100)
    noisy(cam, rng, 0.5, (59, 100))
    state = addon("channels").snapshot(cam)
    outcome = _solve_from(cam, state)
    rms = float(np.sqrt(np.mean(pin_pixel_errors(scene, cam) ** 2)))
    assert 0.4 < rms < 1.0
    assert outcome.level == "WARNING" and outcome.code == "poor_fit", outcome.message
    actions = addon("actions")
    assert actions.poor_fit_limit(scene, cam) == pytest.approx(0.3)  # 3 px x 100 / 1000
    # from a long side of 1000 px on, 3 px
    scene.render.resolution_x, scene.render.resolution_y = 1180, 2000
    cam.tltc.photo_resolution = (1180, 2000)
    assert actions.poor_fit_limit(scene, cam) == pytest.approx(3.0)


def test_a_robust_solve_with_a_wrong_held_lens_says_the_lens_is_the_likely_cause(empty_scene):
    """The focal length held at 28 mm, the photo taken at 40: robust leaves 4 of 12 correct pins
    out as outliers and fits the rest within 2.6 px; the report says the held lens is the likely
    cause, not the pins."""
    scene = empty_scene
    rng = np.random.default_rng(5)
    obj = add_mesh("Points", box_points(rng, 12))
    cam = add_camera(lens=40.0)
    aim(cam, (7.0, -6.0, 4.0))
    pin_vertices(cam, obj, range(12))  # where the 40 mm lens sees them
    nudge_camera(cam, lens_factor=1.0)
    cam.data.lens = 28.0
    cam.tltc.solve_focal = False
    assert cam.tltc.robust
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok and outcome.level == "WARNING" and outcome.code == "held_lens", outcome.message
    out = [p.name for p in cam.tltc.pins if p.is_outlier]
    print(f"held 28 mm: {len(out)} of 12 pins left out; {outcome.message}")
    assert len(out) >= 3 and cam.tltc.last_rms < 3.0
    assert outcome.message.startswith("The held focal length is the likely cause of the outliers")
    assert "with it free (at 40 mm)" in outcome.message
    assert cam.data.lens == 28.0  # held, as asked
    assert "held_lens" in [w.code for w in cam.tltc.warnings]
    # The same pins with the right lens held: nothing left out, nothing said.
    cam.data.lens = 40.0
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.level == "INFO" and not any(p.is_outlier for p in cam.tltc.pins), outcome.message
    assert pin_pixel_errors(scene, cam).max() < 0.01


def test_a_focal_prior_the_pins_disagree_with_is_a_warning_though_the_solve_stays_near_it(empty_scene, rng):
    """The pins say 35 mm; a prior of 46 +- 0.5 mm holds the solve near it and the pins miss by
    pixels. The report says the pins alone put the lens elsewhere."""
    scene = empty_scene
    obj = add_mesh("Points", box_points(rng, 12))
    cam = add_camera(lens=35.0)
    aim(cam, (7.0, -6.0, 4.0))
    pin_vertices(cam, obj, range(12))
    noisy(cam, rng, 0.5, (1280, 720))
    nudge_camera(cam)
    cam.tltc.robust = False
    cam.tltc.use_focal_prior, cam.tltc.focal_prior, cam.tltc.focal_prior_sigma = True, 46.0, 0.5
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok and outcome.level == "WARNING", outcome.message
    assert "the pins alone put the focal length at" in outcome.message
    assert abs(cam.data.lens - 46.0) < 3 * 0.5  # the solve stays near the prior
    assert float(np.sqrt(np.mean(pin_pixel_errors(scene, cam) ** 2))) > 1.5  # and the pins miss by pixels
    assert "focal_prior_disagrees" in [w.code for w in cam.tltc.warnings]


def test_match_photo_sets_no_focal_prior_without_a_known_sensor(empty_scene, tmp_path, rng):
    """A photo whose EXIF has a focal length (4.7 mm) and no 35 mm equivalent, from a body not in the
    table: the sensor stays 36 mm, on which 4.7 mm is no field of view the photo had. No prior, and
    the report says so; correct pins then solve the lens they say (29.4 mm on that sensor)."""
    from test_match_photo import jpeg, picture

    scene = empty_scene
    obj = add_mesh("Points", box_points(rng, 12))
    cam = add_camera(lens=50.0)
    cam.tltc.use_focal_prior, cam.tltc.focal_prior = True, 50.0  # from a photo matched before
    path = jpeg(tmp_path / "odd.jpg", picture(128, 72), focal=4.7, make="Polyphony Digital Inc.", model="GT5")
    outcome = addon("match_photo").match(bpy.context, path)
    assert outcome.ok and outcome.level == "WARNING", outcome.message
    assert "No focal prior: with the sensor unknown, the photo's 4.7 mm does not say its field of view" in (
        outcome.message
    )
    assert cam.data.sensor_width == 36.0 and cam.data.lens == pytest.approx(4.7) and not cam.tltc.use_focal_prior
    # pins where a 29.4 mm lens on this camera's sensor sees them
    cam.data.lens = 29.4
    aim(cam, (7.0, -6.0, 4.0))
    pin_vertices(cam, obj, range(12))
    nudge_camera(cam, lens_factor=1.0)
    cam.data.lens = 4.7
    assert addon("actions").solve_camera(bpy.context, keyframe=False).ok
    assert cam.data.lens == pytest.approx(29.4, rel=1e-3) and pin_pixel_errors(scene, cam).max() < 0.01


def test_exact_one_lens_shots_never_call_for_a_zoom(empty_scene):
    """Noise-free targets of one lens: both fits end at float32 round-off (about 2e-5 px), where the
    F test judges noise; a zoom must also leave visibly less (shot.ZOOM_MIN_GAIN_PX), so no run of
    30 such shots says a zoom fits better."""
    scene = empty_scene
    scene.frame_start, scene.frame_end = 1, 6
    told = []
    for seed in range(30):
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        scene.render.resolution_x, scene.render.resolution_y = 1280, 720
        rng = np.random.default_rng(300 + seed)
        obj = add_mesh("Points", box_points(rng, 14))
        cam = add_camera(lens=30.0)
        for i in range(14):
            pin = cam.tltc.pins.add()
            pin.name, pin.object, pin.vertex = f"S{i}", obj, i
        for f in range(1, 7):
            scene.frame_set(f)
            aim(cam, (7.0 + 0.25 * f, -6.0 + 0.1 * f, 4.0))
            for pin in cam.tltc.pins:
                v = world_to_camera_view(scene, cam, Vector(pin_world(obj, pin.vertex)))
                pin.target = (v.x, v.y)
                pin.keyframe_insert("target", frame=f)
        scene.frame_set(1)
        nudge_camera(cam, degrees=2.0, move=0.1, lens_factor=1.05)
        outcome = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=6, lens_mode="FIXED")
        assert outcome.ok, outcome.message
        if outcome.code == "zoom_fits_better":
            told.append((seed, outcome.message))
    assert not told, told
