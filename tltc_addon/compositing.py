"""Compositor nodes that put the render on its plate through the plate's lens.

The render is a pinhole image; the plate (the camera's clip) came through a lens. So the render
goes through the clip's own distortion (Movie Distortion, Distort: the model Blender's tracker and
core share) and over the clip (Alpha Over, the render transparent where it is empty):

    Render Layers -> Movie Distortion (Distort) -> Translate -> Alpha Over (over the Movie Clip) -> output

Blender 5.0's compositor is a node group on the scene (`scene.compositing_node_group`), 4.2's the
scene's own node tree. Blender 5.0.1's Movie Distortion node translates its output by whole pixels
((-1, -1) in the y-up frame for a lens of zero coefficients, up to several pixels with a strong lens
and an off-centre principal point; 4.2 does not, tests/blender/test_distortion_compositor.py). The
translation depends on the lens, the principal point and the image size, so on 5.0 it is measured
here, once per set-up: a dot at the principal point (which no lens moves) goes through the same node
in a throw-away scene, and the Translate node takes the dot's displacement back. Change the lens
afterwards and run the set-up again.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile

import bpy
import numpy as np

from . import bridge

NEW_COMPOSITOR = bpy.app.version >= (5, 0, 0)
GROUP_NAME = "TLTC Through the Lens"
SIGMA = 1.5  # px: the probe dot's Gaussian


def _new_tree(scene):
    """An empty compositor for `scene` and its output node."""
    if NEW_COMPOSITOR:
        tree = scene.compositing_node_group
        if tree is not None and tree.name.startswith(GROUP_NAME) and tree.users <= 1:
            tree.nodes.clear()  # ours from an earlier set-up: rebuilt in place
        else:
            tree = bpy.data.node_groups.new(GROUP_NAME, "CompositorNodeTree")
            tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
            scene.compositing_node_group = tree
        out = tree.nodes.new("NodeGroupOutput")
    else:
        scene.use_nodes = True
        tree = scene.node_tree
        tree.nodes.clear()
        out = tree.nodes.new("CompositorNodeComposite")
    return tree, out


def _distort_node(tree, clip):
    node = tree.nodes.new("CompositorNodeMovieDistortion")
    node.clip = clip
    if NEW_COMPOSITOR:
        node.inputs["Type"].default_value = "Distort"
    else:
        node.distortion_type = "DISTORT"
    return node


def _translate_node(tree, shift):
    """Translate by -shift (whole pixels, y up), sampled nearest. On 5.0 a quarter pixel more: the
    distorted image's domain can be an odd number of pixels larger than the frame, which puts the
    nearest sample exactly between two pixels, where rounding is left to chance; a quarter pixel
    off that boundary it is the same every time, in the probe and in the set-up alike."""
    node = tree.nodes.new("CompositorNodeTranslate")
    node.label = "Movie Distortion's shift, taken back"
    nudge = 0.25 if NEW_COMPOSITOR else 0.0
    node.inputs["X"].default_value = nudge - shift[0]
    node.inputs["Y"].default_value = nudge - shift[1]
    if NEW_COMPOSITOR:
        node.inputs["Interpolation"].default_value = "Nearest"
    else:
        node.interpolation = "Nearest"
    return node


def frame_size(scene) -> tuple[int, int]:
    w, h = bridge.render_to_frame_size(scene.render)
    return int(round(w)), int(round(h))


def node_shift(clip, size, like=None) -> tuple[int, int] | None:
    """The whole-pixel translation (x, y up) Movie Distortion (Distort) adds on this Blender to an
    image of `size` through `clip`'s lens (with the compositor settings of scene `like`), or None
    where it cannot be measured (the principal point too near the frame's edge). 0 on 4.2, which
    adds none."""
    if not NEW_COMPOSITOR:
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
    result = None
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
        tree, out = _new_tree(scene)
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
        if NEW_COMPOSITOR and scene.compositing_node_group is not None:
            bpy.data.node_groups.remove(scene.compositing_node_group)
        bpy.data.scenes.remove(scene)
        bpy.data.images.remove(image)
        if result is not None:
            bpy.data.images.remove(result)
        shutil.rmtree(folder, ignore_errors=True)


def build(scene, clip) -> tuple[int, int] | None:
    """Replace the scene's compositor with the render distorted by `clip`'s lens over `clip`; the
    translation that takes 5.0.1's shift back (x, y up, pixels), or None when it could not be
    measured (then the nodes are built without it)."""
    shift = node_shift(clip, frame_size(scene), like=scene)
    tree, out = _new_tree(scene)
    render = tree.nodes.new("CompositorNodeRLayers")
    render.scene = scene
    distort = _distort_node(tree, clip)
    translate = _translate_node(tree, shift or (0, 0))
    plate = tree.nodes.new("CompositorNodeMovieClip")
    plate.clip = clip
    over = tree.nodes.new("CompositorNodeAlphaOver")
    background, foreground = (over.inputs["Background"], over.inputs["Foreground"]) if NEW_COMPOSITOR else (
        over.inputs[1], over.inputs[2])  # fmt: skip
    tree.links.new(render.outputs["Image"], distort.inputs["Image"])
    tree.links.new(distort.outputs["Image"], translate.inputs["Image"])
    tree.links.new(plate.outputs["Image"], background)
    tree.links.new(translate.outputs["Image"], foreground)
    tree.links.new(over.outputs["Image"], out.inputs[0])
    for i, node in enumerate((render, distort, translate, over, out)):
        node.location = (220.0 * i, 0.0)
    plate.location = (440.0, -260.0)
    scene.render.film_transparent = True  # the plate shows wherever the render is empty
    return shift
