"""Match Photo's pure logic (tltc_addon/photo.py), without Blender: metadata read through the bundled
ExifRead wheel, the upright size and pixels for each EXIF orientation, lens and sensor, the report,
and the checks that refuse a file before Blender sees it."""

import json
import math
import zipfile

import numpy as np
import pytest
from addon import ROOT, module
from exif_writer import HEADERS_ONLY, stored_from_upright, with_exif

from realdata import EXTERNAL

photo = module("photo")
SAMPLES = EXTERNAL / "exif-samples"


def write(tmp_path, name, data):
    path = tmp_path / name
    path.write_bytes(data)
    return str(path)


# --- orientation -------------------------------------------------------------------------------


@pytest.mark.parametrize("orientation", range(1, 9))
def test_orient_turns_each_stored_orientation_upright(orientation):
    U = np.arange(3 * 5 * 2).reshape(3, 5, 2)
    S = stored_from_upright(U, orientation)
    assert photo.upright_size(S.shape[1], S.shape[0], orientation) == (5, 3)
    np.testing.assert_array_equal(photo.orient(S, orientation), U)


@pytest.mark.parametrize("orientation", range(1, 9))
def test_orient_agrees_with_pillow(orientation):
    Image = pytest.importorskip("PIL.Image")
    ImageOps = pytest.importorskip("PIL.ImageOps")
    stored = np.random.default_rng(orientation).integers(0, 255, (4, 7, 3), dtype=np.uint8)
    im = Image.fromarray(stored)
    exif = im.getexif()
    exif[0x0112] = orientation
    im.info["exif"] = exif.tobytes()
    upright = np.asarray(ImageOps.exif_transpose(im))
    np.testing.assert_array_equal(photo.orient(stored, orientation), upright)


# --- metadata written by the tests ---------------------------------------------------------------


@pytest.mark.parametrize("orientation", range(1, 9))
def test_reads_each_orientation_and_the_focal_lengths(tmp_path, orientation):
    path = write(tmp_path, "a.jpg", with_exif(HEADERS_ONLY, orientation=orientation, focal=4.25, focal35=26,
                                              make="Apple", model="iPhone X"))
    meta = photo.read_metadata(path)
    assert (meta.orientation, meta.focal, meta.focal35, meta.body) == (orientation, 4.25, 26.0, "Apple iPhone X")
    p = photo.plan(meta, 4032, 3024)
    assert (p.width, p.height) == ((3024, 4032) if orientation >= 5 else (4032, 3024))
    assert p.rotated == (orientation != 1)


def test_no_exif_at_all(tmp_path):
    meta = photo.read_metadata(write(tmp_path, "a.jpg", HEADERS_ONLY))
    assert meta == photo.Metadata()
    p = photo.plan(meta, 640, 480)
    assert (p.width, p.height, p.lens, p.sensor) == (640, 480, None, None)
    assert "no EXIF" in p.guessed[0] and any("left as they are" in g for g in p.guessed)


def test_exif_without_orientation_is_upright(tmp_path):
    meta = photo.read_metadata(write(tmp_path, "a.jpg", with_exif(HEADERS_ONLY, focal=50)))
    assert (meta.orientation, meta.focal, meta.focal35, meta.make) == (1, 50.0, None, "")


def test_an_orientation_outside_1_to_8_is_taken_as_upright_and_said(tmp_path):
    meta = photo.read_metadata(write(tmp_path, "a.jpg", with_exif(HEADERS_ONLY, orientation=9, focal=50)))
    assert meta.orientation == 1
    assert any("orientation" in n for n in meta.notes)


def test_a_png_has_no_metadata(tmp_path):
    path = write(tmp_path, "a.png", b"\x89PNG\r\n\x1a\n" + b"\x00" * 32)
    assert photo.check_file(path) == "PNG"
    assert photo.read_metadata(path) == photo.Metadata()


# --- lens and sensor ------------------------------------------------------------------------------


def test_sensor_from_the_35mm_equivalent_relates_diagonals():
    # 3:2: the long side of a 43.27 mm diagonal is 36 mm, so the sensor is 36 f / f35 across.
    assert photo.sensor_from_35mm(24.0, 36.0, 6000, 4000) == pytest.approx(24.0)
    # 4:3: the diagonal is 43.27 f / f35 and the long side 4/5 of it.
    assert photo.sensor_from_35mm(4.25, 26.0, 4032, 3024) == pytest.approx(math.hypot(36, 24) * 4.25 / 26 * 0.8)
    # Portrait is the same sensor: its long side.
    assert photo.sensor_from_35mm(4.25, 26.0, 3024, 4032) == photo.sensor_from_35mm(4.25, 26.0, 4032, 3024)


def test_plan_with_a_35mm_equivalent_sets_lens_and_sensor():
    meta = photo.Metadata(orientation=6, focal=4.25, focal35=26.0, make="Apple", model="iPhone X", has_exif=True)
    p = photo.plan(meta, 4032, 3024)
    assert (p.width, p.height) == (3024, 4032)
    assert p.lens == 4.25 and p.lens_source == "exif" and p.sensor_source == "35mm"
    assert p.sensor == pytest.approx(43.2666 * 4.25 / 26 * 0.8, rel=1e-4)
    assert p.pixel_aspect == (1.0, 1.0)
    assert not p.guessed


def test_plan_without_35mm_uses_the_body_table():
    meta = photo.Metadata(focal=135.0, make="Canon", model="Canon EOS 40D", has_exif=True)
    p = photo.plan(meta, 3888, 2592)
    assert (p.lens, p.sensor, p.sensor_source) == (135.0, 22.2, "table")
    assert any("table" in g for g in p.guessed)


def test_plan_for_an_unknown_body_leaves_the_sensor_and_says_so():
    meta = photo.Metadata(focal=59.5, make="Polyphony Digital Inc.", model="Gran Turismo 5", has_exif=True)
    p = photo.plan(meta, 1600, 900)
    assert (p.lens, p.sensor, p.sensor_source) == (59.5, None, "")
    assert any("sensor is left" in g and "Gran Turismo 5" in g for g in p.guessed)


def test_plan_with_only_the_35mm_equivalent():
    p = photo.plan(photo.Metadata(focal35=28.0, has_exif=True), 3000, 2000)
    assert p.lens == 28.0 and p.lens_source == "35mm"
    assert p.sensor == pytest.approx(36.0)


def test_plan_refuses_values_blender_cannot_hold():
    p = photo.plan(photo.Metadata(focal=0.5, focal35=200.0, has_exif=True), 3000, 2000)
    assert p.lens is None and p.sensor is None
    assert len([g for g in p.guessed if "below Blender's 1 mm" in g]) == 2


def test_body_table_is_data_and_ships_in_the_package():
    table = json.loads(photo.BODIES.read_text())
    assert len(table["bodies"]) >= 20
    bodies = photo.load_bodies()
    assert bodies["canon eos 40d"] == (22.2, 14.8)
    assert all(w >= h > 0 for w, h in bodies.values())
    # found by its model with spacing and case as cameras write them
    assert photo.body_sensor(photo.Metadata(make="NIKON CORPORATION", model="NIKON  D70 "), bodies) == (23.7, 15.6)


def test_report_says_what_was_set_found_and_guessed():
    meta = photo.Metadata(orientation=6, focal=135.0, make="Canon", model="Canon EOS 40D", has_exif=True)
    text = photo.report(photo.plan(meta, 3888, 2592), "Camera", "IMG_1.jpg", copy="IMG_1.upright.png")
    assert text.startswith("Matched 'Camera' to 'IMG_1.jpg': 2592×3888, lens 135 mm, sensor 22.2 mm")
    assert "upright copy, 'IMG_1.upright.png'" in text
    assert "Found: focal length 135 mm, camera Canon EOS 40D, EXIF orientation 6" in text
    assert "Guessed or left: sensor 22.2 mm across from the table" in text


# --- the file itself ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "name, data, code",
    [
        ("text.jpg", b"hello, I am text\n", "not_an_image"),
        ("empty.jpg", b"", "empty"),
        ("gif.gif", b"GIF89a" + b"\x00" * 20, "not_an_image"),
    ],
)
def test_check_file_refuses_what_is_not_an_image(tmp_path, name, data, code):
    with pytest.raises(photo.Refusal) as e:
        photo.check_file(write(tmp_path, name, data))
    assert e.value.code == code and name in e.value.message


def test_check_file_refuses_missing_paths_and_folders(tmp_path):
    for path, code in ((str(tmp_path / "nope.jpg"), "missing"), (str(tmp_path), "not_a_file"), ("", "no_file")):
        with pytest.raises(photo.Refusal) as e:
            photo.check_file(path)
        assert e.value.code == code


def test_check_file_refuses_an_unreadable_file(tmp_path, monkeypatch):
    path = write(tmp_path, "a.jpg", HEADERS_ONLY)

    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr("builtins.open", denied)
    with pytest.raises(photo.Refusal) as e:
        photo.check_file(path)
    assert e.value.code == "unreadable" and "Permission denied" in e.value.message


@pytest.mark.parametrize(
    "head, fmt",
    [(b"\xff\xd8\xff\xe0", "JPEG"), (b"\x89PNG\r\n\x1a\n", "PNG"), (b"II*\x00", "TIFF"), (b"MM\x00*", "TIFF"),
     (b"\x76\x2f\x31\x01", "OpenEXR")],
)
def test_check_file_names_the_format(tmp_path, head, fmt):
    assert photo.check_file(write(tmp_path, "x.img", head + b"\x00" * 16)) == fmt


def test_derived_names_and_sequences(tmp_path):
    assert photo.derived_name("/a/IMG_0042.JPG", "upright", ".png") == "IMG_0042.upright.png"
    assert photo.derived_name("/a/IMG_0042.JPG", "still") == "IMG_0042.still.JPG"
    write(tmp_path, "IMG_0041.jpg", b"x")
    write(tmp_path, "IMG_0042.jpg", b"x")
    assert photo.starts_a_sequence(str(tmp_path / "IMG_0041.jpg"))
    assert not photo.starts_a_sequence(str(tmp_path / "IMG_0042.jpg"))
    assert not photo.starts_a_sequence(str(tmp_path / "photo.jpg"))
    assert photo.copy_folders("/p/a.jpg", "") == ["/p"]
    assert photo.copy_folders("/p/a.jpg", "/b/s.blend") == ["/p", "/b"]


def test_the_wheel_is_pinned_and_bundled():
    (wheel,) = sorted((ROOT / "wheels").glob("exifread-*.whl"))
    assert wheel.name == "exifread-3.5.1-py3-none-any.whl"
    manifest = (ROOT / "blender_manifest.toml").read_text()
    assert f'wheels = ["./wheels/{wheel.name}"]' in manifest
    with zipfile.ZipFile(wheel) as z:
        assert "exifread/__init__.py" in z.namelist()
    assert module("bundled").exifread().__version__ == "3.5.1"


# --- real photos -----------------------------------------------------------------------------------

# From ../shared/external/exif-samples/SOURCE.md: stored size, orientation, upright size, focal, f35, model.
REAL = {
    "Canon_40D.jpg": ((100, 68), 1, (100, 68), 135, None, "Canon EOS 40D"),
    "Canon_PowerShot_S40.jpg": ((480, 360), 1, (480, 360), 21.3125, None, "Canon PowerShot S40"),
    "Fujifilm_FinePix_E500.jpg": ((59, 100), 1, (59, 100), 4.7, None, "FinePix E500"),
    "Kodak_CX7530.jpg": ((100, 78), 1, (100, 78), 16.8, 102, "KODAK CX7530 ZOOM DIGITAL CAMERA"),
    "Konica_Minolta_DiMAGE_Z3.jpg": ((70, 100), 1, (70, 100), 5.85938, 35, "DiMAGE Z3"),
    "Nikon_COOLPIX_P1.jpg": ((100, 75), 1, (100, 75), 7.5, 36, "COOLPIX P1"),
    "Nikon_D70.jpg": ((100, 66), 1, (100, 66), 100, 150, "NIKON D70"),
    "PaintTool_sample.jpg": ((88, 100), 1, (88, 100), None, None, ""),
    "Panasonic_DMC-FZ30.jpg": ((100, 75), 1, (100, 75), 14.1, 82, "DMC-FZ30"),
    "Samsung_Digimax_i50_MP3.jpg": ((100, 75), 1, (100, 75), 6.6, 39, "<Digimax i50 MP3, Samsung #1 MP3>"),
    "WWL_(Polaroid)_ION230.jpg": ((75, 100), 1, (75, 100), 8.4, None, "ION230"),
    "exif-org_sony-powershota5.jpg": ((1024, 768), 1, (1024, 768), None, None, ""),
    "gps_DSCN0021.jpg": ((640, 480), 1, (640, 480), 16.6, 77, "COOLPIX P6000"),
    "hdr_canon_hdr_NO.jpg": ((2048, 1536), 6, (1536, 2048), 57.019, None, "Canon PowerShot SX60 HS"),
    "orientation_landscape_3.jpg": ((600, 450), 3, (600, 450), None, None, ""),
    "orientation_landscape_8.jpg": ((450, 600), 8, (600, 450), None, None, ""),
    "orientation_portrait_5.jpg": ((600, 450), 5, (450, 600), None, None, ""),
    "tests_32-lens_data.jpeg": ((200, 133), 1, (200, 133), 105, 157, "NIKON D300"),
    "tests_45-gps_ifd.jpg": ((1600, 900), 1, (1600, 900), 59.5, None, "Gran Turismo 5"),
    "tests_87_OSError.jpg": ((1488, 2240), 1, (1488, 2240), 60, 90, "NIKON D70s"),
}
# SOURCE.md's sensor column (36 mm x f / f35, for the 3:2 frame) where the photo is 3:2.
SOURCE_SENSOR_3_2 = {"Nikon_D70.jpg": 24.0, "tests_32-lens_data.jpeg": 24.076, "tests_87_OSError.jpg": 24.0}


def real_samples():
    if not SAMPLES.is_dir():
        pytest.skip(f"real data exif-samples not found in {EXTERNAL} (set TLTC_EXTERNAL_DATA)")
    return SAMPLES


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_photos_are_read_right(name):
    path = str(real_samples() / name)
    stored, orientation, upright, focal, focal35, model = REAL[name]
    assert photo.check_file(path) == "JPEG"
    meta = photo.read_metadata(path)
    assert meta.orientation == orientation
    assert meta.focal == (pytest.approx(focal, abs=1e-5) if focal else None)
    assert meta.focal35 == (float(focal35) if focal35 else None)
    assert meta.model == model
    p = photo.plan(meta, *stored)
    assert (p.width, p.height) == upright
    if focal and focal35:
        assert p.sensor_source == "35mm"
        assert p.sensor == pytest.approx(photo.sensor_from_35mm(focal, focal35, *upright))
        if name in SOURCE_SENSOR_3_2:  # the table's 36 f / f35 is the diagonal rule for a 3:2 frame
            assert p.sensor == pytest.approx(SOURCE_SENSOR_3_2[name], rel=0.01)
    elif focal:
        assert p.lens == pytest.approx(focal, abs=1e-5)
    else:
        assert p.lens is None and p.sensor is None


def test_real_photos_without_35mm_use_the_table_or_say_so():
    real_samples()
    by = {}
    for name in ("Canon_40D.jpg", "hdr_canon_hdr_NO.jpg", "tests_45-gps_ifd.jpg", "WWL_(Polaroid)_ION230.jpg"):
        by[name] = photo.plan(photo.read_metadata(str(SAMPLES / name)), *REAL[name][0])
    assert (by["Canon_40D.jpg"].sensor, by["Canon_40D.jpg"].sensor_source) == (22.2, "table")
    assert by["hdr_canon_hdr_NO.jpg"].sensor == 6.17
    for name in ("tests_45-gps_ifd.jpg", "WWL_(Polaroid)_ION230.jpg"):
        assert by[name].sensor is None and any("sensor is left" in g for g in by[name].guessed)



def test_truncated_files_are_found_and_whole_ones_are_not(tmp_path):
    soi, eoi = b"\xff\xd8", b"\xff\xd9"
    app0 = b"\xff\xe0" + (2 + 4).to_bytes(2, "big") + b"\xff\xd9ab"  # an EOI inside a segment is no end
    sos = b"\xff\xda" + (2 + 2).to_bytes(2, "big") + b"\x00\x00"
    coded = b"\x12\xff\x00\x34\xff\xd0\x56"  # a stuffed FF and a restart marker
    whole = soi + app0 + sos + coded + eoi
    assert not photo.truncated(write(tmp_path, "whole.jpg", whole), "JPEG")
    assert not photo.truncated(write(tmp_path, "trailer.jpg", whole + b"\x00" * 10), "JPEG")
    for k, cut in enumerate((whole[:-2], whole[:-5], soi + app0[:5], soi + app0 + sos)):
        assert photo.truncated(write(tmp_path, f"cut{k}.jpg", cut), "JPEG"), k

    def chunk(kind, data=b""):
        return len(data).to_bytes(4, "big") + kind + data + b"\x00" * 4

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", b"\x00" * 13) + chunk(b"IDAT", b"\x01\x02")
    assert not photo.truncated(write(tmp_path, "whole.png", png + chunk(b"IEND")), "PNG")
    assert photo.truncated(write(tmp_path, "cut.png", png), "PNG")
    assert photo.truncated(write(tmp_path, "cut2.png", png[:-5]), "PNG")
    assert not photo.truncated(write(tmp_path, "x.tif", b"II*\x00"), "TIFF")  # not judged


@pytest.mark.parametrize("name", sorted(p.name for p in SAMPLES.glob("*.jp*g")) or ["none"])
def test_no_real_photo_is_called_truncated(name):
    if not (SAMPLES / name).is_file():
        pytest.skip(f"real data exif-samples not found in {EXTERNAL} (set TLTC_EXTERNAL_DATA)")
    assert not photo.truncated(str(SAMPLES / name), "JPEG")
