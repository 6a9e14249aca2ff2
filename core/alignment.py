"""Closed-form rotation about a fixed camera centre that best aims its rays at the targets.

Used to restart a solve whose start sees pins behind the camera: with the centre held, the
rotation taking the bearings of the points onto the rays through their targets is Wahba's
problem, solved by one SVD (Kabsch).
"""

from __future__ import annotations

import numpy as np


def target_rays(targets, focal, principal_point, aspect=1.0) -> np.ndarray:
    """(m, 3) unit rays in the camera frame through the pixel targets (the inverse of Sec. 3.2's P_f)."""
    t = np.asarray(targets, dtype=float)
    rays = np.empty((t.shape[0], 3))
    rays[:, 0] = (t[:, 0] - principal_point[0]) / focal
    rays[:, 1] = (t[:, 1] - principal_point[1]) / (aspect * focal)
    rays[:, 2] = 1.0
    return rays / np.linalg.norm(rays, axis=1, keepdims=True)


def align_rotation(points, position, rays, weights=None):
    """World-to-camera R maximising sum w_i ray_i . R unit(P_i - C), or None when the bearings
    do not fix a rotation (fewer than two distinct directions)."""
    b = np.asarray(points, dtype=float) - np.asarray(position, dtype=float)
    norms = np.linalg.norm(b, axis=1, keepdims=True)
    ok = norms[:, 0] > 0.0
    if np.count_nonzero(ok) < 2:
        return None
    b = b[ok] / norms[ok]
    r = rays[ok]
    w = np.ones(len(b)) if weights is None else np.asarray(weights, dtype=float)[ok]
    M = (r * w[:, None]).T @ b
    U, s, Vt = np.linalg.svd(M)
    if s[1] <= 1e-12 * max(s[0], 1e-300):
        return None
    d = np.sign(np.linalg.det(U @ Vt)) or 1.0
    return U @ np.diag([1.0, 1.0, d]) @ Vt
