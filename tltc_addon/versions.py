"""What differs between the Blender versions tltc runs on, each difference named once, here.

Tested on 4.2 LTS, 4.5 LTS, 5.0, 5.2 LTS and 5.3 (tests/blender/test_versions.py). Where the API
itself tells (a property that exists or not), the difference is read from it, so a release between
the tested ones gets what its API has; where only behaviour differs, the release that was measured
is named. Nothing else in the add-on asks which Blender it runs on.

1. Layered actions (4.4+). An action has slots; an ID's F-curves live in the channelbag of its
   slot (action.layers[0].strips[0].channelbag(slot)). keyframe_insert puts a camera object and its
   camera data in one action, a slot each. 4.4 and 4.5 still answer `action.fcurves`, but only as
   a view of the action's first slot: reading or writing the data's curves through it lands on
   the object's slot, or in a second action (the 4.5 bug this module was written for).
   `bpy_extras.anim_utils.action_ensure_channelbag_for_slot` exists from 5.0 only, and
   `channelbag.fcurves.new(group_name=...)` too: on 4.4-4.5 the group is set afterwards.
2. The compositor. 4.x: the scene's own node tree (scene.use_nodes, scene.node_tree, a Composite
   node). 5.0-5.2: a node group on the scene (scene.compositing_node_group, a Group Output). 5.3: a
   stack of compositor effects (scene.compositor_effects), each with a node group;
   compositing_node_group is deprecated there (it reads and sets the active effect's group).
3. Node options. 5.0+: Movie Distortion's mode and Translate's interpolation are menu input
   sockets ("Type": "Distort"/"Undistort", "Interpolation": "Nearest"), and so are Scale's ("Type":
   "Render Size", "Frame Type": "Stretch"); before, node properties (distortion_type 'DISTORT';
   interpolation "Nearest" on 4.2 but 'NEAREST' on 4.5; space 'RENDER_SIZE', frame_method
   'STRETCH'). Alpha Over's inputs are named Background/Foreground on 5.0+, and are inputs 1 and 2
   before.
4. Where Movie Distortion puts its output (behaviour, measured with a grid of dots in
   tests/blender/test_distortion_compositor.py). Its output image is sized to the lens's reach at
   the frame's edges and placed by its centre, so with an odd difference in size its pixels sit
   half a pixel off the frame's. 4.2 and 4.3 do not resize: no translation. 4.5 and 5.0 put the image
   back on the frame's pixels by whole pixels (nearest), adding a whole-pixel translation that
   depends on the lens (up to 5 px; (-1, -1) for a lens of zero coefficients on 5.0). 5.2 and 5.3
   put it back by interpolation: the translation is then a multiple of half a pixel, and 0 for a
   lens of zero coefficients. In every release the image itself is right: after that one
   translation, every dot lands where libmv's formulas (core.Distortion) put it, within 0.05 px.
   So core and the overlay, which never go through the node, are right on every release, and
   compositing.node_shift measures the translation on each set-up (to the release's step, which
   every translation is a multiple of) and takes it back. The 0.5 px that 5.2 showed against
   core is that translation, not a new pixel-centre convention: a pure translation, the same
   for every dot to 0.014 px (rms), and none at all for a lens of zero coefficients.
5. Movie Distortion and the pixel aspect (behaviour, same test). 4.2 follows the tracking camera's
   pixel_aspect as libmv does (fy = aspect f), to 0.06 px. 4.5, 5.0, 5.2 and 5.3 do not: 1.2-2.1 px
   off, and no translation takes it back. The compositing set-up warns there.
7. The Map UV node (behaviour, tests/blender/test_lens_export.py). It takes a map's blue channel as
   the sample's alpha (a map with blue 0 gives nothing), and samples its image with pixel centres at
   +0.5, the STMap convention. 5.0: an "Interpolation" menu input, Bilinear exact (0.000 px on a
   smooth map). 4.2 and 4.5: a `filter_type` property, NEAREST or ANISOTROPIC (EWA, the default),
   which is up to 0.12 px (4.2) and 0.28 px (4.5) off a bilinear sample on a smooth map of scale 1.1
   (a filter, not an interpolation). So on 4.x the compositing set-up builds the bilinear sample out
   of four Nearest ones (compositing._bilinear_map_uv): the composite then equals a bilinear sample
   through the STMap to 1e-5 on 4.2 and 4.5, as Bilinear does on 5.0.
6. The Scale node (behaviour, tests/blender/test_compositing.py, a plate scaled to a smaller render).
   4.2 maps pixel indices (i -> s i), so the scaled image moves by 0.5 (1 - s) px along each axis
   (y up); 4.5 and later map positions (the pixel centre i + 0.5 -> s (i + 0.5)). The set-up
   translates 4.2's back.
8. File path properties (API, tests/blender/test_lens_export.py). 4.5 and later warn when a path
   property given a '//' (blend-relative) path does not declare PATH_SUPPORTS_BLEND_RELATIVE; 4.2
   has no such option (registering it fails). PATH_OPTIONS is what the export operators declare.
"""

from __future__ import annotations

import bpy

VERSION = tuple(bpy.app.version)

# 1. Layered actions.
LAYERED_ACTIONS = "slots" in bpy.types.Action.bl_rna.properties
try:
    from bpy_extras.anim_utils import action_ensure_channelbag_for_slot as _ensure_bag  # 5.0+
except ImportError:
    _ensure_bag = None
_GROUP_ON_NEW = LAYERED_ACTIONS and (
    "group_name" in bpy.types.ActionChannelbagFCurves.bl_rna.functions["new"].parameters
)

# 2. The compositor.
COMPOSITOR_EFFECTS = "compositor_effects" in bpy.types.Scene.bl_rna.properties  # 5.3+
COMPOSITOR_GROUP = COMPOSITOR_EFFECTS or "compositing_node_group" in bpy.types.Scene.bl_rna.properties  # 5.0+

# 3. Node options as sockets.
NODE_OPTIONS_AS_SOCKETS = "distortion_type" not in bpy.types.CompositorNodeMovieDistortion.bl_rna.properties  # 5.0+

# 4. Movie Distortion's translation: its step in pixels, 0 where it adds none (measured on 4.2, 4.3,
# 4.5, 5.0, 5.2 and 5.3; 4.4 is taken as 4.5, the release that rewrote the CPU compositor, and 5.1 as 5.0).
if VERSION >= (5, 2, 0):
    DISTORTION_NODE_STEP = 0.5
elif VERSION >= (4, 4, 0):
    DISTORTION_NODE_STEP = 1.0
else:
    DISTORTION_NODE_STEP = 0.0

# 5. Whether Movie Distortion follows the clip's pixel aspect.
DISTORTION_NODE_PIXEL_ASPECT = VERSION < (4, 4, 0)

# 6. Whether the Scale node maps pixel indices rather than positions (4.2: an image scaled by s moves
# by 0.5 (1 - s) px along each axis, y up; measured 0.251 px at s = 1/2 and 0.169 at 2/3; 4.5+ do not).
SCALE_NODE_MAPS_INDICES = VERSION < (4, 4, 0)

# 7. Map UV's sampling: an Interpolation socket (5.0+), else a filter_type property (4.x).
MAP_UV_INTERPOLATION_SOCKET = "filter_type" not in bpy.types.CompositorNodeMapUV.bl_rna.properties

# 8. Path properties that take '//' (4.5+: the option exists, measured; 4.2 refuses it).
PATH_OPTIONS = {"PATH_SUPPORTS_BLEND_RELATIVE"} if VERSION >= (4, 5, 0) else set()


# --- 1. F-curves ------------------------------------------------------------------------------------


def _channelbag(action, slot, ensure: bool):
    if _ensure_bag is not None and ensure:
        return _ensure_bag(action, slot)
    for layer in action.layers:
        for strip in layer.strips:
            bag = strip.channelbag(slot)
            if bag is not None:
                return bag
    if not ensure:
        return None
    layer = action.layers[0] if len(action.layers) else action.layers.new("Layer")
    strip = layer.strips[0] if len(layer.strips) else layer.strips.new(type="KEYFRAME")
    return strip.channelbag(slot, ensure=True)


def fcurves(id_data) -> list:
    """The F-curves that animate id_data (none without an action, or without a slot)."""
    ad = id_data.animation_data
    if ad is None or ad.action is None:
        return []
    if not LAYERED_ACTIONS:
        return list(ad.action.fcurves)
    if ad.action_slot is None:
        return []
    bag = _channelbag(ad.action, ad.action_slot, ensure=False)
    return [] if bag is None else list(bag.fcurves)


def animated_paths(id_data) -> set:
    """The data paths of id_data that its action or its drivers set."""
    ad = id_data.animation_data
    drivers = {d.data_path for d in ad.drivers} if ad is not None else set()
    return drivers | {fc.data_path for fc in fcurves(id_data)}


def ensure_fcurves(id_data, partner=None):
    """The F-curve collection new keys of id_data go to, set up as keyframe_insert sets it up: on
    layered actions, the action of `partner` (the camera's object for its data and back) when it
    has one, with a slot of id_data's own; before, an action of id_data's own."""
    ad = id_data.animation_data or id_data.animation_data_create()
    if ad.action is None:
        shared = None
        if LAYERED_ACTIONS and partner is not None and partner.animation_data is not None:
            shared = partner.animation_data.action
        ad.action = shared or bpy.data.actions.new(f"{id_data.name}Action")
    if not LAYERED_ACTIONS:
        return ad.action.fcurves
    if ad.action_slot is None:
        action = ad.action
        slot = next(
            (
                s
                for s in action.slots
                if s.identifier == ad.last_slot_identifier and s.target_id_type in (id_data.id_type, "UNSPECIFIED")
            ),
            None,
        )
        if slot is None:
            slot = action.slots.new(id_type=id_data.id_type, name=id_data.name)
        ad.action_slot = slot
    return _channelbag(ad.action, ad.action_slot, ensure=True).fcurves


def new_fcurve(id_data, fcurves_, data_path: str, index: int, group: str):
    """A new F-curve of id_data in `fcurves_` (what ensure_fcurves gave), in the group named `group`
    ("" for none)."""
    if not LAYERED_ACTIONS:
        return fcurves_.new(data_path, index=index, action_group=group)
    if not group:
        return fcurves_.new(data_path, index=index)
    if _GROUP_ON_NEW:
        return fcurves_.new(data_path, index=index, group_name=group)
    fc = fcurves_.new(data_path, index=index)  # 4.4-4.5: the group set afterwards
    ad = id_data.animation_data
    bag = _channelbag(ad.action, ad.action_slot, ensure=True)
    fc.group = bag.groups.get(group) or bag.groups.new(group)
    return fc


# --- 2. and 3. The compositor ----------------------------------------------------------------------


def compositor(scene):
    """The scene's compositor node tree, or None where it has none (4.x: while use_nodes is off)."""
    if COMPOSITOR_EFFECTS:
        effect = scene.compositor_effects.active
        return None if effect is None else effect.node_group
    if COMPOSITOR_GROUP:
        return scene.compositing_node_group
    return scene.node_tree if scene.use_nodes else None


def set_compositor(scene, tree) -> None:
    """Make `tree` (a CompositorNodeTree node group) the scene's compositor (5.0+; on 5.3 the
    active effect's group, an effect made where there is none)."""
    if COMPOSITOR_EFFECTS:
        effect = scene.compositor_effects.active
        if effect is None:
            effect = scene.compositor_effects.new(tree.name)
        effect.node_group = tree
    else:
        scene.compositing_node_group = tree


def scene_tree(scene):
    """4.x: the scene's own compositor tree, turned on."""
    scene.use_nodes = True
    return scene.node_tree


def output_node(tree):
    """A new output node: a Group Output (5.0+, with an Image output socket) or a Composite node."""
    if COMPOSITOR_GROUP:
        if not any(item.in_out == "OUTPUT" for item in tree.interface.items_tree if item.item_type == "SOCKET"):
            tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
        return tree.nodes.new("NodeGroupOutput")
    return tree.nodes.new("CompositorNodeComposite")


def set_distortion_mode(node, mode: str) -> None:
    """Movie Distortion's mode: 'DISTORT' or 'UNDISTORT'."""
    if NODE_OPTIONS_AS_SOCKETS:
        node.inputs["Type"].default_value = mode.title()
    else:
        node.distortion_type = mode


def set_interpolation(node, kind: str) -> None:
    """Translate's interpolation: 'NEAREST', 'BILINEAR' or 'BICUBIC'."""
    if NODE_OPTIONS_AS_SOCKETS:
        node.inputs["Interpolation"].default_value = kind.title()
        return
    items = [e.identifier for e in node.bl_rna.properties["interpolation"].enum_items]
    node.interpolation = next(e for e in items if e.upper() == kind)


def set_scale_to_render(node) -> None:
    """A Scale node that stretches its image to the render's size (resolution x percentage)."""
    if NODE_OPTIONS_AS_SOCKETS:
        node.inputs["Type"].default_value = "Render Size"
        node.inputs["Frame Type"].default_value = "Stretch"
    else:
        node.space, node.frame_method = "RENDER_SIZE", "STRETCH"


def alpha_over_inputs(node) -> tuple:
    """Alpha Over's (background, foreground) image inputs."""
    if "Background" in node.inputs:
        return node.inputs["Background"], node.inputs["Foreground"]
    return node.inputs[1], node.inputs[2]


def set_map_uv_sampling(node) -> None:
    """Map UV's best sampling on this release: Bilinear (5.0+), else Anisotropic (4.x has no bilinear)."""
    if MAP_UV_INTERPOLATION_SOCKET:
        node.inputs["Interpolation"].default_value = "Bilinear"
    else:
        node.filter_type = "ANISOTROPIC"
