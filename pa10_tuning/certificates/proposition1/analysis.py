"""The θ-independent analysis of one split of the gains: Lyapunov bounds, decay rate and disturbance."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .conditions import Condition
from .constants import ModelConstants, TaskConstants
from .disturbance import disturbance_coefficients
from .lyapunov import condition_33, lyapunov_bounds, nominal_decay
from .settings import AnalysisSettings
from .theta import ThetaParametrisation

if TYPE_CHECKING:
    from .split import Split


@dataclass(frozen=True, eq=False)
class Analysis(ThetaParametrisation):
    """The θ-independent part of the certificate for one split; methods evaluate θ-dependent numbers.

    Every attribute is an intermediate of docs/theory.md §10's algorithm, steps 2-7.
    """

    settings: AnalysisSettings
    split: Split
    lambda1: float
    lambda1_printed: float
    lambda1_improved: float
    lambda2: float
    lambda3: float
    P1: tuple[tuple[float, ...], ...]
    P1_star: tuple[tuple[float, ...], ...]
    P2: tuple[tuple[float, ...], ...]
    Q: tuple[tuple[float, ...], ...]
    eq33: Condition
    eq39: Condition
    varsigma: tuple[float, float, float]
    terms: Mapping[str, float]
    lambda_min_K: float
    k_K: float
    r0: float

    @property
    def valid(self) -> bool:
        """Whether Proposition 1 applies at all: λ1 > 0 (with (33) if required) and (39)."""
        return self.lambda1 > 0 and self.eq39.holds and (self.eq33.holds or not self.eq33.required)


def analyse(
    constants: ModelConstants,
    task: TaskConstants,
    K: np.ndarray,
    split: Split,
    settings: AnalysisSettings,
) -> Analysis:
    """Steps 2-7 of docs/theory.md §10 for one split of the gains.

    Args:
        constants: Model constants.
        task: B_v, B_a, r0 and the E1 constants.
        K: Outer-loop gain [1/s], (m, m), symmetric positive definite.
        split: Nominal/excess split of the PI gains.
        settings: Which bounds to use (see :class:`AnalysisSettings`).
    """
    eigenvalues = np.linalg.eigvalsh(K)
    lambda_min_K, k_K = float(eigenvalues[0]), float(eigenvalues[-1])
    lyap = lyapunov_bounds(constants.lambda_min_M, constants.lambda_max_M, split)
    eq33 = condition_33(constants.lambda_min_M, constants.lambda_max_M, split, settings.lyapunov == "printed")
    lambda3, q_matrix, eq39 = nominal_decay(lambda_min_K, constants.k_J, split)
    terms = disturbance_coefficients(constants, task, k_K, float(split.alpha.max()), settings)
    lambda1 = lyap["lambda1_printed"] if settings.lyapunov == "printed" else lyap["lambda1_improved"]
    return Analysis(
        settings=settings,
        split=split,
        lambda1=lambda1,
        lambda1_printed=lyap["lambda1_printed"],
        lambda1_improved=lyap["lambda1_improved"],
        lambda2=lyap["lambda2"],
        lambda3=lambda3,
        P1=lyap["P1"],
        P1_star=lyap["P1_star"],
        P2=lyap["P2"],
        Q=q_matrix,
        eq33=eq33,
        eq39=eq39,
        varsigma=(terms["varsigma0"], terms["varsigma1"], terms["varsigma2"]),
        terms=terms,
        lambda_min_K=lambda_min_K,
        k_K=k_K,
        r0=task.r0,
    )
