"""One solve set-up for every path: the same bad set-ups are refused by Solve Camera, the panel's
warnings, the drag and an animation run, with the same code and the same sentence, and the camera
is left bit for bit as it was."""

import bpy
import pytest

from scenes import addon, camera_state, pinned_rig


def state(cam):
    return repr(camera_state(cam))  # a NaN the set-up put there compares equal to itself


@pytest.fixture
def rig(empty_scene, rng):
    obj, cam = pinned_rig(rng, 8)
    empty_scene.tool_settings.use_keyframe_insert_auto = True  # every path keys: the drag as auto-keying says
    return empty_scene, obj, cam


def _disable_all(scene, obj, cam):
    for p in cam.tltc.pins:
        p.enabled = False


def _delete_object(scene, obj, cam):
    bpy.data.objects.remove(obj)


def _empty_pin(scene, obj, cam):
    empty = bpy.data.objects.new("Empty", None)
    scene.collection.objects.link(empty)
    cam.tltc.pins[2].object = empty


def _constraint(scene, obj, cam):
    c = cam.constraints.new("TRACK_TO")
    c.target = obj


def _driver(scene, obj, cam):
    cam.driver_add("location", 0).driver.expression = "1.0"


def _sheared(scene, obj, cam):
    parent = bpy.data.objects.new("Rig", None)
    scene.collection.objects.link(parent)
    parent.rotation_euler = (0.3, 0.2, 0.5)
    parent.scale = (1.0, 3.0, 1.0)
    cam.parent = parent


def _locked_fcurve(scene, obj, cam):
    from scenes import fcurves

    cam.keyframe_insert("location", frame=1)
    for fc in fcurves(cam):
        if fc.data_path == "location":
            fc.lock = True


def _pin_on_camera(scene, obj, cam):
    cam.tltc.pins[0].object, cam.tltc.pins[0].vertex = cam, -1


def _ortho_shift_and_location(scene, obj, cam):
    cam.data.type = "ORTHO"
    cam.tltc.solve_shift = True


def _hidden(scene, obj, cam):
    obj.hide_viewport = True


def _setattr(path, value):
    def change(scene, obj, cam):
        owner, attr = path.rsplit(".", 1)
        target = {"cam": cam, "data": cam.data, "settings": cam.tltc, "pin": cam.tltc.pins[3]}[owner]
        setattr(target, attr, value)

    return change


def _line(**values):
    """A line added to the rig with some of its values set (a bad set-up of lines)."""

    def change(scene, obj, cam):
        line = cam.tltc.lines.add()
        line.kind, line.object, line.vertex_a, line.vertex_b = "EDGE", obj, 0, 1
        line.start, line.end = (0.3, 0.4), (0.6, 0.5)
        for name, value in values.items():
            if name == "data_type":
                cam.data.type = value
            else:
                setattr(line, name, value)

    return change


BAD = {
    "no_pins": _disable_all,
    "pin_without_object": _delete_object,
    "pin_not_on_mesh": _empty_pin,
    "pin_vertex_missing": _setattr("pin.vertex", 8),
    "target_not_finite": _setattr("pin.target", (float("nan"), 0.5)),
    "target_far_off": _setattr("pin.target", (3.4e38, 0.5)),
    "pin_weight_not_finite": _setattr("pin.weight", float("nan")),
    "nothing_to_solve": lambda s, o, c: [setattr(c.tltc, k, False) for k in ("solve_focal", "solve_location",
                                                                                "solve_rotation")],
    "constrained": _constraint,
    "driven": _driver,
    "camera_type": _setattr("data.type", "PANO"),
    "sheared": _sheared,
    "mirrored": _setattr("cam.scale", (-1.0, 1.0, 1.0)),
    "zero_scale": _setattr("cam.scale", (0.0, 1.0, 1.0)),
    "transform_not_finite": _setattr("cam.location", (float("nan"), 0.0, 0.0)),
    "locked_fcurves": _locked_fcurve,
    "pin_moves_with_camera": _pin_on_camera,
    "ortho_shift_and_location": _ortho_shift_and_location,
    "pin_not_evaluated": _hidden,
    "distortion_without_clip": _setattr("settings.solve_distortion", "K1"),
    "line_without_object": _line(object=None),
    "line_vertex_missing": _line(vertex_b=99),
    "line_not_finite": _line(start=(float("nan"), 0.5)),
    "line_degenerate": _line(end=(0.3, 0.4)),
    "line_weight_not_finite": _line(weight=float("nan")),
    "line_direction_zero": _line(kind="DIRECTION", axis="EDGE", vertex_b=0),
    "lines_orthographic": _line(data_type="ORTHO"),
}  # fmt: skip


@pytest.mark.parametrize("code", sorted(BAD))
def test_every_path_refuses_the_same_way(rig, code):
    scene, obj, cam = rig
    BAD[code](scene, obj, cam)
    bpy.context.view_layer.update()
    before = state(cam)
    actions, drag, animation, refusals = (addon(n) for n in ("actions", "drag", "animation", "refusals"))

    # Solve Camera: the outcome, then the operator (its ERROR report raises in background mode).
    outcome = actions.solve_camera(bpy.context, keyframe=True)
    assert not outcome.ok and outcome.code == code, outcome.message
    sentence = outcome.message
    if code.startswith("line"):  # a line's sentence speaks of the line, never of a pin
        assert "pin" not in sentence.lower(), sentence
    with pytest.raises(RuntimeError) as raised:
        bpy.ops.tltc.solve(keyframe=True)
    assert sentence in str(raised.value)
    assert state(cam) == before

    # The panel's warnings show the same sentence before solving.
    assert actions.preview_warnings(bpy.context, cam) == [sentence]

    # The drag refuses to start, the same way.
    pin = next((p for p in cam.tltc.pins if p.enabled), cam.tltc.pins[0])
    with pytest.raises(refusals.Refusal) as refused:
        drag.DragSession(bpy.context, pin)
    assert refused.value.code == code and refused.value.message == sentence
    assert state(cam) == before

    # An animation run refuses before its first frame.
    frame = scene.frame_current
    with pytest.raises(refusals.Refusal) as refused:
        addon("runs").prepare(bpy.context, frame_start=1, frame_end=5)
    assert refused.value.code == code and refused.value.message == sentence
    with pytest.raises(RuntimeError) as raised:
        bpy.ops.tltc.solve_animation(frame_start=1, frame_end=5)
    assert sentence in str(raised.value)
    assert state(cam) == before and scene.frame_current == frame


def test_unnamed_pins_are_named_by_place_object_and_vertex(rig):
    scene, obj, cam = rig
    cam.tltc.pins[3].name = ""
    cam.tltc.pins[3].vertex = 8
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert outcome.code == "pin_vertex_missing"
    assert outcome.message.startswith("Pin 4 ('Points', vertex 8)") and "''" not in outcome.message


def test_a_single_solve_keys_only_the_solved_channels(rig):
    from scenes import fcurves

    scene, obj, cam = rig
    cam.tltc.solve_focal = False
    assert bpy.ops.tltc.solve(keyframe=True) == {"FINISHED"}
    assert {fc.data_path for fc in fcurves(cam)} == {"location", "rotation_euler"}
    assert not fcurves(cam.data)  # the lens was not solved: not keyed
    cam.tltc.solve_focal, cam.tltc.solve_location = True, False
    assert bpy.ops.tltc.solve(keyframe=True) == {"FINISHED"}
    assert {fc.data_path for fc in fcurves(cam.data)} == {"lens"}
