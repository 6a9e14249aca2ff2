"""Match Photo's pure logic: is the file an image, what its metadata says, and what to set.

No Blender here (tested without it). The metadata is read by ExifRead (bundled as a wheel,
`bundled.exifread`); this module only interprets the tags it returns:

- the upright size after the EXIF orientation (1..8; 5 to 8 swap width and height);
- the lens from the focal length; the sensor from the 35 mm-equivalent focal length by diagonals
  (a 36 x 24 mm frame is 43.27 mm across: the sensor's diagonal is 43.27 f / f35 and its long side
  follows from the photo's aspect), else from a table of common bodies (data/camera_bodies.json),
  else left as it is;
- square pixels: camera photos have them, and the resolution tags are print sizes, not pixel shapes;
- the sentences of the report: what was found, what was set, what had to be guessed or left.
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import bundled
from .refusal import Refusal

# The diagonal of the 36 x 24 mm frame the 35 mm-equivalent focal length refers to (CIPA DC-008, FocalLengthIn35mmFilm).
FULL_FRAME_DIAGONAL = math.hypot(36.0, 24.0)  # 43.27 mm
BODIES = Path(__file__).resolve().parent / "data" / "camera_bodies.json"
# Blender's Camera.lens and Camera.sensor_width hard minimum (mm).
BLENDER_MIN_MM = 1.0

# Magic numbers of the formats Match Photo takes, checked before Blender decodes anything.
FORMATS = (
    ("JPEG", (b"\xff\xd8\xff",)),
    ("PNG", (b"\x89PNG\r\n\x1a\n",)),
    ("TIFF", (b"II*\x00", b"MM\x00*")),
    ("OpenEXR", (b"\x76\x2f\x31\x01",)),
)
FORMAT_NAMES = "JPEG, PNG, TIFF or OpenEXR"

# EXIF orientation: how the stored pixels are turned to show the photo upright (TIFF 6.0 / EXIF 2.3 tag 0x0112).
ORIENTATIONS = {
    1: "stored upright",
    2: "stored mirrored left to right",
    3: "stored upside down",
    4: "stored mirrored top to bottom",
    5: "stored transposed",
    6: "stored sideways, shown turned 90° clockwise",
    7: "stored transversed",
    8: "stored sideways, shown turned 90° counter-clockwise",
}


def check_file(path: str) -> str:
    """The file's format name (one of FORMATS) when it exists, can be read and starts like an image
    Match Photo takes; raises Refusal otherwise. Blender decodes it afterwards (a JPEG whose header
    is fine may still hold no image), but never a file that fails here."""
    if not path:
        raise Refusal("no_file", "No photo given: choose an image file")
    name = os.path.basename(path) or path
    if not os.path.exists(path):
        raise Refusal("missing", f"The photo '{path}' does not exist: check the path")
    if not os.path.isfile(path):
        raise Refusal("not_a_file", f"'{path}' is a folder, not a photo: choose an image file")
    try:
        with open(path, "rb") as f:
            head = f.read(16)
    except OSError as e:
        reason = e.strerror or e
        raise Refusal("unreadable", f"The photo '{name}' cannot be read ({reason}): check its permissions") from None
    if not head:
        raise Refusal("empty", f"The photo '{name}' is an empty file")
    for fmt, magics in FORMATS:
        if any(head.startswith(m) for m in magics):
            return fmt
    raise Refusal("not_an_image", f"'{name}' is not an image Match Photo reads (a {FORMAT_NAMES} file)")


def truncated(path: str, fmt: str) -> bool:
    """Does the file end before its image data does (a download or a copy cut short)? A JPEG whose
    entropy-coded data after its first start of scan (SOS, FFDA) has no end-of-image marker (FFD9:
    inside the coded data FF is always followed by 00 or a restart marker, ITU-T T.81 B.1.1.5), or a
    PNG whose chunks stop before IEND (PNG spec 5.3). Other formats, and files not read, are taken
    as whole."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError:
        return False
    if fmt == "JPEG":
        return _jpeg_truncated(data)
    if fmt == "PNG":
        return _png_truncated(data)
    return False


def _jpeg_truncated(data: bytes) -> bool:
    at = 2  # after SOI
    while at + 4 <= len(data):
        if data[at] != 0xFF:
            return False  # not a marker where one belongs: not ours to judge
        marker = data[at + 1]
        if marker == 0xFF:  # fill byte
            at += 1
            continue
        if marker == 0xD9:
            return False
        if 0xD0 <= marker <= 0xD7 or marker == 0x01:
            at += 2
            continue
        length = int.from_bytes(data[at + 2 : at + 4], "big")
        if marker == 0xDA:  # start of scan: the coded data follows the header, up to EOI
            return data.find(b"\xff\xd9", at + 2 + length) < 0
        at += 2 + length
    return True


def _png_truncated(data: bytes) -> bool:
    at = 8  # after the signature
    while at + 8 <= len(data):
        length = int.from_bytes(data[at : at + 4], "big")
        if data[at + 4 : at + 8] == b"IEND":
            return False
        at += 12 + length  # length, type, data, CRC
    return True


def no_image_data(path: str, fmt: str) -> Refusal:
    """The refusal for a file that starts like an image but that Blender decodes to nothing."""
    name = os.path.basename(path)
    return Refusal(
        "no_image_data",
        f"'{name}' starts like a {fmt} file but holds no image Blender can decode (truncated or damaged)",
    )


@dataclass(frozen=True)
class Metadata:
    """What the photo's EXIF says (None / "" where it says nothing)."""

    orientation: int = 1
    focal: float | None = None  # mm
    focal35: float | None = None  # mm, the 35 mm-equivalent focal length
    make: str = ""
    model: str = ""
    has_exif: bool = False
    notes: tuple = ()  # tags that were there but could not be used

    @property
    def body(self) -> str:
        """'Make Model' as one name, without the make twice (Canon / Canon EOS 40D -> Canon EOS 40D)."""
        make, model = self.make, self.model
        if make and model and model.lower().startswith(make.split()[0].lower()):
            return model
        return " ".join(s for s in (make, model) if s)


def _text(tag) -> str:
    value = getattr(tag, "values", tag)
    if isinstance(value, bytes):
        value = value.decode("utf-8", "replace")
    return " ".join(str(value).replace("\x00", " ").split())


def _number(tag) -> float | None:
    values = getattr(tag, "values", None)
    if not values:
        return None
    try:
        value = float(values[0])
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    return value if math.isfinite(value) and value > 0.0 else None


def read_metadata(path: str) -> Metadata:
    """The photo's orientation, focal lengths, make and model, as ExifRead reads them. A file with no
    EXIF (most PNGs, EXRs) or EXIF ExifRead cannot make sense of gives an empty Metadata."""
    exifread = bundled.exifread()
    try:
        with open(path, "rb") as f:
            tags = exifread.process_file(f, details=False, extract_thumbnail=False)
    except Exception as e:  # a damaged EXIF block must not stop the match: it says nothing
        return Metadata(notes=(f"its EXIF could not be read ({type(e).__name__})",))
    if not tags:
        return Metadata()
    notes = []
    orientation = 1
    if "Image Orientation" in tags:
        raw = _number(tags["Image Orientation"])
        if raw is not None and int(raw) == raw and int(raw) in ORIENTATIONS:
            orientation = int(raw)
        else:
            notes.append(f"its EXIF orientation {_text(tags['Image Orientation'])!r} is not one of 1 to 8: taken as 1")
    return Metadata(
        orientation=orientation,
        focal=_number(tags.get("EXIF FocalLength")),
        focal35=_number(tags.get("EXIF FocalLengthIn35mmFilm")),
        make=_text(tags.get("Image Make", "")),
        model=_text(tags.get("Image Model", "")),
        has_exif=True,
        notes=tuple(notes),
    )


def upright_size(width: int, height: int, orientation: int) -> tuple[int, int]:
    """The photo's size as it is shown: orientations 5 to 8 are stored sideways."""
    return (height, width) if orientation in (5, 6, 7, 8) else (width, height)


def orient(pixels: np.ndarray, orientation: int) -> np.ndarray:
    """The stored pixels ((rows, columns, ...), first row at the top, as EXIF counts them) turned
    upright for an EXIF orientation (tag 0x0112: 1 as stored, 2 mirrored, 3 turned 180°, 4 flipped,
    5 transposed, 6 turned 90° clockwise, 7 transversed, 8 turned 90° counter-clockwise)."""
    a = np.asarray(pixels)
    if orientation == 2:
        return a[:, ::-1]
    if orientation == 3:
        return a[::-1, ::-1]
    if orientation == 4:
        return a[::-1, :]
    if orientation == 5:
        return a.swapaxes(0, 1)
    if orientation == 6:
        return a[::-1].swapaxes(0, 1)
    if orientation == 7:
        return a[::-1, ::-1].swapaxes(0, 1)
    if orientation == 8:
        return a[:, ::-1].swapaxes(0, 1)
    return a


def _key(name: str) -> str:
    return " ".join(name.lower().split())


def load_bodies(path: Path = BODIES) -> dict:
    """{normalised model name: (sensor width, sensor height) in mm} from the shipped table."""
    with open(path, encoding="utf-8") as f:
        table = json.load(f)
    return {_key(body["model"]): tuple(float(v) for v in body["sensor_mm"]) for body in table["bodies"]}


def body_sensor(meta: Metadata, bodies: dict) -> tuple[float, float] | None:
    """The table's sensor (w, h) mm for the photo's camera, by its model name (with or without the make)."""
    for name in (meta.model, f"{meta.make} {meta.model}", meta.body):
        if name.strip() and _key(name) in bodies:
            return bodies[_key(name)]
    return None


def sensor_from_35mm(focal: float, focal35: float, width: int, height: int) -> float:
    """The sensor's long side (mm) for a photo of this shape: its diagonal is 43.27 f / f35 (the 35 mm
    equivalent relates diagonals), and the long side is that diagonal's share for the photo's aspect."""
    diagonal = FULL_FRAME_DIAGONAL * focal / focal35
    long, short = max(width, height), min(width, height)
    return diagonal * long / math.hypot(long, short)


@dataclass(frozen=True)
class Plan:
    """What Match Photo sets for a photo, and where each value came from (codes, for callers and
    tests; the sentences are for the report)."""

    width: int  # upright, pixels
    height: int
    orientation: int
    lens: float | None  # mm; None: leave the camera's lens
    sensor: float | None  # mm, the long side with AUTO fit; None: leave the camera's sensor
    lens_source: str  # "exif", "35mm" (only the 35 mm equivalent is known) or ""
    sensor_source: str  # "35mm", "table" or ""
    pixel_aspect: tuple = (1.0, 1.0)
    found: tuple = field(default_factory=tuple)
    guessed: tuple = field(default_factory=tuple)

    @property
    def rotated(self) -> bool:
        return self.orientation != 1


def _mm(value: float) -> str:
    return f"{value:.4g} mm"


# A photo's focal length is rounded (to 1 mm, or 0.1 mm) and its lens breathes with focus (a few
# percent at close focus): the focal prior's sigma allows for both.
FOCAL_PRIOR_SPREAD = 0.04  # of the focal length
FOCAL_PRIOR_ROUNDING = 0.5  # mm


def focal_prior_sigma(lens_mm: float) -> float:
    """The sigma (mm) of the focal prior Match Photo sets from a photo's focal length."""
    return float(np.hypot(FOCAL_PRIOR_SPREAD * lens_mm, FOCAL_PRIOR_ROUNDING))


def plan(meta: Metadata, stored_width: int, stored_height: int, bodies: dict | None = None) -> Plan:
    """What to set for a photo of this stored size and metadata (the module docstring's rules)."""
    width, height = upright_size(stored_width, stored_height, meta.orientation)
    found, guessed = [], list(meta.notes)
    if meta.focal is not None:
        found.append(f"focal length {_mm(meta.focal)}")
    if meta.focal35 is not None:
        found.append(f"35 mm equivalent {_mm(meta.focal35)}")
    if meta.body:
        found.append(f"camera {meta.body}")
    if meta.orientation != 1:
        found.append(f"EXIF orientation {meta.orientation} ({ORIENTATIONS[meta.orientation]})")

    lens = sensor = None
    lens_source = sensor_source = ""
    if meta.focal is not None and meta.focal35 is not None:
        lens, lens_source = meta.focal, "exif"
        sensor, sensor_source = sensor_from_35mm(meta.focal, meta.focal35, width, height), "35mm"
    elif meta.focal35 is not None:
        # Only the field of view is known: the 35 mm equivalent on a frame of a 35 mm frame's diagonal.
        lens, lens_source = meta.focal35, "35mm"
        sensor, sensor_source = sensor_from_35mm(1.0, 1.0, width, height), "35mm"
        guessed.append("no real focal length: lens set to the 35 mm equivalent on a sensor of a 35 mm frame's diagonal")
    elif meta.focal is not None:
        lens, lens_source = meta.focal, "exif"
        table = bodies if bodies is not None else load_bodies()
        body = body_sensor(meta, table)
        if body is not None:
            sensor, sensor_source = max(body), "table"
            guessed.append(
                f"sensor {_mm(sensor)} across from the table of common bodies for the {meta.body} "
                "(the photo has no 35 mm equivalent)"
            )
        else:
            what = f"the {meta.body} is not in the table of common bodies" if meta.body else "no camera model"
            guessed.append(f"no 35 mm equivalent and {what}: the sensor is left as it is")
    else:
        guessed.append("no focal length in the metadata: lens and sensor are left as they are")
    if sensor is not None and sensor < BLENDER_MIN_MM:
        guessed.append(f"the metadata ask for a sensor of {_mm(sensor)}, below Blender's 1 mm: the sensor is left")
        sensor, sensor_source = None, ""
    if lens is not None and lens < BLENDER_MIN_MM:
        guessed.append(f"the metadata ask for a lens of {_mm(lens)}, below Blender's 1 mm: the lens is left")
        lens, lens_source = None, ""
    if not meta.has_exif:
        guessed.insert(0, "the photo has no EXIF metadata")
    return Plan(width, height, meta.orientation, lens, sensor, lens_source, sensor_source,
                found=tuple(found), guessed=tuple(guessed))


def report(plan: Plan, camera: str, photo: str, *, copy: str = "", copy_reason: str = "",
           copy_kind: str = "an upright copy") -> str:  # fmt: skip
    """The Info line for a match: what was set, what was found, what was guessed or left (copy: the
    file the clip is made of when it is not the photo, `copy_kind` of it, for `copy_reason`)."""
    parts = [f"Matched '{camera}' to '{photo}': {plan.width}×{plan.height}"]
    if plan.lens is not None:
        parts.append(f"lens {_mm(plan.lens)}")
    if plan.sensor is not None:
        parts.append(f"sensor {_mm(plan.sensor)} (long side, Auto fit)")
    text = ", ".join(parts)
    if copy:
        text += f"; {copy_reason or 'the photo is stored rotated'}, so the clip is {copy_kind}, '{copy}'"
    if plan.found:
        text += f". Found: {', '.join(plan.found)}"
    if plan.guessed:
        text += f". Guessed or left: {'; '.join(plan.guessed)}"
    return text


# A file name's trailing frame number (Blender reads a clip of such a file as an image sequence).
_FRAME_NUMBER = re.compile(r"^(.*?)(\d+)$")


def derived_name(path: str, tag: str, ext: str | None = None) -> str:
    """A file name clearly derived from the photo's: photo.jpg -> photo.<tag>.png (ext given) or photo.<tag>.jpg.
    It ends in letters, so Blender never takes it for a frame of an image sequence."""
    stem, own_ext = os.path.splitext(os.path.basename(path))
    return f"{stem}.{tag}{ext if ext is not None else own_ext}"


def starts_a_sequence(path: str) -> bool:
    """True when Blender would load the photo as a sequence of several frames: its name ends in a
    number and the file with the next number (same digits, same extension) exists beside it."""
    folder, base = os.path.split(path)
    stem, ext = os.path.splitext(base)
    m = _FRAME_NUMBER.match(stem)
    if not m:
        return False
    head, digits = m.groups()
    following = f"{head}{int(digits) + 1:0{len(digits)}d}{ext}"
    return os.path.exists(os.path.join(folder, following))


def copy_folders(photo: str, blend: str) -> list[str]:
    """Where a derived copy may be written, in order: beside the photo, then beside the .blend file
    (when it is saved)."""
    folders = [os.path.dirname(os.path.abspath(photo))]
    if blend:
        folders.append(os.path.dirname(os.path.abspath(blend)))
    return folders
