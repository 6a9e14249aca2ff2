"""The paper's simple 2m x 7 Jacobian over (f', t', omega) (Sec. 3.2), in core's convention.

Columns: 0 focal length f (pixels); 1-3 the camera position C (world units; the paper's
translation is t = -C, so these columns are the paper's with the sign flipped); 4-6 the angular
velocity omega in the camera frame, the rotation updated as q <- exp(omega / 2) . q (Sec. 3.1).
Rows: u and v of each point, interleaved (u_1, v_1, u_2, v_2, ...).

With x = X/Z, y = Y/Z of the camera-frame point and r_ij the rotation matrix, the rows are
(Sec. 3.2, with d/dC = -d/dt):
    du = ( x,  f/Z (x r_3j - r_1j),  -f x y,      f (1 + x^2),  -f y )
    dv = ( y,  f/Z (y r_3j - r_2j),  -f (1 + y^2),  f x y,        f x )
and dv is multiplied by the pixel aspect. Every entry is a monomial of the per-point values
(x, y, 1, f/Z) times a constant from (f, R); the code evaluates all rows as one product
F(points) @ M(f, R), which is the same matrix with a dozen numpy calls instead of forty.
"""

from __future__ import annotations

import numpy as np

# Per-point monomials F, 12 columns: u = (x, y, 1), then (f/Z) u, x u, y u.
_X, _Y, _ONE, _FZX, _FZY, _FZ, _XX, _XY = 0, 1, 2, 3, 4, 5, 6, 7
_YY = 10
# Constants p = (f, r_11 ... r_33, 1); M = (S @ p) maps F to the 14 entries (du, dv) of a point.
_P_F, _P_ONE = 0, 10


def _selector() -> np.ndarray:
    S = np.zeros((12, 2, 7, 11))

    def r(i, j):  # index of r_ij (0-based) in p
        return 1 + 3 * i + j

    S[_X, 0, 0, _P_ONE] = 1.0  # du/df = x
    S[_Y, 1, 0, _P_ONE] = 1.0  # dv/df = y
    for j in range(3):  # position columns
        S[_FZX, 0, 1 + j, r(2, j)] = 1.0
        S[_FZ, 0, 1 + j, r(0, j)] = -1.0
        S[_FZY, 1, 1 + j, r(2, j)] = 1.0
        S[_FZ, 1, 1 + j, r(1, j)] = -1.0
    S[_XY, 0, 4, _P_F] = -1.0  # -f x y
    S[_ONE, 0, 5, _P_F] = 1.0  # f (1 + x^2)
    S[_XX, 0, 5, _P_F] = 1.0
    S[_Y, 0, 6, _P_F] = -1.0  # -f y
    S[_ONE, 1, 4, _P_F] = -1.0  # -f (1 + y^2)
    S[_YY, 1, 4, _P_F] = -1.0
    S[_XY, 1, 5, _P_F] = 1.0  # f x y
    S[_X, 1, 6, _P_F] = 1.0  # f x
    return S.reshape(12 * 14, 11)


_S = _selector()


# The one-view selector over core.blocks' columns (f, C, omega, cx, cy) and the projection itself, on the
# monomials (x, y, 1, f/Z) (x) (x, y, 1): core.refine's fast path and core.projection's pinhole rows.
PROJECTION = 9  # the selector's extra column: the projection itself, f x and a f y


def _view_selector() -> np.ndarray:
    """S with M = S @ p, p = (f, r_11 ... r_33, 1): the (12, 2, 10) coefficients of the (du, dv)
    rows over (f, C, omega, cx, cy) on the monomials F = (x, y, 1, f/Z) (x) (x, y, 1) (Sec. 3.2),
    and in column PROJECTION the projection (f x, f y) itself (Sec. 3.2's P_f)."""
    S = np.zeros((4, 3, 2, 10, 11))
    x_, y_, one, fz = 0, 1, 2, 3  # factors of the first kind
    X, Y, ONE = 0, 1, 2  # factors of the second kind
    p_f, p_one = 0, 10

    def r(i, j):
        return 1 + 3 * i + j

    S[one, X, 0, 0, p_one] = 1.0  # du/df = x
    S[one, Y, 1, 0, p_one] = 1.0  # dv/df = y
    for j in range(3):  # d/dC_j = f/Z (x r_3j - r_1j), f/Z (y r_3j - r_2j)
        S[fz, X, 0, 1 + j, r(2, j)] = 1.0
        S[fz, ONE, 0, 1 + j, r(0, j)] = -1.0
        S[fz, Y, 1, 1 + j, r(2, j)] = 1.0
        S[fz, ONE, 1, 1 + j, r(1, j)] = -1.0
    S[x_, Y, 0, 4, p_f] = -1.0  # du/domega = (-f x y, f (1 + x^2), -f y)
    S[one, ONE, 0, 5, p_f] = 1.0
    S[x_, X, 0, 5, p_f] = 1.0
    S[one, Y, 0, 6, p_f] = -1.0
    S[one, ONE, 1, 4, p_f] = -1.0  # dv/domega = (-f (1 + y^2), f x y, f x)
    S[y_, Y, 1, 4, p_f] = -1.0
    S[x_, Y, 1, 5, p_f] = 1.0
    S[one, X, 1, 6, p_f] = 1.0
    S[one, ONE, 0, 7, p_one] = 1.0  # du/dcx = 1
    S[one, ONE, 1, 8, p_one] = 1.0  # dv/dcy = 1
    S[one, X, 0, PROJECTION, p_f] = 1.0  # u = f x (+ cx)
    S[one, Y, 1, PROJECTION, p_f] = 1.0  # v = f y (+ cy, times the aspect)
    return S.reshape(12, 2, 10, 11)


_VIEW_S = _view_selector()


_SELECTORS: dict = {}


def selector_for(columns: tuple, aspect: float) -> np.ndarray:
    """(12 * 2 * k, 11) selector of `columns`, the pixel aspect on the v rows (not on cy's);
    cached, as a drag or an animation asks for the same one at every step."""
    key = (columns, aspect)
    S = _SELECTORS.get(key)
    if S is None:
        uv = np.ones((2, 10))
        uv[1, :7] = aspect
        uv[1, PROJECTION] = aspect
        S = (_VIEW_S[:, :, list(columns), :] * uv[None, :, list(columns), None]).reshape(-1, 11)
        if len(_SELECTORS) >= 64:
            _SELECTORS.clear()
        _SELECTORS[key] = S
    return S


def _monomials(camera_points: np.ndarray, focal: float) -> np.ndarray:
    """(m, 12) per-point F: u = (x, y, 1), then (f/Z) u, x u, y u."""
    m = camera_points.shape[0]
    iz = 1.0 / camera_points[:, 2]
    u = camera_points * iz[:, None]  # (x, y, 1)
    mult = np.empty((m, 4, 1))
    mult[:, 0, 0] = 1.0
    mult[:, 1, 0] = focal * iz
    mult[:, 2, 0] = u[:, 0]
    mult[:, 3, 0] = u[:, 1]
    return (mult * u[:, None, :]).reshape(m, 12)


def _coefficients(rotation_matrix: np.ndarray, focal: float, aspect: float) -> np.ndarray:
    """(12, 14) M with (du, dv) of a point = F_i @ M (du: columns 0-6, dv: 7-13)."""
    p = np.empty(11)
    p[0] = focal
    p[1:10] = np.ravel(rotation_matrix)
    p[10] = 1.0
    M = np.dot(_S, p).reshape(12, 14)
    if aspect != 1.0:
        M[:, 7:] *= aspect
    return M


def jacobian(camera_points: np.ndarray, rotation_matrix: np.ndarray, focal: float, aspect: float = 1.0) -> np.ndarray:
    """(2m, 7) d(u, v)/d(f, C, omega) at the camera-frame points X = R (P - C), all with Z > 0."""
    F = _monomials(camera_points, focal)
    return np.dot(F, _coefficients(rotation_matrix, focal, aspect)).reshape(2 * len(F), 7)


def normal_equations(camera_points, rotation_matrix, focal, aspect, residuals, weights=None, principal_point=False):
    """(J^T W^2 J, J^T W^2 r) without forming J: with J_u = F M_u and J_v = F M_v,
    J^T J = M_u^T (F^T F) M_u + M_v^T (F^T F) M_v, so only the 12 x 12 F^T F is O(m)
    (the 7 x 7 system of Sec. 5.1's projection method; residuals (m, 2), weights (m,) row weights).
    principal_point: 9 x 9, with the columns d u / d cx = 1 and d v / d cy = 1 appended."""
    F = _monomials(camera_points, focal)
    M = _coefficients(rotation_matrix, focal, aspect)
    if weights is not None:
        F = F * weights[:, None]
        residuals = residuals * weights[:, None]
    A, g = moment_normal_equations(F, M, residuals)
    Mu, Mv = M[:, :7], M[:, 7:]
    if not principal_point:
        return A, g
    w = np.ones(len(F)) if weights is None else weights
    sF = F.T @ w  # sum of w^2 F_i
    A9 = np.zeros((9, 9))
    A9[:7, :7] = A
    A9[7, :7] = A9[:7, 7] = sF @ Mu
    A9[8, :7] = A9[:7, 8] = sF @ Mv
    A9[7, 7] = A9[8, 8] = float(w @ w)
    g9 = np.concatenate([g, w @ residuals])
    return A9, g9


def moment_normal_equations(F, M, residuals):
    """(J^T J, J^T r) for J_u = F M_u, J_v = F M_v (Sec. 5.1's projection method): from the 12 x 12
    moments F^T F, O(m) without forming J. F (m, 12) per-point monomials (row weights applied),
    M (12, 2n) their coefficients (du columns, then dv), residuals (m, 2) (row weights applied)."""
    n = M.shape[1] // 2
    G = F.T @ F
    Fr = F.T @ residuals  # (12, 2)
    GM = G @ M
    Mu, Mv = M[:, :n], M[:, n:]
    return Mu.T @ GM[:, :n] + Mv.T @ GM[:, n:], Mu.T @ Fr[:, 0] + Mv.T @ Fr[:, 1]


def full_jacobian(X, R, f, a, ortho, n_params) -> np.ndarray:
    """(2m, 7 or 9) Jacobian over (f, C, omega[, cx, cy]) at camera-frame points X (Sec. 3.2)."""
    J = jacobian_orthographic(X, R, f, a) if ortho else jacobian(X, R, f, a)
    if n_params == 9:
        J = np.hstack([J, principal_point_columns(len(X))])
    return J


def principal_point_columns(m: int) -> np.ndarray:
    """(2m, 2) d(u, v)/d(cx, cy): u moves with cx and v with cy, one pixel per pixel."""
    J = np.zeros((m, 2, 2))
    J[:, 0, 0] = 1.0
    J[:, 1, 1] = 1.0
    return J.reshape(2 * m, 2)


def jacobian_orthographic(camera_points, rotation_matrix, scale: float, aspect: float = 1.0) -> np.ndarray:
    """(2m, 7) of the orthographic camera u = s X + cx, v = a s Y + cy over (s, C, omega): the
    paper's Sec. 3.2 chain rule with the perspective division left out. The columns for C have no
    component along the view axis: an orthographic image cannot see the distance."""
    m = camera_points.shape[0]
    X, Y, Z = camera_points.T
    R0, R1, _ = rotation_matrix
    J = np.zeros((m, 2, 7))
    J[:, 0, 0] = X  # d u / d s
    J[:, 1, 0] = Y
    J[:, 0, 1:4] = -scale * R0  # d X / d C = -r_1
    J[:, 1, 1:4] = -scale * R1
    # d p_hat / d t = omega x p_hat (Sec. 3.1): dX = Z w_y - Y w_z, dY = X w_z - Z w_x
    J[:, 0, 5] = scale * Z
    J[:, 0, 6] = -scale * Y
    J[:, 1, 4] = -scale * Z
    J[:, 1, 6] = scale * X
    J[:, 1, :] *= aspect
    return J.reshape(2 * m, 7)
