"""Broken input: an error report, CANCELLED, and the camera exactly as it was."""

import bpy
import pytest

from scenes import add_camera, add_mesh, aim, box_points, camera_state, nudge_camera, pin_vertices


@pytest.fixture
def rig(empty_scene, rng):
    obj = add_mesh("Points", box_points(rng, 8))
    cam = add_camera()
    aim(cam, (7.0, -6.0, 4.0))
    pin_vertices(cam, obj, range(8))
    nudge_camera(cam)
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
    refused(cam, "did not converge")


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
