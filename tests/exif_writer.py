"""Test helper: an EXIF APP1 segment assembled byte by byte, put into a JPEG's bytes.

The add-on reads metadata with ExifRead and never parses EXIF itself; the tests write it here so the
values read back are known. Little-endian TIFF structure (TIFF 6.0 section 2, EXIF 2.3 section 4.6):
IFD0 with Make, Model, Orientation and the pointer to the Exif IFD, which holds FocalLength and
FocalLengthIn35mmFilm."""

import struct
from fractions import Fraction

import numpy as np

ASCII, SHORT, LONG, RATIONAL = 2, 3, 4, 5
_SIZES = {ASCII: 1, SHORT: 2, LONG: 4, RATIONAL: 8}


def _value_bytes(kind, value):
    if kind == ASCII:
        data = value.encode("ascii") + b"\x00"
        return len(data), data
    if kind == SHORT:
        return 1, struct.pack("<H", value)
    if kind == LONG:
        return 1, struct.pack("<I", value)
    f = Fraction(value).limit_denominator(100000)
    return 1, struct.pack("<II", f.numerator, f.denominator)


def _ifd(entries, start):
    """An IFD at TIFF offset `start`: (tag, type, value) entries, values over 4 bytes after it."""
    entries = sorted(entries)
    data_at = start + 2 + 12 * len(entries) + 4
    head, data = [struct.pack("<H", len(entries))], b""
    for tag, kind, value in entries:
        count, raw = _value_bytes(kind, value)
        if len(raw) <= 4:
            head.append(struct.pack("<HHI", tag, kind, count) + raw.ljust(4, b"\x00"))
        else:
            head.append(struct.pack("<HHII", tag, kind, count, data_at + len(data)))
            data += raw + (b"\x00" if len(raw) % 2 else b"")
    head.append(struct.pack("<I", 0))  # no next IFD
    return b"".join(head) + data


def exif_app1(orientation=None, focal=None, focal35=None, make=None, model=None) -> bytes:
    """The APP1 segment (marker and length included) holding the given tags (None: left out)."""
    ifd0 = []
    if make is not None:
        ifd0.append((0x010F, ASCII, make))
    if model is not None:
        ifd0.append((0x0110, ASCII, model))
    if orientation is not None:
        ifd0.append((0x0112, SHORT, orientation))
    exif = []
    if focal is not None:
        exif.append((0x920A, RATIONAL, focal))
    if focal35 is not None:
        exif.append((0xA405, SHORT, focal35))
    # IFD0's size does not depend on the pointer's value: lay it out once to find where the Exif IFD goes.
    pointer = [(0x8769, LONG, 0)] if exif else []
    first = _ifd(ifd0 + pointer, 8)
    if exif:
        first = _ifd(ifd0 + [(0x8769, LONG, 8 + len(first))], 8)
        tiff_body = first + _ifd(exif, 8 + len(first))
    else:
        tiff_body = first
    tiff = b"II*\x00" + struct.pack("<I", 8) + tiff_body
    payload = b"Exif\x00\x00" + tiff
    return b"\xff\xe1" + struct.pack(">H", len(payload) + 2) + payload


def with_exif(jpeg: bytes, **tags) -> bytes:
    """The JPEG with an EXIF APP1 segment of `tags` put right after its SOI marker."""
    assert jpeg[:2] == b"\xff\xd8", "not a JPEG"
    return jpeg[:2] + exif_app1(**tags) + jpeg[2:]


# A JPEG's markers without any image (SOI, EOI): enough for metadata, nothing for a decoder.
HEADERS_ONLY = b"\xff\xd8\xff\xd9"


def stored_from_upright(U, orientation):
    """The pixels a camera stores for the upright picture U under an EXIF orientation, from the
    tag's definition (where the stored 0th row and 0th column are in the visual image), index by index."""
    H, W = U.shape[:2]
    if orientation in (1, 2, 3, 4):
        S = np.empty_like(U)
        for i in range(H):
            for j in range(W):
                r = i if orientation in (1, 2) else H - 1 - i  # 0th row is the top (1, 2) or the bottom (3, 4)
                c = j if orientation in (1, 4) else W - 1 - j  # 0th column is the left (1, 4) or the right (2, 3)
                S[i, j] = U[r, c]
        return S
    S = np.empty((W, H) + U.shape[2:], U.dtype)
    for i in range(W):
        for j in range(H):
            c = i if orientation in (5, 8) else W - 1 - i  # 0th row is the left (5, 8) or the right (6, 7) side
            r = j if orientation in (5, 6) else H - 1 - j  # 0th column is the top (5, 6) or the bottom (7, 8)
            S[i, j] = U[r, c]
    return S
