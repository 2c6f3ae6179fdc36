"""Dense linear algebra on small matrices (6 x 6, 7 x 7) for the 1 kHz tick, compiled with numba.

At these sizes a LAPACK call through numpy or eigenpy costs more in the Python call than in the
arithmetic, and a tick makes a few dozen such calls. These kernels run a whole step of the impedance
law in one compiled call: the Cholesky factor, a cyclic Jacobi eigensolver (accurate to roundoff for
symmetric matrices, and short for 6 x 6), products and triangular solves. Each writes into arrays its
caller owns. ``cache=True`` keeps the compiled code in ``__pycache__`` (numba's user cache where that is
not writable), so only the first import on a machine compiles.
"""

from __future__ import annotations

import numba as nb
import numpy as np

JIT = dict(cache=True, nogil=True, boundscheck=False)

JACOBI_MAX_SWEEPS = 60
"""Upper bound on the Jacobi sweeps; 6 x 6 matrices converge in 5-10."""


@nb.njit(**JIT)
def cholesky_lower(a, out) -> bool:
    """``out`` (n, n) <- L with L L^T = a (a symmetric; its lower triangle is read); False (and ``out``
    undefined) when a is not positive definite."""
    n = a.shape[0]
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= out[j, k] * out[j, k]
        if not s > 0.0:  # also NaN
            return False
        d = np.sqrt(s)
        out[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= out[i, k] * out[j, k]
            out[i, j] = s / d
        for i in range(j):
            out[i, j] = 0.0
    return True


@nb.njit(**JIT)
def _jacobi_rotate(a, vectors, p, q) -> None:
    """One Jacobi rotation J of the plane (p, q) that zeroes a[p, q]: a <- J^T a J, vectors <- vectors J."""
    n = a.shape[0]
    apq = a[p, q]
    theta = (a[q, q] - a[p, p]) / (2.0 * apq)
    t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
    if theta < 0.0:
        t = -t
    c = 1.0 / np.sqrt(t * t + 1.0)
    s = t * c
    for k in range(n):  # columns p, q of A J
        akp, akq = a[k, p], a[k, q]
        a[k, p] = c * akp - s * akq
        a[k, q] = s * akp + c * akq
    for k in range(n):  # rows p, q of J^T (A J)
        apk, aqk = a[p, k], a[q, k]
        a[p, k] = c * apk - s * aqk
        a[q, k] = s * apk + c * aqk
    a[p, q] = a[q, p] = 0.0
    for k in range(n):
        vkp, vkq = vectors[k, p], vectors[k, q]
        vectors[k, p] = c * vkp - s * vkq
        vectors[k, q] = s * vkp + c * vkq


@nb.njit(**JIT)
def _sort_eigen(a, values, vectors) -> None:
    """``values`` <- the diagonal of ``a``, ascending (insertion sort), with ``vectors``' columns."""
    n = a.shape[0]
    for i in range(n):
        values[i] = a[i, i]
    for i in range(1, n):
        j = i
        while j > 0 and values[j - 1] > values[j]:
            values[j - 1], values[j] = values[j], values[j - 1]
            for k in range(n):
                vectors[k, j - 1], vectors[k, j] = vectors[k, j], vectors[k, j - 1]
            j -= 1


@nb.njit(**JIT)
def symmetric_eigen(a, values, vectors) -> bool:
    """Eigen-decomposition of the symmetric ``a`` (n, n) (overwritten): ``values`` (n,) ascending and
    ``vectors`` (n, n) orthonormal columns, a = V diag(values) V^T. Cyclic Jacobi rotations until the
    off-diagonal part is below roundoff; False if it did not converge (or a holds NaN)."""
    n = a.shape[0]
    for i in range(n):
        for j in range(n):
            vectors[i, j] = 1.0 if i == j else 0.0
    converged = False
    for _ in range(JACOBI_MAX_SWEEPS):
        off = 0.0
        scale = 0.0
        for i in range(n):
            scale += a[i, i] * a[i, i]
            for j in range(i + 1, n):
                off += a[i, j] * a[i, j]
        if off <= 1e-30 * scale:  # False with NaN: it sweeps on, and fails
            converged = True
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                if a[p, q] != 0.0:
                    _jacobi_rotate(a, vectors, p, q)
    _sort_eigen(a, values, vectors)
    return converged


@nb.njit(**JIT)
def solve_lower_transposed(L, b, out) -> None:
    """``out`` <- L^-T b for lower-triangular L (n, n) and b (n, m): back substitution on L^T."""
    n, m = b.shape
    for col in range(m):
        for i in range(n - 1, -1, -1):
            s = b[i, col]
            for k in range(i + 1, n):
                s -= L[k, i] * out[k, col]
            out[i, col] = s / L[i, i]


@nb.njit(**JIT)
def solve_lower(L, b, out) -> None:
    """``out`` <- L^-1 b for lower-triangular L (n, n) and b (n, m): forward substitution."""
    n, m = b.shape
    for col in range(m):
        for i in range(n):
            s = b[i, col]
            for k in range(i):
                s -= L[i, k] * out[k, col]
            out[i, col] = s / L[i, i]


@nb.njit(**JIT)
def mat_mul(a, b, out, a_transposed=False, b_transposed=False) -> None:
    """``out`` <- op(a) op(b), op the transpose where asked; ``out`` must not be ``a`` or ``b``."""
    n = a.shape[1] if a_transposed else a.shape[0]
    inner = a.shape[0] if a_transposed else a.shape[1]
    m = b.shape[0] if b_transposed else b.shape[1]
    for i in range(n):
        for j in range(m):
            s = 0.0
            for k in range(inner):
                s += (a[k, i] if a_transposed else a[i, k]) * (b[j, k] if b_transposed else b[k, j])
            out[i, j] = s


@nb.njit(**JIT)
def mat_vec(a, x, out, transposed=False) -> None:
    """``out`` <- a x (a^T x with ``transposed``); ``out`` must not be ``x``."""
    rows, cols = a.shape
    n, inner = (cols, rows) if transposed else (rows, cols)
    for i in range(n):
        s = 0.0
        for k in range(inner):
            s += (a[k, i] if transposed else a[i, k]) * x[k]
        out[i] = s


@nb.njit(**JIT)
def symmetrize(a) -> None:
    """a <- (a + a^T) / 2, in place: rounding leaves products such as L^T K L slightly asymmetric."""
    n = a.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            a[i, j] = a[j, i] = 0.5 * (a[i, j] + a[j, i])


NEAR_PI_COS = -0.9999
"""cos(angle) below which ``rotation_log`` takes the axis from the symmetric part (angle > ~179.2 deg)."""


@nb.njit(**JIT)
def rotation_log(a, b, out) -> None:
    """``out`` (3,) <- log3(a b^T) for rotation matrices a, b (3, 3): the axis-angle vector of the
    rotation from b to a (angle in [0, pi]). The angle is atan2(|v| / 2, cos) with v the axial vector of
    the skew part, exact near 0 (series) and near pi (the axis from the symmetric part)."""
    m00 = a[0, 0] * b[0, 0] + a[0, 1] * b[0, 1] + a[0, 2] * b[0, 2]
    m11 = a[1, 0] * b[1, 0] + a[1, 1] * b[1, 1] + a[1, 2] * b[1, 2]
    m22 = a[2, 0] * b[2, 0] + a[2, 1] * b[2, 1] + a[2, 2] * b[2, 2]
    m01 = a[0, 0] * b[1, 0] + a[0, 1] * b[1, 1] + a[0, 2] * b[1, 2]
    m10 = a[1, 0] * b[0, 0] + a[1, 1] * b[0, 1] + a[1, 2] * b[0, 2]
    m02 = a[0, 0] * b[2, 0] + a[0, 1] * b[2, 1] + a[0, 2] * b[2, 2]
    m20 = a[2, 0] * b[0, 0] + a[2, 1] * b[0, 1] + a[2, 2] * b[0, 2]
    m12 = a[1, 0] * b[2, 0] + a[1, 1] * b[2, 1] + a[1, 2] * b[2, 2]
    m21 = a[2, 0] * b[1, 0] + a[2, 1] * b[1, 1] + a[2, 2] * b[1, 2]
    v0, v1, v2 = m21 - m12, m02 - m20, m10 - m01  # 2 sin(angle) axis
    cos = min(1.0, max(-1.0, 0.5 * (m00 + m11 + m22 - 1.0)))
    norm_v = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    angle = np.arctan2(0.5 * norm_v, cos)
    if cos < NEAR_PI_COS:  # a a^T = (sym(M) - cos I) / (1 - cos); the largest component fixes the sign
        d = 1.0 - cos
        sq0, sq1, sq2 = (m00 - cos) / d, (m11 - cos) / d, (m22 - cos) / d
        if sq0 >= sq1 and sq0 >= sq2:
            x = np.sqrt(max(sq0, 0.0)) * (1.0 if v0 >= 0.0 else -1.0)
            y, z = (m01 + m10) / (2.0 * d * x), (m02 + m20) / (2.0 * d * x)
        elif sq1 >= sq2:
            y = np.sqrt(max(sq1, 0.0)) * (1.0 if v1 >= 0.0 else -1.0)
            x, z = (m01 + m10) / (2.0 * d * y), (m12 + m21) / (2.0 * d * y)
        else:
            z = np.sqrt(max(sq2, 0.0)) * (1.0 if v2 >= 0.0 else -1.0)
            x, y = (m02 + m20) / (2.0 * d * z), (m12 + m21) / (2.0 * d * z)
        scale = angle / np.sqrt(x * x + y * y + z * z)
        out[0], out[1], out[2] = scale * x, scale * y, scale * z
        return
    # angle / (2 sin angle) = angle / |v|; its series 1/2 + angle^2 / 12 near 0
    factor = 0.5 + angle * angle / 12.0 if angle < 1e-4 else angle / norm_v
    out[0], out[1], out[2] = factor * v0, factor * v1, factor * v2
