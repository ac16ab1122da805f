"""Which bounds the analysis uses: the ``paper`` and ``rigorous`` modes of the certificate."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from ...errors import InputError

Mode = Literal["paper", "rigorous"]
MODES: tuple[Mode, ...] = ("paper", "rigorous")


@dataclass(frozen=True)
class AnalysisSettings:
    """Which bounds the analysis uses (docs/theory.md §10, suggested modes).

    Attributes:
        lyapunov: ``printed`` (P1 of (31), needs (33)) or ``improved`` (P1* of (D2), per-joint blocks).
        gamma_factor: c in (48)/(D6): 1 as printed, 4 with Young's inequality.
        variant: ``A`` (k_dJp constant, D10) or ``B`` (k'_dJp |q̇|, D11).
        null_space: Apply E1 (D14) when the task has a secondary task.
    """

    lyapunov: Literal["printed", "improved"]
    gamma_factor: float
    variant: Literal["A", "B"]
    null_space: bool

    @classmethod
    def for_mode(cls, mode: Mode) -> AnalysisSettings:
        if mode == "paper":
            return cls("printed", 1.0, "A", False)
        if mode == "rigorous":
            return cls("improved", 4.0, "B", True)
        raise InputError("mode", mode, "'paper' or 'rigorous'")

    def describe(self) -> dict[str, Any]:
        return {
            "lyapunov_lower_bound": "P1 of (31), requires (33)" if self.lyapunov == "printed" else "P1* of (D2)",
            "gamma_factor_c": self.gamma_factor,
            "varsigma_variant": self.variant,
            "null_space_E1": self.null_space,
        }
