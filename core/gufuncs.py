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
