"""The clip a camera's pins are placed on (`cam.tltc.clip`): which clip its pins' tracks are on, its
lens distortion as core takes it (in the render's pixels), whether the camera's background shows
it undistorted, and its tracking camera kept in agreement with the Blender camera (the same focal
length in pixels and principal point) with the solved coefficients. The conversions are bridge's;
this module only reads and writes the Blender objects."""

from __future__ import annotations

from . import bridge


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


def distortion(scene, cam):
    """The lens distortion of the camera's clip in the render's pixels (a core.Distortion), or None
    without a readable clip or for an orthographic camera (which has no lens to bend rays)."""
    clip = cam.tltc.clip
    if not readable(clip) or cam.data.type == "ORTHO":
        return None
    tc = clip.tracking.camera
    size = bridge.clip_size_in_render(scene.render, cam.data, tuple(clip.size), tc.pixel_aspect)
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
    intr = bridge.camera_data_to_intrinsics(scene.render, cam.data)
    lens = lens_now(scene, cam) if lens is None else lens
    return intr, bridge.with_distortion(bridge.world_to_core(cam.matrix_world, intr), lens)


def key(cam) -> tuple:
    """What a solve reads of the camera's clip, cheaply (for the panel's preview cache)."""
    clip = cam.tltc.clip
    if clip is None:
        return ()
    tc = clip.tracking.camera
    return (clip.name_full, tuple(clip.size), tc.distortion_model, tc.pixel_aspect, *coefficients(clip).values())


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


def snapshot(clip) -> dict:
    """The exact values of the tracking camera a solve may write, by property name."""
    tc = clip.tracking.camera
    saved = {name: getattr(tc, name) for name in _all_coefficient_names()}
    saved["sensor_width"] = tc.sensor_width
    saved["focal_length_pixels"] = tc.focal_length_pixels
    saved["principal_point"] = tuple(tc.principal_point)
    return saved


def restore(clip, saved: dict) -> None:
    """Put back a snapshot(), setting only what changed."""
    write(clip, saved)


def agreement(scene, cam) -> dict:
    """The tracking camera values that agree with the Blender camera as it is now, in the clip's
    pixels (bridge.intrinsics_to_clip_camera). `scene` is not read: the clip's own size is the frame."""
    clip = cam.tltc.clip
    intr = bridge.clip_intrinsics(cam.data, tuple(clip.size), clip.tracking.camera.pixel_aspect)
    return bridge.intrinsics_to_clip_camera(intr)


def write(clip, values: dict) -> None:
    """Set tracking camera properties (only those that change: a clip update re-undistorts the
    viewport's background). focal_length_pixels goes before the principal point, after the clip's
    size is known (it is: a clip without frames is refused before any solve)."""
    tc = clip.tracking.camera
    for name, value in values.items():
        now = getattr(tc, name)
        if (tuple(now) if isinstance(value, tuple) else now) != value:
            setattr(tc, name, value)


def agree(scene, cam) -> None:
    """Write the agreement of the tracking camera with the Blender camera (nothing without a clip)."""
    clip = cam.tltc.clip
    if readable(clip):
        write(clip, agreement(scene, cam))
