"""The loupe: while a pin or a line's end is dragged, a circle around the cursor showing the camera view
there magnified MAGNIFICATION times, the plate or background and the model as the viewport draws them
with the pins' and lines' marks at their magnified places, and a cross-hair at the cursor.

The camera view is drawn into an offscreen buffer (gpu.types.GPUOffScreen.draw_view3d) through the
camera with its frame scaled about the cursor, from the drag's modal step: Blender loses what a
viewport's draw callback draws after a draw_view3d, so the buffer is made between redraws and
draw.py only shows it. The marks are drawn into the buffer, so the circle clips them."""

from __future__ import annotations

import math

from mathutils import Matrix

from . import drag_state
from .drag_state import FrameRect

MAGNIFICATION = 4.0
DIAMETER = 176  # pixels on screen
_SEGMENTS = 64
_PIXELS = Matrix(((2.0 / DIAMETER, 0.0, 0.0, -1.0), (0.0, 2.0 / DIAMETER, 0.0, -1.0), (0.0, 0.0, -1.0, 0.0),
                  (0.0, 0.0, 0.0, 1.0)))  # the buffer's pixels onto -1..1  # fmt: skip
_state: dict = {}  # offscreen, centre (region pixels), region (its pointer)


def enabled(context) -> bool:
    return context.window_manager.tltc_view.loupe


def render(context, rect: FrameRect, mouse, marks=None) -> bool:
    """Draw the loupe's buffer for the cursor at `mouse` (region pixels) in the context's camera view
    (from a modal operator's step, never from a draw callback); `marks(rect, width, height)` draws the
    pins' marks with the camera frame at `rect` into a buffer of that size (draw.marks_in), or None.
    False when it is off or cannot be made."""
    if not enabled(context):
        clear()
        return False
    import gpu

    scene, region, space = context.scene, context.region, context.space_data
    cam = scene.camera
    if cam is None or cam.type != "CAMERA" or not rect.valid:
        return False
    depsgraph = context.evaluated_depsgraph_get()
    r = scene.render
    s = r.resolution_percentage / 100.0
    projection = cam.calc_matrix_camera(depsgraph, x=max(1, round(r.resolution_x * s)),
                                        y=max(1, round(r.resolution_y * s)), scale_x=r.pixel_aspect_x,
                                        scale_y=r.pixel_aspect_y)  # fmt: skip
    view = cam.matrix_world.normalized().inverted()
    offscreen = _state.get("offscreen")
    if offscreen is None:
        try:
            offscreen = _state["offscreen"] = gpu.types.GPUOffScreen(DIAMETER, DIAMETER)
        except Exception:  # no GPU (background mode) or out of memory: no loupe
            return False
    zoom = Matrix(drag_state.loupe_zoom(rect, mouse, DIAMETER, MAGNIFICATION))
    offscreen.draw_view3d(scene, context.view_layer, space, region, view, zoom @ projection,
                          do_color_management=False)  # fmt: skip
    with offscreen.bind():
        with gpu.matrix.push_pop(), gpu.matrix.push_pop_projection():
            gpu.matrix.load_identity()
            gpu.matrix.load_projection_matrix(_PIXELS)
            if marks is not None:
                marks(drag_state.magnified_rect(rect, mouse, DIAMETER, MAGNIFICATION), DIAMETER, DIAMETER)
    _state.update(centre=tuple(mouse), region=region.as_pointer())
    return True


def draw(context, region) -> None:
    """Show the loupe in the region it was made for (draw.py's callback)."""
    offscreen, centre = _state.get("offscreen"), _state.get("centre")
    if offscreen is None or centre is None or _state.get("region") != region.as_pointer():
        return
    import gpu
    from gpu_extras.batch import batch_for_shader

    cx, cy = centre
    radius = DIAMETER / 2.0
    ring = [(math.cos(2 * math.pi * k / _SEGMENTS), math.sin(2 * math.pi * k / _SEGMENTS)) for k in range(_SEGMENTS)]
    pos, uv = [], []
    for k in range(_SEGMENTS):
        for c, s in ((0.0, 0.0), ring[k], ring[(k + 1) % _SEGMENTS]):
            pos.append((cx + radius * c, cy + radius * s))
            uv.append((0.5 + 0.5 * c, 0.5 + 0.5 * s))
    image = gpu.shader.from_builtin("IMAGE")
    image.bind()
    image.uniform_sampler("image", offscreen.texture_color)
    batch_for_shader(image, "TRIS", {"pos": pos, "texCoord": uv}).draw(image)
    colour = gpu.shader.from_builtin("UNIFORM_COLOR")
    gpu.state.blend_set("ALPHA")
    colour.bind()
    for width, rgba, r in ((3.0, (0.0, 0.0, 0.0, 0.6), radius + 1.5), (1.5, (1.0, 1.0, 1.0, 0.9), radius)):
        gpu.state.line_width_set(width)
        loop = [(cx + r * ring[k % _SEGMENTS][0], cy + r * ring[k % _SEGMENTS][1]) for k in range(_SEGMENTS + 1)]
        colour.uniform_float("color", rgba)
        batch_for_shader(colour, "LINE_STRIP", {"pos": loop}).draw(colour)
    gpu.state.line_width_set(1.0)
    gap, arm = 6.0, 18.0  # the cross-hair at the cursor, open at its centre
    cross = [(cx - arm, cy), (cx - gap, cy), (cx + gap, cy), (cx + arm, cy), (cx, cy - arm), (cx, cy - gap),
             (cx, cy + gap), (cx, cy + arm)]  # fmt: skip
    colour.uniform_float("color", (1.0, 1.0, 1.0, 0.9))
    batch_for_shader(colour, "LINES", {"pos": cross}).draw(colour)
    gpu.state.blend_set("NONE")


def shown_at():
    """(centre, region pointer) of the loupe made last, or None (for tests)."""
    if _state.get("offscreen") is None or _state.get("centre") is None:
        return None
    return _state["centre"], _state["region"]


def clear() -> None:
    """No loupe (a drag ended): free its buffer."""
    offscreen = _state.pop("offscreen", None)
    _state.clear()
    if offscreen is not None:
        try:
            offscreen.free()
        except Exception:
            pass
