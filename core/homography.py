"""The camera of a plane from four of its points, batched over samples: the plane-to-image homography
of the four (the DLT with Hartley's normalization, calibration notes "Data Normalization"), and
from it the pose, with the focal length known or from the orthogonality of H's first two columns
(calibration notes, "Calibration with Planar Object", eq. 11-12: h1^T w h2 = 0 and h1^T w h1 =
h2^T w h2 with w = K^-T K^-1 = diag(1/f^2, 1/f^2, 1), two linear equations in 1/f^2).

Plane coordinates (a, b) are the points in the plane's own frame, image points are centred on the
principal point with square pixels.
"""

from __future__ import annotations

import numpy as np

from .gufuncs import det as _det
from .gufuncs import solve as _solve

FACE_ON = 1e4  # a focal length this many image sizes long: the plane is seen face-on


def homographies(plane, image) -> tuple:
    """H (B, 3, 3) with image ~ H (a, b, 1) for four plane points (B, 4, 2) and their image points
    (B, 4, 2), h33 = 1 in normalized coordinates; and valid (B,) (False where three of the four are
    on one line, in the plane or in the image)."""
    a = np.asarray(plane, dtype=float)
    x = np.asarray(image, dtype=float)
    with np.errstate(all="ignore"):
        Na, an = _normalized(a)
        Nx, xn = _normalized(x)
        B = len(a)
        # x' (h31 a + h32 b + 1) = h11 a + h12 b + h13, y' likewise: 8 equations in the other 8 entries
        A = np.zeros((B, 8, 8))
        u, v = an[:, :, 0], an[:, :, 1]
        X, Y = xn[:, :, 0], xn[:, :, 1]
        A[:, 0::2, 0], A[:, 0::2, 1], A[:, 0::2, 2] = u, v, 1.0
        A[:, 1::2, 3], A[:, 1::2, 4], A[:, 1::2, 5] = u, v, 1.0
        A[:, 0::2, 6], A[:, 0::2, 7] = -X * u, -X * v
        A[:, 1::2, 6], A[:, 1::2, 7] = -Y * u, -Y * v
        rhs = np.stack([X, Y], axis=2).reshape(B, 8)
        h = _solve(A, rhs)  # NaN where singular
        Hn = np.concatenate([h, np.ones((B, 1))], axis=1).reshape(B, 3, 3)
        H = _inverse_similarity(Nx) @ Hn @ Na
        # three of the four on one line leave the system singular (its entries are of order 1 here)
        valid = np.isfinite(H).all(axis=(1, 2)) & (np.abs(_det(A)) > 1e-10)
    return np.where(valid[:, None, None], H, np.eye(3)), valid


def plane_poses(H, focal=None, extent=1.0) -> tuple:
    """(f (B,), R_p (B, 3, 3), t (B, 3), valid (B,)) with K^-1 H = s [r1 r2 t], K = diag(f, f, 1), R_p
    = [r1 r2 r1 x r2] the rotation from the plane's frame to the camera's and the plane's origin at
    t, in front. focal: known (B,) or a number; None: from eq. 12, invalid where no positive 1/f^2
    fits or the focal comes out above FACE_ON times `extent` (the image's size in pixels): the plane
    is seen face-on, which leaves it undetermined (as core.initialize decides)."""
    H = np.asarray(H, dtype=float)
    h1, h2 = H[:, :, 0], H[:, :, 1]
    with np.errstate(all="ignore"):
        if focal is None:
            # a z + b = 0 (z = 1/f^2) from r1 . r2 = 0 and |r1| = |r2| (eq. 12), least squares
            a0 = h1[:, 0] * h2[:, 0] + h1[:, 1] * h2[:, 1]
            a1 = h1[:, 0] ** 2 + h1[:, 1] ** 2 - h2[:, 0] ** 2 - h2[:, 1] ** 2
            b0 = h1[:, 2] * h2[:, 2]
            b1 = h1[:, 2] ** 2 - h2[:, 2] ** 2
            z = -(a0 * b0 + a1 * b1) / (a0 * a0 + a1 * a1)
            f = np.where(z > 1.0 / (FACE_ON * extent) ** 2, 1.0 / np.sqrt(z), np.nan)
        else:
            f = np.broadcast_to(np.asarray(focal, dtype=float), (len(H),))
        Bm = H / np.stack([f, f, np.ones_like(f)], axis=1)[:, :, None]  # K^-1 H
        b1, b2, b3 = Bm[:, :, 0], Bm[:, :, 1], Bm[:, :, 2]
        s = 2.0 / (np.linalg.norm(b1, axis=1) + np.linalg.norm(b2, axis=1))
        s = np.where(b3[:, 2] * s < 0.0, -s, s)  # the plane's origin in front
        r1, r2, t = b1 * s[:, None], b2 * s[:, None], b3 * s[:, None]
        # the nearest orthonormal pair (the polar factor of [r1 r2]): about their bisectors
        r1 = r1 / np.linalg.norm(r1, axis=1, keepdims=True)
        r2 = r2 / np.linalg.norm(r2, axis=1, keepdims=True)
        plus, minus = r1 + r2, r1 - r2
        plus = plus / np.linalg.norm(plus, axis=1, keepdims=True)
        minus = minus / np.linalg.norm(minus, axis=1, keepdims=True)
        r1, r2 = (plus + minus) / np.sqrt(2.0), (plus - minus) / np.sqrt(2.0)
        R = np.stack([r1, r2, np.cross(r1, r2)], axis=2)
        valid = (f > 0.0) & np.isfinite(f) & np.isfinite(R).all(axis=(1, 2)) & np.isfinite(t).all(axis=1)
    return f, R, t, valid


def _normalized(p) -> tuple:
    """(N (B, 3, 3), the points moved to their centroid and scaled to a mean distance of sqrt 2)."""
    c = p.mean(axis=1, keepdims=True)
    d = p - c
    scale = np.sqrt(2.0) / np.sqrt((d * d).sum(axis=2)).mean(axis=1)
    N = np.zeros((len(p), 3, 3))
    N[:, 0, 0] = N[:, 1, 1] = scale
    N[:, :2, 2] = -scale[:, None] * c[:, 0]
    N[:, 2, 2] = 1.0
    return N, d * scale[:, None, None]


def _inverse_similarity(N) -> np.ndarray:
    inv = np.zeros_like(N)
    inv[:, 0, 0] = inv[:, 1, 1] = 1.0 / N[:, 0, 0]
    inv[:, :2, 2] = -N[:, :2, 2] / N[:, 0:1, 0]
    inv[:, 2, 2] = 1.0
    return inv
