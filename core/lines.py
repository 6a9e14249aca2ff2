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
from .residuals import BASE, project_points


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
    ("Line Basics"), r_e = l . p_e / |l_12|. dv/df = (u_1, a u_2, 0), dv/dc = (u_3, 0, 0) and
    (0, u_3, 0), dv/domega_i = K (e_i x u) with u = R d (Sec. 3.1's update); dl = m x dv;
    dr = dl . p / n - r (l_1 dl_1 + l_2 dl_2) / n^2. No position and no distortion columns."""
    D = np.asarray(dirs, dtype=float)
    j = len(D)
    u = D @ R.T  # R d, camera frame
    a = aspect
    v = np.stack([f * u[:, 0] + pp[0] * u[:, 2], a * f * u[:, 1] + pp[1] * u[:, 2], u[:, 2]], axis=1)
    mid = np.empty((j, 3))
    mid[:, :2] = 0.5 * (S[:, 0] + S[:, 1])
    mid[:, 2] = 1.0
    line = np.cross(mid, v)
    norm = np.maximum(np.hypot(line[:, 0], line[:, 1]), 1e-300)
    ph = np.concatenate([S, np.ones((j, 2, 1))], axis=2)  # (j, 2, 3) homogeneous endpoints
    r = np.einsum("jk,jek->je", line, ph) / norm[:, None]
    if not jacobian:
        return r, None
    dv = np.zeros((j, 3, n_params))
    dv[:, 0, 0], dv[:, 1, 0] = u[:, 0], a * u[:, 1]
    dv[:, 0, 7], dv[:, 1, 8] = u[:, 2], u[:, 2]
    for i in range(3):
        du = np.cross(np.eye(3)[i], u)  # e_i x u
        dv[:, 0, 4 + i] = f * du[:, 0] + pp[0] * du[:, 2]
        dv[:, 1, 4 + i] = a * f * du[:, 1] + pp[1] * du[:, 2]
        dv[:, 2, 4 + i] = du[:, 2]
    dl = np.cross(mid[:, :, None], dv, axis=1)  # (j, 3, P): m x dv, column by column
    dn = (line[:, 0, None] * dl[:, 0] + line[:, 1, None] * dl[:, 1]) / norm[:, None]
    J = np.einsum("jek,jkp->jep", ph, dl) / norm[:, None, None] - r[:, :, None] * (dn / norm[:, None])[:, None, :]
    return r, J


def pinhole_segments(camera: Camera, segments) -> np.ndarray:
    """(j, 2, 2) segment endpoints with the camera's lens distortion taken out (held fixed as data
    while a refinement runs: the direction residuals have no distortion columns)."""
    S = np.asarray(segments, dtype=float)
    if not camera.distorted:
        return S
    flat = camera.distortion.undistort(S.reshape(-1, 2), camera.focal, camera.principal_point, camera.aspect)
    return flat.reshape(S.shape)


def _n_params(camera: Camera) -> int:
    return BASE + (0 if camera.distortion is None else len(camera.distortion.names))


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
    S = pinhole_segments(camera, segments)
    return direction_block(dirs, S, camera.rotation_matrix, camera.focal, camera.principal_point, camera.aspect,
                           _n_params(camera), jacobian)  # fmt: skip


# The blocks core.newton stacks after the points' rows.


def held_segments(problem, camera: Camera):
    """The direction pins' segments with `camera`'s lens taken out, held through a refinement
    ((0, 2, 2) when the problem has none); None when the problem has no line pins at all. Where
    the lens cannot be inverted the segments are taken as they are."""
    if not problem.lined:
        return None
    if not problem.directions:
        return np.zeros((0, 2, 2))
    try:
        return pinhole_segments(camera, problem.directions[1])
    except ValueError:
        return np.asarray(problem.directions[1], dtype=float)


def line_blocks(problem, f, R, C, pp, aspect, distortion, floor, jacobian, held):
    """(r (2k + 2j,), J (2k + 2j, 9 + K) or None, how many active edge endpoints are at or behind
    the camera): the edge pins' rows, then the direction pins', unweighted."""
    n_params = BASE + (0 if distortion is None else len(distortion.names))
    rs, Js, behind = [], [], 0
    if problem.edges:
        ends, lines, w = problem.edges
        r, J, depth = edge_block(ends, _lines_of(problem), R, C, f, pp, aspect, distortion, floor, jacobian)
        behind += int(np.count_nonzero(depth[w > 0.0] <= floor))
        rs.append(r.reshape(-1))
        Js.append(None if J is None else J.reshape(-1, n_params))
    if problem.directions:
        r, J = direction_block(problem.directions[0], held, R, f, pp, aspect, n_params, jacobian)
        rs.append(r.reshape(-1))
        Js.append(None if J is None else J.reshape(-1, n_params))
    r = np.concatenate(rs) if rs else np.zeros(0)
    J = np.vstack(Js) if jacobian and Js else (np.zeros((0, n_params)) if jacobian else None)
    return r, J, behind


def _lines_of(problem) -> np.ndarray:
    """The problem's edge pins' unit-normal image lines, computed once per problem."""
    cached = problem.__dict__.get("_edge_lines")
    if cached is None:
        cached = problem.__dict__["_edge_lines"] = image_lines(problem.edges[1])
    return cached


def final_residuals(problem, camera: Camera, held, point_err2) -> tuple:
    """(edge residuals (k, 2), direction residuals (j, 2), rms): the line pins' residuals in
    pixels at the solved camera, and the rms over every active pin: points (|residual|^2), edge
    pins and direction segments (d_1^2 + d_2^2 each)."""
    R, C = camera.rotation_matrix, np.asarray(camera.position)
    f, pp, a = camera.focal, camera.principal_point, camera.aspect
    total, count = float(point_err2.sum()), len(point_err2)
    edge_r = direction_r = np.zeros((0, 2))
    if problem.edges:
        edge_r = edge_block(problem.edges[0], _lines_of(problem), R, C, f, pp, a, camera.distortion,
                            jacobian=False)[0]  # fmt: skip
        on = problem.edges[2] > 0.0
        total += float(np.einsum("ij,ij->", edge_r[on], edge_r[on]))
        count += int(np.count_nonzero(on))
    if problem.directions:
        direction_r = direction_block(problem.directions[0], held, R, f, pp, a, BASE, jacobian=False)[0]
        on = problem.directions[2] > 0.0
        total += float(np.einsum("ij,ij->", direction_r[on], direction_r[on]))
        count += int(np.count_nonzero(on))
    return edge_r, direction_r, (total / count) ** 0.5 if count else 0.0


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
        r, J, depth = edge_block(ends, _lines_of(problem), R, C, f, pp, a, lens)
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
        r, J = direction_block(dirs[keep], held_segments(problem, camera)[keep], R, f, pp, a, n_params)
        wk = np.repeat(wd[keep], 2)
        Js.append(J.reshape(-1, n_params) * wk[:, None])
        rs.append(r.reshape(-1) * wk)
        equations += int(np.count_nonzero(keep))
    return np.vstack(Js), np.concatenate(rs), equations
