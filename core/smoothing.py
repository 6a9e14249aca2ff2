"""The smoothing residual kind of a joint solve over the frames of one shot (issue 11): rows on the
second differences of the cameras from frame to frame, weighed so that a second difference of
0.001 (of the distance to the pins for the position, in radians for the rotation, of the focal
length for a zoom's focal) counts as a 1 px residual at smoothing 1. Each row touches the pose
blocks (and own focal) of three consecutive views: its Jacobian is three (F - 2, 7, b) bands,
which the block-arrowhead system takes as its pentadiagonal part (core.arrowhead).
"""

from __future__ import annotations

import numpy as np

from . import quaternion

UNIT = 1e-3  # the second difference that weighs as a 1 px residual at smoothing 1 (issue 11)
NAME = "smoothing"
EQUATIONS = 7  # per inner frame: position 3, rotation 3, focal 1


def rows(setup, x, jacobian: bool):
    """The smoothing cost and, with `jacobian`, its rows: (cost, (Ja, Jb, Jc, e)), e (F - 2, 7) the
    second differences at views 1 .. F - 2 (position 3, rotation 3, focal 1, in issue 11's units)
    and Ja, Jb, Jc (F - 2, 7, b) their derivatives over views i - 1, i, i + 1 (scaled columns)."""
    C, q, f = x["C"], x["q"], x["f"]
    n = setup.F - 2
    e = np.zeros((n, 7))
    if setup.smooth_position:
        e[:, :3] = setup.k_position[:, None] * (C[:-2] - 2.0 * C[1:-1] + C[2:])
        # phi_j = log(R_{j+1} R_j^T), the turn from view j to j + 1; d2 rotation = phi_i - phi_{i-1}
        phi = quaternion.log_stacks(quaternion.multiply_stacks(q[1:], q[:-1] * np.array([1.0, -1.0, -1.0, -1.0])))
        e[:, 3:6] = setup.k_rotation * (phi[1:] - phi[:-1])
    if setup.smooth_focal:
        e[:, 6] = setup.k_focal * (f[:-2] - 2.0 * f[1:-1] + f[2:])
    mask = setup.chain_mask  # issue 21: no row across two chains (core.views)
    if mask is not None:
        e *= mask[:, None]
    cost = float((e * e).sum())
    if not jacobian:
        return cost, None
    b = setup.b
    own = setup.own
    Ja, Jb, Jc = (np.zeros((n, 7, b)) for _ in range(3))
    inv = setup.inv_view
    if setup.smooth_position:
        if own.at("position") is not None:
            for a in range(3):  # a loop over the three axes, not over views
                j = own.at("position") + a
                Ja[:, a, j] = setup.k_position * inv[:-2, j]
                Jb[:, a, j] = -2.0 * setup.k_position * inv[1:-1, j]
                Jc[:, a, j] = setup.k_position * inv[2:, j]
        if own.at("rotation") is not None:
            # log(exp(a) D exp(-c)) = phi + J_l^-1 a - J_r^-1 c: view j + 1 turns D_j on the left, view j on the right
            L = left_jacobian_inverse(phi)
            Lt = np.swapaxes(L, 1, 2)
            j = own.at("rotation")
            kr = setup.k_rotation
            # e_i = phi_i - phi_{i-1}; phi_i depends on views i (right) and i + 1 (left)
            Jc[:, 3:6, j : j + 3] = kr * L[1:] * inv[2:, None, j : j + 3]
            Jb[:, 3:6, j : j + 3] = -kr * (Lt[1:] + L[:-1]) * inv[1:-1, None, j : j + 3]
            Ja[:, 3:6, j : j + 3] = kr * Lt[:-1] * inv[:-2, None, j : j + 3]
    if setup.smooth_focal:
        j = own.at("focal")
        Ja[:, 6, j] = setup.k_focal * inv[:-2, j]
        Jb[:, 6, j] = -2.0 * setup.k_focal * inv[1:-1, j]
        Jc[:, 6, j] = setup.k_focal * inv[2:, j]
    if mask is not None:
        for J in (Ja, Jb, Jc):
            J *= mask[:, None, None]
    return cost, (Ja, Jb, Jc, e)


def _skew(v):
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


def left_jacobian_inverse(phi):
    """(n, 3, 3) J_l^-1(phi) of SO(3): log(exp(a) exp(phi)) = phi + J_l^-1(phi) a + O(a^2)
    (Barfoot, "State Estimation for Robotics", Sec. 7.1.5); J_r^-1(phi) is its transpose."""
    theta = np.sqrt((phi * phi).sum(axis=1))
    small = theta < 1e-4
    t = np.where(small, 1.0, theta)
    c = np.where(small, 1.0 / 12.0 + theta * theta / 720.0, 1.0 / (t * t) - (1.0 + np.cos(t)) / (2.0 * t * np.sin(t)))
    S = _skew(phi)
    return np.eye(3) - 0.5 * S + c[:, None, None] * (S @ S)
