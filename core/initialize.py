"""A camera from 2D-3D correspondences alone, to start core.solve from nothing.

Calibration notes ("Compute P: Linear Method", "Data Normalization", "Compute Camera Parameters
from P", "Calibration with Planar Object"): the DLT with Hartley's normalization for 6 or more
non-coplanar points; for 4 or more coplanar points a homography with the focal length from the
orthogonality of its first two columns; the projection matrix decomposed by RQ into focal,
rotation and position, the rotation made orthonormal by the SVD.
"""

from __future__ import annotations

import numpy as np

from . import lines as line_pins
from . import quaternion
from .camera import Camera
from .diagnostics import PARALLEL_LINES
from .vanishing import start_from_directions

PLANAR = 1e-6  # smallest / largest spread of the points below which they count as coplanar
NEAR_PLANAR = 1e-2  # below this a plane fits them well enough to start from with 4 or 5 points
AMBIGUOUS = 1e-1  # below this both the DLT and a plane are tried, the better one kept


def initialize(points, targets, principal_point, aspect: float = 1.0, focal: float | None = None, *,
               distortion=None, focal_guess: float | None = None, edges=None, directions=None) -> Camera:  # fmt: skip
    """A Camera that roughly sees `points` at `targets` (pixels), with the given principal point
    and pixel aspect. focal: known focal length in pixels (also the fallback when a plane seen
    face-on leaves it undetermined). distortion: the lens the targets were seen through
    (core.Distortion): they are undistorted first, normalised with `focal` or else `focal_guess`;
    where that inverse does not exist (a strong lens, a guess far off) the targets are taken as
    they are and the refinement that follows finishes the job. The camera returned carries the
    distortion. edges (ends (k, 2, 3), lines (k, 2, 2)) and directions (dirs (j, 3), segments
    (j, 2, 2)): line pins too (see initialize_lines; points may then be empty, and principal_point
    None to take it from three directions). Raises ValueError when the pins cannot fix a camera."""
    if distortion is not None:
        T = undistorted_targets(np.asarray(targets, dtype=float), distortion, focal or focal_guess, principal_point,
                                aspect)  # fmt: skip
        cam = initialize(points, T, principal_point, aspect, focal, edges=edges, directions=directions)
        return cam.replace(distortion=distortion)
    if edges is not None or directions is not None:
        return initialize_lines(points, targets, principal_point, aspect, focal, edges=edges, directions=directions)[0]
    P = np.asarray(points, dtype=float)
    T = np.asarray(targets, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or T.shape != (len(P), 2):
        raise ValueError("initialize needs (m, 3) points and (m, 2) targets")
    if not (np.isfinite(P).all() and np.isfinite(T).all()):
        raise ValueError("initialize needs finite points and targets")
    # Square, centred image coordinates: x = K0^-1 u with K0 = [[1, 0, cx], [0, a, cy], [0, 0, 1]].
    x = (T - principal_point) / (1.0, aspect)
    centred = P - np.ones(len(P)) @ P / len(P)
    spread, Vt = principal_axes(centred)
    if len(P) < 4 or spread[0] == 0.0 or spread[1] <= PLANAR * spread[0]:
        raise ValueError("initialize needs at least 4 points that are not all on one line")
    flatness = spread[-1] / spread[0]
    if len(P) < 6 and flatness > NEAR_PLANAR:
        raise ValueError("initialize needs 6 points, or 4 on one plane")
    # Nearly flat sets (a floor with some relief) condition the DLT badly and a plane fits them
    # only roughly: between the two, try both and keep the one that reprojects better.
    candidates, errors = [], []
    for method in (_from_dlt, _from_homography):
        if method is _from_dlt and (len(P) < 6 or flatness <= PLANAR):
            continue
        if method is _from_homography and flatness > AMBIGUOUS:
            continue
        try:
            f, R, C = method(P, x, Vt, focal)
        except (ValueError, np.linalg.LinAlgError) as e:
            errors.append(e)
            continue
        X = (P - C) @ R.T
        if (X[:, 2] > 0).all():
            d = ((X[:, :2] / X[:, 2:3] * f - x) * (1.0, aspect)).ravel()  # reprojection errors, pixels
            candidates.append((float(d @ d), f, R, C))
    if not candidates:
        raise errors[-1] if errors else ValueError("initialize: no camera puts these points in front of it")
    _, f, R, C = min(candidates, key=lambda c: c[0])
    return Camera(f, tuple(principal_point), quaternion.from_matrix(R), tuple(C), aspect)


def undistorted_targets(targets, distortion, focal, principal_point, aspect=1.0) -> np.ndarray:
    """The targets as a pinhole would have seen them (the lens undone, core.distortion), or as
    they are when the lens is the identity, no focal length is known to normalise by, or the
    inverse does not exist there."""
    if distortion is None or distortion.identity or not focal or focal <= 0.0:
        return targets
    try:
        T = distortion.undistort(targets, focal, principal_point, aspect)
    except ValueError:
        return targets
    return T if np.isfinite(T).all() else targets


def dlt_camera(points, targets, principal_point, aspect: float = 1.0, focal: float | None = None) -> Camera:
    """The normalized DLT alone ("Compute P: Linear Method"), for 6 or more points known not to be
    on one plane (RANSAC's samples: no test of the set, no other method tried). Raises ValueError
    (or LinAlgError) when they fix no camera with the points in front."""
    P = np.asarray(points, dtype=float)
    x = (np.asarray(targets, dtype=float) - principal_point) / (1.0, aspect)
    f, R, C = _from_dlt(P, x, None, focal)
    if not ((P - C) @ R[2] > 0).all():
        raise ValueError("initialize: no camera puts these points in front of it")
    return Camera(f, tuple(principal_point), quaternion.from_matrix(R), tuple(C), aspect)


def _similarity(pts):
    """Hartley's normalization: move the centroid to 0, scale the mean distance to sqrt(dim).
    Returns (N, its inverse, the normalized points with a 1 appended)."""
    n, k = pts.shape
    c = np.ones(n) @ pts / n
    d = pts - c
    mean = float(np.sqrt(np.einsum("ij,ij->i", d, d)).sum()) / n
    s = np.sqrt(k) / mean if mean > 0 else 1.0
    N = np.diag([s] * k + [1.0])
    N[:k, k] = -s * c
    inv = np.diag([1.0 / s] * k + [1.0])
    inv[:k, k] = c
    out = np.empty((n, k + 1))
    np.multiply(d, s, out=out[:, :k])
    out[:, k] = 1.0
    return N, inv, out


def _null_vector(A):
    """The unit vector x minimising |A x|: the last right singular vector of A; for a tall A (many
    points), the eigenvector of A^T A with the smallest eigenvalue, the same vector without the
    2m x 2m work (the normalization keeps A^T A well scaled)."""
    if A.shape[0] > 64 * A.shape[1]:
        return np.linalg.eigh(A.T @ A)[1][:, 0]
    return np.linalg.svd(A, full_matrices=A.shape[0] < A.shape[1])[2][-1]


def principal_axes(centred):
    """(spreads, axes as rows) of centred points, largest first: the SVD; for many points the
    eigen-decomposition of the 3 x 3 scatter matrix."""
    if len(centred) > 1000:
        values, vectors = np.linalg.eigh(centred.T @ centred)
        return np.sqrt(np.clip(values[::-1], 0.0, None)), vectors[:, ::-1].T
    _, spread, Vt = np.linalg.svd(centred, full_matrices=False)
    return spread, Vt


def rq(M):
    """M = K Q with K upper triangular (positive diagonal) and Q orthogonal (the notes' RQ)."""
    Q, R = np.linalg.qr(M[::-1].T)  # the QR of the row-reversed transpose, reversed back
    K = R.T[::-1, ::-1]
    Q = Q.T[::-1]
    d = np.diag(K)
    S = np.sign(d) + (d == 0)
    return K * S, Q * S[:, None]


def orthonormal(M):
    """The rotation nearest to M (the notes' "imposing orthonormality": U V^T of its SVD)."""
    U, _, Vt = np.linalg.svd(M)
    R = U @ Vt
    if np.linalg.det(R) < 0:
        R = U @ np.diag([1.0, 1.0, -1.0]) @ Vt
    return R


def _linear_map(src, x):
    """The 3 x k matrix G (k = src's dimension + 1) with x ~ G [src; 1], by the normalized DLT:
    for each point, M^T g_1 - u M^T g_3 = 0 and M^T g_2 - v M^T g_3 = 0 (one pair of rows), the
    null vector of the stacked rows by the SVD, and the normalizations undone."""
    (Ns, _, sn), (_, Nx_inv, xn) = _similarity(src), _similarity(x)
    m, k = sn.shape
    A = np.zeros((2 * m, 3 * k))
    A[0::2, 0:k] = sn
    A[0::2, 2 * k :] = -xn[:, 0:1] * sn
    A[1::2, k : 2 * k] = sn
    A[1::2, 2 * k :] = -xn[:, 1:2] * sn
    return Nx_inv @ _null_vector(A).reshape(3, k) @ Ns


def _from_dlt(P, x, _Vt=None, focal=None):
    """Camera from the 3 x 4 projection matrix of the normalized DLT ("Compute P: Linear Method")."""
    Pm = _linear_map(P, x)
    M = Pm[:, :3]
    if np.linalg.det(M) < 0:
        Pm, M = -Pm, -M
    K, R = rq(M)
    K = K / K[2, 2]
    C = -np.linalg.solve(M, Pm[:, 3])
    f = 0.5 * (K[0, 0] + K[1, 1])  # square pixels were asked for: the mean of the two
    # R is the orthogonal factor of the RQ, a rotation: det M > 0 and K's diagonal is positive.
    if np.mean((P - C) @ R[2]) < 0:  # the points are in front of the camera
        raise ValueError("initialize: the DLT put the points behind the camera (degenerate set)")
    return (f if focal is None else float(focal)), R, C


def _from_homography(P, x, Vt, focal):
    """Camera from the plane-to-image homography H = K [r1 r2 t] ("Calibration with Planar Object")."""
    c = P.mean(axis=0)
    e1, e2 = Vt[0], Vt[1]
    E = np.stack([e1, e2, np.cross(e1, e2)])  # world -> plane frame, a rotation
    ab = (P - c) @ E[:2].T
    H = _linear_map(ab, x)
    h1, h2 = H[:, 0], H[:, 1]
    if focal is None:
        # r1 . r2 = 0 and |r1| = |r2| with K = diag(f, f, 1): two linear equations in z = 1/f^2.
        a = np.array([h1[0] * h2[0] + h1[1] * h2[1], h1[0] ** 2 + h1[1] ** 2 - h2[0] ** 2 - h2[1] ** 2])
        b = np.array([h1[2] * h2[2], h1[2] ** 2 - h2[2] ** 2])
        z = -float(a @ b) / float(a @ a) if a @ a > 0 else 0.0
        scale = max(np.abs(x).max(), 1.0)
        if not z > 1.0 / (1e4 * scale) ** 2:
            raise ValueError(
                "initialize: the plane is seen face-on, which leaves the focal length undetermined: give a focal length"
            )
        focal = 1.0 / np.sqrt(z)
    Kinv = np.diag([1.0 / focal, 1.0 / focal, 1.0])
    B = Kinv @ H
    lam = 2.0 / (np.linalg.norm(B[:, 0]) + np.linalg.norm(B[:, 1]))
    if B[2, 2] * lam < 0:  # the plane's centre is in front of the camera
        lam = -lam
    r1, r2, t = lam * B[:, 0], lam * B[:, 1], lam * B[:, 2]
    Rp = orthonormal(np.column_stack([r1, r2, np.cross(r1, r2)]))
    R = Rp @ E
    C = c - R.T @ t
    return float(focal), R, C


def initialize_orthographic(points, targets, principal_point, aspect: float = 1.0, position=None) -> Camera:
    """An orthographic Camera that sees `points` at `targets` (pixels), from the correspondences
    alone (calibration notes, "Camera Calibration under Weak Perspective Projection"): in
    coordinates relative to the centroids, the image is M (P - P_bar) with M = s [r1; r2], 2 x 3,
    found by linear least squares; s = |m_i| and r_i = m_i / |m_i|, the rotation made orthonormal.
    For points on one plane M is known only in it: the components along the normal follow from
    r1 . r2 = 0 and |r1| = |r2| (of the two mirror solutions, which an orthographic image cannot
    tell apart, the first). The distance along the view, which the image cannot see, is taken
    from `position` (default: 10 spreads in front of the points). Raises ValueError when the
    points cannot fix a camera (fewer than 3, or all on one line)."""
    P = np.asarray(points, dtype=float)
    T = np.asarray(targets, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or T.shape != (len(P), 2) or len(P) < 3:
        raise ValueError("initialize_orthographic needs 3 or more (m, 3) points and (m, 2) targets")
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(T))):
        raise ValueError("initialize_orthographic needs finite points and targets")
    x = np.column_stack([T[:, 0], T[:, 1] / aspect])  # s (X, Y) + offset, square pixels
    p_bar, x_bar = P.mean(axis=0), x.mean(axis=0)
    Pc, xc = P - p_bar, x - x_bar  # relative coordinates (notes)
    spread, Vt = principal_axes(Pc)
    if spread[0] == 0.0 or spread[1] <= PLANAR * spread[0]:
        raise ValueError("initialize_orthographic needs points that are not all on one line")
    if len(P) >= 4 and spread[2] > NEAR_PLANAR * spread[0]:
        M = np.linalg.lstsq(Pc, xc, rcond=None)[0].T  # (2, 3): x' = M P'
    else:
        E = Vt[:2]  # the plane's axes
        normal = np.cross(E[0], E[1])
        (p1, q1), (p2, q2) = np.linalg.lstsq(Pc @ E.T, xc, rcond=None)[0].T
        # |m1| = |m2| and m1 . m2 = 0 with m_i = (p_i, q_i, k_i) in (e1, e2, n): k1^2 - k2^2 = d, k1 k2 = -c
        c, d = p1 * p2 + q1 * q2, (p2 * p2 + q2 * q2) - (p1 * p1 + q1 * q1)
        k1 = np.sqrt(max(0.5 * (d + np.hypot(d, 2.0 * c)), 0.0))
        k2 = -c / k1 if k1 > 1e-12 * (abs(d) + abs(c) + 1e-300) else np.sqrt(max(-d, 0.0))
        M = np.array([p1 * E[0] + q1 * E[1] + k1 * normal, p2 * E[0] + q2 * E[1] + k2 * normal])
    n1, n2 = np.linalg.norm(M, axis=1)
    if not (n1 > 0.0 and n2 > 0.0):
        raise ValueError("initialize_orthographic: the targets do not spread: no scale fits them")
    s = 0.5 * (n1 + n2)
    r1, r2 = M[0] / n1, M[1] / n2
    R = orthonormal(np.stack([r1, r2, np.cross(r1, r2)]))
    # At the centroid: x_bar = s R_12 (p_bar - C) + pp, so R_12 C = R_12 p_bar - (x_bar - pp) / s.
    pp = np.array([principal_point[0], principal_point[1] / aspect])
    across = R[:2] @ p_bar - (x_bar - pp) / s
    along = R[2] @ p_bar - 10.0 * spread[0] / np.sqrt(len(P)) if position is None else R[2] @ np.asarray(position)
    C = R.T @ np.array([across[0], across[1], along])
    return Camera(float(s), tuple(principal_point), quaternion.from_matrix(R), tuple(C), aspect, "orthographic")


def initialize_lines(points, targets, principal_point, aspect=1.0, focal=None, *, edges=None, directions=None,
                     edge_weights=None, direction_weights=None, start=None,
                     solve_principal_point=False) -> tuple:  # fmt: skip
    """(Camera, warnings) from point, edge and direction pins together: every start the pins
    allow -- the DLT over point and edge pins (from_dlt_lines), the points' own initialize, the
    closed form from the directions with the position from the points and edges
    (core.vanishing) -- and the one whose point, edge and direction residuals are smallest.
    principal_point None, or solve_principal_point: from three orthogonal directions (the
    orthocentre) when they fix it (else the given one; None is then an error).
    start: a Camera the direction sign rule measures "nearest" against and whose position stays
    when nothing sees it (default: none, the origin). warnings: Warning items of the start used
    (parallel_lines, direction_sign_ambiguous). Raises ValueError when no start is possible."""
    P = np.zeros((0, 3)) if points is None else np.asarray(points, dtype=float).reshape(-1, 3)
    T = np.zeros((0, 2)) if targets is None else np.asarray(targets, dtype=float).reshape(-1, 2)
    E = None if edges is None else _pairs(edges, 3, "edges")
    D = None if directions is None else _pairs(directions, 2, "directions", first=3)
    if len(P) != len(T) or not (np.isfinite(P).all() and np.isfinite(T).all()):
        raise ValueError("initialize needs (m, 3) finite points and (m, 2) finite targets")
    pp = principal_point
    E = _active(E, edge_weights)
    D, direction_weights = _active(D, direction_weights), _active_weights(direction_weights)
    if pp is None and D is None:
        raise ValueError("initialize needs a principal point (or three directions to find it)")
    candidates, errors, warnings = [], [], []
    from_directions = False
    if D is not None:
        try:
            s = start_from_directions(
                D[0], D[1], pp, aspect, weights=direction_weights, focal=focal,
                solve_principal_point=solve_principal_point, points=P, targets=T, edges=E, start=start,
            )  # fmt: skip
            candidates.append(Camera(s.focal, s.principal_point, quaternion.from_matrix(s.rotation), tuple(s.position),
                                     aspect))  # fmt: skip
            warnings.append(s.warnings)
            from_directions = True
            pp = s.principal_point
        except ValueError as e:
            errors.append(e)
    if pp is None:
        raise errors[-1] if errors else ValueError("initialize: the directions do not fix the principal point")
    if E is not None:
        try:
            f, R, C = from_dlt_lines(P, T, E, pp, aspect, focal)
            candidates.append(Camera(f, tuple(pp), quaternion.from_matrix(R), tuple(C), aspect))
            warnings.append(())
        except (ValueError, np.linalg.LinAlgError) as e:
            errors.append(e)
    if len(P) >= 4:  # the points' own start (a plane among them too), the edges then only score it
        try:
            candidates.append(initialize(P, T, pp, aspect, focal))
            warnings.append(())
        except (ValueError, np.linalg.LinAlgError) as e:
            errors.append(e)
    if not candidates:
        raise errors[-1] if errors else ValueError("initialize: these pins fix no camera")
    costs = [_line_cost(c, P, T, E, D) for c in candidates]
    best = int(np.argmin(costs))
    found = list(warnings[best])
    if best != 0 and from_directions:  # what the lines themselves show holds for any start
        found += [w for w in warnings[0] if w.code == PARALLEL_LINES]
    return candidates[best], tuple(found)


def _active(pins, weights):
    """The rows of a pin pair with a weight above 0 (all of them without weights); None for none."""
    if pins is None or weights is None:
        return pins
    on = np.asarray(weights, dtype=float) > 0.0
    return (pins[0][on], pins[1][on]) if on.any() else None


def _active_weights(weights):
    if weights is None:
        return None
    w = np.asarray(weights, dtype=float)
    return w[w > 0.0]


def _pairs(value, n, name, first=None):
    """(A, B) of a pin pair argument: A (k, 2, first or n) or (k, first), B (k, 2, 2), finite."""
    try:
        A, B = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (3D part, image segments)") from None
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(-1, 2, 2)
    A = A.reshape(-1, first) if first else A.reshape(-1, 2, n)
    if len(A) != len(B) or not (np.isfinite(A).all() and np.isfinite(B).all()):
        raise ValueError(f"{name}: the two parts must match row for row and be finite")
    return A, B


def _line_cost(camera, P, T, E, D) -> float:
    """The sum of squared pixel residuals of the point, edge and direction pins at `camera`
    (inf when a point or an edge endpoint is at or behind it)."""
    cost = 0.0
    for X in ([P] if len(P) else []) + ([E[0].reshape(-1, 3)] if E is not None else []):
        if not (camera.to_camera(X)[:, 2] > 0).all():
            return np.inf
    if len(P):
        d = (camera.project(P) - T).ravel()
        cost += float(d @ d)
    if E is not None:
        d = line_pins.edge_distances(camera, *E).ravel()
        cost += float(d @ d)
    if D is not None:
        d = line_pins.direction_distances(camera, *D).ravel()
        cost += float(d @ d)
    return cost


def from_dlt_lines(P, T, edges, principal_point, aspect=1.0, focal=None):
    """(f, R, C) from the normalized DLT over point pins and edge pins together: a point gives the
    two rows of "Compute P: Linear Method", an endpoint X of an edge on image line l the one row
    l^T P X = 0 ("Camera Calibration using Lines", eq. 1), so 11 equations or more fix P; Hartley's
    normalization ("Data Normalization") of the 3D points and of the image points and lines (l'
    = N^-T l); then RQ as in _from_dlt. The 3D points must not all lie on one plane."""
    ends, lines = edges
    X3 = np.vstack([P, ends.reshape(-1, 3)])
    pp, scale = np.asarray(principal_point, dtype=float), np.array([1.0, aspect])
    x = (T - pp) / scale  # square, centred image coordinates
    xl = (lines.reshape(-1, 2) - pp) / scale
    if 2 * len(P) + 2 * len(ends) < 11:
        raise ValueError("initialize needs 11 equations: point pins give 2 each, edge pins 2 each")
    spread = np.linalg.svd(X3 - X3.mean(axis=0), compute_uv=False)
    if not spread[-1] > PLANAR * spread[0]:
        raise ValueError("initialize: the DLT needs points and edges that are not all on one plane")
    Ns, _, Xn = _similarity(X3)
    Nx, Nx_inv, _ = _similarity(np.vstack([x, xl]))
    xn = x @ Nx[:2, :2].T + Nx[:2, 2]
    ln = (xl @ Nx[:2, :2].T + Nx[:2, 2]).reshape(-1, 2, 2)
    L = line_pins.image_lines(ln)
    m, k = len(P), len(ends)
    A = np.zeros((2 * m + 2 * k, 12))
    Xp = Xn[:m]
    A[0 : 2 * m : 2, 0:4] = Xp
    A[0 : 2 * m : 2, 8:12] = -xn[:, 0:1] * Xp
    A[1 : 2 * m : 2, 4:8] = Xp
    A[1 : 2 * m : 2, 8:12] = -xn[:, 1:2] * Xp
    Xe = Xn[m:].reshape(k, 2, 4)
    for e in (0, 1):  # l^T P X = sum_i l_i (p_i . X)
        rows = A[2 * m + e :: 2]
        for i in range(3):
            rows[:, 4 * i : 4 * i + 4] = L[:, i : i + 1] * Xe[:, e]
    Pm = Nx_inv @ _null_vector(A).reshape(3, 4) @ Ns
    M = Pm[:, :3]
    if np.linalg.det(M) < 0:
        Pm, M = -Pm, -M
    K, R = rq(M)
    C = -np.linalg.solve(M, Pm[:, 3])
    f = 0.5 * (K[0, 0] + K[1, 1]) / K[2, 2]
    f = f if focal is None else float(focal)
    # The principal point is known (0 here): the rotation nearest K0^-1 M with K0 = diag(f, f, 1)
    # rather than RQ's, which absorbs the DLT's own principal point ("imposing orthonormality").
    R = orthonormal(np.diag([1.0 / f, 1.0 / f, 1.0]) @ M / K[2, 2])
    if np.mean((X3 - C) @ R[2]) < 0:
        raise ValueError("initialize: the DLT put the pins behind the camera (degenerate set)")
    return f, R, C
