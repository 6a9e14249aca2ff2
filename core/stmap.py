"""STMaps of a lens, and the overscan frame an undistorted render needs to cover its plate.

An STMap is an image whose every pixel holds where to sample a source image: red = u / source
width, green = v / source height, u and v in pixels from the source's bottom-left corner, pixel
centres at +0.5 (the identity map has red = (i + 0.5) / width at column i), rows from the bottom
as Blender stores images (the convention of Nuke's STMap, SynthEyes and Flame).

Two frames share the lens's optical axis, focal length in pixels and pixel aspect:

- the plate: the footage as the lens made it (distorted), plate_size pixels, the principal point
  and the lens (a core.Distortion, libmv's formulas) in its core pixels (y down from the top-left);
- the undistorted frame (`Frame`): the ideal pinhole seeing the same rays, of `Frame.size`; a
  plate's pinhole pixel p is at p + Frame.offset there (whole pixels, so the two grids coincide).
  Without overscan it is the plate's own frame (offset 0).

UNDISTORT is sized as the undistorted frame and samples the plate: each of its pixels holds where
the lens puts that ray on the plate. REDISTORT is sized as the plate and samples the undistorted
frame (an overscan render): each of its pixels holds where the pinhole puts the ray the lens bent
there. A pixel with no ray (beyond the radius at which the lens's map folds) holds NO_RAY in both
channels: outside the source, which every STMap reader samples as empty.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DIRECTIONS = ("UNDISTORT", "REDISTORT")
NO_RAY = -1.0  # a map value outside [0, 1]: the source is not sampled there
_ROWS_PER_BLOCK = 65536  # points per block: the temporaries stay in cache-sized arrays


@dataclass(frozen=True)
class Frame:
    """The undistorted frame: size (w, h) in pixels, and offset (ox, oy), whole pixels: where the
    plate's pixel (0, 0) corner lies in it (core pixels, y down)."""

    size: tuple
    offset: tuple = (0, 0)

    def __post_init__(self):
        w, h = (int(v) for v in self.size)
        if w <= 0 or h <= 0:
            raise ValueError(f"a frame needs a positive size in pixels, got {self.size!r}")
        object.__setattr__(self, "size", (w, h))
        object.__setattr__(self, "offset", tuple(int(v) for v in self.offset))

    def principal_point(self, plate_principal_point) -> tuple:
        """The plate's principal point in this frame."""
        return tuple(float(p) + o for p, o in zip(plate_principal_point, self.offset, strict=True))


def plate_frame(plate_size) -> Frame:
    """The undistorted frame without overscan: the plate's own."""
    return Frame(tuple(int(v) for v in plate_size))


def _check(lens, focal, aspect, plate_size):
    if not (np.isfinite(focal) and focal > 0 and np.isfinite(aspect) and aspect > 0):
        raise ValueError(f"an STMap needs a positive focal length and pixel aspect, got {focal!r} and {aspect!r}")
    w, h = plate_size
    if int(w) != w or int(h) != h or w <= 0 or h <= 0:
        raise ValueError(f"the plate's size must be whole pixels, got {plate_size!r}")
    return lens is None or lens.identity


def border(plate_size, step=1.0) -> np.ndarray:
    """(m, 2) points along the plate's edge (its outer boundary, corners included), every `step` px."""
    w, h = (float(v) for v in plate_size)
    xs = np.linspace(0.0, w, int(math.ceil(w / step)) + 1)
    ys = np.linspace(0.0, h, int(math.ceil(h / step)) + 1)
    rows = [np.column_stack([xs, np.zeros_like(xs)]), np.column_stack([xs, np.full_like(xs, h)])]
    columns = [np.column_stack([np.zeros_like(ys), ys]), np.column_stack([np.full_like(ys, w), ys])]
    return np.concatenate(rows + columns)


def overscan_frame(lens, focal, principal_point, aspect, plate_size, margin) -> Frame:
    """The undistorted frame that covers the whole plate once redistorted: the bounding box of the
    plate and of its border undistorted, grown by `margin` plate pixels on each side, on whole
    pixels of the plate's grid (the same focal length in pixels). ValueError where the lens
    cannot be inverted over the plate."""
    margin = float(margin)
    if not (np.isfinite(margin) and margin >= 0):
        raise ValueError(f"the overscan margin must be zero or more pixels, got {margin!r}")
    identity = _check(lens, focal, aspect, plate_size)
    w, h = (int(v) for v in plate_size)
    lo, hi = np.zeros(2), np.array([w, h], float)
    if not identity:
        edge = lens.undistort(border(plate_size), focal, principal_point, aspect)
        lo, hi = np.minimum(lo, edge.min(axis=0)), np.maximum(hi, edge.max(axis=0))
    left, top = (int(math.floor(v - margin + 1e-9)) for v in lo)
    right, bottom = (int(math.ceil(v + margin - 1e-9)) for v in hi)
    return Frame((right - left, bottom - top), (-left, -top))


def _centres(size, rows):
    """Core pixels (y down) of the pixel centres of map rows `rows` (counted from the bottom)."""
    w, h = size
    u = np.arange(w) + 0.5
    v = h - (rows + 0.5)  # row j from the bottom: its centre at h - (j + 0.5) from the top
    return np.column_stack([np.tile(u, len(rows)), np.repeat(v, w)])


def stmap(direction, lens, focal, principal_point, aspect, plate_size, frame=None) -> np.ndarray:
    """The (rows, columns, 2) float32 STMap (red, green; rows from the bottom) of `direction`
    (UNDISTORT or REDISTORT, the module's docstring) for a plate of plate_size through `lens`
    (a core.Distortion, or None for a pinhole) with the focal length, principal point (core pixels
    of the plate) and pixel aspect (fy / fx) given; frame: the undistorted frame (default the
    plate's)."""
    if direction not in DIRECTIONS:
        raise ValueError(f"an STMap's direction is one of {DIRECTIONS}, got {direction!r}")
    identity = _check(lens, focal, aspect, plate_size)
    frame = plate_frame(plate_size) if frame is None else frame
    plate = tuple(int(v) for v in plate_size)
    size, source = (frame.size, plate) if direction == "UNDISTORT" else (plate, frame.size)
    w, h = size
    out = np.empty((h, w, 2), np.float32)
    pp = np.asarray(principal_point, float)
    scale = focal * np.array([1.0, aspect])
    offset = np.asarray(frame.offset, float)
    reach = None if identity else lens.reach(focal, aspect)
    per = max(1, _ROWS_PER_BLOCK // w)
    for j0 in range(0, h, per):
        rows = np.arange(j0, min(h, j0 + per))
        p = _centres(size, rows)
        if direction == "UNDISTORT":
            p -= offset  # the pinhole pixel in the plate's frame
        xy = (p - pp) / scale
        if identity:
            q = xy
            ok = np.ones(len(xy), bool)
        elif direction == "UNDISTORT":
            ok = np.hypot(xy[:, 0], xy[:, 1]) < reach[0]
            q = np.full_like(xy, np.nan)
            q[ok] = lens.apply(xy[ok], focal, aspect)  # libmv's Apply*: the ray through the lens
        else:
            ok = np.ones(len(xy), bool) if lens.model == "BROWN" else np.hypot(xy[:, 0], xy[:, 1]) < reach[1]
            q = np.full_like(xy, np.nan)
            q[ok] = lens.invert(xy[ok], focal, aspect)  # libmv's Invert*: the ray the lens bent here
        q = q * scale + pp
        if direction == "REDISTORT":
            q += offset  # where the undistorted frame holds that ray
        sw, sh = source
        block = np.empty((len(q), 2))
        block[:, 0] = q[:, 0] / sw  # red = u / width, u from the left
        block[:, 1] = (sh - q[:, 1]) / sh  # green = v / height, v from the bottom
        block[~ok] = NO_RAY
        out[rows[0] : rows[-1] + 1] = block.reshape(len(rows), w, 2)
    return out


def sample_positions(stmap_, source_size) -> np.ndarray:
    """(rows, columns, 2) the source pixels (core pixels, y down) an STMap samples: its inverse
    arithmetic, for checks (NaN where it holds NO_RAY)."""
    sw, sh = source_size
    m = np.asarray(stmap_, float)
    out = np.stack([m[..., 0] * sw, sh - m[..., 1] * sh], axis=-1)
    out[(m == NO_RAY).all(axis=-1)] = np.nan
    return out


def bilinear_split(stmap_, source_size):
    """(base, weights, ray) of an STMap for a sampler that only takes the nearest pixel: base (h, w, 2)
    the STMap value of the lower-left of the four source pixels each map pixel samples between (that
    pixel's centre), weights (h, w, 2) the bilinear weights (tx, ty) towards the next column and row,
    ray (h, w) False where the map holds NO_RAY."""
    sw, sh = (int(v) for v in source_size)
    m = np.asarray(stmap_, dtype=float)
    ray = ~((m[..., 0] == NO_RAY) & (m[..., 1] == NO_RAY))
    x, y = m[..., 0] * sw - 0.5, m[..., 1] * sh - 0.5  # the sample in pixel indices: centre i at i + 0.5
    i0, j0 = np.floor(x), np.floor(y)
    base = np.stack([(i0 + 0.5) / sw, (j0 + 0.5) / sh], axis=-1)
    return base, np.stack([x - i0, y - j0], axis=-1), ray


@dataclass(frozen=True)
class Remap:
    """An STMap made ready to resample many images of one source size: the four neighbours and the
    bilinear weights of every map pixel (pixel centres at +0.5, nothing outside the source)."""

    index: np.ndarray  # (4, m) flat indices into the source, rows from the bottom
    weight: np.ndarray  # (4, m) float32, zero for a neighbour outside the source or a pixel with NO_RAY
    shape: tuple  # the map's (rows, columns)

    @classmethod
    def of(cls, stmap_, source_size) -> Remap:
        sw, sh = (int(v) for v in source_size)
        m = np.asarray(stmap_, dtype=float)
        x = m[..., 0].ravel() * sw - 0.5  # the sample in pixel indices: centre i at i + 0.5
        y = m[..., 1].ravel() * sh - 0.5
        ray = ~((m[..., 0] == NO_RAY) & (m[..., 1] == NO_RAY)).ravel()
        i0, j0 = np.floor(x), np.floor(y)
        tx, ty = x - i0, y - j0
        i0, j0 = i0.astype(np.int64), j0.astype(np.int64)
        index, weight = [], []
        for di, dj, w in ((0, 0, (1 - tx) * (1 - ty)), (1, 0, tx * (1 - ty)), (0, 1, (1 - tx) * ty), (1, 1, tx * ty)):
            i, j = i0 + di, j0 + dj
            inside = ray & (i >= 0) & (i < sw) & (j >= 0) & (j < sh)
            index.append(np.where(inside, j * sw + i, 0))
            weight.append(np.where(inside, w, 0.0))
        return cls(np.array(index), np.array(weight, dtype=np.float32), m.shape[:2])

    def __call__(self, image) -> np.ndarray:
        """The (rows, columns, channels) image resampled: image is (source rows from the bottom,
        source columns, channels)."""
        flat = np.asarray(image).reshape(-1, np.asarray(image).shape[-1])
        out = flat[self.index[0]] * self.weight[0][:, None]
        for k in (1, 2, 3):
            out += flat[self.index[k]] * self.weight[k][:, None]
        return out.reshape(*self.shape, flat.shape[-1])
