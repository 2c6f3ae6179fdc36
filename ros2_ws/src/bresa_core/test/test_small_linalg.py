"""The compiled kernels of the tick against numpy: small linear algebra, the impedance law's NaN path,
the ensemble forward with its folded normalization."""

import numpy as np
import pytest

from bresa_core.ensemble_mlp import EnsembleMLP
from bresa_core.small_linalg import (
    cholesky_lower,
    rotation_log,
    solve_lower,
    solve_lower_transposed,
    symmetric_eigen,
)


def spd(rng, n=6, spread=1e4):
    q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return (q * np.geomspace(1.0 / spread, 1.0, n)) @ q.T


def test_cholesky_matches_numpy_and_refuses_an_indefinite_matrix():
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = spd(rng)
        L = np.full((6, 6), np.nan)
        assert cholesky_lower(a, L)
        np.testing.assert_allclose(L, np.linalg.cholesky(a), rtol=1e-10, atol=1e-13)
    indefinite = np.diag([1.0, 2.0, -1.0, 1.0, 1.0, 1.0])
    assert not cholesky_lower(indefinite, np.zeros((6, 6)))
    assert not cholesky_lower(np.full((6, 6), np.nan), np.zeros((6, 6)))


def test_symmetric_eigen_is_ascending_orthonormal_and_reconstructs():
    rng = np.random.default_rng(1)
    for spread in (1.0, 1e4, 1e12):
        a = spd(rng, spread=spread)
        work = a.copy()
        values, vectors = np.zeros(6), np.zeros((6, 6))
        assert symmetric_eigen(work, values, vectors)
        np.testing.assert_allclose(values, np.linalg.eigvalsh(a), rtol=1e-9, atol=1e-15 * np.abs(a).max())
        assert np.all(np.diff(values) >= 0.0)
        np.testing.assert_allclose(vectors.T @ vectors, np.eye(6), atol=1e-12)
        np.testing.assert_allclose((vectors * values) @ vectors.T, a, atol=1e-12 * np.abs(a).max())
    # repeated eigenvalues and a zero matrix
    values, vectors = np.zeros(6), np.zeros((6, 6))
    assert symmetric_eigen(np.diag([2.0, 1.0, 1.0, 0.0, 0.0, 3.0]), values, vectors)
    np.testing.assert_array_equal(values, [0.0, 0.0, 1.0, 1.0, 2.0, 3.0])
    assert symmetric_eigen(np.zeros((6, 6)), values, vectors)
    assert not symmetric_eigen(np.full((6, 6), np.nan), values, vectors)


def test_lower_transposed_solve():
    rng = np.random.default_rng(2)
    L = np.linalg.cholesky(spd(rng))
    b = rng.normal(size=(6, 6))
    out = np.zeros((6, 6))
    solve_lower_transposed(L, b, out)
    np.testing.assert_allclose(L.T @ out, b, atol=1e-9)


def test_lower_solve():
    rng = np.random.default_rng(3)
    L = np.linalg.cholesky(spd(rng, n=7))
    b = rng.normal(size=(7, 6))
    out = np.zeros((7, 6))
    solve_lower(L, b, out)
    np.testing.assert_allclose(L @ out, b, atol=1e-9)


@pytest.mark.parametrize(
    "angle", [0.0, 1e-12, 1e-7, 9.9e-5, 1.01e-4, 1e-3, 0.3, 1.0, 2.0, 3.0, np.pi - 1.3e-2, np.pi - 1e-4, np.pi - 1e-8]
)
def test_rotation_log_matches_pinocchio_near_zero_in_between_and_near_pi(angle):
    import pinocchio as pin

    rng = np.random.default_rng(int(angle * 1e6) % 1000)
    out = np.zeros(3)
    for _ in range(50):
        axis = rng.normal(size=3)
        a = pin.exp3(rng.normal(size=3))
        b = pin.exp3(axis / np.linalg.norm(axis) * angle).T @ a  # a b^T = exp3(axis angle)
        rotation_log(a, b, out)
        np.testing.assert_allclose(out, pin.log3(a @ b.T), atol=1e-9)
    # at exactly pi both signs of the axis are the rotation
    rotation_log(np.eye(3), pin.exp3(np.array([0.0, 0.6, 0.8]) * np.pi), out)
    np.testing.assert_allclose(pin.exp3(out), pin.exp3(np.array([0.0, 0.6, 0.8]) * np.pi).T, atol=1e-12)
    rotation_log(np.full((3, 3), np.nan), np.eye(3), out)
    assert np.isnan(out).all()


def test_the_impedance_law_propagates_a_nan_state_to_the_torque():
    from bresa_core.impedance import CartesianImpedance, ImpedanceTarget
    from bresa_core.robot_model import HOME_POSTURE, load_pinocchio

    model, data, tip = load_pinocchio()
    law = CartesianImpedance(model, data, tip)
    dq = np.zeros(7)
    dq[2] = np.nan
    law.forward(HOME_POSTURE.copy(), dq)
    target = ImpedanceTarget(np.zeros(3), np.eye(3), np.zeros(3), np.eye(6) * 100.0)
    assert np.isnan(law.torque(target)).any()
    assert np.isnan(law.torque(target, np.zeros(7))).any()  # saturation keeps the NaN: the caller checks


def twin(rng, sizes=(7, 16, 8, 1), n=2):
    return [
        (rng.normal(size=(n, a, b)).astype(np.float32), rng.normal(size=(n, 1, b)).astype(np.float32))
        for a, b in zip(sizes[:-1], sizes[1:])
    ]


def reference_forward(layers, x, sigmoid):
    h = np.broadcast_to(x.astype(np.float64), (layers[0][0].shape[0], 1, x.size))
    for i, (w, b) in enumerate(layers):
        h = h @ w.astype(np.float64) + b
        if i < len(layers) - 1:
            h = np.maximum(h, 0.0)
    out = h.reshape(-1)
    return 1.0 / (1.0 + np.exp(-out)) if sigmoid else out


def test_ensemble_forward_folds_the_normalization_and_joins_the_two_inputs():
    rng = np.random.default_rng(3)
    layers = twin(rng)
    center, scale = rng.normal(size=7), rng.uniform(0.5, 2.0, 7)
    mlp = EnsembleMLP(layers, True, center, scale)
    plain = EnsembleMLP(layers, False)
    for _ in range(10):
        s, a = rng.normal(size=5), rng.normal(size=2)
        x = (np.concatenate([s, a]) - center) / scale
        expected = reference_forward(layers, x, True)
        assert mlp.max_output(s, a) == pytest.approx(expected.max(), rel=1e-5)
        np.testing.assert_allclose(plain(x), reference_forward(layers, x, False), rtol=1e-4, atol=1e-5)
    with pytest.raises(ValueError, match="7 values"):
        mlp.max_output(np.zeros(5), np.zeros(3))
    with pytest.raises(ValueError, match="float32"):
        EnsembleMLP([(w.astype(np.float64), b) for w, b in layers], True)
    with pytest.raises(ValueError, match="scale non-zero"):
        EnsembleMLP(layers, True, center, np.zeros(7))


def test_a_nan_input_gives_a_nan_risk():
    mlp = EnsembleMLP(twin(np.random.default_rng(4)), True)
    assert np.isnan(mlp.max_output(np.array([np.nan, 0, 0, 0, 0]), np.zeros(2)))


def test_products_and_symmetrize_match_numpy():
    from bresa_core.small_linalg import mat_mul, mat_vec, symmetrize

    rng = np.random.default_rng(5)
    a, b, x = rng.normal(size=(6, 7)), rng.normal(size=(7, 6)), rng.normal(size=7)
    for op_a, op_b, A, B in ((False, False, a, b), (True, False, b, b), (False, True, a, a), (True, True, b, a)):
        out = np.zeros(((A.T if op_a else A).shape[0], (B.T if op_b else B).shape[1]))
        mat_mul(A, B, out, op_a, op_b)
        np.testing.assert_allclose(out, (A.T if op_a else A) @ (B.T if op_b else B), atol=1e-12)
    out = np.zeros(6)
    mat_vec(a, x, out)
    np.testing.assert_allclose(out, a @ x, atol=1e-12)
    out = np.zeros(7)
    mat_vec(a, x[:6], out, True)
    np.testing.assert_allclose(out, a.T @ x[:6], atol=1e-12)
    c = rng.normal(size=(6, 6))
    expected = 0.5 * (c + c.T)
    symmetrize(c)
    np.testing.assert_array_equal(c, expected)


@pytest.mark.parametrize("sizes", [(7, 16, 8, 1), (5, 13, 6, 1), (16, 256, 256, 1), (3, 1)])
def test_ensemble_forward_is_the_one_row_at_a_time_float32_sum_bit_for_bit(sizes):
    """The kernel adds four weight rows per pass and skips zero inputs: the same float32 operations, in
    input order, as adding one row at a time (odd widths take the remainder path)."""
    rng = np.random.default_rng(sum(sizes))
    layers = twin(rng, sizes)
    mlp = EnsembleMLP(layers, False)
    for _ in range(20):
        x = rng.normal(size=sizes[0])
        x[rng.random(sizes[0]) < 0.3] = 0.0
        expected = []
        for m in range(2):
            h = x.astype(np.float32)
            for i, (w, b) in enumerate(layers):
                out = b[m, 0].copy()
                for k in np.flatnonzero(h):
                    out = out + h[k] * w[m, k]
                h = np.maximum(out, np.float32(0.0)) if i < len(layers) - 1 else out
            expected.append(float(h[0]))
        assert mlp(x).tolist() == expected
