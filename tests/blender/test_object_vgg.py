"""Object tracking on a real set (issue 21): the VGG Model-House (../shared/external/vgg-multiview, its
SOURCE.md), views 000-006 with their published cameras (007-009 carry up to 26 px of skew, which core's
camera does not model: left out). One camera is held at view 000's pose; the house, a mesh of the
published 3D points with a pin on every point seen in the views, is tracked as the moving object, one
frame per view, its pins' targets keyed from the published corners. Each frame holds its view's
published intrinsics: focal and principal point as the camera data's lens and shift keyed per frame,
the pixel aspect through scene.render.pixel_aspect_x / _y, which Blender does not let anyone key
(not animatable in RNA, 4.2 and 5.0; an F-curve on "render.pixel_aspect_x" is not evaluated either):
a frame_change_pre handler sets them, the nearest honest set-up (scene.frame_set runs it before the
add-on reads scene.render, as Blender's own render of the frame would see them). Judged from Blender
after frame_set: the evaluated camera's and house's matrix_world, and world_to_camera_view."""

import dataclasses
import math

import bpy
import numpy as np
import pytest
from bpy.app.handlers import persistent
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Euler, Matrix, Vector

from scenes import add_camera, add_mesh, fcurves
from tests import vgg_bundle

W, H = 768, 576  # the Model-House images (SOURCE.md's table)
VIEWS = 7  # 000-006
SENSOR = 36.0
CV_FROM_BLENDER = np.diag([1.0, -1.0, -1.0])
# The house and the held camera pushed off their first pose before the solve (each run finds its own way).
NUDGE_LOC, NUDGE_ROT = Vector((0.25, -0.15, 0.2)), Euler((0.06, -0.04, 0.05), "XYZ")


def published():
    """(cameras [core.Camera] of views 000-006, points (n, 3) in the proper (mirrored) frame, their P
    matrices (3, 4) in that frame (VGG's pixels), observations
    (view, point, targets in tltc pixels)): VGG's pixel origin is the centre of the top-left pixel
    (SOURCE.md's "Pixel origin"), tltc's its corner, so corners and principal points move by +0.5."""
    cams, Ps, points, (view, point, targets) = vgg_bundle.load("Model-House")  # skips where the data is absent
    keep = view < VIEWS
    cams = [dataclasses.replace(c, principal_point=(c.principal_point[0] + 0.5, c.principal_point[1] + 0.5))
            for c in cams[:VIEWS]]  # fmt: skip
    return cams, points, Ps[:VIEWS], (view[keep], point[keep], targets[keep] + 0.5)


def blender_world(cam):
    """The (4, 4) world matrix of the Blender camera at core camera `cam`'s pose (bridge's convention,
    restated: R_blender = R_cv^T diag(1, -1, -1))."""
    M = np.eye(4)
    M[:3, :3] = cam.rotation_matrix.T @ CV_FROM_BLENDER
    M[:3, 3] = cam.position
    return M


def pixel_aspect(aspect):
    """(pixel_aspect_x, pixel_aspect_y) for core's aspect fy / fx (bridge: fy = fx / ycor, ycor = y / x);
    Blender's are at least 1."""
    return (aspect, 1.0) if aspect >= 1.0 else (1.0, 1.0 / aspect)


@pytest.fixture
def aspect_handler():
    """Install a frame_change_pre handler setting the render's pixel aspect from a {frame: (x, y)} table."""
    table = {}

    @persistent  # kept over read_homefile (a test may build a second scene)
    def set_aspect(scene, *_):
        xy = table.get(scene.frame_current)
        if xy is not None:
            scene.render.pixel_aspect_x, scene.render.pixel_aspect_y = xy

    bpy.app.handlers.frame_change_pre.append(set_aspect)
    yield table
    if set_aspect in bpy.app.handlers.frame_change_pre:
        bpy.app.handlers.frame_change_pre.remove(set_aspect)


def build_house(scene, table, solve_for):
    """The scene: the camera at view 000's pose, the house at its published place (its origin at the
    points' centroid, unrotated), pins on the points seen in views 000-006 with targets and weights (1
    seen, 0 not) keyed on frames 1-7, the intrinsics keyed; then the mover (the house for OBJECT, the
    camera for CAMERA) nudged off. Returns (cam, house, truth [(4, 4) house in the camera's frame per
    view], rows [(pin indices seen, their tltc pixels) per view])."""
    cams, points, _Ps, (view, point, targets) = published()
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = W, H, 100
    # The images' size: every corner inside it, every principal point near its centre (within 5%).
    assert targets.min() >= 0.0 and targets[:, 0].max() <= W and targets[:, 1].max() <= H
    assert all(np.hypot(c.principal_point[0] - W / 2, c.principal_point[1] - H / 2) < 0.05 * W for c in cams)
    scene.frame_start, scene.frame_end = 1, VIEWS
    centroid = points.mean(axis=0)
    house = add_mesh("House", points - centroid, location=tuple(centroid))
    house.rotation_mode = "XYZ"
    H0 = np.eye(4)
    H0[:3, 3] = centroid
    cam = add_camera(lens=35.0)
    cam.data.sensor_fit, cam.data.sensor_width = "HORIZONTAL", SENSOR
    cam.matrix_world = Matrix(blender_world(cams[0]).tolist())
    truth = [np.linalg.inv(blender_world(c)) @ H0 for c in cams]
    seen = np.unique(point)
    pin_of = {int(i): k for k, i in enumerate(seen)}
    for i in seen:
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex = f"House:{i}", house, int(i)
    rows = []
    for j, c in enumerate(cams):
        f = j + 1
        table[f] = pixel_aspect(c.aspect)
        scene.frame_set(f)
        ycor = r.pixel_aspect_y / r.pixel_aspect_x
        data = cam.data
        data.lens = c.focal * SENSOR / W
        data.shift_x = (W / 2.0 - c.principal_point[0]) / W
        data.shift_y = (c.principal_point[1] - H / 2.0) * ycor / W
        for path in ("lens", "shift_x", "shift_y"):
            data.keyframe_insert(path, frame=f)
        here = view == j
        ks = np.array([pin_of[int(i)] for i in point[here]])
        uv = targets[here]
        rows.append((ks, uv))
        weights = np.zeros(len(seen))
        weights[ks] = 1.0
        for k, pin in enumerate(cam.tltc.pins):
            pin.weight = weights[k]
            pin.keyframe_insert("weight", frame=f)
        for k, (u, v) in zip(ks, uv, strict=True):
            pin = cam.tltc.pins[int(k)]
            pin.target = (u / W, 1.0 - v / H)  # tltc pixels (y down) to the frame's 0..1 from the bottom-left
            pin.keyframe_insert("target", frame=f)
    mover = house if solve_for == "OBJECT" else cam
    loc, rot, scale = mover.matrix_world.decompose()
    mover.matrix_world = Matrix.LocRotScale(loc + NUDGE_LOC, NUDGE_ROT.to_quaternion() @ rot, scale)
    settings = cam.tltc
    settings.solve_for = solve_for
    if solve_for == "OBJECT":
        settings.tracked_object = house
    settings.solve_focal = False
    settings.solve_shift = False
    settings.lens_mode = "PER_FRAME"
    scene.frame_set(1)
    return cam, house, truth, rows


def relative_poses(scene, cam, house):
    """The house's world matrix in the camera's frame on frames 1-7, as Blender evaluates both."""
    out = []
    for f in range(1, VIEWS + 1):
        scene.frame_set(f)
        dg = bpy.context.evaluated_depsgraph_get()
        C = np.array(cam.evaluated_get(dg).matrix_world, dtype=float)
        Hw = np.array(house.evaluated_get(dg).matrix_world, dtype=float)
        out.append(np.linalg.solve(C, Hw))
    return out


def pose_errors(got, want):
    """(rotation angle between them in radians, position difference / the house's distance) per view. The
    angle is atan2(|vee(R - R^T)|, trace R - 1): acos of the trace alone loses half the digits near 0 (a
    float32 matrix's 1e-7 in the trace reads as 4e-4 rad)."""
    rot, pos = [], []
    for a, b in zip(got, want, strict=True):
        R = a[:3, :3].T @ b[:3, :3]
        w = (R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1])
        rot.append(math.atan2(float(np.linalg.norm(w)), float(np.trace(R)) - 1.0))
        pos.append(float(np.linalg.norm(a[:3, 3] - b[:3, 3]) / np.linalg.norm(b[:3, 3])))
    return np.array(rot), np.array(pos)


def blender_rms(scene, cam, house, rows):
    """Per view: the rms in pixels of Blender's projection of the pinned vertices seen against their corners."""
    out = []
    for f, (ks, uv) in enumerate(rows, start=1):
        scene.frame_set(f)
        dg = bpy.context.evaluated_depsgraph_get()
        ev = house.evaluated_get(dg)
        mw = ev.matrix_world
        d = []
        for k, (u, v) in zip(ks, uv, strict=True):
            p = world_to_camera_view(scene, cam, mw @ ev.data.vertices[cam.tltc.pins[int(k)].vertex].co)
            d.append(((p.x * W - u) ** 2 + ((1.0 - p.y) * H - v) ** 2))
        out.append(math.sqrt(float(np.mean(d))))
    return np.array(out)


def test_blender_does_not_key_the_pixel_aspect(empty_scene):
    """Why the pixel aspect comes from a frame handler: Blender refuses to key it."""
    render = empty_scene.render
    assert not render.bl_rna.properties["pixel_aspect_x"].is_animatable
    with pytest.raises(TypeError, match="not animatable"):
        render.keyframe_insert("pixel_aspect_y", frame=1)


def published_rms(rows_points, Ps, rows):
    """Per view: the rms in pixels of the published P (skew kept) on the corners the pins use."""
    out = []
    for P, X, (_ks, uv) in zip(Ps, rows_points, rows, strict=True):
        p = np.column_stack([X, np.ones(len(X))]) @ P.T
        out.append(math.sqrt(float(np.mean(np.sum((p[:, :2] / p[:, 2:] + 0.5 - uv) ** 2, axis=1)))))
    return np.array(out)


def run(scene, table, solve_for, lens_mode="PER_FRAME", aspect=True):
    """Build the house scene, solve it with Solve Animation and measure it from Blender."""
    cam, house, truth, rows = build_house(scene, table, solve_for)
    if not aspect:  # square pixels on every frame
        table.clear()
        scene.render.pixel_aspect_x = scene.render.pixel_aspect_y = 1.0
    cam.tltc.lens_mode = lens_mode
    held = cam if solve_for == "OBJECT" else house
    held_world = [np.array(m) for m in held_matrices(scene, held)]
    intrinsics = intrinsics_of(scene, cam)
    result = bpy.ops.tltc.solve_animation(frame_start=1, frame_end=VIEWS)
    assert result == {"FINISHED"}, cam.tltc.last_message
    poses = relative_poses(scene, cam, house)
    rot, pos = pose_errors(poses, truth)
    return dict(cam=cam, house=house, held=held, held_world=held_world, intrinsics=intrinsics, poses=poses,
                rot=rot, pos=pos, rms=blender_rms(scene, cam, house, rows), rows=rows)  # fmt: skip


def held_matrices(scene, obj):
    out = []
    for f in range(1, VIEWS + 1):
        scene.frame_set(f)
        out.append(np.array(obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).matrix_world))
    return out


def intrinsics_of(scene, cam):
    """Per frame, after frame_set: (lens, shift_x, shift_y, pixel_aspect_x, pixel_aspect_y)."""
    out = []
    for f in range(1, VIEWS + 1):
        scene.frame_set(f)
        d, r = cam.data, scene.render
        out.append((d.lens, d.shift_x, d.shift_y, r.pixel_aspect_x, r.pixel_aspect_y))
    return out


@pytest.mark.parametrize("solve_for", ["OBJECT", "CAMERA"])
def test_the_house_solves_to_the_published_cameras(empty_scene, aspect_handler, solve_for):
    """Each view's pose of the house relative to the camera within 0.1 degree and 0.5% of its distance
    of the published camera's (measured: 0.078 degree, 0.032%, on view 000, in both modes)."""
    scene = empty_scene
    out = run(scene, aspect_handler, solve_for)
    assert np.degrees(out["rot"]).max() < 0.1, np.degrees(out["rot"])
    assert out["pos"].max() < 0.005, out["pos"]
    # What was held is held: the camera (OBJECT) or the house (CAMERA), and every frame's intrinsics.
    assert all(np.array_equal(a, b) for a, b in zip(held_matrices(scene, out["held"]), out["held_world"],
                                                     strict=True))  # fmt: skip
    assert not {fc.data_path for fc in fcurves(out["held"])} & {"location", "rotation_euler"}
    assert intrinsics_of(scene, out["cam"]) == out["intrinsics"]
    assert len({i[3:] for i in out["intrinsics"]}) == VIEWS  # each view its own pixel aspect, as set
    # Blender's projection of the solved frames against the corners: no worse than the published P's
    # own (skew and all) by more than 0.05 px (measured 0.42-0.84 px, at most 0.041 px over P's).
    cams, points, Ps, _obs = published()
    rows_points = [points[[out["cam"].tltc.pins[int(k)].vertex for k in ks]] for ks, _uv in out["rows"]]
    reference = published_rms(rows_points, Ps, out["rows"])
    assert np.all(out["rms"] <= reference + 0.05), (out["rms"], reference)


def test_the_object_and_camera_solves_agree(empty_scene, aspect_handler):
    """The house tracked (OBJECT) and the camera solved around the static house (CAMERA) give the same
    relative pose on every view to 1e-6 (radians; of the distance), through float32 keys and matrices
    (measured 1.6e-7 rad, 2.3e-7)."""
    a = run(empty_scene, aspect_handler, "OBJECT")
    bpy.ops.wm.read_homefile(use_empty=True)
    aspect_handler.clear()
    b = run(bpy.context.scene, aspect_handler, "CAMERA")
    rot, pos = pose_errors(a["poses"], b["poses"])
    assert rot.max() < 1e-6, rot
    assert pos.max() < 1e-6, pos


def test_square_pixels_miss_the_published_cameras(empty_scene, aspect_handler):
    """The check sees the pixel aspect: the same solve with square pixels on every frame misses the
    published cameras (measured 0.95 degree, 0.96% of the distance)."""
    out = run(empty_scene, aspect_handler, "OBJECT", aspect=False)
    assert np.degrees(out["rot"]).max() > 0.5 and out["pos"].max() > 0.005, (out["rot"], out["pos"])


@pytest.mark.parametrize("lens_mode", ["FIXED", "ZOOM"])
def test_a_joint_lens_refuses_a_pixel_aspect_per_frame(empty_scene, aspect_handler, lens_mode):
    """A Fixed or Zoom lens solves the frames together as one camera: views of their own pixel aspect
    are refused, the house left as it was."""
    scene = empty_scene
    cam, house, _truth, _rows = build_house(scene, aspect_handler, "OBJECT")
    cam.tltc.lens_mode = lens_mode
    before = (tuple(house.location), tuple(house.rotation_euler), house.animation_data)
    with pytest.raises(RuntimeError, match="one pixel aspect"):
        bpy.ops.tltc.solve_animation(frame_start=1, frame_end=VIEWS)
    assert (tuple(house.location), tuple(house.rotation_euler), house.animation_data) == before
    assert "one pixel aspect" in cam.tltc.last_message


def test_a_refused_object_run_says_the_object_is_unchanged(empty_scene, aspect_handler):
    """A refused Solve Animation in OBJECT mode says what it left as it was: the tracked object (as
    verify.refusal_text does, "'House' is unchanged"), not only the camera, which it never moves."""
    scene = empty_scene
    cam, _house, _truth, _rows = build_house(scene, aspect_handler, "OBJECT")
    cam.tltc.lens_mode = "FIXED"
    with pytest.raises(RuntimeError):
        bpy.ops.tltc.solve_animation(frame_start=1, frame_end=VIEWS)
    assert "'House' is unchanged" in cam.tltc.last_message, cam.tltc.last_message
