"""The clip a camera's pins are placed on (`cam.tltc.clip`): which clip its pins' tracks are on, its
lens distortion as core takes it (in the render's pixels), whether the camera's background shows
it undistorted, and its tracking camera kept in agreement with the Blender camera (the same focal
length in pixels and principal point) with the solved coefficients. The conversions are bridge's;
this module only reads and writes the Blender objects."""

from __future__ import annotations

import json

from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

from ..core import stmap
from . import bridge, versions


def tracks_clip(scene, cam):
    """The clip whose tracks the pins' `track` names: the camera's Clip, else the scene's active clip."""
    clip = cam.tltc.clip
    return clip if clip is not None else scene.active_clip


def readable(clip) -> bool:
    return clip is not None and clip.size[0] > 0 and clip.size[1] > 0


def coefficient_names(model) -> tuple:
    """The tracking camera's properties holding `model`'s coefficients, in the model's order."""
    return tuple(bridge.CLIP_COEFFICIENTS[model])


def _all_coefficient_names() -> tuple:
    return tuple(dict.fromkeys(n for names in bridge.CLIP_COEFFICIENTS.values() for n in names))


def coefficients(clip) -> dict:
    """{tracking camera property: value} of the clip's distortion model."""
    tc = clip.tracking.camera
    return {name: float(getattr(tc, name)) for name in coefficient_names(tc.distortion_model)}


def overscan(cam):
    """Where the plate lies in the camera's overscan render (a bridge.PlateFrame), or None when
    Set Up Overscan is off (issue 23: tltc_addon.lens_export writes cam.tltc's overscan fields)."""
    settings = cam.tltc
    if settings.overscan <= 0 or not settings.overscan_saved:
        return None
    w, h, ox, oy = settings.overscan_frame
    saved = json.loads(settings.overscan_saved)
    return bridge.PlateFrame((int(saved["resolution_x"]), int(saved["resolution_y"])), (ox, oy), (w, h))


def solve_frame(scene, cam, render=None, data=None) -> tuple:
    """(render, camera data) of the frame the camera's pins, tracks and targets live in: `render`
    (default scene.render) and `data` (default cam.data) as they are; under overscan, the plate's
    frame inside the larger render, with camera data that see it as the render does (its focal
    length in pixels and principal point: PlateFrame.camera_data). A render of another size than the
    overscan's (it changed since) is taken as it is: the solve refuses it (refusals.check_overscan)."""
    render = scene.render if render is None else render
    data = cam.data if data is None else data
    frame = overscan(cam)
    if frame is None or (render.resolution_x, render.resolution_y) != tuple(frame.full):
        return render, data
    return frame.render(render), frame.camera_data(render, data)


def view_of(scene, cam, world) -> tuple:
    """(x, y, depth): where a world point is in the camera's frame ((0, 0) bottom-left, (1, 1)
    top-right; the plate's under overscan) and its depth in front of the camera (Blender's own
    projection, world_to_camera_view)."""
    v = world_to_camera_view(scene, cam, Vector(tuple(float(c) for c in world)))
    frame = overscan(cam)
    if frame is not None and (scene.render.resolution_x, scene.render.resolution_y) == tuple(frame.full):
        return (*(float(c) for c in frame.to_plate((v.x, v.y))[0]), float(v.z))
    x, y = v.x, v.y
    return float(x), float(y), float(v.z)


def clip_lens(clip) -> tuple:
    """(lens (core.Distortion), focal px, principal point (core pixels), pixel aspect, size) of the
    clip's tracking camera, in the clip's own pixels; ValueError for a lens the formulas cannot take."""
    tc = clip.tracking.camera
    size = tuple(int(v) for v in clip.size)
    lens = bridge.clip_camera_to_distortion(tc.distortion_model, coefficients(clip), size)
    pp = bridge.clip_principal_point_to_core(tuple(tc.principal_point_pixels), size)
    return lens, float(tc.focal_length_pixels), pp, float(tc.pixel_aspect), size


def overscan_stale(cam, render) -> str:
    """Why the camera's overscan set-up no longer holds ('' when it does, or is off): the render is
    not the overscan's size any more, or the clip's lens now reaches beyond the frame it was set up
    for (its undistorted border, plus the margin, needs more on some side)."""
    frame = overscan(cam)
    if frame is None:
        return ""
    if (render.resolution_x, render.resolution_y) != tuple(frame.full):
        return (f"the render is {render.resolution_x}x{render.resolution_y}, not the overscan's "
                f"{frame.full[0]}x{frame.full[1]}")  # fmt: skip
    clip = cam.tltc.clip
    if not readable(clip):
        return f"camera '{cam.name}' has no clip to take the plate from"
    try:
        lens, focal, pp, aspect, size = clip_lens(clip)
        now = stmap.overscan_frame(lens, focal, pp, aspect, size, cam.tltc.overscan)
    except ValueError:
        return f"the lens of clip '{clip.name}' cannot be inverted over the plate any more"
    need = (now.offset[0], now.offset[1], now.size[0] - now.offset[0] - size[0], now.size[1] - now.offset[1] - size[1])
    have = (frame.offset[0], frame.offset[1], frame.full[0] - frame.offset[0] - size[0],
            frame.full[1] - frame.offset[1] - size[1])  # fmt: skip
    if any(n > h for n, h in zip(need, have, strict=True)) or size != tuple(frame.size):
        return f"the lens of clip '{clip.name}' reaches beyond the overscan frame it was set up for"
    return ""


def to_plate(cam, xy):
    """Camera-frame coordinates of the render ((m, 2)) as the plate's, under overscan; as they are otherwise."""
    frame = overscan(cam)
    return xy if frame is None else frame.to_plate(xy)


def distortion(scene, cam, render=None):
    """The lens distortion of the camera's clip in the render's pixels (a core.Distortion), or None
    without a readable clip or for an orthographic camera (which has no lens to bend rays).
    render: the frame the camera is solved in (default scene.render)."""
    clip = cam.tltc.clip
    if not readable(clip) or cam.data.type == "ORTHO":
        return None
    tc = clip.tracking.camera
    render = solve_frame(scene, cam)[0] if render is None else render
    size = bridge.clip_size_in_render(render, cam.data, tuple(clip.size), tc.pixel_aspect)
    return bridge.clip_camera_to_distortion(tc.distortion_model, coefficients(clip), size)


def lens_now(scene, cam):
    """distortion(), or None when its coefficients are not numbers (a solve refuses them; adding
    pins and the overlay take the camera as a pinhole)."""
    try:
        return distortion(scene, cam)
    except ValueError:
        return None


def camera_now(scene, cam, lens=None):
    """(intrinsics, core camera) of the camera as it is, through its clip's lens when it has one
    (`lens`: lens_now(scene, cam), when the caller has read it)."""
    intr = bridge.camera_data_to_intrinsics(*solve_frame(scene, cam))
    lens = lens_now(scene, cam) if lens is None else lens
    return intr, bridge.with_distortion(bridge.world_to_core(cam.matrix_world, intr), lens)


def key(cam) -> tuple:
    """What a solve reads of the camera's clip, cheaply (for the panel's preview cache)."""
    clip = cam.tltc.clip
    if clip is None:
        return ()
    tc = clip.tracking.camera
    return (clip.name_full, tuple(clip.size), tc.distortion_model, tc.pixel_aspect, *coefficients(clip).values(),
            tc.focal_length_pixels, *tc.principal_point_pixels)  # fmt: skip


def shows_undistorted(scene, cam) -> bool:
    """Does the camera's background show its clip undistorted (a Movie Clip background with Render
    Undistorted), so the overlay draws the pins undistorted too?"""
    clip, data = cam.tltc.clip, cam.data
    if clip is None or not data.show_background_images:
        return False
    for bg in data.background_images:
        if not (bg.show_background_image and bg.source == "MOVIE_CLIP" and bg.clip_user.use_render_undistorted):
            continue
        shown = scene.active_clip if bg.use_camera_clip else bg.clip
        if shown == clip:
            return True
    return False


# The tracking camera values the add-on last wrote into a clip from its camera, kept on the clip
# (an ID property, saved with the file): a clip that holds them holds the camera's values, not a
# calibration of its own.
AGREED = "tltc_agreed"
FOCAL, PRINCIPAL_POINT = "focal", "principal_point"  # what a tracking camera and a Blender camera share
# Blender's tracking camera of a new clip: a 24 mm lens on a 35 mm sensor, the principal point at
# the clip's centre (BKE_tracking_camera init).
NEW_CLIP_LENS_MM, NEW_CLIP_SENSOR_MM = 24.0, 35.0


def snapshot(clip) -> dict:
    """The exact values of the tracking camera a solve may write, by property name (and what the
    add-on last wrote, under AGREED)."""
    tc = clip.tracking.camera
    saved = {name: getattr(tc, name) for name in _all_coefficient_names()}
    saved["sensor_width"] = tc.sensor_width
    saved["focal_length_pixels"] = tc.focal_length_pixels
    saved["principal_point"] = tuple(tc.principal_point)
    saved[AGREED] = _agreed(clip)
    return saved


def restore(clip, saved: dict) -> None:
    """Put back a snapshot(), setting only what changed."""
    saved = dict(saved)
    agreed = saved.pop(AGREED, {})
    write(clip, saved)
    if _agreed(clip) != agreed:
        _set_agreed(clip, agreed)


def _values(clip) -> dict:
    """{part: values} of the clip's tracking camera now, in the clip's pixels."""
    tc = clip.tracking.camera
    pp = tuple(float(v) for v in tc.principal_point_pixels)
    return {FOCAL: (float(tc.focal_length_pixels),), PRINCIPAL_POINT: pp}


def _agreed(clip) -> dict:
    """{part: values} the add-on last wrote into the clip (AGREED)."""
    held = clip.get(AGREED)
    return {} if held is None else {part: tuple(float(v) for v in held[part]) for part in held.keys()}


def _set_agreed(clip, agreed: dict) -> None:
    if agreed:
        clip[AGREED] = {part: list(values) for part, values in agreed.items()}
    elif AGREED in clip:
        del clip[AGREED]


def calibrated(clip) -> tuple:
    """What the clip's tracking camera holds as a calibration of its own, of FOCAL and
    PRINCIPAL_POINT: values that neither a new clip has nor the add-on last wrote from the camera
    (someone set them: the user, Blender's tracker)."""
    w, h = clip.size
    new = {FOCAL: (NEW_CLIP_LENS_MM / NEW_CLIP_SENSOR_MM * w,), PRINCIPAL_POINT: (0.5 * w, 0.5 * h)}
    now, agreed = _values(clip), _agreed(clip)
    tol = 1e-6 * max(w, h)

    def same(a, b):
        return b is not None and max(abs(x - y) for x, y in zip(a, b, strict=True)) <= tol

    return tuple(part for part in (FOCAL, PRINCIPAL_POINT) if not (same(now[part], new[part])
                                                                   or same(now[part], agreed.get(part))))  # fmt: skip


def calibration(cam, solved, data=None) -> dict:
    """{camera data property: value}: the lens and shift that make the Blender camera agree with
    the calibration its clip holds (calibrated()) of what the solve does not solve, where they
    differ now. The clip is the truth about the lens: the solve takes these values, and writes
    them. {} without a readable clip, for an orthographic camera, or when they agree. A lens or
    shift that is animated (keyed or driven) is the camera's: a clip holds one value for the shot.
    `data`: the camera data in the frame the pins live in (solve_frame's; default cam.data)."""
    clip, data = cam.tltc.clip, cam.data if data is None else data
    if not readable(clip) or data.type != "PERSP":
        return {}
    parts = calibrated(clip)
    tc = clip.tracking.camera
    intr = bridge.clip_intrinsics(data, tuple(clip.size), tc.pixel_aspect)
    wanted = bridge.clip_camera_to_camera_data(intr, tc.focal_length_pixels, tuple(tc.principal_point_pixels))
    out = {}
    if FOCAL in parts and not solved.focal and abs(wanted["lens"] - data.lens) > 1e-6 * data.lens:
        out["lens"] = wanted["lens"]
    shift = (wanted["shift_x"], wanted["shift_y"])
    if PRINCIPAL_POINT in parts and not solved.shift and max(abs(shift[0] - data.shift_x),
                                                              abs(shift[1] - data.shift_y)) > 1e-6:  # fmt: skip
        out["shift_x"], out["shift_y"] = shift
    if out and cam.data.animation_data is not None:
        animated = versions.animated_paths(cam.data)
        out = {path: value for path, value in out.items() if path not in animated}
        if "shift_x" not in out or "shift_y" not in out:
            out.pop("shift_x", None), out.pop("shift_y", None)
    return out


def written_parts(cam, solved) -> tuple:
    """What a solve writes into the camera's clip from the camera, of FOCAL and PRINCIPAL_POINT:
    what it solved, and what the clip holds no calibration of (the rest the camera took from it,
    or keeps, animated)."""
    clip = cam.tltc.clip
    held = calibrated(clip) if readable(clip) else ()
    on = {FOCAL: solved.focal, PRINCIPAL_POINT: solved.shift}
    return tuple(part for part in (FOCAL, PRINCIPAL_POINT) if on[part] or part not in held)


def agreement(scene, cam, parts=None) -> dict:
    """The tracking camera values that agree with the Blender camera as it is now, in the clip's
    pixels (bridge.intrinsics_to_clip_camera): of `parts` (FOCAL, PRINCIPAL_POINT; their values
    only, the clip's sensor width is the user's), or all of them with the sensor width (None: a
    clip just made for the camera, as Match Photo makes). `scene` is not read: the clip's own size
    is the frame."""
    clip = cam.tltc.clip
    data = solve_frame(scene, cam)[1]  # under overscan, the plate's sensor: not the larger render's
    intr = bridge.clip_intrinsics(data, tuple(clip.size), clip.tracking.camera.pixel_aspect)
    values = bridge.intrinsics_to_clip_camera(intr)
    if parts is None:
        return values
    return {_NAMES[p]: values[_NAMES[p]] for p in (FOCAL, PRINCIPAL_POINT) if p in parts}


_NAMES = {FOCAL: "focal_length_pixels", PRINCIPAL_POINT: "principal_point_pixels"}


def write(clip, values: dict) -> None:
    """Set tracking camera properties (only those that change: a clip update re-undistorts the
    viewport's background). focal_length_pixels goes before the principal point, after the clip's
    size is known (it is: a clip without frames is refused before any solve)."""
    tc = clip.tracking.camera
    for name, value in values.items():
        now = getattr(tc, name)
        if (tuple(now) if isinstance(value, tuple) else now) != value:
            setattr(tc, name, value)


def agree(scene, cam, parts=None) -> None:
    """Write the agreement of the tracking camera with the Blender camera (nothing without a clip):
    of `parts` (a solve's: written_parts()), or all of it (None, agreement()); and remember what
    was written (AGREED), as Blender holds it."""
    clip = cam.tltc.clip
    if not readable(clip):
        return
    write(clip, agreement(scene, cam, parts))
    agreed, now = _agreed(clip), _values(clip)
    agreed.update((part, now[part]) for part in ((FOCAL, PRINCIPAL_POINT) if parts is None else parts))
    if agreed != _agreed(clip):
        _set_agreed(clip, agreed)
