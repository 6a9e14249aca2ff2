"""Lines as pins (issue 12): the residuals of edge pins and direction pins, in pixels.

Edge pin: a 3D segment (ends (k, 2, 3)) and an image line through two pixel points (lines (k, 2, 2));
the residuals are the signed perpendicular distances of the two projected endpoints from the
infinite image line (notes, "Line Basics": l = p1 x p2, l . p the distance for a unit normal).

Direction pin: a world direction (dirs (j, 3)) and an image segment along it (segments (j, 2, 2));
the residuals are the signed distances of the segment's two endpoints from the line through its
midpoint and the direction's vanishing point v = K R d (notes, "Image Center using Vanishing
Points"), taken homogeneous, l = m x v, so a vanishing point at infinity (v_3 = 0) is no special
case: the line then runs along the projected direction.
"""

from __future__ import annotations

import numpy as np

from .camera import Camera


def _unit_lines(a, b) -> np.ndarray:
    """(n, 3) lines through homogeneous points a x b (notes, "Line Basics"), scaled to a unit normal."""
    L = np.cross(a, b)
    n = np.hypot(L[:, 0], L[:, 1])
    return L / np.where(n > 0.0, n, 1.0)[:, None]


def image_lines(lines) -> np.ndarray:
    """(k, 3) unit-normal image lines through the two pixel points of each row of lines (k, 2, 2)."""
    Lp = np.asarray(lines, dtype=float)
    ones = np.ones((len(Lp), 1))
    return _unit_lines(np.hstack([Lp[:, 0], ones]), np.hstack([Lp[:, 1], ones]))


def edge_distances(camera: Camera, ends, lines) -> np.ndarray:
    """(k, 2) signed pixel distances of the projected endpoints of each edge pin from its image line."""
    E = np.asarray(ends, dtype=float)
    L = image_lines(lines)
    uv = camera.project(E.reshape(-1, 3)).reshape(-1, 2, 2)
    return np.einsum("kj,kej->ke", L[:, :2], uv) + L[:, 2:3]


def vanishing_points(camera: Camera, dirs) -> np.ndarray:
    """(j, 3) homogeneous vanishing points K R d of world directions (pinhole, no distortion)."""
    f, (cx, cy), a = camera.focal, camera.principal_point, camera.aspect
    K = np.array([[f, 0.0, cx], [0.0, a * f, cy], [0.0, 0.0, 1.0]])
    return np.asarray(dirs, dtype=float) @ (K @ camera.rotation_matrix).T


def direction_distances(camera: Camera, dirs, segments) -> np.ndarray:
    """(j, 2) signed pixel distances of each segment's endpoints from the line through its midpoint
    and its direction's vanishing point (0 for both when the vanishing point is the midpoint)."""
    S = np.asarray(segments, dtype=float)
    mid = np.hstack([0.5 * (S[:, 0] + S[:, 1]), np.ones((len(S), 1))])
    L = _unit_lines(mid, vanishing_points(camera, dirs))
    return np.einsum("kj,kej->ke", L[:, :2], S) + L[:, 2:3]
