"""Unit quaternions (w, x, y, z), Hamilton product, for world-to-camera rotations.

Convention (as scipy documents its own, but scalar first): q = (w, x, y, z) with
|q| = 1 rotates a vector v to q . (0, v) . conj(q); `to_matrix(q) @ v` is the same thing.
"""

from __future__ import annotations

import math

import numpy as np


def multiply(a, b):
    """Hamilton product a . b of two quaternions given as (w, x, y, z) sequences."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def normalize(q):
    """q / |q| as a tuple of floats; raises ValueError for a zero or non-finite quaternion."""
    w, x, y, z = (float(c) for c in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not math.isfinite(n) or n == 0.0:
        raise ValueError(f"rotation quaternion must be finite and non-zero, got {tuple(q)!r}")
    return (w / n, x / n, y / n, z / n)


def unit(q):
    """q / |q| for a quaternion known to be finite and near unit length (the hot path)."""
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return (w / n, x / n, y / n, z / n)


def exp_map(omega):
    """exp((0, omega) / 2): the unit quaternion of the rotation vector omega (Sec. 3.1)."""
    ox, oy, oz = omega
    angle = math.sqrt(ox * ox + oy * oy + oz * oz)
    half = 0.5 * angle
    # sin(half)/angle, with its Taylor series near zero so tiny steps stay exact.
    s = math.sin(half) / angle if angle > 1e-8 else 0.5 - angle * angle / 48.0
    return (math.cos(half), ox * s, oy * s, oz * s)


def log_map(q):
    """Inverse of exp_map: the rotation vector (angle * axis) of unit quaternion q, angle in [0, pi]."""
    w, x, y, z = normalize(q)
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    v = math.sqrt(x * x + y * y + z * z)
    angle = 2.0 * math.atan2(v, w)
    s = angle / v if v > 1e-12 else 2.0
    return np.array([x * s, y * s, z * s])


def to_matrix(q) -> np.ndarray:
    """3x3 rotation matrix of the unit quaternion q (Sec. 2.1, transposed to act on column vectors)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def from_matrix(m) -> tuple:
    """Unit quaternion (w >= 0) of a rotation matrix (Shepperd's method, the largest pivot)."""
    m = np.asarray(m, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = (0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s)
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = ((m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s)
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s)
    q = normalize(q)
    return q if q[0] >= 0.0 else tuple(-c for c in q)


def angle_between(a, b) -> float:
    """The angle in radians of the rotation that takes unit quaternion a to b.

    4 atan2(|a - b|, |a + b|) (b's sign taken so that a . b >= 0): for unit quaternions
    |a - b| = 2 sin(angle / 4) and |a + b| = 2 cos(angle / 4), exact to round-off at every angle.
    The textbook 2 acos(a . b) cannot tell an angle below 3e-8 rad from zero (one ulp of a . b near
    1 is that much), so it reported 3e-8 or 0 for the same camera depending on the last bit."""
    a, b = np.array(normalize(a)), np.array(normalize(b))
    if a @ b < 0.0:
        b = -b
    return 4.0 * math.atan2(float(np.linalg.norm(a - b)), float(np.linalg.norm(a + b)))


# The same on (F, 4) stacks of quaternions (core.views' F cameras at once).


def to_matrices(q):
    """(F, 3, 3) R(q) of (F, 4) unit quaternions (w, x, y, z), world to camera (Sec. 2.1)."""
    w, x, y, z = q.T
    R = np.empty((len(q), 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - w * z)
    R[:, 0, 2] = 2 * (x * z + w * y)
    R[:, 1, 0] = 2 * (x * y + w * z)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - w * x)
    R[:, 2, 0] = 2 * (x * z - w * y)
    R[:, 2, 1] = 2 * (y * z + w * x)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def multiply_stacks(a, b):
    """Hamilton products a . b of (F, 4) stacks."""
    aw, ax, ay, az = a.T
    bw, bx, by, bz = b.T
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], axis=1)  # fmt: skip


def turned_stacks(q, omega):
    """exp(omega / 2) . q for (F, 3) omega in the camera frame, normalised (Sec. 4.1's update)."""
    angle = np.sqrt((omega * omega).sum(axis=1))
    half = 0.5 * angle
    small = angle <= 1e-8
    k = np.where(small, 0.5 - angle * angle / 48.0, np.sin(half) / np.where(small, 1.0, angle))
    e = np.concatenate([np.cos(half)[:, None], omega * k[:, None]], axis=1)
    out = multiply_stacks(e, q)
    return out / np.sqrt((out * out).sum(axis=1))[:, None]


def log_stacks(q):
    """(F, 3) rotation vectors (angle x axis, angle in [0, pi]) of (F, 4) unit quaternions (Sec. 3.1's log)."""
    q = np.where(q[:, :1] < 0.0, -q, q)
    v = q[:, 1:]
    s = np.sqrt((v * v).sum(axis=1))
    angle = 2.0 * np.arctan2(s, q[:, 0])
    factor = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    return v * factor[:, None]
