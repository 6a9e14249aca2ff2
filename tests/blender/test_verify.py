"""One verification, on every path, of what Blender evaluates (issue 19): the cases a user test found,
each checked with Blender's own projection after frame_set (test_matrix.py runs them through every
path); keys put back exactly; which modifiers leave a mesh's vertex numbers as they are; and a solve
that is not done leaving no record of the last success."""

import bmesh
import bpy
import numpy as np
import pytest
from test_matrix import (
    base,
    blender_errors,
    child_of_camera,
    driven_by_lens,
    frame_to,
    keyed_camera,
    keyed_influence,
    keys_state,
    mask,
    noise_on_keys,
)

from scenes import addon, camera_state, fcurves, nudge_camera, record_cleared

RIGHT_PX = 0.06


def solve(keyframe=True):
    return addon("actions").solve_camera(bpy.context, keyframe=keyframe)


def animate(lens_mode, frames):
    return addon("runs").solve_animation(bpy.context, frame_start=frames[0], frame_end=frames[1],
                                              lens_mode=lens_mode)  # fmt: skip


def unchanged_by(cam, call):
    """call()'s outcome, asserting it is not done and leaves the camera and its keys as they were."""
    before = (repr(camera_state(cam)), keys_state(cam))
    actions_before = len(bpy.data.actions)
    outcome = call()
    assert not outcome.ok, outcome.message
    assert (repr(camera_state(cam)), keys_state(cam)) == before
    assert len(bpy.data.actions) == actions_before
    assert record_cleared(cam, outcome.message)
    return outcome


@pytest.mark.parametrize("lens_mode", ["PER_FRAME", "FIXED"])
def test_keyed_influence_the_frames_that_miss_are_undone_and_named(installed, lens_mode):
    """A rig hand-off over 12 frames (Copy Location, influence 0 at frame 1 and 1 at 12): every frame
    after the first was 100-300 px off and reported Solved. Now those frames are not kept, named by
    frame and cause in a WARNING, and the frames kept are right."""
    scene, cam, mesh, _ = base(frames=(1, 12))
    keyed_influence(scene, cam, mesh)
    outcome = animate(lens_mode, (1, 12))
    assert outcome.ok and outcome.level == "WARNING", outcome.message
    undone = [u.frame for u in outcome.undone]
    assert undone == list(range(2, 13)), outcome.message
    assert "frames 2-12" in outcome.message and "Copy Location" in outcome.message, outcome.message
    assert "on 1 of frames 1-12" in outcome.message
    for f in range(1, 13):
        frame_to(scene, f)
        if f in undone:  # the camera had no keys: none there now
            assert all(abs(k.co[0] - f) > 1e-3 for fc in fcurves(cam) if fc.data_path == "location"
                       for k in fc.keyframe_points)  # fmt: skip
        else:
            assert blender_errors(scene, cam).max() < RIGHT_PX
    assert all(0.0 <= p.error < RIGHT_PX for p in cam.tltc.pins)  # measured on the frame kept


@pytest.mark.parametrize("feature, named", [(child_of_camera, "Child Of"), (driven_by_lens, "a driver on location")])
def test_a_pinned_object_that_follows_the_camera_is_refused(installed, feature, named):
    """The check re-read the pins' points from before the write: 'Solved' with the pins 20-30 px off."""
    scene, cam, mesh, _ = base()
    feature(scene, cam, mesh)
    outcome = unchanged_by(cam, solve)
    assert outcome.code == "written_differs" and named in outcome.message and "'Set'" in outcome.message
    outcome = unchanged_by(cam, lambda: animate("PER_FRAME", (1, 4)))
    assert outcome.code == "written_differs" and named in outcome.message
    assert [u.frame for u in outcome.undone] == [1, 2, 3, 4]


def test_noise_on_the_cameras_keys_is_refused_and_every_key_put_back(installed):
    """Measured before keying, the camera was 7 px off once keyframe_insert evaluated the Noise."""
    scene, cam, mesh, _ = base()
    noise_on_keys(scene, cam, mesh)
    for fc in fcurves(cam):  # keys that are not what keyframe_insert makes: put back as they were
        for k in fc.keyframe_points:
            k.interpolation, k.handle_left_type = "CONSTANT", "VECTOR"
    cam.keyframe_insert("location", frame=7)
    outcome = unchanged_by(cam, solve)
    assert outcome.code == "written_differs" and "Noise" in outcome.message, outcome.message
    unchanged_by(cam, lambda: animate("FIXED", (1, 4)))


def test_an_unkeyed_camera_refused_after_keying_is_left_without_animation(installed):
    scene, cam, mesh, _ = base()
    cam.animation_data_clear()  # the pins' keyed targets
    child_of_camera(scene, cam, mesh)
    assert cam.animation_data is None and cam.data.animation_data is None
    unchanged_by(cam, solve)
    assert cam.animation_data is None and cam.data.animation_data is None
    cam.keyframe_insert("location", frame=1)  # the object keyed, its data not: the data's slot goes again
    slots = len(getattr(cam.animation_data.action, "slots", ()))
    unchanged_by(cam, solve)
    assert cam.data.animation_data is None and len(getattr(cam.animation_data.action, "slots", ())) == slots


def test_a_keyed_camera_solved_without_keying_warns_and_the_panel_says_so(installed):
    """The next frame change put the keys back, 50-67 px off, and nothing said so."""
    scene, cam, mesh, _ = base()
    keyed_camera(scene, cam, mesh)
    scene.tool_settings.use_keyframe_insert_auto = False
    note = addon("actions").preview_warnings(bpy.context, cam)
    assert any("not stored until it is keyed" in n and "focal length" in n for n in note), note
    outcome = solve(keyframe=False)
    assert outcome.ok and outcome.level == "WARNING" and outcome.code == "not_keyed", outcome.message
    assert "not stored until it is keyed" in outcome.message and "location, rotation and focal length" in (
        outcome.message)  # fmt: skip
    bpy.context.view_layer.update()
    assert blender_errors(scene, cam).max() < RIGHT_PX  # right as it shows now...
    frame_to(scene, 1)
    assert blender_errors(scene, cam).max() > 5.0  # ...and lost at the next frame change, as the warning says
    scene.tool_settings.use_keyframe_insert_auto = True
    assert not any("not stored" in n for n in addon("actions").preview_warnings(bpy.context, cam))
    outcome = solve(keyframe=True)
    assert outcome.ok and outcome.level == "INFO", outcome.message
    frame_to(scene, 1)
    assert blender_errors(scene, cam).max() < RIGHT_PX


def test_a_solve_at_a_subframe_is_keyed_at_the_subframe(installed):
    """Keyed at frame 1, a solve at 1.5 was 12 px off at 1.5."""
    scene, cam, mesh, _ = base()
    keyed_camera(scene, cam, mesh)
    frame_to(scene, 1.5)
    assert scene.frame_current == 1 and scene.frame_subframe == pytest.approx(0.5)
    outcome = solve(keyframe=True)
    assert outcome.ok and outcome.level == "INFO", outcome.message
    keyed = sorted(k.co[0] for fc in fcurves(cam.data) if fc.data_path == "lens" for k in fc.keyframe_points)
    assert keyed == [1.0, 1.5]
    frame_to(scene, 1.5)
    assert blender_errors(scene, cam).max() < RIGHT_PX
    # The shared solve and a drag's release key at the subframe too.
    scene, cam, mesh, cameras = base(shared=True)
    keyed_camera(scene, cam, mesh)
    frame_to(scene, 1.5)
    outcome = addon("shared_lens").solve_shared(bpy.context, keyframe=True)
    assert outcome.ok, outcome.message
    frame_to(scene, 1.5)
    assert max(blender_errors(scene, c).max() - max(p.error for p in c.tltc.pins) for c in cameras) < RIGHT_PX
    session = addon("drag").DragSession(bpy.context, cam.tltc.pins[0])
    session.move_to((cam.tltc.pins[0].target[0] + 0.01, cam.tltc.pins[0].target[1]))
    outcome = session.confirm(bpy.context, keyframe=True)
    assert outcome.ok, outcome.message
    assert sorted(k.co[0] for fc in fcurves(cam) if fc.data_path == "location" for k in fc.keyframe_points)[:3] == [
        1.0, 1.0, 1.0]  # fmt: skip
    assert any(abs(k.co[0] - 1.5) < 1e-6 for fc in fcurves(cam) for k in fc.keyframe_points)


def test_pins_on_a_mesh_whose_modifiers_remove_vertices_are_refused(installed):
    """The pin named vertex 2 read the evaluated mesh's vertex 2, which is the mesh's vertex 4."""
    scene, cam, mesh, _ = base()
    mask(scene, cam, mesh)
    outcome = unchanged_by(cam, solve)
    assert outcome.code == "pin_vertices_renumbered" and "'Mask'" in outcome.message, outcome.message
    with pytest.raises(RuntimeError, match="removes or renumbers"):
        bpy.ops.tltc.solve_animation(frame_start=1, frame_end=4)
    mesh.modifiers["Mask"].show_viewport = False  # as the sentence says: then it solves
    assert solve().ok


def _mesh_with(kind, **settings):
    me = bpy.data.meshes.new(kind)
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=2.0)
    bmesh.ops.subdivide_edges(bm, edges=bm.edges[:], cuts=1, use_grid_fill=True)
    bm.to_mesh(me)
    bm.free()
    obj = bpy.data.objects.new(kind, me)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    mod = obj.modifiers.new(kind, kind)
    for name, value in settings.items():
        setattr(mod, name, value)
    if kind == "MULTIRES":
        with bpy.context.temp_override(object=obj, active_object=obj):
            bpy.ops.object.multires_subdivide(modifier=kind, mode="CATMULL_CLARK")
    bpy.context.view_layer.update()
    return obj


@pytest.mark.parametrize("kind, settings", [
    ("SUBSURF", {}), ("MULTIRES", {}), ("MIRROR", {"use_mirror_merge": True}), ("ARRAY", {"use_merge_vertices": True}),
    ("SOLIDIFY", {}), ("EDGE_SPLIT", {}), ("TRIANGULATE", {}), ("BEVEL", {}), ("DECIMATE", {"ratio": 0.5}),
    ("WELD", {"merge_threshold": 1.5}),
])  # fmt: skip
def test_which_modifiers_keep_the_vertex_numbers(empty_scene, kind, settings):
    """pins.KEEP_INDICES: after these, a mesh's first vertices are its own, in order (the nearest
    evaluated vertex to each of the mesh's is the one of its number); the others renumber them and
    are refused."""
    obj = _mesh_with(kind, **settings)
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    co = np.array([v.co for v in obj.data.vertices])
    evaluated = np.array([v.co for v in ev.data.vertices])
    pins = addon("pins")
    mod = pins.renumbering(obj, len(evaluated))
    if kind in pins.KEEP_INDICES:
        nearest = [int(np.argmin(np.linalg.norm(evaluated - c, axis=1))) for c in co]
        assert nearest == list(range(len(co))) and mod is None
    else:
        assert len(evaluated) != len(co) and mod is not None and mod.type == kind


def test_a_solve_not_done_leaves_no_record_of_the_last_success(installed):
    """After a refused solve, last_message and the pins' errors still described the previous success."""
    scene, cam, mesh, cameras = base(shared=True)

    def solved():
        assert solve().ok
        assert cam.tltc.last_message.startswith("Solved") and all(p.error >= 0.0 for p in cam.tltc.pins)

    solved()
    nudge_camera(cam)
    child_of_camera(scene, cam, mesh)
    unchanged_by(cam, solve)  # Solve Camera
    mesh.constraints[0].mute = True
    solved()
    mesh.constraints[0].mute = False
    unchanged_by(cam, lambda: animate("PER_FRAME", (1, 2)))  # a run refused once keyed
    mesh.constraints[0].mute = True
    solved()
    unchanged_by(cam, lambda: animate("PER_FRAME", (2, 1)))  # a run refused before it starts
    solved()
    with pytest.raises(RuntimeError):
        bpy.ops.tltc.solve_animation(frame_start=2, frame_end=1)
    assert record_cleared(cam, cam.tltc.last_message) and "is empty" in cam.tltc.last_message
    solved()
    mesh.constraints[0].mute = False
    outcome = unchanged_by(cam, lambda: addon("shared_lens").solve_shared(bpy.context, keyframe=False))
    assert record_cleared(cameras[1], outcome.message)
    mesh.constraints[0].mute = True
    solved()
    mesh.constraints[0].mute = False
    session = addon("drag").DragSession(bpy.context, cam.tltc.pins[0])
    target = tuple(cam.tltc.pins[0].target)
    session.move_to((target[0] + 0.01, target[1]))
    outcome = session.confirm(bpy.context, keyframe=False)
    assert not outcome.ok and outcome.code == "written_differs" and record_cleared(cam, outcome.message)
    assert tuple(cam.tltc.pins[0].target) == target


def test_a_target_moved_without_a_key_stays_where_it_was_put(installed):
    """The check evaluates the frame again, which puts keyed values back: the pins' targets the
    solve read are set again, so a target moved by hand (not keyed) is not lost by solving."""
    scene, cam, mesh, _ = base()
    pin = cam.tltc.pins[3]
    moved = (pin.target[0] + 0.004, pin.target[1] - 0.003)
    pin.target = moved
    outcome = solve()
    assert outcome.ok, outcome.message
    assert tuple(pin.target) == pytest.approx(moved, abs=1e-7)
    assert np.abs(blender_errors(scene, cam) - np.array([p.error for p in cam.tltc.pins])).max() < RIGHT_PX


def test_a_keyed_channel_not_solved_changed_without_a_key_is_refused(installed):
    """The lens (keyed) changed by hand and held: a pose solved for it would be off once the keys put
    the lens back."""
    scene, cam, mesh, _ = base()
    keyed_camera(scene, cam, mesh)
    cam.data.lens = 35.0  # the truth's, not keyed
    cam.tltc.solve_focal = False
    outcome = unchanged_by(cam, solve)
    assert "focal length, not solved, was changed without a key" in outcome.message, outcome.message
    cam.data.keyframe_insert("lens", frame=1)  # keyed as the sentence says: then it solves
    outcome = solve()
    assert outcome.ok and outcome.level == "INFO", outcome.message
    frame_to(scene, 1)
    assert blender_errors(scene, cam).max() < RIGHT_PX


def test_a_frame_not_kept_gets_back_the_keys_it_had(installed):
    """The run replaces the keys in its range; on a frame not kept the keys it replaced come back,
    every property as it was (one between two frames too), and the run's key there goes."""
    scene, cam, mesh, _ = base()
    keyed_influence(scene, cam, mesh)
    for f, x in ((3.0, 9.0), (3.3, 9.5), (6.0, 10.0)):
        cam.location.x = x
        cam.keyframe_insert("location", index=0, frame=f)
    location = [fc for fc in fcurves(cam) if fc.data_path == "location" and fc.array_index == 0][0]
    location.keyframe_points[1].interpolation = "LINEAR"
    before = keys_state(cam)
    frame_to(scene, 1)
    outcome = animate("PER_FRAME", (1, 4))
    assert outcome.ok and [u.frame for u in outcome.undone] == [2, 3, 4], outcome.message
    after = keys_state(cam)
    old = [e for e in before if e[0] == "location" and e[1] == 0][0][3]
    new = [e for e in after if e[0] == "location" and e[1] == 0][0][3]
    # The run's key at frame 1, the rest as they were (automatic handles follow their new neighbour).
    assert [(p[0], *p[3:]) for p in new[1:]] == [(p[0], *p[3:]) for p in old] and new[0][0][0] == 1.0
    for path, index, _mods, points in after:
        if path in ("location", "rotation_euler") and (path, index) != ("location", 0):
            assert [p[0][0] for p in points] == [1.0]  # new channels: the frame kept only
    frame_to(scene, 1)
    assert blender_errors(scene, cam).max() < RIGHT_PX
