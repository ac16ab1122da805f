"""Norms of the bilinear maps the model constants bound (k_C, k_H, k'_dJp; docs/theory.md §1, §6.4).

A 3-tensor ``T[i, j, k]`` defines the bilinear map ``(y, w) -> sum_jk T[:, j, k] y_j w_k``; its norm
``sup_{|y| = |w| = 1} |T(y, w)|`` is the tensor's spectral norm, invariant under permuting the modes.
Computing it exactly is hard in general, so two cheap numbers bracket it:

* a rigorous over-bound: the smallest spectral norm of the three unfoldings (each is at least the
  tensor norm, and at most the Frobenius norm ``(sum T_ijk^2)^(1/2)`` that docs/theory.md §1 names);
* a lower estimate: the value ``T(x, y, w)`` at unit vectors found by the alternating (higher-order)
  power method, which never exceeds the norm.

All functions take stacked tensors (..., a, b, c).
"""

from __future__ import annotations

import numpy as np


def _unfolding_grams(tensor: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gram matrices of the three unfoldings, (..., a, a), (..., b, b), (..., c, c)."""
    *batch, a, b, c = tensor.shape
    mode_a = tensor.reshape(*batch, a, b * c)
    mode_b = np.swapaxes(tensor, -3, -2).reshape(*batch, b, a * c)
    mode_c = tensor.reshape(*batch, a * b, c)
    return (
        mode_a @ np.swapaxes(mode_a, -1, -2),
        mode_b @ np.swapaxes(mode_b, -1, -2),
        np.swapaxes(mode_c, -1, -2) @ mode_c,
    )


def tensor_norm_over_bound(tensor: np.ndarray) -> np.ndarray:
    """Rigorous over-bound of the bilinear norm: min over modes of the unfolding spectral norm.

    Args:
        tensor: (..., a, b, c).

    Returns:
        (...,) values, each >= the tensor's spectral norm and <= its Frobenius norm.
    """
    largest = [np.linalg.eigvalsh(g)[..., -1] for g in _unfolding_grams(tensor)]
    return np.sqrt(np.maximum(np.minimum(np.minimum(largest[0], largest[1]), largest[2]), 0.0))


def tensor_norm_lower_estimate(tensor: np.ndarray, iterations: int = 30) -> np.ndarray:
    """Lower estimate of the bilinear norm by the alternating power method.

    Starts from the leading eigenvectors of the mode-b and mode-c unfolding Grams and alternates
    ``x <- T(., y, w)``, ``y <- T(x, ., w)``, ``w <- T(x, y, .)``; the value never decreases and never
    exceeds the norm.

    Args:
        tensor: (..., a, b, c).
        iterations: Number of sweeps.

    Returns:
        (...,) values ``T(x, y, w)`` with unit x, y, w.
    """
    _, gram_b, gram_c = _unfolding_grams(tensor)
    y = np.linalg.eigh(gram_b)[1][..., :, -1]
    w = np.linalg.eigh(gram_c)[1][..., :, -1]

    def unit(v: np.ndarray) -> np.ndarray:
        norm = np.linalg.norm(v, axis=-1, keepdims=True)
        return v / np.where(norm > 0, norm, 1.0)

    x = unit(np.einsum("...ijk,...j,...k->...i", tensor, y, w))
    for _ in range(iterations):
        y = unit(np.einsum("...ijk,...i,...k->...j", tensor, x, w))
        w = unit(np.einsum("...ijk,...i,...j->...k", tensor, x, y))
        x = unit(np.einsum("...ijk,...j,...k->...i", tensor, y, w))
    return np.abs(np.einsum("...ijk,...i,...j,...k->...", tensor, x, y, w))
