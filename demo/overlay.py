"""Marks drawn onto a rendered image with numpy: target rings, projected dots, labels."""

import bpy
import numpy as np

GREEN = (0.1, 0.95, 0.2, 1.0)
RED = (1.0, 0.15, 0.1, 1.0)
WHITE = (1.0, 1.0, 1.0, 1.0)

# A 5x7 bitmap font for the few letters the labels use.
_FONT = {
    "A": ["01110", "10001", "10001", "11111", "10001", "10001", "10001"],
    "B": ["11110", "10001", "10001", "11110", "10001", "10001", "11110"],
    "D": ["11110", "10001", "10001", "10001", "10001", "10001", "11110"],
    "E": ["11111", "10000", "10000", "11110", "10000", "10000", "11111"],
    "F": ["11111", "10000", "10000", "11110", "10000", "10000", "10000"],
    "L": ["10000", "10000", "10000", "10000", "10000", "10000", "11111"],
    "O": ["01110", "10001", "10001", "10001", "10001", "10001", "01110"],
    "R": ["11110", "10001", "10001", "11110", "10100", "10010", "10001"],
    "S": ["01111", "10000", "10000", "01110", "00001", "00001", "11110"],
    "V": ["10001", "10001", "10001", "10001", "10001", "01010", "00100"],
    " ": ["00000"] * 7,
}


def _disc(img, cx, cy, radius, colour, inner=-1.0):
    h, w = img.shape[:2]
    x0, x1 = max(int(cx - radius - 1), 0), min(int(cx + radius + 2), w)
    y0, y1 = max(int(cy - radius - 1), 0), min(int(cy + radius + 2), h)
    if x0 >= x1 or y0 >= y1:
        return
    yy, xx = np.mgrid[y0:y1, x0:x1]
    d = np.hypot(xx + 0.5 - cx, yy + 0.5 - cy)
    img[y0:y1, x0:x1][(d <= radius) & (d >= inner)] = colour


def _line(img, a, b, colour):
    n = int(max(abs(b[0] - a[0]), abs(b[1] - a[1]))) + 1
    for t in np.linspace(0.0, 1.0, min(n, 4000)):
        x, y = a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])
        if 0 <= x < img.shape[1] and 0 <= y < img.shape[0]:
            img[int(y), int(x)] = colour


def _text(img, x, y, text, scale=4, colour=WHITE):
    for k, ch in enumerate(text):
        for row, bits in enumerate(_FONT.get(ch, _FONT[" "])):
            for col, bit in enumerate(bits):
                if bit == "1":
                    px, py = x + (k * 6 + col) * scale, y + row * scale
                    img[py : py + scale, px : px + scale] = colour


def annotate(image, targets, projected, label):
    """A copy of image (rows top first) with a line from each projection to its target, the
    target as a green ring and the projection as a red dot."""
    img = image.copy()
    for t, p in zip(targets, projected, strict=False):
        _line(img, p, t, WHITE)
    for t, p in zip(targets, projected, strict=False):
        _disc(img, t[0], t[1], 9.0, GREEN, inner=6.0)
        _disc(img, p[0], p[1], 4.0, RED)
    img[8:48, 8 : 8 + 6 * 4 * len(label) + 16] = (0.0, 0.0, 0.0, 1.0)
    _text(img, 16, 14, label)
    return img


def save_png(rgba, path):
    """Write rows-top-first float RGBA to a PNG through Blender's image API."""
    h, w = rgba.shape[:2]
    img = bpy.data.images.new("tltc-demo", w, h, alpha=True)
    img.pixels.foreach_set(np.ascontiguousarray(rgba[::-1], dtype=np.float32).ravel())
    img.filepath_raw = str(path)
    img.file_format = "PNG"
    img.save()
    bpy.data.images.remove(img)
