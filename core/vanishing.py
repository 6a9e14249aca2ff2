"""Closed-form starts from direction pins: vanishing points, focal length, principal point and
rotation from image segments that run along known world directions, and the choice among the
rotations that fit them equally well.

Calibration notes, "Image Center using Vanishing Points" and "Estimating Scale Factor using
Vanishing Points"; lines as in "Line Basics" (l = p1 x p2, the intersection of lines their
cross product). Vanishing points are homogeneous throughout (v ~ K R d), so one at infinity (the
segments parallel in the image) needs no special case: it still fixes the rotation, only not the
focal length.

A segment does not say which way its direction runs, so directions alone fit a rotation up to
half turns about the axes (four rotations). The choice (issue 12): first the rotations that keep
the point and edge pins in front of the camera (and fit them); then the one with the world's up
(+Z) pointing up in the image; then the one nearest the start; else the warning
`direction_sign_ambiguous`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .diagnostics import DIRECTION_SIGN_AMBIGUOUS, PARALLEL_LINES, Warning
from .gufuncs import det as _det
from .gufuncs import eigh as _eigh
from .gufuncs import svd as _svd
from .lines import image_lines


def _columns(*cols) -> np.ndarray:
    """(n, len(cols)) from equal-length columns (np.stack(axis=1) without its overhead)."""
    return np.array(cols).T

PARALLEL = 1e-3  # |w| of a unit vanishing point in normalized coordinates below which it is at infinity
# |cos| between two world directions below which they count as orthogonal for the closed forms
# (within 3 degrees: measured directions are rarely exact; the refinement then uses them as given)
ORTHOGONAL = 0.05
UPRIGHT = 1e-3  # camera-frame y of the world's up below which (negative: up) it points up in the image
NEAREST = math.radians(5.0)  # how much nearer to the start one rotation must be than the next
FIT_PX = 1.0  # a rotation fits the pins when its rms is within twice the best plus this, pixels


@dataclass(frozen=True)
class Vanishing:
    """One direction pin group: direction (3,) unit world vector (sign canonical), point (3,)
    its vanishing point in homogeneous pixels (unit length; point[2] == 0 at infinity), parallel
    (its segments are parallel in the image), rows (indices of its segments), weight (their sum)."""

    direction: np.ndarray
    point: np.ndarray
    parallel: bool
    rows: np.ndarray
    weight: float


@dataclass(frozen=True)
class DirectionStart:
    """What the closed form found: focal (px), principal_point (cx, cy), rotation (3, 3) world to
    camera, position (3,), warnings (Warning items), candidates (how many rotations were left
    when the choice was made: 1 unless ambiguous)."""

    focal: float
    principal_point: tuple
    rotation: np.ndarray
    position: np.ndarray
    warnings: tuple
    candidates: int


def group_directions(dirs) -> list:
    """The rows of `dirs` (j, 3) grouped by direction up to sign: [(unit direction, rows)], the
    sign made canonical (its largest component positive), in the order of first appearance."""
    D = np.asarray(dirs, dtype=float)
    groups: dict = {}
    units = {}
    for i, (x, y, z) in enumerate(D.tolist()):  # a few directions: Python floats (numpy's call overhead is the cost)
        n = math.sqrt(x * x + y * y + z * z)
        u = (x / n, y / n, z / n)
        a = (abs(u[0]), abs(u[1]), abs(u[2]))
        big = 0 if a[0] >= a[1] and a[0] >= a[2] else (1 if a[1] >= a[2] else 2)  # np.argmax's: the first largest
        if u[big] < 0.0:
            u = (-u[0], -u[1], -u[2])
        key = tuple(round(c * 1e9) / 1e9 for c in u)  # np.round(u, 9): rint(u 10^9) / 10^9
        if key not in groups:
            groups[key], units[key] = [], u
        groups[key].append(i)
    return [(np.array(units[key]), np.array(rows)) for key, rows in groups.items()]


def vanishing_point(segments, weights=None):
    """(v, parallel) for segments (n, 2, 2) along one direction: v (3,) the homogeneous point
    nearest all their lines in the least-squares sense (notes, "Image Center using Vanishing
    Points": the common intersection of the image lines; "Line Basics": a point on l has
    l . p = 0), unit length; parallel: it is at infinity. None when the segments leave it
    undetermined (one segment, or all on one line)."""
    S = np.asarray(segments, dtype=float)
    if len(S) < 2:
        return None
    pts = S.reshape(-1, 2)
    c = pts.mean(axis=0)
    d = pts - c
    s = math.sqrt(2.0) / max(float(np.mean(np.hypot(d[:, 0], d[:, 1]))), 1e-300)  # Hartley's normalization
    L = image_lines((S - c) * s)
    w = np.ones(len(S)) if weights is None else np.asarray(weights, dtype=float)
    values, vectors = np.linalg.eigh((L * w[:, None]).T @ L)  # min sum w (l . v)^2 over |v| = 1
    if not values[1] > 1e-12 * values[2]:
        return None
    x, y, z = vectors[:, 0]
    parallel = abs(z) < PARALLEL
    if parallel:
        z = 0.0
    v = np.array([x / s + c[0] * z, y / s + c[1] * z, z])  # the normalization undone
    return v / np.linalg.norm(v), parallel


def vanishing_points(dirs, segments, weights=None) -> tuple:
    """(Vanishing per direction group whose segments fix a vanishing point, Warning items):
    `parallel_lines` for each group whose segments are parallel in the image. vanishing_point for
    every group at once (one batched eigen-decomposition)."""
    S = np.asarray(segments, dtype=float)
    w = np.ones(len(S)) if weights is None else np.asarray(weights, dtype=float)
    groups = group_directions(dirs)
    if weights is not None:
        groups = [(d, rows[w[rows] > 0.0]) for d, rows in groups]
    groups = [(d, rows) for d, rows in groups if len(rows) >= 2]
    if not groups:
        return [], []
    c, s, M = (_moments_few if len(S) <= FEW_SEGMENTS else _moments)(S, w, groups)
    values, vectors = _eigh(M)  # min sum w (l . v)^2 over |v| = 1, per group
    values, first = values.tolist(), vectors[:, :, 0].tolist()
    out, warnings = [], []
    for g, (direction, rows) in enumerate(groups):
        if not values[g][1] > 1e-12 * values[g][2]:
            continue  # all on one line: no vanishing point
        x, y, z = first[g]
        sg, (cx, cy) = s[g], c[g]
        parallel = abs(z) < PARALLEL
        v = (x / sg, y / sg, 0.0) if parallel else (x / sg + cx * z, y / sg + cy * z, z)  # the normalization undone
        n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        out.append(Vanishing(direction, np.array((v[0] / n, v[1] / n, v[2] / n)), parallel, rows,
                             float(len(rows)) if weights is None else float(w[rows].sum())))  # fmt: skip
        if parallel:
            warnings.append(
                Warning(
                    PARALLEL_LINES,
                    f"the {len(rows)} segments along direction {_name(direction)} are parallel in the image: "
                    "their vanishing point is at infinity and says nothing about the focal length",
                    tuple(int(r) for r in rows),
                )
            )
    return out, warnings


FEW_SEGMENTS = 24  # up to this many segments each group's normal equations are summed on Python floats


def _moments(S, w, groups) -> tuple:
    """(centres [(cx, cy)], Hartley scales [s], (G, 3, 3) sum w l l^T of the normalized image lines)
    of every group at once (vanishing_point's, batched)."""
    G = len(groups)
    label = np.full(len(S), -1)
    for g, (_, rows) in enumerate(groups):
        label[rows] = g
    on = label >= 0
    Sg, lg, wg = S[on], label[on], w[on]
    count = np.bincount(lg, minlength=G) * 2.0
    c = _columns(*(np.bincount(lg, Sg[:, :, k].sum(axis=1), G) for k in (0, 1))) / count[:, None]
    d = Sg - c[lg][:, None, :]
    spread = np.bincount(lg, np.hypot(d[..., 0], d[..., 1]).sum(axis=1), G) / count
    s = math.sqrt(2.0) / np.maximum(spread, 1e-300)  # Hartley's normalization, per group
    L = image_lines(d * s[lg][:, None, None])
    onehot = (lg[None, :] == np.arange(G)[:, None]) * wg  # (G, n): each group's rows and weights
    return c.tolist(), s.tolist(), np.einsum("gn,ni,nj->gij", onehot, L, L)


def _moments_few(S, w, groups) -> tuple:
    """_moments on Python floats, group by group (a few segments: numpy's call overhead was the cost)."""
    Sl, wl = S.tolist(), w.tolist()
    cs, ss, Ms = [], [], []
    root2 = math.sqrt(2.0)
    for _, rows in groups:
        segments = [(Sl[r], wl[r]) for r in rows.tolist()]
        n2 = 2.0 * len(segments)
        sx = sy = 0.0
        for ((x1, y1), (x2, y2)), _ in segments:
            sx += x1 + x2
            sy += y1 + y2
        cx, cy = sx / n2, sy / n2
        spread = 0.0
        for ((x1, y1), (x2, y2)), _ in segments:
            spread += math.hypot(x1 - cx, y1 - cy) + math.hypot(x2 - cx, y2 - cy)
        s = root2 / max(spread / n2, 1e-300)  # Hartley's normalization
        m00 = m01 = m02 = m11 = m12 = m22 = 0.0
        for ((x1, y1), (x2, y2)), wr in segments:
            x1, y1, x2, y2 = (x1 - cx) * s, (y1 - cy) * s, (x2 - cx) * s, (y2 - cy) * s
            a, b, c = y1 - y2, x2 - x1, x1 * y2 - y1 * x2  # core.lines.image_lines
            n = math.hypot(a, b)
            if n > 0.0:
                a, b, c = a / n, b / n, c / n
            wa, wb, wc = wr * a, wr * b, wr * c
            m00 += wa * a
            m01 += wa * b
            m02 += wa * c
            m11 += wb * b
            m12 += wb * c
            m22 += wc * c
        cs.append((cx, cy))
        ss.append(s)
        Ms.append(((m00, m01, m02), (m01, m11, m12), (m02, m12, m22)))
    return cs, ss, np.array(Ms)


def _name(direction) -> str:
    for k, axis in enumerate("XYZ"):
        if abs(direction[k]) > 1.0 - 1e-12:
            return axis
    return "(" + ", ".join(f"{c:.3g}" for c in direction) + ")"


def _square(v, principal_point, aspect):
    """(3,) a homogeneous pixel point in centred, square-pixel coordinates: K0^-1 v with
    K0 = [[1, 0, cx], [0, a, cy], [0, 0, 1]], unit length."""
    x = np.array([v[0] - principal_point[0] * v[2], (v[1] - principal_point[1] * v[2]) / aspect, v[2]])
    return x / np.linalg.norm(x)


def _orthogonal_pairs(vps) -> list:
    """Index pairs of finite vanishing points whose world directions are orthogonal."""
    D = [v.direction.tolist() for v in vps]  # a few: Python floats
    pairs = []
    for i, (a0, a1, a2) in enumerate(D):
        if vps[i].parallel:
            continue
        for j in range(i + 1, len(D)):
            b0, b1, b2 = D[j]
            if not vps[j].parallel and abs(a0 * b0 + a1 * b1 + a2 * b2) < ORTHOGONAL:
                pairs.append((i, j))
    return pairs


def focal_from_vanishing_points(vps, principal_point, aspect=1.0):
    """The focal length (px) from the pairs of orthogonal directions with finite vanishing points,
    the principal point known (notes, "Estimating Scale Factor using Vanishing Points": for
    centred points, (f s)^2 = -((c1 - c0)(c2 - c0) + (r1 - r0)(r2 - r0)) -- the notes drop the
    minus sign that N1 . N2 = 0 gives), homogeneous: (x_i . x_j) + f^2 w_i w_j = 0, least squares
    over the pairs. None when no pair fixes it (or they ask for f^2 <= 0)."""
    pairs = _orthogonal_pairs(vps)
    if not pairs:
        return None
    cx, cy = principal_point
    X = []
    for v in vps:  # K0^-1 v: centred, square pixels, unit length (a few: Python floats)
        x, y, z = v.point.tolist()
        x, y = x - cx * z, (y - cy * z) / aspect
        n = math.sqrt(x * x + y * y + z * z)
        X.append((x / n, y / n, z / n))
    ab = bb = 0.0
    for i, j in pairs:
        a = X[i][0] * X[j][0] + X[i][1] * X[j][1]
        b = X[i][2] * X[j][2]
        ab += a * b
        bb += b * b
    f2 = -ab / bb
    return math.sqrt(f2) if f2 > 0.0 and math.isfinite(f2) else None


def orthocentre(a, b, c) -> np.ndarray:
    """The orthocentre of the triangle (a, b, c), 2D points: where its altitudes meet (notes,
    "Image Center using Vanishing Points": the principal point for the vanishing points of three
    mutually orthogonal directions, square pixels). (H - a) . (b - c) = 0, (H - b) . (a - c) = 0."""
    a, b, c = (np.asarray(p, dtype=float) for p in (a, b, c))
    A = np.array([b - c, a - c])
    return np.linalg.solve(A, np.array([a @ (b - c), b @ (a - c)]))


def focal_and_centre(vps, aspect=1.0):
    """(focal, principal point) from three or more orthogonal pairs among finite vanishing points
    (notes, "Image Center using Vanishing Points" and "Estimating Scale Factor ..."): each pair
    gives (v_i - c) . (v_j - c) + f^2 = 0 in square pixels, linear in (c, t = |c|^2 + f^2):
    v_i . v_j - c . (v_i + v_j) + t = 0; for three mutually orthogonal directions exactly the
    orthocentre of their triangle. None when they do not fix both (or ask for f^2 <= 0)."""
    pairs = _orthogonal_pairs(vps)
    if len(pairs) < 3:
        return None
    p = [np.array([v.point[0] / v.point[2], v.point[1] / (v.point[2] * aspect)]) for v in vps]
    A = np.array([[-(p[i][0] + p[j][0]), -(p[i][1] + p[j][1]), 1.0] for i, j in pairs])
    rhs = np.array([-(p[i] @ p[j]) for i, j in pairs])
    sol, _, rank, _ = np.linalg.lstsq(A, rhs, rcond=None)
    if rank < 3:
        return None
    c = sol[:2]
    f2 = float(sol[2] - c @ c)
    if not (f2 > 0.0 and math.isfinite(f2)):
        return None
    return math.sqrt(f2), (float(c[0]), float(c[1] * aspect))


def _rays(vps, focal, principal_point, aspect) -> np.ndarray:
    """(k, 3) unit camera-frame directions K^-1 v of the vanishing points (sign arbitrary)."""
    cx, cy = principal_point
    fy = aspect * focal
    rays = []
    for v in vps:  # a few: Python floats
        x, y, z = v.point.tolist()
        x, y = (x - cx * z) / focal, (y - cy * z) / fy
        n = math.sqrt(x * x + y * y + z * z)
        rays.append((x / n, y / n, z / n))
    return np.array(rays)


def _kabsch(M) -> np.ndarray:
    """The rotations R maximising trace(R^T M) for a stack of 3 x 3 M = sum w_i U_i D_i^T
    (Wahba's problem: U diag(1, 1, det) V^T of each one's SVD, all in one call)."""
    Us, _, Vt = _svd(M)
    Us[:, :, 2] *= np.sign(_det(Us) * _det(Vt))[:, None]  # det(U V^T) is +-1
    return Us @ Vt


_PAIR_SIGNS = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0]])  # the two directions' signs, per candidate


def candidate_rotations(vps, focal, principal_point, aspect=1.0) -> list:
    """The four world-to-camera rotations that take each direction onto its vanishing point's ray
    (R d_i ~ K^-1 v_i, notes "Image Center using Vanishing Points": v = (n_x / n_z, n_y / n_z)),
    differing by half turns about the axes: the signs of the two most nearly orthogonal directions
    enumerated, every other direction's sign taken from each, then all of them fitted by Kabsch.
    [] with fewer than two directions that are not parallel in the world."""
    if len(vps) < 2:
        return []
    Dl = [v.direction.tolist() for v in vps]
    D = np.array(Dl)
    U = _rays(vps, focal, principal_point, aspect)
    w = np.array([v.weight for v in vps])
    best, i, j = -1.0, 0, 1  # the (first) pair with the largest |d_i x d_j|^2 = 1 - (d_i . d_j)^2 of unit directions
    for a, (a0, a1, a2) in enumerate(Dl):
        for b in range(a + 1, len(Dl)):
            b0, b1, b2 = Dl[b]
            dot = a0 * b0 + a1 * b1 + a2 * b2
            sin2 = 1.0 - dot * dot
            if sin2 > best:
                best, i, j = sin2, a, b
    if best < 1e-12:
        return []
    Ui, Uj = U[i][:, None] * D[i], U[j][:, None] * D[j]  # the outer products u d^T
    R0 = _kabsch(_PAIR_SIGNS[:, 0, None, None] * Ui + _PAIR_SIGNS[:, 1, None, None] * Uj)  # (4, 3, 3)
    signs = np.sign(np.einsum("ka,cab,kb->ck", U, R0, D))  # U_k . R D_k: each direction's sign per candidate
    signs[signs == 0] = 1.0
    signs[:, i], signs[:, j] = _PAIR_SIGNS[:, 0], _PAIR_SIGNS[:, 1]
    M = np.einsum("ck,ka,kb->cab", signs * w, U, D)
    return list(_kabsch(M))


def position_for_rotation(R, focal, principal_point, aspect, points, targets, edges, start):
    """C (3,), or (c, 3) for a stack of rotations R (c, 3, 3): the camera centre that best puts the
    point pins on their targets' rays and the edge pins' endpoints on their image lines with R and
    the intrinsics held (linear least squares: a point gives (r_1 - x r_3) . (P - C) = 0 and
    (r_2 - y r_3) . (P - C) = 0 with (x, y) its normalized target; an endpoint X on line l gives
    l^T K R (X - C) = 0, notes "Camera Calibration using Lines" eq. 1); what they leave free kept
    at `start` (the minimum-norm change, from the normal equations' eigenvectors)."""
    Rs = np.asarray(R, dtype=float)
    single = Rs.ndim == 2
    Rs = Rs[None] if single else Rs
    start = np.asarray(start, dtype=float)
    rows, rhs = [], []
    if len(points):
        x = (targets[:, 0] - principal_point[0]) / focal
        y = (targets[:, 1] - principal_point[1]) / (aspect * focal)
        for t, axis in ((x, 0), (y, 1)):
            n_ = Rs[:, None, axis] - t[None, :, None] * Rs[:, None, 2]  # (c, m, 3)
            rows.append(n_)
            rhs.append(np.einsum("cij,ij->ci", n_, points))
    if edges is not None and len(edges[0]):
        ends, lines = edges
        L = image_lines(lines)
        Kl = np.stack([L[:, 0], aspect * L[:, 1], (L @ (principal_point[0], principal_point[1], 1.0)) / focal], axis=1)
        n_ = np.einsum("ka,cab->ckb", Kl, Rs)  # (K^T l / f)^T R, one row per edge
        for e in (0, 1):
            rows.append(n_)
            rhs.append(np.einsum("ckj,kj->ck", n_, ends[:, e]))
    if not rows:
        C = np.repeat(start[None], len(Rs), axis=0)
        return C[0] if single else C
    A, b = np.concatenate(rows, axis=1), np.concatenate(rhs, axis=1)
    b = b - A @ start
    values, vectors = np.linalg.eigh(np.einsum("cni,cnj->cij", A, A))
    g = np.einsum("cni,cn->ci", A, b)
    keep = values > 1e-12 * values[:, -1:]
    coef = np.where(keep, np.einsum("cij,ci->cj", vectors, g) / np.where(keep, values, 1.0), 0.0)
    C = start + np.einsum("cij,cj->ci", vectors, coef)
    return C[0] if single else C


def _fit(Rs, Cs, focal, principal_point, aspect, points, targets, edges):
    """(how many pins are at or behind each camera (c,), their rms pixel error (c,)) for rotations
    Rs (c, 3, 3) and centres Cs (c, 3), the point and edge pins."""
    c = len(Rs)
    behind, err2, n = np.zeros(c, int), np.zeros(c), 0
    pp = np.asarray(principal_point, dtype=float)
    scale = np.array([focal, aspect * focal])

    def project(X3):
        X = np.einsum("cab,cnb->cna", Rs, X3[None] - Cs[:, None])
        z = X[:, :, 2]
        ahead = z > 0.0
        uv = X[:, :, :2] / np.where(ahead, z, 1.0)[:, :, None] * scale + pp
        return uv, np.count_nonzero(~ahead, axis=1)

    if len(points):
        uv, b = project(points)
        behind += b
        err2 += np.einsum("cnj,cnj->c", uv - targets, uv - targets)
        n += len(points)
    if edges is not None and len(edges[0]):
        ends, lines = edges
        L = image_lines(lines)
        uv, b = project(ends.reshape(-1, 3))
        behind += b
        d = np.einsum("nj,cnj->cn", np.repeat(L[:, :2], 2, axis=0), uv) + np.repeat(L[:, 2], 2)
        err2 += np.einsum("cn,cn->c", d, d)
        n += d.shape[1]
    return behind, np.sqrt(err2 / n) if n else np.zeros(c)


def choose_rotation(candidates, focal, principal_point, aspect, points, targets, edges, start_rotation, start_position):
    """(R, C, warnings, how many were left) by the rule of issue 12: the candidates that keep the
    pins in front (and fit them: rms within twice the best + FIT_PX); of those the ones with the
    world's up (+Z) pointing up in the image (its camera-frame y negative, y down); then the one
    nearest `start_rotation` (a 3 x 3, or None) by more than NEAREST; else the first, with
    `direction_sign_ambiguous`."""
    Rs = np.asarray(candidates)
    Cs = position_for_rotation(Rs, focal, principal_point, aspect, points, targets, edges, start_position)
    behind, rms = _fit(Rs, Cs, focal, principal_point, aspect, points, targets, edges)
    scored = list(zip(behind.tolist(), rms.tolist(), Rs, Cs, strict=True))
    fewest = min(s[0] for s in scored)
    kept = [s for s in scored if s[0] == fewest]
    best = min(s[1] for s in kept)
    kept = [s for s in kept if s[1] <= 2.0 * best + FIT_PX]
    upright = [s for s in kept if s[2][1, 2] < -UPRIGHT]
    if upright:
        kept = upright
    if len(kept) > 1 and start_rotation is not None:
        angles = [_angle(s[2], start_rotation) for s in kept]
        order = np.argsort(angles)
        if angles[order[1]] - angles[order[0]] > NEAREST:
            kept = [kept[order[0]]]
    warnings = []
    if len(kept) > 1:
        warnings.append(
            Warning(
                DIRECTION_SIGN_AMBIGUOUS,
                f"the lines fit {len(kept)} rotations equally well (half turns about the axes): pin a point "
                "off the axes, or start the camera near the one you mean",
            )
        )
    _, _, R, C = kept[0]
    return R, C, tuple(warnings), len(kept)


def _angle(A, B) -> float:
    """The angle (radians) of the rotation between two rotation matrices."""
    c = 0.5 * (float(np.trace(A @ B.T)) - 1.0)
    return math.acos(max(-1.0, min(1.0, c)))


def start_from_directions(dirs, segments, principal_point, aspect=1.0, *, weights=None, focal=None,
                          solve_principal_point=False, points=None, targets=None, edges=None,
                          start=None) -> DirectionStart:  # fmt: skip
    """The closed-form camera from direction pins (dirs (j, 3), segments (j, 2, 2) pixels, one
    row per segment): the vanishing points, the focal length (given as `focal`, else from two
    orthogonal directions), with solve_principal_point and three orthogonal directions the
    principal point too (principal_point None: it must come from them), the rotation (four
    candidates, chosen by choose_rotation), and the position from the point pins (points (m, 3),
    targets (m, 2)) and edge pins (ends (k, 2, 3), lines (k, 2, 2)) with the rotation held, or
    kept at the start's (start: a Camera, or None for the origin). Raises ValueError when the
    directions cannot fix a rotation or a focal length."""
    points = np.zeros((0, 3)) if points is None else np.asarray(points, dtype=float)
    targets = np.zeros((0, 2)) if targets is None else np.asarray(targets, dtype=float)
    vps, warnings = vanishing_points(dirs, segments, weights)
    pp = None if principal_point is None else (float(principal_point[0]), float(principal_point[1]))
    f = None if focal is None else float(focal)
    if solve_principal_point or pp is None:
        found = focal_and_centre(vps, aspect)
        if found is not None:
            f_found, pp = found
            f = f if f is not None else f_found
    if pp is None:
        raise ValueError(
            "the direction pins do not fix the principal point: that needs three orthogonal directions whose "
            "segments meet in the image; give the principal point"
        )
    if f is None:
        f = focal_from_vanishing_points(vps, pp, aspect)
    if f is None and start is not None:
        f = start.focal
    if f is None:
        raise ValueError(
            "the direction pins do not fix the focal length: two orthogonal directions need segments that "
            "meet in the image (not parallel), or give a focal length"
        )
    candidates = candidate_rotations(vps, f, pp, aspect)
    if not candidates:
        raise ValueError("the direction pins need two directions (with two segments each) to fix a rotation")
    start_rotation = None if start is None else start.rotation_matrix
    start_position = np.zeros(3) if start is None else np.asarray(start.position, dtype=float)
    R, C, chosen, left = choose_rotation(candidates, f, pp, aspect, points, targets, edges, start_rotation,
                                         start_position)  # fmt: skip
    return DirectionStart(f, pp, R, C, tuple(warnings) + chosen, left)
