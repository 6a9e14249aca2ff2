"""The pins and lines drawn over the camera view whenever a 3D viewport looks through the scene's camera
(Overlays popover: Through-the-Lens Pins): a dot where the pin projects, a ring at its target, a line
between, coloured by its error; a pin whose object is gone is grey, crossed and labelled. While a
pin is dragged, the loupe (loupe.py) is drawn over it."""

from __future__ import annotations

import math

import bpy

from . import drag_state, line_view, lock_view, loupe, plate, viewport
from . import pins as pin_data

TOOL_ID = "tltc.pin_tool"
_handle = None
_shader = None
_SEGMENTS = 20
OUTLIER = (0.7, 0.45, 1.0, 1.0)  # violet: not an error colour, a pin the solve left out
MISSING = (0.6, 0.6, 0.6, 1.0)  # grey: its object is no longer in the scene


def _get_shader():
    global _shader
    if _shader is None:  # created on first draw: there is no GPU in background mode
        import gpu

        _shader = gpu.shader.from_builtin("UNIFORM_COLOR")
    return _shader


def tool_active(context) -> bool:
    try:
        tool = context.workspace.tools.from_space_view3d_mode(context.mode, create=False)
    except (AttributeError, TypeError):
        return False
    return tool is not None and tool.idname == TOOL_ID


def shown(context) -> bool:
    """Are the pins drawn in this viewport: its overlays on, and the add-on's overlay on."""
    space = context.space_data
    overlay = getattr(space, "overlay", None)
    if overlay is not None and not overlay.show_overlays:
        return False
    return context.window_manager.tltc_view.show_overlay


def _circle(c, r):
    return [
        (c[0] + r * math.cos(2 * math.pi * k / _SEGMENTS), c[1] + r * math.sin(2 * math.pi * k / _SEGMENTS))
        for k in range(_SEGMENTS)
    ]


class _Size:
    """The drawing area's size, for what is culled at its edges (a region, or the loupe's buffer)."""

    def __init__(self, width, height):
        self.width, self.height = width, height


def draw_pins():
    context = bpy.context
    view = viewport.camera_view(context)
    if view is None:
        return
    region, rv3d = view
    scene, cam = context.scene, context.scene.camera
    rect = viewport.frame_rect(scene, cam, region, rv3d)
    if not rect.valid:
        return
    lock_view.seen(context, region, rv3d, rect)
    if shown(context):
        draw_marks(context, scene, cam, rect, region)
    loupe.draw(context, region)


def marks_in(context, rect, width, height) -> None:
    """The scene camera's marks, where this viewport shows them, drawn with the camera frame at
    `rect` into a drawing area of width x height (the loupe's buffer)."""
    if shown(context):
        scene = context.scene
        draw_marks(context, scene, scene.camera, rect, _Size(width, height))


def draw_marks(context, scene, cam, rect, size) -> None:
    """The camera's lines and pins drawn with the camera frame at `rect` (region pixels, or the loupe's
    magnified frame); `size` has the drawing area's width and height."""
    pins = [p for p in cam.tltc.pins if p.enabled]
    lines = [ln for ln in cam.tltc.lines if ln.enabled]
    if not pins and not lines:
        return
    depsgraph = context.evaluated_depsgraph_get()
    lens = plate.lens_now(scene, cam)  # the clip's lens read once per redraw, for the lines and the pins
    if lines:
        _draw_lines(depsgraph, scene, cam, size, rect, lines, lens)
    if pins:
        _draw_pin_marks(depsgraph, scene, cam, rect, pins, lens)


def _draw_pin_marks(depsgraph, scene, cam, rect, pins, lens) -> None:
    import blf
    import gpu
    from gpu_extras.batch import batch_for_shader

    dots, rings, errors = viewport.pin_marks(scene, cam, depsgraph, rect, pins, lens)
    active = cam.tltc.pins[cam.tltc.active_pin_index] if cam.tltc.active_pin_index < len(cam.tltc.pins) else None
    shader = _get_shader()
    gpu.state.blend_set("ALPHA")
    gpu.state.line_width_set(2.0)
    frame = scene.frame_current
    for pin, dot, ring, err in zip(pins, dots, rings, errors, strict=True):
        missing = pin_data.missing(pin, scene)
        outlier = not missing and pin_data.outlier_at(pin, frame)  # left out by the last solve or run
        colour = MISSING if missing else OUTLIER if outlier else drag_state.error_colour(err)
        selected = pin == active
        shader.bind()
        if outlier or missing:  # a cross through its ring: left out of the last solve, or its object gone
            r = 7.0
            cross = [(ring[0] - r, ring[1] - r), (ring[0] + r, ring[1] + r), (ring[0] - r, ring[1] + r),
                     (ring[0] + r, ring[1] - r)]  # fmt: skip
            shader.uniform_float("color", colour)
            batch_for_shader(shader, "LINES", {"pos": cross}).draw(shader)
        if dot is not None:
            shader.uniform_float("color", (1.0, 1.0, 1.0, 0.8))
            batch_for_shader(shader, "LINES", {"pos": [dot, ring]}).draw(shader)
            fan = [dot] + _circle(dot, 4.0 if not selected else 5.5)
            tris = [v for k in range(1, len(fan)) for v in (fan[0], fan[k], fan[k % (len(fan) - 1) + 1])]
            shader.uniform_float("color", colour)
            batch_for_shader(shader, "TRIS", {"pos": tris}).draw(shader)
        ring_pts = _circle(ring, 9.0 if not selected else 11.0)
        loop = [p for k in range(len(ring_pts)) for p in (ring_pts[k], ring_pts[(k + 1) % len(ring_pts)])]
        shader.uniform_float("color", (1.0, 1.0, 1.0, 1.0) if selected else colour)
        batch_for_shader(shader, "LINES", {"pos": loop}).draw(shader)
        if missing:
            blf.size(0, 12)
            blf.color(0, *MISSING[:3], 1.0)
            blf.position(0, ring[0] + 13.0, ring[1] - 4.0, 0.0)
            blf.draw(0, f"{pin.name}: missing")
    gpu.state.line_width_set(1.0)
    gpu.state.blend_set("NONE")


def _draw_lines(depsgraph, scene, cam, size, rect, lines, lens):
    """The camera's lines, coloured by axis (line_view); `lens`: plate.lens_now's."""
    import gpu

    marks = line_view.line_marks(scene, cam, depsgraph, rect, lines, lens)
    settings = cam.tltc
    active = settings.lines[settings.active_line_index] if settings.active_line_index < len(settings.lines) else None
    gpu.state.blend_set("ALPHA")
    line_view.draw(_get_shader(), marks, size, active)
    gpu.state.blend_set("NONE")


def draw_overlay_popover(self, context):
    """The add-on's rows in the 3D viewport's Overlays popover, as Blender's own overlays are."""
    layout = self.layout
    view = context.window_manager.tltc_view
    layout.label(text="Through-the-Lens")
    col = layout.column(align=True)
    col.active = context.space_data.overlay.show_overlays
    col.prop(view, "show_overlay", text="Pins and Lines")
    col.prop(view, "loupe", text="Loupe While Dragging")


def register():
    global _handle
    _handle = bpy.types.SpaceView3D.draw_handler_add(draw_pins, (), "WINDOW", "POST_PIXEL")
    bpy.types.VIEW3D_PT_overlay.append(draw_overlay_popover)


def unregister():
    global _handle, _shader
    bpy.types.VIEW3D_PT_overlay.remove(draw_overlay_popover)
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
    _handle = None
    _shader = None
    loupe.clear()

