"""Points seen through the lens: their pixels and the Jacobian over the parameters of every solve.

The parameter vector (one column of J each): 0 focal f; 1-3 the camera position C; 4-6 the angular
velocity omega in the camera frame (the rotation updated as q <- exp(omega / 2) . q, Sec. 3.1);
7-8 the principal point (cx, cy); 9.. the K coefficients of the lens distortion in its model's
order (core.distortion; K = 0 without one). A point P is seen at X = R (P - C), normalised at
(x, y) = (X / Z, Y / Z), distorted to (xd, yd) and imaged at (f xd + cx, a f yd + cy).

Everything is vectorised over points and over cameras: the rotation, position, focal length and
principal point may be one value for all points or one per point (a joint solve of many views
stacks its views' points and repeats each view's camera along them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BASE = 9  # columns before the distortion coefficients


@dataclass(frozen=True)
class Projection:
    """pixels (N, 2); depth (N,) Z in the camera frame (before any clamping); J (N, 2, 9 + K) d(u, v)/d(parameters), or
    None when not asked for."""

    pixels: np.ndarray
    depth: np.ndarray
    J: np.ndarray | None = None


def project_points(points, rotation, position, focal, principal_point, aspect=1.0, distortion=None,
                   jacobian=False, floor=0.0) -> Projection:  # fmt: skip
    """The pixels of world `points` (N, 3) for a perspective camera: rotation (3, 3) or (N, 3, 3)
    world to camera, position (3,) or (N, 3), focal () or (N,), principal_point (2,) or (N, 2),
    aspect fy / fx, distortion a core.Distortion or None. Depths at or below `floor` are clamped
    to it before dividing (the caller counts those points as behind the camera)."""
    P = np.asarray(points, dtype=float)
    R = np.asarray(rotation, dtype=float)
    rel = P - np.asarray(position, dtype=float)
    X = rel @ R.T if R.ndim == 2 else np.einsum("nij,nj->ni", R, rel)  # X = R (P - C)  (Sec. 3.2's T_t, Q_q)
    depth = X[:, 2]
    Z = depth
    if floor > 0.0 or not np.all(Z > 0.0):
        Z = np.maximum(Z, floor if floor > 0.0 else 1e-300)
    iz = 1.0 / Z
    xy = X[:, :2] * iz[:, None]  # the normalised image point (Sec. 3.2's perspective division)
    f = np.asarray(focal, dtype=float)
    fcol = f[:, None] if f.ndim else f
    scale = np.array([1.0, aspect])
    lens = distortion is not None and (jacobian or not distortion.identity)
    if lens and jacobian:
        xd, Dxy, Dk, Df = distortion.apply_derivatives(xy, f, aspect)
    elif lens:
        xd = distortion.apply(xy, f, aspect)
    else:
        xd = xy
    pixels = xd * scale * fcol + principal_point  # u = f xd + cx, v = a f yd + cy
    if not jacobian:
        return Projection(pixels, depth)

    n = len(P)
    K = len(distortion.names) if distortion is not None else 0
    J = np.zeros((n, 2, BASE + K))
    # d(x, y)/dX = [[1/Z, 0, -x/Z], [0, 1/Z, -y/Z]] (the division's derivative)
    G = np.zeros((n, 2, 3))
    G[:, 0, 0] = iz
    G[:, 1, 1] = iz
    G[:, :, 2] = -xy * iz[:, None]
    # dX/dC = -R; dX/domega = omega x X = -[X]x omega (Sec. 3.1, the rotation turned in the camera frame)
    dC = -(G @ R)
    cross = np.zeros((n, 3, 3))
    cross[:, 0, 1], cross[:, 0, 2] = X[:, 2], -X[:, 1]
    cross[:, 1, 0], cross[:, 1, 2] = -X[:, 2], X[:, 0]
    cross[:, 2, 0], cross[:, 2, 1] = X[:, 1], -X[:, 0]
    dW = G @ cross  # -[X]x = [[0, Z, -Y], [-Z, 0, X], [Y, -X, 0]]
    pix = scale * (fcol if f.ndim else f)  # (N, 2) or (2,): f and a f
    if lens:
        dC = Dxy @ dC
        dW = Dxy @ dW
        J[:, :, 0] = xd * scale + (Df * pix if Df is not None else 0.0)  # d/df (NUKE's normalisation moves with f)
        J[:, :, BASE:] = Dk * pix[..., None]
    else:
        J[:, :, 0] = xy * scale  # du/df = x, dv/df = a y  (Sec. 3.2)
    J[:, :, 1:4] = dC * pix[..., None]
    J[:, :, 4:7] = dW * pix[..., None]
    J[:, 0, 7] = 1.0
    J[:, 1, 8] = 1.0
    return Projection(pixels, depth, J)
