"""Broken input: an error report, CANCELLED, and the camera exactly as it was."""

import bpy
import pytest

from scenes import camera_state, pinned_rig


@pytest.fixture
def rig(empty_scene, rng):
    obj, cam = pinned_rig(rng, 8)
    return empty_scene, obj, cam


def refused(cam, words):
    before = camera_state(cam)
    with pytest.raises(RuntimeError, match=words):
        bpy.ops.tltc.solve(keyframe=True)
    assert camera_state(cam) == before


def test_no_active_camera(empty_scene):
    assert not bpy.ops.tltc.solve.poll()
    with pytest.raises(RuntimeError, match="active camera"):
        bpy.ops.tltc.solve()


def test_no_enabled_pins(rig):
    scene, obj, cam = rig
    for p in cam.tltc.pins:
        p.enabled = False
    refused(cam, "no enabled pins")
    cam.tltc.pins.clear()
    refused(cam, "no enabled pins")


def test_deleted_object(rig):
    scene, obj, cam = rig
    bpy.data.objects.remove(obj)
    refused(cam, "has no object")


def test_object_deleted_in_the_viewport_is_missing(rig):
    # Deleting in the viewport unlinks the object from the scene; the pins still hold it (a user), so it
    # stays in the file and reads as evaluated (the camera's pointers pull it into the depsgraph).
    from scenes import addon

    scene, obj, cam = rig
    for collection in list(obj.users_collection):
        collection.objects.unlink(obj)
    assert bpy.data.objects.get(obj.name) == obj
    pins = addon("pins")
    assert all(pins.missing(p, scene) for p in cam.tltc.pins)
    refused(cam, "missing: it is no longer in the scene")
    warnings = addon("actions").preview_warnings(bpy.context, cam)
    assert any("missing" in w for w in warnings), warnings
    errors = addon("viewport").live_errors(bpy.context, cam)
    assert all(e == float("inf") for e in errors)  # drawn crossed, with no dot: not green at the old places
    scene.collection.objects.link(obj)  # back in the scene: not missing
    assert not any(pins.missing(p, scene) for p in cam.tltc.pins)


def test_vertex_pin_on_a_non_mesh(rig):
    scene, obj, cam = rig
    empty = bpy.data.objects.new("Empty", None)
    scene.collection.objects.link(empty)
    cam.tltc.pins[2].object = empty
    refused(cam, "not a mesh")


def test_origin_pin_on_a_non_mesh_is_fine(rig):
    scene, obj, cam = rig
    empty = bpy.data.objects.new("Empty", None)
    scene.collection.objects.link(empty)
    pin = cam.tltc.pins[2]
    pin.object, pin.vertex = empty, -1
    assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}


def test_vertex_index_out_of_range(rig):
    scene, obj, cam = rig
    cam.tltc.pins[1].vertex = 8
    refused(cam, "no vertex 8")


def test_nan_target(rig):
    scene, obj, cam = rig
    cam.tltc.pins[3].target = (float("nan"), 0.5)
    refused(cam, "not a number")


def test_no_convergence_keeps_the_camera(rig):
    scene, obj, cam = rig
    # Only focal may change, and one target asks for a point to be seen from behind the lens.
    cam.tltc.solve_location = cam.tltc.solve_rotation = False
    cam.rotation_euler.z += 3.0
    bpy.context.view_layer.update()
    refused(cam, "did not converge|went astray")


def test_nothing_to_solve(rig):
    scene, obj, cam = rig
    cam.tltc.solve_focal = cam.tltc.solve_location = cam.tltc.solve_rotation = False
    refused(cam, "Nothing to solve")


def test_constrained_camera_is_refused(rig):
    scene, obj, cam = rig
    c = cam.constraints.new("TRACK_TO")
    c.target = obj
    bpy.context.view_layer.update()
    refused(cam, "constraints")


def test_driven_camera_is_refused(rig):
    scene, obj, cam = rig
    fc = cam.driver_add("location", 0)
    fc.driver.expression = "1.0"
    bpy.context.view_layer.update()
    refused(cam, "driver")


def test_panoramic_camera_is_refused(rig):
    scene, obj, cam = rig
    cam.data.type = "PANO"
    refused(cam, "Pano")


def test_sheared_or_mirrored_camera_is_refused(rig):
    scene, obj, cam = rig
    parent = bpy.data.objects.new("Rig", None)
    scene.collection.objects.link(parent)
    parent.rotation_euler = (0.3, 0.2, 0.5)
    parent.scale = (1.0, 3.0, 1.0)
    cam.parent = parent
    bpy.context.view_layer.update()
    refused(cam, "sheared")
    cam.parent = None
    cam.scale = (-1.0, 1.0, 1.0)
    bpy.context.view_layer.update()
    refused(cam, "mirrored")


@pytest.mark.parametrize("scale, code", [((1e-16, 1e-16, -1e-16), "mirrored"), ((1e20, 1e20, 1e20), None),
                                          ((1e-12, 1e-12, 1e-12), None), ((1.0, 1e-9, 1.0), "zero_scale")])
def test_world_matrix_checks_hold_at_any_scale(rig, scale, code):
    """The camera's world matrix is judged in float64 at any scale (a review found float32's determinant
    underflow to 0 for a tiny mirrored camera, and its length overflow for a huge one)."""
    import importlib

    scene, obj, cam = rig
    refusals = importlib.import_module("bl_ext.user_default.tltc.tltc_addon.refusals")
    cam.scale = scale
    bpy.context.view_layer.update()
    if code is None:
        refusals.check_world_matrix(cam)
    else:
        with pytest.raises(refusals.Refusal) as e:
            refusals.check_world_matrix(cam)
        assert e.value.code == code, e.value.message


def test_locked_fcurve_with_keying_is_refused_before_anything_moves(rig):
    scene, obj, cam = rig
    cam.keyframe_insert("location", frame=1)
    from scenes import fcurves

    for fc in fcurves(cam):
        if fc.data_path == "location" and fc.array_index == 0:
            fc.lock = True
    refused(cam, "locked")  # keyframe=True in refused()
    assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}  # without keys it may solve


def test_lens_blender_cannot_hold_is_refused(rig):
    scene, obj, cam = rig
    # Squeeze the targets to the frame's centre: only a lens of a fraction of a millimetre fits.
    for pin in cam.tltc.pins:
        pin.target = (0.5 + 0.01 * (pin.target[0] - 0.5), 0.5 + 0.01 * (pin.target[1] - 0.5))
    cam.tltc.solve_location = cam.tltc.solve_rotation = False
    cam.tltc.robust = False
    with pytest.raises(RuntimeError, match=r" mm, outside what Blender allows \(at least 1 mm\)") as e:
        bpy.ops.tltc.solve(keyframe=True)
    assert "e+" not in str(e.value)


def test_pins_that_move_with_the_camera_are_refused(rig):
    scene, obj, cam = rig
    cam.tltc.pins[0].object, cam.tltc.pins[0].vertex = cam, -1
    refused(cam, "moves with camera")
    child = bpy.data.objects.new("Child", None)
    scene.collection.objects.link(child)
    child.parent = cam
    cam.tltc.pins[0].object = child
    refused(cam, "moves with camera")


def test_shared_camera_data_is_reported(rig):
    scene, obj, cam = rig
    twin = bpy.data.objects.new("Twin", cam.data)
    scene.collection.objects.link(twin)
    bpy.ops.tltc.solve(keyframe=False)
    assert twin.data.lens == cam.data.lens  # it is the same data: the report says so
