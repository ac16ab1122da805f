"""The result of Proposition 1 for a gain set: the verdict, every intermediate and the JSON document."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .analysis import Analysis
from .conditions import Condition, finite_or_none
from .constants import ModelConstants, TaskConstants
from .settings import AnalysisSettings, Mode
from .task_terms import TaskTerms
from .theta import ThetaPoint


@dataclass(frozen=True, eq=False)
class Certificate:
    """What Proposition 1 certifies for a gain set, with every intermediate (docs/theory.md §10).

    ``certified`` is True only when every required condition holds — among them, in variant A, its own
    premise ``a_N + (b+1) σ <= V̄`` (docs/theory.md W1) — and the available excess gain γ_min is at least the
    required γ; False otherwise, including when the inner gains are unknown (``assessable`` False). False
    means "not certified", never "unstable". A certified set whose bound allows every physically possible
    error is ``vacuous`` (:mod:`.task_terms`): still certified, and said so in the verdict.

    ``covered`` is False when the set's inner-loop architecture is outside what Proposition 1 speaks about (the
    ``scheduled`` law, whose gains vary with q: docs/theory.md §16, A4): the certificate is then neither a bound
    nor a verdict of instability, ``not_covered`` says why, and :attr:`status` is ``not covered``.
    """

    certified: bool
    assessable: bool
    mode: Mode
    settings: AnalysisSettings
    gains_name: str
    analysis: Analysis | None
    point: ThetaPoint | None
    optimum: ThetaPoint | None
    gamma_available: float | None
    reaching: Mapping[str, float] | None
    conditions: Mapping[str, Condition]
    split_search: Mapping[str, Mapping[str, Any]]
    constants: ModelConstants
    task: TaskConstants
    assumptions: tuple[str, ...]
    cannot_assess: tuple[str, ...]
    requirement: Mapping[str, Any] | None
    provenance: Mapping[str, Any] = field(default_factory=dict)
    task_terms: TaskTerms | None = None
    architecture: str = "pi"
    covered: bool = True
    not_covered: str = ""

    @property
    def status(self) -> str:
        """``certified``, ``not certified``, ``not assessable`` (the inner gains unknown) or ``not covered`` (the
        architecture is outside Proposition 1)."""
        if not self.covered:
            return "not covered"
        if self.certified:
            return "certified"
        return "not certified" if self.assessable else "not assessable"

    @property
    def gamma_required(self) -> float | None:
        return None if self.point is None else self.point.gamma_required

    @property
    def ultimate_bound(self) -> float | None:
        """κ η̄ at the reported θ, only when certified."""
        return self.point.ultimate_bound if self.certified and self.point is not None else None

    @property
    def gap(self) -> float | None:
        """min over θ of γ_req divided by the available γ_min (> 1: not certified)."""
        if self.optimum is None or not self.gamma_available:
            return None
        return self.optimum.gamma_required / self.gamma_available

    @property
    def vacuous(self) -> bool:
        """Certified, but the ultimate bound allows every physically possible error (:mod:`.task_terms`)."""
        return bool(self.certified and self.task_terms is not None and self.task_terms.vacuous)

    @property
    def failed_premise(self) -> Condition | None:
        """Variant A's premise ``a_N + (b+1) σ <= V̄`` when it fails (docs/theory.md W1), else None."""
        premise = self.conditions.get("variant_a_speed")
        return premise if premise is not None and not premise.holds else None

    @property
    def verdict(self) -> str:
        if not self.covered:
            return (f"NOT COVERED BY PROPOSITION 1 ({self.architecture} inner loop): {self.not_covered}. Proposition 1 "
                    "gives no bound for this set; this is not a finding of instability (the frozen-configuration "
                    "certificate, pa10-tune verify, covers this law)")  # fmt: skip
        if self.certified:
            terms = self.task_terms
            if terms is not None and terms.vacuous:
                return (
                    f"CERTIFIED (vacuous: the ultimate bound κη̄ = {terms.ultimate_bound:.3g} allows "
                    f"{terms.allowed_text(terms.ultimate_bound)}, against {terms.workspace_text()}): Proposition 1's "
                    "conclusions hold under the assumptions listed but exclude no error this arm can have"
                )
            text = (
                "CERTIFIED (conditionally): uniform and ultimate boundedness of Proposition 1 hold "
                "under the assumptions listed"
            )
            return text + ("" if terms is None else f"; {terms.describe()}")
        if not self.assessable:
            return "NOT CERTIFIED: not assessable (" + self.cannot_assess[0] + "); this says nothing about stability"
        reasons = []
        premise = self.failed_premise
        if premise is not None:
            reasons.append(
                f"the premise of ς variant A fails: a_N + (b+1) σ = {premise.lhs:.4g} rad/s > V̄ = {premise.rhs:.4g} "
                "rad/s, so the constant k_dJp does not bound ‖dJ†/dt‖ on the ball ‖z‖ <= σ (docs/theory.md W1)"
            )
        failed = [c.equation for c in self.conditions.values() if c.required and not c.holds and c is not premise]
        if failed or not reasons:
            reasons.append(f"condition {', '.join(failed)} not met" if failed else "conditions not met")
        reason = "; ".join(reasons)
        if self.gap is not None and math.isfinite(self.gap) and self.gap > 1:
            reason += f"; required γ exceeds the available γ by a factor {self.gap:.3g}"
        return (
            f"NOT CERTIFIED: {reason}. This is not a finding of instability: Proposition 1 gives "
            "sufficient conditions only and its bounds are very conservative"
        )

    def summary(self) -> dict[str, Any]:
        """The verdict and its key numbers: what gain files and the synthesis's results record of a certificate
        (one place, so that they state the numbers ``pa10-tune certify`` prints for the same set)."""
        split = None if self.analysis is None else self.analysis.split
        return {
            "certified": self.certified,
            "status": self.status,
            "architecture": self.architecture,
            "covered_by_proposition1": self.covered,
            "vacuous": self.vacuous,
            "verdict": self.verdict,
            "mode": self.mode,
            "ultimate_bound": self.ultimate_bound,
            "sigma": None if self.point is None else self.point.sigma,
            "gamma_required_min": None if self.optimum is None else self.optimum.gamma_required,
            "gamma_available": self.gamma_available,
            "gamma_gap": None if self.gap is None else finite_or_none(self.gap),
            "split": None if split is None else {"strategy": split.strategy, "parameter": split.parameter},
            "theta": None if self.point is None else self.point.theta,
            "bound_in_task_terms": None if self.task_terms is None or not self.certified else self.task_terms.to_json(),
            "assumptions": list(self.assumptions),
        }

    def to_json(self) -> dict[str, Any]:
        """The certificate as a JSON document (keys as documented in the README)."""
        analysis, point = self.analysis, self.point
        document: dict[str, Any] = {
            "schema": "pa10_tuning.certificate",
            "schema_version": 1,
            "certified": self.certified,
            "assessable": self.assessable,
            "status": self.status,
            "architecture": self.architecture,
            "covered_by_proposition1": self.covered,
            "not_covered": self.not_covered or None,
            "verdict": self.verdict,
            "mode": self.mode,
            "settings": self.settings.describe(),
            "gains": self.gains_name,
            "conditions": {name: c.to_json() for name, c in self.conditions.items()},
            "lambda1": None if analysis is None else analysis.lambda1,
            "lambda1_printed_P1": None if analysis is None else analysis.lambda1_printed,
            "lambda1_improved_P1_star": None if analysis is None else analysis.lambda1_improved,
            "lambda2": None if analysis is None else analysis.lambda2,
            "lambda3": None if analysis is None else analysis.lambda3,
            "kappa": None if analysis is None or analysis.lambda1 <= 0 else analysis.kappa,
            "P1": None if analysis is None else analysis.P1,
            "P1_star": None if analysis is None else analysis.P1_star,
            "P2": None if analysis is None else analysis.P2,
            "Q": None if analysis is None else analysis.Q,
            "varsigma": None if analysis is None else list(analysis.varsigma),
            "disturbance_terms": None if analysis is None else dict(analysis.terms),
            "lambda_min_K": None if analysis is None else analysis.lambda_min_K,
            "k_K": None if analysis is None else analysis.k_K,
            "split": None if analysis is None else analysis.split.describe(),
            "split_search": {k: dict(v) for k, v in self.split_search.items()},
            "epsilon_max": None if analysis is None else finite_or_none(analysis.epsilon_max),
            "theta": None if point is None else point.theta,
            "epsilon": None if point is None else point.epsilon,
            "eta_bar": None if point is None else point.eta_bar,
            "sigma": None if point is None else point.sigma,
            "rho_sigma": None if point is None else point.rho_sigma,
            "gamma_required": self.gamma_required,
            "gamma_available": self.gamma_available,
            "gamma_lower_bound": None if analysis is None or not analysis.valid else analysis.gamma_lower_bound,
            "theta_opt": None if self.optimum is None else self.optimum.theta,
            "gamma_required_min": None if self.optimum is None else self.optimum.gamma_required,
            "gamma_gap": None if self.gap is None else finite_or_none(self.gap),
            "ultimate_bound": self.ultimate_bound,
            "vacuous": self.vacuous,
            "bound_in_task_terms": None if self.task_terms is None or not self.certified else self.task_terms.to_json(),
            "ultimate_bound_if_gamma_met": None if self.optimum is None else self.optimum.ultimate_bound,
            "reaching": None if self.reaching is None else dict(self.reaching),
            "constants": dict(self.constants.__dict__),
            "task": dict(self.task.__dict__),
            "assumptions": list(self.assumptions),
            "cannot_assess": list(self.cannot_assess),
            "requirement": None if self.requirement is None else dict(self.requirement),
            "provenance": dict(self.provenance),
        }
        return document
