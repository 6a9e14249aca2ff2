"""core.Distortion: Blender's four lens models (libmv's formulas), inverses, domains, derivatives."""

import numpy as np
import pytest

import core
from core.distortion import MODELS, Distortion

W, H = 1920, 1080
FOCAL = 1500.0
PP = (1010.0, 520.0)  # off centre

# Strong but invertible lenses: 40-150 px of displacement at the corners.
LENSES = [
    Distortion("POLYNOMIAL", (-0.2, 0.05, -0.01)),
    Distortion("DIVISION", (-0.1, 0.02)),
    Distortion("NUKE", (0.05, 0.01), (W, H)),
    Distortion("BROWN", (-0.2, 0.05, 0.01, -0.002, 0.003, -0.002)),
]
IDS = [d.model for d in LENSES]


def image_points(rng, m=2000, size=(W, H)):
    return rng.uniform((0.0, 0.0), size, (m, 2))


def test_models_and_their_coefficient_names_are_blenders():
    assert MODELS == {"POLYNOMIAL": ("k1", "k2", "k3"), "DIVISION": ("k1", "k2"), "NUKE": ("k1", "k2"),
                      "BROWN": ("k1", "k2", "k3", "k4", "p1", "p2")}  # fmt: skip
    assert core.Distortion is Distortion and core.MODELS is MODELS
    d = Distortion("BROWN", (0,) * 6)
    assert d.names == MODELS["BROWN"] and d.identity
    moved = d.with_values({"k1": -0.1, "p2": 0.01})
    assert moved.coefficients == (-0.1, 0.0, 0.0, 0.0, 0.0, 0.01) and not moved.identity
    assert d.coefficients == (0.0,) * 6  # frozen: with_values copies


@pytest.mark.parametrize("lens", LENSES, ids=IDS)
@pytest.mark.parametrize("aspect", [1.0, 1.25])
def test_undistort_and_distort_are_exact_inverses(rng, lens, aspect):
    seen = image_points(rng)
    ideal = lens.undistort(seen, FOCAL, PP, aspect)
    assert np.abs(ideal - seen).max() > 20.0  # the lens does move points
    assert np.abs(lens.distort(ideal, FOCAL, PP, aspect) - seen).max() < 1e-9
    ideal = image_points(rng)
    assert np.abs(lens.undistort(lens.distort(ideal, FOCAL, PP, aspect), FOCAL, PP, aspect) - ideal).max() < 1e-9
    # the normalised pair agrees with the pixel pair, focal per point included
    xy = (ideal - PP) / (FOCAL * np.array([1.0, aspect]))
    f = np.full(len(xy), FOCAL)
    assert np.allclose(lens.invert(lens.apply(xy, f, aspect), f, aspect), xy, rtol=0, atol=1e-13)


@pytest.mark.parametrize("model", list(MODELS))
def test_every_model_is_the_identity_at_zero(rng, model):
    lens = Distortion(model, (0.0,) * len(MODELS[model]), (W, H))
    assert lens.identity
    p = image_points(rng, 50)
    assert np.array_equal(lens.distort(p, FOCAL, PP), p) or np.allclose(lens.distort(p, FOCAL, PP), p, atol=1e-12)
    assert np.allclose(lens.undistort(p, FOCAL, PP), p, rtol=0, atol=1e-12)
    xy = rng.uniform(-0.6, 0.6, (20, 2))
    xd, J, Dk, Df = lens.apply_derivatives(xy, FOCAL)
    assert np.allclose(xd, xy) and np.allclose(J, np.eye(2)) and np.allclose(Df, 0.0)
    assert Dk.shape == (20, 2, len(MODELS[model]))


def test_formulas_are_libmvs():
    """Each model against its formula written out from libmv's distortion_models.h, in Blender's y-up frame."""
    x, y = 0.31, 0.22  # core normalised: y down; Blender's normalised y is -y
    yb = -y
    r2 = x * x + yb * yb
    k1, k2, k3, k4, p1, p2 = -0.2, 0.05, 0.01, -0.002, 0.003, -0.002
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    got = Distortion("POLYNOMIAL", (k1, k2, k3)).apply([[x, y]], FOCAL)[0]
    assert np.allclose(got, (x * radial, -(yb * radial)), rtol=0, atol=1e-15)
    den = 1 + k1 * r2 + k2 * r2**2
    got = Distortion("DIVISION", (k1, k2)).apply([[x, y]], FOCAL)[0]
    assert np.allclose(got, (x / den, -(yb / den)), rtol=0, atol=1e-15)
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3 + k4 * r2**4
    xd = x * radial + p1 * (r2 + 2 * x * x) + p2 * 2 * x * yb
    ydb = yb * radial + p2 * (r2 + 2 * yb * yb) + p1 * 2 * x * yb
    got = Distortion("BROWN", (k1, k2, k3, k4, p1, p2)).apply([[x, y]], FOCAL)[0]
    assert np.allclose(got, (xd, -ydb), rtol=0, atol=1e-15)
    # BROWN's tangential terms do not commute with the flip: applied literally in y-down they differ
    literal_yd = y * radial + p2 * (r2 + 2 * y * y) + p1 * 2 * x * y
    assert abs(FOCAL * (got[1] - literal_yd)) > 1.0


@pytest.mark.parametrize("size", [(W, H), (H, W), (1000, 1000)])
@pytest.mark.parametrize("aspect", [1.0, 0.8])
def test_nuke_normalises_by_half_the_larger_side(size, aspect):
    """libmv's InvertNukeDistortionModel in pixels: distorted pixel offsets over H = max(w, int(h / a)) / 2,
    with Blender's y scaled by 1 / a (the height too), divided by 1 + k1 rd^2 + k2 rd^4."""
    k1, k2 = 0.08, -0.01
    lens = Distortion("NUKE", (k1, k2), size)
    seen = np.array([[100.0, 80.0], [size[0] - 30.0, size[1] - 200.0], [PP[0] + 3.0, PP[1] - 7.0]])
    half = max(size[0], int(size[1] / aspect)) / 2
    off = (seen - PP) / np.array([1.0, aspect])  # Blender's scaled y
    rd2 = (off**2).sum(axis=1) / half**2
    want = off / (1 + k1 * rd2 + k2 * rd2**2)[:, None] * np.array([1.0, aspect]) + PP
    assert np.allclose(lens.undistort(seen, FOCAL, PP, aspect), want, rtol=0, atol=1e-9)
    # and the normalised map moves with the focal length: the same pixels, another focal
    assert np.allclose(lens.undistort(seen, 2 * FOCAL, PP, aspect), want, rtol=0, atol=1e-9)


def test_brown_matches_opencv_with_blenders_y_flip(rng):
    """OpenCV's model (y down) is BROWN with k4 = 0 and its p1, p2 = (-p2, p1) of Blender's y-up ones."""
    cv2 = pytest.importorskip("cv2")
    k1, k2, k3, p1, p2 = -0.2, 0.05, 0.01, 0.003, -0.002
    lens = Distortion("BROWN", (k1, k2, k3, 0.0, p1, p2))
    xyz = np.column_stack([rng.uniform(-0.6, 0.6, (200, 2)), np.ones(200)])
    K = np.array([[FOCAL, 0, PP[0]], [0, FOCAL, PP[1]], [0, 0, 1.0]])
    cv_pixels, _ = cv2.projectPoints(xyz, np.zeros(3), np.zeros(3), K, np.array([k1, k2, -p2, p1, k3]))
    ours = lens.distort(xyz[:, :2] * FOCAL + PP, FOCAL, PP)
    assert np.abs(ours - cv_pixels.reshape(-1, 2)).max() < 1e-8


def finite_difference_check(lens, xy, focal, aspect):
    xd, J, Dk, Df = lens.apply_derivatives(xy, focal, aspect)
    assert np.allclose(xd, lens.apply(xy, focal, aspect), rtol=0, atol=1e-15)
    h = 1e-6
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        num = (lens.apply(xy + e, focal, aspect) - lens.apply(xy - e, focal, aspect)) / (2 * h)
        assert np.allclose(J[:, :, j], num, rtol=0, atol=1e-7), (lens.model, "xy", j)
    for i, name in enumerate(lens.names):
        c = np.array(lens.coefficients)
        c[i] += h
        plus = Distortion(lens.model, c, lens.image_size).apply(xy, focal, aspect)
        c[i] -= 2 * h
        minus = Distortion(lens.model, c, lens.image_size).apply(xy, focal, aspect)
        assert np.allclose(Dk[:, :, i], (plus - minus) / (2 * h), rtol=0, atol=1e-7), (lens.model, name)
    df = 1e-3
    num = (lens.apply(xy, focal + df, aspect) - lens.apply(xy, focal - df, aspect)) / (2 * df)
    assert np.allclose(Df, num, rtol=0, atol=1e-10), (lens.model, "focal")
    return Df


@pytest.mark.parametrize("lens", LENSES, ids=IDS)
@pytest.mark.parametrize("aspect", [1.0, 1.25])
def test_apply_derivatives_match_finite_differences(rng, lens, aspect):
    xy = rng.uniform(-0.6, 0.6, (40, 2))
    focal = rng.uniform(1200.0, 1800.0, 40)  # one focal per point, as the solver passes them
    Df = finite_difference_check(lens, xy, focal, aspect)
    if lens.model == "NUKE":
        assert np.abs(Df).max() > 1e-6  # NUKE's normalisation is by image size: it moves with focal
    else:
        assert np.all(Df == 0.0)
    finite_difference_check(lens, xy, FOCAL, aspect)  # and one focal for all


@pytest.mark.parametrize(
    "lens, why",
    [
        (Distortion("POLYNOMIAL", (-0.5, 0.0, 0.0), (W, H)), "folds"),  # g'(r) = 0 at r = 0.82 < corner 1.03
        (Distortion("DIVISION", (0.8, 0.0), (W, H)), "folds"),
        (Distortion("NUKE", (1.0, 0.0), (W, H)), "folds"),  # folds at rd = 1 < corner 1.15
        (Distortion("NUKE", (-1.0, 0.0), (W, H)), "folds"),  # a pole at rd = 1
        (Distortion("BROWN", (-0.5, 0.0, 0.0, 0.0, 0.001, 0.0), (W, H)), "folds"),
    ],
    ids=["POLYNOMIAL", "DIVISION", "NUKE-fold", "NUKE-pole", "BROWN"],
)
def test_a_map_folding_inside_the_image_raises(lens, why):
    focal = 1000.0
    for f in (lens.undistort, lens.distort):
        with pytest.raises(ValueError, match=lens.model) as err:
            f([[960.0, 540.0]], focal, (960.0, 540.0))  # even for the image centre: the image's corners fold
        assert why in str(err.value)


def test_points_beyond_the_fold_raise_without_an_image_size():
    lens = Distortion("POLYNOMIAL", (-0.5, 0.0, 0.0))  # g'(r) = 0 at r = sqrt(2/3); g there 0.544
    assert lens.undistort([[500.0, 0.0]], 1000.0, (0.0, 0.0))[0, 0] < 1000.0
    with pytest.raises(ValueError, match="POLYNOMIAL"):
        lens.undistort([[600.0, 0.0]], 1000.0, (0.0, 0.0))  # rd = 0.6: no undistorted radius reaches it
    with pytest.raises(ValueError, match="POLYNOMIAL"):
        lens.distort([[900.0, 0.0]], 1000.0, (0.0, 0.0))  # r = 0.9 lies beyond the fold
    brown = Distortion("BROWN", (-0.5, 0.0, 0.0, 0.0, 0.0, 0.01))
    with pytest.raises(ValueError, match="BROWN"):
        brown.undistort([[600.0, 300.0]], 1000.0, (0.0, 0.0))


@pytest.mark.parametrize(
    "args",
    [("FISHEYE", (0.1,)), ("POLYNOMIAL", (0.1, 0.2)), ("DIVISION", (np.nan, 0.0)), ("NUKE", (0.1, 0.0))],
)
def test_bad_construction_raises(args):
    with pytest.raises(ValueError):
        Distortion(*args)
    with pytest.raises(ValueError, match="no coefficient"):
        Distortion("DIVISION", (0.0, 0.0)).with_values({"k3": 1.0})


@pytest.mark.parametrize("lens", LENSES, ids=IDS)
def test_derivatives_without_the_coefficients_are_the_same_numbers(rng, lens):
    # A solve that holds the lens asks for no coefficient columns: the point, its derivative in xy and in
    # the focal length are the same bits, and the apply the cost alone takes gives the same point.
    xy = rng.uniform(-0.6, 0.6, (30, 2))
    full = lens.derivatives(xy, FOCAL, 1.1)
    held = lens.derivatives(xy, FOCAL, 1.1, coefficients=False)
    assert held[2] is None and full[2] is not None
    for a, b in ((full[0], held[0]), (full[1], held[1]), (lens.apply(xy, FOCAL, 1.1), held[0])):
        assert np.array_equal(a, b), lens.model
    assert (full[3] is None) == (held[3] is None) and (full[3] is None or np.array_equal(full[3], held[3]))
