"""Match Photo: bring a reference photo in as a camera's clip and background, with its size, lens
and sensor; and bring a matched camera's photo size back when it becomes the scene's camera.

What the metadata mean is decided in photo.py (no Blender); this module does the Blender side:
decoding the file before any clip is made (bpy 5.0.1 aborts when movieclips.load gets a JPEG
without image data), the upright copy of a photo stored rotated (Blender ignores EXIF orientation),
the clip, the background, the render settings, the camera data and the clip's tracking camera.
"""

from __future__ import annotations

import math
import os
import shutil

import bpy
import numpy as np
from bpy.app.handlers import persistent
from mathutils import Vector

from . import photo, plate
from .actions import Outcome


class _Undone(Exception):
    """A refusal after the file was decoded: the temporary image is removed, nothing else was made."""

    def __init__(self, refusal):
        super().__init__(refusal.message)
        self.refusal = refusal


def _decode(path: str, fmt: str):
    """The photo decoded by Blender as an image (removed again by the caller), or a refusal when it
    holds no image: images.load reports a size of 0 x 0 where movieclips.load would abort."""
    try:
        image = bpy.data.images.load(path, check_existing=False)
    except RuntimeError:
        raise photo.no_image_data(path, fmt) from None
    width, height = image.size
    if width <= 0 or height <= 0 or not image.has_data:
        bpy.data.images.remove(image)
        raise photo.no_image_data(path, fmt)
    return image


def _upright_name(image, path: str) -> tuple[str, str]:
    """The upright copy's file name and format: PNG for 8-bit photos (lossless), OpenEXR for float ones."""
    ext, file_format = (".exr", "OPEN_EXR") if image.is_float else (".png", "PNG")
    return photo.derived_name(path, "upright", ext), file_format


def _current_copy(image, plan, path: str, blend: str) -> str:
    """An upright copy written before for this photo, when one is still current: not older than the
    photo and of the photo's upright size ("" when there is none)."""
    name, _ = _upright_name(image, path)
    for folder in photo.copy_folders(path, blend):
        target = os.path.join(folder, name)
        try:
            if os.path.getmtime(target) < os.path.getmtime(path):
                continue
        except OSError:
            continue
        try:
            copy = _decode(target, "PNG")
        except photo.Refusal:
            continue
        size = tuple(copy.size)
        bpy.data.images.remove(copy)
        if size == (plan.width, plan.height):
            return target
    return ""


def _write_upright(image, plan, path: str, blend: str) -> str:
    """Write the decoded photo turned upright beside the photo (or beside the .blend file when that
    folder cannot be written) and return its path."""
    width, height = image.size
    stored = np.empty(width * height * 4, dtype=np.float32)
    image.pixels.foreach_get(stored)
    # Blender's rows run bottom-up, EXIF's top-down.
    upright = photo.orient(stored.reshape(height, width, 4)[::-1], plan.orientation)[::-1]
    name, file_format = _upright_name(image, path)
    out = bpy.data.images.new(name, plan.width, plan.height, alpha=True, float_buffer=image.is_float)
    try:
        out.pixels.foreach_set(np.ascontiguousarray(upright).ravel())
        out.file_format = file_format
        reasons = []
        for folder in photo.copy_folders(path, blend):
            target = os.path.join(folder, name)
            try:
                out.filepath_raw = target
                out.save()
                return target
            except (RuntimeError, OSError) as e:
                reasons.append(f"{folder}: {e}")
        raise _Undone(photo.Refusal("copy_not_written", _no_copy_message(path, blend, "an upright copy", reasons)))
    finally:
        bpy.data.images.remove(out)


def _write_still(path: str, blend: str) -> str:
    """A byte-for-byte copy of the photo under a name that does not end in a frame number, so
    Blender loads it as one frame and not as the first of the numbered files beside it."""
    name = photo.derived_name(path, "still")
    reasons = []
    for folder in photo.copy_folders(path, blend):
        target = os.path.join(folder, name)
        try:
            shutil.copyfile(path, target)
            return target
        except OSError as e:
            reasons.append(f"{folder}: {e.strerror or e}")
    raise _Undone(photo.Refusal("copy_not_written", _no_copy_message(path, blend, "a one-frame copy", reasons)))


def _no_copy_message(path, blend, what, reasons) -> str:
    tail = "" if blend else "; save the .blend file so a copy can go beside it"
    return (
        f"'{os.path.basename(path)}' needs {what} and none could be written ({'; '.join(reasons)}){tail}"
    )


def viewport_eye(context):
    """The world matrix of the 3D viewport's view (the operator's, else the window's largest): its eye
    and the way it looks, as a camera would have them (no scale); None without a 3D viewport."""
    space = getattr(context, "space_data", None)
    rv3d = space.region_3d if space is not None and space.type == "VIEW_3D" else None
    if rv3d is None and context.screen is not None:
        areas = [a for a in context.screen.areas if a.type == "VIEW_3D"]
        if areas:
            rv3d = max(areas, key=lambda a: a.width * a.height).spaces.active.region_3d
    if rv3d is None:
        return None
    eye = rv3d.view_matrix.inverted()
    if rv3d.view_perspective == "ORTHO":  # an orthographic view has no eye: back from its centre by its distance
        eye.translation = rv3d.view_location + rv3d.view_rotation @ Vector((0.0, 0.0, rv3d.view_distance))
    return eye.normalized()


def _camera(context, new_camera: bool, name: str):
    scene = context.scene
    if new_camera:
        data = bpy.data.cameras.new(name)
        cam = bpy.data.objects.new(name, data)
        (context.collection or scene.collection).objects.link(cam)
        eye = viewport_eye(context)
        if eye is not None:  # where the viewport looks from, as it looks
            cam.matrix_world = eye
        else:
            cam.location = scene.cursor.location
            cam.rotation_euler = (math.pi / 2.0, 0.0, 0.0)  # level, looking along +Y, as a photo is taken
        scene.camera = cam
        return cam
    cam = scene.camera
    if cam is None or cam.type != "CAMERA":
        raise photo.Refusal("no_camera", "The scene has no active camera: set one, or match the photo to a New Camera")
    if cam.library is not None or cam.data.library is not None:
        raise photo.Refusal("linked_camera", f"Camera '{cam.name}' is linked from a library: make it local first")
    return cam


def _background(cam, old_clip, clip):
    """The camera's background showing the clip: the one that showed its previous photo, else a new one."""
    data = cam.data
    bg = next(
        (b for b in data.background_images if b.source == "MOVIE_CLIP" and old_clip is not None and b.clip == old_clip),
        None,
    )
    if bg is None:
        bg = data.background_images.new()
    bg.source = "MOVIE_CLIP"
    bg.clip = clip
    bg.use_camera_clip = False
    bg.frame_method = "FIT"  # the render has the photo's shape, so nothing is cropped (4.2 defaults to STRETCH)
    bg.show_background_image = True
    data.show_background_images = True
    return bg


def clip_tracking_camera(scene, cam):
    """Make the clip's tracking camera agree with the Blender camera, square pixels (a photo's EXIF
    resolution is a print size, not a pixel shape): as every solve keeps it (plate.agree)."""
    cam.tltc.clip.tracking.camera.pixel_aspect = 1.0
    plate.agree(scene, cam)


def remember(cam, plan, clip, source: str):
    """What a matched camera keeps: its photo's size, pixel aspect and clip (cam.tltc.clip)."""
    settings = cam.tltc
    settings.clip = clip
    settings.photo_resolution = (plan.width, plan.height)
    settings.photo_pixel_aspect = plan.pixel_aspect
    settings.photo_filepath = source


def restore_resolution(scene, cam) -> bool:
    """Set the render size and pixel aspect to the matched camera's photo (its overscan frame when
    set up for one); False when it has none (or they are already so)."""
    settings = cam.tltc if cam is not None and cam.type == "CAMERA" else None
    if settings is None or min(settings.photo_resolution) <= 0:
        return False
    r = scene.render
    size = tuple(settings.overscan_frame[:2]) if settings.overscan > 0 else tuple(settings.photo_resolution)  # issue 23
    wanted = (*size, *settings.photo_pixel_aspect)
    if (r.resolution_x, r.resolution_y, r.pixel_aspect_x, r.pixel_aspect_y) == wanted:
        return False
    r.resolution_x, r.resolution_y = size
    r.pixel_aspect_x, r.pixel_aspect_y = settings.photo_pixel_aspect
    return True


def match(context, filepath: str, new_camera: bool = False) -> Outcome:
    """tltc.match_photo: see the module docstring. A refusal leaves the scene and bpy.data as they were."""
    scene = context.scene
    path = bpy.path.abspath(filepath) if filepath else ""
    path = os.path.normpath(path) if path else path
    blend = bpy.data.filepath
    try:
        fmt = photo.check_file(path)
        if not new_camera:
            _camera(context, False, "")  # refuse before decoding anything
        image = _decode(path, fmt)
    except photo.Refusal as e:
        return Outcome.refused(e)
    damaged = photo.truncated(path, fmt)
    try:
        meta = photo.read_metadata(path)
        plan = photo.plan(meta, *image.size)
        copy_reason, copy_kind = "", "an upright copy"
        rewritten = False  # a copy written now: a clip of that file loaded before holds the old pixels
        if plan.rotated:
            source = _current_copy(image, plan, path, blend)
            if not source:
                source, rewritten = _write_upright(image, plan, path, blend), True
            copy_reason = f"the photo is {photo.ORIENTATIONS[plan.orientation]} (EXIF orientation {plan.orientation})"
        elif photo.starts_a_sequence(path):
            source, rewritten = _write_still(path, blend), True
            copy_reason = "the photo's name numbers it in a sequence with the file after it"
            copy_kind = "a one-frame copy"
        else:
            source = path
    except _Undone as e:
        return Outcome.refused(e.refusal)
    finally:
        bpy.data.images.remove(image)

    existing = set(bpy.data.movieclips)
    try:
        clip = bpy.data.movieclips.load(source, check_existing=not rewritten)
    except RuntimeError as e:
        return Outcome.error(f"Blender could not load '{os.path.basename(source)}' as a clip: {e}", "clip_not_loaded")
    if tuple(clip.size) != (plan.width, plan.height):
        if clip not in existing:
            bpy.data.movieclips.remove(clip)
        return Outcome.error(
            f"'{os.path.basename(source)}' loads as {tuple(clip.size)} pixels, not the {plan.width}×{plan.height} "
            "decoded: the clip was not made",
            "clip_size",
        )
    if clip not in existing:
        clip.frame_start = scene.frame_current  # a one-frame clip, at the frame it is matched at

    stem = os.path.splitext(os.path.basename(path))[0]
    cam = _camera(context, new_camera, stem)
    old_clip = cam.tltc.clip
    _background(cam, old_clip, clip)
    data = cam.data
    no_prior = plan.lens is not None and plan.sensor is None
    if plan.lens is not None:
        data.lens = plan.lens
    if plan.lens is not None and not no_prior:
        # what the photo says of its lens, softly: solves stay near it unless the pins disagree
        cam.tltc.use_focal_prior = True
        cam.tltc.focal_prior = plan.lens
        cam.tltc.focal_prior_sigma = photo.focal_prior_sigma(plan.lens)
    elif no_prior:  # millimetres on a sensor of unknown size say nothing of the field of view
        cam.tltc.use_focal_prior = False
    if plan.sensor is not None:
        data.sensor_width = plan.sensor
        data.sensor_fit = "AUTO"
    remember(cam, plan, clip, path)
    restore_resolution(scene, cam)  # the render at the photo's size and pixel aspect, as remembered
    if data.type == "PERSP":
        clip_tracking_camera(scene, cam)
    if scene.active_clip is None:
        scene.active_clip = clip
    _seen[scene.as_pointer()] = cam.as_pointer()
    copy = os.path.basename(source) if source != path else ""
    message = photo.report(plan, cam.name, os.path.basename(path), copy=copy, copy_reason=copy_reason,
                           copy_kind=copy_kind)  # fmt: skip
    if no_prior:
        message += (f". No focal prior: with the sensor unknown, the photo's {plan.lens:.4g} mm does not say its field "
                    "of view (solve the focal length from the pins, or set the sensor and a Focal Prior)")  # fmt: skip
    if data.type != "PERSP":
        kind = data.type.lower()
        message += f". '{cam.name}' is {kind}, not perspective: the clip's tracking camera is left as it is"
    level = "WARNING" if plan.lens is None or plan.sensor is None else "INFO"
    if damaged:
        message = (f"'{os.path.basename(path)}' is damaged: the file ends before its image data does (truncated), "
                   "so the part of the photo after the cut shows as grey. " + message)  # fmt: skip
        level = "WARNING"
    return Outcome(True, message, level)


def make_active(context, cam, name: str = "") -> Outcome:
    """Make `cam` the scene's camera and bring its photo's resolution and pixel aspect back
    (`name`: the object asked for by name, which `cam` is None without)."""
    scene = context.scene
    if cam is None and name:
        return Outcome.error(f"There is no object named '{name}': give the name of a camera object", "no_such_object")
    if cam is None:
        return Outcome.error("Select a camera to make it the scene's camera", "no_camera")
    if cam.type != "CAMERA":
        return Outcome.error(f"'{cam.name}' is not a camera ({cam.type.title()}): choose a camera object",
                             "not_a_camera")  # fmt: skip
    scene.camera = cam
    _seen[scene.as_pointer()] = cam.as_pointer()
    if min(cam.tltc.photo_resolution) <= 0:
        return Outcome(True, f"'{cam.name}' is the scene's camera (it has no matched photo: the resolution stays)")
    restore_resolution(scene, cam)
    w, h = cam.tltc.photo_resolution
    return Outcome(True, f"'{cam.name}' is the scene's camera, at its photo's {w}×{h}")


# The scene camera each scene had when last looked at (as_pointer values): a change brings the new
# camera's photo resolution back, whatever changed it (the Outliner, Ctrl Numpad 0, a script, markers).
_seen: dict = {}


@persistent
def follow_scene_camera(scene, depsgraph=None):
    """depsgraph_update_post: when the scene's camera is another one than last time and it is a
    matched camera, set the render to its photo."""
    cam = scene.camera
    key = scene.as_pointer()
    now = cam.as_pointer() if cam is not None else 0
    before = _seen.get(key)
    if before == now:
        return
    _seen[key] = now
    if before is not None and cam is not None:  # the first look (after loading a file) only records
        restore_resolution(scene, cam)


@persistent
def _forget(*args):
    _seen.clear()


# Not frame_change_post: camera markers switch cameras while rendering, and the render's size must
# not change under a render job.
HANDLERS = (("depsgraph_update_post", follow_scene_camera), ("load_post", _forget))


def register():
    for name, fn in HANDLERS:
        getattr(bpy.app.handlers, name).append(fn)


def unregister():
    for name, fn in HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if fn in handlers:
            handlers.remove(fn)
