"""The stiffness and damping matrices of the impedance law (Sec. IV-B.2, Eq. 2).

K_t from the motion direction and K1, K2 (the action), K = blockdiag(K_t, K_r), and the damping D that
Ott's double diagonalization gives K with the Cartesian inertia Lambda. Pure numpy; the per-tick law in
``impedance.CartesianImpedance`` computes the same D in its compiled tick (``small_linalg``).
"""

from __future__ import annotations

import math

import numpy as np

_ZERO_DIRECTION = 1e-9
"""An x-y motion shorter than this (m) has no direction: the stiffness axes fall back to world x, y."""
ROUNDOFF = 6 * np.finfo(float).eps
"""Eigenvalues of a 6 x 6 stiffness pencil below this fraction of the largest are zero modes (K_r,z = 0):
their rounding noise would otherwise enter D through the square root."""


def translational_stiffness(direction_xy, K1: float, K2: float, Kz: float = 750.0) -> np.ndarray:
    """K_t (3, 3), world frame: K1 along the motion direction, K2 across it in the x-y plane, Kz along z.

    ``direction_xy`` is the motion dp (2 or 3 components; only x, y are used), u = dp / ||dp||.
    The paper writes K_t = R_p^T diag(K1, K2, Kz) R_p with R_p = [[dpx, -dpy, 0], [dpy, dpx, 0], [0, 0, 1]];
    read literally that puts K1 along dp mirrored in x, while the text says K1, K2 are the stiffness
    along the major and minor axes of the motion. This implements the text:
    K_t = R diag(K1, K2, Kz) R^T with R = [u, u_perp, e_z] as columns, u_perp = (-uy, ux, 0), i.e. the
    paper's formula with R_p read as the world-to-motion rotation. When ||dp_xy|| < 1e-9, u = world x.
    """
    d = np.asarray(direction_xy, dtype=float).reshape(-1)
    if d.shape[0] not in (2, 3) or not np.all(np.isfinite(d)):
        raise ValueError(f"direction_xy must be 2 or 3 finite numbers, got {direction_xy!r}")
    for name, value in (("K1", K1), ("K2", K2), ("Kz", Kz)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} must be finite and >= 0, got {value}")
    norm = math.hypot(d[0], d[1])
    ux, uy = (d[0] / norm, d[1] / norm) if norm >= _ZERO_DIRECTION else (1.0, 0.0)
    R = np.array([[ux, -uy, 0.0], [uy, ux, 0.0], [0.0, 0.0, 1.0]])
    return (R * np.array([K1, K2, Kz])) @ R.T


def cartesian_stiffness(direction_xy, K1: float, K2: float, Kz: float = 750.0, Kr=(100.0, 100.0, 0.0)) -> np.ndarray:
    """K (6, 6) = blockdiag(K_t, diag(Kr)), world frame; Sec. IV-B.2: Kz = 750 N/m, K_r = diag(100, 100, 0)."""
    kr = np.asarray(Kr, dtype=float).reshape(-1)
    if kr.shape != (3,) or not np.all(np.isfinite(kr)) or np.any(kr < 0.0):
        raise ValueError(f"Kr must be 3 finite numbers >= 0, got {Kr!r}")
    K = np.zeros((6, 6))
    K[:3, :3] = translational_stiffness(direction_xy, K1, K2, Kz)
    K[3:, 3:] = np.diag(kr)
    return K


def symmetric_psd(name: str, A, n: int | None = None) -> np.ndarray:
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or (n is not None and A.shape[0] != n):
        raise ValueError(f"{name} must be square{'' if n is None else f' ({n}, {n})'}, got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        raise ValueError(f"{name} must be finite")
    scale = max(1.0, float(np.abs(A).max()))
    if not np.allclose(A, A.T, rtol=0.0, atol=1e-9 * scale):
        raise ValueError(f"{name} must be symmetric")
    A = 0.5 * (A + A.T)
    if np.linalg.eigvalsh(A)[0] < -1e-9 * scale:
        raise ValueError(f"{name} must be positive semi-definite")
    return A


def damping_double_diagonalization(K, Lambda, zeta: float = 1.0) -> np.ndarray:
    """D (n, n), symmetric PSD: Ott's double diagonalization of the stiffness K by the inertia Lambda.

    With Lambda = Q^T Q and K = Q^T K0 Q (K0 = diag(k0_i)), D = Q^T diag(2 zeta sqrt(k0_i)) Q. Computed
    with numpy only: L = chol(Lambda), M = L^-1 K L^-T, D = 2 zeta L sqrtm(M) L^T, sqrtm by ``eigh`` with
    negative eigenvalues clipped to 0, so K may be singular (K_r,z = 0). D does not depend on the choice
    of the factor L of Lambda; it is the PSD solution of D Lambda^-1 D = 4 zeta^2 K.
    """
    K = symmetric_psd("K", K)
    Lambda = symmetric_psd("Lambda", Lambda, K.shape[0])
    if not (math.isfinite(zeta) and zeta >= 0.0):
        raise ValueError(f"zeta must be finite and >= 0, got {zeta}")
    try:
        L = np.linalg.cholesky(Lambda)
    except np.linalg.LinAlgError as error:
        raise ValueError("Lambda must be positive definite") from error
    M = np.linalg.solve(L, np.linalg.solve(L, K).T)  # L^-1 K L^-T
    s, V = np.linalg.eigh(0.5 * (M + M.T))
    s[s <= ROUNDOFF * max(s[-1], 0.0)] = 0.0  # rounding noise of the zero modes, not stiffness
    sqrt_M = (V * np.sqrt(s)) @ V.T
    D = 2.0 * zeta * (L @ sqrt_M @ L.T)
    return 0.5 * (D + D.T)
