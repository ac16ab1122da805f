"""Bracketing of bilinear tensor norms (k_C, k_H, k'_dJp; docs/theory.md §1 and §6.4)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pa10_tuning.tensors import tensor_norm_lower_estimate, tensor_norm_over_bound


def brute_force_norm(tensor: np.ndarray, rng: np.random.Generator, draws: int = 4000) -> float:
    """max |T(y, w)| over random unit y, w: a lower bound of the true norm."""
    y = rng.normal(size=(draws, tensor.shape[1]))
    w = rng.normal(size=(draws, tensor.shape[2]))
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    return float(np.max(np.linalg.norm(np.einsum("ijk,dj,dk->di", tensor, y, w), axis=1)))


def test_rank_one_tensor_norm_is_exact():
    # T = 3 a (x) b (x) c with unit a, b, c has norm exactly 3.
    rng = np.random.default_rng(0)
    a, b, c = (v / np.linalg.norm(v) for v in rng.normal(size=(3, 5)))
    tensor = 3.0 * np.einsum("i,j,k->ijk", a, b, c)
    np.testing.assert_allclose(tensor_norm_over_bound(tensor), 3.0, rtol=1e-12)
    np.testing.assert_allclose(tensor_norm_lower_estimate(tensor), 3.0, rtol=1e-12)


def test_matrix_case_reduces_to_spectral_norm():
    # A tensor with a singleton third mode is a matrix: its bilinear norm is the spectral norm.
    rng = np.random.default_rng(1)
    matrix = rng.normal(size=(6, 7))
    tensor = matrix[:, :, None]
    np.testing.assert_allclose(tensor_norm_over_bound(tensor), np.linalg.norm(matrix, 2), rtol=1e-12)
    np.testing.assert_allclose(tensor_norm_lower_estimate(tensor), np.linalg.norm(matrix, 2), rtol=1e-9)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(st.integers(min_value=0, max_value=2**31 - 1), st.integers(2, 6), st.integers(2, 6), st.integers(2, 6))
def test_lower_estimate_le_over_bound_le_frobenius(seed, a, b, c):
    rng = np.random.default_rng(seed)
    tensor = rng.normal(size=(a, b, c))
    over = float(tensor_norm_over_bound(tensor))
    lower = float(tensor_norm_lower_estimate(tensor))
    sampled = brute_force_norm(tensor, rng, draws=500)
    assert sampled <= over * (1 + 1e-12)
    assert lower <= over * (1 + 1e-12)
    assert over <= np.linalg.norm(tensor) * (1 + 1e-12)


def test_batched_evaluation_equals_one_by_one():
    rng = np.random.default_rng(2)
    tensors = rng.normal(size=(8, 4, 5, 3))
    np.testing.assert_allclose(
        tensor_norm_over_bound(tensors), [tensor_norm_over_bound(t) for t in tensors], rtol=1e-13
    )
    np.testing.assert_allclose(
        tensor_norm_lower_estimate(tensors), [tensor_norm_lower_estimate(t) for t in tensors], rtol=1e-10
    )
