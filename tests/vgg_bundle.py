"""The Oxford VGG multi-view sets (../shared/external/vgg-multiview, see its SOURCE.md) as bundles:
the published cameras, the matched corners as observations (view, point, targets) and the published
3D points; the published P matrices (skew kept) for the independent checks."""

import os

import numpy as np

from tests.realdata import _find
from tests.vgg_lines import MIRROR, SETS, _table, published_camera

BY_NAME = {s[0]: s for s in SETS}
COLLEGES = ["Merton-College-I", "Merton-College-II", "Merton-College-III", "University-Library", "Wadham-College"]


def load(name):
    """(cameras [core.Camera], P matrices [(3, 4)] in the (mirrored) frame, points (n, 3) published,
    observations (view, point, targets))."""
    folder, prefix, names, mirror = BY_NAME[name]
    d = _find(os.path.join("vgg-multiview", folder))
    p3d = np.loadtxt(d / f"{prefix}p3d")
    if mirror:
        p3d = p3d * MIRROR
    table = _table(d / f"{prefix}nview-corners")
    cams, Ps, view, point, targets = [], [], [], [], []
    for j, v in enumerate(names):
        P = np.loadtxt(d / f"{prefix}{v}.P")
        cams.append(published_camera(P, mirror))
        Ps.append(P @ np.diag([-1.0, -1.0, -1.0, 1.0]) if mirror else P)
        corners = np.loadtxt(d / f"{prefix}{v}.corners")
        for i, row in enumerate(table):
            if row[j] != "*":
                view.append(j)
                point.append(i)
                targets.append(corners[int(row[j])])
    return cams, Ps, p3d, (np.array(view), np.array(point), np.array(targets))


def scene_size(points):
    """The diagonal of the points' bounding box (issue 22's "scene's size")."""
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def gauss_newton_point(Ps, targets, X, iterations=50):
    """An independent per-point Gauss-Newton in pixels through 3 x 4 matrices Ps (m, 3, 4): the point
    X (3,) minimising sum |pi(P_j [X; 1]) - t_j|^2, pi the perspective division."""
    for _ in range(iterations):
        Xh = np.append(X, 1.0)
        p = Ps @ Xh  # (m, 3)
        uv = p[:, :2] / p[:, 2:3]
        r = (uv - targets).ravel()
        # d(p_i / p_3)/dX = (M_i - (p_i / p_3) M_3) / p_3
        M = Ps[:, :, :3]
        J = ((M[:, :2, :] - uv[:, :, None] * M[:, 2:3, :]) / p[:, 2:3, None]).reshape(-1, 3)
        dx = np.linalg.lstsq(J, -r, rcond=None)[0]
        X = X + dx
        if np.linalg.norm(dx) <= 1e-15 * max(np.linalg.norm(X), 1.0):
            break
    return X
