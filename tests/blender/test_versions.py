"""Each difference tltc_addon/versions.py names, checked against the Blender that runs the test
(make test: 4.2, 4.5, 5.0; make test-latest: 5.2, 5.3). The Movie Distortion node's translation and
pixel aspect (4. and 5.) are measured in test_distortion_compositor.py and test_compositing.py."""

import bpy
import pytest

from scenes import add_camera, addon


@pytest.fixture
def versions(installed):
    return addon("versions")


def test_layered_actions_are_what_the_api_has(versions):
    assert versions.LAYERED_ACTIONS == (bpy.app.version >= (4, 4, 0))
    assert versions.COMPOSITOR_GROUP == (bpy.app.version >= (5, 0, 0))
    assert versions.NODE_OPTIONS_AS_SOCKETS == (bpy.app.version >= (5, 0, 0))
    assert versions.COMPOSITOR_EFFECTS == (bpy.app.version >= (5, 3, 0))


def test_keys_written_in_bulk_land_where_keyframe_insert_puts_them(empty_scene, versions):
    """The 4.5 bug: the lens keyed in bulk went to a second action (4.5's legacy action.fcurves is a
    view of the first slot), so the camera data's own action never saw them."""
    scene = empty_scene
    cam = add_camera()
    cam.keyframe_insert("location", frame=1)  # as the user keys it: one action, a slot each on 4.4+
    keyframes = addon("keyframes")
    keyframes.key_camera_range(cam, [1.0, 2.0, 3.0], {"lens": [30.0, 31.0, 32.0], "location": [[1, 2, 3]] * 3,
                                                      "rotation_euler": [[0.1, 0.2, 0.3]] * 3}, (1, 3))  # fmt: skip
    ad, dd = cam.animation_data, cam.data.animation_data
    if versions.LAYERED_ACTIONS:
        assert dd.action == ad.action and len(bpy.data.actions) == 1
        assert dd.action_slot is not None and dd.action_slot != ad.action_slot
    else:
        assert dd.action != ad.action
    lens = [fc for fc in versions.fcurves(cam.data) if fc.data_path == "lens"]
    assert len(lens) == 1 and [k.co[0] for k in lens[0].keyframe_points] == [1.0, 2.0, 3.0]
    assert not [fc for fc in versions.fcurves(cam) if fc.data_path == "lens"]
    groups = {fc.group.name for fc in versions.fcurves(cam) if fc.data_path == "rotation_euler"}  # new curves
    assert groups == {"Object Transforms"}
    scene.frame_set(2)
    assert cam.data.lens == pytest.approx(31.0) and tuple(cam.location) == pytest.approx((1.0, 2.0, 3.0))


def test_keys_in_bulk_first_then_keyframe_insert_share_the_curves(empty_scene, versions):
    cam = add_camera()
    addon("keyframes").key_camera_range(cam, [1.0, 2.0], {"lens": [30.0, 31.0]}, (1, 2))
    cam.data.lens = 40.0
    cam.data.keyframe_insert("lens", frame=5)
    lens = [fc for fc in versions.fcurves(cam.data) if fc.data_path == "lens"]
    assert len(lens) == 1 and [k.co[0] for k in lens[0].keyframe_points] == [1.0, 2.0, 5.0]
    assert len(bpy.data.actions) == 1


def test_the_compositor_is_set_and_read_back(empty_scene, versions):
    scene = empty_scene
    if versions.COMPOSITOR_GROUP:
        assert versions.compositor(scene) is None
        tree = bpy.data.node_groups.new("Mine", "CompositorNodeTree")
        versions.set_compositor(scene, tree)
        assert versions.output_node(tree).bl_idname == "NodeGroupOutput"
    else:
        tree = versions.scene_tree(scene)
        assert scene.use_nodes
        assert versions.output_node(tree).bl_idname == "CompositorNodeComposite"
    assert versions.compositor(scene) == tree


def test_node_options_are_set_through_one_call(empty_scene, versions):
    scene = empty_scene
    tree = bpy.data.node_groups.new("Mine", "CompositorNodeTree") if versions.COMPOSITOR_GROUP else \
        versions.scene_tree(scene)  # fmt: skip
    distort = tree.nodes.new("CompositorNodeMovieDistortion")
    translate = tree.nodes.new("CompositorNodeTranslate")
    over = tree.nodes.new("CompositorNodeAlphaOver")
    for mode in ("DISTORT", "UNDISTORT"):
        versions.set_distortion_mode(distort, mode)
        got = distort.inputs["Type"].default_value if versions.NODE_OPTIONS_AS_SOCKETS else distort.distortion_type
        assert got.upper() == mode
    for kind in ("NEAREST", "BILINEAR"):
        versions.set_interpolation(translate, kind)
        got = translate.inputs["Interpolation"].default_value if versions.NODE_OPTIONS_AS_SOCKETS else \
            translate.interpolation  # fmt: skip
        assert got.upper() == kind
    background, foreground = versions.alpha_over_inputs(over)
    assert background != foreground and background.bl_idname == foreground.bl_idname == "NodeSocketColor"


def test_path_options_register_and_take_blend_relative_paths(installed, versions, recwarn):
    class PathProbe(bpy.types.PropertyGroup):
        path: bpy.props.StringProperty(subtype="FILE_PATH", options=versions.PATH_OPTIONS)

    bpy.utils.register_class(PathProbe)  # 4.2 has no such option: PATH_OPTIONS is empty there
    try:
        assert ("PATH_SUPPORTS_BLEND_RELATIVE" in versions.PATH_OPTIONS) == (bpy.app.version >= (4, 5, 0))
    finally:
        bpy.utils.unregister_class(PathProbe)
