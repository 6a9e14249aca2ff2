"""Lock View (GeoTracker's L): the selected pin's point kept at the centre of a zoomed camera view as the
camera moves (a frame change, a solve, a constraint), so any drift between the model and the plate
shows. The view is panned by its camera offset (rv3d.view_camera_offset), which moves the camera
frame across the region by 2 zoom_factor region-widths per unit (view3d_camera_border and
BKE_camera_params_from_view3d in Blender's source: offset = 2 camdx zoom_factor of the view plane);
the frame's place at the last redraw (draw.py records it) is shifted by that, so a view is centred
in the same redraw the camera moved in. While a pin is dragged the view holds still."""

from __future__ import annotations

import math

import bpy
from bpy.app.handlers import persistent

from . import changes, viewport
from .drag_state import FrameRect, centring_offset, shifted_frame, zoom_factor, zoom_for

ZOOM_STEP = 2.0  # turning Lock View on magnifies the camera view this much
MAX_ZOOM = 600.0  # Blender's largest camera zoom (RV3D_CAMZOOM_MAX)
_seen: dict = {}  # rv3d pointer -> (offset, zoom, region size, FrameRect) at its last redraw
_saved: dict = {}  # rv3d pointer -> (offset, zoom) before Lock View was turned on
_held = [False]


def enabled(context=None) -> bool:
    wm = (context or bpy.context).window_manager
    return bool(wm and wm.tltc_view.lock_view)


def hold(on: bool) -> None:
    """Hold every view still (a drag is on: the mouse and the frame must not move under each other)."""
    _held[0] = bool(on)


def seen(context, region, rv3d, rect: FrameRect) -> None:
    """Where a redraw put the camera frame (draw.py, each redraw of a camera view); then, if Lock View
    is on and the pin is off the centre, centre it (for the next redraw)."""
    key = rv3d.as_pointer()
    _seen[key] = (tuple(rv3d.view_camera_offset), rv3d.view_camera_zoom, (region.width, region.height), rect)
    if enabled(context) and not _held[0] and centre(context.scene, region, rv3d):
        bpy.app.timers.register(_redraw_all, first_interval=0.0)  # a redraw cannot be asked for while drawing


def _redraw_all():
    for area in _camera_areas():
        area.tag_redraw()
    return None


def frame_now(region, rv3d) -> FrameRect | None:
    """Where the camera frame is in the region now: the last redraw's place shifted by the offset set
    since (None when the view has not been drawn at this zoom and size yet)."""
    found = _seen.get(rv3d.as_pointer())
    if found is None:
        return None
    offset, zoom, size, rect = found
    if zoom != rv3d.view_camera_zoom or size != (region.width, region.height):
        return None
    return shifted_frame(rect, offset, tuple(rv3d.view_camera_offset), zoom, size)


def pin_frame_point(scene, cam, depsgraph=None):
    """Where the selected pin's point is in the camera frame now ((0, 0) bottom-left to (1, 1) top-right,
    as the overlay draws its dot), or None (no pin, missing, behind the camera)."""
    settings = cam.tltc
    if not settings.pins or settings.active_pin_index >= len(settings.pins):
        return None
    pin = settings.pins[settings.active_pin_index]
    depsgraph = bpy.context.evaluated_depsgraph_get() if depsgraph is None else depsgraph
    dots, _rings, _errors = viewport.pin_marks(scene, cam, depsgraph, FrameRect(0.0, 0.0, 1.0, 1.0), [pin])
    return dots[0]


def centre(scene, region, rv3d, depsgraph=None) -> bool:
    """Pan the camera view so the selected pin's point is at the region's centre; True when it moved."""
    cam = scene.camera
    if cam is None or cam.type != "CAMERA" or rv3d.view_perspective != "CAMERA":
        return False
    rect = frame_now(region, rv3d)
    point = pin_frame_point(scene, cam, depsgraph)
    if rect is None or point is None or not rect.valid:
        return False
    x, y = rect.to_region(*point)
    if math.hypot(x - region.width / 2.0, y - region.height / 2.0) < 0.05:
        return False
    size = (region.width, region.height)
    rv3d.view_camera_offset = centring_offset((x, y), tuple(rv3d.view_camera_offset), rv3d.view_camera_zoom, size)
    return True


def _camera_areas():
    wm = bpy.context.window_manager
    for window in wm.windows if wm else ():
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                yield area


def _views():
    """(area, region, rv3d) of every 3D viewport looking through a camera."""
    for area in _camera_areas():
        rv3d = area.spaces.active.region_3d
        region = next((r for r in area.regions if r.type == "WINDOW"), None)
        if rv3d is not None and region is not None and rv3d.view_perspective == "CAMERA":
            yield area, region, rv3d


@persistent
def follow(scene=None, depsgraph=None) -> None:
    """A handler (frame change, depsgraph update): re-centre every locked camera view."""
    if not enabled() or _held[0]:
        return
    scene = bpy.context.scene
    if depsgraph is not None and depsgraph.scene != scene:
        depsgraph = None
    for area, region, rv3d in _views():
        if centre(scene, region, rv3d, depsgraph):
            area.tag_redraw()


def toggled(settings, context) -> None:
    """Lock View turned on: zoom each camera view in (its offset and zoom kept to put back); off: put
    them back."""
    for _area, region, rv3d in _views():
        key = rv3d.as_pointer()
        if settings.lock_view:
            _saved[key] = (tuple(rv3d.view_camera_offset), rv3d.view_camera_zoom)
            factor = zoom_factor(rv3d.view_camera_zoom) * ZOOM_STEP
            rv3d.view_camera_zoom = min(MAX_ZOOM, zoom_for(factor))
            centre(context.scene, region, rv3d)  # at once, not at the next scene update
        elif key in _saved:
            rv3d.view_camera_offset, rv3d.view_camera_zoom = _saved.pop(key)
    _redraw_all()


HANDLERS = ("frame_change_post", "depsgraph_update_post")


def register():
    changes.bind("lock_view", toggled)
    for name in HANDLERS:
        getattr(bpy.app.handlers, name).append(follow)


def unregister():
    changes.bind("lock_view", None)
    for name in HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if follow in handlers:
            handlers.remove(follow)
    _seen.clear()
    _saved.clear()
