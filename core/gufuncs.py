"""numpy's own gufuncs behind linalg.solve, eigh, svd and det, without the wrappers' checks (a few
us per call on the solvers' small systems: core.refine, core.newton, core.vanishing); the public
numpy.linalg functions where a numpy keeps them elsewhere."""

from __future__ import annotations

import numpy as np

_LINALG = getattr(np.linalg, "_umath_linalg", None)
solve = getattr(_LINALG, "solve1", None) or np.linalg.solve  # (n, n) @ x = (n,)
eigh = getattr(_LINALG, "eigh_lo", None) or np.linalg.eigh  # ascending eigenvalues, eigenvectors
svd = getattr(_LINALG, "svd_n_f", None) or np.linalg.svd  # (U, s, V^T), full matrices
det = getattr(_LINALG, "det", None) or np.linalg.det
cholesky = getattr(_LINALG, "cholesky_lo", None) or np.linalg.cholesky  # lower L, A = L L^T

_BORDERED: dict = {}


def cholesky_solve(A, g) -> np.ndarray:
    """x with A x = g for a small symmetric positive definite A (n x n, (n,) g), from one Cholesky
    factorisation and no LAPACK triangular solve (OpenBLAS threads those: 1-2 us become 5-50 us
    and more on a busy machine; potrf of a small matrix is not threaded). The Cholesky factor of the
    bordered [[A, I], [I, c I]] (c large: only its own block depends on it) holds W = L^-T below
    (W L^T = I), so x = W W^T g. NaN where A is not positive definite."""
    n = len(g)
    B = _BORDERED.get(n)
    if B is None:
        B = np.zeros((2 * n, 2 * n))
        i = np.arange(n)
        B[i + n, i] = 1.0
        B[i + n, i + n] = 1e300
        _BORDERED[n] = B
    B = B.copy()
    B[:n, :n] = A
    with np.errstate(invalid="ignore"):
        W = cholesky(B)[n:, :n]
    return W @ (g @ W)
