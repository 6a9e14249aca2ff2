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

from .blocks import BASE, PRINCIPAL_POINT
from .jacobian import jacobian as pinhole_jacobian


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
    if not float(depth.min(initial=np.inf)) > floor:  # some at or behind the camera: clamped, never divided by
        Z = np.maximum(Z, floor if floor > 0.0 else 1e-300)
    iz = 1.0 / Z
    xy = X[:, :2] * iz[:, None]  # the normalised image point (Sec. 3.2's perspective division)
    f = np.asarray(focal, dtype=float)
    fcol = f[:, None] if f.ndim else f
    scale = np.array([1.0, aspect])
    lens = distortion is not None and (jacobian or not distortion.identity)
    Dxy = Dk = Df = None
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
    J = np.empty((n, 2, BASE + K))
    if R.ndim == 2 and f.ndim == 0:
        # one camera: the paper's rows from core.jacobian's factoring (Sec. 3.2)
        Xc = X if Z is depth else np.column_stack([X[:, :2], Z])
        if not lens:
            J[:, :, :7] = pinhole_jacobian(Xc, R, float(f), aspect).reshape(n, 2, 7)
        else:
            # d(x, y)/d(C, omega) with f = 1, through the lens, then scaled to pixels (f, a f)
            rows = pinhole_jacobian(Xc, R, 1.0, 1.0).reshape(n, 2, 7)[:, :, 1:]
            to_pixels = np.array([[float(f)], [float(f) * aspect]])
            J[:, :, 1:7] = (Dxy @ rows) * to_pixels
            J[:, :, 0] = (xd + Df * f) * scale  # d(f xd)/df; NUKE's normalisation moves with f
            J[:, :, BASE:] = Dk * to_pixels
    else:
        _generic_rows(J, xy, iz, R, f, fcol, aspect, lens, xd, Dxy, Dk, Df)
    cx = PRINCIPAL_POINT
    J[:, :, cx : cx + 2] = 0.0
    J[:, 0, cx] = 1.0
    J[:, 1, cx + 1] = 1.0
    return Projection(pixels, depth, J)


def _generic_rows(J, xy, iz, R, f, fcol, aspect, lens, xd, Dxy, Dk, Df) -> None:
    """The Jacobian's focal, position, rotation and lens columns into J, for per-point cameras."""
    x, y = xy[:, 0], xy[:, 1]
    # d(x, y)/dC = -(1/Z) (r_1 - x r_3, r_2 - y r_3), r_i the rows of R (Sec. 3.2, d/dC = -d/dt)
    R0, R1, R2 = (R[..., i, :] for i in range(3))
    izc = iz[:, None]
    J[:, 0, 1:4] = izc * (x[:, None] * R2 - R0)
    J[:, 1, 1:4] = izc * (y[:, None] * R2 - R1)
    # d(x, y)/domega = (-x y, 1 + x^2, -y), (-(1 + y^2), x y, x)  (Sec. 3.2, divided by f)
    xy_ = x * y
    J[:, 0, 4], J[:, 0, 5], J[:, 0, 6] = -xy_, 1.0 + x * x, -y
    J[:, 1, 4], J[:, 1, 5], J[:, 1, 6] = -(1.0 + y * y), xy_, x
    if lens:
        J[:, :, 1:7] = Dxy @ J[:, :, 1:7]  # through the lens: d xd/d(x, y) . d(x, y)/d(C, omega)
        J[:, :, BASE:] = Dk * fcol[..., None] if f.ndim else Dk * f
        J[:, :, 0] = xd + (0.0 if Df is None else Df * fcol)  # d(f xd)/df; NUKE's normalisation moves with f
    else:
        J[:, :, 0] = xy  # du/df = x, dv/df = a y (the aspect below)  (Sec. 3.2)
    J[:, :, 1:7] *= fcol[..., None] if f.ndim else f
    J[:, 1, :7] *= aspect  # v = a f yd + cy (columns 7-8, not yet written, are the principal point's)
    J[:, 1, BASE:] *= aspect
