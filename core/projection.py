"""The one projection: world points through a perspective camera (and its lens) or an orthographic
one, their pixels and the Jacobian over one view's parameters (core.blocks' layout), for every
residual kind that sees points (core.residuals' point pins, core.edges' edge pins, the joint solve's
views) and for Camera.project.

A point P is seen at X = R (P - C) in the camera frame. Perspective: normalised at (x, y) =
(X / Z, Y / Z), distorted to (xd, yd) (core.distortion) and imaged at (f xd + cx, a f yd + cy).
Orthographic: imaged at (f X + cx, a f Y + cy), f then the scale in pixels per world unit; its
position columns have no component along the view axis (an orthographic image cannot see the
distance).

Everything is vectorised over points and over cameras: the rotation, position, focal length and
principal point may be one value for all points or one per point (a joint solve of many views
stacks its views' points and repeats each view's camera along them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .blocks import BASE, FOCAL, PAPER, POSE_COLUMNS, POSITION, PRINCIPAL_POINT, ROTATION
from .jacobian import PROJECTION, jacobian_orthographic, selector_for


def image_pixels(X, focal, principal_point, aspect=1.0, distortion=None, orthographic=False) -> np.ndarray:
    """(m, 2) pixels of camera-frame points X (m, 3) (Sec. 3.2's P_f; through the lens when there is one)."""
    if orthographic:
        xy = X[:, :2]
    else:
        xy = X[:, :2] / X[:, 2:3]
        if distortion is not None and not distortion.identity:
            xy = distortion.apply(xy, focal, aspect)  # through the lens (core.distortion)
    return xy * (focal, aspect * focal) + principal_point  # u = f x + cx, v = (a f) y + cy (Sec. 3.2's P_f)


@dataclass(frozen=True)
class Projection:
    """pixels (N, 2); depth (N,) Z in the camera frame (before any clamping); J (N, 2, 9 + K) d(u, v)/d(parameters), or
    None when not asked for."""

    pixels: np.ndarray
    depth: np.ndarray
    J: np.ndarray | None = None


def project_points(points, rotation, position, focal, principal_point, aspect=1.0, distortion=None,
                   jacobian=False, floor=0.0, orthographic=False, coefficients=True) -> Projection:  # fmt: skip
    """The pixels of world `points` (N, 3): rotation (3, 3) or (N, 3, 3) world to camera,
    position (3,) or (N, 3), focal () or (N,), principal_point (2,) or (N, 2), aspect fy / fx,
    distortion a core.Distortion or None (perspective only). Perspective depths at or below `floor`
    are clamped to it before dividing (the caller counts those points as behind the camera).
    coefficients: J's columns of the lens's coefficients (False: zero, not computed; a solve that holds
    the lens does not read them)."""
    P = np.asarray(points, dtype=float)
    R = np.asarray(rotation, dtype=float)
    if jacobian and distortion is None and not orthographic and R.ndim == 2 and np.ndim(focal) == 0:
        return _pinhole(P, R, position, float(focal), principal_point, aspect, floor)
    rel = P - np.asarray(position, dtype=float)
    X = np.dot(rel, R.T) if R.ndim == 2 else np.einsum("nij,nj->ni", R, rel)  # X = R (P - C)  (Sec. 3.2's T_t, Q_q)
    depth = X[:, 2]
    if orthographic:
        return _orthographic(X, R, focal, principal_point, aspect, jacobian)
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
        xd, Dxy, Dk, Df = distortion.derivatives(xy, f, aspect, coefficients)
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
    if R.ndim == 2 and f.ndim == 0:  # one camera through a lens (without one: _pinhole)
        Xc = X if Z is depth else np.column_stack([X[:, :2], Z])
        # d(x, y)/d(C, omega) at f = 1 (Sec. 3.2, one product F M), through the lens, then scaled to pixels (f, a f)
        M = np.dot(selector_for(_POSE, 1.0), _view_parameters(1.0, R)).reshape(12, 2 * 6)
        rows = np.dot(_view_monomials(Xc, 1.0), M).reshape(n, 2, 6)
        to_pixels = np.array([[float(f)], [float(f) * aspect]])
        J[:, :, POSE_COLUMNS] = (Dxy @ rows) * to_pixels
        J[:, :, FOCAL] = (xd if Df is None else xd + Df * f) * scale  # d(f xd)/df; NUKE: its normalisation moves
        J[:, :, BASE:] = 0.0 if Dk is None else Dk * to_pixels
    else:
        _generic_rows(J, xy, iz, R, f, fcol, aspect, lens, xd, Dxy, Dk, Df)
    _principal_point_columns(J)
    return Projection(pixels, depth, J)


_ALL = tuple(range(BASE)) + (PROJECTION,)  # every column of one view without a lens, and the projection
_POSE = tuple(range(POSITION, ROTATION + 3))  # the position's and the rotation's columns


def _view_monomials(X, f) -> np.ndarray:
    """(n, 12) F = (x, y, 1, f/Z) (x) (x, y, 1) of camera-frame points X (n, 3) (core.jacobian.selector_for's)."""
    n = len(X)
    K = np.empty((n, 4))
    np.divide(X, X[:, 2:3], out=K[:, :3])  # (x, y, 1): the perspective division
    np.divide(f, X[:, 2], out=K[:, 3])  # f/Z
    return (K[:, :, None] * K[:, None, :3]).reshape(n, 12)


def _view_parameters(f, R) -> np.ndarray:
    """p = (f, r_11 ... r_33, 1), the selector's constants."""
    p = np.empty(11)
    p[0] = f
    p[1:10] = R.ravel()
    p[10] = 1.0
    return p


def _pinhole(P, R, position, f, principal_point, aspect, floor) -> Projection:
    """One perspective camera without a lens, with the Jacobian: the rows over core.blocks' columns
    and the pixels in one product F M (Sec. 3.2; core.jacobian.selector_for), F the monomials
    (x, y, 1, f/Z) (x) (x, y, 1) of each point (a dozen numpy calls instead of forty)."""
    n = len(P)
    X = np.dot(P - np.asarray(position, dtype=float), R.T)  # X = R (P - C)  (Sec. 3.2's T_t, Q_q)
    depth = X[:, 2]
    if not float(depth.min(initial=np.inf)) > floor:  # some at or behind the camera: clamped, never divided by
        depth = depth.copy()
        np.maximum(X[:, 2], floor if floor > 0.0 else 1e-300, out=X[:, 2])
    M = np.dot(selector_for(_ALL, aspect), _view_parameters(f, R)).reshape(12, 2 * len(_ALL))
    JA = np.dot(_view_monomials(X, f), M).reshape(n, 2, len(_ALL))
    return Projection(JA[:, :, PROJECTION] + principal_point, depth, JA[:, :, :BASE])


def _principal_point_columns(J) -> None:
    """d(u, v)/d(cx, cy) into J: u moves with cx and v with cy, one pixel per pixel."""
    cx = PRINCIPAL_POINT
    J[:, :, cx : cx + 2] = 0.0
    J[:, 0, cx] = 1.0
    J[:, 1, cx + 1] = 1.0


def _orthographic(X, R, focal, principal_point, aspect, jacobian) -> Projection:
    """The orthographic camera u = s X + cx, v = a s Y + cy (Sec. 3.2 without the perspective
    division), and its Jacobian over (s, C, omega) (core.jacobian's) and (cx, cy)."""
    s = float(focal)
    pixels = X[:, :2] * np.array([s, aspect * s]) + principal_point
    if not jacobian:
        return Projection(pixels, X[:, 2])
    J = np.empty((len(X), 2, BASE))
    J[:, :, :PAPER] = jacobian_orthographic(X, R, s, aspect).reshape(len(X), 2, PAPER)
    _principal_point_columns(J)
    return Projection(pixels, X[:, 2], J)


def _generic_rows(J, xy, iz, R, f, fcol, aspect, lens, xd, Dxy, Dk, Df) -> None:
    """The Jacobian's focal, position, rotation and lens columns into J, for per-point cameras."""
    c, o = POSITION, ROTATION
    x, y = xy[:, 0], xy[:, 1]
    # d(x, y)/dC = -(1/Z) (r_1 - x r_3, r_2 - y r_3), r_i the rows of R (Sec. 3.2, d/dC = -d/dt)
    R0, R1, R2 = (R[..., i, :] for i in range(3))
    izc = iz[:, None]
    J[:, 0, c : c + 3] = izc * (x[:, None] * R2 - R0)
    J[:, 1, c : c + 3] = izc * (y[:, None] * R2 - R1)
    # d(x, y)/domega = (-x y, 1 + x^2, -y), (-(1 + y^2), x y, x)  (Sec. 3.2, divided by f)
    xy_ = x * y
    J[:, 0, o], J[:, 0, o + 1], J[:, 0, o + 2] = -xy_, 1.0 + x * x, -y
    J[:, 1, o], J[:, 1, o + 1], J[:, 1, o + 2] = -(1.0 + y * y), xy_, x
    if lens:
        J[:, :, POSE_COLUMNS] = Dxy @ J[:, :, POSE_COLUMNS]  # through the lens: d xd/d(x, y) . d(x, y)/d(C, omega)
        J[:, :, BASE:] = 0.0 if Dk is None else Dk * fcol[..., None] if f.ndim else Dk * f
        J[:, :, FOCAL] = xd + (0.0 if Df is None else Df * fcol)  # d(f xd)/df; NUKE's normalisation moves with f
    else:
        J[:, :, FOCAL] = xy  # du/df = x, dv/df = a y (the aspect below)  (Sec. 3.2)
    J[:, :, POSE_COLUMNS] *= fcol[..., None] if f.ndim else f
    J[:, 1, :PAPER] *= aspect  # v = a f yd + cy (the principal point's columns are not yet written)
    J[:, 1, BASE:] *= aspect
