"""The block-arrowhead normal equations of a joint solve of many views, solved without ever
forming the dense matrix.

The unknowns are a block of b per view (its position, rotation, ...) and k shared ones (the
lens). A pin's residual involves its own view's block and the shared block only, so

    [ H_vv  W   ] [dv]   [g_v]
    [ W^T   H_ss] [ds] = [g_s]

with H_vv block diagonal (F blocks b x b), W (F, b, k) and H_ss (k, k). Smoothing residuals on
the second differences of consecutive views couple view i with i - 1, i - 2, i + 1 and i + 2:
H_vv is then block-pentadiagonal. The shared block is eliminated through its Schur complement
S = H_ss - W^T H_vv^-1 W (Triggs et al., "Bundle Adjustment: A Modern Synthesis", Sec. 6.1,
the reduced system with the roles of points and cameras exchanged: here the many small blocks
are the views and the few shared unknowns are kept); H_vv^-1 is applied by batched solves of the
(F, b, b) stack, or, when banded, by block cyclic reduction (Buzbee, Golub & Nielson 1970, "On
direct methods for solving Poisson's equations") of the pentadiagonal system written as a
block-tridiagonal one over pairs of views: log2(F) batched levels, O(F) work in all. For a
symmetric positive definite H this is block Gaussian elimination in an odd-even order, stable
without pivoting.

Frames (issue 21: a camera and a tracked object seen at one moment share that moment's focal length):
the shared block is then k0 unknowns every view may touch and one more per frame, which only that
frame's views touch. W is given compact, (F, b, k0 + 1), its last column the view's own frame's
(`frame_of`, an int per view); H_ss's frame block is diagonal (no view sees two frames). Without
bands the frames' unknowns are eliminated from S by their diagonal, so a step costs O(F) and not
O(F k^2); with bands (smoothing) W is expanded and solved as above.
"""

from __future__ import annotations

import numpy as np


def solve_arrowhead(D, W, Hss, gv, gs, E1=None, E2=None, frame_of=None):
    """(dv (F, b), ds (k,)) solving the system above. D (F, b, b) the diagonal blocks of H_vv,
    E1 (F - 1, b, b) its blocks H[i, i + 1] and E2 (F - 2, b, b) its blocks H[i, i + 2] (None when
    H_vv is block diagonal), W (F, b, k), Hss (k, k), gv (F, b), gs (k,); with frame_of (F,), W
    compact (F, b, k0 + 1) as above. H must be positive definite (a damped Gauss-Newton system
    is). Raises numpy.linalg.LinAlgError when singular."""
    F, b = gv.shape
    k = gs.shape[0]
    if frame_of is not None:
        if E1 is None:
            return _solve_framed(D, W, Hss, gv, gs, frame_of)
        W = expand(W, frame_of, k)
    rhs = np.concatenate([W, gv[:, :, None]], axis=2)  # solve for H_vv^-1 [W g_v] at once
    Y = solve_banded(D, rhs, E1, E2)
    if k == 0:
        return Y[:, :, 0], np.zeros(0)
    Yw, Yg = Y[:, :, :k], Y[:, :, k]
    # the Schur complement of H_vv and its right-hand side (Triggs et al. Sec. 6.1)
    S = Hss - np.einsum("fbk,fbl->kl", W, Yw)
    r = gs - np.einsum("fbk,fb->k", W, Yg)
    ds = np.linalg.solve(S, r)
    dv = Yg - Yw @ ds
    return dv, ds


def _solve_framed(D, Wc, Hss, gv, gs, frame_of):
    """solve_arrowhead without bands, W compact over frames: the views' blocks eliminated (Triggs et
    al. Sec. 6.1), then the frames' unknowns from S by its diagonal frame block, then the k0."""
    k = gs.shape[0]
    k0 = Wc.shape[2] - 1
    nf = k - k0
    Y = spd_solve(D, np.concatenate([Wc, gv[:, :, None]], axis=2))
    Yw, Yg = Y[:, :, : k0 + 1], Y[:, :, k0 + 1]
    S00, S0f, d = _framed_schur(Wc, Yw, Hss, frame_of, nf)
    r0 = gs[:k0] - np.einsum("fbk,fb->k", Wc[:, :, :k0], Yg)
    rf = gs[k0:] - np.bincount(frame_of, np.einsum("fb,fb->f", Wc[:, :, k0], Yg), minlength=nf)
    if not (d > 0.0).all():
        raise np.linalg.LinAlgError("a frame's unknown has no positive information")
    ds0 = np.linalg.solve(S00 - (S0f / d) @ S0f.T, r0 - S0f @ (rf / d)) if k0 else np.zeros(0)
    dsf = (rf - S0f.T @ ds0) / d
    dv = Yg - Yw[:, :, :k0] @ ds0 - Yw[:, :, k0] * dsf[frame_of][:, None]
    return dv, np.concatenate([ds0, dsf])


def _framed_schur(Wc, Yw, Hss, frame_of, nf):
    """S = H_ss - W^T Y for compact W and Y (F, b, k0 + 1) as its parts: (k0, k0), (k0, nf) and the
    diagonal (nf,) of its frame block."""
    k0 = Wc.shape[2] - 1
    P = np.einsum("fbk,fbl->fkl", Wc, Yw)  # each view's W_i^T Y_i
    S00 = Hss[:k0, :k0] - P[:, :k0, :k0].sum(axis=0)
    S0f = Hss[:k0, k0:].copy()
    for j in range(k0):
        S0f[j] -= np.bincount(frame_of, P[:, j, k0], minlength=nf)
    d = Hss.diagonal()[k0:] - np.bincount(frame_of, P[:, k0, k0], minlength=nf)
    return S00, S0f, d


def expand(Wc, frame_of, k):
    """The dense W (F, b, k) of a compact one over frames (F, b, k0 + 1)."""
    F, b, k1 = Wc.shape
    W = np.zeros((F, b, k))
    W[:, :, : k1 - 1] = Wc[:, :, : k1 - 1]
    W[np.arange(F), :, k1 - 1 + frame_of] = Wc[:, :, k1 - 1]
    return W


def schur_complement(D, W, Hss, E1=None, E2=None, frame_of=None):
    """S = H_ss - W^T H_vv^-1 W: the information on the shared block once every view's own
    unknowns are eliminated (its inverse is the shared block of H^-1, for their covariance); W
    compact over frames with frame_of, as in solve_arrowhead."""
    if frame_of is not None:
        k = Hss.shape[0]
        if E1 is not None:
            W = expand(W, frame_of, k)
        else:
            k0 = W.shape[2] - 1
            S00, S0f, d = _framed_schur(W, spd_solve(D, W), Hss, frame_of, k - k0)
            return np.block([[S00, S0f], [S0f.T, np.diag(d)]])
    if W.shape[2] == 0:
        return np.zeros((0, 0))
    Y = solve_banded(D, W, E1, E2)
    return Hss - np.einsum("fbk,fbl->kl", W, Y)


def solve_banded(D, rhs, E1=None, E2=None):
    """H_vv^-1 rhs for rhs (F, b, r): batched solves when block diagonal, else block cyclic
    reduction over pairs of views (the pentadiagonal system is tridiagonal in 2b blocks)."""
    if E1 is None:
        return spd_solve(D, rhs)
    F, b = D.shape[:2]
    if E2 is None:
        E2 = np.zeros((max(F - 2, 0), b, b))
    n = (F + 1) // 2
    F2 = 2 * n  # pad with a dummy view (identity block, zero right-hand side) to pair them up
    Dp = np.zeros((F2, b, b))
    Dp[:F] = D
    if F2 > F:
        Dp[F:] = np.eye(b)
    E1p = np.zeros((F2, b, b))
    E1p[: F - 1] = E1
    E2p = np.zeros((F2, b, b))
    E2p[: max(F - 2, 0)] = E2
    rp = np.zeros((F2,) + rhs.shape[1:])
    rp[:F] = rhs
    s = 2 * b
    # pair j holds views 2j and 2j + 1: B_j its diagonal block, C_j = H[pair j, pair j + 1]
    B = np.zeros((n, s, s))
    B[:, :b, :b] = Dp[0::2]
    B[:, b:, b:] = Dp[1::2]
    B[:, :b, b:] = E1p[0::2]
    B[:, b:, :b] = np.swapaxes(E1p[0::2], 1, 2)
    C = np.zeros((n, s, s))
    C[:, :b, :b] = E2p[0::2]  # H[2j, 2j + 2]
    C[:, b:, :b] = E1p[1::2]  # H[2j + 1, 2j + 2]
    C[:, b:, b:] = E2p[1::2]  # H[2j + 1, 2j + 3]
    C[n - 1] = 0.0
    A = np.zeros((n, s, s))
    A[1:] = np.swapaxes(C[:-1], 1, 2)  # symmetric: H[pair j, pair j - 1] = C_{j-1}^T
    x = _cyclic_reduction(A, B, C, rp.reshape(n, s, -1))
    return x.reshape(F2, b, -1)[:F].reshape(rhs.shape)


def _cyclic_reduction(A, B, C, d):
    """x with A_j x_{j-1} + B_j x_j + C_j x_{j+1} = d_j (A_0 = C_{n-1} = 0), all (n, s, s) and d
    (n, s, r): the odd-numbered unknowns are eliminated from the even-numbered equations, the
    half-size system is solved the same way, and the odd ones follow by back-substitution."""
    n = len(B)
    if n == 1:
        return spd_solve(B, d)
    r = d.shape[2]
    s = B.shape[1]
    ne, no = (n + 1) // 2, n // 2
    Ae, Be, Ce, de = A[0::2], B[0::2], C[0::2], d[0::2]
    # B_o^-1 [A_o C_o d_o] for the odd equations, in one batched solve
    X = spd_solve(B[1::2], np.concatenate([A[1::2], C[1::2], d[1::2]], axis=2))
    XA, XC, Xd = X[:, :, :s], X[:, :, s : 2 * s], X[:, :, 2 * s :]

    def left(Y):  # the odd neighbour before even equation j (none for j = 0)
        out = np.zeros((ne,) + Y.shape[1:])
        out[1:] = Y[: ne - 1]
        return out

    def right(Y):  # the odd neighbour after even equation j (none after the last when n is odd)
        out = np.zeros((ne,) + Y.shape[1:])
        out[:no] = Y
        return out

    B2 = Be - Ae @ left(XC) - Ce @ right(XA)
    A2 = -(Ae @ left(XA))
    C2 = -(Ce @ right(XC))
    d2 = de - Ae @ left(Xd) - Ce @ right(Xd)
    xe = _cyclic_reduction(A2, B2, C2, d2)
    # back-substitution: x_o = B_o^-1 (d_o - A_o x_{o-1} - C_o x_{o+1}), o = 2j + 1
    after = np.zeros((no, s, r))
    count = no if ne > no else no - 1  # the last odd unknown of an even n has no even one after it
    after[:count] = xe[1 : count + 1]
    xo = Xd - XA @ xe[:no] - XC @ after
    x = np.empty((n, s, r))
    x[0::2] = xe
    x[1::2] = xo
    return x


_FEW = 4  # stacks up to this long are solved by numpy.linalg.solve (its LU threads badly on long ones)


def spd_solve(A, B):
    """A^-1 B for a stack of symmetric positive definite A (n, s, s) and B (n, s, r): numpy's
    batched Cholesky factor L (A = L L^T), then forward and back substitution batched over the
    stack, a loop over the s rows only (numpy.linalg.solve's LU costs ~40x more on a stack of
    small matrices). Raises numpy.linalg.LinAlgError when an A is not positive definite."""
    L = np.linalg.cholesky(A)  # (also the test of positive definiteness, for the few below)
    if len(A) <= _FEW:  # a few views (a frame's camera and object, issue 21): LAPACK's batched solve is quicker
        return np.linalg.solve(A, B)
    s = A.shape[1]
    d = np.diagonal(L, axis1=1, axis2=2)[:, :, None]  # (n, s, 1)
    Y = np.empty(B.shape)
    for i in range(s):  # L Y = B
        Y[:, i] = B[:, i] if i == 0 else B[:, i] - (L[:, i : i + 1, :i] @ Y[:, :i])[:, 0]
        Y[:, i] /= d[:, i]
    X = np.empty(B.shape)
    U = np.swapaxes(L, 1, 2)  # L^T, upper triangular
    for i in range(s - 1, -1, -1):  # L^T X = Y
        X[:, i] = Y[:, i] if i == s - 1 else Y[:, i] - (U[:, i : i + 1, i + 1 :] @ X[:, i + 1 :])[:, 0]
        X[:, i] /= d[:, i]
    return X
