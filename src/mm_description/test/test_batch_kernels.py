"""The batched engine's fixed-order sums: the compiled kernel and the numpy fallback give the same bits, and a
sample's result does not depend on the batch around it."""

from __future__ import annotations

import numpy as np
import pytest

from mm_description import batch_kernels as bk
from mm_description import closed_form
from mm_description.batch_dynamics import BatchModel
from mm_description.dynamics import Model
from mm_description.params import PAPER


def _random(rng: np.random.Generator, *shape: int) -> np.ndarray:
    """Values over many magnitudes and both signs, zeros included: where a different order would show."""
    x = rng.standard_normal(shape) * 10.0 ** rng.integers(-8, 8, size=shape)
    x[rng.random(shape) < 0.1] = 0.0
    return x


@pytest.mark.skipif(bk.compiled_contract() is None, reason="numba is not importable (or MM_NUMBA=0)")
@pytest.mark.parametrize("K,P,N", [(15, 20, 1), (25, 73, 7), (5, 116, 256), (3, 1, 4)])
def test_the_compiled_contraction_is_the_numpy_one_bit_for_bit(K: int, P: int, N: int) -> None:
    rng = np.random.default_rng(K * P + N)
    W, X = _random(rng, K, P, N), _random(rng, P, N)
    compiled, fallback = bk.contract(W, X), bk._contract_numpy(W, X)
    assert compiled.tobytes() == fallback.tobytes()
    scale = (abs(W) * abs(X)).sum(axis=1)  # the rounding of any order of the sum is relative to this
    assert (abs(compiled - np.einsum("kpn,pn->kn", W, X)) <= 1e-13 * scale).all()


@pytest.mark.parametrize("op", ["contract", "mat_vec"])
def test_a_samples_sum_is_the_same_alone_and_in_any_batch(op: str) -> None:
    rng = np.random.default_rng(7)
    if op == "contract":
        W, X = _random(rng, 25, 116, 9), _random(rng, 116, 9)
        together = bk.contract(W, X)
        alone = np.concatenate([bk.contract(W[:, :, [n]], X[:, [n]]) for n in range(9)], axis=1)
        strided = bk.contract(W[:, :, ::2], X[:, ::2])  # a view, not a copy: the order stays
        assert strided.tobytes() == together[:, ::2].copy().tobytes()
    else:
        A, x = _random(rng, 9, 5, 5), _random(rng, 9, 5)
        together = bk.mat_vec(A, x)
        alone = np.concatenate([bk.mat_vec(A[[n]], x[[n]]) for n in range(9)])
        shared = bk.mat_vec(A[0], x)  # one matrix for every sample
        assert shared[0].tobytes() == together[0].tobytes()
    assert together.tobytes() == alone.tobytes()


def test_a_contraction_of_the_wrong_shapes_names_them() -> None:
    with pytest.raises(ValueError, match=r"W \(K, P, N\) and X \(P, N\); got \(2, 3, 4\) and \(3, 5\)"):
        bk.contract(np.zeros((2, 3, 4)), np.zeros((3, 5)))


def _spd(rng: np.random.Generator, n: int, N: int) -> np.ndarray:
    """N symmetric positive definite matrices (n, n, N) of very different scales."""
    B = rng.standard_normal((N, n, n)) * 10.0 ** rng.integers(-3, 3, size=(N, 1, 1))
    return np.moveaxis(B @ np.swapaxes(B, 1, 2) + 1e-3 * np.eye(n), 0, -1).copy()


@pytest.mark.skipif(bk.compiled_cholesky() is None, reason="numba is not importable (or MM_NUMBA=0)")
@pytest.mark.parametrize("n,N", [(5, 1), (5, 256), (3, 17)])
def test_the_compiled_cholesky_solve_is_the_numpy_one_bit_for_bit(n: int, N: int) -> None:
    rng = np.random.default_rng(n * N)
    A, b = _spd(rng, n, N), rng.standard_normal((n, N))
    compiled = bk.cholesky_solve(A, b)
    with np.errstate(invalid="ignore", divide="ignore"):
        fallback = bk._cholesky_numpy(A, b)
    assert compiled.tobytes() == fallback.tobytes()
    np.testing.assert_allclose(np.einsum("ijn,jn->in", A, compiled), b, rtol=1e-8, atol=1e-8)


def test_a_matrix_that_is_not_positive_definite_gives_nan_for_its_sample_alone() -> None:
    rng = np.random.default_rng(3)
    A, b = _spd(rng, 5, 4), rng.standard_normal((5, 4))
    A[:, :, 2] = -np.eye(5)
    x = bk.cholesky_solve(A, b)
    assert np.isnan(x[:, 2]).all() and np.isfinite(np.delete(x, 2, axis=1)).all()
    alone = np.concatenate([bk.cholesky_solve(A[:, :, [s]], b[:, [s]]) for s in range(4)], axis=1)
    assert np.array_equal(x, alone, equal_nan=True)


@pytest.mark.skipif(bk.compiled_mass_and_rhs() is None, reason="numba is not importable (or MM_NUMBA=0)")
@pytest.mark.parametrize("N", [1, 17, 256])
def test_the_compiled_model_terms_and_right_hand_side_are_the_closed_forms_bit_for_bit(N: int) -> None:
    rng = np.random.default_rng(N)
    robots = [PAPER.with_overrides(d=float(rng.uniform(0.0, 0.1)), payload_mass=float(rng.uniform(0.0, 0.3)))
              for _ in range(min(N, 4))]
    batch = BatchModel([Model(robots[i % len(robots)]) for i in range(N)])
    q_r, nu = rng.uniform(-2.5, 2.5, (N, 3)), rng.standard_normal((N, 5)) * 10.0 ** rng.integers(-4, 1, (N, 1))
    tau = rng.standard_normal((N, 5))
    P, K, c, s, nu_T = batch._inputs(q_r, nu)
    A, b = bk.mass_and_rhs(closed_form, K, c, s, nu_T, batch._E_T, np.ascontiguousarray(tau.T))
    M_bar, h_bar = closed_form.mass_and_bias(P, K, c, s, nu_T)
    assert A.tobytes() == np.ascontiguousarray(M_bar).tobytes()
    assert b.tobytes() == np.ascontiguousarray(batch.tau_bar(tau).T - h_bar).tobytes()
    M_C, G = bk.reduced_terms(closed_form, K, c, s, nu_T)
    M_C_numpy, G_numpy = closed_form.reduced_terms(P, K, c, s, nu_T)
    assert M_C.tobytes() == np.ascontiguousarray(M_C_numpy).tobytes() and G.tobytes() == G_numpy.tobytes()
