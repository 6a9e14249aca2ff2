"""tltc.solve_animation: keyed, interpolated and tracked targets on moving, deforming geometry;
active intervals; bulk keys that replace the range only; failed frames; stopping part way."""

import importlib
import math
import os

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Euler, Matrix, Vector

from scenes import add_camera, add_mesh, addon, camera_state, fcurves, keyed_value, pin_pixel_errors

FRAMES = (1, 24)
POSE_TOL = 2e-4  # world matrix entries; Blender keeps single precision


def animation_module():
    import importlib

    return importlib.import_module("bl_ext.user_default.tltc.tltc_addon.animation")


def truth(frame, yaw0=math.pi - 0.15):
    """A ground-truth camera: lens, location and Euler rotation all animated; its yaw crosses +-180
    degrees halfway, where an Euler conversion without continuity would jump by 2 pi."""
    s = (frame - 1) / 23.0
    lens = 30.0 + 12.0 * s
    loc = Vector((1.5 * math.sin(2.0 * s), 10.0 - 2.0 * s, 1.5 + 0.8 * s * s))
    rot = Euler((1.45 - 0.1 * s, 0.05 * math.sin(3.0 * s), yaw0 + 0.3 * s), "XYZ")
    return lens, loc, rot


def set_camera(cam, lens, loc, rot):
    cam.data.lens = lens
    cam.location = loc
    cam.rotation_euler = rot
    bpy.context.view_layer.update()


def truth_matrix(frame):
    lens, loc, rot = truth(frame)
    return lens, Matrix.LocRotScale(loc, rot.to_matrix(), Vector((1, 1, 1)))


def evaluated_world(obj, index):
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    return ev.matrix_world @ ev.data.vertices[index].co


def add_pins(cam, obj, indices):
    for i in indices:
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex = f"{obj.name}:{i}", obj, i


def key_targets_from(scene, cam, camera_at, frames):
    """Key each pin's target at every frame at its projection through camera_at(frame)."""
    key_targets(scene, cam, frames, lambda f: set_camera(cam, *camera_at(f)))


def key_targets(scene, cam, frames, pose):
    """Key each pin's target at every frame at its projection once pose(frame) has set the camera."""
    for f in frames:
        scene.frame_set(f)
        pose(f)
        for pin in cam.tltc.pins:
            v = world_to_camera_view(scene, cam, evaluated_world(pin.object, pin.vertex))
            pin.target = (v.x, v.y)
            pin.keyframe_insert("target", frame=f)


def moving_and_deforming_geometry(rng):
    """Three objects whose vertices move every frame: object animation, a shape key plus a
    Simple Deform modifier (both animated), and an armature with an animated bone."""
    scene = bpy.context.scene
    mover = add_mesh("Mover", rng.uniform(-1, 1, (4, 3)), location=(-1.0, 0.0, 0.0))
    mover.keyframe_insert("location", frame=1)
    mover.keyframe_insert("rotation_euler", frame=1)
    mover.location = (-0.5, 0.6, 0.4)
    mover.rotation_euler = (0.3, -0.2, 0.8)
    mover.keyframe_insert("location", frame=24)
    mover.keyframe_insert("rotation_euler", frame=24)

    blob = add_mesh("Blob", rng.uniform(-1, 1, (4, 3)), location=(1.2, 0.3, 0.2))
    blob.shape_key_add(name="Basis")
    lift = blob.shape_key_add(name="Lift")
    for v in lift.data:
        v.co = v.co + Vector((0.2, -0.3, 0.6))
    lift.value = 0.0
    lift.keyframe_insert("value", frame=1)
    lift.value = 1.0
    lift.keyframe_insert("value", frame=24)
    twist = blob.modifiers.new("Twist", "SIMPLE_DEFORM")
    twist.deform_method = "TWIST"
    twist.angle = 0.0
    twist.keyframe_insert("angle", frame=1)
    twist.angle = 0.9
    twist.keyframe_insert("angle", frame=24)

    rig = bpy.data.objects.new("Rig", bpy.data.armatures.new("Rig"))
    scene.collection.objects.link(rig)
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    bone = rig.data.edit_bones.new("Bone")
    bone.head, bone.tail = (0.0, -1.0, 0.0), (0.0, -1.0, 1.0)
    bpy.ops.object.mode_set(mode="OBJECT")
    limb = add_mesh("Limb", rng.uniform(-0.6, 0.6, (4, 3)) + (0.0, -1.0, 0.8))
    group = limb.vertex_groups.new(name="Bone")
    group.add(range(4), 1.0, "REPLACE")
    limb.modifiers.new("Armature", "ARMATURE").object = rig
    pose = rig.pose.bones["Bone"]
    pose.rotation_mode = "XYZ"
    pose.keyframe_insert("rotation_euler", frame=1)
    pose.rotation_euler = (0.7, 0.0, -0.5)
    pose.keyframe_insert("rotation_euler", frame=24)
    return [mover, blob, limb]


def check_truth(scene, cam, frames, tol=POSE_TOL):
    worst = 0.0
    for f in frames:
        scene.frame_set(f)
        lens, world = truth_matrix(f)
        assert cam.data.lens == pytest.approx(lens, rel=1e-4), f
        worst = max(worst, float(np.abs(np.array(cam.matrix_world) - np.array(world)).max()))
    assert worst < tol, worst


def frames_keyed(id_data, path, index=0):
    for fc in fcurves(id_data):
        if fc.data_path == path and fc.array_index == index:
            return [kp.co[0] for kp in fc.keyframe_points]
    return []


def run(**kw):
    return bpy.ops.tltc.solve_animation(**kw)


@pytest.fixture
def ground_truth(empty_scene, rng):
    """Pins on animated and deforming geometry, their targets keyed from the true camera's
    projections on every frame; the camera left at the first frame's true pose, unkeyed."""
    scene = empty_scene
    scene.frame_start, scene.frame_end = FRAMES
    objs = moving_and_deforming_geometry(rng)
    cam = add_camera()
    for obj in objs:
        add_pins(cam, obj, range(4))
    frames = range(FRAMES[0], FRAMES[1] + 1)
    key_targets_from(scene, cam, truth, frames)
    scene.frame_set(1)
    set_camera(cam, *truth(1))
    return scene, cam, objs


def test_recovers_the_true_camera_on_every_frame(ground_truth):
    scene, cam, objs = ground_truth
    # The geometry really moves and deforms: each object's pinned vertices change between frames.
    for obj in objs:
        scene.frame_set(1)
        a = np.array(evaluated_world(obj, 0))
        scene.frame_set(24)
        assert np.linalg.norm(np.array(evaluated_world(obj, 0)) - a) > 0.2, obj.name
    scene.frame_set(7)
    assert run() == {"FINISHED"}  # the scene's range by default
    assert scene.frame_current == 7  # the frame is put back
    check_truth(scene, cam, range(1, 25))
    # Euler angles continuous across the +-180 degree crossing: every keyed yaw is the truth's.
    for f in range(1, 25):
        assert keyed_value(cam, "rotation_euler", 2, f) == pytest.approx(truth(f)[2].z, abs=1e-4)
    assert truth(24)[2].z > math.pi  # the crossing happened
    assert len(frames_keyed(cam.data, "lens")) == 24
    assert 0 <= cam.tltc.last_rms < 1e-3
    assert all(0 <= p.error < 1e-3 for p in cam.tltc.pins)


def test_progress_lines_in_background(ground_truth, capfd):
    assert run(frame_start=1, frame_end=12) == {"FINISHED"}
    out = capfd.readouterr().out
    assert "tltc: solved frame 10 (10/12)" in out and "tltc: solved frame 12 (12/12)" in out
    assert "frame 5 " not in out


def test_keys_outside_the_range_are_untouched(ground_truth):
    scene, cam, objs = ground_truth
    scene.frame_set(1)
    for f, x in ((2, 50.0), (10, 60.0), (10.5, 65.0), (20, 70.0)):
        cam.location.x = x
        cam.keyframe_insert("location", index=0, frame=f)
    assert run(frame_start=5, frame_end=15) == {"FINISHED"}
    keyed = frames_keyed(cam, "location", 0)
    assert keyed == [2.0] + [float(f) for f in range(5, 16)] + [20.0]  # 10 and 10.5 replaced
    assert keyed_value(cam, "location", 0, 2) == 50.0 and keyed_value(cam, "location", 0, 20) == 70.0
    assert keyed_value(cam, "location", 0, 10) == pytest.approx(truth(10)[1].x, abs=1e-4)
    # Channels with no keys before get exactly the range.
    assert frames_keyed(cam, "location", 1) == [float(f) for f in range(5, 16)]


def test_one_action_with_two_slots_shared_with_keyframe_insert(ground_truth):
    scene, cam, objs = ground_truth
    assert run(frame_start=1, frame_end=6) == {"FINISHED"}
    ad, dd = cam.animation_data, cam.data.animation_data
    if addon("versions").LAYERED_ACTIONS:  # Blender 4.4+: what keyframe_insert sets up
        assert ad.action == dd.action
        assert ad.action_slot.identifier == "OBCamera" and dd.action_slot.identifier == "CACamera"
    else:
        assert ad.action != dd.action
    before = (len(fcurves(cam)), len(fcurves(cam.data)))
    scene.frame_set(3)
    assert bpy.ops.tltc.solve(keyframe=True) == {"FINISHED"}  # keyframe_insert into the same curves
    assert (len(fcurves(cam)), len(fcurves(cam.data))) == before
    assert len(frames_keyed(cam, "location", 0)) == 6
    groups = {fc.group.name if fc.group else None for fc in fcurves(cam) if fc.data_path == "location"}
    assert groups == {"Object Transforms"}


def test_stop_after_k_frames_keeps_them_and_leaves_the_rest(ground_truth):
    scene, cam, objs = ground_truth
    scene.frame_set(1)
    for f, x in ((1, 40.0), (10, 60.0), (30, 80.0)):
        cam.location.x = x
        cam.keyframe_insert("location", index=0, frame=f)
    scene.frame_set(1)
    set_camera(cam, *truth(3))
    cam.keyframe_insert("location", index=0, frame=3)  # the start camera at frame 3 is the truth's
    scene.frame_set(1)
    run_ = addon("runs").prepare(bpy.context, frame_start=3, frame_end=20, mode="KEYED")
    for _ in range(5):
        assert run_.step(bpy.context)
    outcome = run_.finish(stopped=True)
    assert outcome.ok and outcome.stopped and outcome.frames == (3, 7)
    assert "Stopped at frame 7" in outcome.message and "frames 8-20 untouched" in outcome.message
    assert frames_keyed(cam, "location", 0) == [1.0, 3.0, 4.0, 5.0, 6.0, 7.0, 10.0, 30.0]
    assert keyed_value(cam, "location", 0, 10) == 60.0  # after the stop: as it was
    assert keyed_value(cam, "location", 0, 1) == 40.0 and keyed_value(cam, "location", 0, 30) == 80.0
    for f in range(4, 8):
        assert keyed_value(cam, "location", 0, f) == pytest.approx(truth(f)[1].x, abs=1e-4)
    assert scene.frame_current == 1
    # Run to the end: frame 10 is replaced too.
    run_ = addon("runs").prepare(bpy.context, frame_start=3, frame_end=20, mode="KEYED")
    while run_.step(bpy.context):
        pass
    outcome = run_.finish()
    assert outcome.ok and not outcome.stopped and not outcome.failures
    assert frames_keyed(cam, "location", 0) == [1.0] + [float(f) for f in range(3, 21)] + [30.0]
    assert keyed_value(cam, "location", 0, 10) == pytest.approx(truth(10)[1].x, abs=1e-4)


def test_a_frame_without_active_pins_keeps_the_previous_camera(ground_truth):
    scene, cam, objs = ground_truth
    for pin in cam.tltc.pins:
        for f, on in ((11, True), (12, False), (13, True)):
            pin.enabled = on
            pin.keyframe_insert("enabled", frame=f)
    scene.frame_set(1)
    outcome = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=16)
    assert outcome.ok and [f for f, _ in outcome.failures] == [12]
    assert "frame 12" in outcome.message and "no pin active" in outcome.message
    for i in range(3):
        assert keyed_value(cam, "location", i, 12) == pytest.approx(keyed_value(cam, "location", i, 11), abs=1e-6)
    assert keyed_value(cam.data, "lens", 0, 12) == pytest.approx(keyed_value(cam.data, "lens", 0, 11), abs=1e-5)
    check_truth(scene, cam, [*range(1, 12), *range(13, 17)])  # before and after: solved
    with pytest.raises(AssertionError):
        check_truth(scene, cam, [12])  # the held frame is not the truth (the truth moves)
    # Through the operator: a warning naming the frame, and FINISHED.
    assert run(frame_start=1, frame_end=16) == {"FINISHED"}
    assert "frame 12" in cam.tltc.last_message


def test_interpolate_follows_the_papers_linear_schedule(empty_scene, rng):
    """Three pins (six equations, seven unknowns), targets moving in straight lines from where they
    project at the first frame to their targets at the last (Sec. 6)."""
    scene = empty_scene
    obj = add_mesh("Points", rng.uniform(-1, 1, (3, 3)) * (2, 2, 1))
    cam = add_camera()
    add_pins(cam, obj, range(3))
    start = truth(1)
    set_camera(cam, *truth(12))  # the end targets: where a moved camera sees the pins
    end = [tuple(world_to_camera_view(scene, cam, evaluated_world(obj, i)))[:2] for i in range(3)]
    for pin, xy in zip(cam.tltc.pins, end, strict=True):
        pin.target = xy
    set_camera(cam, *start)
    h0 = np.array([tuple(world_to_camera_view(scene, cam, evaluated_world(obj, i)))[:2] for i in range(3)])
    h1 = np.array(end)
    cam.tltc.animation_targets = "INTERPOLATE"
    assert run(frame_start=1, frame_end=12) == {"FINISHED"}
    W, H = scene.render.resolution_x, scene.render.resolution_y
    for j in range(1, 13):
        scene.frame_set(j)
        seen = np.array([tuple(world_to_camera_view(scene, cam, evaluated_world(obj, i)))[:2] for i in range(3)])
        want = h0 + (j - 1) / 11 * (h1 - h0)
        assert np.abs((seen - want) * (W, H)).max() < 1e-2, j
    # Not a tautology: the schedule really moves the pins by many pixels.
    assert np.abs((h1 - h0) * (W, H)).max() > 50


def test_interval_pin_has_no_influence_outside_and_no_jump(empty_scene, rng):
    scene = empty_scene
    obj = add_mesh("Points", rng.uniform(-1, 1, (9, 3)) * (2, 2, 1))
    cam = add_camera()
    add_pins(cam, obj, range(9))
    set_camera(cam, *truth(1))
    for pin in cam.tltc.pins:
        v = world_to_camera_view(scene, cam, evaluated_world(obj, pin.vertex))
        pin.target = (v.x, v.y)
    odd = cam.tltc.pins[8]  # inconsistent with the others: it pulls the camera while it counts
    odd.target = (odd.target[0] + 0.06, odd.target[1] - 0.04)
    odd.use_interval, odd.interval_start, odd.interval_end = True, 6, 18
    true_loc = np.array(truth(1)[1])

    def deviation(ramp):
        odd.ramp = ramp
        assert run(frame_start=1, frame_end=24) == {"FINISHED"}
        out = []
        for f in range(1, 25):
            scene.frame_set(f)
            out.append(np.array(cam.matrix_world.translation) - true_loc)
        return np.linalg.norm(np.array(out), axis=1), np.linalg.norm(np.diff(np.array(out), axis=0), axis=1)

    dev, step = deviation(4.0)
    outside = [f - 1 for f in range(1, 25) if f <= 6 or f >= 18]
    assert dev[outside].max() < 1e-5, dev  # no influence outside [start, end]
    assert dev[10 - 1 : 15].min() > 0.05  # a real pull on the plateau
    assert step.max() < 0.55 * dev.max(), (step, dev)  # eases in and out: smootherstep's slope is 15/8 / 4 frames
    dev_hard, step_hard = deviation(0.0)
    assert dev_hard[outside[:5]].max() < 1e-5 and step_hard.max() > 0.95 * dev_hard.max()  # a hard cut jumps


@pytest.mark.parametrize("mode", ["QUATERNION", "AXIS_ANGLE", "XYZ"])
def test_rotation_modes_through_an_animated_parent(empty_scene, rng, mode):
    scene = empty_scene
    obj = add_mesh("Points", rng.uniform(-1, 1, (8, 3)) * (2, 2, 1))
    rig = bpy.data.objects.new("Rig", None)
    scene.collection.objects.link(rig)
    rig.keyframe_insert("location", frame=1)
    rig.location, rig.rotation_euler = (0.5, -0.4, 0.2), (0.0, 0.0, 0.4)
    rig.keyframe_insert("location", frame=12)
    rig.keyframe_insert("rotation_euler", frame=12)
    cam = add_camera()
    cam.rotation_mode = mode
    cam.parent = rig
    add_pins(cam, obj, range(8))
    worlds = {}
    base = Matrix.LocRotScale(Vector((0.0, -8.0, 1.5)), Euler((1.45, 0.0, 0.0)).to_matrix(), Vector((1, 1, 1)))

    def orbit(f):  # the truth: orbiting the points, the camera turns 5 radians about Z
        worlds[f] = Matrix.Rotation(5.0 * (f - 1) / 11, 4, "Z") @ base
        cam.matrix_world = worlds[f]
        bpy.context.view_layer.update()

    key_targets(scene, cam, range(1, 13), orbit)
    scene.frame_set(1)
    cam.matrix_world = worlds[1]
    bpy.context.view_layer.update()
    assert run(frame_start=1, frame_end=12) == {"FINISHED"}
    path = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(mode, "rotation_euler")
    previous = None
    for f in range(1, 13):
        scene.frame_set(f)
        assert np.abs(np.array(cam.matrix_world) - np.array(worlds[f])).max() < POSE_TOL, f
        value = np.array([keyed_value(cam, path, i, f) for i in range(len(getattr(cam, path)))])
        if previous is not None:  # keyed channels never jump (a 2 pi wrap, a sign flip, an axis flip)
            assert np.abs(value - previous).max() < 0.6, (f, value, previous)
        previous = value


# -- Movie clip tracks -----------------------------------------------------------------------------

RENDER = (128, 72)


def make_clip(tmp_path, size, frames):
    """An image sequence of `frames` small PNGs, loaded as a movie clip."""
    img = bpy.data.images.new("Frame", *size)
    px = np.zeros((size[1], size[0], 4), dtype=np.float32)
    px[..., 3] = 1.0
    for i in range(frames):
        px[..., 0] = i / frames
        px[(i * 3) % size[1], :, 1] = 1.0
        img.pixels.foreach_set(px.ravel())
        img.filepath_raw = os.path.join(tmp_path, f"shot_{i + 1:04d}.png")
        img.file_format = "PNG"
        img.save()
    bpy.data.images.remove(img)
    clip = bpy.data.movieclips.load(os.path.join(tmp_path, "shot_0001.png"))
    assert tuple(clip.size) == tuple(size) and clip.frame_duration == frames
    return clip


@pytest.mark.parametrize(
    "clip_size, clip_aspect",
    [((96, 72), 1.0), ((48, 72), 2.0), ((256, 144), 1.0)],
    ids=["4:3 clip on a 16:9 render", "anamorphic 4:3 clip (pixel aspect 2)", "same shape, twice the size"],
)
@pytest.mark.parametrize("lens_mode", ["PER_FRAME", "ZOOM"])
def test_match_move_from_tracks(empty_scene, rng, tmp_path, clip_size, clip_aspect, lens_mode):
    """Known 3D points plus 2D tracks of footage: the camera that filmed it, frame by frame, its
    lens zooming (solved on every frame on its own, or as a zoom with the other frames)."""
    scene = empty_scene
    scene.render.resolution_x, scene.render.resolution_y = RENDER
    first, n = 5, 24  # the clip starts at scene frame 5: markers are stored at clip frames 1..24
    scene.frame_start, scene.frame_end = first, first + n - 1
    clip = make_clip(str(tmp_path), clip_size, n)
    clip.frame_start = first
    clip.tracking.camera.pixel_aspect = clip_aspect
    scene.active_clip = clip
    obj = add_mesh("Survey", rng.uniform(-1, 1, (10, 3)) * (2.5, 2.5, 1.2))
    cam = add_camera()
    cam.tltc.lens_mode = lens_mode  # AUTO would take footage as one fixed lens
    add_pins(cam, obj, range(10))
    tracks = []
    for pin in cam.tltc.pins:
        pin.track = f"T{pin.vertex}"
        tracks.append(clip.tracking.tracks.new(name=pin.track, frame=1))
    naive_gap = 0.0
    for f in range(first, first + n):
        scene.frame_set(f)
        set_camera(cam, *truth(f - first + 1))
        render_xy = [world_to_camera_view(scene, cam, evaluated_world(obj, i)) for i in range(10)]
        # The footage: what this camera sees at the clip's own resolution and pixel aspect.
        scene.render.resolution_x, scene.render.resolution_y = clip_size
        scene.render.pixel_aspect_x = clip_aspect
        seen = 0
        for track, i in zip(tracks, range(10), strict=True):
            v = world_to_camera_view(scene, cam, evaluated_world(obj, i))
            if 0.0 <= v.x <= 1.0 and 0.0 <= v.y <= 1.0:  # a tracker loses points that leave the footage
                track.markers.insert_frame(f - first + 1, co=(v.x, v.y))
                seen += 1
            elif track.markers.find_frame(f - first + 1, exact=True):
                track.markers.delete_frame(f - first + 1)
            naive_gap = max(naive_gap, abs(v.y - render_xy[i].y), abs(v.x - render_xy[i].x))
        assert seen >= 6, (f, seen)
        scene.render.resolution_x, scene.render.resolution_y = RENDER
        scene.render.pixel_aspect_x = 1.0
    if clip_size[0] * clip_aspect / clip_size[1] != RENDER[0] / RENDER[1]:
        assert naive_gap > 0.05  # the marker coordinates are not the render's: converting matters
    # A muted marker far off and a missing one: those pins sit out those frames.
    tracks[0].markers.find_frame(8, exact=True).mute = True
    tracks[0].markers.find_frame(8, exact=True).co = (0.9, 0.1)
    tracks[1].markers.delete_frame(15)
    scene.frame_set(first)
    set_camera(cam, *truth(1))
    for pin in cam.tltc.pins:
        pin.target = (0.5, 0.5)  # ignored: the tracks are the targets
    assert run() == {"FINISHED"}, cam.tltc.last_message
    worst = 0.0
    for f in range(first, first + n):
        scene.frame_set(f)
        lens, world = truth_matrix(f - first + 1)
        assert cam.data.lens == pytest.approx(lens, rel=1e-3), f
        worst = max(worst, float(np.abs(np.array(cam.matrix_world) - np.array(world)).max()))
    assert worst < 1e-3, worst


def test_tracks_need_the_clip_and_the_track(empty_scene, rng, tmp_path):
    scene = empty_scene
    obj = add_mesh("Points", rng.uniform(-1, 1, (6, 3)))
    cam = add_camera()
    set_camera(cam, *truth(1))
    add_pins(cam, obj, range(6))
    cam.tltc.pins[2].track = "Corner"
    before = camera_state(cam)
    with pytest.raises(RuntimeError, match="no active movie clip"):
        run(frame_start=1, frame_end=5)
    clip = make_clip(str(tmp_path), (32, 18), 5)
    scene.active_clip = clip
    with pytest.raises(RuntimeError, match="has no track 'Corner'"):
        run(frame_start=1, frame_end=5)
    assert camera_state(cam) == before


# -- Bad input: an error, and the scene as it was -----------------------------------------------------


@pytest.fixture
def simple(empty_scene, rng):
    obj = add_mesh("Points", rng.uniform(-1, 1, (6, 3)) * (2, 2, 1))
    cam = add_camera()
    set_camera(cam, *truth(1))
    add_pins(cam, obj, range(6))
    for pin in cam.tltc.pins:
        v = world_to_camera_view(empty_scene, cam, evaluated_world(obj, pin.vertex))
        pin.target = (v.x, v.y)
    empty_scene.frame_set(3)
    return empty_scene, obj, cam


def refused(scene, cam, words, **kw):
    before = camera_state(cam), scene.frame_current
    with pytest.raises(RuntimeError, match=words):
        run(**kw)
    assert (camera_state(cam), scene.frame_current) == before


def test_no_camera(empty_scene):
    assert not bpy.ops.tltc.solve_animation.poll()


def test_bad_input_leaves_the_scene(simple):
    scene, obj, cam = simple
    refused(scene, cam, "is empty", frame_start=10, frame_end=5)
    refused(scene, cam, "at least two frames", frame_start=4, frame_end=4, mode="INTERPOLATE")
    cam.tltc.solve_focal = cam.tltc.solve_location = cam.tltc.solve_rotation = False
    refused(scene, cam, "Nothing to solve", frame_start=1, frame_end=5)
    cam.tltc.solve_focal = cam.tltc.solve_location = cam.tltc.solve_rotation = True
    cam.tltc.pins[4].vertex = 99
    refused(scene, cam, "no vertex 99", frame_start=1, frame_end=5)
    cam.tltc.pins[4].vertex = 4
    for pin in cam.tltc.pins:
        pin.enabled = False
    refused(scene, cam, "no enabled pins", frame_start=1, frame_end=5)


def test_interpolate_refuses_a_pin_behind_the_camera(simple):
    scene, obj, cam = simple
    obj.data.vertices[0].co = (0.0, 30.0, 1.5)  # behind the camera at (x, 10, z) looking down -Y
    obj.data.update()
    refused(scene, cam, "behind the camera at frame 1", frame_start=1, frame_end=5, mode="INTERPOLATE")


def test_nothing_solvable_keys_nothing(simple):
    scene, obj, cam = simple
    for pin in cam.tltc.pins:
        pin.use_interval, pin.interval_start, pin.interval_end = True, 100, 200
    refused(scene, cam, "solved no frame.*no pin active", frame_start=1, frame_end=5)


def test_operator_is_undoable_and_modal(installed):
    cls = bpy.types.TLTC_OT_solve_animation
    assert {"REGISTER", "UNDO"} <= cls.bl_options
    assert callable(getattr(cls, "modal", None)) and callable(getattr(cls, "invoke", None))


def test_orthographic_camera_animation(empty_scene, rng):
    """An orthographic camera panning and zooming (ortho_scale) over a mesh: recovered and keyed."""
    scene = empty_scene
    obj = add_mesh("Points", rng.uniform(-1, 1, (12, 3)) * (2, 2, 1))
    cam = add_camera()
    cam.data.type = "ORTHO"
    add_pins(cam, obj, range(12))

    def ortho_truth(frame):
        s = (frame - 1) / 23.0
        return 8.0 + 3.0 * s, Vector((7.0 + s, -6.0, 4.0 + 0.5 * s)), Euler((1.1, 0.0, 0.85 + 0.2 * s))

    def set_ortho(scale, loc, rot):
        cam.data.ortho_scale, cam.location, cam.rotation_euler = scale, loc, rot
        bpy.context.view_layer.update()

    key_targets(scene, cam, range(FRAMES[0], FRAMES[1] + 1), lambda f: set_ortho(*ortho_truth(f)))
    scene.frame_set(1)
    set_ortho(*ortho_truth(1))
    assert run(frame_start=FRAMES[0], frame_end=FRAMES[1]) == {"FINISHED"}
    for f in (6, 12, 24):
        scene.frame_set(f)
        scale, loc, rot = ortho_truth(f)
        assert cam.data.ortho_scale == pytest.approx(scale, rel=1e-5)
        assert keyed_value(cam.data, "ortho_scale", 0, f) == pytest.approx(scale, rel=1e-5)
        # The view direction and the position across it are recovered; along it nothing changes.
        assert Vector(cam.rotation_euler).to_tuple(4) == pytest.approx(tuple(rot), abs=1e-4)
        assert pin_pixel_errors(scene, cam).max() < 0.01


def test_animated_lens_shift_is_solved_when_asked(empty_scene, rng):
    scene = empty_scene
    obj = add_mesh("Points", rng.uniform(-1, 1, (20, 3)) * (2, 2, 1))
    cam = add_camera()
    add_pins(cam, obj, range(20))
    cam.tltc.solve_shift = True

    def with_shift(frame):
        lens, loc, rot = truth(frame)
        return lens, loc, rot, 0.1 * (frame - 1) / 23.0

    def set_all(lens, loc, rot, shift):
        set_camera(cam, lens, loc, rot)
        cam.data.shift_x = shift
        bpy.context.view_layer.update()

    key_targets(scene, cam, range(FRAMES[0], FRAMES[1] + 1), lambda f: set_all(*with_shift(f)))
    scene.frame_set(1)
    set_all(*with_shift(1))
    assert run(frame_start=FRAMES[0], frame_end=FRAMES[1]) == {"FINISHED"}
    for f in (8, 24):
        scene.frame_set(f)
        assert cam.data.shift_x == pytest.approx(with_shift(f)[3], abs=1e-4)
        assert keyed_value(cam.data, "shift_x", 0, f) == pytest.approx(cam.data.shift_x)
        assert pin_pixel_errors(scene, cam).max() < 0.01


def whip(frame):
    """A camera whose pan speeds up by 0.1 degrees a frame for 14 frames and then stops dead (lens 35 mm
    held): a start carried on at the last frames' speed overshoots the stop by up to 30 px."""
    k = min(frame, 15) - 1
    yaw = 0.1 * k * (k + 1) / 2.0  # degrees: the sum of the speeds so far
    loc = Vector((0.02 * frame, -10.0, 1.0))
    return 35.0, loc, Euler((math.radians(85.0), 0.0, math.radians(yaw - 8.0)), "XYZ")


@pytest.mark.parametrize("lens_mode", ["FIXED", "ZOOM"])
def test_a_joint_run_follows_a_pan_that_stops_dead(empty_scene, rng, lens_mode):
    """A Fixed (and Zoom) run over a whip pan that stops dead, 0.5 px of noise on 16 pins: frames whose pins
    agree with the start carried on from the frames before start there, the others from their own solve;
    either way every frame is on target as Blender evaluates it, and the camera on the truth."""
    scene = empty_scene
    scene.frame_start, scene.frame_end = 1, 30
    box = add_mesh("Box", rng.uniform(-1.0, 1.0, (16, 3)) * (3.0, 1.0, 1.5))
    cam = add_camera()
    add_pins(cam, box, range(16))
    frames = range(1, 31)
    key_targets_from(scene, cam, whip, frames)
    for f in frames:  # the trackers' noise
        scene.frame_set(f)
        for pin in cam.tltc.pins:
            pin.target = (pin.target[0] + rng.normal(0.0, 0.5) / 1280, pin.target[1] + rng.normal(0.0, 0.5) / 720)
            pin.keyframe_insert("target", frame=f)
    scene.frame_set(1)
    set_camera(cam, 30.0, Vector((0.3, -9.5, 1.2)), Euler((math.radians(84.0), 0.0, math.radians(-7.0)), "XYZ"))
    cam.tltc.lens_mode = lens_mode
    assert run(frame_start=1, frame_end=30) == {"FINISHED"}, cam.tltc.last_message
    assert "on 30 of frames 1-30" in cam.tltc.last_message, cam.tltc.last_message
    worst, moved, turned = 0.0, 0.0, 0.0
    for f in frames:
        scene.frame_set(f)
        for pin in cam.tltc.pins:
            v = world_to_camera_view(scene, cam, evaluated_world(pin.object, pin.vertex))
            worst = max(worst, math.hypot((v.x - pin.target[0]) * 1280, (v.y - pin.target[1]) * 720))
        lens, loc, rot = whip(f)
        moved = max(moved, (cam.matrix_world.translation - loc).length)
        turn = cam.matrix_world.to_quaternion().rotation_difference(rot.to_quaternion())
        turned = max(turned, math.degrees(turn.angle))
    assert worst < 2.5, worst
    assert moved < (0.1 if lens_mode == "FIXED" else 0.3) and turned < 0.5, (moved, turned)  # a zoom: focal vs depth
    assert cam.data.lens == pytest.approx(35.0, rel=0.01)


def test_carried_starts_keep_to_a_smooth_shot(empty_scene, rng, monkeypatch):
    """A smooth pan, Fixed lens: most frames start where the frames before carry them, and those starts
    stay within a pixel of every target (the motion measured again from two frames solved after carried
    ones: a carried start's drift passed into the speed grew with every round, to 11 px by frame 19)."""
    shot = importlib.import_module("bl_ext.user_default.tltc.tltc_addon.shot")
    scene = empty_scene
    scene.frame_start, scene.frame_end = 1, 40
    box = add_mesh("Box", rng.uniform(-1.0, 1.0, (16, 3)) * (3.0, 1.0, 1.5))
    cam = add_camera()
    add_pins(cam, box, range(16))

    def pan(f):
        return 35.0, Vector((0.03 * f, -10.0 + 0.01 * f, 1.0)), Euler((math.radians(85.0), 0.0,
                                                                        math.radians(-6.0 + 0.3 * f)), "XYZ")

    key_targets_from(scene, cam, pan, range(1, 41))
    scene.frame_set(1)
    set_camera(cam, *pan(1))
    cam.tltc.lens_mode = "FIXED"
    seen, agrees = [], shot.agrees

    def recorded(camera, view, threshold):
        pixels, _ = camera.image(view.points)
        seen.append((agrees(camera, view, threshold), float(np.hypot(*(pixels - view.targets).T).max())))
        return seen[-1][0]

    monkeypatch.setattr(shot, "agrees", recorded)
    assert run(frame_start=1, frame_end=40) == {"FINISHED"}, cam.tltc.last_message
    carried = [e for ok, e in seen if ok]
    assert len(carried) >= 20, seen
    assert max(carried) < 1.0, seen


def test_a_carried_start_does_not_keep_an_outlier_just_over_the_threshold(empty_scene):
    """Solve For Object, a Fixed lens, a locked-off camera, a head turning slowly; 0.5 px of noise and one pin
    9.5 px off on frame 20 (the threshold is 8 px; a new user's check found it): left out there, as the frame's
    own robust solve leaves it out. Carried within the whole threshold, a start a pixel or two off let it in,
    and the joint solve bent the frame 0.76 degrees to it, under 8 px, reported as solved."""
    scene = empty_scene
    scene.frame_start, scene.frame_end = 1, 60
    rng = np.random.default_rng(7)
    rng.uniform(-1, 1, (16, 3))  # the check's scene drew a set it did not use here
    head = add_mesh("Head", rng.uniform(-0.8, 0.8, (16, 3)))
    cam = add_camera()
    cam.tltc.tracked_object, cam.tltc.solve_for = head, "OBJECT"
    add_pins(cam, head, range(16))
    for _ in range(11):  # and outliers it replaced by the one below
        rng.uniform(0, 2 * math.pi), rng.uniform(20.0, 60.0)

    def pose(f):
        cam.location, cam.rotation_euler = Vector((0.5, -8.0, 1.0)), Euler((math.radians(85), 0, math.radians(2)))
        head.location = Vector((0.01 * f, 0.5, 0.0))
        head.rotation_euler = Euler((0.0, math.radians(0.1 * f), math.radians(0.4 * f)))
        bpy.context.view_layer.update()

    truth = {}
    for f in range(1, 61):
        scene.frame_set(f)
        pose(f)
        truth[f] = np.linalg.inv(np.array(cam.matrix_world)) @ np.array(head.matrix_world)
        for k, pin in enumerate(cam.tltc.pins):
            v = world_to_camera_view(scene, cam, evaluated_world(head, k))
            dx, dy = rng.normal(0, 0.5, 2)
            dx += 9.5 if (k, f) == (1, 20) else 0.0
            pin.target = ((v.x * 1280 + dx) / 1280, (v.y * 720 + dy) / 720)
            pin.keyframe_insert("target", frame=f)
    scene.frame_set(1)
    pose(1)
    cam.data.lens = 33.0
    head.location = head.location + Vector((0.05, -0.05, 0.02))
    bpy.context.view_layer.update()
    cam.tltc.lens_mode, cam.tltc.robust = "FIXED", True
    assert run(frame_start=1, frame_end=60) == {"FINISHED"}, cam.tltc.last_message
    assert 20 in addon("pins").text_to_frames(cam.tltc.pins[1].outlier_frame_list), cam.tltc.last_message
    scene.frame_set(20)
    got = np.linalg.inv(np.array(cam.matrix_world)) @ np.array(head.matrix_world)
    turn = Matrix((got[:3, :3].T @ truth[20][:3, :3]).tolist()).to_quaternion().angle
    assert math.degrees(turn) < 0.3, math.degrees(turn)
