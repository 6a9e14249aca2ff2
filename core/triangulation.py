"""Unknown points from what the cameras see: observations, and each point's linear start.

`observations` is three arrays, one row per pin of a point in a view: `view` (k,) int, `point` (k,) int
and `targets` (k, 2) pixels; points are numbered 0 .. n - 1 (issue 22). A point is placed by the
linear triangulation of its rays (Hartley & Zisserman, "Multiple View Geometry", 2nd ed., Sec. 12.2,
the inhomogeneous DLT): in the normalised image of view v a target (x, y) gives the two equations
(x r_3 - r_1) . (P - C) = 0 and (y r_3 - r_2) . (P - C) = 0 (r_i the rows of R), rows that are
the pixel error scaled by the depth, weighed here by the focal length (pixels). Their 3 x 3 normal
equations are summed per point and solved for all points at once. The least-squares optimum in pixels
is core.bundle's (its solve with the cameras held).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import quaternion
from .camera import Camera

CONDITION = 1e-12  # a point whose normal equations' determinant is below this of (their trace / 3)^3 is not placed


@dataclass(frozen=True)
class Observations:
    """view (k,) int, point (k,) int, targets (k, 2) float pixels: one row per pin of a point in a view."""

    view: np.ndarray
    point: np.ndarray
    targets: np.ndarray

    def __len__(self) -> int:
        return len(self.view)


def observations_of(observations, n_views: int, n_points: int | None = None) -> Observations:
    """The checked observations from an Observations, a mapping with "view", "point", "targets" or
    a sequence of those three arrays. Raises ValueError for bad input: a view or a point out of
    range, targets that are not finite, a point observed twice in one view."""
    if isinstance(observations, Observations):
        view, point, targets = observations.view, observations.point, observations.targets
    elif isinstance(observations, dict):
        try:
            view, point, targets = observations["view"], observations["point"], observations["targets"]
        except KeyError as missing:
            raise ValueError(f"observations need 'view', 'point' and 'targets', missing {missing}") from None
    else:
        try:
            view, point, targets = observations
        except (TypeError, ValueError):
            raise ValueError("observations must be three arrays: view (k,), point (k,) and targets (k, 2)") from None
    view, point = np.asarray(view), np.asarray(point)
    targets = np.asarray(targets, dtype=float)
    k = len(view)
    if view.ndim != 1 or point.shape != (k,) or targets.shape != (k, 2):
        raise ValueError(f"observations must be view (k,), point (k,) and targets (k, 2), got {view.shape}, "
                         f"{point.shape}, {targets.shape}")  # fmt: skip
    for name, a in (("view", view), ("point", point)):
        if k and not np.issubdtype(a.dtype, np.integer):
            raise ValueError(f"observations' {name} must hold integers, got {a.dtype}")
    view, point = view.astype(np.int64), point.astype(np.int64)
    if k and (view.min() < 0 or view.max() >= n_views):
        raise ValueError(f"observations name views outside 0 .. {n_views - 1}")
    if k and (point.min() < 0 or (n_points is not None and point.max() >= n_points)):
        raise ValueError(f"observations name points outside 0 .. {(n_points or 1) - 1}")
    if not np.isfinite(targets).all():
        raise ValueError("observations' targets must be finite pixels")
    if k and len(np.unique(point * n_views + view)) < k:
        raise ValueError("a point is observed twice in one view: give each point one target per view")
    return Observations(view, point, targets)


def normalised(cameras, obs: Observations) -> np.ndarray:
    """(k, 2) each target in its view's normalised image (x, y) = ((u - cx) / f, (v - cy) / (a f)),
    through the inverse of the view's lens when it has one."""
    out = np.empty((len(obs), 2))
    for i, cam in enumerate(cameras):  # a loop over the views, each batched over its targets
        on = obs.view == i
        if not on.any():
            continue
        t = obs.targets[on]
        if cam.distorted:
            t = cam.distortion.undistort(t, cam.focal, cam.principal_point, cam.aspect)
        out[on, 0] = (t[:, 0] - cam.principal_point[0]) / cam.focal
        out[on, 1] = (t[:, 1] - cam.principal_point[1]) / (cam.aspect * cam.focal)
    return out


def triangulate(cameras, observations, n_points: int | None = None) -> tuple:
    """(points (n, 3), valid (n,) bool): each point's linear triangulation over the views that see it
    (the module's docstring). A point seen in fewer than two views, whose rays do not fix it (one
    centre, parallel rays), or placed at or behind a camera that sees it is not valid, and its row is
    zeros. n_points: how many points there are (default: one more than the largest observed)."""
    cameras = list(cameras)
    for c in cameras:
        if not isinstance(c, Camera) or c.orthographic:
            raise ValueError("triangulate needs perspective core.Camera objects, one per view")
    obs = observations_of(observations, len(cameras), n_points)
    n = int(n_points) if n_points is not None else (int(obs.point.max()) + 1 if len(obs) else 0)
    points, valid = np.zeros((n, 3)), np.zeros(n, bool)
    if not len(obs) or n == 0:
        return points, valid
    R = np.stack([quaternion.to_matrix(c.rotation) for c in cameras])[obs.view]
    C = np.array([c.position for c in cameras])[obs.view]
    f = np.array([c.focal for c in cameras])[obs.view]
    xy = normalised(cameras, obs)
    # rows f (x r_3 - r_1), f (y r_3 - r_2): A (P - C) = 0 (Hartley & Zisserman Sec. 12.2, inhomogeneous)
    A = (xy[:, :, None] * R[:, 2:3, :] - R[:, :2, :]) * f[:, None, None]
    N = np.swapaxes(A, 1, 2) @ A  # (k, 3, 3)
    b = (N @ C[:, :, None])[:, :, 0]
    Np = np.empty((n, 3, 3))
    for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):  # summed per point, one entry at a time
        Np[:, i, j] = Np[:, j, i] = np.bincount(obs.point, N[:, i, j], minlength=n)
    bp = np.stack([np.bincount(obs.point, b[:, i], minlength=n) for i in range(3)], axis=1)
    views_seen = np.bincount(obs.point, minlength=n)
    inverse, placed = inverse3(Np, CONDITION)
    ok = (views_seen >= 2) & placed
    points[ok] = np.einsum("nij,nj->ni", inverse[ok], bp[ok])
    depth = np.einsum("kj,kj->k", points[obs.point] - C, R[:, 2])
    in_front = np.bincount(obs.point, depth <= 0.0, minlength=n) == 0
    valid = ok & in_front & np.isfinite(points).all(axis=1)
    points[~valid] = 0.0
    return points, valid


def inverse3(A, condition=1e-14) -> tuple:
    """(inverses (m, 3, 3), ok (m,)) of a stack of symmetric positive semi-definite 3 x 3 matrices: the
    adjugate over the determinant (~30x numpy.linalg.inv's batched LAPACK on small blocks); ok where
    the determinant is above `condition` times (the trace / 3)^3 (for the product of the three
    eigenvalues against the cube of their mean: a block that is singular to that), zeros elsewhere."""
    a, b, c = A[:, 0, 0], A[:, 0, 1], A[:, 0, 2]
    d, e, f = A[:, 1, 1], A[:, 1, 2], A[:, 2, 2]
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * c00 + b * c01 + c * c02
    ok = det > condition * ((a + d + f) / 3.0) ** 3
    ok &= np.isfinite(det)
    out = np.empty(A.shape)
    out[:, 0, 0], out[:, 0, 1], out[:, 0, 2] = c00, c01, c02
    out[:, 1, 1], out[:, 1, 2], out[:, 2, 2] = a * f - c * c, b * c - a * e, a * d - b * b
    out[:, 1, 0], out[:, 2, 0], out[:, 2, 1] = c01, c02, out[:, 1, 2]
    out /= np.where(ok, det, 1.0)[:, None, None]
    out[~ok] = 0.0
    return out, ok


def largest_eigenvalue3(A) -> np.ndarray:
    """(m,) the largest eigenvalue of each symmetric 3 x 3 matrix, in closed form (the trigonometric
    solution of the characteristic cubic: O. K. Smith, "Eigenvalues of a symmetric 3 x 3 matrix",
    Comm. ACM 4(4), 1961)."""
    q = np.trace(A, axis1=1, axis2=2) / 3.0
    p1 = A[:, 0, 1] ** 2 + A[:, 0, 2] ** 2 + A[:, 1, 2] ** 2
    p2 = (A[:, 0, 0] - q) ** 2 + (A[:, 1, 1] - q) ** 2 + (A[:, 2, 2] - q) ** 2 + 2.0 * p1
    p = np.sqrt(p2 / 6.0)
    safe = np.where(p > 0.0, p, 1.0)
    B = (A - q[:, None, None] * np.eye(3)) / safe[:, None, None]
    r = np.clip(np.linalg.det(B) / 2.0, -1.0, 1.0)
    phi = np.arccos(r) / 3.0
    return np.where(p > 0.0, q + 2.0 * p * np.cos(phi), q)


def ray_angles(points, cameras_C, obs: Observations, on=None, which=None) -> np.ndarray:
    """(n,) the widest angle in degrees between the rays from the cameras that see each point to it
    (over the observations `on`, all by default; for the points `which`, a bool mask, all by default,
    0 for the others); 0 for a point seen once or not at all."""
    n = len(points)
    on = np.ones(len(obs), bool) if on is None else on
    if which is not None:
        on = on & which[obs.point]
    F = len(cameras_C)
    index = np.cumsum(which) - 1 if which is not None else np.arange(n)
    m = int(which.sum()) if which is not None else n
    p, v = index[obs.point[on]], obs.view[on]
    d = points[obs.point[on]] - cameras_C[v]
    d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
    rays = np.zeros((m, F, 3))
    rays[p, v] = d
    seen = np.zeros((m, F), bool)
    seen[p, v] = True
    cos = rays @ np.swapaxes(rays, 1, 2)
    cos = np.where(seen[:, :, None] & seen[:, None, :], cos, 1.0)
    out = np.zeros(n)
    angle = np.degrees(np.arccos(np.clip(cos.min(axis=(1, 2)), -1.0, 1.0)))
    if which is None:
        return angle
    out[which] = angle
    return out
