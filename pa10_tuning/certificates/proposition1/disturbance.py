"""The coefficients ς0, ς1, ς2 of the disturbance bound: variants A and B, and the null-space extension E1."""

from __future__ import annotations

from typing import Any

from .constants import ModelConstants, TaskConstants
from .settings import AnalysisSettings


def disturbance_coefficients(
    constants: ModelConstants, task: TaskConstants, k_K: Any, alpha_max: Any, settings: AnalysisSettings
) -> dict[str, Any]:
    """ς0, ς1, ς2 of Eq. (26) by docs/theory.md (D14); variant A reduces to (D10), B to (D11) without E1.

    They bound the disturbance d of Eq. (25): |d| <= ς2 |z|^2 + ς1 |z| + ς0.

    ``a = k_Jp B_v``, ``b = k_Jp k_K``; with E1, ``a_N = a + c0`` and
    ``c1 = c0 (k'_dJp k_J + k_Jp k_H) + h0``. α is α_max for per-joint gains (docs/theory.md §8.1).
    Plain arithmetic only, so k_K and α_max may be floats or casadi expressions (the synthesis NLP).
    """
    c = constants
    a = c.k_Jp * task.B_v
    b = c.k_Jp * k_K
    use_e1 = settings.null_space and task.has_null_space
    c0 = task.c0 if use_e1 else 0.0
    c1 = c0 * (c.k_dJp_rate * c.k_J + c.k_Jp * c.k_H) + task.h0 if use_e1 else 0.0
    a_n = a + c0
    if settings.variant == "A":
        d0, d1, d2 = c.k_dJp * task.B_v, c.k_dJp * k_K, 0.0
    else:
        d0 = c.k_dJp_rate * a_n * task.B_v
        d1 = c.k_dJp_rate * (a_n * k_K + (b + 1) * task.B_v)
        d2 = c.k_dJp_rate * (b + 1) * k_K
    alpha = alpha_max
    return {
        "varsigma0": c.k_M * (d0 + c.k_Jp * task.B_a + c1 * a_n) + c.k_C * a_n**2 + c.k_g,
        "varsigma1": c.k_M * (d1 + c.k_Jp * k_K * (k_K + c.k_J) + c1 * (b + 1) + alpha)
        + c.k_C * a_n * (2 * b + 1 + alpha),
        "varsigma2": c.k_M * d2 + c.k_C * (b + 1) * (b + alpha),
        "a": a,
        "b": b,
        "a_N": a_n,
        "c0": c0,
        "c1": c1,
        "D0": d0,
        "D1": d1,
        "D2": d2,
    }
