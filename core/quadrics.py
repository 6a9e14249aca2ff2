"""Three quadrics in three unknowns, batched over samples: all real (x, y, z) with q_k(x, y, z) = 0,
k = 1, 2, 3 (at most 8, Bezout), the step P4Pf's minimal solver reduces to (core.p4pf; PoseLib
solves the same system with its re3q3, after Larsson, Kukelova & Zheng 2017, "Making minimal
solvers for absolute pose estimation compact and robust", ICCV).

The elimination here is a hidden-variable resultant. One unknown, h, is hidden (per sample the one
whose two companions' square and cross terms are best conditioned); the three equations solved
linearly for p^2, pq and q^2 give p^2 = U0 + V0 p + W0 q, pq = U1 + V1 p + W1 q, q^2 = U2 + V2 p +
W2 q with U quadratic and V, W linear in h. Their consistency, E1: p (pq) = q (p^2) and E2: q (pq)
= p (q^2), and E3 = q E1, each reduced by the same rules, are three equations linear in (1, p, q)
(p E1 would leave them dependent for every h): a 3 x 3 matrix E(h) whose determinant, of degree 8
in h, vanishes at the solutions. Its coefficients come from its values at the 9th roots of unity
(a discrete Fourier transform: well conditioned, and no polynomial products), its real roots from
the eigenvalues of the companion matrix (numpy's eigvals over the batch), (1, p, q) from E(h)'s
null vector, then Newton steps on the three quadrics.

Coefficients are in the monomial order MONOMIALS.
"""

from __future__ import annotations

import numpy as np

from .gufuncs import det as _det
from .gufuncs import solve as _solve

MONOMIALS = ("xx", "xy", "xz", "yy", "yz", "zz", "x", "y", "z", "1")
SOLUTIONS = 8
DEGREE = 8  # of the resultant in the hidden unknown
_NEWTON = 3
_SLOW = 8  # more Newton steps for the roots of a cluster
NEAR_REAL = 0.01  # the imaginary part, relative, up to which a root is taken as a real one blurred
_EXPONENTS = [(2, 0, 0), (1, 1, 0), (1, 0, 1), (0, 2, 0), (0, 1, 1), (0, 0, 2),
              (1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, 0)]  # MONOMIALS' powers of x, y, z
# The three choices of the hidden unknown h, each with its two companions (p, q).
_ORDERS = np.array([(0, 1, 2), (1, 0, 2), (2, 0, 1)])
_NODES = np.exp(2j * np.pi * np.arange(DEGREE + 1) / (DEGREE + 1))  # the 9th roots of unity
# The symmetric 4 x 4 form of a quadric in (x, y, z, 1): which monomial each entry holds, and its share.
_SYM_INDEX = np.array([[0, 1, 2, 6], [1, 3, 4, 7], [2, 4, 5, 8], [6, 7, 8, 9]])
_SYM_SHARE = np.where(np.eye(4, dtype=bool), 1.0, 0.5)
# ... and back: each monomial's entry of the symmetric form, and its factor
_MONOMIAL_ROW = np.array([0, 0, 0, 1, 1, 2, 0, 1, 2, 3])
_MONOMIAL_COL = np.array([0, 1, 2, 1, 2, 2, 3, 3, 3, 3])
_MONOMIAL_WEIGHT = np.array([1.0, 2.0, 2.0, 1.0, 2.0, 1.0, 2.0, 2.0, 2.0, 1.0])


def _turn(w, x, y, z) -> np.ndarray:
    """The 4 x 4 homogeneous map of the rotation of the quaternion (w, x, y, z) (normalised)."""
    n = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    T = np.eye(4)
    T[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                 [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                 [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]  # fmt: skip
    return T


# The turns of the unknowns tried: none, and three fixed ones far from it and from each other.
_TURNS = np.array([np.eye(4), _turn(0.8, 0.3, -0.5, 0.1), _turn(0.4, -0.6, 0.2, 0.7), _turn(0.2, 0.5, 0.6, -0.6)])


def _reindex(order) -> list:
    """For unknowns renamed (h, p, q) = (v[order[0]], v[order[1]], v[order[2]]): the column of each
    monomial of (h, p, q), in MONOMIALS' order, among the coefficients of (x, y, z)."""
    out = []
    for e in _EXPONENTS:
        old = [0, 0, 0]
        for new_axis, power in enumerate(e):
            old[order[new_axis]] += power
        out.append(_EXPONENTS.index(tuple(old)))
    return out


_COLUMNS = np.array([_reindex(o) for o in _ORDERS])  # (3, 10)


@np.errstate(all="ignore")
def solve_quadrics(coefficients) -> tuple:
    """All real solutions of three quadrics per sample: coefficients (B, 3, 10) in MONOMIALS' order.
    Returns (solutions (B, 8, 3), valid (B, 8)): each valid row a real root to the arithmetic's
    precision (Newton-polished), the rest unused (0)."""
    C = np.asarray(coefficients, dtype=float)
    C = C / np.abs(C).max(axis=2, keepdims=True)  # each equation to unit size
    B = len(C)
    S = C[:, :, _SYM_INDEX] * _SYM_SHARE  # (B, 3, 4, 4): q_k = v^T S_k v, v = (x, y, z, 1)
    # The unknowns turned (v = T v', T one of _TURNS) and renamed (h, p, q): per sample the choice
    # whose p^2, pq, q^2 columns are best conditioned (PoseLib's re3q3 turns at random when none is).
    St = _TURNS.transpose(0, 2, 1)[None, :, None] @ S[:, None] @ _TURNS[None, :, None]  # (B, T, 3, 4, 4)
    Ct = St[..., _MONOMIAL_ROW, _MONOMIAL_COL] * _MONOMIAL_WEIGHT  # (B, T, 3, 10)
    squares = Ct[:, :, :, _COLUMNS[:, 3:6]].transpose(0, 1, 3, 2, 4)  # (B, T, 3 orders, 3 eqs, 3)
    score = np.abs(_det(squares)).reshape(B, -1)
    choice = np.argmax(score, axis=1)
    turn, name = np.divmod(choice, len(_ORDERS))
    Cp = np.take_along_axis(Ct[np.arange(B), turn], _COLUMNS[name][:, None, :], axis=2)  # (B, 3, 10) in (h, p, q)
    inverse, det_a = _inverse3(Cp[:, :, 3:6])
    singular = ~(np.abs(det_a) > 1e-14)
    Pm = -inverse @ Cp[:, :, [0, 1, 2, 6, 7, 8, 9]]  # (B, 3, 7): rows p^2, pq, q^2 over h^2, hp, hq, h, p, q, 1

    # det E at the 9th roots of unity, its coefficients by the DFT, its real roots
    coefficients = np.fft.fft(_resultant(Pm, _NODES[None, :]), axis=1).real / (DEGREE + 1)
    h, real = real_roots(coefficients)  # (B, 8)
    E = _matrix(Pm, h)  # 3 x 3 entries, each (B, 8)
    # (1, p, q): E's null vector, the largest of the cross products of its rows
    crosses = [_cross3(E[i], E[j]) for i, j in ((0, 1), (0, 2), (1, 2))]
    first = np.stack([c[0] for c in crosses])
    best = np.argmax(np.abs(first), axis=0)[None]
    n0, n1, n2 = (np.take_along_axis(np.stack([c[k] for c in crosses]), best, axis=0)[0] for k in range(3))
    hpq = np.stack([h, n1 / n0, n2 / n0], axis=-1)  # (B, 8, 3)

    order = _ORDERS[name]  # (B, 3): the turned axis of h, p and q
    turned = np.empty_like(hpq)
    np.put_along_axis(turned, np.broadcast_to(order[:, None, :], hpq.shape), hpq, axis=2)
    xyz = turned @ _TURNS[turn, :3, :3].transpose(0, 2, 1)  # v = T v'
    xyz, residual = _newton(S, xyz)
    size = np.abs(xyz).max(axis=2)
    valid = real & ~singular[:, None] & np.isfinite(xyz).all(axis=2) & (residual <= 1e-8 * (1.0 + size) ** 2)
    return np.where(valid[..., None], xyz, 0.0), valid


def _polynomials(Pm, h) -> tuple:
    """U_k, V_k, W_k (k = 0, 1, 2) at h (B, S): p^2, pq, q^2 = U_k + V_k p + W_k q."""
    P = Pm[:, :, :, None]
    U = P[:, :, 6] + (P[:, :, 3] + P[:, :, 0] * h[:, None]) * h[:, None]
    V = P[:, :, 4] + P[:, :, 1] * h[:, None]
    W = P[:, :, 5] + P[:, :, 2] * h[:, None]
    return U[:, 0], U[:, 1], U[:, 2], V[:, 0], V[:, 1], V[:, 2], W[:, 0], W[:, 1], W[:, 2]


def _matrix(Pm, h) -> list:
    """E(h) as rows of entries (B, S): E1 = p (pq) - q (p^2), E2 = q (pq) - p (q^2), E3 = q E1, each
    reduced to coefficients of (1, p, q) by the rules p^2, pq, q^2 = U + V p + W q."""
    U0, U1, U2, V0, V1, V2, W0, W1, W2 = _polynomials(Pm, h)
    e10 = V1 * U0 + (W1 - V0) * U1 - W0 * U2
    e11 = U1 + W1 * V1 - W0 * V2
    e12 = V1 * W0 + (W1 - V0) * W1 - W0 * W2 - U0
    e20 = (V1 - W2) * U1 + W1 * U2 - V2 * U0
    e21 = (V1 - W2) * V1 + W1 * V2 - V2 * V0 - U2
    e22 = V1 * W1 - V2 * W0 + U1
    e30 = e11 * U1 + e12 * U2
    e31 = e11 * V1 + e12 * V2
    e32 = e10 + e11 * W1 + e12 * W2
    return [(e10, e11, e12), (e20, e21, e22), (e30, e31, e32)]


def _resultant(Pm, h) -> np.ndarray:
    """det E(h) (B, S)."""
    (a, b, c), (d, e, f), (g, k, m) = _matrix(Pm, np.broadcast_to(h, (len(Pm), h.shape[-1])))
    return a * (e * m - f * k) - b * (d * m - f * g) + c * (d * k - e * g)


def _cross3(a, b) -> tuple:
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


def _inverse3(A) -> tuple:
    """(the inverses of A (B, 3, 3), their determinants); a singular A gives inf or nan entries."""
    c0, c1, c2 = A[:, :, 0].T, A[:, :, 1].T, A[:, :, 2].T  # columns, each (3, B)
    r0, r1, r2 = _cross3(c1, c2), _cross3(c2, c0), _cross3(c0, c1)  # rows of the adjugate
    det = c0[0] * r0[0] + c0[1] * r0[1] + c0[2] * r0[2]
    adj = np.array([r0, r1, r2]).transpose(2, 0, 1)  # (B, 3, 3)
    return adj / det[:, None, None], det


def _newton(S, v) -> tuple:
    """Newton on the quadrics v~^T S_k v~ (S (B, 3, 4, 4), v~ = (v, 1)) from each v (B, K, 3): _NEWTON
    steps for all, then up to _SLOW more for those close to a root but not yet on it (a cluster of
    roots converges slowly); the solutions and their largest residual (B, K)."""
    B, K, _ = v.shape
    v, r = _newton_steps(S, v, _NEWTON)
    slow = (r > 1e-12) & (r < 1e-4)
    if slow.any():
        b, k = np.nonzero(slow)
        w, q = _newton_steps(S[b], v[b, k][:, None, :], _SLOW)
        v[b, k], r[b, k] = w[:, 0], q[:, 0]
    return v, r


def _newton_steps(S, v, steps) -> tuple:
    """`steps` Newton steps on the quadrics S (B, 3, 4, 4) from v (B, K, 3) (the Jacobian 2 S_k v~), a
    step kept where finite; v and the largest residual (B, K)."""
    B, K, _ = v.shape
    St = S.reshape(B, 12, 4).transpose(0, 2, 1)  # (B, 4, 12)
    ones = np.ones((B, K, 1))
    for step in range(steps + 1):
        w = np.concatenate([v, ones], axis=-1)  # (B, K, 4)
        Sw = (w @ St).reshape(B, K, 3, 4)
        r = (Sw * w[..., None, :]).sum(axis=-1)  # (B, K, 3)
        if step == steps:
            break
        delta = _solve(2.0 * Sw[..., :3], r)  # the Jacobian: rows the equations; NaN where singular
        v = np.where(np.isfinite(delta), v - delta, v)
    return v, np.abs(r).max(axis=-1)


def real_roots(p) -> tuple:
    """The real roots of polynomials p (B, n + 1), coefficients in increasing powers: (roots (B, n),
    real (B, n)), from the eigenvalues of each companion matrix (a leading coefficient that vanishes
    leaves roots at infinity: not real), each polished by two Newton steps on p. Complex roots
    within NEAR_REAL of the real axis count, as their real part (one of each pair): candidates."""
    B, n1 = p.shape
    n = n1 - 1
    lead = p[:, -1]
    dropped = ~(np.abs(lead) > 1e-13 * np.abs(p).max(axis=1))
    companion = np.zeros((B, n, n))
    companion[:, 1:, :-1] = np.eye(n - 1)
    companion[:, :, -1] = -p[:, :-1] / np.where(dropped, 1.0, lead)[:, None]
    companion[dropped] = np.eye(n)
    roots = np.linalg.eigvals(companion)
    x = roots.real
    # A cluster of roots is ill-conditioned: a real root in one can come out a complex pair. The
    # real part of a pair with a small imaginary part is kept (once) for Newton to decide.
    real = (roots.imag >= 0.0) & (np.abs(roots.imag) <= NEAR_REAL * (1.0 + np.abs(x)))
    dp = p[:, 1:] * np.arange(1, n1)
    for _ in range(2):
        step = _horner(p, x) / _horner(dp, x)
        x = np.where(np.isfinite(step), x - step, x)
    return x, real & ~dropped[:, None] & np.isfinite(x)


def _horner(p, x) -> np.ndarray:
    """p (B, d) evaluated at x (B, S)."""
    out = np.broadcast_to(p[:, -1:], x.shape)
    for k in range(p.shape[1] - 2, -1, -1):
        out = out * x + p[:, k : k + 1]
    return out
