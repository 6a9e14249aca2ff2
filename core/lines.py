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

from .blocks import FOCAL, ROTATION, SPAN, width
from .camera import Camera
from .residuals import project_points


def _unit_lines(a, b) -> np.ndarray:
    """(n, 3) lines through homogeneous points a x b (notes, "Line Basics"), scaled to a unit normal."""
    L = np.cross(a, b)
    n = np.hypot(L[:, 0], L[:, 1])
    return L / np.where(n > 0.0, n, 1.0)[:, None]


def image_lines(lines) -> np.ndarray:
    """(k, 3) unit-normal image lines through the two pixel points of each row of lines (k, 2, 2):
    (x1, y1, 1) x (x2, y2, 1) = (y1 - y2, x2 - x1, x1 y2 - y1 x2) (notes, "Line Basics")."""
    Lp = np.asarray(lines, dtype=float)
    x1, y1, x2, y2 = Lp[:, 0, 0], Lp[:, 0, 1], Lp[:, 1, 0], Lp[:, 1, 1]
    L = np.empty((len(Lp), 3))
    np.subtract(y1, y2, out=L[:, 0])
    np.subtract(x2, x1, out=L[:, 1])
    np.subtract(x1 * y2, y1 * x2, out=L[:, 2])
    n = np.hypot(L[:, 0], L[:, 1])
    return L / np.where(n > 0.0, n, 1.0)[:, None]


def edge_distances(camera: Camera, ends, lines) -> np.ndarray:
    """(k, 2) signed pixel distances of the projected endpoints of each edge pin from its image line."""
    return edge_residuals(camera, ends, lines, jacobian=False)[0]


def direction_distances(camera: Camera, dirs, segments) -> np.ndarray:
    """(j, 2) signed pixel distances of each segment's endpoints from the line through its midpoint
    and its direction's vanishing point (0 for both when the vanishing point is the midpoint)."""
    return direction_residuals(camera, dirs, segments, jacobian=False)[0]


# The residuals with their Jacobian, in core.residuals' column layout: 0 focal, 1-3 C, 4-6 omega,
# 7-8 (cx, cy), 9.. the distortion coefficients.


def edge_block(ends, L, R, C, f, pp, aspect, distortion, floor=0.0, jacobian=True):
    """(r (k, 2), J (k, 2, 9 + K) or None, depth (k, 2)) of edge pins with unit-normal image lines
    L (k, 3): r = n . uv + c for the projected endpoints uv (core.residuals.project_points, through
    the lens when there is one), so J = n^T d(uv)/d(parameters) (the chain rule). The image line is
    straight in the photo: with a strong lens, give its two points near the segment's ends."""
    k = len(L)
    pr = project_points(ends.reshape(-1, 3), R, C, f, pp, aspect, distortion, jacobian=jacobian, floor=floor)
    n = np.repeat(L[:, :2], 2, axis=0)  # each endpoint's row takes its edge's normal
    r = (np.einsum("ij,ij->i", n, pr.pixels) + np.repeat(L[:, 2], 2)).reshape(k, 2)
    J = None if pr.J is None else np.einsum("ij,ijp->ip", n, pr.J).reshape(k, 2, -1)
    return r, J, pr.depth.reshape(k, 2)


def direction_block(dirs, S, R, f, pp, aspect, n_params, jacobian=True):
    """(r (j, 2), J (j, 2, n_params) or None) of direction pins with pinhole segments S (j, 2, 2):
    v = K R d (notes, "Image Center using Vanishing Points"), l = m x v through the midpoint m
    ("Line Basics"), r_e = l . p_e / |l_12|. As l . p_e = v . (p_e x m) = v . q_e and p_2 - m =
    m - p_1, r_2 = -r_1: one row is computed. With dl = m x dv, dr = g . dv for
    g = (q - (r / n) (l_2, -l_1, m_y l_1 - m_x l_2)) / n, n = |l_12|; dv/df = (u_1, a u_2, 0),
    dv/dc = (u_3, 0, 0) and (0, u_3, 0) with u = R d, and dv/domega_i = K (e_i x u) (Sec. 3.1's
    update), so dr/domega = u x K^T g. No position and no distortion columns."""
    a = aspect
    K, U, r1, G = vanishing_rows(dirs, S, R, f, pp, aspect, jacobian)
    if not jacobian:
        return np.array([r1, -r1]).T, None
    H = K.T @ G  # K^T g
    Jt = np.zeros((n_params, len(r1)))
    o = ROTATION
    Jt[FOCAL] = G[0] * U[0] + a * G[1] * U[1]
    np.subtract(U[1] * H[2], U[2] * H[1], out=Jt[o])  # u x K^T g
    np.subtract(U[2] * H[0], U[0] * H[2], out=Jt[o + 1])
    np.subtract(U[0] * H[1], U[1] * H[0], out=Jt[o + 2])
    Jt[SPAN["principal_point"]] = G[:2] * U[2]
    J = np.empty((len(r1), 2, n_params))
    J[:, 0] = Jt.T
    np.negative(Jt.T, out=J[:, 1])
    return np.array([r1, -r1]).T, J


def vanishing_rows(dirs, S, R, f, pp, aspect, gradient=True) -> tuple:
    """(K, U = R d (3, j), r1 (j,), g (3, j) or None): direction_block's first residual of each
    segment and its derivative over the homogeneous vanishing point v = K U (r1 does not change
    with v's scale: g . v = 0)."""
    D = np.asarray(dirs, dtype=float)
    cx, cy = pp
    K = np.array([[f, 0.0, cx], [0.0, aspect * f, cy], [0.0, 0.0, 1.0]])
    U = np.asarray(R) @ D.T  # (3, j): R d, camera frame
    V = K @ U  # the vanishing points, homogeneous
    mx, my, Q = S if isinstance(S, tuple) else segment_constants(S)
    l0 = my * V[2] - V[1]  # the first two of m x v, m = (mx, my, 1)
    l1 = V[0] - mx * V[2]
    n = np.maximum(np.hypot(l0, l1), 1e-300)
    r1 = np.einsum("ij,ij->j", Q, V) / n
    if not gradient:
        return K, U, r1, None
    k = r1 / n
    G = (Q - k * np.array([l1, -l0, my * l0 - mx * l1])) / n  # (3, j): g of each segment
    return K, U, r1, G


def segment_constants(S) -> tuple:
    """(m_x, m_y, q (3, j)): the midpoints of segments S (j, 2, 2) and q = p_1 x m, what
    direction_block needs of them (held segments: computed once per refinement)."""
    x1, y1 = S[:, 0, 0], S[:, 0, 1]
    mx, my = 0.5 * (x1 + S[:, 1, 0]), 0.5 * (y1 + S[:, 1, 1])
    return mx, my, np.array([y1 - my, mx - x1, x1 * my - y1 * mx])  # p_1 x m, m = (m_x, m_y, 1)


def pinhole_pixels(camera: Camera, pixels) -> np.ndarray:
    """Pixels (..., 2) (targets, edge lines' points, segment endpoints) with the camera's lens
    distortion taken out; as they are without one. Direction segments are held so, fixed as data,
    while a refinement runs: the direction residuals have no distortion columns."""
    S = np.asarray(pixels, dtype=float)
    if not camera.distorted:
        return S
    flat = camera.distortion.undistort(S.reshape(-1, 2), camera.focal, camera.principal_point, camera.aspect)
    return flat.reshape(S.shape)


def edge_residuals(camera: Camera, ends, lines, jacobian=True):
    """(r (k, 2), J (k, 2, 9 + K)): the signed perpendicular pixel distances of each edge pin's
    projected endpoints (ends (k, 2, 3) world) from its infinite image line (lines (k, 2, 2), two
    pixel points on it), and their Jacobian in core.residuals' layout (None unless `jacobian`)."""
    E = np.asarray(ends, dtype=float)
    r, J, _ = edge_block(E, image_lines(lines), camera.rotation_matrix, np.asarray(camera.position),
                         camera.focal, camera.principal_point, camera.aspect, camera.distortion,
                         jacobian=jacobian)  # fmt: skip
    return r, J


def direction_residuals(camera: Camera, dirs, segments, jacobian=True):
    """(r (j, 2), J (j, 2, 9 + K)): the signed pixel distances of each segment's endpoints
    (segments (j, 2, 2)) from the line through its midpoint and the vanishing point of its world
    direction (dirs (j, 3)), homogeneous so that a vanishing point at infinity needs no special
    case; and their Jacobian (None unless `jacobian`). With a lens distortion the segment
    endpoints are first undistorted with the camera's distortion and held fixed: the position and
    distortion columns are zero."""
    S = pinhole_pixels(camera, segments)
    return direction_block(dirs, S, camera.rotation_matrix, camera.focal, camera.principal_point, camera.aspect,
                           width(camera.distortion), jacobian)  # fmt: skip


# What a refinement holds (core.directions) and the weighted system at a camera (core.uncertainty).


def held_segments(problem, camera: Camera):
    """The direction pins' segments with `camera`'s lens taken out, held through a refinement, as
    segment_constants (empty when the problem has none); None when the problem has no line pins
    at all. Where the lens cannot be inverted the segments are taken as they are."""
    if not problem.lined:
        return None
    if not problem.directions:
        return segment_constants(np.zeros((0, 2, 2)))
    if not camera.distorted:  # the segments as they are: once per problem
        cached = problem.__dict__.get("_held")
        if cached is None:
            cached = problem.__dict__["_held"] = segment_constants(np.asarray(problem.directions[1], dtype=float))
        return cached
    try:
        return segment_constants(pinhole_pixels(camera, problem.directions[1]))
    except ValueError:
        return segment_constants(np.asarray(problem.directions[1], dtype=float))


def edge_lines(problem) -> np.ndarray:
    """The problem's edge pins' unit-normal image lines, computed once per problem."""
    cached = problem.__dict__.get("_edge_lines")
    if cached is None:
        cached = problem.__dict__["_edge_lines"] = image_lines(problem.edges[1])
    return cached


def stacked_system(problem, camera: Camera) -> tuple:
    """(J (rows, 9 + K), r (rows,), equations) at `camera` for every active pin, rows weighted:
    the points' (core.residuals), the edge pins', the direction pins' (the segments undistorted
    with this camera's lens); equations counts 2 per point and edge pin, 1 per direction
    segment. (None, None, 0) when an active point or edge endpoint is at or behind the camera."""
    R, C = camera.rotation_matrix, np.asarray(camera.position)
    f, pp, a, lens = camera.focal, camera.principal_point, camera.aspect, camera.distortion
    on = problem.active
    pr = project_points(problem.points[on], R, C, f, pp, a, lens, jacobian=True)
    if (pr.depth <= 0.0).any():
        return None, None, 0
    n_params = pr.J.shape[2]
    w = np.repeat(problem.weights[on], 2)
    Js = [pr.J.reshape(-1, n_params) * w[:, None]]
    rs = [(pr.pixels - problem.targets[on]).reshape(-1) * w]
    equations = len(w)
    if problem.edges:
        ends, _, we = problem.edges
        r, J, depth = edge_block(ends, edge_lines(problem), R, C, f, pp, a, lens)
        keep = we > 0.0
        if (depth[keep] <= 0.0).any():
            return None, None, 0
        wk = np.repeat(we[keep], 2)
        Js.append(J[keep].reshape(-1, n_params) * wk[:, None])
        rs.append(r[keep].reshape(-1) * wk)
        equations += len(wk)
    if problem.directions:
        dirs, _, wd = problem.directions
        keep = wd > 0.0
        mx, my, q = held_segments(problem, camera)
        held = (mx[keep], my[keep], q[:, keep])
        r, J = direction_block(dirs[keep], held, R, f, pp, a, n_params)
        wk = np.repeat(wd[keep], 2)
        Js.append(J.reshape(-1, n_params) * wk[:, None])
        rs.append(r.reshape(-1) * wk)
        equations += int(np.count_nonzero(keep))
    return np.vstack(Js), np.concatenate(rs), equations
