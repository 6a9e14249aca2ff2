"""The through-the-lens drag: DragSession driving the scene headless (its pure geometry and state
machine are tested without Blender in tests/test_drag_state.py; the modal operator itself is driven
in a real window by `make ui-test`)."""

import importlib

import bpy
import numpy as np
import pytest

from scenes import add_camera, add_mesh, aim, aimed_rig, box_points, camera_state, pin_pixel_errors, pin_vertices

PKG = "bl_ext.user_default.tltc.tltc_addon"


@pytest.fixture
def drag(installed):
    return importlib.import_module(PKG + ".drag")


def session(drag, scene, cam, index):
    return drag.DragSession(bpy.context, cam.tltc.pins[index])


@pytest.mark.parametrize("n", [1, 2, 3])
def test_few_pins_land_exactly_and_the_others_hold(drag, empty_scene, rng, n):
    scene = empty_scene
    _, cam = aimed_rig(rng, range(n))
    s = session(drag, scene, cam, 0)
    start = tuple(cam.tltc.pins[0].target)
    for k in range(1, 11):  # a drag of ten mouse moves
        s.move_to((start[0] + 0.01 * k, start[1] - 0.006 * k))
        bpy.context.view_layer.update()
        assert pin_pixel_errors(scene, cam).max() < 0.01


def test_many_pins_the_dragged_one_follows(drag, empty_scene, rng):
    scene = empty_scene
    _, cam = aimed_rig(rng, range(12))
    s = session(drag, scene, cam, 3)
    target = (cam.tltc.pins[3].target[0] + 0.03, cam.tltc.pins[3].target[1])
    s.move_to(target)
    bpy.context.view_layer.update()
    errors = pin_pixel_errors(scene, cam)
    assert errors[3] < 0.5  # under the mouse...
    assert 0.0 < np.median(np.delete(errors, 3)) < 20.0  # ...while the others hold as well as they can


def test_cancel_restores_bit_for_bit(drag, empty_scene, rng):
    scene = empty_scene
    obj = add_mesh("Points", box_points(rng, 12))
    cam = add_camera()
    aim(cam, (7.0, -6.0, 4.0))
    cam.rotation_mode = "QUATERNION"
    pin_vertices(cam, obj, range(4))
    before = camera_state(cam)[:6]
    target = tuple(cam.tltc.pins[1].target)
    errors = [p.error for p in cam.tltc.pins]
    s = session(drag, scene, cam, 1)
    s.move_to((0.3, 0.3))
    s.move_to((0.35, 0.32))
    assert camera_state(cam)[:6] != before
    s.cancel()
    assert camera_state(cam)[:6] == before
    assert tuple(cam.tltc.pins[1].target) == target
    assert [p.error for p in cam.tltc.pins] == errors


def test_tripod_pan_with_everything_but_rotation_locked(drag, empty_scene, rng):
    scene = empty_scene
    _, cam = aimed_rig(rng, range(3))
    cam.tltc.solve_focal = cam.tltc.solve_location = False
    loc, lens = tuple(cam.location), cam.data.lens
    s = session(drag, scene, cam, 0)
    s.move_to((cam.tltc.pins[0].target[0] + 0.05, cam.tltc.pins[0].target[1]))
    assert tuple(cam.location) == loc and cam.data.lens == lens
    bpy.context.view_layer.update()
    assert pin_pixel_errors(scene, cam)[0] < 1.0


def test_tool_and_operator_are_registered(installed):
    assert hasattr(bpy.ops.tltc, "drag") and hasattr(bpy.ops.tltc, "lock_view")
    # Its undo steps are its own, named for what it did (Add Pin, Drag Pin, Draw Line): no UNDO flag,
    # which would also name a pin click "Through-the-Lens Drag".
    assert "UNDO" not in bpy.types.TLTC_OT_drag.bl_options
    # INVOKE only, in a 3D viewport: headless there is none.
    assert not bpy.ops.tltc.drag.poll()


def test_confirm_keys_the_frame_only_when_asked(drag, empty_scene, rng):
    from scenes import keyed_value

    scene = empty_scene
    _, cam = aimed_rig(rng, range(3))
    scene.frame_set(4)
    s = session(drag, scene, cam, 0)
    s.move_to((cam.tltc.pins[0].target[0] + 0.02, cam.tltc.pins[0].target[1]))
    s.confirm(bpy.context, keyframe=False)
    assert cam.animation_data is None or cam.animation_data.action is None
    s = session(drag, scene, cam, 1)
    s.move_to((cam.tltc.pins[1].target[0], cam.tltc.pins[1].target[1] + 0.02))
    s.confirm(bpy.context, keyframe=True)
    assert keyed_value(cam, "location", 0, 4) == pytest.approx(cam.location[0])
    assert keyed_value(cam.data, "lens", 0, 4) == pytest.approx(cam.data.lens)


def test_outlier_pins_stay_out_of_a_drag_unless_dragged(drag, empty_scene, rng):
    scene = empty_scene
    _, cam = aimed_rig(rng, range(4))
    bad = cam.tltc.pins[3]
    bad.target = (bad.target[0] + 0.2, bad.target[1])
    bad.is_outlier = True
    s = session(drag, scene, cam, 0)
    assert s.weights[3] == 0.0
    s.move_to((cam.tltc.pins[0].target[0] + 0.01, cam.tltc.pins[0].target[1]))
    bpy.context.view_layer.update()
    assert pin_pixel_errors(scene, cam)[:3].max() < 0.01  # the outlier does not pull the others
    s = session(drag, scene, cam, 3)
    assert s.weights[3] > 0.0
    s.confirm(bpy.context, keyframe=False)
    assert not bad.is_outlier  # placed by hand now


def test_a_vertex_added_in_edit_mode_can_be_pinned_and_dragged(drag, empty_scene, rng, installed):
    import bmesh

    actions = importlib.import_module(PKG + ".actions")
    scene = empty_scene
    obj, cam = aimed_rig(rng, range(2))
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    bm = bmesh.from_edit_mesh(obj.data)
    bm.verts.new((0.3, 0.2, 0.4))
    bmesh.update_edit_mesh(obj.data)
    assert actions.add_pin(bpy.context, obj, 12).ok
    assert not any("no vertex" in w for w in actions.preview_warnings(bpy.context, cam))
    s = session(drag, scene, cam, 2)  # the new vertex, not yet in obj.data.vertices
    s.move_to((cam.tltc.pins[2].target[0] + 0.01, cam.tltc.pins[2].target[1]))
    bpy.ops.object.mode_set(mode="OBJECT")
    bpy.context.view_layer.update()
    assert pin_pixel_errors(scene, cam).max() < 0.01


def default_cube_pins(indices=(0, 1, 2, 4, 6)):
    """Blender's default scene (its camera 11 m from the 2 m cube, lens 50 mm, 1920 x 1080) with pins on
    five of the cube's corners: all at nearly one depth, so the pins cannot tell the focal from the distance."""
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    pin_vertices(cam, cube, indices)
    return scene, cam


def drag_pixels(drag, scene, cam, index, dx, dy, steps=10):
    """Drag pin `index` by (dx, dy) render pixels in `steps` mouse moves; the session."""
    s = session(drag, scene, cam, index)
    start = tuple(cam.tltc.pins[index].target)
    W, H = scene.render.resolution_x, scene.render.resolution_y
    for k in range(1, steps + 1):
        s.move_to((start[0] + dx / W * k / steps, start[1] + dy / H * k / steps))
    bpy.context.view_layer.update()
    return s


def test_a_drag_holds_the_lens_where_the_pins_cannot_tell_focal_from_distance(drag, installed):
    scene, cam = default_cube_pins()
    assert cam.tltc.solve_focal
    lens, distance = cam.data.lens, cam.location.length
    s = drag_pixels(drag, scene, cam, 0, 32.0, -24.0)  # 40 px
    assert abs(cam.data.lens / lens - 1.0) < 0.05, f"{lens:.2f} -> {cam.data.lens:.2f} mm"
    assert s.focal_held
    assert abs(cam.location.length / distance - 1.0) < 0.05
    errors = pin_pixel_errors(scene, cam)
    assert errors[0] < 1.0  # under the mouse
    s.confirm(bpy.context, keyframe=False)
    assert cam.data.lens == pytest.approx(lens, rel=1e-6)


def test_a_drag_solves_the_focal_where_the_pins_determine_it(drag, empty_scene, rng):
    scene = empty_scene
    obj = add_mesh("Points", box_points(rng, 12) * (1.0, 1.0, 4.0))  # deep: 8 m of depth at 11 m
    cam = add_camera()
    aim(cam, (7.0, -6.0, 4.0))
    pin_vertices(cam, obj, range(12))
    lens = cam.data.lens
    s = drag_pixels(drag, scene, cam, 0, 32.0, -24.0)
    assert not s.focal_held
    assert cam.data.lens != lens


def test_pin_errors_follow_the_scene(drag, empty_scene, rng, installed):
    """The errors the pin list shows are the errors now: after the model moves or a Track To turns the
    camera, not the last solve's (viewport.live_errors, recomputed when the scene changes)."""
    viewport = importlib.import_module(PKG + ".viewport")
    scene = empty_scene
    obj, cam = aimed_rig(rng, range(6))
    assert bpy.ops.tltc.solve() == {"FINISHED"}
    assert max(viewport.live_errors(bpy.context, cam)) < 0.01
    obj.location.x += 0.2
    bpy.context.view_layer.update()
    now = np.array(viewport.live_errors(bpy.context, cam))
    assert np.allclose(now, pin_pixel_errors(scene, cam), atol=1e-3) and now.min() > 1.0
    assert max(p.error for p in cam.tltc.pins) < 0.01  # the last solve's, as stored
    obj.location.x -= 0.2
    track = cam.constraints.new("TRACK_TO")
    track.target = add_mesh("Target", [(0.0, 0.0, 0.0)], location=(1.0, 0.5, 0.0))
    bpy.context.view_layer.update()
    now = np.array(viewport.live_errors(bpy.context, cam))
    assert np.allclose(now, pin_pixel_errors(scene, cam), atol=1e-3) and now.min() > 1.0
