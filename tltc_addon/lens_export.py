"""The solved lens leaves Blender: STMaps of the camera's clip (core.stmap), written as 32-bit float
OpenEXR through Blender's own image saving.

The lens is the clip's tracking camera as Blender's tracker and Movie Distortion read it: its model
and coefficients, focal_length_pixels, principal_point_pixels and pixel_aspect, in the clip's own
pixels (the plate). A solve keeps it in agreement with the camera. With overscan set on the camera
(cam.tltc.overscan), the undistorted frame is the overscan frame the set-up stored.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from dataclasses import dataclass

import bpy
import numpy as np

from .. import core
from ..core import stmap
from . import bridge, plate, refusals, undo, versions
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

    def frame(self, cam, render=None) -> stmap.Frame:
        """The undistorted frame: the overscan frame stored on the camera, else the plate's. Refusal
        when the stored frame is stale: the lens no longer gives it, or the render (`render`, when
        given) is no longer its size."""
        stored = overscan_frame_of(cam)
        if stored is None:
            return stmap.plate_frame(self.size)
        try:
            now = stmap.overscan_frame(self.lens, self.focal, self.principal_point, self.aspect, self.size,
                                       cam.tltc.overscan)  # fmt: skip
        except ValueError:
            now = None
        if now != stored:
            raise Refusal("overscan_stale", f"The lens of clip '{self.clip.name}' changed since the overscan was set "
                          "up: run Set Up Overscan again")  # fmt: skip
        if render is not None and (render.resolution_x, render.resolution_y) != stored.size:
            raise Refusal("overscan_stale", f"The render is {render.resolution_x}x{render.resolution_y}, not the "
                          f"overscan's {stored.size[0]}x{stored.size[1]}: run Set Up Overscan again")  # fmt: skip
        return stored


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
    try:
        lens, focal, pp, aspect, size = plate.clip_lens(clip)
    except ValueError as e:
        raise Refusal("clip_lens", f"Clip '{clip.name}' has a lens Blender's formulas cannot take: {e}") from e
    if need_lens and lens.identity:
        model = clip.tracking.camera.distortion_model.title()
        raise Refusal("no_lens", f"Clip '{clip.name}' has no lens distortion (its {model} coefficients are all "
                      "zero): set or solve its lens first (Distortion under Solve)")  # fmt: skip
    return PlateLens(clip, lens, focal, pp, aspect, size)


def default_filename(clip, direction) -> str:
    """The panel's default name: NAME_undistort.exr or NAME_redistort.exr, NAME the clip's file's."""
    base = os.path.splitext(os.path.basename(bpy.path.abspath(clip.filepath)))[0] or bpy.path.clean_name(clip.name)
    return f"{base}{SUFFIX[direction]}.exr"


def absolute(path_given) -> str:
    """`path_given` as an absolute path: '//' is the .blend file's folder (Refusal when it is not saved
    yet), any other relative path the current folder's."""
    if path_given.startswith("//") and not bpy.data.filepath:
        raise Refusal("unsaved", f"'{path_given}' is relative to the .blend file, which is not saved yet: save the "
                      "file first, or give a full path")  # fmt: skip
    return os.path.abspath(bpy.path.abspath(path_given))


def writable(filepath) -> str:
    """The absolute path to write `filepath` to; Refusal when its folder is missing or not writable."""
    path = absolute(filepath) if filepath else ""
    if not path or os.path.isdir(path):
        raise Refusal("no_path", f"'{filepath}' is not a file name: give the file to write, e.g. plate_undistort.exr")
    folder = os.path.dirname(path) or os.getcwd()
    if not os.path.isdir(folder):
        raise Refusal("no_folder", f"The folder '{folder}' does not exist: create it or choose another")
    if not os.access(folder, os.W_OK) or (os.path.exists(path) and not os.access(path, os.W_OK)):
        raise Refusal("unwritable", f"'{path}' cannot be written: choose a folder you may write to")
    return path


def _first_line(error) -> str:
    """An exception's first line, without Blender's 'Error: ' prefix (its message may run on lines)."""
    text = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
    return text.removeprefix("Error: ").rstrip(".")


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
    frame = pl.frame(cam, scene.render)
    try:
        rg = stmap.stmap(direction, pl.lens, pl.focal, pl.principal_point, pl.aspect, pl.size, frame)
    except ValueError as e:
        raise Refusal("lens_folds", f"Clip '{pl.clip.name}''s lens cannot be inverted over the whole plate ({e}): "
                      "check its coefficients") from e  # fmt: skip
    try:
        write_exr(path, rg)
    except RuntimeError as e:
        raise Refusal("unwritable", f"'{path}' could not be written ({_first_line(e)}): choose a folder you may "
                      "write to") from e
    size = (rg.shape[1], rg.shape[0])
    return Written(path, size, pl.size if direction == "UNDISTORT" else frame.size)


def map_image(scene, direction="REDISTORT"):
    """The STMap of `direction` of the active camera's clip as an image in the file (packed, exact, a
    fake user), for the compositor's Map UV node: blue 1 where the map holds a ray, 0 where it holds
    none (Map UV takes blue as the sample's alpha). Replaces the one an earlier set-up made."""
    pl = plate_lens(scene, need_lens=False)
    frame = pl.frame(scene.camera, scene.render)
    rg = stmap.stmap(direction, pl.lens, pl.focal, pl.principal_point, pl.aspect, pl.size, frame)
    h, w = rg.shape[:2]
    name = f"TLTC {pl.clip.name} {direction.lower()}"
    old = bpy.data.images.get(name)
    if old is not None:
        bpy.data.images.remove(old)
    image = bpy.data.images.new(name, w, h, float_buffer=True, alpha=True)
    image.colorspace_settings.name = "Non-Color"
    rgba = np.zeros((h, w, 4), np.float32)
    rgba[..., :2] = rg
    rgba[..., 2] = (rg != stmap.NO_RAY).any(axis=-1)
    rgba[..., 3] = 1.0
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    image.file_format = "OPEN_EXR"
    image.pack()  # float, as OpenEXR: saved with the file, to the bit
    image.use_fake_user = True
    return image


def bilinear_images(scene):
    """For a Map UV that only samples nearest (4.x, versions.py 7): the REDISTORT map split into the
    lower-left of the four source pixels each map pixel samples between (the pixel's centre, blue 1
    where there is a ray) and the bilinear weights (tx, ty), both packed in the file; and the source's
    (w, h). The compositor takes the other three neighbours one pixel over and mixes the four."""
    pl = plate_lens(scene, need_lens=False)
    frame = pl.frame(scene.camera, scene.render)
    rg = stmap.stmap("REDISTORT", pl.lens, pl.focal, pl.principal_point, pl.aspect, pl.size, frame)
    uv, t, ray = stmap.bilinear_split(rg, frame.size)
    one = np.ones(ray.shape)
    base = np.stack([uv[..., 0], uv[..., 1], ray, one], axis=-1)
    weights = np.stack([t[..., 0], t[..., 1], 0.0 * one, one], axis=-1)
    images = [_packed(f"TLTC {pl.clip.name} {name}", arr) for name, arr in (("redistort base", base),
                                                                           ("redistort weights", weights))]  # fmt: skip
    return (*images, frame.size)


def _packed(name, rgba):
    old = bpy.data.images.get(name)
    if old is not None:
        bpy.data.images.remove(old)
    h, w = rgba.shape[:2]
    image = bpy.data.images.new(name, w, h, float_buffer=True, alpha=True)
    image.colorspace_settings.name = "Non-Color"
    image.pixels.foreach_set(rgba.astype(np.float32).ravel())
    image.update()
    image.file_format = "OPEN_EXR"
    image.pack()
    image.use_fake_user = True
    return image


# --- overscan ---------------------------------------------------------------------------------------

_LENS_PATHS = ("sensor_width", "sensor_height", "shift_x", "shift_y")


@dataclass(frozen=True)
class Overscan:
    frame: stmap.Frame
    margin: int
    cleared: bool = False


def _saved(scene, cam) -> dict:
    r, d = scene.render, cam.data
    return {"resolution_x": r.resolution_x, "resolution_y": r.resolution_y, "sensor_width": d.sensor_width,
            "sensor_height": d.sensor_height, "shift_x": d.shift_x, "shift_y": d.shift_y}  # fmt: skip


def _put_back(scene, cam, saved) -> None:
    r, d = scene.render, cam.data
    r.resolution_x, r.resolution_y = int(saved["resolution_x"]), int(saved["resolution_y"])
    d.sensor_width, d.sensor_height = saved["sensor_width"], saved["sensor_height"]
    d.shift_x, d.shift_y = saved["shift_x"], saved["shift_y"]


def overscan_values(render, cam_data, frame: stmap.Frame) -> dict:
    """The render resolution and camera sensor and shift ({name: value}) that make the render the
    overscan `frame`: the same focal length in pixels, the plate's principal point moved by the
    frame's offset (bridge's arithmetic, the render's pixel aspect and percentage kept)."""
    before = bridge.camera_data_to_intrinsics(render, cam_data)
    scale = render.resolution_percentage / 100.0
    w, h = frame.size
    grown = bridge.RenderFrame(w, h, render.pixel_aspect_x, render.pixel_aspect_y, render.resolution_percentage)
    trial = bridge.camera_data_to_intrinsics(grown, cam_data)  # the same sensor: fx scales as 1 / sensor
    k = trial.focal / before.focal
    sensor = {"sensor_width": cam_data.sensor_width * k, "sensor_height": cam_data.sensor_height * k}
    after = bridge.camera_data_to_intrinsics(grown, bridge.CameraData.of(cam_data, **sensor))
    pp = (before.principal_point[0] + frame.offset[0] * scale, before.principal_point[1] + frame.offset[1] * scale)
    shift_x, shift_y = after.principal_point_to_shift(pp)
    return {"resolution_x": w, "resolution_y": h, **sensor, "shift_x": shift_x, "shift_y": shift_y}


def setup_overscan(scene, margin, clear=False) -> Overscan:
    """Grow the render around the plate so that, undistorted, it covers the whole plate once
    redistorted (margin: plate pixels more on each side), or (clear) put back what the last set-up
    changed. Refusal before anything changes when it cannot be done."""
    cam = refusals.active_camera(scene)
    settings = cam.tltc
    if clear:
        if settings.overscan <= 0 or not settings.overscan_saved:
            raise Refusal("no_overscan", f"Camera '{cam.name}' has no overscan to clear")
        frame = overscan_frame_of(cam)
        _put_back(scene, cam, json.loads(settings.overscan_saved))
        settings.overscan, settings.overscan_frame, settings.overscan_saved = 0, (0, 0, 0, 0), ""
        return Overscan(frame, 0, cleared=True)
    if not (isinstance(margin, int) and margin >= 1):
        raise Refusal("margin", f"The overscan margin is whole plate pixels, 1 or more, not {margin!r} (clear=True "
                      "turns overscan off)")  # fmt: skip
    pl = plate_lens(scene, need_lens=False)
    if cam.data.type != "PERSP":
        raise Refusal("camera_type", f"Camera '{cam.name}' is {cam.data.type.title()}: overscan is for a perspective "
                      "camera's render through its lens")  # fmt: skip
    animated = sorted(set(_LENS_PATHS) & versions.animated_paths(cam.data)) if cam.data.animation_data else []
    if animated:
        raise Refusal("overscan_animated", f"Camera '{cam.name}' has its {', '.join(animated)} animated: overscan "
                      "sets them once for the shot; remove their keys or drivers first")  # fmt: skip
    saved = json.loads(settings.overscan_saved) if settings.overscan > 0 and settings.overscan_saved else None
    r = scene.render
    size = (saved["resolution_x"], saved["resolution_y"]) if saved else (r.resolution_x, r.resolution_y)
    if tuple(size) != pl.size:
        raise Refusal("overscan_size", f"The render ({size[0]}x{size[1]}) is not the size of clip '{pl.clip.name}' "
                      f"({pl.size[0]}x{pl.size[1]}): set the render resolution to the clip's first (the "
                      "percentage may stay)")  # fmt: skip
    try:
        frame = stmap.overscan_frame(pl.lens, pl.focal, pl.principal_point, pl.aspect, pl.size, margin)
    except ValueError as e:
        raise Refusal("lens_folds", f"Clip '{pl.clip.name}''s lens cannot be inverted over the whole plate ({e}): "
                      "check its coefficients") from e  # fmt: skip
    if saved:  # a new margin: from the values before the first set-up
        _put_back(scene, cam, saved)
    before = _saved(scene, cam)
    values = overscan_values(r, cam.data, frame)
    r.resolution_x, r.resolution_y = values.pop("resolution_x"), values.pop("resolution_y")
    for name, value in values.items():
        setattr(cam.data, name, value)
    settings.overscan_saved = json.dumps(before)
    settings.overscan_frame = (*frame.size, *frame.offset)
    settings.overscan = margin
    return Overscan(frame, margin)


# --- undistorted plates -----------------------------------------------------------------------------

_DIGITS = re.compile(r"^(.*?)([._-]?)(\d+)$")
FORMATS = {"OPEN_EXR": ".exr", "OPEN_EXR_MULTILAYER": ".exr", "PNG": ".png", "JPEG": ".jpg", "TIFF": ".tif",
           "TARGA": ".tga", "TARGA_RAW": ".tga", "BMP": ".bmp", "JPEG2000": ".jp2", "HDR": ".hdr", "WEBP": ".webp",
           "DPX": ".dpx", "CINEON": ".cin", "IRIS": ".rgb"}  # fmt: skip


def undistorted_name(clip, clip_frame, extension) -> str:
    """The file of a clip's frame undistorted: the clip file's name with `_undistorted` before the
    frame's number (an image sequence's own number, else the clip's frame), e.g. plate_0101.exr ->
    plate_undistorted_0101.exr, shot.mov -> shot_undistorted_0012.png."""
    stem = os.path.splitext(os.path.basename(bpy.path.abspath(clip.filepath)))[0] or bpy.path.clean_name(clip.name)
    m = _DIGITS.match(stem) if clip.source == "SEQUENCE" else None
    if m:
        base, sep, digits = m.groups()
        number = int(digits) + clip_frame - 1 + clip.frame_offset
        return f"{base}_undistorted{sep}{number:0{len(digits)}d}{extension}"
    return f"{stem}_undistorted_{clip_frame + clip.frame_offset:04d}{extension}"


class UndistortRun:
    """tltc.export_undistorted, frame by frame: each frame of the clip is read at its own size (the
    compositor's Movie Clip node in a throw-away scene, written as 32-bit float OpenEXR, exact),
    resampled through the UNDISTORT STMap (core.stmap.Remap, bilinear) and written with the scene's
    output format and colour management. `step()` does one frame; `finish()` cleans up."""

    def __init__(self, scene, directory, frames):
        self.scene, self.directory, self.frames = scene, directory, list(frames)
        self.index = 0
        self.written = []
        self.done = not self.frames
        pl = plate_lens(scene, need_lens=False)
        self.clip = pl.clip
        frame = pl.frame(scene.camera, scene.render)
        self.size = frame.size
        rg = stmap.stmap("UNDISTORT", pl.lens, pl.focal, pl.principal_point, pl.aspect, pl.size, frame)
        self.remap = stmap.Remap.of(rg, pl.size)
        fmt = scene.render.image_settings.file_format
        self.extension = FORMATS.get(fmt, "." + fmt.lower())
        self.folder = tempfile.mkdtemp(prefix="tltc-plate-")
        self.images = set(bpy.data.images)  # a render makes a Render Result where there was none
        self.reader = self._reader_scene(pl)
        self.out = bpy.data.images.new("TLTC undistorted", *self.size, float_buffer=True, alpha=True)

    @classmethod
    def prepare(cls, scene, directory, frame_start, frame_end):
        """Refusal (nothing written, nothing changed) unless it can run."""
        pl = plate_lens(scene, need_lens=False)
        folder = absolute(directory) if directory else ""
        new = bool(folder) and not os.path.exists(folder) and os.path.isdir(os.path.dirname(os.path.normpath(folder)))
        if not folder or not (new or os.path.isdir(folder)):
            raise Refusal("no_folder", f"The folder '{directory}' does not exist: create it or choose another")
        if not os.access(os.path.dirname(os.path.normpath(folder)) if new else folder, os.W_OK):
            raise Refusal("unwritable", f"'{folder}' cannot be written: choose a folder you may write to")
        if frame_end < frame_start:
            raise Refusal("frames", f"The last frame ({frame_end}) is before the first ({frame_start})")
        first = bridge.clip_frame(pl.clip.frame_start, frame_start)
        last = bridge.clip_frame(pl.clip.frame_start, frame_end)
        if first < 1 or last > pl.clip.frame_duration:
            last_frame = pl.clip.frame_start + pl.clip.frame_duration - 1
            raise Refusal("frames", f"Clip '{pl.clip.name}' has frames {pl.clip.frame_start} to {last_frame} of the "
                          "scene: choose frames within them")  # fmt: skip
        if new:  # a new folder in one that exists: made last, as a file browser would, once nothing refuses
            try:
                os.mkdir(folder)
            except OSError as e:
                raise Refusal("unwritable", f"The folder '{folder}' cannot be made ({e.strerror}): choose a folder "
                              "you may write to") from e  # fmt: skip
        return cls(scene, folder, range(frame_start, frame_end + 1))

    def _reader_scene(self, pl):
        scene = bpy.data.scenes.new("TLTC plate reader")
        r = scene.render
        r.resolution_x, r.resolution_y, r.resolution_percentage = *pl.size, 100
        r.engine = "BLENDER_WORKBENCH"
        r.image_settings.file_format = "OPEN_EXR"
        r.image_settings.color_depth = "32"
        r.use_compositing = True
        if versions.COMPOSITOR_GROUP:
            self.tree = bpy.data.node_groups.new("TLTC plate reader", "CompositorNodeTree")
            versions.set_compositor(scene, self.tree)
        else:
            self.tree = versions.scene_tree(scene)
            self.tree.nodes.clear()
        out = versions.output_node(self.tree)
        node = self.tree.nodes.new("CompositorNodeMovieClip")
        node.clip = pl.clip
        self.tree.links.new(node.outputs["Image"], out.inputs[0])
        return scene

    def step(self) -> bool:
        """Undistort one more frame; False once all are done."""
        if self.done:
            return False
        frame = self.frames[self.index]
        reader = self.reader
        reader.frame_set(frame)
        reader.render.filepath = os.path.join(self.folder, f"plate_{self.index}.exr")  # a name per frame: no cache
        with bpy.context.temp_override(scene=reader):  # the Movie Clip node reads the context scene's frame
            bpy.ops.render.render(write_still=True)
        plate = bpy.data.images.load(reader.render.filepath, check_existing=False)
        try:
            w, h = plate.size
            pixels = np.empty(w * h * 4, np.float32)
            plate.pixels.foreach_get(pixels)
        finally:
            bpy.data.images.remove(plate)
        undistorted = self.remap(pixels.reshape(h, w, 4))
        self.out.pixels.foreach_set(undistorted.ravel())
        name = undistorted_name(self.clip, bridge.clip_frame(self.clip.frame_start, frame), self.extension)
        path = os.path.join(self.directory, name)
        try:
            self.out.save_render(path, scene=self.scene)
        except RuntimeError as e:  # a folder that passes os.access and still takes nothing (a full disk, /proc)
            raise Refusal("unwritable", f"'{path}' could not be written ({_first_line(e)}): choose a folder you "
                          "may write to") from e  # fmt: skip
        self.written.append(path)
        self.index += 1
        self.done = self.index >= len(self.frames)
        return not self.done

    def finish(self):
        """Remove what the run made in the file and on the disk (the written frames stay)."""
        if self.reader is not None:
            if versions.COMPOSITOR_GROUP:
                bpy.data.node_groups.remove(self.tree)
            bpy.data.scenes.remove(self.reader)
            bpy.data.images.remove(self.out)
            made = [i for i in bpy.data.images if i not in self.images and i.type in ("RENDER_RESULT", "COMPOSITING")]
            for image in made:  # 4.5 also makes a Viewer Node image
                bpy.data.images.remove(image)
            shutil.rmtree(self.folder, ignore_errors=True)
            self.reader = None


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

    filepath: bpy.props.StringProperty(name="File", subtype="FILE_PATH", description="The OpenEXR file to write",
                                       options=versions.PATH_OPTIONS)  # fmt: skip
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




@undo.holds_scene
class TLTC_OT_setup_overscan(bpy.types.Operator):
    """Grow the render around the plate (the same focal length in pixels) so that the undistorted render covers \
the whole plate once redistorted through the clip's lens; Clear puts back what it changed"""

    bl_idname = "tltc.setup_overscan"
    bl_label = "Set Up Overscan"
    bl_options = {"REGISTER", "UNDO"}

    margin: bpy.props.IntProperty(name="Margin", default=8, min=1, soft_max=64,
                                  description="Plate pixels more on each side than the lens needs")  # fmt: skip
    clear: bpy.props.BoolProperty(name="Clear", default=False, options={"SKIP_SAVE"},
                                  description="Put back the resolution, sensor and shift as they were")  # fmt: skip

    @classmethod
    def poll(cls, context):
        return _poll_camera(cls, context)

    def execute(self, context):
        scene = context.scene
        try:
            done = setup_overscan(scene, self.margin, self.clear)
        except Refusal as e:
            self.report({"ERROR"}, e.message)
            return {"CANCELLED"}
        r = scene.render
        if done.cleared:
            self.report({"INFO"}, f"Overscan cleared: the render is {r.resolution_x}x{r.resolution_y} again, the "
                        "sensor and shift as they were")  # fmt: skip
        else:
            (w, h), (ox, oy) = done.frame.size, done.frame.offset
            self.report({"INFO"}, f"Overscan of {done.margin} px: the render is {w}x{h}, the plate at {ox}, {oy} in "
                        "it, the same focal length in pixels")  # fmt: skip
        return {"FINISHED"}


class TLTC_OT_export_undistorted(bpy.types.Operator):
    """Write the clip's frames undistorted (at the overscan size when set), in the scene's output format, for \
tracking or painting undistorted. Esc stops: the frames written stay"""

    bl_idname = "tltc.export_undistorted"
    bl_label = "Export Undistorted Plate"
    bl_options = {"REGISTER"}

    directory: bpy.props.StringProperty(name="Folder", subtype="DIR_PATH", description="Where to write the frames "
                                        "(a new folder in one that exists is made)", options=versions.PATH_OPTIONS)
    frame_start: bpy.props.IntProperty(name="Start", description="First frame (default: the scene's start)",
                                       options={"SKIP_SAVE"})  # fmt: skip
    frame_end: bpy.props.IntProperty(name="End", description="Last frame (default: the scene's end)",
                                     options={"SKIP_SAVE"})  # fmt: skip

    @classmethod
    def poll(cls, context):
        return _poll_camera(cls, context)

    def _run(self, context):
        scene, props = context.scene, self.properties
        start = self.frame_start if props.is_property_set("frame_start") else scene.frame_start
        end = self.frame_end if props.is_property_set("frame_end") else scene.frame_end
        return UndistortRun.prepare(scene, self.directory, start, end)

    def _report_end(self, run, stopped):
        n, total = len(run.written), len(run.frames)
        (w, h), folder = run.size, run.directory
        if stopped:
            self.report({"WARNING"}, f"Stopped: {n} of {total} frames written undistorted ({w}x{h}) to {folder}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"{n} frames written undistorted ({w}x{h}) to {folder}")
        return {"FINISHED"}

    def execute(self, context):
        if getattr(self, "_modal", False):  # back from the file browser: frame by frame, Esc stops
            return self._start(context)
        try:
            run = self._run(context)
        except Refusal as e:
            self.report({"ERROR"}, e.message)
            return {"CANCELLED"}
        try:
            while run.step():
                if bpy.app.background and run.index % 10 == 0:
                    print(f"Export Undistorted Plate: {run.index} of {len(run.frames)} frames", flush=True)
        except Refusal as e:
            self.report({"ERROR"}, self._kept(run, e.message))
            return {"CANCELLED"}
        finally:
            run.finish()
        return self._report_end(run, stopped=False)

    @staticmethod
    def _kept(run, message) -> str:
        """A refusal mid-run, with the frames already written (they stay)."""
        n = len(run.written)
        return message + (f"; the {n} frame{'s' * (n != 1)} written before stay" if n else "")

    def invoke(self, context, event):
        if not self.directory:
            self._modal = True
            context.window_manager.fileselect_add(self)
            return {"RUNNING_MODAL"}
        return self._start(context)

    def _start(self, context):
        try:
            self._undistort = self._run(context)
        except Refusal as e:
            self.report({"ERROR"}, e.message)
            return {"CANCELLED"}
        wm = context.window_manager
        wm.progress_begin(0, len(self._undistort.frames))
        self._timer = wm.event_timer_add(0.001, window=context.window)
        wm.modal_handler_add(self)
        self._status(context)
        return {"RUNNING_MODAL"}

    def _status(self, context):
        run = self._undistort
        context.workspace.status_text_set(f"Export Undistorted Plate: {run.index} of {len(run.frames)} frames   "
                                          "Esc to stop (the frames written stay)")  # fmt: skip

    def modal(self, context, event):
        run = self._undistort
        if event.type == "ESC":
            return self._end(context, stopped=True)
        if event.type != "TIMER":
            return {"RUNNING_MODAL"}
        try:
            run.step()
        except Refusal as e:
            self._end(context, stopped=True)
            self.report({"ERROR"}, self._kept(run, e.message))
            return {"CANCELLED"}
        except Exception:
            self._end(context, stopped=True)
            raise
        context.window_manager.progress_update(run.index)
        self._status(context)
        return self._end(context, stopped=False) if run.done else {"RUNNING_MODAL"}

    def _end(self, context, *, stopped):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)
        run, self._undistort = self._undistort, None
        run.finish()
        return self._report_end(run, stopped)

    def cancel(self, context):
        if getattr(self, "_undistort", None) is not None:
            self._end(context, stopped=True)


classes = (TLTC_OT_export_stmap, TLTC_OT_setup_overscan, TLTC_OT_export_undistorted)
