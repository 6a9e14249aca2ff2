"""tltc.pin_add / pin_remove / pin_clear."""

import bpy
import numpy as np
import pytest

from scenes import add_camera, add_mesh, aim, box_points, camera_state, pin_pixel_errors


@pytest.fixture
def stage(empty_scene, rng):
    obj = add_mesh("Points", box_points(rng, 10))
    other = add_mesh("Other", box_points(rng, 3), location=(0.5, 0.5, 0.0))
    cam = add_camera()
    aim(cam, (7.0, -6.0, 4.0))
    return empty_scene, obj, other, cam


def select_only(objs, active):
    for o in bpy.context.view_layer.objects:
        o.select_set(o in objs)
    bpy.context.view_layer.objects.active = active


def test_object_mode_pins_origins_and_never_moves_the_camera(stage):
    scene, obj, other, cam = stage
    select_only([obj, other, cam], obj)
    before = camera_state(cam)[:7]
    assert bpy.ops.tltc.pin_add() == {"FINISHED"}
    assert sorted((p.object.name, p.vertex) for p in cam.tltc.pins) == [("Other", -1), ("Points", -1)]
    assert pin_pixel_errors(scene, cam).max() < 1e-3
    # Solving right after adding pins leaves the camera where it was.
    assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}
    after = camera_state(cam)
    assert np.allclose(np.array(after[6]), np.array(before[6]), atol=1e-5)
    assert after[5] == pytest.approx(before[5], rel=1e-6)


def test_edit_mode_pins_selected_vertices(stage):
    scene, obj, other, cam = stage
    select_only([obj], obj)
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_all(action="DESELECT")
    bpy.ops.object.mode_set(mode="OBJECT")
    for i in (1, 4, 7):
        obj.data.vertices[i].select = True
    bpy.ops.object.mode_set(mode="EDIT")
    assert bpy.ops.tltc.pin_add() == {"FINISHED"}
    assert sorted(p.vertex for p in cam.tltc.pins) == [1, 4, 7]
    # Adding the same vertices again adds nothing.
    with pytest.raises(RuntimeError, match="already pinned"):
        bpy.ops.tltc.pin_add()
    bpy.ops.object.mode_set(mode="OBJECT")
    assert pin_pixel_errors(scene, cam).max() < 1e-3


def test_nothing_selected(stage):
    scene, obj, other, cam = stage
    select_only([], None)
    with pytest.raises(RuntimeError, match="Nothing to pin"):
        bpy.ops.tltc.pin_add()


def test_remove_and_clear(stage):
    scene, obj, other, cam = stage
    select_only([obj, other], obj)
    bpy.ops.tltc.pin_add()
    assert len(cam.tltc.pins) == 2
    cam.tltc.active_pin_index = 0
    assert bpy.ops.tltc.pin_remove() == {"FINISHED"}
    assert len(cam.tltc.pins) == 1
    assert bpy.ops.tltc.pin_clear() == {"FINISHED"}
    assert len(cam.tltc.pins) == 0
    assert not bpy.ops.tltc.pin_remove.poll()
