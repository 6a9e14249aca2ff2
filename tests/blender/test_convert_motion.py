"""Convert Motion (issue 21): the camera's motion handed to its tracked object and back. Judged by
Blender's own projection (world_to_camera_view after frame_set) of the object's vertices, before
and after, on every frame of the range."""

import math

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Euler, Vector

from scenes import add_camera, add_mesh, addon, aim, fcurves, pixel_projection

FRAMES = (5, 25)
NOW = 12


def vertices_world(obj):
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    return [ev.matrix_world @ v.co for v in ev.data.vertices]


def projections(scene, cam, obj, frames):
    out = {}
    for f in frames:
        scene.frame_set(f)
        out[f] = pixel_projection(scene, cam, vertices_world(obj))
    return out


def keys(id_data):
    """Every key of id_data's F-curves: {(path, index): ((frame, value), ...)}."""
    return {(fc.data_path, fc.array_index): tuple(tuple(kp.co) for kp in fc.keyframe_points) for fc in fcurves(id_data)}


def channels_at(scene, obj, frames):
    path = addon("channels").rotation_path(obj)
    out = []
    for f in frames:
        scene.frame_set(f)
        out.append([*obj.location, *getattr(obj, path)])
    return np.array(out)


@pytest.fixture
def shot(empty_scene):
    """A camera flying past a still, scaled mesh in quaternion mode, keyed over 1-40."""
    scene = empty_scene
    scene.frame_start, scene.frame_end = 1, 40
    rng = np.random.default_rng(21)
    head = add_mesh("Head", rng.uniform(-1.0, 1.0, (16, 3)), location=(0.3, -0.2, 0.5))
    head.rotation_mode = "QUATERNION"
    head.rotation_quaternion = Euler((0.3, -0.2, 0.8)).to_quaternion()
    head.scale = (1.4, 0.7, 1.1)
    cam = add_camera(lens=40.0)
    for f in (1, 20, 40):
        t = (f - 1) / 39.0
        aim(cam, (9.0 * math.cos(1.2 * t), -9.0 + 4.0 * t, 2.0 + 1.5 * t), target=(0.2 * t, 0.0, 0.3), roll=0.1 * t)
        cam.keyframe_insert("location", frame=f)
        cam.keyframe_insert("rotation_euler", frame=f)
    cam.tltc.tracked_object = head
    scene.frame_set(NOW)
    return scene, cam, head


def convert(to, frames=FRAMES):
    return bpy.ops.tltc.convert_motion(to=to, frame_start=frames[0], frame_end=frames[1])


def test_to_object_keeps_the_view_and_holds_the_camera(shot):
    scene, cam, head = shot
    inside = range(FRAMES[0], FRAMES[1] + 1)
    before = projections(scene, cam, head, inside)
    scene.frame_set(NOW)
    held = np.array(cam.matrix_world)
    outside = keys(cam)
    assert convert("OBJECT") == {"FINISHED"}, cam.tltc.last_message
    assert scene.frame_current == NOW
    assert cam.tltc.last_message.startswith("Converted the motion of camera 'Camera' into 'Head' over frames 5-25")
    after = projections(scene, cam, head, inside)
    worst = max(float(np.abs(after[f] - before[f]).max()) for f in inside)
    assert worst < 1e-3, worst
    for f in inside:  # the camera holds its pose of the current frame
        scene.frame_set(f)
        assert np.allclose(np.array(cam.matrix_world), held, atol=1e-5)
    # Keys outside the range are as they were; inside, one a frame.
    for key, points in keys(cam).items():
        frames = [p[0] for p in points]
        assert [p for p in points if not FRAMES[0] <= p[0] <= FRAMES[1]] == \
            [p for p in outside[key] if not FRAMES[0] <= p[0] <= FRAMES[1]]  # fmt: skip
        assert [f for f in frames if FRAMES[0] <= f <= FRAMES[1]] == list(map(float, inside))
    assert head.rotation_mode == "QUATERNION" and tuple(head.scale) == pytest.approx((1.4, 0.7, 1.1))


def test_round_trip_returns_the_camera_motion(shot):
    scene, cam, head = shot
    inside = range(FRAMES[0], FRAMES[1] + 1)
    camera_before = channels_at(scene, cam, inside)
    head_before = channels_at(scene, head, inside)
    scene.frame_set(NOW)
    assert convert("OBJECT") == {"FINISHED"}
    moved = channels_at(scene, head, inside)
    assert np.ptp(moved, axis=0).max() > 0.1  # the object moves now
    scene.frame_set(NOW)
    assert convert("CAMERA") == {"FINISHED"}, cam.tltc.last_message
    camera_after = channels_at(scene, cam, inside)
    head_after = channels_at(scene, head, inside)
    scale = np.abs(camera_before).max()
    assert np.abs(camera_after - camera_before).max() <= 1e-5 * scale
    assert np.abs(head_after - head_before).max() <= 1e-5 * max(1.0, np.abs(head_before).max())


def test_through_an_animated_parent_and_delta_transforms(shot):
    scene, cam, head = shot
    rig = bpy.data.objects.new("Rig", None)
    scene.collection.objects.link(rig)
    rig.location, rig.rotation_euler, rig.scale = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (2.0, 2.0, 2.0)
    rig.keyframe_insert("location", frame=1)
    rig.keyframe_insert("rotation_euler", frame=1)
    rig.location, rig.rotation_euler = (0.5, 1.0, -0.2), (0.0, 0.2, 1.0)
    rig.keyframe_insert("location", frame=40)
    rig.keyframe_insert("rotation_euler", frame=40)
    head.parent = rig
    head.delta_location = (0.1, 0.0, -0.1)
    head.delta_rotation_quaternion = Euler((0.0, 0.1, 0.0)).to_quaternion()
    inside = range(FRAMES[0], FRAMES[1] + 1)
    before = projections(scene, cam, head, inside)
    scene.frame_set(NOW)
    assert convert("OBJECT") == {"FINISHED"}, cam.tltc.last_message
    after = projections(scene, cam, head, inside)
    assert max(float(np.abs(after[f] - before[f]).max()) for f in inside) < 1e-3
    # and back onto the camera, which is held no more
    scene.frame_set(NOW)
    assert convert("CAMERA") == {"FINISHED"}, cam.tltc.last_message
    again = projections(scene, cam, head, inside)
    assert max(float(np.abs(again[f] - before[f]).max()) for f in inside) < 1e-3


def test_one_undo_step(shot):
    scene, cam, head = shot
    before = (keys(cam), keys(head), tuple(head.location))
    bpy.ops.ed.undo_push(message="before")
    assert convert("OBJECT") == {"FINISHED"}
    bpy.ops.ed.undo_push(message="after")
    bpy.ops.ed.undo()
    cam, head = bpy.data.objects["Camera"], bpy.data.objects["Head"]
    assert (keys(cam), keys(head), tuple(head.location)) == before


def _state(cam, head):
    return (keys(cam), keys(head), tuple(cam.location), tuple(head.location), tuple(head.rotation_quaternion),
            tuple(head.scale))  # fmt: skip


def _no_object(scene, cam, head):
    cam.tltc.tracked_object = None


def _child_of_camera(scene, cam, head):
    head.parent = cam


def _driven(scene, cam, head):
    head.driver_add("location", 0).driver.expression = "0.3"


def _locked(scene, cam, head):
    for fc in fcurves(cam):
        if fc.data_path == "location":
            fc.lock = True


def _constrained(scene, cam, head):
    c = head.constraints.new("COPY_LOCATION")
    c.target = bpy.data.objects.new("Target", None)
    scene.collection.objects.link(c.target)
    c.target.location = (3.0, 0.0, 0.0)


@pytest.mark.parametrize(
    "code, spoil",
    [
        ("no_tracked_object", _no_object),
        ("moves_with", _child_of_camera),
        ("driven", _driven),
        ("locked_fcurves", _locked),
        ("constrained", _constrained),
    ],
)
def test_refusals_leave_the_scene_as_it_was(shot, code, spoil):
    scene, cam, head = shot
    spoil(scene, cam, head)
    bpy.context.view_layer.update()
    before = _state(cam, head)
    outcome = addon("motion").convert(bpy.context, to="OBJECT", frame_start=FRAMES[0], frame_end=FRAMES[1])
    assert not outcome.ok and outcome.code == code, outcome.message
    assert outcome.message.endswith(tuple("abcdefghijklmnopqrstuvwxyz)")), outcome.message
    assert _state(cam, head) == before and scene.frame_current == NOW


def test_an_fcurve_modifier_is_caught_after_the_write_and_everything_put_back(shot):
    scene, cam, head = shot
    head.keyframe_insert("rotation_quaternion", frame=1)
    for fc in fcurves(head):
        if fc.data_path == "rotation_quaternion" and fc.array_index == 1:
            fc.modifiers.new("NOISE").strength = 0.5
    scene.frame_set(NOW)
    before = _state(cam, head)
    outcome = addon("motion").convert(bpy.context, to="OBJECT", frame_start=FRAMES[0], frame_end=FRAMES[1])
    assert not outcome.ok and outcome.code == "convert_missed", outcome.message
    assert "modifier (Noise)" in outcome.message and "every key is as it was" in outcome.message
    assert _state(cam, head) == before


def test_an_animated_scale_cannot_be_handed_to_the_camera(shot):
    scene, cam, head = shot
    head.scale = (1.0, 1.0, 1.0)
    head.keyframe_insert("scale", frame=5)
    head.scale = (1.0, 2.0, 1.0)
    head.keyframe_insert("scale", frame=25)
    scene.frame_set(NOW)
    before = _state(cam, head)
    outcome = addon("motion").convert(bpy.context, to="CAMERA", frame_start=FRAMES[0], frame_end=FRAMES[1])
    assert not outcome.ok and outcome.code == "not_rigid", outcome.message
    assert _state(cam, head) == before


def test_the_panel_shows_the_tracked_object_and_the_two_conversions(shot):
    scene, cam, head = shot

    class Layout:
        def __init__(self):
            self.calls, self.enabled = [], True

        def column(self, **_kw):
            return self

        def row(self, **_kw):
            return self

        def prop(self, data, name, **_kw):
            self.calls.append(("prop", name))

        def operator(self, name, **kw):
            self.calls.append(("operator", name, kw.get("text")))
            return type("Op", (), {})()

    layout = Layout()
    addon("panel")._draw_motion(layout, cam.tltc)
    assert ("prop", "tracked_object") in layout.calls
    assert [c[2] for c in layout.calls if c[0] == "operator"] == ["Motion to Object", "Motion to Camera"]
    assert Vector(head.location) == Vector((0.3, -0.2, 0.5))


def _still_camera_and_turning_cube(scene, camera_euler, cube_path):
    """A camera held still, and a cube (under a turned empty: its matrix a float32 product) keyed
    along `cube_path` [(frame, location, quaternion)]; the camera tracks it."""
    cam = add_camera(lens=35.0)
    cam.location, cam.rotation_euler = (10.0, 0.0, 0.0), camera_euler
    cube = add_mesh("Cube", [(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    rig = bpy.data.objects.new("Rig", None)
    scene.collection.objects.link(rig)
    rig.rotation_euler = (0.35, -0.5, 0.7)
    cube.parent = rig
    cube.rotation_mode = "QUATERNION"
    for f, loc, q in cube_path:
        cube.location, cube.rotation_quaternion = loc, q
        cube.keyframe_insert("location", frame=f)
        cube.keyframe_insert("rotation_quaternion", frame=f)
    cam.tltc.tracked_object = cube
    return cam, cube


def test_a_camera_near_an_euler_gimbal_lock_takes_the_motion_exactly(empty_scene):
    scene = empty_scene
    q0, q1 = (1.0, 0.0, 0.0, 0.0), tuple(Euler((0.02, 0.04, 0.03)).to_quaternion())
    cam, cube = _still_camera_and_turning_cube(scene, (0.17, math.radians(89.5), 0.09),
                                               [(1, (0, 0, 0), q0), (20, (0, 0, 0), q1)])  # fmt: skip
    aim_at = Vector((0.0, 0.0, 0.0)) - cam.location
    cam.rotation_euler = aim_at.to_track_quat("-Z", "Y").to_euler("XYZ")
    cam.rotation_euler.y = math.radians(89.5)  # the middle angle near 90 degrees: XYZ's gimbal lock
    frames = range(1, 21)
    before = projections(scene, cam, cube, frames)
    scene.frame_set(1)
    assert convert("CAMERA", (1, 20)) == {"FINISHED"}, cam.tltc.last_message
    after = projections(scene, cam, cube, frames)
    assert max(float(np.abs(after[f] - before[f]).max()) for f in frames) < 1e-3


def test_an_object_passing_beside_the_camera_converts(empty_scene):
    """A cube drives past the camera's side: on some frames its corners are just in front of the camera's
    plane and far off the frame, where a pixel is unbounded. The after-write check measures the rays'
    turn, so it converts; in view, nothing moves."""
    scene = empty_scene
    scene.frame_start, scene.frame_end = 1, 30
    cam = add_camera(lens=35.0)
    cam.location, cam.rotation_euler = (0.0, -10.0, 1.5), (math.radians(88), 0.0, 0.0)
    cube = add_mesh("Cube", [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    for f, loc, turn in ((1, (-3.0, 15.0, 0.5), 10.0), (30, (3.0, -14.0, 0.5), -10.0)):
        cube.location, cube.rotation_euler = loc, (0.0, 0.0, math.radians(turn))
        cube.keyframe_insert("location", frame=f)
        cube.keyframe_insert("rotation_euler", frame=f)
    cam.tltc.tracked_object = cube
    frames = range(1, 31)
    seen = []
    for f in frames:
        scene.frame_set(f)
        views = [world_to_camera_view(scene, cam, cube.matrix_world @ v.co) for v in cube.data.vertices]
        if all(v.z > 1.0 and -1 < v.x < 2 and -1 < v.y < 2 for v in views):
            seen.append(f)
    before = projections(scene, cam, cube, seen)
    scene.frame_set(1)
    assert convert("CAMERA", (1, 30)) == {"FINISHED"}, cam.tltc.last_message
    after = projections(scene, cam, cube, seen)
    assert len(seen) >= 10
    assert max(float(np.abs(after[f] - before[f]).max()) for f in seen) < 1e-3


def test_the_movers_own_keyed_scale_stays_and_a_shared_action_is_refused(shot):
    scene, cam, head = shot
    head.scale = (1.0, 1.0, 1.0)
    head.keyframe_insert("scale", frame=1)
    head.scale = (1.3, 1.0, 1.0)
    head.keyframe_insert("scale", frame=40)
    scene.frame_set(NOW)
    inside = range(FRAMES[0], FRAMES[1] + 1)
    before = projections(scene, cam, head, inside)
    scene.frame_set(NOW)
    assert convert("OBJECT") == {"FINISHED"}, cam.tltc.last_message  # its own scale, keyed, is kept
    after = projections(scene, cam, head, inside)
    assert max(float(np.abs(after[f] - before[f]).max()) for f in inside) < 1e-3
    twin = bpy.data.objects.new("Twin", None)
    scene.collection.objects.link(twin)
    twin.animation_data_create().action = cam.animation_data.action
    scene.frame_set(NOW)
    state = _state(cam, head)
    outcome = addon("motion").convert(bpy.context, to="CAMERA", frame_start=FRAMES[0], frame_end=FRAMES[1])
    assert not outcome.ok and outcome.code == "shared_action" and "'Twin'" in outcome.message, outcome.message
    assert _state(cam, head) == state
