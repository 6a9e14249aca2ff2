"""Compositor nodes that put the render on its plate through the plate's lens.

The render is a pinhole image; the plate (the camera's clip) came through a lens. So the render
goes through the clip's own distortion (Movie Distortion, Distort: the model Blender's tracker and
core share) and over the clip (Alpha Over, the render transparent where it is empty):

    Render Layers -> Movie Distortion (Distort) -> Translate -> Alpha Over (over the Movie Clip) -> output

Movie Distortion translates its output on 4.4 and later (by whole pixels up to 5.1, by half pixels
from 5.2: tltc_addon/versions.py says how and why). The translation depends on the lens, the
principal point and the image size, so it is measured here, once per set-up: a dot at the principal
point (which no lens moves) goes through the same node in a throw-away scene, and the Translate node
takes the dot's displacement back. Change the lens afterwards and run the set-up again.

Nothing of the user's compositor is lost: on 5.0 and later a compositor node group of the user's
gets a fake user (it stays in the file) and ours takes its place; on 4.x, where the compositor is
the scene's own tree, ours is built beside the user's nodes (named "TLTC ...") and the user's
Composite node takes ours.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from dataclasses import dataclass

import bpy
import numpy as np

from . import bridge, lens_export, versions

GROUP_NAME = "TLTC Through the Lens"
PREFIX = "TLTC "  # the names of our nodes in a 4.x scene tree, beside the user's
SIGMA = 1.5  # px: the probe dot's Gaussian
# The translation is rounded to the release's step, then a quarter pixel more is added and the
# Translate node samples nearest: the translated image's pixels then sit a quarter pixel off the
# frame's and round onto them the same way every time (exactly between two pixels, rounding would
# be left to chance), in the probe and in the set-up alike.
NUDGE = 0.25


@dataclass
class Composite:
    """What a set-up did: shift, the translation taken back (x, y up, pixels; None when it could
    not be measured); kept, the name of the user's compositor node group kept with a fake user
    (""); beside, whether ours was built beside nodes of the user's in a 4.x scene tree."""

    shift: tuple | None
    kept: str = ""
    beside: bool = False
    turned_off: tuple = ()  # 5.3: the names of the user's compositor effects turned off for render
    compositing_on: bool = False  # Output > Post Processing > Compositing was off and is turned on


def _probe_tree(scene):
    """An empty compositor for the throw-away probe scene, and its output node."""
    if versions.COMPOSITOR_GROUP:
        tree = bpy.data.node_groups.new("TLTC lens probe", "CompositorNodeTree")
        versions.set_compositor(scene, tree)
    else:
        tree = versions.scene_tree(scene)
        tree.nodes.clear()
    return tree, versions.output_node(tree)


def _scene_tree(scene) -> tuple:
    """(tree, output node, Composite) where the set-up builds its nodes in `scene`, the user's own
    compositor kept."""
    if versions.COMPOSITOR_EFFECTS:  # 5.3: an effect of our own; the user's stay, off for render
        effects = scene.compositor_effects
        ours = next((e for e in effects if e.node_group is not None and e.node_group.name.startswith(GROUP_NAME)),
                    None)  # fmt: skip
        if ours is None:
            ours = effects.new(GROUP_NAME)
            ours.node_group = bpy.data.node_groups.new(GROUP_NAME, "CompositorNodeTree")
        else:
            ours.node_group.nodes.clear()  # ours from an earlier set-up: rebuilt in place
        ours.enable_for_render = True
        effects.active = ours
        turned_off = tuple(e.name for e in effects if e != ours and e.enable_for_render)
        for e in effects:
            if e != ours:
                e.enable_for_render = False
        tree = ours.node_group
        return tree, versions.output_node(tree), Composite(None, turned_off=turned_off)
    if versions.COMPOSITOR_GROUP:
        kept = ""
        tree = versions.compositor(scene)
        if tree is not None and tree.name.startswith(GROUP_NAME) and tree.users <= 1:
            tree.nodes.clear()  # ours from an earlier set-up: rebuilt in place
        else:
            if tree is not None:
                tree.use_fake_user = True  # the user's: stays in the file
                kept = tree.name
            tree = bpy.data.node_groups.new(GROUP_NAME, "CompositorNodeTree")
            versions.set_compositor(scene, tree)
        return tree, versions.output_node(tree), Composite(None, kept)
    tree = versions.scene_tree(scene)
    for node in [n for n in tree.nodes if n.name.startswith(PREFIX)]:
        tree.nodes.remove(node)  # ours from an earlier set-up
    theirs = [n for n in tree.nodes if n.bl_idname == "CompositorNodeComposite" and not n.mute]
    beside = any(n.bl_idname not in ("CompositorNodeComposite", "CompositorNodeRLayers") for n in tree.nodes)
    out = theirs[0] if theirs else _ours(versions.output_node(tree), "Composite")
    return tree, out, Composite(None, "", beside)


def _ours(node, role):
    """node named as ours (a rebuild removes what carries PREFIX), labelled so unless it has a label."""
    node.name = PREFIX + role
    node.label = node.label or PREFIX + role
    return node


def _distort_node(tree, clip):
    node = tree.nodes.new("CompositorNodeMovieDistortion")
    node.clip = clip
    versions.set_distortion_mode(node, "DISTORT")
    return node


def _translate_node(tree, shift):
    """Translate by -shift (x, y up, pixels), sampled nearest, NUDGE more where the node translates."""
    node = tree.nodes.new("CompositorNodeTranslate")
    node.label = "Movie Distortion's shift, taken back"
    nudge = NUDGE if versions.DISTORTION_NODE_STEP else 0.0
    node.inputs["X"].default_value = nudge - shift[0]
    node.inputs["Y"].default_value = nudge - shift[1]
    versions.set_interpolation(node, "NEAREST")
    return node


def frame_size(scene) -> tuple[int, int]:
    w, h = bridge.render_to_frame_size(scene.render)
    return int(round(w)), int(round(h))


def node_shift(clip, size, like=None) -> tuple | None:
    """The translation (x, y up, pixels, a multiple of versions.DISTORTION_NODE_STEP) that Movie
    Distortion (Distort) adds on this Blender to an image of `size` through `clip`'s lens (with the
    compositor settings of scene `like`), or None where it cannot be measured (the principal point
    too near the frame's edge). (0, 0) where the node adds none (4.2)."""
    step = versions.DISTORTION_NODE_STEP
    if not step:
        return (0, 0)
    w, h = size
    cw, ch = clip.size
    cx, cy = clip.tracking.camera.principal_point_pixels
    px, py = cx * w / cw, cy * h / ch  # the principal point in this image, y up (Blender's frame)
    margin = 8.0 * SIGMA + 12.0  # the dot, and room for a shift of up to 12 px
    if not (margin < px < w - margin and margin < py < h - margin):
        return None
    folder = tempfile.mkdtemp(prefix="tltc-probe-")
    scene = bpy.data.scenes.new("TLTC lens probe")
    image = bpy.data.images.new("TLTC lens probe", w, h, float_buffer=True, alpha=True)
    for name in ("compositor_device", "compositor_precision"):  # the same compositor as the render's
        if like is not None and hasattr(scene.render, name):
            setattr(scene.render, name, getattr(like.render, name))
    result = tree = None
    try:
        xs, ys = np.arange(w) + 0.5, np.arange(h) + 0.5  # pixel centres; rows bottom-up as Blender stores them
        dot = np.outer(np.exp(-0.5 * ((ys - py) / SIGMA) ** 2), np.exp(-0.5 * ((xs - px) / SIGMA) ** 2))
        rgba = np.zeros((h, w, 4), np.float32)
        rgba[..., 0] = dot
        rgba[..., 3] = 1.0
        image.pixels.foreach_set(rgba.ravel())
        image.update()
        scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = w, h, 100
        scene.render.engine = "BLENDER_WORKBENCH"
        scene.render.image_settings.file_format = "OPEN_EXR"
        scene.render.filepath = os.path.join(folder, "probe.exr")
        tree, out = _probe_tree(scene)
        source = tree.nodes.new("CompositorNodeImage")
        source.image = image
        node = _distort_node(tree, clip)
        translate = _translate_node(tree, (0, 0))
        tree.links.new(source.outputs["Image"], node.inputs["Image"])
        tree.links.new(node.outputs["Image"], translate.inputs["Image"])
        tree.links.new(translate.outputs["Image"], out.inputs[0])
        bpy.ops.render.render(write_still=True, scene=scene.name)
        result = bpy.data.images.load(scene.render.filepath, check_existing=False)
        pixels = np.empty(w * h * 4, np.float32)
        result.pixels.foreach_get(pixels)
        red = np.clip(pixels.reshape(h, w, 4)[..., 0].astype(float), 0.0, None)
        near = np.zeros_like(red)
        r = int(math.ceil(margin))
        i0, j0 = int(px), int(py)
        near[j0 - r : j0 + r + 1, i0 - r : i0 + r + 1] = red[j0 - r : j0 + r + 1, i0 - r : i0 + r + 1]
        if near.sum() <= 0.1 * dot.sum():
            return None
        jj, ii = np.mgrid[0:h, 0:w]
        mx = float((near * (ii + 0.5)).sum() / near.sum())
        my = float((near * (jj + 0.5)).sum() / near.sum())
        return (int(round(mx - px)), int(round(my - py)))
    finally:
        if versions.COMPOSITOR_GROUP and tree is not None:
            bpy.data.node_groups.remove(tree)
        bpy.data.scenes.remove(scene)
        bpy.data.images.remove(image)
        if result is not None:
            bpy.data.images.remove(result)
        shutil.rmtree(folder, ignore_errors=True)


def build(scene, clip) -> Composite:
    """Make the scene's compositor the render distorted by `clip`'s lens over `clip`, the user's
    own compositor kept; what was done (the translation taken back, what was kept). With the
    camera set up for overscan, through the Map UV node and the REDISTORT STMap (build_overscan)."""
    cam = scene.camera
    if cam is not None and cam.type == "CAMERA" and cam.tltc.overscan > 0:
        return build_overscan(scene, clip)
    shift = node_shift(clip, frame_size(scene), like=scene)
    tree, out, done = _scene_tree(scene)
    render = _ours(tree.nodes.new("CompositorNodeRLayers"), "Render Layers")
    render.scene = scene
    distort = _ours(_distort_node(tree, clip), "Movie Distortion")
    translate = _ours(_translate_node(tree, shift or (0, 0)), "Translate")
    plate = _ours(tree.nodes.new("CompositorNodeMovieClip"), "Plate")
    plate.clip = clip
    fit = _ours(tree.nodes.new("CompositorNodeScale"), "Plate to Render Size")
    versions.set_scale_to_render(fit)  # a render at another size or percentage than the clip
    over = _ours(tree.nodes.new("CompositorNodeAlphaOver"), "Alpha Over")
    background, foreground = versions.alpha_over_inputs(over)
    tree.links.new(render.outputs["Image"], distort.inputs["Image"])
    tree.links.new(distort.outputs["Image"], translate.inputs["Image"])
    tree.links.new(plate.outputs["Image"], fit.inputs["Image"])
    fitted = fit
    sx, sy = (r / c for r, c in zip(frame_size(scene), clip.size, strict=True))
    if versions.SCALE_NODE_MAPS_INDICES and (sx, sy) != (1.0, 1.0):
        fitted = _ours(tree.nodes.new("CompositorNodeTranslate"), "Plate Scale's Offset")
        fitted.label = "Scale's half-pixel offset, taken back"
        fitted.inputs["X"].default_value = -0.5 * (1.0 - sx)
        fitted.inputs["Y"].default_value = -0.5 * (1.0 - sy)
        versions.set_interpolation(fitted, "BILINEAR")
        tree.links.new(fit.outputs["Image"], fitted.inputs["Image"])
    tree.links.new(fitted.outputs["Image"], background)
    tree.links.new(translate.outputs["Image"], foreground)
    tree.links.new(over.outputs["Image"], out.inputs[0])
    below = min((n.location.y for n in tree.nodes if not n.name.startswith(PREFIX) and n != out), default=300.0)
    y0 = min(0.0, below - 300.0)  # under the user's nodes, where there are any
    for i, node in enumerate((render, distort, translate, over)):
        node.location = (220.0 * i, y0)
    if out.name.startswith(PREFIX) or versions.COMPOSITOR_GROUP:
        out.location = (880.0, y0)
    plate.location = (220.0, y0 - 260.0)
    fit.location = (440.0, y0 - 260.0)
    if fitted is not fit:
        fitted.location = (660.0, y0 - 260.0)
    scene.render.film_transparent = True  # the plate shows wherever the render is empty
    done.compositing_on = not scene.render.use_compositing
    scene.render.use_compositing = True  # Output > Post Processing > Compositing
    done.shift = shift
    return done



def build_overscan(scene, clip) -> Composite:
    """The overscan render redistorted onto the plate: Render Layers -> Map UV (the camera's
    REDISTORT STMap, tltc_addon/lens_export.py, packed in the file) -> Alpha Over onto the clip.
    Map UV's output is the plate's size; the compositor centres it in the (larger) render frame.
    Movie Distortion cannot do this: it knows the clip's principal point, not where the plate lies in
    the overscan render."""
    if versions.MAP_UV_INTERPOLATION_SOCKET:
        image = lens_export.map_image(scene, "REDISTORT")
    else:
        base, weights, size = lens_export.bilinear_images(scene)
    tree, out, done = _scene_tree(scene)
    render = _ours(tree.nodes.new("CompositorNodeRLayers"), "Render Layers")
    render.scene = scene
    stmap = _ours(tree.nodes.new("CompositorNodeImage"), "STMap")
    if versions.MAP_UV_INTERPOLATION_SOCKET:
        stmap.image = image
        remap = _ours(tree.nodes.new("CompositorNodeMapUV"), "Map UV")
        versions.set_map_uv_sampling(remap)
        tree.links.new(render.outputs["Image"], remap.inputs["Image"])
        tree.links.new(stmap.outputs["Image"], remap.inputs["UV"])
        redistorted = remap.outputs["Image"]
    else:
        stmap.image = base
        redistorted = _bilinear_map_uv(tree, render.outputs["Image"], stmap.outputs["Image"], weights, size)
        remap = stmap
    plate = _ours(tree.nodes.new("CompositorNodeMovieClip"), "Plate")
    plate.clip = clip
    over = _ours(tree.nodes.new("CompositorNodeAlphaOver"), "Alpha Over")
    background, foreground = versions.alpha_over_inputs(over)
    tree.links.new(plate.outputs["Image"], background)
    tree.links.new(redistorted, foreground)
    tree.links.new(over.outputs["Image"], out.inputs[0])
    below = min((n.location.y for n in tree.nodes if not n.name.startswith(PREFIX) and n != out), default=300.0)
    y0 = min(0.0, below - 300.0)
    for i, node in enumerate((render, remap, over)):
        node.location = (220.0 * i, y0)
    stmap.location = (0.0, y0 - 300.0)
    plate.location = (220.0, y0 - 300.0)
    if out.name.startswith(PREFIX) or versions.COMPOSITOR_GROUP:
        out.location = (660.0, y0)
    scene.render.film_transparent = True
    done.compositing_on = not scene.render.use_compositing
    scene.render.use_compositing = True
    done.shift = (0, 0)
    return done


def _bilinear_map_uv(tree, image, base_uv, weights_image, size):
    """A bilinear Map UV out of four nearest ones (4.x has no bilinear sampling, versions.py 7):
    the four source pixels around each sample (base_uv: the lower-left one's centre; the others one
    pixel over), mixed by the weights (tx, ty) in colour and, apart, in alpha (Mix keeps its first
    input's alpha). Returns the output socket."""
    sw, sh = size
    links = tree.links

    made = []

    def node(kind, role, **props):
        n = _ours(tree.nodes.new(kind), role)
        for k, v in props.items():
            setattr(n, k, v)
        n.hide = True
        n.location = (160.0 * (len(made) // 8), -600.0 - 40.0 * (len(made) % 8))  # collapsed, in columns
        made.append(n)
        return n

    weights = node("CompositorNodeImage", "STMap Weights", image=weights_image)
    split = node("CompositorNodeSeparateColor", "Weights")
    links.new(weights.outputs["Image"], split.inputs["Image"])
    tx, ty = split.outputs[0], split.outputs[1]
    samples, alphas = {}, {}
    for di, dj in ((0, 0), (1, 0), (0, 1), (1, 1)):
        uv = base_uv
        if di or dj:
            add = node("CompositorNodeMixRGB", f"UV +{di},{dj}", blend_type="ADD", use_clamp=False)
            add.inputs[0].default_value = 1.0
            links.new(base_uv, add.inputs[1])
            add.inputs[2].default_value = (di / sw, dj / sh, 0.0, 1.0)
            uv = add.outputs["Image"]
        sample = node("CompositorNodeMapUV", f"Map UV {di},{dj}", filter_type="NEAREST")
        links.new(image, sample.inputs["Image"])
        links.new(uv, sample.inputs["UV"])
        alpha = node("CompositorNodeSeparateColor", f"Alpha {di},{dj}")
        links.new(sample.outputs["Image"], alpha.inputs["Image"])
        samples[di, dj], alphas[di, dj] = sample.outputs["Image"], alpha.outputs[3]

    def mix(a, b, t, role):
        m = node("CompositorNodeMixRGB", role, blend_type="MIX", use_clamp=False)
        links.new(t, m.inputs[0])
        links.new(a, m.inputs[1])
        links.new(b, m.inputs[2])
        return m.outputs["Image"]

    def lerp(a, b, t, role):  # a + t (b - a), in Math nodes
        d = node("CompositorNodeMath", role + " d", operation="SUBTRACT")
        links.new(b, d.inputs[0])
        links.new(a, d.inputs[1])
        p = node("CompositorNodeMath", role + " t", operation="MULTIPLY")
        links.new(d.outputs[0], p.inputs[0])
        links.new(t, p.inputs[1])
        s = node("CompositorNodeMath", role, operation="ADD")
        links.new(a, s.inputs[0])
        links.new(p.outputs[0], s.inputs[1])
        return s.outputs[0]

    below = mix(samples[0, 0], samples[1, 0], tx, "Mix Below")
    colour = mix(below, mix(samples[0, 1], samples[1, 1], tx, "Mix Above"), ty, "Mix")
    below = lerp(alphas[0, 0], alphas[1, 0], tx, "Alpha Below")
    alpha = lerp(below, lerp(alphas[0, 1], alphas[1, 1], tx, "Alpha Above"), ty, "Alpha")
    out = node("CompositorNodeSetAlpha", "Bilinear Map UV", mode="REPLACE_ALPHA")
    links.new(colour, out.inputs["Image"])
    links.new(alpha, out.inputs["Alpha"])
    return out.outputs["Image"]
