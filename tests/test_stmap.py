"""core.stmap: STMaps of Blender's four lens models against core.Distortion's formulas, in the common
convention (red = u / W, green = v / H, pixel centres at +0.5, rows from the bottom), written out
here again independently; the round trip; the overscan frame."""

import numpy as np
import pytest

from core import stmap
from core.distortion import Distortion

W, H = 480, 270
FOCAL = 380.0
PP = (251.0, 131.0)  # core pixels, off centre

LENSES = [
    Distortion("POLYNOMIAL", (-0.2, 0.05, -0.01)),
    Distortion("DIVISION", (-0.1, 0.02)),
    Distortion("NUKE", (0.05, 0.01), (W, H)),
    Distortion("BROWN", (-0.2, 0.05, 0.01, -0.002, 0.003, -0.002)),
    Distortion("POLYNOMIAL", (0.12, 0.0, 0.0)),  # pincushion: the undistorted plate is inside the plate
]
IDS = ["POLYNOMIAL", "DIVISION", "NUKE", "BROWN", "PINCUSHION"]
ASPECTS = [1.0, 1.25]


def centres_of(size, i, j):
    """Core pixels (y down) of map pixels at column i, row j from the bottom."""
    return np.column_stack([i + 0.5, size[1] - (j + 0.5)])


def map_pixels(rng, size, m=4000):
    return rng.integers(0, size[0], m), rng.integers(0, size[1], m)


def test_the_identity_map_is_the_convention():
    m = stmap.stmap("UNDISTORT", None, FOCAL, PP, 1.0, (W, H))
    assert m.shape == (H, W, 2) and m.dtype == np.float32
    i, j = np.meshgrid(np.arange(W), np.arange(H))
    assert np.allclose(m[..., 0], (i + 0.5) / W, rtol=0, atol=1e-7)  # red = (i + 0.5) / width at column i
    assert np.allclose(m[..., 1], (j + 0.5) / H, rtol=0, atol=1e-7)  # rows from the bottom
    assert np.array_equal(stmap.stmap("REDISTORT", Distortion("BROWN", (0.0,) * 6), FOCAL, PP, 1.3, (W, H)), m)


@pytest.mark.parametrize("aspect", ASPECTS)
@pytest.mark.parametrize("lens", LENSES, ids=IDS)
def test_undistort_holds_where_the_lens_puts_each_ray_on_the_plate(rng, lens, aspect):
    frame = stmap.overscan_frame(lens, FOCAL, PP, aspect, (W, H), 8)
    m = stmap.stmap("UNDISTORT", lens, FOCAL, PP, aspect, (W, H), frame)
    assert m.shape == (frame.size[1], frame.size[0], 2)
    i, j = map_pixels(rng, frame.size)
    pinhole = centres_of(frame.size, i, j) - np.array(frame.offset)  # in the plate's pixels
    seen = lens.distort(pinhole, FOCAL, PP, aspect)
    red, green = m[j, i, 0].astype(float), m[j, i, 1].astype(float)
    assert np.abs(red * W - seen[:, 0]).max() < 0.01
    assert np.abs((1.0 - green) * H - seen[:, 1]).max() < 0.01
    # the plate's own pixels are all sampled from inside the plate where the lens moves them inwards
    assert np.isfinite(m).all()


@pytest.mark.parametrize("aspect", ASPECTS)
@pytest.mark.parametrize("lens", LENSES, ids=IDS)
def test_redistort_holds_where_the_pinhole_puts_each_ray_of_the_plate(rng, lens, aspect):
    frame = stmap.overscan_frame(lens, FOCAL, PP, aspect, (W, H), 8)
    m = stmap.stmap("REDISTORT", lens, FOCAL, PP, aspect, (W, H), frame)
    assert m.shape == (H, W, 2)
    i, j = map_pixels(rng, (W, H))
    ideal = lens.undistort(centres_of((W, H), i, j), FOCAL, PP, aspect) + np.array(frame.offset)
    fw, fh = frame.size
    red, green = m[j, i, 0].astype(float), m[j, i, 1].astype(float)
    assert np.abs(red * fw - ideal[:, 0]).max() < 0.01
    assert np.abs((1.0 - green) * fh - ideal[:, 1]).max() < 0.01
    # every plate pixel samples inside the overscan frame, at least the margin from its edge
    u, v = m[..., 0] * fw, m[..., 1] * fh
    assert min(u.min(), v.min()) > 8.0 - 1e-3 and u.max() < fw - 8.0 + 1e-3 and v.max() < fh - 8.0 + 1e-3


def bilinear(image, x, y):
    """image (rows from the bottom, channels last) at continuous (x, y) from the bottom-left, pixel
    centres at +0.5: the sample every STMap reader takes."""
    h, w = image.shape[:2]
    fx, fy = x - 0.5, y - 0.5
    i0, j0 = np.floor(fx).astype(int), np.floor(fy).astype(int)
    tx, ty = (fx - i0)[:, None], (fy - j0)[:, None]
    i0, j0 = np.clip(i0, 0, w - 2), np.clip(j0, 0, h - 2)
    a, b = image[j0, i0].astype(float), image[j0, i0 + 1].astype(float)
    c, d = image[j0 + 1, i0].astype(float), image[j0 + 1, i0 + 1].astype(float)
    return (a * (1 - tx) + b * tx) * (1 - ty) + (c * (1 - tx) + d * tx) * ty


@pytest.mark.parametrize("aspect", ASPECTS)
@pytest.mark.parametrize("lens", LENSES, ids=IDS)
def test_undistort_then_redistort_returns_every_pixel(lens, aspect):
    frame = stmap.overscan_frame(lens, FOCAL, PP, aspect, (W, H), 8)
    und = stmap.stmap("UNDISTORT", lens, FOCAL, PP, aspect, (W, H), frame)
    red = stmap.stmap("REDISTORT", lens, FOCAL, PP, aspect, (W, H), frame)
    fw, fh = frame.size
    j, i = np.mgrid[0:H, 0:W]
    there = red.reshape(-1, 2).astype(float)
    back = bilinear(und, there[:, 0] * fw, there[:, 1] * fh)  # the plate pixel the overscan pixel sampled
    err = np.hypot(back[:, 0] * W - (i.ravel() + 0.5), back[:, 1] * H - (j.ravel() + 0.5))
    assert err.max() < 0.02


@pytest.mark.parametrize("aspect", ASPECTS)
@pytest.mark.parametrize("lens", LENSES, ids=IDS)
def test_the_overscan_frame_is_the_undistorted_border_plus_the_margin(lens, aspect):
    frame = stmap.overscan_frame(lens, FOCAL, PP, aspect, (W, H), 8)
    edge = lens.undistort(stmap.border((W, H), 0.25), FOCAL, PP, aspect) + np.array(frame.offset)
    lo = np.minimum(edge.min(axis=0), frame.offset)
    hi = np.maximum(edge.max(axis=0), np.array(frame.offset) + (W, H))
    assert (lo >= 8.0 - 1e-6).all() and (hi <= np.array(frame.size) - 8.0 + 1e-6).all()
    assert (lo < 9.0).all() and (hi > np.array(frame.size) - 9.0).all()  # no more than the whole pixel it rounds to
    assert stmap.overscan_frame(lens, FOCAL, PP, aspect, (W, H), 0).size[0] == frame.size[0] - 16


def test_a_zero_margin_pinhole_is_the_plate():
    assert stmap.overscan_frame(None, FOCAL, PP, 1.0, (W, H), 0) == stmap.Frame((W, H), (0, 0))
    assert stmap.overscan_frame(None, FOCAL, PP, 1.0, (W, H), 3) == stmap.Frame((W + 6, H + 6), (3, 3))


def test_pixels_with_no_ray_hold_no_ray_and_never_nan():
    lens = Distortion("POLYNOMIAL", (-0.35, 0.0, 0.0))  # folds at r = 0.976, beyond the plate's corner (0.78)
    frame = stmap.Frame((W + 400, H + 400), (200, 200))  # its corners beyond the fold
    m = stmap.stmap("UNDISTORT", lens, FOCAL, PP, 1.0, (W, H), frame)
    assert np.isfinite(m).all()
    none = (m == stmap.NO_RAY).all(axis=-1)
    assert none[0, 0] and none[-1, -1] and not none[frame.size[1] // 2, frame.size[0] // 2]
    assert np.isnan(stmap.sample_positions(m, (W, H))[0, 0]).all()


def test_bad_input_is_refused_with_a_sentence():
    with pytest.raises(ValueError, match="direction"):
        stmap.stmap("SIDEWAYS", None, FOCAL, PP, 1.0, (W, H))
    with pytest.raises(ValueError, match="margin"):
        stmap.overscan_frame(None, FOCAL, PP, 1.0, (W, H), -1)
    with pytest.raises(ValueError, match="focal"):
        stmap.stmap("UNDISTORT", None, float("nan"), PP, 1.0, (W, H))


def test_remap_is_a_bilinear_sample_with_pixel_centres_and_nothing_outside():
    rng = np.random.default_rng(5)
    src = rng.uniform(0, 1, (9, 13, 3)).astype(np.float32)  # rows from the bottom
    sw, sh = 13, 9
    # sample at a pixel centre, between four centres, outside, and NO_RAY
    uv = np.array([[[(4 + 0.5) / sw, (2 + 0.5) / sh], [(4 + 0.75) / sw, (2 + 0.25) / sh],
                    [-0.2, 0.5], [stmap.NO_RAY, stmap.NO_RAY]]], np.float32)  # fmt: skip
    out = stmap.Remap.of(uv, (sw, sh))(src)
    assert out.shape == (1, 4, 3)
    assert np.allclose(out[0, 0], src[2, 4], atol=1e-6)
    want = 0.75 * (0.75 * src[2, 4] + 0.25 * src[2, 5]) + 0.25 * (0.75 * src[1, 4] + 0.25 * src[1, 5])
    assert np.allclose(out[0, 1], want, atol=1e-6)
    assert np.all(out[0, 2] == 0) and np.all(out[0, 3] == 0)


def test_the_bilinear_split_is_the_lower_left_neighbour_and_its_weights():
    uv = np.array([[[(4 + 0.75) / 13, (2 + 0.25) / 9], [stmap.NO_RAY, stmap.NO_RAY]]])
    base, weights, ray = stmap.bilinear_split(uv, (13, 9))
    assert np.allclose(base[0, 0], [(4 + 0.5) / 13, (1 + 0.5) / 9]) and np.allclose(weights[0, 0], [0.25, 0.75])
    assert ray.tolist() == [[True, False]]
