"""The bounds of the Lyapunov function and of its decay along the nominal system.

λ1 and λ2 (with the printed P1 and the improved P1*), the decay rate λ3 of Q, and the two
conditions on the gains that these bounds require.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .conditions import Condition

if TYPE_CHECKING:
    from .split import Split


def _block_eigenvalues(p: np.ndarray, r: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (min, max) of symmetric 2x2 blocks [[p, r], [r, t]], closed form (docs/theory.md §3)."""
    root = np.sqrt((p - t) ** 2 + 4 * r**2)
    high = 0.5 * (p + t + root)
    # λmin = det / λmax avoids the cancellation of (p + t - root) when λmin << λmax.
    with np.errstate(divide="ignore", invalid="ignore"):
        low = np.where(high > 0, (p * t - r * r) / high, 0.5 * (p + t - root))
    return low, high


def lyapunov_bounds(lambda_m: float, lambda_M: float, split: Split) -> dict[str, Any]:
    """λ1 and λ2 of Eq. (30) and Eq. (31), printed and improved, with the matrices (docs/theory.md §3, §8.1).

    Lyapunov function Eq. (29) regrouped as (D1); λ1 <= V/|z|^2 <= λ2.

    The printed P1 is the chapter's, generalised to per-joint α as in docs/theory.md §8.1:
    ``[[1/2, 0, 0], [0, min_j α_j p_j + α_min^2 λm / 2, -α_max λM / 2], [0, ., λm / 2]]``.
    The improved bound takes the per-joint blocks ``B_j^-`` of (D2); λ2 the blocks ``B_j^+``.

    Returns:
        ``lambda1_printed``, ``lambda1_improved``, ``lambda2``, and the 3x3 matrices ``P1``,
        ``P1_star`` (the worst joint's block) and ``P2`` (the worst joint's block).
    """
    alpha, nominal = split.alpha, split.nominal
    a_min, a_max = float(alpha.min()), float(alpha.max())
    diagonal = float(np.min(alpha * nominal)) + 0.5 * a_min**2 * lambda_m
    off = -0.5 * a_max * lambda_M
    printed_low, _ = _block_eigenvalues(np.array(diagonal), np.array(off), np.array(0.5 * lambda_m))

    minus_p = alpha * nominal + 0.5 * lambda_m * alpha**2
    minus_r = 0.5 * lambda_m * alpha
    minus_t = np.full_like(alpha, 0.5 * lambda_m)
    minus_low, _ = _block_eigenvalues(minus_p, minus_r, minus_t)
    plus_p = alpha * nominal + 0.5 * lambda_M * alpha**2
    plus_r = 0.5 * lambda_M * alpha
    plus_t = np.full_like(alpha, 0.5 * lambda_M)
    _, plus_high = _block_eigenvalues(plus_p, plus_r, plus_t)
    worst_minus, worst_plus = int(np.argmin(minus_low)), int(np.argmax(plus_high))

    def matrix(p: float, r: float, t: float) -> tuple[tuple[float, ...], ...]:
        return ((0.5, 0.0, 0.0), (0.0, float(p), float(r)), (0.0, float(r), float(t)))

    return {
        "lambda1_printed": min(0.5, float(printed_low)),
        "lambda1_improved": min(0.5, float(minus_low.min())),
        "lambda2": max(0.5, float(plus_high.max())),
        "P1": matrix(diagonal, off, 0.5 * lambda_m),
        "P1_star": matrix(minus_p[worst_minus], minus_r[worst_minus], minus_t[worst_minus]),
        "P2": matrix(plus_p[worst_plus], plus_r[worst_plus], plus_t[worst_plus]),
    }


def condition_33(lambda_m: float, lambda_M: float, split: Split, required: bool) -> Condition:
    """Eq. (33), strict: the printed P1 > 0 (docs/theory.md §3, E8), generalised to per-joint α (§8.1).

    Scalar gains: ``k_i < 2 k_p^2 λm / (λM^2 - λm^2)``. Per joint:
    ``(α_max^2 λM^2 - α_min^2 λm^2) / 2 < λm min_j α_j p_j``; the two agree for uniform gains.
    The condition is void (always holds) when λM = λm and α is uniform.
    """
    a_min, a_max = float(split.alpha.min()), float(split.alpha.max())
    lhs = 0.5 * (a_max**2 * lambda_M**2 - a_min**2 * lambda_m**2)
    rhs = lambda_m * float(np.min(split.alpha * split.nominal))
    statement = (
        "printed P1 > 0: k_i < 2 k_p^2 λm/(λM^2 - λm^2) (per joint: (α_max^2 λM^2 - α_min^2 λm^2)/2 < λm min α_j p_j)"
    )
    return Condition.compare("eq33", "(33)", statement, lhs, rhs, required=required)


def nominal_decay(
    lambda_min_K: float, k_J: float, split: Split
) -> tuple[float, tuple[tuple[float, ...], ...], Condition]:
    """λ3 = λmin(Q) of Eq. (36)-(38) in closed form (D3), and condition Eq. (39).

    ``Q = [[λmin(K), 0, -k_J/2], [0, α k_i, 0], [-k_J/2, 0, k_p]]`` with ``k_p -> min_j p_j`` and
    ``α k_i -> min_j α_j^2 p_j`` (docs/theory.md §8.1). (39), ``λmin(K) k_p > k_J^2 / 4``, is necessary and
    sufficient for Q > 0.
    """
    p_min, q_xi = split.p_min, split.q_xi
    block_low, _ = _block_eigenvalues(np.array(lambda_min_K), np.array(-0.5 * k_J), np.array(p_min))
    lambda3 = min(q_xi, float(block_low))
    q_matrix = ((lambda_min_K, 0.0, -0.5 * k_J), (0.0, q_xi, 0.0), (-0.5 * k_J, 0.0, p_min))
    condition = Condition.compare("eq39", "(39)", "Q > 0: k_J^2/(4 k_p) < λmin(K)", k_J**2 / (4 * p_min), lambda_min_K)
    return lambda3, q_matrix, condition
