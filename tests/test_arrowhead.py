"""The structured normal-equation solver against a dense solve of the same matrix."""

import numpy as np
import pytest

from core.arrowhead import schur_complement, solve_arrowhead, solve_banded


def _system(rng, F, b, k, banded):
    """A random SPD arrowhead system (block-pentadiagonal view part when banded) and its dense matrix."""
    n = F * b + k
    # J^T J of random sparse rows with the arrowhead's structure: rows touching a view (and the
    # shared block), and, when banded, rows touching three consecutive views.
    H = np.zeros((n, n))
    for i in range(F):
        J = np.zeros((2 * b + 2, n))
        J[:, i * b : (i + 1) * b] = rng.normal(size=(2 * b + 2, b))
        J[:, F * b :] = rng.normal(size=(2 * b + 2, k))
        H += J.T @ J
    if banded:
        for i in range(1, F - 1):
            J = np.zeros((b, n))
            J[:, (i - 1) * b : (i + 2) * b] = rng.normal(size=(b, 3 * b))
            H += J.T @ J
    D = np.stack([H[i * b : (i + 1) * b, i * b : (i + 1) * b] for i in range(F)])
    E1 = np.stack([H[i * b : (i + 1) * b, (i + 1) * b : (i + 2) * b] for i in range(F - 1)]) if banded else None
    E2 = np.zeros((max(F - 2, 0), b, b)) if banded else None
    for i in range(F - 2 if banded else 0):
        E2[i] = H[i * b : (i + 1) * b, (i + 2) * b : (i + 3) * b]
    W = np.stack([H[i * b : (i + 1) * b, F * b :] for i in range(F)])
    return H, D, E1, E2, W, H[F * b :, F * b :]


@pytest.mark.parametrize("F", [1, 2, 3, 4, 5, 7, 8, 13, 16, 33])
@pytest.mark.parametrize("banded", [False, True])
def test_solve_matches_dense(rng, F, banded):
    b, k = 6, 3
    H, D, E1, E2, W, Hss = _system(rng, F, b, k, banded and F >= 2)
    g = rng.normal(size=F * b + k)
    dv, ds = solve_arrowhead(D, W, Hss, g[: F * b].reshape(F, b), g[F * b :], E1, E2)
    x = np.linalg.solve(H, g)
    np.testing.assert_allclose(np.concatenate([dv.ravel(), ds]), x, rtol=1e-9, atol=1e-9 * np.abs(x).max())


@pytest.mark.parametrize("F", [2, 3, 6, 9])
def test_banded_and_schur(rng, F):
    b, k = 7, 2
    H, D, E1, E2, W, Hss = _system(rng, F, b, k, True)
    rhs = rng.normal(size=(F, b, 4))
    Hvv = H[: F * b, : F * b]
    x = solve_banded(D, rhs, E1, E2)
    np.testing.assert_allclose(x.reshape(F * b, 4), np.linalg.solve(Hvv, rhs.reshape(F * b, 4)), rtol=1e-9, atol=1e-12)
    S = schur_complement(D, W, Hss, E1, E2)
    Wd = H[: F * b, F * b :]
    np.testing.assert_allclose(S, Hss - Wd.T @ np.linalg.solve(Hvv, Wd), rtol=1e-9, atol=1e-9)
    # the shared block of H^-1 is S^-1 (what the shared parameters' covariance is read from)
    np.testing.assert_allclose(np.linalg.inv(S), np.linalg.inv(H)[F * b :, F * b :], rtol=1e-8, atol=1e-12)


def test_no_shared_block(rng):
    H, D, E1, E2, W, Hss = _system(rng, 5, 6, 0, False)
    g = rng.normal(size=30)
    dv, ds = solve_arrowhead(D, W, Hss, g.reshape(5, 6), np.zeros(0))
    assert ds.shape == (0,)
    np.testing.assert_allclose(dv.ravel(), np.linalg.solve(H, g), rtol=1e-9)


def test_spd_solve_matches_lapack_and_refuses_an_indefinite_block(rng):
    from core.arrowhead import spd_solve

    A = rng.normal(size=(50, 7, 7))
    A = A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(7)
    B = rng.normal(size=(50, 7, 3))
    np.testing.assert_allclose(spd_solve(A, B), np.linalg.solve(A, B), rtol=1e-9, atol=1e-12)
    A[17] = -np.eye(7)
    with pytest.raises(np.linalg.LinAlgError):
        spd_solve(A, B)


def _framed_system(rng, frame_of, b, k0):
    """A random SPD arrowhead system whose views touch the k0 shared unknowns and their own frame's
    one (core.arrowhead's frames): its dense matrix and the compact W."""
    F, nf = len(frame_of), int(frame_of.max()) + 1
    k = k0 + nf
    n = F * b + k
    H = np.zeros((n, n))
    for i in range(F):
        J = np.zeros((2 * b + 2, n))
        J[:, i * b : (i + 1) * b] = rng.normal(size=(2 * b + 2, b))
        J[:, F * b : F * b + k0] = rng.normal(size=(2 * b + 2, k0))
        J[:, F * b + k0 + frame_of[i]] = rng.normal(size=2 * b + 2)
        H += J.T @ J
    D = np.stack([H[i * b : (i + 1) * b, i * b : (i + 1) * b] for i in range(F)])
    Wd = np.stack([H[i * b : (i + 1) * b, F * b :] for i in range(F)])
    Wc = np.concatenate([Wd[:, :, :k0], Wd[np.arange(F), :, k0 + frame_of][:, :, None]], axis=2)
    return H, D, Wd, Wc, H[F * b :, F * b :]


@pytest.mark.parametrize("k0", [0, 1, 3])
@pytest.mark.parametrize("frame_of", [[0], [0, 0], [0, 1, 0, 1], [0, 0, 1, 1, 2, 2, 3, 3, 4], [2, 0, 1, 0, 2, 1, 1]])
def test_frames_match_dense(rng, k0, frame_of):
    """Frames' unknowns (W compact: each view's own frame's column) solve as the dense system does,
    and their Schur complement is the dense one."""
    frame_of = np.array(frame_of)
    F, b = len(frame_of), 6
    H, D, Wd, Wc, Hss = _framed_system(rng, frame_of, b, k0)
    from core.arrowhead import expand

    np.testing.assert_array_equal(expand(Wc, frame_of, Hss.shape[0]), Wd)
    g = rng.normal(size=H.shape[0])
    dv, ds = solve_arrowhead(D, Wc, Hss, g[: F * b].reshape(F, b), g[F * b :], frame_of=frame_of)
    x = np.linalg.solve(H, g)
    np.testing.assert_allclose(np.concatenate([dv.ravel(), ds]), x, rtol=1e-9, atol=1e-9 * np.abs(x).max())
    S = schur_complement(D, Wc, Hss, frame_of=frame_of)
    np.testing.assert_allclose(S, schur_complement(D, Wd, Hss), rtol=1e-9, atol=1e-9 * np.abs(S).max())
