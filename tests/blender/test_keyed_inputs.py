"""A keyed target moved without a key (dragged, or set by hand) and then solved: the next frame change
puts the target's key back. Keying the solve keys the moved target with the camera, so both hold;
without keying it is a WARNING that says so. Checked with Blender's own projection after leaving the
frame and coming back."""

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

from scenes import add_camera, add_mesh, addon, aim, box_points, pin_pixel_errors, pin_world


@pytest.fixture
def keyed_shot(empty_scene, rng):
    """Pins whose targets are keyed on frames 1-5 where a camera moving along x sees them; the
    camera at frame 3, a little off, unkeyed."""
    scene = empty_scene
    scene.frame_start, scene.frame_end = 1, 5
    obj = add_mesh("Points", box_points(rng, 10))
    cam = add_camera()
    for i in range(10):
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex = f"P{i}", obj, i
    for f in range(1, 6):
        scene.frame_set(f)
        aim(cam, (7.0 + 0.2 * f, -6.0, 4.0))
        for pin in cam.tltc.pins:
            v = world_to_camera_view(scene, cam, Vector(pin_world(obj, pin.vertex)))
            pin.target = (v.x, v.y)
            pin.keyframe_insert("target", frame=f)
    scene.frame_set(3)
    aim(cam, (7.5, -6.1, 4.1))
    bpy.context.view_layer.update()
    return scene, cam


def come_back(scene):
    scene.frame_set(4)
    scene.frame_set(3)


def test_a_dragged_keyed_target_is_keyed_with_the_camera(keyed_shot):
    scene, cam = keyed_shot
    pin = cam.tltc.pins[0]
    session = addon("drag").DragSession(bpy.context, pin)
    x, y = pin.target
    session.move_to((x + 0.02, y + 0.01))
    outcome = session.confirm(bpy.context, keyframe=True)
    assert outcome.ok, outcome.message
    dragged = tuple(pin.target)
    reported = np.array([p.error for p in cam.tltc.pins])
    come_back(scene)
    assert tuple(pin.target) == pytest.approx(dragged, abs=1e-7)  # its key was set where it was dragged
    assert pin_pixel_errors(scene, cam) == pytest.approx(reported, abs=0.06)


def test_solve_camera_keys_a_keyed_target_moved_by_hand(keyed_shot):
    scene, cam = keyed_shot
    pin = cam.tltc.pins[1]
    x, y = pin.target
    pin.target = (x - 0.004, y + 0.003)
    moved = tuple(pin.target)
    outcome = addon("actions").solve_camera(bpy.context, keyframe=True)
    assert outcome.ok, outcome.message
    reported = np.array([p.error for p in cam.tltc.pins])
    come_back(scene)
    assert tuple(pin.target) == pytest.approx(moved, abs=1e-7)
    assert pin_pixel_errors(scene, cam) == pytest.approx(reported, abs=0.06)


def test_without_keying_a_moved_keyed_target_is_a_warning(keyed_shot):
    scene, cam = keyed_shot
    pin = cam.tltc.pins[1]
    x, y = pin.target
    pin.target = (x - 0.004, y + 0.003)
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok and outcome.level == "WARNING" and outcome.code == "targets_not_keyed", outcome.message
    assert "'P1'" in outcome.message and "moved without a key" in outcome.message


def keyed_camera(cam, frames=(1, 5)):
    for f in frames:
        cam.keyframe_insert("location", frame=f, group="Object Transforms")
        cam.keyframe_insert("rotation_euler", frame=f, group="Object Transforms")


@pytest.mark.parametrize("path", ["solve", "PER_FRAME", "FIXED"])
@pytest.mark.parametrize("how", ["muted curve", "muted group"])
def test_keys_into_muted_fcurves_are_refused(keyed_shot, path, how):
    """Keys in a muted F-curve are never evaluated: the solve would say keyed, and every other frame
    would show the last value written."""
    scene, cam = keyed_shot
    keyed_camera(cam)
    curves = [fc for fc in addon("versions").fcurves(cam) if fc.data_path == "location"]
    if how == "muted curve":
        curves[0].mute = True
    else:
        curves[0].group.mute = True
    before = [tuple(k.co) for fc in addon("versions").fcurves(cam) for k in fc.keyframe_points]
    if path == "solve":
        outcome = addon("actions").solve_camera(bpy.context, keyframe=True)
    else:
        outcome = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=5, lens_mode=path)
    assert not outcome.ok and outcome.code == "muted_fcurves", outcome.message
    assert "location[0]" in outcome.message and "muted" in outcome.message
    assert [tuple(k.co) for fc in addon("versions").fcurves(cam) for k in fc.keyframe_points] == before


@pytest.mark.parametrize("path", ["solve", "PER_FRAME", "FIXED"])
def test_keys_into_a_locked_group_are_refused(keyed_shot, path):
    scene, cam = keyed_shot
    keyed_camera(cam)
    next(fc for fc in addon("versions").fcurves(cam) if fc.data_path == "location").group.lock = True
    before = [tuple(k.co) for fc in addon("versions").fcurves(cam) for k in fc.keyframe_points]
    if path == "solve":
        outcome = addon("actions").solve_camera(bpy.context, keyframe=True)
    else:
        outcome = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=5, lens_mode=path)
    assert not outcome.ok and outcome.code == "locked_fcurves", outcome.message
    assert "locked group" in outcome.message
    assert [tuple(k.co) for fc in addon("versions").fcurves(cam) for k in fc.keyframe_points] == before


def frame_errors(scene, cam, frames):
    out = {}
    for f in frames:
        scene.frame_set(f)
        out[f] = float(pin_pixel_errors(scene, cam).max())
    return out


@pytest.mark.parametrize("lens_mode", ["PER_FRAME", "FIXED", "ZOOM"])
def test_keyed_delta_transforms_are_each_frames_own(keyed_shot, lens_mode):
    """The camera's delta location keyed (0 at frame 1, 1 m down y at 5): each frame is written
    through its own delta, so Blender's camera is on its pins on every frame."""
    scene, cam = keyed_shot
    scene.frame_set(1)
    cam.delta_location = (0.0, 0.0, 0.0)
    cam.keyframe_insert("delta_location", frame=1)
    cam.delta_location = (0.0, -1.0, 0.0)
    cam.keyframe_insert("delta_location", frame=5)
    scene.frame_set(1)
    outcome = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=5, lens_mode=lens_mode)
    assert outcome.ok and not getattr(outcome, "undone", []), outcome.message
    errors = frame_errors(scene, cam, range(1, 6))
    assert max(errors.values()) < 0.06, errors


@pytest.mark.parametrize("lens_mode", ["PER_FRAME", "FIXED"])
def test_a_parent_keyed_to_shear_the_camera_is_named_on_the_frames_it_shears(keyed_shot, lens_mode):
    """A parent whose scale is keyed uneven shears the turned camera from frame 2 on: those frames
    are not solved and the report says the camera is sheared there; frame 1 is right."""
    scene, cam = keyed_shot
    rig = bpy.data.objects.new("Rig", None)
    scene.collection.objects.link(rig)
    for f in (1, 5):
        rig.scale = (1.0 + 0.06 * (f - 1), 1.0, 1.0)
        rig.keyframe_insert("scale", frame=f)
    scene.frame_set(1)
    world = cam.matrix_world.copy()
    cam.parent = rig
    cam.matrix_world = world
    bpy.context.view_layer.update()
    outcome = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=5, lens_mode=lens_mode)
    assert outcome.level == "WARNING" and "sheared" in outcome.message, outcome.message
    assert "something else in the scene" not in outcome.message, outcome.message
    if outcome.ok:
        assert frame_errors(scene, cam, [1])[1] < 0.06


@pytest.mark.parametrize("lens_mode", ["PER_FRAME", "FIXED"])
def test_a_run_says_when_the_lens_it_keys_is_shared(keyed_shot, lens_mode):
    scene, cam = keyed_shot
    other = bpy.data.objects.new("Other", cam.data)
    scene.collection.objects.link(other)
    outcome = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=5, lens_mode=lens_mode)
    assert outcome.ok and outcome.level == "WARNING", outcome.message
    assert f"camera data '{cam.data.name}' is shared" in outcome.message


def test_a_stopped_run_names_single_frames_as_frames(keyed_shot):
    scene, cam = keyed_shot
    run = addon("runs").prepare(bpy.context, frame_start=1, frame_end=5, mode="KEYED",
                                         lens_mode="PER_FRAME")  # fmt: skip
    for _ in range(4):
        run.step(bpy.context)
    outcome = run.finish(stopped=True)
    assert "frame 5 untouched" in outcome.message and "5-5" not in outcome.message, outcome.message


def sorting_modifier(obj):
    """A Geometry Nodes modifier that sorts the mesh's vertices by -x: as many vertices, other numbers."""
    tree = bpy.data.node_groups.new("Sort", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    nodes, links = tree.nodes, tree.links
    given, out = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    sort = nodes.new("GeometryNodeSortElements")
    position, split, negate = nodes.new("GeometryNodeInputPosition"), nodes.new("ShaderNodeSeparateXYZ"), \
        nodes.new("ShaderNodeMath")  # fmt: skip
    negate.operation = "MULTIPLY"
    negate.inputs[1].default_value = -1.0
    links.new(given.outputs[0], sort.inputs["Geometry"])
    links.new(position.outputs[0], split.inputs[0])
    links.new(split.outputs["X"], negate.inputs[0])
    links.new(negate.outputs[0], sort.inputs["Sort Weight"])
    links.new(sort.outputs[0], out.inputs[0])
    obj.modifiers.new("Sort", "NODES").node_group = tree
    bpy.context.view_layer.update()


def test_a_modifier_that_renumbers_vertices_is_named_where_the_pins_do_not_fit(empty_scene, rng):
    """Pins placed on the mesh's own vertices, then a Geometry Nodes modifier sorts them (their
    number unchanged): the pins now read other vertices and cannot be matched; the report names the
    modifier as what to check."""
    scene = empty_scene
    obj = add_mesh("Set", box_points(rng, 12))
    cam = add_camera()
    aim(cam, (7.0, -6.0, 4.0))
    for i in range(12):
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex = f"S{i}", obj, i
        v = world_to_camera_view(scene, cam, obj.matrix_world @ obj.data.vertices[i].co)
        pin.target = (v.x, v.y)
    sorting_modifier(obj)
    cam.tltc.robust = False
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert not outcome.ok or outcome.level == "WARNING", outcome.message
    assert "'Set' has modifier 'Sort'" in outcome.message and "renumber" in outcome.message, outcome.message
