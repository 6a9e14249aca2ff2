"""Object tracking through the lens (issue 21): cam.tltc.solve_for OBJECT solves the tracked object's
pose with the camera held. The truth is a keyed object; its pins' targets are Blender's own projection
(world_to_camera_view) of its vertices plus 0.5 px of noise; the truth is cleared before solving, and
everything is judged again after frame_set, from what Blender evaluates."""

import math

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Euler, Matrix, Vector

from scenes import add_camera, add_mesh, addon, aim, fcurves

W, H = 1280, 720
NOISE_PX = 0.5
LENS = 42.0


def truth_pose(f, n):
    """The object's true world matrix at frame f of n: a head turning and drifting."""
    t = (f - 1) / max(n - 1, 1)
    loc = Vector((0.6 * math.sin(2.0 * t), 0.3 * t, 0.25 * math.cos(3.0 * t)))
    rot = Euler((0.4 * math.sin(2.5 * t), 0.6 * t - 0.3, 0.5 * math.sin(1.5 * t + 0.3)), "XYZ")
    return Matrix.LocRotScale(loc, rot, Vector((1.0, 1.0, 1.0)))


def key_truth(obj, frames):
    n = frames[-1]
    for f in frames:
        obj.matrix_world = truth_pose(f, n)
        obj.keyframe_insert("location", frame=f)
        obj.keyframe_insert("rotation_euler", frame=f)


def key_targets(scene, cam, obj, frames, rng):
    """Each pin's target keyed on every frame at Blender's projection of its vertex, plus noise."""
    for f in frames:
        scene.frame_set(f)
        dg = bpy.context.evaluated_depsgraph_get()
        for pin in cam.tltc.pins:
            ev = pin.object.evaluated_get(dg)
            v = world_to_camera_view(scene, cam, ev.matrix_world @ ev.data.vertices[pin.vertex].co)
            noise = rng.normal(0.0, NOISE_PX / math.sqrt(2.0), 2) / (W, H)  # 0.5 px rms in the image
            pin.target = (v.x + noise[0], v.y + noise[1])
            pin.keyframe_insert("target", frame=f)


def add_pins(cam, obj, indices):
    for i in indices:
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex = f"{obj.name}:{i}", obj, i


def clear_keys(obj):
    obj.animation_data_clear()


def relative_errors(scene, cam, obj, frames, n=100):
    """Per frame: (rotation error in degrees of the object's pose relative to the camera, position
    error as a fraction of its distance), as Blender evaluates both after frame_set (the truth of a
    shot of n frames)."""
    rot, pos = [], []
    for f in frames:
        scene.frame_set(f)
        C = np.array(cam.matrix_world)
        got = np.linalg.inv(C) @ np.array(obj.matrix_world)
        want = np.linalg.inv(C) @ np.array(truth_pose(f, n))
        R = got[:3, :3].T @ want[:3, :3]
        rot.append(math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0)))))
        pos.append(float(np.linalg.norm(got[:3, 3] - want[:3, 3]) / np.linalg.norm(want[:3, 3])))
    return np.array(rot), np.array(pos)


@pytest.fixture
def head_shot(empty_scene):
    """A locked-off camera (lens 42 mm) looking at a keyed, turning 'Head' of 16 vertices (about a third of
    the frame) over 100 frames,
    its pins' targets keyed; the head's keys then cleared and the head left at the origin, the lens at 35."""
    scene = empty_scene
    frames = list(range(1, 101))
    scene.frame_start, scene.frame_end = frames[0], frames[-1]
    rng = np.random.default_rng(2101)
    head = add_mesh("Head", rng.uniform(-0.9, 0.9, (16, 3)))
    head.rotation_mode = "XYZ"
    cam = add_camera(lens=LENS)
    aim(cam, (1.0, -6.0, 1.2), target=(0.2, 0.1, 0.0), roll=0.05)
    key_truth(head, frames)
    add_pins(cam, head, range(16))
    key_targets(scene, cam, head, frames, rng)
    clear_keys(head)
    head.location, head.rotation_euler = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    cam.data.lens = 35.0
    settings = cam.tltc
    settings.tracked_object = head
    settings.solve_for = "OBJECT"
    scene.frame_set(1)
    return scene, cam, head, frames


def test_a_locked_off_camera_tracks_the_object_with_one_lens(head_shot):
    scene, cam, head, frames = head_shot
    before = np.array(cam.matrix_world)
    cam.tltc.lens_mode = "FIXED"
    result = bpy.ops.tltc.solve_animation(frame_start=frames[0], frame_end=frames[-1])
    assert result == {"FINISHED"}, cam.tltc.last_message
    assert "Head" in cam.tltc.last_message
    assert np.array_equal(np.array(cam.matrix_world), before)  # the camera held
    assert not any(fc.data_path in ("location", "rotation_euler") for fc in fcurves(cam))
    rot, pos = relative_errors(scene, cam, head, frames)
    assert cam.data.lens == pytest.approx(LENS, rel=0.002)
    assert rot.max() < 0.25, rot.max()
    assert pos.max() < 0.005, pos.max()
    keyed = {fc.data_path for fc in fcurves(head)}
    assert keyed == {"location", "rotation_euler"}


def test_per_frame_lens_keys_the_object_and_the_lens(head_shot):
    scene, cam, head, frames = head_shot
    cam.tltc.solve_focal = False
    cam.data.lens = LENS
    cam.tltc.lens_mode = "PER_FRAME"
    result = bpy.ops.tltc.solve_animation(frame_start=1, frame_end=20)
    assert result == {"FINISHED"}, cam.tltc.last_message
    rot, pos = relative_errors(scene, cam, head, frames[:20])
    assert rot.max() < 0.25 and pos.max() < 0.005, (rot.max(), pos.max())
    scene.frame_set(21)  # keys outside the range: none were there, none are made
    assert all(kp.co[0] <= 20.0 + 1e-6 for fc in fcurves(head) for kp in fc.keyframe_points)


def test_solve_camera_moves_only_the_object_and_checks_it(head_shot):
    scene, cam, head, frames = head_shot
    scene.frame_set(30)
    before = np.array(cam.matrix_world)
    result = bpy.ops.tltc.solve()
    assert result == {"FINISHED"}, cam.tltc.last_message
    assert "'Head' (seen by camera 'Camera')" in cam.tltc.last_message
    assert np.array_equal(np.array(cam.matrix_world), before)
    rot, pos = relative_errors(scene, cam, head, [30])
    # one frame of 16 pins with 0.5 px noise, the lens solved with it
    assert rot[0] < 0.5 and pos[0] < 0.02, (rot, pos)
    bpy.ops.ed.undo_push(message="solved")


def test_pins_not_on_the_object_are_left_out_and_counted(head_shot):
    scene, cam, head, frames = head_shot
    wall = add_mesh("Wall", [(-2.0, 2.0, -1.0), (2.0, 2.0, -1.0), (2.0, 2.0, 1.0)])
    add_pins(cam, wall, range(3))
    child = add_mesh("Nose", [(0.0, -0.6, 0.0)])
    child.parent = head
    add_pins(cam, child, [0])
    scene.frame_set(30)
    dg = bpy.context.evaluated_depsgraph_get()
    ev = child.evaluated_get(dg)
    v = world_to_camera_view(scene, cam, ev.matrix_world @ ev.data.vertices[0].co)
    cam.tltc.pins[-1].target = (v.x, v.y)  # where it is now: moves with the head
    result = bpy.ops.tltc.solve()
    assert result == {"FINISHED"}, cam.tltc.last_message
    assert "3 pins or lines not on 'Head' or its children left out" in cam.tltc.last_message


def test_refusals_name_the_object_and_leave_the_scene(head_shot):
    scene, cam, head, frames = head_shot
    scene.frame_set(10)
    saved = (tuple(head.location), tuple(head.rotation_euler))
    solve = addon("actions").solve_camera
    con = head.constraints.new("COPY_LOCATION")
    con.target = cam
    out = solve(bpy.context, keyframe=False)  # not evaluated yet: the check after writing finds it
    assert not out.ok and out.code == "written_differs", out.message
    assert "'Head' is unchanged" in out.message and "Copy Location" in out.message
    assert (tuple(head.location), tuple(head.rotation_euler)) == saved
    bpy.context.view_layer.update()
    out = solve(bpy.context, keyframe=False)
    assert not out.ok and out.code == "constrained" and "'Head'" in out.message, out.message
    head.constraints.remove(con)
    cam.tltc.solve_location = False
    out = solve(bpy.context, keyframe=False)
    assert not out.ok and out.code == "object_rotation_only", out.message
    cam.tltc.solve_location = True
    cam.tltc.tracked_object = None
    out = solve(bpy.context, keyframe=False)
    assert not out.ok and out.code == "no_tracked_object", out.message
    assert (tuple(head.location), tuple(head.rotation_euler)) == saved


def test_location_only_holds_the_rotation(head_shot):
    scene, cam, head, frames = head_shot
    scene.frame_set(40)
    head.matrix_world = truth_pose(40, 100)
    head.location = (head.location[0] + 0.2, head.location[1], head.location[2] - 0.1)
    rot_before = tuple(head.rotation_euler)
    cam.tltc.solve_rotation = False
    cam.tltc.solve_focal = False
    cam.data.lens = LENS
    assert bpy.ops.tltc.solve() == {"FINISHED"}, cam.tltc.last_message
    assert tuple(head.rotation_euler) == rot_before
    rot, pos = relative_errors(scene, cam, head, [40])
    assert pos[0] < 0.01, pos


def bits(obj):
    return np.array(obj.matrix_world).tobytes() + np.array(obj.location).tobytes() + bytes(
        np.array(obj.rotation_euler))


def project_pin(scene, cam, pin):
    dg = bpy.context.evaluated_depsgraph_get()
    ev = pin.object.evaluated_get(dg)
    v = world_to_camera_view(scene, cam, ev.matrix_world @ ev.data.vertices[pin.vertex].co)
    return np.array((v.x * W, v.y * H))


@pytest.fixture
def dragging(head_shot):
    """The head at its true pose of frame 50, the lens true and held, a static wall pinned too."""
    scene, cam, head, frames = head_shot
    scene.frame_set(50)
    head.matrix_world = truth_pose(50, 100)
    cam.data.lens = LENS
    cam.tltc.solve_focal = False
    wall = add_mesh("Wall", [(-2.0, 2.0, -1.0), (2.0, 2.0, -1.0), (2.0, 2.0, 1.0)])
    add_pins(cam, wall, range(3))
    bpy.context.view_layer.update()
    for pin in cam.tltc.pins[16:]:
        xy = project_pin(scene, cam, pin) / (W, H)
        pin.target = tuple(xy)
    return scene, cam, head, wall


def test_dragging_a_pin_on_the_object_moves_the_object_and_esc_puts_it_back(dragging):
    scene, cam, head, wall = dragging
    drag = addon("drag")
    cam_bits, head_bits = bits(cam), bits(head)
    wall_px = [project_pin(scene, cam, p) for p in cam.tltc.pins[16:]]
    pin = cam.tltc.pins[3]
    session = drag.DragSession(bpy.context, pin)
    assert session.held_why == ""  # Focal Length and Lens Shift off: no lens to hold, nothing to say
    start = np.array(pin.target)
    for k in range(1, 6):
        session.move_to(tuple(start + (0.004 * k, -0.003 * k)))
    bpy.context.view_layer.update()
    assert bits(cam) == cam_bits  # the camera holds
    assert bits(head) != head_bits
    dropped = np.array(pin.target) * (W, H)
    assert np.hypot(*(project_pin(scene, cam, pin) - dropped)) < 3.0  # it follows the mouse (16 pins, one boosted)
    for p, before in zip(cam.tltc.pins[16:], wall_px, strict=True):
        assert np.hypot(*(project_pin(scene, cam, p) - before)) < 1e-3  # the others stay
    session.cancel()
    bpy.context.view_layer.update()
    assert bits(head) == head_bits and bits(cam) == cam_bits
    assert tuple(pin.target) == tuple(start)


def test_a_confirmed_drag_is_measured_and_keyed_on_the_object(dragging):
    scene, cam, head, wall = dragging
    drag = addon("drag")
    pin = cam.tltc.pins[5]
    session = drag.DragSession(bpy.context, pin)
    session.move_to(tuple(np.array(pin.target) + (0.01, 0.005)))
    out = session.confirm(bpy.context, keyframe=True)
    assert out.ok, out.message
    assert {fc.data_path for fc in fcurves(head)} == {"location", "rotation_euler"}
    assert not any(fc.data_path in ("location", "rotation_euler") for fc in fcurves(cam))
    scene.frame_set(51)
    scene.frame_set(50)
    assert np.hypot(*(project_pin(scene, cam, pin) - np.array(pin.target) * (W, H))) < 3.0


def test_dragging_a_pin_off_the_object_is_refused(dragging):
    scene, cam, head, wall = dragging
    drag = addon("drag")
    Refusal = addon("refusals").Refusal
    with pytest.raises(Refusal) as e:
        drag.DragSession(bpy.context, cam.tltc.pins[17])
    assert e.value.code == "pin_not_on_object" and "'Head'" in e.value.message


def test_an_object_under_an_animated_parent_in_quaternions_with_its_scale_held(empty_scene):
    """The head in quaternion mode, scaled, under a keyed parent: each frame's pose is written through
    the parent as it is there, the scale held; judged by Blender's projection of every pin."""
    scene = empty_scene
    scene.frame_start, scene.frame_end = 1, 12
    rng = np.random.default_rng(2102)
    head = add_mesh("Head", rng.uniform(-0.9, 0.9, (14, 3)))
    head.rotation_mode = "QUATERNION"
    head.scale = (1.3, 0.8, 1.1)
    scale = tuple(head.scale)
    body = bpy.data.objects.new("Body", None)
    scene.collection.objects.link(body)
    body.rotation_euler = (0.0, 0.0, 0.3)
    body.keyframe_insert("location", frame=1)
    body.keyframe_insert("rotation_euler", frame=1)
    body.location, body.rotation_euler = (0.4, 0.2, -0.1), (0.1, 0.0, 0.6)
    body.keyframe_insert("location", frame=12)
    body.keyframe_insert("rotation_euler", frame=12)
    head.parent = body
    cam = add_camera(lens=LENS)
    aim(cam, (1.0, -6.0, 1.2), target=(0.2, 0.1, 0.0))
    add_pins(cam, head, range(14))
    for f in range(1, 13):  # the head's true pose relative to the body, keyed, then its targets
        scene.frame_set(f)
        head.rotation_quaternion = Euler((0.05 * f, -0.03 * f, 0.08 * f)).to_quaternion()
        head.location = (0.02 * f, 0.0, -0.01 * f)
        head.keyframe_insert("location", frame=f)
        head.keyframe_insert("rotation_quaternion", frame=f)
    key_targets(scene, cam, head, range(1, 13), np.random.default_rng(0))
    head.animation_data_clear()
    head.location, head.rotation_quaternion = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)
    cam.tltc.tracked_object, cam.tltc.solve_for = head, "OBJECT"
    cam.tltc.solve_focal = False
    cam.tltc.lens_mode = "PER_FRAME"
    scene.frame_set(1)
    assert bpy.ops.tltc.solve_animation(frame_start=1, frame_end=12) == {"FINISHED"}, cam.tltc.last_message
    assert tuple(head.scale) == scale
    keyed = {fc.data_path for fc in fcurves(head)}
    assert keyed == {"location", "rotation_quaternion"}
    worst = max(e.max() for e in pin_errors_px(scene, cam, range(1, 13)).values())
    assert cam.tltc.last_rms < 1.0
    assert worst < 2.5  # 0.5 px of noise, 14 pins: every pin within a few sigma on every frame


def test_a_keyed_moving_camera_holds_its_keys_and_the_object_is_solved_relative_to_it(empty_scene):
    """OBJECT with a camera keyed on a path: each frame's object pose is solved against the camera as
    keyed there (the camera's keys untouched); one Fixed lens over the shot."""
    scene = empty_scene
    frames = list(range(1, 31))
    scene.frame_start, scene.frame_end = 1, 30
    rng = np.random.default_rng(2103)
    head = add_mesh("Head", rng.uniform(-0.9, 0.9, (16, 3)))
    cam = add_camera(lens=LENS)
    for f in (1, 15, 30):
        aim(cam, (1.0 + 0.05 * f, -6.0 + 0.03 * f, 1.2), target=(0.2, 0.1, 0.0), roll=0.002 * f)
        cam.keyframe_insert("location", frame=f)
        cam.keyframe_insert("rotation_euler", frame=f)
    key_truth(head, frames)
    add_pins(cam, head, range(16))
    key_targets(scene, cam, head, frames, rng)
    cam_keys = [(fc.data_path, fc.array_index, tuple(tuple(k.co) for k in fc.keyframe_points)) for fc in fcurves(cam)]
    clear_keys(head)
    cam.data.lens = 35.0
    cam.tltc.tracked_object, cam.tltc.solve_for, cam.tltc.lens_mode = head, "OBJECT", "FIXED"
    scene.frame_set(1)
    assert bpy.ops.tltc.solve_animation(frame_start=1, frame_end=30) == {"FINISHED"}, cam.tltc.last_message
    assert [(fc.data_path, fc.array_index, tuple(tuple(k.co) for k in fc.keyframe_points))
            for fc in fcurves(cam) if fc.data_path != "lens"] == cam_keys  # fmt: skip
    rot, pos = relative_errors(scene, cam, head, frames, n=30)  # key_truth keyed truth_pose(f, 30)
    assert rot.max() < 0.4 and pos.max() < 0.008, (rot.max(), pos.max())
    assert cam.data.lens == pytest.approx(LENS, rel=0.004)


def test_the_panel_sigma_is_the_objects_position_as_the_camera_sees_it(head_shot):
    """One frame, the lens held: the recorded location sigma is the object's (origin_sigma), smaller than
    the spread of the camera's centre relative to the object."""
    scene, cam, head, frames = head_shot
    scene.frame_set(20)
    cam.data.lens = LENS
    cam.tltc.solve_focal = False
    assert bpy.ops.tltc.solve() == {"FINISHED"}, cam.tltc.last_message
    sigma = cam.tltc.last_sigma_location
    assert 0.0 < sigma < 0.02  # 0.5 px of noise on a third of the frame, about 6 m away
    # the view's own centre relative to the head spreads with the rotation's lever arm: larger
    sol = addon("solve_setup").build(bpy.context, keyframe=False).solve(restart=False)
    assert float(np.sqrt(np.sum(sol.sigma.position**2))) > 1.5 * sigma


@pytest.fixture
def both_shot(empty_scene):
    """Issue 21, BOTH: a keyed moving camera (lens 42 mm) sees a static 'Set' of 14 vertices and the keyed,
    turning 'Head' of 16 over 100 frames; every pin's target keyed where Blender projects it, plus 0.5 px of noise. The
    truth of the camera and the head then cleared, the lens at 35 mm."""
    scene = empty_scene
    frames = list(range(1, 101))
    scene.frame_start, scene.frame_end = 1, 100
    rng = np.random.default_rng(2104)
    head = add_mesh("Head", rng.uniform(-0.9, 0.9, (16, 3)))
    room = add_mesh("Set", rng.uniform(-1.0, 1.0, (14, 3)) * (4.0, 1.0, 2.0) + (0.0, 3.0, 0.0))
    cam = add_camera(lens=LENS)
    for f in (1, 50, 100):
        aim(cam, (1.0 + 0.016 * f, -6.0 + 0.008 * f, 1.2 + 0.004 * f), target=(0.2, 0.5, 0.0), roll=0.0012 * f)
        cam.keyframe_insert("location", frame=f)
        cam.keyframe_insert("rotation_euler", frame=f)
    key_truth(head, frames)
    add_pins(cam, head, range(16))
    add_pins(cam, room, range(14))
    key_targets(scene, cam, head, frames, rng)
    truth = {}
    for f in frames:
        scene.frame_set(f)
        truth[f] = np.array(cam.matrix_world)
    clear_keys(head)
    for fc in list(fcurves(cam)):  # the camera's truth; its pins' keyed targets live in its action too
        if fc.data_path in ("location", "rotation_euler"):
            addon("versions").ensure_fcurves(cam).remove(fc)
    head.location, head.rotation_euler = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    scene.frame_set(1)
    cam.matrix_world = Matrix(truth[1].tolist()) @ Matrix.Translation((0.1, -0.05, 0.2))
    cam.data.lens = 35.0
    cam.tltc.tracked_object, cam.tltc.solve_for = head, "BOTH"
    bpy.context.view_layer.update()
    return scene, cam, head, frames, truth


def pin_errors_px(scene, cam, frames) -> dict:
    """{frame: (pins,) each pin's distance in pixels from its target, as Blender projects its vertex after
    frame_set}."""
    out = {}
    for f in frames:
        scene.frame_set(f)
        dg = bpy.context.evaluated_depsgraph_get()
        errors = []
        for pin in cam.tltc.pins:
            ev = pin.object.evaluated_get(dg)
            v = world_to_camera_view(scene, cam, ev.matrix_world @ ev.data.vertices[pin.vertex].co)
            errors.append(math.hypot((v.x - pin.target[0]) * W, (v.y - pin.target[1]) * H))
        out[f] = np.array(errors)
    return out


def camera_errors(scene, cam, frames, truth, seen=(0.0, 3.0, 0.0)):
    """Per frame (rotation error in degrees, position error as a fraction of the distance to what the
    camera's pins are on: the set's centre)."""
    rot, pos = [], []
    for f in frames:
        scene.frame_set(f)
        got, want = np.array(cam.matrix_world), truth[f]
        R = got[:3, :3].T @ want[:3, :3]
        rot.append(math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0)))))
        pos.append(float(np.linalg.norm(got[:3, 3] - want[:3, 3]) / np.linalg.norm(want[:3, 3] - seen)))
    return np.array(rot), np.array(pos)


def test_both_solves_the_camera_and_the_object_at_one_frame(both_shot):
    scene, cam, head, frames, truth = both_shot
    scene.frame_set(20)
    assert bpy.ops.tltc.solve() == {"FINISHED"}, cam.tltc.last_message
    assert "Solved camera 'Camera' and 'Head' together" in cam.tltc.last_message
    rot, pos = camera_errors(scene, cam, [20], truth)
    assert rot[0] < 0.3 and pos[0] < 0.01, (rot, pos)
    rot, pos = relative_errors(scene, cam, head, [20], n=100)
    assert rot[0] < 0.5 and pos[0] < 0.02, (rot, pos)
    assert cam.data.lens == pytest.approx(LENS, rel=0.01)
    errors = [p.error for p in cam.tltc.pins]
    assert all(0.0 <= e < 2.5 for e in errors), errors  # every pin measured from the written scene


def test_both_holds_what_the_camera_holds_and_frees_the_object(both_shot):
    """A tripod: the camera at its true place with its Location off, its rotation solved; the head's
    view moves freely (core.solve_views' view_lock). The camera's location is kept bit for bit."""
    scene, cam, head, frames, truth = both_shot
    scene.frame_set(20)
    cam.location = tuple(truth[20][:3, 3])
    cam.tltc.solve_location = False
    bpy.context.view_layer.update()
    before = tuple(cam.location)
    assert bpy.ops.tltc.solve() == {"FINISHED"}, cam.tltc.last_message
    assert tuple(cam.location) == before
    rot, pos = camera_errors(scene, cam, [20], truth)
    assert rot[0] < 0.3, rot
    rot, pos = relative_errors(scene, cam, head, [20], n=100)
    assert rot[0] < 0.5 and pos[0] < 0.02, (rot, pos)


def test_both_drag_moves_what_the_pin_is_on(both_shot):
    """BOTH: dragging a pin on the head moves the head (the camera holds); dragging a pin of the set moves
    the camera (the head holds in the world)."""
    scene, cam, head, frames, truth = both_shot
    scene.frame_set(20)
    assert bpy.ops.tltc.solve() == {"FINISHED"}, cam.tltc.last_message
    drag = addon("drag")
    cam_bits, head_bits = np.array(cam.matrix_world).tobytes(), np.array(head.matrix_world).tobytes()

    def dragged(k):
        session = drag.DragSession(bpy.context, cam.tltc.pins[k])
        session.move_to(tuple(np.array(cam.tltc.pins[k].target) + (0.01, 0.004)))
        bpy.context.view_layer.update()
        return session, np.array(cam.matrix_world).tobytes(), np.array(head.matrix_world).tobytes()

    session, cam_now, head_now = dragged(2)  # on the head
    assert cam_now == cam_bits and head_now != head_bits
    session.cancel()
    bpy.context.view_layer.update()
    assert np.array(head.matrix_world).tobytes() == head_bits
    session, cam_now, head_now = dragged(20)  # on the set
    assert head_now == head_bits and cam_now != cam_bits
    out = session.confirm(bpy.context, keyframe=False)
    assert out.ok, out.message


def test_both_tracks_a_moving_camera_and_the_object_with_one_lens(both_shot):
    """BOTH over the shot, a Fixed lens: the camera within 0.25 degrees and 0.5% of its distance on every
    frame, the object's pose relative to it the same, the focal within 0.2%."""
    scene, cam, head, frames, truth = both_shot
    cam.tltc.lens_mode = "FIXED"
    assert bpy.ops.tltc.solve_animation(frame_start=1, frame_end=100) == {"FINISHED"}, cam.tltc.last_message
    assert "Solved camera 'Camera' and 'Head' on 100 of frames 1-100" in cam.tltc.last_message
    assert cam.data.lens == pytest.approx(LENS, rel=0.002)
    rot, pos = camera_errors(scene, cam, frames, truth)
    assert rot.max() < 0.25 and pos.max() < 0.005, (rot.max(), pos.max())
    rot, pos = relative_errors(scene, cam, head, frames, n=100)
    assert rot.max() < 0.25 and pos.max() < 0.005, (rot.max(), pos.max())
    assert {fc.data_path for fc in fcurves(head)} == {"location", "rotation_euler"}


def test_both_refuses_a_zoom_with_focal_smoothing_and_leaves_the_scene(both_shot):
    scene, cam, head, frames, truth = both_shot
    cam.tltc.lens_mode = "ZOOM"
    cam.tltc.focal_smoothing = 1.0
    out = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=100)
    assert not out.ok and out.code == "both_lens_mode", out.message
    assert not any(fc.data_path == "location" for fc in fcurves(cam))
    assert head.animation_data is None or not fcurves(head)


@pytest.mark.parametrize("lens_mode", ["PER_FRAME", "ZOOM"])
def test_both_with_a_focal_per_frame_shared_by_the_frames_two_views(both_shot, lens_mode):
    """BOTH with the focal solved on every frame (core.solve_views' frames: the camera's and the object's
    view of a frame share its focal), over frames 1-12: every pin on target as Blender projects it, the
    lens keyed on every frame near the truth."""
    scene, cam, head, frames, truth = both_shot
    cam.tltc.lens_mode = lens_mode
    assert bpy.ops.tltc.solve_animation(frame_start=1, frame_end=12) == {"FINISHED"}, cam.tltc.last_message
    assert "on 12 of frames 1-12" in cam.tltc.last_message
    lens = [fc for fc in fcurves(cam.data) if fc.data_path == "lens"]
    assert lens and len(lens[0].keyframe_points) == 12
    worst = max(e.max() for e in pin_errors_px(scene, cam, range(1, 13)).values())
    lenses = []
    for f in range(1, 13):
        scene.frame_set(f)
        lenses.append(cam.data.lens)
    assert worst < 2.5, worst
    assert np.allclose(lenses, LENS, rtol=0.02), lenses
    rot, pos = camera_errors(scene, cam, range(1, 13), truth)
    assert rot.max() < 0.5 and pos.max() < 0.01, (rot.max(), pos.max())


def test_both_per_frame_leaves_out_pins_that_jump_on_some_frames(both_shot):
    """BOTH, Per Frame, robust: a pin on the head and one on the set keyed 60 px off on frames 4-7 (each
    frame starts from the frames before where every pin agrees with that start, else from its own solve):
    both left out there and counted as outliers, every other pin on target as Blender projects it, both
    parts near the truth, and the two pins back in on the other frames."""
    scene, cam, head, frames, truth = both_shot
    cam.tltc.lens_mode, cam.tltc.robust = "PER_FRAME", True
    jumpy = [cam.tltc.pins[3], cam.tltc.pins[20]]  # on the head, on the set (jumped below)
    for f in range(4, 8):
        scene.frame_set(f)
        for pin in jumpy:
            pin.target = (pin.target[0] + 60.0 / W, pin.target[1])
            pin.keyframe_insert("target", frame=f)
    assert bpy.ops.tltc.solve_animation(frame_start=1, frame_end=12) == {"FINISHED"}, cam.tltc.last_message
    assert "on 12 of frames 1-12" in cam.tltc.last_message, cam.tltc.last_message
    jumped = [3, 20]  # their places in the pins
    errors = pin_errors_px(scene, cam, range(1, 13))
    off = [errors[f][k] for f in range(4, 8) for k in jumped]
    worst = max(float(np.delete(e, jumped).max()) if 4 <= f <= 7 else float(e.max()) for f, e in errors.items())
    assert worst < 2.5, worst
    assert min(off) > 50.0, off
    assert all(pin.outlier_frames == 4 for pin in jumpy), [pin.outlier_frames for pin in jumpy]
    said = [w.message for w in cam.tltc.warnings if w.code == "outliers"]  # one for the run, not one per frame
    assert len(said) == 1 and said[0].startswith("8 pins in 8 view(s)"), said
    rot, pos = camera_errors(scene, cam, range(1, 13), truth)
    assert rot.max() < 0.5 and pos.max() < 0.01, (rot.max(), pos.max())


def stall_solve_views(monkeypatch, stalls) -> list:
    """The add-on's core.solve_views made to say it did not converge (rms 0.4 px, stopped) wherever
    stalls(call, views) is true, call its number from 1 and views how many views it solves: the number of
    views of every call, in order."""
    import dataclasses
    import importlib

    core = importlib.import_module("bl_ext.user_default.tltc.core")
    solve_views, sizes = core.solve_views, []

    def stalling(points, *args, **kwargs):
        sizes.append(len(points))
        sol = solve_views(points, *args, **kwargs)
        if stalls(len(sizes), len(points)):
            return dataclasses.replace(sol, converged=False, rms=0.4, message="stopped after 100 iterations")
        return sol

    monkeypatch.setattr(core, "solve_views", stalling)
    return sizes


def test_both_per_frame_solves_each_frames_pair_where_all_at_once_do_not_converge(both_shot, monkeypatch):
    """BOTH, Per Frame: where the frames solved in one problem do not converge (forced here: that solve says
    so), each frame's pair is solved alone (two views, their focal shared), and every pin lands on target
    as Blender projects it, both parts near the truth, the lens keyed on every frame."""
    scene, cam, head, frames, truth = both_shot
    cam.tltc.lens_mode = "PER_FRAME"
    sizes = stall_solve_views(monkeypatch, lambda call, views: views > 2)  # all frames at once
    assert bpy.ops.tltc.solve_animation(frame_start=1, frame_end=8) == {"FINISHED"}, cam.tltc.last_message
    assert sizes[0] == 16 and sizes[1:] == [2] * 8, sizes
    assert "on 8 of frames 1-8" in cam.tltc.last_message, cam.tltc.last_message
    assert len([fc for fc in fcurves(cam.data) if fc.data_path == "lens"][0].keyframe_points) == 8
    worst = max(e.max() for e in pin_errors_px(scene, cam, range(1, 9)).values())
    assert worst < 2.5, worst
    rot, pos = camera_errors(scene, cam, range(1, 9), truth)
    assert rot.max() < 0.5 and pos.max() < 0.01, (rot.max(), pos.max())


def test_both_per_frame_names_the_frames_whose_pair_does_not_converge_and_keys_the_others(both_shot, monkeypatch):
    """BOTH, Per Frame: where all frames at once do not converge and then the pairs of frames 4 and 5 do not
    either (forced here, as nearly collinear pins on the object there do it), those two frames keep the
    previous frame's camera and object and are named, and the other six are keyed, on target as Blender
    projects them (the whole run was refused, nothing keyed)."""
    scene, cam, head, frames, truth = both_shot
    cam.tltc.lens_mode = "PER_FRAME"
    # all frames at once, then the pairs of frames 4 and 5 (calls 5 and 6: the pairs follow in frame order)
    stall_solve_views(monkeypatch, lambda call, views: views > 2 or call in (5, 6))
    out = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=8)
    assert out.ok and out.level == "WARNING", out.message
    assert sorted(f for f, _ in out.failures) == [4, 5], out.failures
    assert all("'Head': its pose does not converge with the camera's" in r for _, r in out.failures), out.failures
    assert "on 6 of frames 1-8" in out.message and "2 frames kept the previous camera and object" in out.message, \
        out.message  # fmt: skip
    errors = pin_errors_px(scene, cam, [1, 2, 3, 6, 7, 8])
    assert max(float(e.max()) for e in errors.values()) < 2.5, errors


@pytest.mark.parametrize("lens_mode", ["FIXED", "PER_FRAME"])
def test_both_names_a_frame_one_part_cannot_solve_once(both_shot, lens_mode):
    """BOTH: the head's pins keyed off on frames 5 and 6: each of those frames is reported once, with the
    head's reason (it was reported once per part, the camera's saying only that the object's could not be
    solved), and the other frames are solved."""
    scene, cam, head, frames, truth = both_shot
    cam.tltc.lens_mode = lens_mode
    for pin in list(cam.tltc.pins)[:16]:  # the head's
        for f, on in ((4, True), (5, False), (6, False), (7, True)):
            pin.enabled = on
            pin.keyframe_insert("enabled", frame=f)
    out = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=12)
    assert out.ok, out.message
    assert sorted(f for f, _ in out.failures) == [5, 6], out.failures
    assert all("'Head'" in reason for _, reason in out.failures), out.failures
    assert out.message.count("kept the previous") == 1 and "2 frames kept the previous camera and object" in \
        out.message, out.message  # fmt: skip
    assert "on 10 of frames 1-12" in out.message, out.message


def test_both_per_frame_stopped_keeps_the_frames_it_solved(both_shot):
    """BOTH, Per Frame, stopped (Esc) after 5 frames of 12: frames 1-5 keyed for the camera and the head, on
    target as Blender projects them, nothing keyed after them, and the report says so (nothing ties a frame
    to the next, so the frames read are solved, as a Per Frame run of the camera keeps what it solved)."""
    scene, cam, head, frames, truth = both_shot
    cam.tltc.lens_mode = "PER_FRAME"
    run = addon("runs").prepare(bpy.context, frame_start=1, frame_end=12, mode="KEYED")
    for _ in range(5):
        run.step(bpy.context)
    out = run.finish(stopped=True)
    assert out.ok and out.stopped, out.message
    assert out.message.startswith("Stopped at frame 5: kept frames 1-5"), out.message
    assert "frames 6-12 untouched" in out.message, out.message
    for obj in (cam, head):
        keyed = sorted({int(k.co[0]) for fc in fcurves(obj) if fc.data_path == "location" for k in fc.keyframe_points})
        assert keyed == [1, 2, 3, 4, 5], (obj.name, keyed)
    worst = max(e.max() for e in pin_errors_px(scene, cam, range(1, 6)).values())
    assert worst < 2.5, worst


def test_both_per_frame_pair_that_core_refuses_leaves_both_unchanged(both_shot, monkeypatch):
    """BOTH, Per Frame: frames that core cannot solve (a ValueError, here forced) are reported as a joint
    solve's, with the camera, the head and the frame as they were."""
    import importlib

    scene, cam, head, frames, truth = both_shot
    cam.tltc.lens_mode = "PER_FRAME"
    scene.frame_set(4)
    before = [np.array(o.matrix_world) for o in (cam, head)]
    core = importlib.import_module("bl_ext.user_default.tltc.core")

    def refuses(*args, **kwargs):
        raise ValueError("these views cannot be solved")

    monkeypatch.setattr(core, "solve_views", refuses)
    out = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=6)
    assert not out.ok and out.code == "cannot_solve", out.message
    assert "these views cannot be solved" in out.message, out.message
    assert scene.frame_current == 4
    assert all(np.array_equal(np.array(o.matrix_world), m) for o, m in zip((cam, head), before, strict=True))
    assert not any(fc.data_path == "location" for fc in fcurves(cam))
    assert head.animation_data is None or not fcurves(head)


@pytest.mark.parametrize("lens_mode", ["FIXED", "PER_FRAME"])
def test_both_puts_back_the_objects_frames_that_blender_moves_after_writing(both_shot, lens_mode):
    """BOTH: the head's location keyed with a Noise modifier on its F-curves over frames 5-8, so Blender moves
    the head there from every key written: those frames of the head are measured as Blender evaluates them,
    missed, put back and named with the modifier; the others are kept, and so are all the camera's frames,
    the lens the two share with them (it was put back with the head's keys, and the camera then missed)."""
    scene, cam, head, frames, truth = both_shot
    cam.tltc.lens_mode = lens_mode
    head.keyframe_insert("location", frame=1)
    for fc in fcurves(head):
        if fc.data_path == "location":
            noise = fc.modifiers.new("NOISE")
            noise.strength, noise.use_restricted_range = 0.2, True
            noise.frame_start, noise.frame_end = 5.0, 8.0
    scene.frame_set(1)
    out = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=8)
    assert out.ok and out.level == "WARNING", out.message
    assert sorted(u.frame for u in out.undone) == [5, 6, 7, 8], out.message
    assert "Noise" in out.message and "'Head'" in out.message and "camera 'Camera' as Blender" not in out.message, \
        out.message  # fmt: skip
    errors = pin_errors_px(scene, cam, range(1, 9))
    set_pins = list(range(16, len(cam.tltc.pins)))  # the set's (the head's are the first 16)
    assert max(float(e[set_pins].max()) for e in errors.values()) < 2.5, errors
    assert max(float(errors[f].max()) for f in range(1, 5)) < 2.5, errors


def test_both_refused_by_the_objects_part_leaves_the_frame_where_it_was(both_shot):
    scene, cam, head, frames, truth = both_shot
    scene.frame_set(5)
    rig = bpy.data.objects.new("Rig", None)
    scene.collection.objects.link(rig)
    rig.location = (0.3, 0.2, 0.1)
    head.constraints.new("COPY_LOCATION").target = rig
    bpy.context.view_layer.update()
    cam.tltc.lens_mode = "FIXED"
    out = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=20)
    assert not out.ok and out.code == "constrained", out.message
    assert scene.frame_current == 5


def test_the_not_keyed_sentence_names_whose_channels_they_are(head_shot):
    scene, cam, head, frames = head_shot
    text = addon("verify").not_stored_text(head, ["location", "rotation_euler", "lens"])
    assert "the location and rotation of 'Head' and the focal length of its camera are keyed" in text, text
    text = addon("verify").not_stored_text(cam, ["location", "lens"])
    assert "the location and focal length of camera 'Camera' are keyed" in text, text


def test_an_object_drag_holds_the_lens_so_pins_left_out_stay(dragging):
    """The lens is the camera's: with Focal Length solved, a drag of an object pin with pins left out
    (the wall's) holds it, so they stay where they were in the image (found in the real window)."""
    scene, cam, head, wall = dragging
    cam.tltc.solve_focal = True
    for p in cam.tltc.pins[3:16]:  # three pins on the head: fewer equations than unknowns, nothing holds the lens
        p.enabled = False
    lens = cam.data.lens
    wall_px = [project_pin(scene, cam, p) for p in cam.tltc.pins[16:]]
    pin = cam.tltc.pins[0]
    session = addon("drag").DragSession(bpy.context, pin)
    assert session.held_why == addon("drag").LENS_HELD  # the header says why
    start = np.array(pin.target)
    for k in range(1, 11):
        session.move_to(tuple(start + (-0.0033 * k, -0.0036 * k)))
    bpy.context.view_layer.update()
    assert cam.data.lens == lens
    for p, before in zip(cam.tltc.pins[16:], wall_px, strict=True):
        assert np.hypot(*(project_pin(scene, cam, p) - before)) < 1e-3
    session.cancel()
