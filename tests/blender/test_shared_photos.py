"""Solve Shared Lens (tltc.solve(shared=True)) on photos of one set as Match Photo leaves them: each
camera its own photo's size (cam.tltc.photo_resolution), a portrait beside a landscape, Match Photo
clips of different sizes, a camera whose pins are all wrong. Every camera is checked with Blender's
own projection after Make Active (which sets the render to its photo's size) and frame_set."""

import bpy
import numpy as np
import pytest

from scenes import add_mesh, addon, aim, nudge_camera, pin_pixel_errors, pin_vertices

SET_LENS = 42.0
EYES = ((8.0, -6.0, 3.0), (-7.0, -7.5, 4.0), (2.0, -10.0, 1.5))
SIZES = ((1280, 720), (720, 1280), (1280, 720))


def make_active(cam):
    assert bpy.ops.tltc.make_active(camera=cam.name) == {"FINISHED"}
    bpy.context.scene.frame_set(bpy.context.scene.frame_current)


def blender_errors(cam):
    """(m,) each enabled pin's error in pixels, by Blender's projection with `cam` made active."""
    make_active(cam)
    return pin_pixel_errors(bpy.context.scene, cam)


def photo_cameras(scene, sizes=SIZES, clips=None):
    """Camera objects sharing one camera data, each matched to a photo of its size (its
    photo_resolution, and its clip when `clips` gives them), the first the scene's camera."""
    data = bpy.data.cameras.new("Set")
    data.lens = SET_LENS
    cams = []
    for k, size in enumerate(sizes):
        cam = bpy.data.objects.new(f"Photo{k}", data)
        scene.collection.objects.link(cam)
        cam.tltc.photo_resolution = size
        if clips is not None:
            cam.tltc.clip = clips[k]
        cams.append(cam)
    scene.camera = cams[0]
    return cams


def pin_set(scene, rng, cams, noise=0.0):
    """Pins on a set of 30 points at their true projections in each camera's own photo (made
    active for it), plus noise; then every camera pushed off its shot and the lens to 35 mm.
    Returns the true world matrices."""
    obj = add_mesh("Set", rng.uniform(-1.0, 1.0, (30, 3)) * (3.0, 3.0, 1.5))
    truths = []
    for k, (cam, eye) in enumerate(zip(cams, EYES, strict=True)):
        make_active(cam)
        aim(cam, eye, roll=0.05 * k)
        pin_vertices(cam, obj, range(10 * k, 10 * k + 12) if k < 2 else range(18, 30))
        size = np.array(cam.tltc.photo_resolution, float)
        for pin in cam.tltc.pins:
            pin.target = tuple(np.array(pin.target) + rng.normal(0.0, noise, 2) / size)
        truths.append(np.array(cam.matrix_world))
    for cam in cams:
        nudge_camera(cam, degrees=3.0, move=0.3, lens_factor=1.0)
    cams[0].data.lens = 35.0
    make_active(cams[0])
    return obj, truths


def solve_shared():
    return addon("shared_lens").solve_shared(bpy.context, keyframe=False)


def test_each_camera_is_solved_in_its_own_photos_size(empty_scene, rng):
    """A portrait photo (720 x 1280) beside landscape ones (1280 x 720): the portrait camera's pins
    are read and measured in its own frame, not in the active camera's."""
    scene = empty_scene
    cams = photo_cameras(scene)
    obj, truths = pin_set(scene, rng, cams)
    outcome = solve_shared()
    assert outcome.ok and outcome.level == "INFO", outcome.message
    assert cams[0].data.lens == pytest.approx(SET_LENS, rel=1e-5)
    for cam, truth in zip(cams, truths, strict=True):
        errors = blender_errors(cam)
        assert errors.max() < 0.01, (cam.name, errors)
        assert np.abs(np.array(cam.matrix_world) - truth).max() < 1e-4, cam.name
        assert not any(p.is_outlier for p in cam.tltc.pins), cam.name
        assert all(0.0 <= p.error < 0.01 for p in cam.tltc.pins), cam.name  # the panel's errors, in its own pixels
    assert (scene.render.resolution_x, scene.render.resolution_y) == SIZES[-1]


def matched_cameras(scene, tmp_path, sizes=SIZES):
    """Camera objects matched to photos of `sizes` by Match Photo (new cameras: each its clip, of
    no distortion, and its photo_resolution), then made to share the first one's camera data."""
    from test_match_photo import jpeg, picture

    cams = []
    for k, (w, h) in enumerate(sizes):
        path = jpeg(tmp_path / f"photo{k}.jpg", picture(w, h))
        assert bpy.ops.tltc.match_photo(filepath=path, new_camera=True) == {"FINISHED"}
        cams.append(scene.camera)
    data = cams[0].data
    for cam in cams[1:]:
        old, cam.data = cam.data, data
        bpy.data.cameras.remove(old)
    data.lens = SET_LENS
    make_active(cams[0])
    return cams


def test_match_photo_clips_of_different_sizes_are_one_lens(empty_scene, rng, tmp_path):
    """Match Photo's clips have no distortion: of different sizes, they are still one lens."""
    scene = empty_scene
    cams = matched_cameras(scene, tmp_path)
    assert [tuple(c.tltc.clip.size) for c in cams] == list(SIZES)
    obj, truths = pin_set(scene, rng, cams)
    outcome = solve_shared()
    assert outcome.ok and outcome.level == "INFO", outcome.message
    assert cams[0].data.lens == pytest.approx(SET_LENS, rel=1e-5)
    for cam, truth in zip(cams, truths, strict=True):
        assert blender_errors(cam).max() < 0.01, cam.name
        assert np.abs(np.array(cam.matrix_world) - truth).max() < 1e-4, cam.name
        tc, (w, h) = cam.tltc.clip.tracking.camera, cam.tltc.clip.size
        assert tc.focal_length_pixels == pytest.approx(SET_LENS / 36.0 * max(w, h), rel=1e-5)  # written to each clip
        assert tuple(tc.principal_point_pixels) == pytest.approx((w / 2, h / 2))


@pytest.mark.parametrize("robust", [True, False])
def test_a_camera_whose_pins_are_all_wrong_is_left_where_it_was(empty_scene, rng, robust):
    scene = empty_scene
    cams = photo_cameras(scene)
    obj, truths = pin_set(scene, rng, cams)
    wrong = cams[2]
    for pin in wrong.tltc.pins:  # anywhere on the photo
        pin.target = tuple(rng.uniform(0.1, 0.9, 2))
    for cam in cams:
        cam.tltc.robust = robust
    pose = np.array(wrong.matrix_world)
    outcome = solve_shared()
    assert outcome.ok and outcome.level == "WARNING", outcome.message
    assert outcome.message.startswith("Solved 2 cameras of the 3 sharing 'Set'"), outcome.message
    assert "left where it was" in outcome.message and "'Photo2' (" in outcome.message, outcome.message
    assert np.array(wrong.matrix_world).tolist() == pose.tolist()
    assert cams[0].data.lens == pytest.approx(SET_LENS, rel=1e-5)
    for cam, truth in zip(cams[:2], truths[:2], strict=True):
        assert blender_errors(cam).max() < 0.01, cam.name
        assert np.abs(np.array(cam.matrix_world) - truth).max() < 1e-4, cam.name
    assert wrong.tltc.last_message == outcome.message
    errors = blender_errors(wrong)  # its pins' errors are what they are now, with the lens it shares
    np.testing.assert_allclose([p.error for p in wrong.tltc.pins], errors, rtol=1e-3, atol=1e-3)


def test_a_poor_shared_fit_is_not_called_solved(empty_scene, rng):
    scene = empty_scene
    cams = photo_cameras(scene)
    obj, truths = pin_set(scene, rng, cams, noise=8.0)
    for cam in cams:
        cam.tltc.robust = False
    outcome = solve_shared()
    assert outcome.ok and outcome.level == "WARNING" and outcome.code == "poor_fit", outcome.message
    assert outcome.message.startswith("The pins cannot all be matched: 3 cameras sharing 'Set' are at the best fit")
    assert "Solved" not in outcome.message and "largest errors: Pin '" in outcome.message, outcome.message
