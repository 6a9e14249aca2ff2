"""Lines as pins in Blender (issue 12): cam.tltc.lines read through the one set-up into core's edges and
directions, solved by every path, errors written from the camera as written, the operators, and the
photo-only workflow (three directions of two segments each and two empties, no model) recovering a
synthetic camera."""

import math

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

from scenes import add_camera, add_mesh, addon, aim, camera_state

# A 2 m box from the origin: the photo-only workflow's lines run along its edges.
BOX_LINES = {
    "X": [((0, 2, 0), (2, 2, 0)), ((0, 0, 2), (2, 0, 2))],
    "Y": [((0, 0, 0), (0, 2, 0)), ((2, 0, 2), (2, 2, 2))],
    "Z": [((0, 0, 0), (0, 0, 2)), ((2, 2, 0), (2, 2, 2))],
}
TRUE_EYE, TRUE_LENS = (6.5, -7.0, 4.0), 30.0


def frame_xy(scene, cam, p):
    v = world_to_camera_view(scene, cam, Vector(p))
    return (v.x, v.y)


def add_empty(scene, name, location):
    empty = bpy.data.objects.new(name, None)
    empty.location = location
    scene.collection.objects.link(empty)
    return empty


def plate_xy(scene, cam, p):
    """Where the camera puts a world point through its clip's lens: frame coordinates on the plate."""
    bridge, plate = addon("bridge"), addon("plate")
    intr = bridge.camera_data_to_intrinsics(scene.render, cam.data)
    camera = bridge.with_distortion(bridge.world_to_core(cam.matrix_world, intr), plate.distortion(scene, cam))
    return tuple(bridge.pixels_to_frame(intr, camera.project(np.array([p], dtype=float)))[0])


def photo_only(scene, clip=None):
    """The photo-only workflow from a synthetic camera: three direction pins of two segments each,
    one point pin on an empty at the origin and one on an empty 2 m along X, every target and
    segment where the true camera sees it (through the clip's lens, on the plate, with a clip);
    then the camera moved off. Returns (cam, truth)."""
    cam = add_camera(lens=TRUE_LENS)
    aim(cam, TRUE_EYE, (1.0, 1.0, 0.8))
    truth = (np.array(cam.matrix_world), cam.data.lens)
    if clip is not None:
        cam.tltc.clip = clip
        frame_xy = plate_xy  # noqa: F811 (through the lens)
    else:
        frame_xy = globals()["frame_xy"]
    for axis, segments in BOX_LINES.items():
        for a, b in segments:
            line = cam.tltc.lines.add()
            line.kind, line.axis, line.name = "DIRECTION", axis, f"{axis}.{len(cam.tltc.lines)}"
            line.start, line.end = frame_xy(scene, cam, a), frame_xy(scene, cam, b)
    for name, where in (("Origin", (0, 0, 0)), ("Scale", (2, 0, 0))):
        empty = add_empty(scene, name, where)
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex, pin.target = name, empty, -1, frame_xy(scene, cam, where)
    # Moved off the shot: 9.7 degrees, 13% of the distance and a 20% longer lens.
    aim(cam, (7.3, -6.2, 4.8), (1.3, 0.7, 1.0), roll=math.radians(4))
    cam.data.lens = TRUE_LENS * 1.2
    bpy.context.view_layer.update()
    return cam, truth


def rotation_angle_deg(A, B):
    R = np.asarray(A)[:3, :3].T @ np.asarray(B)[:3, :3]
    return math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0))))


def assert_recovered(cam, truth):
    M, lens = truth
    W = np.array(cam.matrix_world)
    assert rotation_angle_deg(W, M) < 0.1
    assert abs(cam.data.lens / lens - 1.0) < 0.005
    distance = np.linalg.norm(M[:3, 3])
    assert np.linalg.norm(W[:3, 3] - M[:3, 3]) < 0.005 * distance


def test_photo_only_workflow_recovers_the_camera(empty_scene):
    cam, truth = photo_only(empty_scene)
    assert bpy.ops.tltc.solve() == {"FINISHED"}
    assert_recovered(cam, truth)
    errors = [line.error for line in cam.tltc.lines]
    assert all(0.0 <= e < 0.05 for e in errors), errors
    assert all(0.0 <= p.error < 0.05 for p in cam.tltc.pins)
    assert "6 lines" in cam.tltc.last_message


def test_photo_only_through_the_clips_lens(empty_scene, tmp_path):
    """With a clip whose lens bends lines (k1 = -0.08), the segments and targets are on the plate as it
    is: the solve takes them through the lens and recovers the camera, and the clip's lens is kept."""
    from test_distortion_addon import make_plate

    clip = make_plate(tmp_path / "plate.png", (1280, 720))
    clip.tracking.camera.distortion_model = "POLYNOMIAL"
    clip.tracking.camera.k1 = -0.08
    cam, truth = photo_only(empty_scene, clip)
    assert bpy.ops.tltc.solve() == {"FINISHED"}
    assert_recovered(cam, truth)
    assert all(0.0 <= line.error < 0.05 for line in cam.tltc.lines)
    assert clip.tracking.camera.k1 == pytest.approx(-0.08)
    assert addon("solve_setup").build(bpy.context, keyframe=False).solved.lens  # solved through it


def test_photo_only_from_nothing_and_without_robust(empty_scene):
    cam, truth = photo_only(empty_scene)
    cam.tltc.robust = False
    assert bpy.ops.tltc.solve(initialize=True) == {"FINISHED"}
    assert_recovered(cam, truth)


def test_the_upright_rule_picks_the_camera_over_its_half_turn(empty_scene):
    """Start upside down (a half turn about X): the lines and both points fit that camera too, and the
    solve must come back to the upright one."""
    cam, truth = photo_only(empty_scene)
    from mathutils import Matrix

    cam.matrix_world = Matrix(truth[0].tolist()) @ Matrix.Rotation(math.pi, 4, "Z")
    bpy.context.view_layer.update()
    assert bpy.ops.tltc.solve() == {"FINISHED"}
    assert_recovered(cam, truth)


def test_line_errors_are_measured_through_the_camera_as_written(empty_scene):
    cam, truth = photo_only(empty_scene)
    assert bpy.ops.tltc.solve() == {"FINISHED"}
    line = cam.tltc.lines[0]
    line.end = (line.end[0], line.end[1] + 20.0 / 720.0)  # 20 px off its line at one end
    s = addon("solve_setup").build(bpy.context, keyframe=False)
    measured = addon("actions").measure_written_lines(s)
    assert measured[0] > 3.0 and np.all(measured[1:] < 0.05)


def test_only_lines_moves_rotation_and_lens_and_says_position_cannot_be_seen(empty_scene):
    cam, truth = photo_only(empty_scene)
    for p in cam.tltc.pins:
        p.enabled = False
    before = np.array(cam.matrix_world)[:3, 3].copy()
    notes = addon("actions").preview_warnings(bpy.context, cam)
    assert any("only direction pins" in n.lower() for n in notes), notes
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok, outcome.message
    W = np.array(cam.matrix_world)
    assert rotation_angle_deg(W, truth[0]) < 0.1
    assert abs(cam.data.lens / truth[1] - 1.0) < 0.005
    assert np.allclose(W[:3, 3], before, atol=1e-4)  # the position stays where it was
    assert "position_unconstrained" in {w.code for w in cam.tltc.warnings}


def test_parallel_segments_are_reported(empty_scene):
    cam, _ = photo_only(empty_scene)
    for line in cam.tltc.lines:
        if line.axis == "Z":  # two segments parallel in the image
            line.start, line.end = (line.start[0], 0.2), (line.start[0], 0.8)
    notes = addon("actions").preview_warnings(bpy.context, cam)
    assert any("parallel" in n.lower() for n in notes), notes


def edge_rig(scene):
    """A box mesh seen by a camera, edge lines on four of its edges and pins on four corners, where
    the true camera sees them; then the camera moved off."""
    verts = [(x, y, z) for x in (0, 2) for y in (0, 2) for z in (0, 2)]
    box = add_mesh("Box", verts)
    cam = add_camera(lens=TRUE_LENS)
    aim(cam, TRUE_EYE, (1.0, 1.0, 0.8))
    truth = (np.array(cam.matrix_world), cam.data.lens)
    for a, b in ((0, 1), (1, 3), (4, 6), (6, 7), (2, 6)):
        line = cam.tltc.lines.add()
        line.kind, line.object, line.vertex_a, line.vertex_b = "EDGE", box, a, b
        pa, pb = np.array(verts[a], float), np.array(verts[b], float)
        # Two points along the edge's image line, not its ends.
        line.start = frame_xy(scene, cam, tuple(pa + 0.2 * (pb - pa)))
        line.end = frame_xy(scene, cam, tuple(pa + 0.7 * (pb - pa)))
    for index in (0, 3, 5, 7):
        pin = cam.tltc.pins.add()
        pin.object, pin.vertex, pin.target = box, index, frame_xy(scene, cam, verts[index])
    aim(cam, (7.0, -6.5, 4.4), (1.2, 0.8, 1.0), roll=math.radians(3))
    cam.data.lens = TRUE_LENS * 1.1
    bpy.context.view_layer.update()
    return box, cam, truth


def test_edges_and_points_solve_together(empty_scene):
    box, cam, truth = edge_rig(empty_scene)
    assert bpy.ops.tltc.solve() == {"FINISHED"}
    assert_recovered(cam, truth)
    assert all(0.0 <= line.error < 0.05 for line in cam.tltc.lines)


def test_add_edge_lines_from_selected_edges_never_moves_the_camera(empty_scene):
    box, cam, truth = edge_rig(empty_scene)
    cam.tltc.lines.clear()
    mesh = bpy.data.meshes.new("Frame")
    mesh.from_pydata([tuple(v.co) for v in box.data.vertices], [(0, 1), (1, 3), (4, 6)], [])
    mesh.update()
    frame = bpy.data.objects.new("Frame", mesh)
    empty_scene.collection.objects.link(frame)
    bpy.context.view_layer.objects.active = frame
    frame.select_set(True)
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_all(action="SELECT")
    before = repr(camera_state(cam))
    assert bpy.ops.tltc.line_add_edge() == {"FINISHED"}
    assert len(cam.tltc.lines) == 3 and {ln.kind for ln in cam.tltc.lines} == {"EDGE"}
    with pytest.raises(RuntimeError, match="already"):
        bpy.ops.tltc.line_add_edge()
    bpy.ops.object.mode_set(mode="OBJECT")
    s = addon("solve_setup").build(bpy.context, keyframe=False)
    assert np.all(addon("actions").measure_written_lines(s) < 1e-3)  # each on its edge's projection
    assert repr(camera_state(cam)) == before


def test_add_direction_line_runs_along_the_axis_in_the_camera_now(empty_scene):
    cam, _ = photo_only(empty_scene)
    cam.tltc.lines.clear()
    for axis in ("X", "Y", "Z", "Z"):
        assert bpy.ops.tltc.line_add_direction(axis=axis) == {"FINISHED"}
    assert [ln.axis for ln in cam.tltc.lines] == ["X", "Y", "Z", "Z"]
    s = addon("solve_setup").build(bpy.context, keyframe=False)
    assert np.all(addon("actions").measure_written_lines(s) < 1e-3)  # each on its vanishing line
    a, b = cam.tltc.lines[2], cam.tltc.lines[3]
    assert np.hypot(*(np.array(a.start) - np.array(b.start))) > 0.05  # the second beside the first
    assert bpy.ops.tltc.line_remove() == {"FINISHED"} and len(cam.tltc.lines) == 3


def test_the_drag_moves_a_line_end_and_the_camera_follows(empty_scene):
    cam, truth = photo_only(empty_scene)
    assert bpy.ops.tltc.solve() == {"FINISHED"}
    drag = addon("drag")
    line = cam.tltc.lines[4]  # a Z segment
    before = np.array(cam.matrix_world)
    session = drag.DragSession(bpy.context, line, end=1)
    start = tuple(line.end)
    for step in range(1, 6):
        session.move_to((start[0] + 0.004 * step, start[1]))
    assert np.isfinite(session.rms) and line.error < 0.5  # the dragged end stays on the line (weighted 100)
    assert rotation_angle_deg(np.array(cam.matrix_world), before) > 0.01
    session.cancel()
    assert np.allclose(np.array(cam.matrix_world), before) and tuple(line.end) == start


def test_animation_runs_take_lines(empty_scene):
    cam, truth = photo_only(empty_scene)
    outcome = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=3)
    assert outcome.ok, outcome.message
    assert_recovered(cam, truth)
    assert all(0.0 <= line.error < 0.05 for line in cam.tltc.lines)


def test_animation_runs_with_lines_alone(empty_scene):
    """No point pin at all: each frame is solved from the direction lines, the rotation and lens
    recovered, the position kept (the lines cannot see it)."""
    cam, truth = photo_only(empty_scene)
    for p in cam.tltc.pins:
        p.enabled = False
    before = np.array(cam.matrix_world)[:3, 3].copy()
    outcome = addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=2)
    assert outcome.ok and not outcome.failures, outcome.message
    W = np.array(cam.matrix_world)
    assert rotation_angle_deg(W, truth[0]) < 0.1 and abs(cam.data.lens / truth[1] - 1.0) < 0.005
    assert np.allclose(W[:3, 3], before, atol=1e-4)


def _line_on_deleted(scene, cam, box):
    other = add_mesh("Other", [(0, 0, 0), (1, 0, 0)])
    cam.tltc.lines[0].object = other
    bpy.data.objects.remove(other)


def _line_vertex(scene, cam, box):
    cam.tltc.lines[0].vertex_b = 99


BAD_LINES = {
    "line_without_object": _line_on_deleted,
    "line_vertex_missing": _line_vertex,
    "line_not_finite": lambda s, c, b: setattr(c.tltc.lines[1], "start", (float("nan"), 0.5)),
    "line_degenerate": lambda s, c, b: setattr(c.tltc.lines[1], "end", tuple(c.tltc.lines[1].start)),
    "line_weight_not_finite": lambda s, c, b: setattr(c.tltc.lines[1], "weight", float("nan")),
    "lines_orthographic": lambda s, c, b: setattr(c.data, "type", "ORTHO"),
}


@pytest.mark.parametrize("code", sorted(BAD_LINES))
def test_every_path_refuses_bad_lines_the_same_way(empty_scene, code):
    box, cam, _ = edge_rig(empty_scene)
    BAD_LINES[code](empty_scene, cam, box)
    bpy.context.view_layer.update()
    before = repr(camera_state(cam))
    actions, drag, animation, refusals = (addon(n) for n in ("actions", "drag", "animation", "refusals"))
    outcome = actions.solve_camera(bpy.context, keyframe=False)
    assert not outcome.ok and outcome.code == code, outcome.message
    sentence = outcome.message
    assert sentence.startswith("Line ") or code == "lines_orthographic"
    with pytest.raises(RuntimeError) as raised:
        bpy.ops.tltc.solve()
    assert sentence in str(raised.value)
    assert actions.preview_warnings(bpy.context, cam) == [sentence]
    with pytest.raises(refusals.Refusal) as refused:
        drag.DragSession(bpy.context, cam.tltc.pins[0])
    assert refused.value.code == code and refused.value.message == sentence
    with pytest.raises(refusals.Refusal) as refused:
        addon("runs").prepare(bpy.context, frame_start=1, frame_end=3)
    assert refused.value.code == code and refused.value.message == sentence
    assert repr(camera_state(cam)) == before


@pytest.mark.parametrize("tilt", [0.0, 0.03, 0.3])
def test_a_stray_segment_never_gives_a_wrong_camera_reported_as_solved(empty_scene, tilt):
    """A seventh X segment far off every X edge: core's RANSAC must not keep a consensus that fits
    some camera exactly (no redundancy, or no point left to see the position) and call both point
    pins outliers. The stray segment is the one outlier, the camera is recovered, and the report
    says what was left out. Without Robust the solve is no camera reported as solved at the truth
    either: a poor fit said as such, or no convergence with the camera unchanged."""
    cam, truth = photo_only(empty_scene)
    line = cam.tltc.lines.add()
    line.kind, line.axis = "DIRECTION", "X"
    line.start, line.end = (0.2, 0.2), (0.5, 0.2 + tilt)
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.ok and outcome.level == "WARNING" and "1 outlier" in outcome.message, outcome.message
    assert not any(p.is_outlier for p in cam.tltc.pins), outcome.message
    assert [ln.is_outlier for ln in cam.tltc.lines] == [False] * 6 + [True]
    assert_recovered(cam, truth)


@pytest.mark.parametrize("tilt", [0.0, 0.03, 0.3])
def test_a_stray_segment_without_robust_is_never_reported_as_solved(empty_scene, tilt):
    cam, truth = photo_only(empty_scene)
    cam.tltc.robust = False
    line = cam.tltc.lines.add()
    line.kind, line.axis = "DIRECTION", "X"
    line.start, line.end = (0.2, 0.2), (0.5, 0.2 + tilt)
    before = repr(camera_state(cam))
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert not (outcome.ok and outcome.level == "INFO"), outcome.message
    if outcome.ok:
        assert "cannot all be matched" in outcome.message
    else:
        assert repr(camera_state(cam)) == before and outcome.code == "not_converged"
