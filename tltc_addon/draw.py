"""The pins drawn over the camera view while the Through-the-Lens tool is active: a dot where the
pin projects, a ring at its target, a line between, coloured by its error."""

from __future__ import annotations

import math

import bpy

from . import drag_state, line_view, plate, viewport
from . import pins as pin_data

TOOL_ID = "tltc.pin_tool"
_handle = None
_shader = None
_SEGMENTS = 20
OUTLIER = (0.7, 0.45, 1.0, 1.0)  # violet: not an error colour, a pin the solve left out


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


def _circle(c, r):
    return [
        (c[0] + r * math.cos(2 * math.pi * k / _SEGMENTS), c[1] + r * math.sin(2 * math.pi * k / _SEGMENTS))
        for k in range(_SEGMENTS)
    ]


def draw_pins():
    context = bpy.context
    view = viewport.camera_view(context)
    if view is None or not tool_active(context):
        return
    scene, cam = context.scene, context.scene.camera
    pins = [p for p in cam.tltc.pins if p.enabled]
    lines = [ln for ln in cam.tltc.lines if ln.enabled]
    if not pins and not lines:
        return
    region, rv3d = view
    rect = viewport.frame_rect(scene, cam, region, rv3d)
    if not rect.valid:
        return
    lens = plate.lens_now(scene, cam)  # the clip's lens read once per redraw, for the lines and the pins
    if lines:
        _draw_lines(context, scene, cam, region, rect, lines, lens)
    if not pins:
        return
    dots, rings, errors = viewport.pin_marks(scene, cam, context.evaluated_depsgraph_get(), rect, pins, lens)
    active = cam.tltc.pins[cam.tltc.active_pin_index] if cam.tltc.active_pin_index < len(cam.tltc.pins) else None

    import gpu
    from gpu_extras.batch import batch_for_shader

    shader = _get_shader()
    gpu.state.blend_set("ALPHA")
    gpu.state.line_width_set(2.0)
    frame = scene.frame_current
    for pin, dot, ring, err in zip(pins, dots, rings, errors, strict=True):
        outlier = pin_data.outlier_at(pin, frame)  # left out by the last solve, or at this frame by the last run
        colour = OUTLIER if outlier else drag_state.error_colour(err)
        selected = pin == active
        shader.bind()
        if outlier:  # a cross through its ring: left out of the last solve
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
    gpu.state.line_width_set(1.0)
    gpu.state.blend_set("NONE")


def _draw_lines(context, scene, cam, region, rect, lines, lens):
    """The camera's lines, coloured by axis (line_view); `lens`: plate.lens_now's."""
    import gpu

    marks = line_view.line_marks(scene, cam, context.evaluated_depsgraph_get(), rect, lines, lens)
    settings = cam.tltc
    active = settings.lines[settings.active_line_index] if settings.active_line_index < len(settings.lines) else None
    gpu.state.blend_set("ALPHA")
    line_view.draw(_get_shader(), marks, region, active)
    gpu.state.blend_set("NONE")


def register():
    global _handle
    _handle = bpy.types.SpaceView3D.draw_handler_add(draw_pins, (), "WINDOW", "POST_PIXEL")


def unregister():
    global _handle, _shader
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
    _handle = None
    _shader = None
