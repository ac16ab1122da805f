"""The choices of the tracking synthesis (``tune --objective tracking``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from ..architecture import ARCHITECTURES, DEFAULT_ARCHITECTURE, Architecture, scheduled
from ..errors import InputError
from ..gains import check_pi_period
from ..sampled_data import MarginRequirement
from ..simulation import DEFAULT_ENGINE

Case = Literal["A", "B"]
#: The search spaces of Case A: two inner bandwidths and one integral ratio shared by the joints (the chapter's
#: structure), or a bandwidth and an integral ratio per joint.
PARAMETRISATIONS = ("shared", "per-joint")
#: The optimisers of the search: scipy's Nelder–Mead simplex, or CMA-ES (the ``cma`` package).
OPTIMIZERS = ("nelder-mead", "cma")


@dataclass(frozen=True)
class TrackingOptions:
    """Choices of the tracking synthesis.

    Attributes:
        case: ``A`` (torque mode) or ``B`` (velocity mode).
        orientation_weight_m: w of the objective ``RMS(p̃) + w RMS(φ̃)`` [m/rad].
        margins: Required gain and phase margins.
        evaluations: Largest number of candidates the simplex evaluates.
        path_configurations, domain_configurations: Check configurations of the constraints.
        robust: Require the constraints on the perturbed arms too (×0.8, ×1.2, a ``payload_kg`` payload).
        payload_kg: The flange payload the set must stay certified with [kg]; when no candidate can, the synthesis
            says so and looks again with half of it, then with none (the result names the limit it reached).
        null_space_gain: λ of Eq. (55) of the synthesized sets.
        controller_period_s: RMRC period [s]; inner_period_s: PI period in torque mode [s] (default: the same).
        engine: Tick engine of the simulations.
        seed: Seed of the domain check configurations.
        final_candidates: Candidates that pass the full screen and get the Lyapunov program (each costs seconds
            to minutes per arm) before the synthesis gives up and recommends the best one, not certified.
        verify_configurations: Domain configurations of the full verification, the same on every arm (the
            default is ``pa10-tune verify``'s).
        verify_path_configurations: Path configurations of the full verification (default: a fifth as many as
            ``verify_configurations``, at least 4).
        verify_lyapunov: Search the Lyapunov function in it (without, nothing is certified).
        refinement_rounds: Constraint-generation rounds: the best candidate is screened at every configuration
            of the full verification on every arm; where it is unstable or short of its margins, the worst of those
            configurations join the constraints, and the simplex searches again.
        refinement_configurations: The most configurations a round adds to each arm's constraints: the worst
            of each binding constraint first (:meth:`~.problem.Shortfall.worst`).
        refinement_evaluations: Candidates of each of those searches (default: a third of ``evaluations``, at
            least 5); see :attr:`refinement_budget`.
        parametrisation: Case A's search space: ``shared`` (ω_arm for joints 1–4, ω_wrist for the others, one
            integral ratio α: 5 parameters with K) or ``per-joint`` (ω_j and α_j for every joint: 16 with K).
        optimizer: ``nelder-mead`` (scipy) or ``cma`` (CMA-ES, seeded from ``seed``).
        architecture: Case A's inner loop (:mod:`pa10_tuning.architecture`): ``pi`` (the chapter's), ``pi+gravity``
            or ``scheduled``; the searched ω_j and α_j map to ``K_p = ω M_ref``, ``K_i = α K_p`` for the first two
            and to the scheduled law's ``ω``, ``ω α`` per unit inertia for the third.
    """

    case: Case = "A"
    orientation_weight_m: float = 0.1
    margins: MarginRequirement = field(default_factory=MarginRequirement)
    evaluations: int = 60
    path_configurations: int = 6
    domain_configurations: int = 8
    robust: bool = True
    null_space_gain: float = 2.5
    controller_period_s: float = 0.01
    inner_period_s: float | None = None
    engine: str = DEFAULT_ENGINE
    seed: int = 0
    final_candidates: int = 2
    payload_kg: float = 2.0
    verify_configurations: int = 500
    verify_path_configurations: int | None = None
    verify_lyapunov: bool = True
    refinement_rounds: int = 12
    refinement_configurations: int = 16
    refinement_evaluations: int | None = None
    parametrisation: str = "shared"
    optimizer: str = "nelder-mead"
    architecture: Architecture = DEFAULT_ARCHITECTURE

    @property
    def key(self) -> str:
        """What tells this synthesis from the others of one run: the case, a non-default architecture and
        non-default margins (``A``, ``A:scheduled``, ``A:scheduled@1.5/20``)."""
        key = self.case + ("" if self.architecture == DEFAULT_ARCHITECTURE else f":{self.architecture}")
        default = MarginRequirement()
        if (self.margins.gain_margin, self.margins.phase_margin_deg) != (default.gain_margin,
                                                                          default.phase_margin_deg):  # fmt: skip
            key += f"@{self.margins.gain_margin:g}/{self.margins.phase_margin_deg:g}"
        return key

    @property
    def label(self) -> str:
        """The synthesis in words, as its progress lines begin: ``case A``, ``case A, scheduled``,
        ``case A, scheduled, GM 1.5 / PM 20°``."""
        label = f"case {self.case}" + ("" if self.architecture == DEFAULT_ARCHITECTURE else f", {self.architecture}")
        if "@" in self.key:
            label += f", GM {self.margins.gain_margin:g} / PM {self.margins.phase_margin_deg:g}°"
        return label

    @property
    def name(self) -> str:
        """The synthesized set's name (and its folder under ``gains/``): ``tracking_case_a``,
        ``tracking_case_a_pi_gravity``, ``tracking_case_a_scheduled``."""
        suffix = "" if self.architecture == DEFAULT_ARCHITECTURE else "_" + self.architecture.replace("+", "_")
        return f"tracking_case_{self.case.lower()}{suffix}"

    @property
    def scheduled(self) -> bool:
        """The searched bandwidths are the scheduled law's own gains (per unit inertia)."""
        return scheduled(self.architecture)

    @property
    def verify_path_count(self) -> int:
        """Path configurations of the full verification."""
        if self.verify_path_configurations is not None:
            return self.verify_path_configurations
        return max(4, self.verify_configurations // 5)

    @property
    def refinement_budget(self) -> int:
        """Candidates of each constraint-generation search."""
        if self.refinement_evaluations is not None:
            return self.refinement_evaluations
        return max(5, self.evaluations // 3)

    @staticmethod
    def check_ticks(name: str, period: float, tick: float) -> None:
        """``period`` [s] is a positive whole number of the drives' ``tick`` [s] (the cabinet exchanges frames on
        drive ticks), else :class:`InputError` naming ``name``."""
        ticks = round(period / tick)
        if ticks < 1 or abs(ticks * tick - period) > 1e-9 * max(1.0, period):
            raise InputError(name, period, f"a positive whole number of the drives' {tick:g} s ticks [s]")

    def for_arm(self, tick: float) -> TrackingOptions:
        """These options checked against an arm's drive tick [s] (:meth:`check_ticks` of both periods)."""
        for name in ("controller_period_s", "inner_period_s"):
            period = getattr(self, name)
            if period is not None:
                self.check_ticks(name, period, tick)
        return self

    def __post_init__(self) -> None:
        if self.case not in ("A", "B"):
            raise InputError("case", self.case, "A (torque mode) or B (velocity mode)")
        if self.parametrisation not in PARAMETRISATIONS:
            raise InputError("parametrisation", self.parametrisation, " or ".join(PARAMETRISATIONS))
        if self.parametrisation != "shared" and self.case != "A":
            raise InputError("parametrisation", self.parametrisation, "shared in case B (the drives' PI is given)")
        if self.architecture not in ARCHITECTURES:
            raise InputError("architecture", self.architecture, " or ".join(ARCHITECTURES))
        if self.architecture != DEFAULT_ARCHITECTURE and self.case != "A":
            raise InputError("architecture", self.architecture, "pi in case B (the drives' PI has no model)")
        if self.optimizer not in OPTIMIZERS:
            raise InputError("optimizer", self.optimizer, " or ".join(OPTIMIZERS))
        if not (math.isfinite(self.orientation_weight_m) and self.orientation_weight_m >= 0):
            raise InputError("orientation_weight_m", self.orientation_weight_m, "a weight >= 0 [m/rad]")
        if isinstance(self.evaluations, bool) or not isinstance(self.evaluations, int) or self.evaluations < 5:
            raise InputError("evaluations", self.evaluations, "a whole number >= 5")
        for name in ("refinement_rounds", "refinement_evaluations", "final_candidates", "verify_configurations",
                     "verify_path_configurations", "refinement_configurations"):  # fmt: skip
            value = getattr(self, name)
            if value is None and name in ("refinement_evaluations", "verify_path_configurations"):
                continue
            least = 1 if name in ("final_candidates", "refinement_configurations") else 0
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise InputError(name, value, f"a whole number >= {least}")
        if not (math.isfinite(self.null_space_gain) and self.null_space_gain >= 0):
            raise InputError("null_space_gain", self.null_space_gain, "a number >= 0")
        for name in ("controller_period_s", "inner_period_s"):
            period = getattr(self, name)
            if period is None:
                continue
            if isinstance(period, bool) or not isinstance(period, int | float) or not math.isfinite(period):
                raise InputError(name, period, "a positive period [s]")
            if period <= 0:  # a whole number of the arm's drive ticks: for_arm, once the arm is known
                raise InputError(name, period, "a positive whole number of the drives' ticks [s]")
        if self.inner_period_s is not None:
            check_pi_period(self.controller_period_s, self.inner_period_s, "inner_period_s")
