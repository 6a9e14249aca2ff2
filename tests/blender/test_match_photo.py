"""tltc.match_photo and tltc.make_active in the installed extension: photos written here with known
metadata (EXIF assembled by tests/exif_writer.py), the real photos of ../shared/external/exif-samples,
files Blender must never be handed, and the per-camera photo resolution."""

import math
import os
import shutil
import zipfile
from pathlib import Path

import bpy
import numpy as np
import pytest
from exif_writer import stored_from_upright, with_exif

from realdata import EXTERNAL
from scenes import addon

SAMPLES = EXTERNAL / "exif-samples"
DIAGONAL = math.hypot(36.0, 24.0)
# The upright test picture's four quadrants: top-left red, top-right green, bottom-left blue, bottom-right white.
QUADRANTS = {(0, 0): (1, 0, 0), (0, 1): (0, 1, 0), (1, 0): (0, 0, 1), (1, 1): (1, 1, 1)}


def picture(width, height):
    """(height, width, 3) top-down: four coloured quadrants, so any turn or mirror shows."""
    U = np.zeros((height, width, 3), np.float32)
    for (r, c), rgb in QUADRANTS.items():
        U[r * height // 2 : (r + 1) * height // 2, c * width // 2 : (c + 1) * width // 2] = rgb
    return U


def save(path, pixels, file_format):
    """Write top-down RGB pixels with Blender's own image writer."""
    h, w = pixels.shape[:2]
    img = bpy.data.images.new("tltc-test-writer", w, h, alpha=False, float_buffer=file_format == "OPEN_EXR")
    rgba = np.ones((h, w, 4), np.float32)
    rgba[..., :3] = pixels
    img.pixels.foreach_set(rgba[::-1].ravel())
    img.filepath_raw = str(path)
    img.file_format = file_format
    img.save()
    bpy.data.images.remove(img)
    return str(path)


def jpeg(path, upright, orientation=None, **tags):
    """A JPEG storing `upright` as a camera with this EXIF orientation would, with the EXIF tags."""
    stored = stored_from_upright(upright, orientation or 1)
    save(path, stored, "JPEG")
    data = Path(path).read_bytes()
    if orientation is not None or tags:
        data = with_exif(data, orientation=orientation, **tags)
    Path(path).write_bytes(data)
    return str(path)


def read_top_down(path):
    img = bpy.data.images.load(str(path), check_existing=False)
    w, h = img.size
    a = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(a)
    bpy.data.images.remove(img)
    return a.reshape(h, w, 4)[::-1, :, :3]


def assert_upright(path, width, height):
    """The file shows the test picture the right way up (each quadrant's centre has its colour)."""
    a = read_top_down(path)
    assert a.shape[:2] == (height, width)
    for (r, c), rgb in QUADRANTS.items():
        centre = a[(2 * r + 1) * height // 4, (2 * c + 1) * width // 4]
        np.testing.assert_allclose(centre, rgb, atol=0.1, err_msg=f"quadrant {(r, c)}")


@pytest.fixture
def scene(empty_scene):
    data = bpy.data.cameras.new("Camera")
    data.lens, data.sensor_width = 50.0, 36.0
    cam = bpy.data.objects.new("Camera", data)
    empty_scene.collection.objects.link(cam)
    empty_scene.camera = cam
    return empty_scene


def match(path, **kw):
    return bpy.ops.tltc.match_photo(filepath=str(path), **kw)


def check_matched(scene, cam, width, height, lens, sensor, prior=None):
    r = scene.render
    assert (r.resolution_x, r.resolution_y, r.pixel_aspect_x, r.pixel_aspect_y) == (width, height, 1.0, 1.0)
    assert cam.data.lens == pytest.approx(lens, rel=1e-6)
    assert cam.data.sensor_width == pytest.approx(sensor, rel=1e-6)
    # the photo's focal length becomes a soft focal prior: 4% (focus breathing) and 0.5 mm (rounding)
    if prior is not None:
        assert cam.tltc.use_focal_prior == prior
    if cam.tltc.use_focal_prior:
        assert cam.tltc.focal_prior == pytest.approx(lens, rel=1e-6)
        assert cam.tltc.focal_prior_sigma == pytest.approx(math.hypot(0.04 * lens, 0.5), rel=1e-6)
    clip = cam.tltc.clip
    assert clip is not None and tuple(clip.size) == (width, height) and clip.frame_duration == 1
    (bg,) = [b for b in cam.data.background_images if b.source == "MOVIE_CLIP"]
    assert bg.clip == clip and not bg.use_camera_clip and cam.data.show_background_images
    assert tuple(cam.tltc.photo_resolution) == (width, height)
    tracking = clip.tracking.camera
    fit_side = max(width, height) if cam.data.sensor_fit == "AUTO" else width
    assert tracking.focal_length_pixels == pytest.approx(lens / sensor * fit_side, rel=1e-5)
    assert tracking.focal_length == pytest.approx(lens, rel=1e-5)
    assert tracking.pixel_aspect == 1.0
    assert tuple(tracking.principal_point_pixels) == pytest.approx((width / 2, height / 2))


# --- photos with known metadata ------------------------------------------------------------------


def test_focal_length_and_35mm_equivalent(scene, tmp_path):
    path = jpeg(tmp_path / "phone.jpg", picture(120, 90), focal=4.25, focal35=26, make="Apple", model="iPhone X")
    assert match(path) == {"FINISHED"}
    sensor = DIAGONAL * 4.25 / 26 * 0.8  # the 4:3 frame's long side is 4/5 of its diagonal
    check_matched(scene, scene.camera, 120, 90, 4.25, sensor)
    assert scene.camera.data.sensor_fit == "AUTO"
    assert scene.camera.tltc.clip.filepath == path  # upright as stored: no copy


def test_focal_length_without_35mm_from_the_body_table(scene, tmp_path):
    path = jpeg(tmp_path / "canon.jpg", picture(120, 80), focal=135, make="Canon", model="Canon EOS 40D")
    outcome = addon("match_photo").match(bpy.context, path)
    assert outcome.ok and outcome.level == "INFO"
    check_matched(scene, scene.camera, 120, 80, 135.0, 22.2, prior=True)
    assert "Guessed or left: sensor 22.2 mm across from the table of common bodies for the Canon EOS 40D" in (
        outcome.message
    )


def test_focal_length_of_an_unknown_body_leaves_the_sensor(scene, tmp_path):
    scene.camera.data.sensor_width = 31.0
    path = jpeg(tmp_path / "odd.jpg", picture(120, 80), focal=59.5, make="Polyphony Digital Inc.", model="GT5")
    outcome = addon("match_photo").match(bpy.context, path)
    assert outcome.ok and outcome.level == "WARNING" and "the sensor is left as it is" in outcome.message
    check_matched(scene, scene.camera, 120, 80, 59.5, 31.0)


def test_no_metadata_sets_the_size_and_leaves_the_lens(scene, tmp_path):
    path = jpeg(tmp_path / "plain.jpg", picture(100, 60))
    assert match(path) == {"FINISHED"}
    check_matched(scene, scene.camera, 100, 60, 50.0, 36.0, prior=False)


def test_portrait_photo(scene, tmp_path):
    path = jpeg(tmp_path / "portrait.jpg", picture(90, 120), focal=4.25, focal35=26)
    assert match(path) == {"FINISHED"}
    check_matched(scene, scene.camera, 90, 120, 4.25, DIAGONAL * 4.25 / 26 * 0.8)


@pytest.mark.parametrize("orientation", range(1, 9))
def test_each_exif_orientation_comes_out_upright(scene, tmp_path, orientation):
    path = jpeg(tmp_path / "turned.jpg", picture(96, 64), orientation=orientation, focal=24, focal35=36)
    assert match(path) == {"FINISHED"}
    check_matched(scene, scene.camera, 96, 64, 24.0, 36.0 * 24 / 36)
    clip = scene.camera.tltc.clip
    if orientation == 1:
        assert clip.filepath == path
    else:
        assert clip.filepath == str(tmp_path / "turned.upright.png")
    assert_upright(clip.filepath, 96, 64)


def test_a_current_upright_copy_is_used_again_and_a_stale_one_rewritten(scene, tmp_path):
    path = jpeg(tmp_path / "turned.jpg", picture(96, 64), orientation=8)
    copy = tmp_path / "turned.upright.png"
    assert match(path) == {"FINISHED"}
    written = copy.stat().st_mtime_ns
    assert match(path, new_camera=True) == {"FINISHED"}
    assert copy.stat().st_mtime_ns == written  # current: not written again
    save(copy, picture(10, 10), "PNG")  # another size: not this photo's copy
    assert match(path, new_camera=True) == {"FINISHED"}
    assert_upright(copy, 96, 64)
    os.utime(copy, ns=(0, 0))  # older than the photo (edited since): written again
    assert match(path, new_camera=True) == {"FINISHED"}
    assert copy.stat().st_mtime_ns > 0
    assert_upright(copy, 96, 64)


def test_png_tiff_and_exr(scene, tmp_path):
    for name, fmt, size in (("a.png", "PNG", (64, 48)), ("b.tif", "TIFF", (40, 50)), ("c.exr", "OPEN_EXR", (32, 20))):
        path = save(tmp_path / name, picture(*size), fmt)
        assert match(path) == {"FINISHED"}, name
        check_matched(scene, scene.camera, *size, 50.0, 36.0)


def test_a_tiff_stored_sideways_comes_out_upright(scene, tmp_path):
    Image = pytest.importorskip("PIL.Image")  # a TIFF writer that takes EXIF tags (not in the 4.2 venv)
    stored = (stored_from_upright(picture(60, 40), 6) * 255).astype(np.uint8)
    im = Image.fromarray(stored)
    exif = im.getexif()
    exif[0x0112] = 6
    path = str(tmp_path / "scan.tif")
    im.save(path, exif=exif.tobytes())
    assert match(path) == {"FINISHED"}
    check_matched(scene, scene.camera, 60, 40, 50.0, 36.0)
    assert_upright(scene.camera.tltc.clip.filepath, 60, 40)


def test_an_orthographic_camera_keeps_its_clip_tracking_camera(scene, tmp_path):
    scene.camera.data.type = "ORTHO"
    outcome = addon("match_photo").match(bpy.context, jpeg(tmp_path / "a.jpg", picture(80, 60), focal=35))
    assert outcome.ok and "not perspective" in outcome.message
    tracking = scene.camera.tltc.clip.tracking.camera
    assert (tracking.focal_length, tracking.sensor_width) == (24.0, 35.0)  # Blender's defaults, not written
    assert (scene.render.resolution_x, scene.render.resolution_y) == (80, 60)


def test_the_clip_starts_at_the_frame_it_is_matched_at(scene, tmp_path):
    scene.frame_set(12)
    assert match(jpeg(tmp_path / "DSC_0100.jpg", picture(40, 30))) == {"FINISHED"}
    clip = scene.camera.tltc.clip
    assert clip.frame_start == 12 and clip.frame_duration == 1


def test_a_new_camera(scene, tmp_path):
    old = scene.camera
    path = jpeg(tmp_path / "street.jpg", picture(80, 60), focal=35, focal35=35)
    assert match(path, new_camera=True) == {"FINISHED"}
    cam = scene.camera
    assert cam != old and cam.name == "street" and old.tltc.clip is None
    check_matched(scene, cam, 80, 60, 35.0, DIAGONAL * 0.8)


def test_matching_again_replaces_the_background(scene, tmp_path):
    assert match(jpeg(tmp_path / "one.jpg", picture(80, 60))) == {"FINISHED"}
    assert match(jpeg(tmp_path / "two.jpg", picture(60, 80))) == {"FINISHED"}
    check_matched(scene, scene.camera, 60, 80, 50.0, 36.0)
    assert len(scene.camera.data.background_images) == 1


def test_a_numbered_photo_beside_the_next_one_is_one_frame(scene, tmp_path):
    first = jpeg(tmp_path / "IMG_0007.jpg", picture(64, 48))
    jpeg(tmp_path / "IMG_0008.jpg", picture(48, 64))
    assert match(first) == {"FINISHED"}
    check_matched(scene, scene.camera, 64, 48, 50.0, 36.0)
    assert scene.camera.tltc.clip.filepath == str(tmp_path / "IMG_0007.still.jpg")


def test_the_copy_goes_beside_the_blend_when_the_photo_folder_takes_none(scene, tmp_path):
    photos, project = tmp_path / "photos", tmp_path / "project"
    photos.mkdir()
    project.mkdir()
    path = jpeg(photos / "turned.jpg", picture(96, 64), orientation=6)
    (photos / "turned.upright.png").mkdir()  # a folder in the way: the copy cannot be written there
    before = snapshot(scene, photos)
    with pytest.raises(RuntimeError, match="save the .blend file"):
        match(path)  # the .blend is not saved: nowhere to write, nothing done
    assert snapshot(scene, photos) == before
    bpy.ops.wm.save_as_mainfile(filepath=str(project / "scene.blend"))
    assert match(path) == {"FINISHED"}
    assert scene.camera.tltc.clip.filepath == str(project / "turned.upright.png")
    assert_upright(project / "turned.upright.png", 96, 64)


# --- what is refused -------------------------------------------------------------------------------


def snapshot(scene, folder):
    cam = scene.camera
    r = scene.render
    return dict(
        ids={
            kind: sorted(i.name for i in getattr(bpy.data, kind))
            for kind in ("objects", "cameras", "images", "movieclips")
        },
        render=(r.resolution_x, r.resolution_y, r.pixel_aspect_x, r.pixel_aspect_y),
        camera=None if cam is None else (cam.name, cam.data.lens, cam.data.sensor_width, cam.data.sensor_fit,
                                         len(cam.data.background_images), cam.tltc.clip),
        files=sorted(os.listdir(folder)),
    )


BROKEN = {
    "text.jpg": (b"this is not a photo\n", "not_an_image"),
    "headers.jpg": (b"\xff\xd8\xff\xe0\x00\x10JFIF\x00\x01\x01\x00\x00\x01\x00\x01\x00\x00\xff\xd9", "no image"),
    "empty.png": (b"", "empty"),
    "cut.png": (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "no image"),
}


@pytest.mark.parametrize("name", sorted(BROKEN))
def test_broken_files_are_refused_and_nothing_changes(scene, tmp_path, name):
    data, _ = BROKEN[name]
    path = tmp_path / name
    path.write_bytes(data)
    before = snapshot(scene, tmp_path)
    with pytest.raises(RuntimeError, match=name):
        match(path)
    with pytest.raises(RuntimeError, match=name):
        match(path, new_camera=True)
    assert snapshot(scene, tmp_path) == before


def test_a_jpeg_with_exif_and_no_image_is_refused(scene, tmp_path):
    path = tmp_path / "exif_only.jpg"
    path.write_bytes(with_exif(b"\xff\xd8\xff\xd9", orientation=6, focal=50))
    before = snapshot(scene, tmp_path)
    with pytest.raises(RuntimeError, match="holds no image"):
        match(path)
    assert snapshot(scene, tmp_path) == before


def test_a_missing_path_and_a_folder_are_refused(scene, tmp_path):
    before = snapshot(scene, tmp_path)
    with pytest.raises(RuntimeError, match="does not exist"):
        match(tmp_path / "nowhere.jpg")
    with pytest.raises(RuntimeError, match="is a folder"):
        match(tmp_path)
    assert snapshot(scene, tmp_path) == before


def test_no_camera_is_refused_unless_a_new_one_is_asked_for(empty_scene, tmp_path):
    path = jpeg(tmp_path / "a.jpg", picture(40, 30))
    before = snapshot(empty_scene, tmp_path)
    with pytest.raises(RuntimeError, match="no active camera"):
        match(path)
    assert snapshot(empty_scene, tmp_path) == before
    assert match(path, new_camera=True) == {"FINISHED"}
    assert empty_scene.camera is not None and empty_scene.camera.tltc.clip is not None


def test_operators_are_one_undo_step(installed):
    for name in ("TLTC_OT_match_photo", "TLTC_OT_make_active"):
        assert {"REGISTER", "UNDO"} <= getattr(bpy.types, name).bl_options


# --- one resolution per camera ---------------------------------------------------------------------


def test_switching_cameras_brings_each_ones_resolution_back(scene, tmp_path):
    assert match(jpeg(tmp_path / "wide.jpg", picture(160, 90)), new_camera=True) == {"FINISHED"}
    wide = scene.camera
    assert match(jpeg(tmp_path / "tall.jpg", picture(60, 80), orientation=6), new_camera=True) == {"FINISHED"}
    tall = scene.camera
    assert (scene.render.resolution_x, scene.render.resolution_y) == (60, 80)
    plain = bpy.data.objects["Camera"]

    assert bpy.ops.tltc.make_active(camera=wide.name) == {"FINISHED"}
    assert scene.camera == wide and (scene.render.resolution_x, scene.render.resolution_y) == (160, 90)
    bpy.context.view_layer.objects.active = tall
    assert bpy.ops.tltc.make_active() == {"FINISHED"}  # the active object
    assert scene.camera == tall and (scene.render.resolution_x, scene.render.resolution_y) == (60, 80)
    # A camera with no photo keeps the render as it is.
    assert bpy.ops.tltc.make_active(camera=plain.name) == {"FINISHED"}
    assert scene.camera == plain and (scene.render.resolution_x, scene.render.resolution_y) == (60, 80)

    # Setting the scene's camera any other way (a script, the Outliner, Ctrl Numpad 0) does the same.
    scene.camera = wide
    bpy.context.view_layer.update()
    assert (scene.render.resolution_x, scene.render.resolution_y) == (160, 90)
    scene.render.resolution_x = 1000  # changed by hand: kept while the camera stays
    bpy.context.view_layer.update()
    assert scene.render.resolution_x == 1000
    scene.camera = tall
    bpy.context.view_layer.update()
    assert (scene.render.resolution_x, scene.render.resolution_y) == (60, 80)


# --- the extension and its wheel -------------------------------------------------------------------


def test_the_extension_ships_the_wheel_and_the_body_table(extension_zip):
    names = zipfile.ZipFile(extension_zip).namelist()
    assert "wheels/exifread-3.5.1-py3-none-any.whl" in names
    assert "tltc_addon/data/camera_bodies.json" in names


def test_blender_installed_exifread_from_the_wheel(installed):
    import exifread

    assert exifread.__version__ == "3.5.1"
    assert "extensions" in Path(exifread.__file__).parts or ".local" in Path(exifread.__file__).parts


# --- real photos -----------------------------------------------------------------------------------

# From ../shared/external/exif-samples/SOURCE.md: upright size, orientation, focal, f35, model.
REAL = {
    "Canon_40D.jpg": ((100, 68), 1, 135, None),
    "Canon_PowerShot_S40.jpg": ((480, 360), 1, 21.3125, None),
    "Fujifilm_FinePix_E500.jpg": ((59, 100), 1, 4.7, None),
    "Kodak_CX7530.jpg": ((100, 78), 1, 16.8, 102),
    "Konica_Minolta_DiMAGE_Z3.jpg": ((70, 100), 1, 5.85938, 35),
    "Nikon_COOLPIX_P1.jpg": ((100, 75), 1, 7.5, 36),
    "Nikon_D70.jpg": ((100, 66), 1, 100, 150),
    "PaintTool_sample.jpg": ((88, 100), 1, None, None),
    "Panasonic_DMC-FZ30.jpg": ((100, 75), 1, 14.1, 82),
    "Samsung_Digimax_i50_MP3.jpg": ((100, 75), 1, 6.6, 39),
    "WWL_(Polaroid)_ION230.jpg": ((75, 100), 1, 8.4, None),
    "exif-org_sony-powershota5.jpg": ((1024, 768), 1, None, None),
    "gps_DSCN0021.jpg": ((640, 480), 1, 16.6, 77),
    "hdr_canon_hdr_NO.jpg": ((1536, 2048), 6, 57.019, None),
    "orientation_landscape_3.jpg": ((600, 450), 3, None, None),
    "orientation_landscape_8.jpg": ((600, 450), 8, None, None),
    "orientation_portrait_5.jpg": ((450, 600), 5, None, None),
    "tests_32-lens_data.jpeg": ((200, 133), 1, 105, 157),
    "tests_45-gps_ifd.jpg": ((1600, 900), 1, 59.5, None),
    "tests_87_OSError.jpg": ((1488, 2240), 1, 60, 90),
}
# Bodies the shipped table knows, for the photos without a 35 mm equivalent (sensor long side, mm).
TABLE = {"Canon_40D.jpg": 22.2, "Canon_PowerShot_S40.jpg": 7.18, "hdr_canon_hdr_NO.jpg": 6.17}


def real(name, tmp_path):
    if not (SAMPLES / name).is_file():
        pytest.skip(f"real data exif-samples not found in {EXTERNAL} (set TLTC_EXTERNAL_DATA)")
    folder = tmp_path / name.replace(".", "_")
    folder.mkdir()
    return shutil.copy(SAMPLES / name, folder / name)  # copies go beside a copy, never into shared/


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_photos_are_matched_upright_and_at_their_size(scene, tmp_path, name):
    path = real(name, tmp_path)
    (width, height), orientation, focal, focal35 = REAL[name]
    assert match(path) == {"FINISHED"}
    if focal and focal35:
        long, short = max(width, height), min(width, height)
        lens, sensor = focal, DIAGONAL * focal / focal35 * long / math.hypot(long, short)
    elif focal:
        lens, sensor = focal, TABLE.get(name, 36.0)
    else:
        lens, sensor = 50.0, 36.0
    check_matched(scene, scene.camera, width, height, lens, sensor)
    clip = scene.camera.tltc.clip
    assert clip.filepath.endswith(".upright.png") == (orientation != 1)


def test_real_rotated_photos_come_out_the_right_way_up(scene, tmp_path):
    """landscape_3 and landscape_8 are one picture stored turned two ways: upright they agree,
    and not with the stored pixels of either."""
    uprights = {}
    for name in ("orientation_landscape_3.jpg", "orientation_landscape_8.jpg"):
        assert match(real(name, tmp_path)) == {"FINISHED"}
        uprights[name] = read_top_down(scene.camera.tltc.clip.filepath)
    a, b = uprights.values()
    assert a.shape == b.shape == (450, 600, 3)
    stored_3 = read_top_down(SAMPLES / "orientation_landscape_3.jpg")
    assert np.abs(a - b).mean() < 0.02
    assert np.abs(a - stored_3).mean() > 5 * np.abs(a - b).mean()


@pytest.mark.parametrize(
    "name", ["hdr_canon_hdr_NO.jpg", "orientation_landscape_3.jpg", "orientation_landscape_8.jpg",
             "orientation_portrait_5.jpg"],
)
def test_real_rotated_photos_agree_with_pillows_exif_transpose(scene, tmp_path, name):
    Image = pytest.importorskip("PIL.Image")  # an independent reader of the orientation (not in the 4.2 venv)
    ImageOps = pytest.importorskip("PIL.ImageOps")
    assert match(real(name, tmp_path)) == {"FINISHED"}
    ours = read_top_down(scene.camera.tltc.clip.filepath)
    with Image.open(SAMPLES / name) as im:
        theirs = np.asarray(ImageOps.exif_transpose(im).convert("RGB"), dtype=np.float32) / 255.0
    assert ours.shape == theirs.shape
    # two JPEG decoders differ by a level or two; a wrong turn differs by far more
    assert np.abs(ours - theirs).mean() < 0.01
