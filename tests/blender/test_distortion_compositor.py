"""core.Distortion against Blender's own implementation: a grid of small dots rendered through the
compositor's Movie Distortion node (Distort and Undistort), each of the four models, a principal
point off centre, a 3:2 image. Each dot's centroid must land where core puts it.

From 4.4 the node translates its output (tltc_addon/versions.py, 4.): by whole pixels on 4.5 and
5.0, by multiples of half a pixel from 5.2; 4.2 does not. The translation is the same for every dot
of a render (checked here to 0.05 px) and depends on the lens and the principal point (up to 5 px).
The positions are checked after removing that one translation per render, rounded to the release's
step (versions.DISTORTION_NODE_STEP): a translation that were not such a multiple, or a dot off by
more than the noise of its centroid, fails.
"""

import os
import tempfile

import bpy
import numpy as np
import pytest

from core.distortion import Distortion
from scenes import addon, dot_centroid, dot_image

W, H = 240, 160
FOCAL = 200.0
PP_BLENDER = (131.0, 77.0)  # principal_point_pixels: y up from the bottom-left
PP_CORE = (PP_BLENDER[0], H - PP_BLENDER[1])
SIGMA = 1.4  # px, each dot a sampled Gaussian
TOL = 0.05  # px

LENSES = {
    "POLYNOMIAL": {"k1": -0.15, "k2": 0.03, "k3": -0.004},
    "DIVISION": {"division_k1": -0.08, "division_k2": 0.01},
    "NUKE": {"nuke_k1": 0.06, "nuke_k2": 0.01},
    "BROWN": {"brown_k1": -0.12, "brown_k2": 0.02, "brown_k3": 0.003, "brown_k4": -0.0005, "brown_p1": 0.01,
              "brown_p2": -0.015},  # fmt: skip
}
ORDER = {
    "POLYNOMIAL": ("k1", "k2", "k3"),
    "DIVISION": ("division_k1", "division_k2"),
    "NUKE": ("nuke_k1", "nuke_k2"),
    "BROWN": ("brown_k1", "brown_k2", "brown_k3", "brown_k4", "brown_p1", "brown_p2"),
}
SHIFTS = {}  # (model, mode) -> the translation measured on this Blender, y up
# With a lens of zero coefficients the node's output is its input, translated by this much (y up):
# (versions.DISTORTION_NODE_STEP -> translation) as measured on 4.2; 4.5 and 5.0; 5.2 and 5.3.
ZERO_LENS_SHIFT = {0.0: (0, 0), 1.0: (-1, -1), 0.5: (0, 0)}


@pytest.fixture(autouse=True)
def versions(installed):
    return addon("versions")


def dots():
    gx, gy = np.meshgrid(np.linspace(16.3, W - 15.8, 9), np.linspace(14.6, H - 13.9, 6))
    return np.column_stack([gx.ravel(), gy.ravel()])  # core pixels, y down, pixel i's centre at i + 0.5


def render_through_the_node(points, model, values, mode):
    """The dots through Movie Distortion (mode 'DISTORT' or 'UNDISTORT'), as a top-down array."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    folder = tempfile.mkdtemp()
    rgba = np.zeros((H, W, 4), np.float32)
    rgba[..., 3] = 1.0
    rgba[..., :3] = dot_image(points, (W, H), SIGMA)[::-1, :, None]  # Blender's rows run bottom-up
    image = bpy.data.images.new("dots", W, H, float_buffer=True)
    image.pixels.foreach_set(rgba.ravel())
    image.filepath_raw = os.path.join(folder, "dots.exr")
    image.file_format = "OPEN_EXR"
    image.save()
    clip = bpy.data.movieclips.load(image.filepath_raw)
    cam = clip.tracking.camera
    cam.units = "PIXELS"
    cam.focal_length_pixels = FOCAL  # after the clip's size is known
    cam.principal_point_pixels = PP_BLENDER
    cam.distortion_model = model
    for name, value in values.items():
        setattr(cam, name, value)
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = W, H, 100
    scene.render.engine = "BLENDER_WORKBENCH"
    versions = addon("versions")
    if versions.COMPOSITOR_GROUP:
        tree = bpy.data.node_groups.new("Compositor", "CompositorNodeTree")
        versions.set_compositor(scene, tree)
    else:
        tree = versions.scene_tree(scene)
        tree.nodes.clear()
    out = versions.output_node(tree)
    source = tree.nodes.new("CompositorNodeMovieClip")
    source.clip = clip
    node = tree.nodes.new("CompositorNodeMovieDistortion")
    node.clip = clip
    versions.set_distortion_mode(node, mode)
    tree.links.new(source.outputs["Image"], node.inputs["Image"])
    tree.links.new(node.outputs["Image"], out.inputs[0])
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.filepath = os.path.join(folder, "out.exr")
    bpy.ops.render.render(write_still=True)
    result = bpy.data.images.load(scene.render.filepath)
    pixels = np.empty(W * H * 4, np.float32)
    result.pixels.foreach_get(pixels)
    return pixels.reshape(H, W, 4)[::-1, :, 0].astype(float)


def measure(model, values, mode, lens):
    """(predicted, measured) core pixels of the dots that land well inside the frame."""
    points = dots()
    predicted = (lens.distort if mode == "DISTORT" else lens.undistort)(points, FOCAL, PP_CORE)
    img = render_through_the_node(points, model, values, mode)
    inside = np.all((predicted > 16.0) & (predicted < np.array([W, H]) - 16.0), axis=1)
    assert inside.sum() >= 20
    measured = np.array([dot_centroid(img, p, search=8, radius=6) for p in predicted[inside]])
    return points[inside], predicted[inside], measured


def node_shift(residual):
    """The node's translation in Blender's y-up frame, rounded to the release's step, and what it
    leaves of the residual."""
    step = addon("versions").DISTORTION_NODE_STEP
    shift = np.round(residual.mean(axis=0) / step) * step if step else np.zeros(2)
    return (float(shift[0]), float(-shift[1])), residual - shift


@pytest.mark.parametrize("mode", ["DISTORT", "UNDISTORT"])
@pytest.mark.parametrize("model", list(LENSES))
def test_each_dot_lands_where_core_puts_it(model, mode):
    values = LENSES[model]
    lens = Distortion(model, tuple(values[n] for n in ORDER[model]), (W, H))
    points, predicted, measured = measure(model, values, mode, lens)
    assert np.abs(predicted - points).max() > 1.0  # the lens moves the dots
    shift, left = node_shift(measured - predicted)
    SHIFTS[(model, mode)] = shift
    print(f"Blender {bpy.app.version_string} {model} {mode}: the node's shift {shift} (y up); "
          f"worst residual after it {np.abs(left).max():.3f} px")  # fmt: skip
    assert np.abs(left).max() < TOL, (model, mode, np.abs(left).max())
    # ... and each comes back through the inverse
    seen = measured - (measured - predicted - left)  # the measured positions, the shift removed
    back = (lens.undistort if mode == "DISTORT" else lens.distort)(seen, FOCAL, PP_CORE)
    assert np.abs(back - points).max() < 1.5 * TOL


def test_browns_tangential_terms_act_in_blenders_y_up_frame():
    """Applied literally in core's y-down frame (p2 with the other sign), BROWN misses Blender's
    render by more than half a pixel: the test above can tell the two apart."""
    values = LENSES["BROWN"]
    lens = Distortion("BROWN", tuple(values[n] for n in ORDER["BROWN"]), (W, H))
    literal = lens.with_values({"p2": -values["brown_p2"]})
    points, predicted, measured = measure("BROWN", values, "DISTORT", lens)
    _, left = node_shift(measured - predicted)
    wrong = literal.distort(points, FOCAL, PP_CORE)
    _, left_wrong = node_shift(measured - wrong)
    assert np.abs(left).max() < TOL
    assert np.abs(left_wrong).max() > 0.5


def test_with_zero_coefficients_the_node_shifts_as_each_release_does(versions):
    lens = Distortion("POLYNOMIAL", (0.0, 0.0, 0.0))
    points = dots()
    img = render_through_the_node(points, "POLYNOMIAL", {"k1": 0.0, "k2": 0.0, "k3": 0.0}, "DISTORT")
    measured = np.array([dot_centroid(img, p, search=8, radius=6) for p in lens.distort(points, FOCAL, PP_CORE)])
    shift, left = node_shift(measured - points)
    assert np.abs(left).max() < TOL
    assert shift == ZERO_LENS_SHIFT[versions.DISTORTION_NODE_STEP]


@pytest.mark.parametrize("aspect", [1.25, 0.8])
@pytest.mark.parametrize("model", ["POLYNOMIAL", "NUKE", "BROWN"])
def test_pixel_aspect_is_cores_aspect(model, aspect, versions):
    """The tracking camera's pixel_aspect a is core's aspect (fy = a f; NUKE's half side from
    int(h / a)). 4.2 agrees to 0.06 px. 4.5 and 5.x do not: 1-2 px off, and no translation, not even
    an affine map, takes it back (measured here: worst 1.2-2.3 px), so it is left as it is."""
    if not versions.DISTORTION_NODE_PIXEL_ASPECT:
        pytest.xfail(f"Blender {bpy.app.version_string}'s Movie Distortion does not follow pixel_aspect as 4.2 "
                     "and libmv do")  # fmt: skip
    values = dict(LENSES[model], pixel_aspect=aspect)
    lens = Distortion(model, tuple(LENSES[model][n] for n in ORDER[model]), (W, H))
    points = dots()
    img = render_through_the_node(points, model, values, "DISTORT")
    predicted = lens.distort(points, FOCAL, PP_CORE, aspect)
    inside = np.all((predicted > 16.0) & (predicted < np.array([W, H]) - 16.0), axis=1)
    measured = np.array([dot_centroid(img, p, search=8, radius=6) for p in predicted[inside]])
    assert np.abs(measured - predicted[inside]).max() < 0.06  # the dots resampled onto a stretched grid
    square = lens.distort(points, FOCAL, PP_CORE)[inside]  # the same lens with square pixels is off
    assert np.abs(measured - square).max() > 0.25
