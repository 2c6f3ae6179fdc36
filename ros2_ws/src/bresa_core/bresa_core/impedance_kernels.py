"""The compiled (numba) kernels of the impedance tick: ``impedance.CartesianImpedance`` calls one after
Pinocchio's kinematics and dynamics (``forward_tick``: ``forward_terms`` on the tick's state buffer) and
one for the law (``impedance_torque``, or ``trajectory_torque`` with the reference of a trajectory's tick),
each on the caller's arrays; ``saturate_into`` is the torque saturation that ``impedance.saturate_torque``
and the law share. The 6 x 6 and 7 x 7 algebra is ``small_linalg``'s.

A call from Python into a kernel costs about as much as a 6 x 6 product per array it is handed, so the
tick's quantities live in one state buffer (``state_views``) and each tick makes two calls."""

from __future__ import annotations

import numba as nb
import numpy as np

from bresa_core.small_linalg import (
    JIT,
    cholesky_lower,
    mat_mul,
    mat_vec,
    rotation_log,
    solve_lower,
    solve_lower_transposed,
    symmetric_eigen,
    symmetrize,
)
from bresa_core.trajectory import reference_at


@nb.njit(**JIT)
def saturate_into(tau, tau_prev, lower, upper, max_delta, out) -> None:
    """out <- tau rate-limited to tau_prev +/- max_delta, then clipped to [lower, upper]; NaN in tau or
    tau_prev gives NaN (the caller checks the command for finiteness)."""
    for k in range(tau.shape[0]):
        x = tau[k]
        if x == x:
            high, low = tau_prev[k] + max_delta[k], tau_prev[k] - max_delta[k]
            if not x <= high:  # (a NaN bound gives NaN)
                x = high
            if not x >= low:
                x = low
            if x > upper[k]:
                x = upper[k]
            if x < lower[k]:
                x = lower[k]
        out[k] = x


N = 6
"""Task-space dimension (the twist, the wrench)."""
AT_E, AT_EDOT, AT_B, AT_L, AT_C, AT_T, AT_G2, AT_A, AT_G, AT_W, AT_TAU = 0, 6, 12, 48, 84, 120, 156, 162, 168, 174, 210
"""Offsets into the tick's work buffer (float64, ``AT_TAU + nv``): x~ (6), x~dot (6), four (6, 6) work
matrices, three (6,) work vectors, g = 2 zeta sqrt(eig) (6), W (6, 6) with W W^T = Lambda, the law's tau
(nv). ``impedance.CartesianImpedance`` keeps views of the parts its properties report."""
LIMITS = 4
"""Offset of the joint limits in the constants (regularization, max trace, floor, roundoff first):
lower (nv), upper (nv), max_delta (nv)."""


@nb.njit(**JIT)
def forward_terms(J, M, q, dq, k_posture, k_ns, d_ns, work, twist, tau0, JMinv) -> None:
    """twist (6,) <- J dq; tau0 (nv,) <- the posture torque k_ns (q_posture - q) - d_ns dq; JMinv (6, nv)
    <- J M^-1 by a Cholesky factor of M (its upper triangle, as the CRBA fills it; NaN if M is not
    positive definite). ``work``: (2 nv^2 + 3 nv 6,) float64."""
    nv = q.shape[0]
    mat_vec(J, dq, twist)
    for k in range(nv):
        tau0[k] = k_posture[k] - k_ns[k] * q[k] - d_ns[k] * dq[k]
    sym = work[0 : nv * nv].reshape((nv, nv))
    factor = work[nv * nv : 2 * nv * nv].reshape((nv, nv))
    rhs = work[2 * nv * nv : 2 * nv * nv + nv * N].reshape((nv, N))
    mid = work[2 * nv * nv + nv * N : 2 * nv * nv + 2 * nv * N].reshape((nv, N))
    sol = work[2 * nv * nv + 2 * nv * N : 2 * nv * nv + 3 * nv * N].reshape((nv, N))
    for i in range(nv):
        for j in range(i + 1):
            sym[i, j] = M[j, i]
        for j in range(N):
            rhs[i, j] = J[j, i]
    if not cholesky_lower(sym, factor):
        JMinv[:, :] = np.nan
        return
    solve_lower(factor, rhs, mid)  # M^-1 J^T = L^-T L^-1 J^T
    solve_lower_transposed(factor, mid, sol)
    for i in range(N):
        for k in range(nv):
            JMinv[i, k] = sol[k, i]


@nb.njit(**JIT)
def impedance_torque(
    J, JMinv, tau0, c, p, R, twist, p_d, v_d, R_d, K, K4, tau_prev, consts, saturate, work, out
) -> bool:
    """``impedance.CartesianImpedance.torque``'s kernel, ``_law_torque`` (below) for its Python callers: one
    signature here whatever the cache holds (``trajectory_torque``'s constant ``saturate``, a literal in
    numba's typing, compiles a second one, into ``_law_torque`` only)."""
    return _law_torque(J, JMinv, tau0, c, p, R, twist, p_d, v_d, R_d, K, K4, tau_prev, consts, saturate, work, out)


@nb.njit(**JIT)
def _law_torque(J, JMinv, tau0, c, p, R, twist, p_d, v_d, R_d, K, K4, tau_prev, consts, saturate, work, out) -> bool:
    """One tick of ``impedance.CartesianImpedance.torque`` after ``forward_terms``: x~ = [p_d - p,
    log3(R_d R^T)], x~dot, W (Lambda = W W^T), g and the law's tau into ``work`` (offsets
    ``AT_E``..``AT_TAU``) and, with ``saturate``, the rate-limited and clipped ``out``. ``consts``:
    regularization, max trace(Lambda), floor on eig(Lambda^-1), roundoff, then the limits (``LIMITS``).
    Returns whether the floored path ran (near a singularity). NaN in the state propagates to tau."""
    n = N
    nv = J.shape[1]
    regularization, max_trace, floor, roundoff = consts[0], consts[1], consts[2], consts[3]
    e, edot = work[AT_E : AT_E + n], work[AT_EDOT : AT_EDOT + n]
    B = work[AT_B : AT_B + n * n].reshape((n, n))
    L = work[AT_L : AT_L + n * n].reshape((n, n))
    C = work[AT_C : AT_C + n * n].reshape((n, n))
    T = work[AT_T : AT_T + n * n].reshape((n, n))
    g2, a, g = work[AT_G2 : AT_G2 + n], work[AT_A : AT_A + n], work[AT_G : AT_G + n]
    W = work[AT_W : AT_W + n * n].reshape((n, n))
    tau = work[AT_TAU : AT_TAU + nv]
    for i in range(3):
        e[i] = p_d[i] - p[i]
        edot[i] = v_d[i] - twist[i]
        edot[i + 3] = -twist[i + 3]
    rotation_log(R_d, R, e[3:])
    mat_mul(JMinv, J, B, b_transposed=True)  # Lambda^-1 = J M^-1 J^T (+ regularization)
    for i in range(n):
        B[i, i] += regularization
    # fast path: Lambda^-1 = L L^T, (L^T 4 zeta^2 K L) V = V diag(g2), W = L^-T V: W W^T = Lambda
    near_singular = not cholesky_lower(B, L)
    if not near_singular:
        mat_mul(K4, L, T)
        mat_mul(L, T, C, a_transposed=True)
        symmetrize(C)
        symmetric_eigen(C, g2, T)
        solve_lower_transposed(L, T, W)
        near_singular = not np.sum(W * W) <= max_trace  # trace(W W^T) = trace(Lambda); NaN-safe
    if near_singular:  # Lambda^-1 = U diag(a) U^T, a floored; L^-T = U diag(sqrt a); W = U diag(a^-1/2) V
        C[:, :] = B
        symmetric_eigen(C, a, L)  # L holds U
        for k in range(n):
            a[k] = np.sqrt(a[k] if a[k] > floor or a[k] != a[k] else floor)
        for i in range(n):  # B = U diag(a), C = B^T (4 zeta^2 K) B
            for j in range(n):
                B[i, j] = L[i, j] * a[j]
        mat_mul(K4, B, T)
        mat_mul(B, T, C, a_transposed=True)
        symmetrize(C)
        symmetric_eigen(C, g2, T)
        for i in range(n):  # B = U diag(a^-1/2), W = B V
            for j in range(n):
                B[i, j] = L[i, j] / a[j]
        mat_mul(B, T, W)
    top = g2[n - 1]
    for i in range(n):  # eigenvalues ascending; roundoff of the zero modes is no damping
        v = g2[i] - roundoff * top
        g[i] = 0.0 if v <= 0.0 else np.sqrt(v)
    # w - J^+T tau0 = K x~ + W (g * W^T x~dot - W^T J M^-1 tau0)
    mat_vec(JMinv, tau0, a)
    mat_vec(W, a, g2, transposed=True)  # W^T J M^-1 tau0 (g2 is free now)
    mat_vec(W, edot, a, transposed=True)  # W^T x~dot
    for j in range(n):
        g2[j] = g[j] * a[j] - g2[j]
    mat_vec(W, g2, a)
    mat_vec(K, e, g2)
    for i in range(n):
        a[i] += g2[i]  # f = w - J^+T tau0
    mat_vec(J, a, tau, transposed=True)
    for k in range(nv):  # Eq. 2 + nullspace + Coriolis
        tau[k] += tau0[k] + c[k]
    if saturate:  # rate limit about tau_prev, then the joint limits
        saturate_into(
            tau,
            tau_prev,
            consts[LIMITS : LIMITS + nv],
            consts[LIMITS + nv : LIMITS + 2 * nv],
            consts[LIMITS + 2 * nv : LIMITS + 3 * nv],
            out,
        )
    return near_singular


def state_size(nv: int) -> int:
    """Length (float64) of the tick's state buffer of a robot with ``nv`` joints (``state_views``)."""
    return 2 * N * nv + 4 * nv + 24


@nb.njit(**JIT)
def state_views(state, nv):
    """Views of the tick's state buffer (``state_size(nv)``,): J (6, nv) and J M^-1 (6, nv), the posture
    torque tau0, C(q, dq) dq, q and dq (nv each), the tip's p (3) and R (3, 3), its twist (6), and the
    reference p_d, v_d (3 each), in this order. Python's views (``impedance.CartesianImpedance``) are
    this function's too."""
    J = state[0 : N * nv].reshape((N, nv))
    JMinv = state[N * nv : 2 * N * nv].reshape((N, nv))
    o = 2 * N * nv
    tau0, c, q, dq = (
        state[o : o + nv],
        state[o + nv : o + 2 * nv],
        state[o + 2 * nv : o + 3 * nv],
        state[o + 3 * nv : o + 4 * nv],
    )
    o += 4 * nv
    p, R, twist = state[o : o + 3], state[o + 3 : o + 12].reshape((3, 3)), state[o + 12 : o + 18]
    return J, JMinv, tau0, c, q, dq, p, R, twist, state[o + 18 : o + 21], state[o + 21 : o + 24]


@nb.njit(**JIT)
def forward_tick(J_in, M, c_in, p_in, R_in, q_in, dq_in, wrench, gains, state, work, out) -> None:
    """After Pinocchio's kinematics and dynamics: J (6, nv), C(q, dq) dq, p, R, q and dq copied into
    ``state`` (``state_views``), then ``forward_terms`` there with ``gains`` = [k_ns q_posture, k_ns,
    d_ns] (nv each). ``out`` (6 + len(wrench),), unless empty, <- [p, v (the twist's first 3), wrench]:
    the controller's s_hat. ``work``: ``forward_terms``'."""
    nv = q_in.shape[0]
    J, JMinv, tau0, c, q, dq, p, R, twist, _, _ = state_views(state, nv)
    for i in range(N):
        for k in range(nv):
            J[i, k] = J_in[i, k]
    for k in range(nv):
        c[k], q[k], dq[k] = c_in[k], q_in[k], dq_in[k]
    for i in range(3):
        p[i] = p_in[i]
        for j in range(3):
            R[i, j] = R_in[i, j]
    forward_terms(J, M, q, dq, gains[0:nv], gains[nv : 2 * nv], gains[2 * nv : 3 * nv], work, twist, tau0, JMinv)
    if out.shape[0] > 0:
        for i in range(3):
            out[i], out[3 + i] = p[i], twist[i]
        for i in range(wrench.shape[0]):
            out[6 + i] = wrench[i]


@nb.njit(**JIT)
def trajectory_torque(trajectory, k, state, R_d, K, K4, tau_prev, consts, work, out) -> bool:
    """``impedance_torque`` (saturated into ``out``) toward the reference of ``trajectory`` (the params of
    ``trajectory.LinearTrajectory``) at tick ``k``, written into the state's p_d, v_d; the rest of the
    state from the last ``forward_tick``. Returns whether the floored path ran."""
    J, JMinv, tau0, c, _, _, p, R, twist, p_d, v_d = state_views(state, out.shape[0])
    reference_at(trajectory, k, p_d, v_d)
    return _law_torque(J, JMinv, tau0, c, p, R, twist, p_d, v_d, R_d, K, K4, tau_prev, consts, True, work, out)
