"""Solve from anywhere, survive bad pins, orthographic cameras and lens shift, and say how good
the solve is: tltc.solve with the core's initialize, RANSAC, principal point and sigma."""

import importlib

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

from scenes import add_camera, add_mesh, aim, box_points, keyed_value, nudge_camera, pin_pixel_errors, pin_vertices

TOL_PX = 0.01


@pytest.fixture
def bridge(installed):
    return importlib.import_module("bl_ext.user_default.tltc.tltc_addon.bridge")


@pytest.fixture
def actions(installed):
    return importlib.import_module("bl_ext.user_default.tltc.tltc_addon.actions")


def shot(rng, n=12, ortho=False):
    obj = add_mesh("Points", box_points(rng, n))
    cam = add_camera()
    if ortho:
        cam.data.type = "ORTHO"
        cam.data.ortho_scale = 9.0
    aim(cam, (7.0, -6.0, 4.0), roll=0.2)
    return obj, cam


@pytest.mark.parametrize(
    "fit, size, shift, aspect",
    [
        ("AUTO", (1280, 720), (0.0, 0.0), (1.0, 1.0)),
        ("AUTO", (720, 1280), (0.1, -0.2), (1.0, 1.0)),
        ("HORIZONTAL", (720, 1280), (-0.05, 0.1), (2.0, 1.0)),
        ("VERTICAL", (1280, 720), (0.2, 0.05), (1.0, 1.5)),
    ],
)
def test_orthographic_projection_matches_blender(empty_scene, rng, bridge, fit, size, shift, aspect):
    scene = empty_scene
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.pixel_aspect_x, scene.render.pixel_aspect_y = aspect
    obj, cam = shot(rng, ortho=True)
    cam.data.sensor_fit = fit
    cam.data.shift_x, cam.data.shift_y = shift
    bpy.context.view_layer.update()
    intr = bridge.camera_data_to_intrinsics(scene.render, cam.data)
    camera = bridge.world_to_core(cam.matrix_world, intr)
    assert camera.orthographic
    points = np.array([tuple(obj.matrix_world @ v.co) for v in obj.data.vertices])
    ours = camera.project(points)
    theirs = np.array([tuple(world_to_camera_view(scene, cam, Vector(p)))[:2] for p in points])
    theirs = np.column_stack([theirs[:, 0] * intr.width, (1 - theirs[:, 1]) * intr.height])
    assert np.abs(ours - theirs).max() < 1e-3


def test_orthographic_camera_is_solved_and_keeps_its_distance(empty_scene, rng):
    scene = empty_scene
    obj, cam = shot(rng, ortho=True)
    pin_vertices(cam, obj, range(12))
    true_scale = cam.data.ortho_scale
    cam.data.ortho_scale *= 1.2
    cam.rotation_euler.x += 0.05
    cam.rotation_euler.z -= 0.04
    cam.location += Vector((0.3, -0.2, 0.1))
    bpy.context.view_layer.update()
    before = cam.matrix_world.translation.copy()
    assert bpy.ops.tltc.solve(keyframe=True) == {"FINISHED"}
    bpy.context.view_layer.update()
    assert pin_pixel_errors(scene, cam).max() < TOL_PX
    assert cam.data.ortho_scale == pytest.approx(true_scale, rel=1e-5)
    axis = cam.matrix_world.to_3x3() @ Vector((0, 0, -1))
    assert (cam.matrix_world.translation - before).dot(axis) == pytest.approx(0.0, abs=1e-4)  # not along the view
    assert keyed_value(cam.data, "ortho_scale", 0, scene.frame_current) == pytest.approx(cam.data.ortho_scale)


def test_lens_shift_is_solved_when_asked(empty_scene, rng):
    scene = empty_scene
    obj, cam = shot(rng, n=20)
    cam.data.shift_x, cam.data.shift_y = 0.08, -0.05
    bpy.context.view_layer.update()
    pin_vertices(cam, obj, range(20))
    cam.data.shift_x = cam.data.shift_y = 0.0
    nudge_camera(cam, degrees=2.0, move=0.1, lens_factor=1.05)
    assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}
    assert pin_pixel_errors(scene, cam).max() > 1.0  # shift fixed at 0: cannot land the pins
    cam.tltc.solve_shift = True
    assert bpy.ops.tltc.solve(keyframe=True) == {"FINISHED"}
    assert pin_pixel_errors(scene, cam).max() < TOL_PX
    assert (cam.data.shift_x, cam.data.shift_y) == pytest.approx((0.08, -0.05), abs=1e-5)
    assert keyed_value(cam.data, "shift_x", 0, scene.frame_current) == pytest.approx(cam.data.shift_x)


def test_outlier_pins_are_flagged_reported_and_left_out(empty_scene, rng):
    scene = empty_scene
    obj, cam = shot(rng, n=20)
    pin_vertices(cam, obj, range(20))
    true_world = cam.matrix_world.copy()
    bad = (2, 9, 15)
    for i in bad:
        pin = cam.tltc.pins[i]
        pin.target = (pin.target[0] + 0.06, pin.target[1] - 0.04)
    nudge_camera(cam)
    bpy.ops.tltc.solve(keyframe=False)
    assert [i for i, p in enumerate(cam.tltc.pins) if p.is_outlier] == list(bad)
    errors = pin_pixel_errors(scene, cam)
    assert np.delete(errors, bad).max() < TOL_PX
    assert np.allclose(np.array(cam.matrix_world), np.array(true_world), atol=1e-4)
    assert "outliers" in [w.code for w in cam.tltc.warnings]
    # Without robust solving the bad pins pull the camera off.
    cam.tltc.robust = False
    bpy.ops.tltc.solve(keyframe=False)
    assert not any(p.is_outlier for p in cam.tltc.pins)
    assert np.delete(pin_pixel_errors(scene, cam), bad).max() > 1.0


def test_solve_from_nothing(empty_scene, rng):
    scene = empty_scene
    obj, cam = shot(rng, n=12)
    pin_vertices(cam, obj, range(12))
    true_world, true_lens = cam.matrix_world.copy(), cam.data.lens
    # The default camera pose, looking the wrong way.
    cam.location = (0.0, 0.0, 0.0)
    cam.rotation_euler = (0.0, 0.0, 0.0)
    cam.data.lens = 50.0
    bpy.context.view_layer.update()
    assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}  # restarts by itself
    assert cam.tltc.last_start == "initialize"
    assert pin_pixel_errors(scene, cam).max() < TOL_PX
    assert cam.data.lens == pytest.approx(true_lens, rel=1e-4)
    assert np.allclose(np.array(cam.matrix_world), np.array(true_world), atol=1e-4)
    nudge_camera(cam)
    assert bpy.ops.tltc.solve(keyframe=False, initialize=True) == {"FINISHED"}
    assert cam.tltc.last_start == "initialize" and pin_pixel_errors(scene, cam).max() < TOL_PX


def test_sigma_in_millimetres_and_warnings(empty_scene, rng, actions):
    obj, cam = shot(rng, n=15)
    pin_vertices(cam, obj, range(15))
    for pin in cam.tltc.pins:  # a pixel or so of noise
        pin.target = (pin.target[0] + rng.normal() / 1280, pin.target[1] + rng.normal() / 720)
    assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}
    s = cam.tltc
    assert 0.0 < s.last_sigma_lens < 0.1 * cam.data.lens
    assert s.last_sigma_location > 0.0 and 0.0 < s.last_sigma_rotation < 5.0
    assert len(s.warnings) == 0 and actions.preview_warnings(bpy.context, cam) == []
    # Three pins cannot fix seven parameters: said before solving and after.
    for pin in list(cam.tltc.pins)[3:]:
        pin.enabled = False
    before = actions.preview_warnings(bpy.context, cam)
    assert len(before) == 1 and "6 equations for 7" in before[0]
    assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}
    assert [w.code for w in s.warnings] == ["too_few_points"] and s.last_sigma_lens == -1.0
    # A broken pin is named before solving, too.
    cam.tltc.pins[0].vertex = 999
    assert "no vertex 999" in actions.preview_warnings(bpy.context, cam)[0]
