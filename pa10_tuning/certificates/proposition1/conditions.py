"""One condition of Proposition 1 (``lhs < rhs``), evaluated, with its relative margin."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Condition:
    """One condition of Proposition 1: ``lhs < rhs`` (or ``<=``) and its margin ``1 - lhs/rhs``."""

    name: str
    equation: str
    statement: str
    holds: bool
    lhs: float
    rhs: float
    required: bool
    strict: bool = True

    @classmethod
    def compare(
        cls,
        name: str,
        equation: str,
        statement: str,
        lhs: float,
        rhs: float,
        *,
        required: bool = True,
        strict: bool = True,
    ) -> Condition:
        """The condition ``lhs < rhs`` (``<=`` when not strict), evaluated."""
        holds = lhs < rhs if strict else lhs <= rhs
        return cls(name, equation, statement, bool(holds), float(lhs), float(rhs), required, strict)

    @property
    def margin(self) -> float:
        """Relative margin ``1 - lhs/rhs``: positive when the condition holds."""
        if self.rhs == 0:
            return -math.inf if self.lhs > 0 else 0.0
        if math.isinf(self.rhs):
            return 1.0
        return 1.0 - self.lhs / self.rhs

    def to_json(self) -> dict[str, Any]:
        return {
            "equation": self.equation,
            "statement": self.statement,
            "holds": self.holds,
            "margin": finite_or_none(self.margin),
            "lhs": finite_or_none(self.lhs),
            "rhs": finite_or_none(self.rhs),
            "required": self.required,
        }


def finite_or_none(value: float | None) -> float | None:
    """``value`` as a float, or None when it is None or not finite (JSON has no infinity)."""
    return None if value is None or not math.isfinite(value) else float(value)
