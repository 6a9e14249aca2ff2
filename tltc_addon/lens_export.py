"""The solved lens leaves Blender: STMaps of the camera's clip (core.stmap), written as 32-bit float
OpenEXR through Blender's own image saving.

The lens is the clip's tracking camera as Blender's tracker and Movie Distortion read it: its model
and coefficients, focal_length_pixels, principal_point_pixels and pixel_aspect, in the clip's own
pixels (the plate). A solve keeps it in agreement with the camera. With overscan set on the camera
(cam.tltc.overscan), the undistorted frame is the overscan frame the set-up stored.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import bpy
import numpy as np

from .. import core
from ..core import stmap
from . import bridge, plate, refusals
from .refusal import Refusal

SUFFIX = {"UNDISTORT": "_undistort", "REDISTORT": "_redistort"}


@dataclass(frozen=True)
class PlateLens:
    """The clip's lens in its own pixels (core's frame: y down from the top-left)."""

    clip: object
    lens: core.Distortion
    focal: float
    principal_point: tuple
    aspect: float
    size: tuple

    def frame(self, cam) -> stmap.Frame:
        """The undistorted frame: the overscan frame stored on the camera, else the plate's."""
        stored = overscan_frame_of(cam)
        return stored if stored is not None else stmap.plate_frame(self.size)


def overscan_frame_of(cam):
    """The overscan frame the set-up stored on the camera (None when overscan is off)."""
    s = cam.tltc
    if s.overscan <= 0 or min(s.overscan_frame[:2]) <= 0:
        return None
    w, h, ox, oy = s.overscan_frame
    return stmap.Frame((w, h), (ox, oy))


def plate_lens(scene, need_lens=True) -> PlateLens:
    """The lens of the active camera's clip; Refusal (a sentence saying what to fix) without a camera,
    a clip, an image in it or (need_lens) a lens other than the pinhole."""
    cam = refusals.active_camera(scene)
    clip = cam.tltc.clip
    if clip is None:
        raise Refusal("no_clip", f"Camera '{cam.name}' has no clip: set the photo or footage its pins are on (Clip "
                      "in the Through-the-Lens panel) first")  # fmt: skip
    if not plate.readable(clip):
        raise Refusal("clip_empty", f"Clip '{clip.name}' has no image: load footage that Blender can read into it")
    tc = clip.tracking.camera
    size = tuple(int(v) for v in clip.size)
    try:
        lens = bridge.clip_camera_to_distortion(tc.distortion_model, plate.coefficients(clip), size)
    except ValueError as e:
        raise Refusal("clip_lens", f"Clip '{clip.name}' has a lens Blender's formulas cannot take: {e}") from e
    if need_lens and lens.identity:
        raise Refusal("no_lens", f"Clip '{clip.name}' has no lens distortion (its {tc.distortion_model.title()} "
                      "coefficients are all zero): set or solve its lens first (Distortion under Solve)")  # fmt: skip
    pp = bridge.clip_principal_point_to_core(tuple(tc.principal_point_pixels), size)
    return PlateLens(clip, lens, float(tc.focal_length_pixels), pp, float(tc.pixel_aspect), size)


def default_filename(clip, direction) -> str:
    """The panel's default name: NAME_undistort.exr or NAME_redistort.exr, NAME the clip's file's."""
    base = os.path.splitext(os.path.basename(bpy.path.abspath(clip.filepath)))[0] or bpy.path.clean_name(clip.name)
    return f"{base}{SUFFIX[direction]}.exr"


def writable(filepath) -> str:
    """The absolute path to write `filepath` to; Refusal when its folder is missing or not writable."""
    path = bpy.path.abspath(filepath) if filepath else ""
    if not path or os.path.isdir(path):
        raise Refusal("no_path", f"'{filepath}' is not a file name: give the file to write, e.g. plate_undistort.exr")
    folder = os.path.dirname(path) or os.getcwd()
    if not os.path.isdir(folder):
        raise Refusal("no_folder", f"The folder '{folder}' does not exist: create it or choose another")
    if not os.access(folder, os.W_OK) or (os.path.exists(path) and not os.access(path, os.W_OK)):
        raise Refusal("unwritable", f"'{path}' cannot be written: choose a folder you may write to")
    return path


def write_exr(path, rg) -> None:
    """Write an (h, w, 2) map, rows from the bottom, as a 32-bit float OpenEXR (red, green; blue 0,
    alpha 1), uncompressed, through Blender's image saving (exact to the bit)."""
    h, w = rg.shape[:2]
    image = bpy.data.images.new("TLTC STMap", w, h, float_buffer=True, alpha=True)
    try:
        image.colorspace_settings.name = "Non-Color"
        rgba = np.zeros((h, w, 4), np.float32)
        rgba[..., :2] = rg
        rgba[..., 3] = 1.0
        image.pixels.foreach_set(rgba.ravel())
        image.filepath_raw = path
        image.file_format = "OPEN_EXR"
        image.save()
    finally:
        bpy.data.images.remove(image)


@dataclass(frozen=True)
class Written:
    path: str
    size: tuple  # the map's (w, h)
    source: tuple  # the image it samples, (w, h)


def export_stmap(scene, filepath, direction) -> Written:
    """Write the STMap of `direction` of the active camera's clip to `filepath` (Refusal before
    anything is written when it cannot be done)."""
    if direction not in stmap.DIRECTIONS:
        raise Refusal("direction", f"An STMap's direction is UNDISTORT or REDISTORT, not {direction!r}")
    pl = plate_lens(scene)
    path = writable(filepath)
    cam = scene.camera
    frame = pl.frame(cam)
    try:
        rg = stmap.stmap(direction, pl.lens, pl.focal, pl.principal_point, pl.aspect, pl.size, frame)
    except ValueError as e:
        raise Refusal("lens_folds", f"Clip '{pl.clip.name}''s lens cannot be inverted over the whole plate ({e}): "
                      "check its coefficients") from e  # fmt: skip
    try:
        write_exr(path, rg)
    except RuntimeError as e:
        raise Refusal("unwritable", f"'{path}' could not be written ({e}): choose a folder you may write to") from e
    size = (rg.shape[1], rg.shape[0])
    return Written(path, size, pl.size if direction == "UNDISTORT" else frame.size)


# --- operators: each translates an outcome into a report --------------------------------------------

DIRECTION_ITEMS = (
    ("UNDISTORT", "Undistort", "Map the plate to the undistorted, pinhole frame (at the overscan size when set)"),
    ("REDISTORT", "Redistort", "Map the undistorted (overscan) render back onto the plate, through the lens"),
)


def _poll_camera(cls, context):
    cam = context.scene.camera if context.scene else None
    if cam is None or cam.type != "CAMERA":
        cls.poll_message_set("The scene needs an active camera")
        return False
    return True


class TLTC_OT_export_stmap(bpy.types.Operator):
    """Write the lens of the camera's clip as an STMap (32-bit float OpenEXR: red = u / width, green = v / height, \
from the bottom-left) for Nuke, Fusion, Flame, After Effects or Resolve"""

    bl_idname = "tltc.export_stmap"
    bl_label = "Export STMap"
    bl_options = {"REGISTER"}

    filepath: bpy.props.StringProperty(name="File", subtype="FILE_PATH", description="The OpenEXR file to write")
    direction: bpy.props.EnumProperty(name="Direction", items=DIRECTION_ITEMS, default="UNDISTORT")
    filter_glob: bpy.props.StringProperty(default="*.exr", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        return _poll_camera(cls, context)

    def invoke(self, context, event):
        clip = context.scene.camera.tltc.clip
        if not self.filepath and clip is not None:
            folder = os.path.dirname(bpy.path.abspath(clip.filepath)) if clip.filepath else ""
            self.filepath = os.path.join(folder, default_filename(clip, self.direction))
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        try:
            done = export_stmap(context.scene, self.filepath, self.direction)
        except Refusal as e:
            self.report({"ERROR"}, e.message)
            return {"CANCELLED"}
        (w, h), (sw, sh) = done.size, done.source
        what = "the plate to the undistorted frame" if self.direction == "UNDISTORT" else \
            "the undistorted frame onto the plate"  # fmt: skip
        self.report({"INFO"}, f"STMap written: {done.path} ({w}x{h}, maps {what}, sampling an image of {sw}x{sh})")
        return {"FINISHED"}


classes = (TLTC_OT_export_stmap,)
