"""Unknown points (issue 22): Triangulate and Solve Set on a scene of empties seen by 4 cameras,
0.5 px noise; every result checked with Blender's own projection after frame_set (the pins' errors
measured from the cameras and points as written), and the refusals leave the scene as it was."""

import importlib

import bpy
import numpy as np
import pytest
from mathutils import Vector

from scenes import add_camera, add_mesh, aim, nudge_camera, pin_pixel_errors, pin_vertices

EYES = ((9.0, -7.0, 3.0), (-8.0, -8.0, 4.0), (3.0, -11.0, 1.5), (-2.0, -10.0, 6.0))


def _scene(scene, rng, noise=0.5, n_unknown=10, eyes=EYES):
    """(cameras, known mesh, empties, their true positions): 8 known vertices, n_unknown empties
    with Solve Position, all pinned in every camera at their true projections plus noise; the
    empties then moved to the origin."""
    known = add_mesh("Known", rng.uniform(-1.0, 1.0, (8, 3)) * (3.0, 3.0, 1.5))
    truth = rng.uniform(-1.0, 1.0, (n_unknown, 3)) * (2.5, 2.5, 1.2)
    empties = []
    for i, p in enumerate(truth):
        e = bpy.data.objects.new(f"Unknown{i}", None)
        scene.collection.objects.link(e)
        e.location = tuple(p)
        e.tltc.solve_position = True
        empties.append(e)
    cams = []
    for k, eye in enumerate(eyes):
        cam = add_camera(f"Cam{k}", lens=35.0)
        aim(cam, eye, roll=0.03 * k)
        pin_vertices(cam, known, range(8))
        for e in empties:
            pin = cam.tltc.pins.add()
            pin.name, pin.object, pin.vertex = e.name, e, -1
            v = bpy_extras_view(scene, cam, e.location)
            pin.target = tuple(v)
        size = np.array([scene.render.resolution_x, scene.render.resolution_y], float)
        for pin in cam.tltc.pins:
            pin.target = tuple(np.array(pin.target) + rng.normal(0.0, noise, 2) / size)
        cams.append(cam)
    scene.camera = cams[0]
    for e in empties:
        e.location = (0.0, 0.0, 0.0)
    bpy.context.view_layer.update()
    return cams, known, empties, truth


def bpy_extras_view(scene, cam, p):
    from bpy_extras.object_utils import world_to_camera_view

    v = world_to_camera_view(scene, cam, Vector(p))
    return v.x, v.y


def _errors(scene, cams):
    scene.frame_set(scene.frame_current)
    return np.concatenate([pin_pixel_errors(scene, cam) for cam in cams])


def _state(objs):
    return [tuple(np.array(o.matrix_world).ravel()) for o in objs]


def test_triangulate_places_each_empty_within_its_sigma(empty_scene):
    scene, rng = empty_scene, np.random.default_rng(1)
    cams, _, empties, truth = _scene(scene, rng)
    cams_before = _state(cams)
    assert bpy.ops.tltc.triangulate(cameras="ALL") == {"FINISHED"}
    scene.frame_set(scene.frame_current)
    assert _state(cams) == cams_before  # held
    for e, p in zip(empties, truth, strict=True):
        assert len(e.tltc.solved_points) == 1
        item = e.tltc.solved_points[0]
        assert item.vertex == -1 and item.sigma > 0.0
        assert np.linalg.norm(np.array(e.matrix_world.translation) - p) <= 4.0 * item.sigma
    errors = _errors(scene, cams)
    assert np.sqrt(np.mean(errors**2)) < 1.0 and errors.max() < 2.5


def test_solve_set_places_cameras_and_empties(empty_scene):
    scene, rng = empty_scene, np.random.default_rng(2)
    cams, _, empties, truth = _scene(scene, rng)
    true_cams = [np.array(c.matrix_world) for c in cams]
    for cam in cams[1:]:
        nudge_camera(cam, degrees=2.0, move=0.2, lens_factor=1.0)
    assert bpy.ops.tltc.solve_set(cameras="ALL") == {"FINISHED"}
    scene.frame_set(scene.frame_current)
    for e, p in zip(empties, truth, strict=True):
        item = e.tltc.solved_points[0]
        assert np.linalg.norm(np.array(e.matrix_world.translation) - p) <= 4.0 * item.sigma
    for cam, M in zip(cams, true_cams, strict=True):  # each its own focal: 8 known and 10 unknown points fix it to ~1%
        distance = np.linalg.norm(M[:3, 3])
        assert np.linalg.norm(np.array(cam.matrix_world)[:3, 3] - M[:3, 3]) < 0.03 * distance
        assert abs(cam.data.lens - 35.0) < 0.03 * 35.0
    errors = _errors(scene, cams)
    assert np.sqrt(np.mean(errors**2)) < 1.0


def test_refusals_leave_the_scene_as_it_was(empty_scene):
    scene, rng = empty_scene, np.random.default_rng(3)
    cams, known, empties, truth = _scene(scene, rng, n_unknown=2)
    objs = cams + empties
    before = _state(objs)
    # a free gauge: no known pin
    for cam in cams:
        for pin in cam.tltc.pins:
            pin.enabled = pin.object != known
    with pytest.raises(RuntimeError, match="(?i)pin at least three known points that are not on one line"):
        bpy.ops.tltc.solve_set(cameras="ALL")
    assert _state(objs) == before
    # two known points do not fix it either
    for cam in cams:
        for pin in cam.tltc.pins:
            pin.enabled = pin.object != known or pin.vertex < 2
    with pytest.raises(RuntimeError, match="do not fix the frame"):
        bpy.ops.tltc.solve_set(cameras="ALL")
    assert _state(objs) == before
    for cam in cams:
        for pin in cam.tltc.pins:
            pin.enabled = True
    # each unknown point pinned in one camera only: nothing can be placed
    for cam in cams[1:]:
        for pin in cam.tltc.pins:
            if pin.object in empties:
                pin.enabled = False
    with pytest.raises(RuntimeError, match="'Unknown0' is pinned in one camera only .*pin it in a second camera"):
        bpy.ops.tltc.triangulate(cameras="ALL")
    assert _state(objs) == before and not any(len(e.tltc.solved_points) for e in empties)


def test_nearly_parallel_rays_refused(empty_scene):
    scene, rng = empty_scene, np.random.default_rng(4)
    eyes = ((9.0, -7.0, 3.0), (9.05, -7.0, 3.0))  # 5 cm apart, 11 m away: rays within 0.3 degrees
    cams, _, empties, _ = _scene(scene, rng, n_unknown=1, eyes=eyes)
    before = _state(cams + empties)
    with pytest.raises(RuntimeError, match="'Unknown0' is poorly placed: its rays meet at 0.1. degrees"):
        bpy.ops.tltc.triangulate(cameras="ALL")
    assert _state(cams + empties) == before


def test_rays_meeting_behind_a_camera_refused(empty_scene):
    """The second camera looks the way the first does from beyond the point: it sees it from behind."""
    scene, rng = empty_scene, np.random.default_rng(5)
    a = np.array(EYES[0])
    b = -0.4 * a + np.array([0.5, 0.0, 0.0])
    cams, _, empties, truth = _scene(scene, rng, n_unknown=1, eyes=(tuple(a), tuple(b)))
    aim(cams[1], tuple(b), tuple(b - a))  # looking away from the point, the way the first camera looks
    e = empties[0]
    e.location = tuple(truth[0])
    bpy.context.view_layer.update()
    for pin in cams[1].tltc.pins:
        if pin.object == e:
            pin.target = bpy_extras_view(scene, cams[1], e.location)  # where it projects from behind
    e.location = (0.0, 0.0, 0.0)
    bpy.context.view_layer.update()
    before = _state(cams + empties)
    with pytest.raises(RuntimeError, match="the rays of 'Unknown0' meet behind a camera"):
        bpy.ops.tltc.triangulate(cameras="ALL")
    assert _state(cams + empties) == before


def test_triangulate_mesh_vertices_in_object_space(empty_scene):
    """A mesh with Solve Position: its pinned vertices placed, written in object space (the object
    moved, turned and scaled), its other vertices as they were."""
    scene, rng = empty_scene, np.random.default_rng(6)
    cams, _, empties, _ = _scene(scene, rng, n_unknown=1)
    truth = rng.uniform(-1.0, 1.0, (6, 3)) * (2.0, 2.0, 1.0)
    mesh = add_mesh("Wall", truth, location=(0.3, -0.2, 0.1))
    mesh.rotation_euler = (0.1, 0.2, 0.3)
    mesh.scale = (1.5, 1.5, 1.5)
    bpy.context.view_layer.update()
    M = np.array(mesh.matrix_world)
    world = (np.c_[truth, np.ones(6)] @ M.T)[:, :3]
    mesh.tltc.solve_position = True
    for cam in cams:
        for i in range(5):
            pin = cam.tltc.pins.add()
            pin.name, pin.object, pin.vertex = f"Wall:{i}", mesh, i
            pin.target = tuple(np.array(bpy_extras_view(scene, cam, world[i])) + rng.normal(0.0, 0.5, 2) / 1280)
    for v in mesh.data.vertices[:5]:
        v.co = (0.0, 0.0, 0.0)
    kept = tuple(mesh.data.vertices[5].co)
    bpy.context.view_layer.update()
    assert bpy.ops.tltc.triangulate(cameras="ALL") == {"FINISHED"}
    scene.frame_set(scene.frame_current)
    placed = np.array([tuple(mesh.matrix_world @ mesh.data.vertices[i].co) for i in range(5)])
    sigma = {item.vertex: item.sigma for item in mesh.tltc.solved_points}
    assert sorted(sigma) == [0, 1, 2, 3, 4]
    for i in range(5):
        assert np.linalg.norm(placed[i] - world[i]) <= 4.0 * sigma[i]
    assert tuple(mesh.data.vertices[5].co) == kept
    errors = _errors(scene, cams)
    assert np.sqrt(np.mean(errors**2)) < 1.0


def test_the_readme_survey_example(installed, capsys):
    """The README's two photos, three known corners and ten unknown points, run as written."""
    import re
    from pathlib import Path

    bpy.ops.wm.read_homefile(use_empty=True)
    text = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    section = text[text.index("## Unknown points") :]
    code = re.search(r"```python\n(import bpy\n.*?)```", section, re.S).group(1)
    exec(compile(code, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "Placed 10 unknown points from 2 cameras (solved with them)" in out
    seen = [(-1.5 + 0.35 * i, 0.3 * (i % 3), 0.4 + 0.25 * (i % 4)) for i in range(10)]
    for i, p in enumerate(seen):
        assert np.linalg.norm(np.array(bpy.data.objects[f"Seen {i}"].location) - p) < 1e-3
    photos = [bpy.data.objects["Photo A"], bpy.data.objects["Photo B"]]
    assert np.sqrt(np.mean(_errors(bpy.context.scene, photos) ** 2)) < 0.01


def test_a_wrong_pin_is_flagged_as_an_outlier(empty_scene):
    scene, rng = empty_scene, np.random.default_rng(7)
    cams, _, empties, truth = _scene(scene, rng)
    pin = next(p for p in cams[2].tltc.pins if p.object == empties[3])
    pin.target = (pin.target[0] + 30.0 / 1280, pin.target[1] - 20.0 / 720)  # 36 px off
    assert bpy.ops.tltc.triangulate(cameras="ALL") == {"FINISHED"}
    assert pin.is_outlier and sum(p.is_outlier for cam in cams for p in cam.tltc.pins) == 1
    assert pin.error > 20.0
    e = empties[3]
    assert np.linalg.norm(np.array(e.matrix_world.translation) - truth[3]) <= 4.0 * e.tltc.solved_points[0].sigma


def test_triangulate_over_the_frames_of_a_shot(empty_scene):
    """One camera on a solved (keyed) path over 12 frames, an empty's pin following it on the image
    (keyed targets: what a clip track gives): Triangulate over the frames places it, the camera held."""
    scene, rng = empty_scene, np.random.default_rng(8)
    cam = add_camera("Shot", lens=35.0)
    truth = np.array([0.4, 0.8, 0.6])
    e = bpy.data.objects.new("Lamp", None)
    scene.collection.objects.link(e)
    e.location = tuple(truth)
    e.tltc.solve_position = True
    pin = cam.tltc.pins.add()
    pin.name, pin.object, pin.vertex = "Lamp", e, -1
    bpy.context.view_layer.update()
    for f in range(1, 13):
        scene.frame_set(f)
        aim(cam, (8.0 - 0.6 * f, -8.0, 2.0 + 0.1 * f))
        cam.keyframe_insert("location", frame=f)
        cam.keyframe_insert("rotation_euler", frame=f)
        bpy.context.view_layer.update()
        pin.target = tuple(np.array(bpy_extras_view(scene, cam, truth)) + rng.normal(0.0, 0.5, 2) / (1280, 720))
        pin.keyframe_insert("target", frame=f)
    scene.frame_set(1)
    e.location = (0.0, 0.0, 0.0)
    path = [tuple(np.array(cam.matrix_world).ravel())]
    assert bpy.ops.tltc.triangulate(cameras="ALL", frame_start=1, frame_end=12) == {"FINISHED"}
    assert scene.frame_current == 1 and [tuple(np.array(cam.matrix_world).ravel())] == path
    item = e.tltc.solved_points[0]
    assert np.linalg.norm(np.array(e.matrix_world.translation) - truth) <= 4.0 * item.sigma
    assert 0.0 < item.rms < 2.0
    with pytest.raises(RuntimeError, match="one frame only"):
        bpy.ops.tltc.triangulate(cameras="ALL", frame_start=3, frame_end=3)


def test_a_keyed_camera_or_a_distorted_clip_is_refused_before_anything_moves(empty_scene, tmp_path):
    scene, rng = empty_scene, np.random.default_rng(4)
    cams, known, empties, truth = _scene(scene, rng, n_unknown=3)
    objs = cams + empties
    cams[1].keyframe_insert("location", frame=1)  # Solve Set writes no keys: the key would put it back
    before = _state(objs)
    with pytest.raises(RuntimeError, match="Camera 'Cam1' has keyed location: Solve Set writes"):
        bpy.ops.tltc.solve_set(cameras="ALL")
    assert _state(objs) == before
    cams[1].animation_data_clear()
    clip = bpy.data.movieclips.load(_one_frame_clip(tmp_path))
    clip.tracking.camera.k1 = -0.05
    cams[2].tltc.clip = clip
    before = _state(objs)
    for op in (bpy.ops.tltc.solve_set, bpy.ops.tltc.triangulate):
        with pytest.raises(RuntimeError, match="Camera 'Cam2' sees through the lens of its Clip"):
            op(cameras="ALL")
        assert _state(objs) == before


def _one_frame_clip(tmp_path):
    image = bpy.data.images.new("plate", 64, 36)
    path = str(tmp_path / "plate.png")
    image.filepath_raw, image.file_format = path, "PNG"
    image.save()
    return path


def test_each_operator_is_one_undo_step(empty_scene):
    scene, rng = empty_scene, np.random.default_rng(5)
    cams, known, empties, truth = _scene(scene, rng, n_unknown=3)
    names = [o.name for o in cams + empties]
    before = _state(cams + empties)
    for op in (bpy.ops.tltc.triangulate, bpy.ops.tltc.solve_set):
        bpy.ops.ed.undo_push(message="before")
        assert op(cameras="ALL") == {"FINISHED"}
        assert _state([bpy.data.objects[n] for n in names]) != before
        bpy.ops.ed.undo_push(message="after")
        bpy.ops.ed.undo()
        assert _state([bpy.data.objects[n] for n in names]) == before


def test_a_point_behind_a_camera_is_named_and_left_and_the_others_placed(empty_scene):
    """One empty is in front of the first camera and behind the second: the linear solve cannot place
    it, so it takes no part (no start at the origin) and is named; the other points are placed."""
    scene, rng = empty_scene, np.random.default_rng(6)
    cams, _, empties, truth = _scene(scene, rng, n_unknown=3, noise=0.0, eyes=EYES[:2])
    behind = bpy.data.objects.new("Behind", None)
    scene.collection.objects.link(behind)
    behind.tltc.solve_position = True
    where = 1.6 * np.array(EYES[1])  # beyond the second camera, seen by the first
    behind.location = tuple(where)
    bpy.context.view_layer.update()
    for cam in cams:
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex = "Behind", behind, -1
        pin.target = bpy_extras_view(scene, cam, behind.location)
    behind.location = (0.0, 0.0, 0.0)
    bpy.context.view_layer.update()
    survey = importlib.import_module("bl_ext.user_default.tltc.tltc_addon.survey")
    for solve in (survey.triangulate, survey.solve_set):
        outcome = solve(bpy.context, "ALL")
        assert outcome.ok and outcome.level == "WARNING", outcome.message
        assert "the rays of 'Behind' meet behind a camera" in outcome.message, outcome.message
        assert tuple(behind.location) == (0.0, 0.0, 0.0) and not behind.tltc.solved_points
        for e, p in zip(empties, truth, strict=True):
            assert np.linalg.norm(np.array(e.matrix_world.translation) - p) < 1e-4
            assert e.tltc.solved_points[0].sigma < 0.01  # one unplaceable point inflates nobody's sigma
        assert not any(p.is_outlier for cam in cams for p in cam.tltc.pins)


def test_an_empty_keeps_its_rotation_and_scale_and_a_refusal_puts_back_its_channels(empty_scene):
    scene, rng = empty_scene, np.random.default_rng(7)
    cams, _, empties, truth = _scene(scene, rng, n_unknown=2)
    e = empties[0]
    e.rotation_mode = "QUATERNION"
    e.rotation_quaternion = (0.9, 0.1, 0.3, -0.2)
    e.scale = (-1.0, 1.0, 0.9)
    bpy.context.view_layer.update()
    rotation, scale = tuple(e.rotation_quaternion), tuple(e.scale)
    assert bpy.ops.tltc.triangulate(cameras="ALL") == {"FINISHED"}
    assert tuple(e.rotation_quaternion) == rotation and tuple(e.scale) == scale
    assert np.linalg.norm(np.array(e.matrix_world.translation) - truth[0]) <= 4.0 * e.tltc.solved_points[0].sigma
    # a constraint moves the other empty away from where it is written: refused, channels as they were
    other = empties[1]
    other.location = (0.0, 0.0, 2.0)
    c = other.constraints.new("LIMIT_LOCATION")
    c.use_max_z, c.max_z = True, float(truth[1][2]) - 0.5  # below where it belongs
    bpy.context.view_layer.update()
    channels = [(tuple(o.location), tuple(o.rotation_quaternion), tuple(o.rotation_euler), tuple(o.scale))
                for o in empties]  # fmt: skip
    with pytest.raises(RuntimeError, match="is not where it was written"):
        bpy.ops.tltc.triangulate(cameras="ALL")
    assert [(tuple(o.location), tuple(o.rotation_quaternion), tuple(o.rotation_euler), tuple(o.scale))
            for o in empties] == channels  # fmt: skip


def test_triangulate_over_frames_measures_each_frame_and_refuses_a_point_that_moves(empty_scene):
    """A still feature tracked over a shot, but its empty is parented to something that moves: written
    once, it is elsewhere on the other frames. Each frame is evaluated again, so it is refused."""
    scene = empty_scene
    cam = add_camera("Shot", lens=35.0)
    truth = (0.4, 0.8, 0.6)
    mover = bpy.data.objects.new("Mover", None)
    scene.collection.objects.link(mover)
    for f in (1, 12):
        mover.location = (0.1 * f, 0.0, 0.0)
        mover.keyframe_insert("location", frame=f)
    lamp = bpy.data.objects.new("Lamp", None)
    scene.collection.objects.link(lamp)
    lamp.parent, lamp.tltc.solve_position = mover, True
    pin = cam.tltc.pins.add()
    pin.name, pin.object, pin.vertex = "Lamp", lamp, -1
    for f in range(1, 13):
        scene.frame_set(f)
        aim(cam, (8.0 - 0.6 * f, -8.0, 2.0 + 0.1 * f))
        cam.keyframe_insert("location", frame=f)
        cam.keyframe_insert("rotation_euler", frame=f)
        pin.target = bpy_extras_view(scene, cam, truth)
        pin.keyframe_insert("target", frame=f)
    scene.frame_set(1)
    before = (tuple(lamp.location), tuple(lamp.matrix_world.translation))
    with pytest.raises(RuntimeError, match="'Lamp' is not where it was written at frame"):
        bpy.ops.tltc.triangulate(cameras="ALL", frame_start=1, frame_end=12)
    assert (tuple(lamp.location), tuple(lamp.matrix_world.translation)) == before
    lamp.parent = None  # still now: placed, and each frame's pins measured where Blender puts it
    bpy.context.view_layer.update()
    assert bpy.ops.tltc.triangulate(cameras="ALL", frame_start=1, frame_end=12) == {"FINISHED"}
    worst = 0.0
    for f in range(1, 13):
        scene.frame_set(f)
        x, y = bpy_extras_view(scene, cam, lamp.matrix_world.translation)
        worst = max(worst, np.hypot((x - pin.target[0]) * 1280, (y - pin.target[1]) * 720))
    assert worst < 0.01 and pin.error < 0.01


def test_what_the_pins_do_not_fix_is_not_placed_and_settings_that_differ_are_refused(empty_scene):
    scene, rng = empty_scene, np.random.default_rng(3)
    cams, known, empties, truth = _scene(scene, rng, n_unknown=1, eyes=EYES[:2])
    for cam in cams:  # 3 known and 1 unknown point in 2 free cameras: fewer equations than unknowns
        for pin in cam.tltc.pins:
            pin.enabled = pin.object != known or pin.vertex < 3
    before = _state(cams + empties)
    survey = importlib.import_module("bl_ext.user_default.tltc.tltc_addon.survey")
    outcome = survey.solve_set(bpy.context, "ALL")
    assert not outcome.ok and "is not fixed by the pins" in outcome.message, outcome.message
    assert _state(cams + empties) == before and not empties[0].tltc.solved_points
    for cam in cams:
        for pin in cam.tltc.pins:
            pin.enabled = True
    cams[1].tltc.solve_focal = False  # one setting for a joint solve
    outcome = survey.solve_set(bpy.context, "ALL")
    assert not outcome.ok and outcome.code == "mixed_focal", outcome.message
    cams[1].tltc.solve_focal = True
    other = add_camera("Unchosen", lens=35.0)  # shares the first camera's data, not chosen: its lens would change
    other.data = cams[0].data
    bpy.ops.object.select_all(action="DESELECT")
    for cam in cams:
        cam.select_set(True)
    outcome = survey.solve_set(bpy.context, "SELECTED")
    assert not outcome.ok and outcome.code == "shared_with_unchosen", outcome.message
    assert _state(cams + empties) == before


def test_a_parent_of_zero_scale_is_a_sentence_and_nothing_stays_written(empty_scene):
    scene, rng = empty_scene, np.random.default_rng(1)
    cams, _, empties, truth = _scene(scene, rng, n_unknown=3)
    parent = bpy.data.objects.new("Flat", None)
    scene.collection.objects.link(parent)
    parent.scale = (0.0, 0.0, 0.0)
    empties[2].parent = parent
    bpy.context.view_layer.update()
    before = [tuple(e.location) for e in empties]
    with pytest.raises(RuntimeError, match="cannot be written"):
        bpy.ops.tltc.triangulate(cameras="ALL")
    assert [tuple(e.location) for e in empties] == before
