"""tltc.solve across Blender's camera conventions, checked with world_to_camera_view."""

import math
import zipfile

import bpy
import numpy as np
import pytest
from mathutils import Matrix, Vector

from scenes import (
    add_camera,
    add_mesh,
    aim,
    box_points,
    keyed_value,
    nudge_camera,
    pin_pixel_errors,
    pin_vertices,
)

TOL_PX = 0.01  # Blender stores floats in single precision


def shot(rng, scene, **cam_settings):
    obj = add_mesh("Points", box_points(rng, 12))
    cam = add_camera()
    for k, v in cam_settings.items():
        setattr(cam.data, k, v)
    aim(cam, (7.0, -6.0, 4.0), roll=0.2)
    pin_vertices(cam, obj, range(12))
    return obj, cam


def solve(**kw):
    return bpy.ops.tltc.solve(**kw)


def test_zip_holds_only_the_addon(extension_zip):
    names = zipfile.ZipFile(extension_zip).namelist()
    assert "blender_manifest.toml" in names and "core/solver.py" in names and "tltc_addon/bridge.py" in names
    assert not [
        n for n in names if n.startswith(("tests/", "benchmarks/", "demo/", "devtools/", ".")) or "__pycache__" in n
    ]


CONVENTIONS = [
    dict(),
    dict(render=dict(resolution_x=720, resolution_y=1280)),  # portrait
    dict(cam=dict(sensor_fit="HORIZONTAL", sensor_width=24.0)),
    dict(cam=dict(sensor_fit="VERTICAL", sensor_height=20.0)),
    dict(cam=dict(sensor_fit="VERTICAL"), render=dict(resolution_x=720, resolution_y=1280)),
    dict(cam=dict(sensor_fit="HORIZONTAL"), render=dict(resolution_x=720, resolution_y=1280)),
    dict(render=dict(pixel_aspect_x=2.0, pixel_aspect_y=1.0)),
    dict(render=dict(pixel_aspect_x=1.0, pixel_aspect_y=1.5, resolution_x=720, resolution_y=1280)),
    dict(cam=dict(shift_x=0.12, shift_y=-0.2)),
    dict(cam=dict(shift_x=-0.1, shift_y=0.15, sensor_fit="VERTICAL"), render=dict(pixel_aspect_x=1.3)),
    dict(render=dict(resolution_percentage=50)),
]


@pytest.mark.parametrize("conv", CONVENTIONS, ids=[str(c) for c in CONVENTIONS])
def test_solve_lands_pins_on_targets(empty_scene, rng, conv):
    scene = empty_scene
    for k, v in conv.get("render", {}).items():
        setattr(scene.render, k, v)
    obj, cam = shot(rng, scene, **conv.get("cam", {}))
    true_lens = cam.data.lens
    true_world = cam.matrix_world.copy()
    nudge_camera(cam)
    assert pin_pixel_errors(scene, cam).max() > 20
    assert solve(keyframe=False) == {"FINISHED"}
    errors = pin_pixel_errors(scene, cam)
    assert errors.max() < TOL_PX, errors
    assert cam.data.lens == pytest.approx(true_lens, rel=1e-4)
    assert np.allclose(np.array(cam.matrix_world), np.array(true_world), atol=1e-4)
    assert cam.tltc.last_rms < TOL_PX and cam.tltc.last_iterations > 0
    assert all(0 <= p.error < TOL_PX for p in cam.tltc.pins)


@pytest.mark.parametrize("mode", ["XYZ", "ZXY", "YZX", "QUATERNION", "AXIS_ANGLE"])
def test_rotation_modes_and_keys(empty_scene, rng, mode):
    scene = empty_scene
    obj, cam = shot(rng, scene)
    cam.rotation_mode = mode
    nudge_camera(cam)
    scene.frame_set(7)
    assert solve(keyframe=True) == {"FINISHED"}
    assert pin_pixel_errors(scene, cam).max() < TOL_PX
    path = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(mode, "rotation_euler")
    value = getattr(cam, path)
    for i in range(len(value)):
        assert keyed_value(cam, path, i, 7) == pytest.approx(value[i], abs=1e-6)
    for i in range(3):
        assert keyed_value(cam, "location", i, 7) == pytest.approx(cam.location[i], abs=1e-6)
    assert keyed_value(cam.data, "lens", 0, 7) == pytest.approx(cam.data.lens, abs=1e-5)
    # Only the rotation property of the camera's own mode is keyed.
    others = {"rotation_euler", "rotation_quaternion", "rotation_axis_angle"} - {path}
    for other in others:
        assert keyed_value(cam, other, 0, 7) is None


def test_parented_camera_stays_parented(empty_scene, rng):
    scene = empty_scene
    obj, cam = shot(rng, scene)
    true_world = cam.matrix_world.copy()
    rig = bpy.data.objects.new("Rig", None)
    scene.collection.objects.link(rig)
    rig.location = (1.0, 2.0, -0.5)
    rig.rotation_euler = (0.3, -0.2, 1.1)
    rig.scale = (1.5, 1.5, 1.5)
    bpy.context.view_layer.update()
    cam.parent = rig
    cam.matrix_parent_inverse = Matrix.Translation((0.2, 0.0, 0.1))
    cam.matrix_world = true_world
    cam.delta_location = (0.1, -0.2, 0.05)
    cam.delta_rotation_euler = (0.05, 0.1, -0.02)
    bpy.context.view_layer.update()
    nudge_camera(cam)
    assert solve(keyframe=False) == {"FINISHED"}
    assert cam.parent == rig
    assert pin_pixel_errors(scene, cam).max() < TOL_PX
    assert np.allclose(np.array(cam.matrix_world.normalized()), np.array(true_world.normalized()), atol=1e-4)


def test_locks_and_tripod_pan(empty_scene, rng):
    scene = empty_scene
    obj, cam = shot(rng, scene)
    cam.tltc.solve_focal = False
    cam.tltc.solve_location = False
    before_loc, before_lens = tuple(cam.location), cam.data.lens
    bpy.context.view_layer.update()
    for pin in cam.tltc.pins:  # pan the view to the right: only rotation may change
        pin.target[0] -= 0.05
    assert solve(keyframe=False) == {"FINISHED"}
    assert tuple(cam.location) == before_loc and cam.data.lens == before_lens


def test_euler_stays_continuous_with_the_neighbouring_key(empty_scene, rng):
    scene = empty_scene
    obj, cam = shot(rng, scene)
    # The same orientation, wound two turns up: the solve must keep to that winding.
    cam.rotation_euler = [a + 4 * math.pi for a in cam.rotation_euler]
    scene.frame_set(1)
    cam.keyframe_insert("rotation_euler", frame=1)
    scene.frame_set(2)
    cam.rotation_euler.x += 0.05  # nudge the channels themselves (a new matrix_world would unwind them)
    cam.rotation_euler.z -= 0.04
    cam.location.x += 0.3
    assert solve(keyframe=True) == {"FINISHED"}
    e1 = [keyed_value(cam, "rotation_euler", i, 1) for i in range(3)]
    e2 = [keyed_value(cam, "rotation_euler", i, 2) for i in range(3)]
    assert max(abs(a - b) for a, b in zip(e1, e2, strict=False)) < 0.3


def test_default_keyframe_follows_auto_keying(empty_scene, rng):
    scene = empty_scene
    obj, cam = shot(rng, scene)
    nudge_camera(cam)
    scene.tool_settings.use_keyframe_insert_auto = False
    assert solve() == {"FINISHED"}
    assert cam.animation_data is None or cam.animation_data.action is None
    nudge_camera(cam)
    scene.tool_settings.use_keyframe_insert_auto = True
    scene.frame_set(3)
    assert solve() == {"FINISHED"}
    assert keyed_value(cam, "location", 0, 3) == pytest.approx(cam.location[0], abs=1e-6)


def test_pins_follow_deforming_geometry(empty_scene, rng):
    """Pin positions come from the evaluated scene: here a shape key moves every vertex."""
    scene = empty_scene
    obj, cam = shot(rng, scene)
    obj.shape_key_add(name="Basis")
    key = obj.shape_key_add(name="Lift")
    for v in key.data:
        v.co = v.co + Vector((0.0, 0.0, 0.5))
    key.value = 1.0
    bpy.context.view_layer.update()
    nudge_camera(cam)
    assert solve(keyframe=False) == {"FINISHED"}
    assert pin_pixel_errors(scene, cam).max() < TOL_PX  # pins measured on the deformed mesh


def test_weights_and_disabled_pins(empty_scene, rng):
    scene = empty_scene
    obj, cam = shot(rng, scene)
    bad = cam.tltc.pins[0]
    bad.target = (bad.target[0] + 0.1, bad.target[1])  # an inconsistent pin...
    bad.enabled = False  # ...switched off: the others are met exactly
    nudge_camera(cam)
    assert solve(keyframe=False) == {"FINISHED"}
    assert pin_pixel_errors(scene, cam).max() < TOL_PX
    bad.enabled = True
    bad.weight = 0.0  # a zero weight does the same
    assert solve(keyframe=False) == {"FINISHED"}
    assert pin_pixel_errors(scene, cam)[1:].max() < TOL_PX


@pytest.mark.parametrize("op", ["solve", "pin_add", "pin_remove", "pin_clear"])
def test_operators_are_undoable(installed, op):
    # Undo itself needs a window (the real-window tests drive it); here: each operator registers an undo step.
    cls = getattr(bpy.types, f"TLTC_OT_{op}")
    assert "UNDO" in cls.bl_options and "REGISTER" in cls.bl_options
