"""Trust: a camera reported as solved matches, measured through the camera as written into Blender;
what cannot be solved right is refused with the camera as it was; only what changes the written
camera is refused."""

import math

import bpy
import numpy as np
import pytest
from mathutils import Vector

from scenes import (
    add_camera,
    add_mesh,
    addon,
    aim,
    box_points,
    camera_state,
    pin_pixel_errors,
    pin_vertices,
    pinned_rig,
    record_cleared,
)


@pytest.fixture
def rig(empty_scene, rng):
    obj, cam = pinned_rig(rng, 10)
    return empty_scene, obj, cam


def refused(cam, code):
    before = repr(camera_state(cam))
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert not outcome.ok and outcome.code == code, outcome.message
    assert record_cleared(cam, outcome.message)
    with pytest.raises(RuntimeError):
        bpy.ops.tltc.solve(keyframe=False)
    assert repr(camera_state(cam)) == before
    return outcome


@pytest.mark.parametrize("distance", [1e5, 1e7])
def test_a_far_start_is_written_exactly(rig, distance):
    scene, obj, cam = rig
    cam.location = Vector(cam.location).normalized() * distance
    bpy.context.view_layer.update()
    assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}
    errors = pin_pixel_errors(scene, cam)  # Blender's own projection of the camera as written
    assert errors.max() < 2e-3, errors
    assert cam.tltc.last_rms < 2e-3 and max(p.error for p in cam.tltc.pins) < 2e-3


def test_pin_errors_are_measured_through_the_written_camera(rig):
    scene, obj, cam = rig
    for pin in cam.tltc.pins:  # a pixel of noise: errors that are not zero
        pin.target = (pin.target[0] + 0.7 / 1280, pin.target[1] - 0.5 / 720)
    cam.tltc.pins[2].target = (cam.tltc.pins[2].target[0] + 2.0 / 1280, cam.tltc.pins[2].target[1])
    cam.tltc.robust = False
    assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}
    ours = np.array([p.error for p in cam.tltc.pins])
    assert ours == pytest.approx(pin_pixel_errors(scene, cam), abs=1e-3)
    assert cam.tltc.last_rms == pytest.approx(math.sqrt(np.mean(ours**2)), rel=1e-6)


def test_a_poor_fit_is_a_warning_naming_the_worst_pins(rig):
    scene, obj, cam = rig
    cam.tltc.robust = False
    for k, pin in enumerate(cam.tltc.pins):  # targets no camera can fit: a mirror image
        pin.target = (1.0 - pin.target[0], pin.target[1]) if k % 2 else tuple(pin.target)
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok and outcome.level == "WARNING" and outcome.code == "poor_fit"
    assert outcome.message.startswith("The pins cannot all be matched") and "Solved" not in outcome.message
    worst = max(cam.tltc.pins, key=lambda p: p.error)
    assert f"Pin '{worst.name}'" in outcome.message


def test_a_huge_target_is_not_written_as_a_result(rig):
    scene, obj, cam = rig
    cam.tltc.robust = False
    cam.tltc.pins[4].target = (1e9, 0.5)
    refused(cam, "target_far_off")
    cam.tltc.pins[4].target = (300.0, 0.5)  # far off, but a number someone could mean: the solve itself fails
    before = repr(camera_state(cam))
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    if outcome.ok:  # the least-squares camera may still be sane: then it must match as written
        assert outcome.level == "WARNING" and outcome.code == "poor_fit"
    else:
        assert "Pin 'Points:4'" in outcome.message and repr(camera_state(cam)) == before


def test_drivers_on_channels_that_are_not_written_are_fine(rig):
    scene, obj, cam = rig
    cam.rotation_mode = "XYZ"
    cam.driver_add("rotation_quaternion", 0).driver.expression = "1.0"
    cam.driver_add("scale", 1).driver.expression = "1.0"
    bpy.context.view_layer.update()
    assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}
    assert pin_pixel_errors(scene, cam).max() < 1e-3
    cam.tltc.solve_focal = False
    cam.data.driver_add("lens").driver.expression = "35.0"
    bpy.context.view_layer.update()
    assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}  # the lens is not solved: its driver may stay
    cam.tltc.solve_focal = True
    refused(cam, "driven")


def test_constraints_that_do_not_change_the_camera_are_fine(rig):
    scene, obj, cam = rig
    muted = cam.constraints.new("TRACK_TO")
    muted.target, muted.mute = obj, True
    weightless = cam.constraints.new("COPY_LOCATION")
    weightless.target, weightless.influence = obj, 0.0
    loose = cam.constraints.new("LIMIT_LOCATION")
    loose.use_min_x = loose.use_max_x = True
    loose.min_x, loose.max_x = -100.0, 100.0
    bpy.context.view_layer.update()
    assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}
    assert pin_pixel_errors(scene, cam).max() < 1e-3


def test_a_constraint_that_binds_after_writing_is_refused_and_undone(rig):
    scene, obj, cam = rig
    x = cam.matrix_world.translation.x
    limit = cam.constraints.new("LIMIT_LOCATION")  # binds only where the solved camera goes
    limit.use_min_x = limit.use_max_x = True
    limit.min_x, limit.max_x = x - 1e-3, x + 1e-3
    bpy.context.view_layer.update()
    outcome = refused(cam, "written_differs")
    assert "constraints" in outcome.message


def test_a_lens_of_exactly_1_mm_is_allowed(rig):
    scene, obj, cam = rig
    cam.data.lens = 1.0
    for pin in cam.tltc.pins:
        pin.enabled = False
    pin_vertices(cam, obj, range(10))
    bpy.context.view_layer.update()
    cam.tltc.robust = False
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok, outcome.message
    assert cam.data.lens == pytest.approx(1.0, rel=1e-5)


def test_linked_cameras_are_refused(rig, tmp_path):
    scene, obj, cam = rig
    path = str(tmp_path / "lib.blend")
    bpy.data.libraries.write(path, {cam, obj}, fake_user=True)
    bpy.ops.wm.read_homefile(use_empty=True)
    with bpy.data.libraries.load(path, link=True) as (data_from, data_to):
        data_to.objects = ["Camera", "Points"]
    linked, points = data_to.objects
    bpy.context.scene.collection.objects.link(linked)
    bpy.context.scene.collection.objects.link(points)
    bpy.context.scene.camera = linked
    bpy.context.view_layer.update()
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert not outcome.ok and outcome.code == "linked_camera", outcome.message
    assert "Make Local" in outcome.message
    # An override of the object whose camera data is still linked: a solved lens would revert.
    override = linked.override_create(remap_local_usages=True)
    bpy.context.scene.camera = override
    bpy.context.view_layer.update()
    assert override.data.library is not None
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert not outcome.ok and outcome.code == "linked_camera_data", outcome.message
    override.tltc.solve_focal = False  # then nothing goes into the linked data
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.code != "linked_camera_data", outcome.message


@pytest.mark.parametrize("robust", [False, True])
def test_an_orthographic_camera_started_170_degrees_off_is_solved(empty_scene, rng, robust):
    scene = empty_scene
    obj = add_mesh("Points", box_points(rng, 16))
    cam = add_camera()
    cam.data.type, cam.data.ortho_scale = "ORTHO", 9.0
    aim(cam, (7.0, -6.0, 4.0), roll=0.2)
    pin_vertices(cam, obj, range(16))
    true_scale = cam.data.ortho_scale
    cam.rotation_euler.z += math.radians(170.0)
    cam.data.ortho_scale = 2.0
    cam.tltc.robust = robust
    bpy.context.view_layer.update()
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok and outcome.level == "INFO", outcome.message
    assert not any(p.is_outlier for p in cam.tltc.pins)
    assert pin_pixel_errors(scene, cam).max() < 1e-2
    assert cam.data.ortho_scale == pytest.approx(true_scale, rel=1e-4)


def test_the_old_readme_example_is_not_reported_as_solved(installed):
    """The README's former example: four targets a 2 m cube cannot fit (lens 1520 mm, 195 units
    away, rms 167 px before, reported silently)."""
    bpy.ops.wm.read_homefile(use_factory_startup=True)
    scene = bpy.context.scene
    cam = scene.camera
    house = bpy.data.objects["Cube"]
    house.name = "House"
    for index, target in [(0, (0.20, 0.15)), (3, (0.80, 0.18)), (5, (0.75, 0.70)), (6, (0.25, 0.72))]:
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex, pin.target = f"House:{index}", house, index, target
    before = repr(camera_state(cam))
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.level != "INFO" and not outcome.message.startswith("Solved"), outcome.message
    if outcome.ok:
        assert outcome.code == "poor_fit" and "cannot all be matched" in outcome.message
        assert pin_pixel_errors(scene, cam).max() > 3.0  # honest: the errors are what the report says
    else:
        assert repr(camera_state(cam)) == before


def test_pins_in_an_excluded_collection_are_refused(rig):
    scene, obj, cam = rig
    collection = bpy.data.collections.new("Hidden")
    scene.collection.children.link(collection)
    collection.objects.link(obj)
    scene.collection.objects.unlink(obj)
    bpy.context.view_layer.layer_collection.children["Hidden"].exclude = True
    bpy.context.view_layer.update()
    outcome = refused(cam, "pin_not_evaluated")
    assert "excluded collection" in outcome.message
    with pytest.raises(RuntimeError, match="does not evaluate"):
        bpy.ops.tltc.solve_animation(frame_start=1, frame_end=3)


def test_every_way_a_solve_can_go_astray_has_its_sentence(installed):
    import importlib

    envelope = importlib.import_module("bl_ext.user_default.tltc.core.envelope")
    assert set(envelope.CODES) <= set(addon("actions").ASTRAY)
