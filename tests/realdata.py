"""Readers for the real calibration data in ../shared/external and the published lens
distortion removed from the measured image points, so they fit a pinhole camera."""

import os
from pathlib import Path

import numpy as np
import pytest

# The data sets live in the team's shared folder beside the checkout (../shared/external), or
# wherever TLTC_EXTERNAL_DATA points; they are not copied into this repository.
EXTERNAL = Path(os.environ.get("TLTC_EXTERNAL_DATA", Path(__file__).resolve().parents[2] / "shared" / "external"))


def _find(name):
    if (EXTERNAL / name).exists():
        return EXTERNAL / name
    pytest.skip(f"real data {name} not found in {EXTERNAL} (set TLTC_EXTERNAL_DATA to the shared/external folder)")


def _undistort(xd, yd, radial, tangential=(0.0, 0.0), iterations=50):
    """Invert x_d = x (1 + k1 r^2 + k2 r^4) + tangential terms by fixed-point iteration."""
    k1, k2 = radial
    p1, p2 = tangential
    x, y = xd.copy(), yd.copy()
    for _ in range(iterations):
        r2 = x * x + y * y
        radial_gain = 1.0 + k1 * r2 + k2 * r2 * r2
        dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        x = (xd - dx) / radial_gain
        y = (yd - dy) / radial_gain
    return x, y


def zhang():
    """Zhang 1998: (model points (256, 3), [undistorted pixels (256, 2) per image], intrinsics,
    [(R, t) per image]) with X_cam = R X + t. Pixels are re-projected through the published
    intrinsics without skew: u = alpha x + u0, v = beta y + v0."""
    model, raw, published, poses = zhang_raw()
    alpha, gamma, beta, u0, v0, k1, k2 = (published[k] for k in ("alpha", "gamma", "beta", "u0", "v0", "k1", "k2"))
    images = []
    for uv in raw:
        yd = (uv[:, 1] - v0) / beta
        xd = (uv[:, 0] - u0 - gamma * yd) / alpha
        x, y = _undistort(xd, yd, (k1, k2))
        images.append(np.column_stack([alpha * x + u0, beta * y + v0]))
    intrinsics = dict(focal=alpha, aspect=beta / alpha, principal_point=(u0, v0))
    return model, images, intrinsics, poses


def calib1():
    """OpenCV's calib1 (Bouguet toolbox reference): (object points per view, undistorted pixels per
    view, intrinsics, [(R, t) per view]) with X_cam = R X + t."""
    objects, pixels, reference, poses, _size = calib1_raw()
    fx, fy, cx, cy, k1, k2, p1, p2 = (reference[k] for k in ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"))
    images = []
    for uv in pixels:
        x, y = _undistort((uv[:, 0] - cx) / fx, (uv[:, 1] - cy) / fy, (k1, k2), (p1, p2))
        images.append(np.column_stack([fx * x + cx, fy * y + cy]))
    intrinsics = dict(focal=fx, aspect=fy / fx, principal_point=(cx, cy))
    return objects, images, intrinsics, poses


def zhang_raw():
    """Zhang 1998 as measured: (model points (256, 3) on Z = 0, [raw pixels (256, 2) per image],
    the published intrinsics dict(alpha, gamma, beta, u0, v0, k1, k2), [(R, t) per image] with
    X_cam = R X + t), nothing undistorted."""
    d = _find("zhang1998-msr-calib")
    model = np.loadtxt(d / "Model.txt").reshape(-1, 2)
    model = np.column_stack([model, np.zeros(len(model))])
    nums = np.array((d / "calibration-result-zhang-withdistortion.txt").read_text().split(), dtype=float)
    published = dict(zip(("alpha", "gamma", "beta", "u0", "v0", "k1", "k2"), nums[:7].tolist(), strict=True))
    poses = []
    for k in range(5):
        block = nums[7 + 12 * k : 7 + 12 * (k + 1)]
        poses.append((block[:9].reshape(3, 3), block[9:12]))
    images = [np.loadtxt(d / f"data{k}.txt").reshape(-1, 2) for k in range(1, 6)]
    return model, images, published, poses


def calib1_raw():
    """calib1 as measured: (object points per view, raw pixels per view, the reference dict(fx, fy,
    cx, cy, k1, k2, p1, p2) in Bouguet's / OpenCV's convention, [(R, t) per view] with
    X_cam = R X + t, the image size (w, h))."""
    nums = (_find("opencv-calib1-bouguet") / "calib1.dat").read_text().split()
    it = iter(nums)
    take = lambda n: np.array([float(next(it)) for _ in range(n)])  # noqa: E731
    w, h, cols, rows, views, _flags, _fixed = take(7)
    n = int(cols * rows)
    views = int(views)
    objects = [take(3 * n).reshape(n, 3) for _ in range(views)]
    pixels = [take(2 * n).reshape(n, 2) for _ in range(views)]
    reference = dict(zip(("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"), take(8).tolist(), strict=True))
    rotations = [take(9).reshape(3, 3).T for _ in range(views)]  # stored transposed
    translations = [take(3) for _ in range(views)]
    return objects, pixels, reference, list(zip(rotations, translations, strict=True)), (int(w), int(h))
