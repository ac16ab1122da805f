"""Stage 2: what Proposition 1 certifies for given model bounds, task and gains (theory.md §3-§6, §8, §10).

Two modes:

* ``paper``: the chapter as printed: P1 of (31) (so Eq. (33) is required), γ >= ρ(σ)/ε of Eq. (48),
  ς variant A (a constant k_dJp), no null-space term (Proposition 1 excludes it, theory.md E17).
* ``rigorous`` (default): the improved bound P1* of (D2) (Eq. (33) reported, not required), the
  factor 4 of (D6), ς variant B (k'_dJp |q̇|, D11) and the null-space extension E1 when the task
  has a secondary task.

Diagonal gains with a per-joint α_j = K_i,jj / K_p,jj follow theory.md §8.1; the actual gains are
split into a nominal part and an excess γ_j by strategy S1 (common nominal gain) or S2 (common
margin), searched over. Scalar gains are the special case, computed by the same code.

A certificate is conditional (q(t) in D_q, continuous time, no friction or saturation, the model
constants really bound the model) and semi-global (|z(t0)| <= r0). "Not certified" never means
"unstable": the bounds are very conservative.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from scipy import optimize

from .bounds import ModelBounds
from .errors import InputError, RobotModelError
from .gains import GainSet
from .model import ArmModel, pseudo_inverse
from .robot import Robot
from .task import Task

Mode = Literal["paper", "rigorous"]
MODES: tuple[Mode, ...] = ("paper", "rigorous")
SPLIT_FRACTIONS = np.linspace(0.01, 0.99, 99)


# ----------------------------------------------------------------------------------------------
# Inputs
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ModelConstants:
    """The model constants of theory.md §1 (SI).

    Attributes:
        lambda_min_M, lambda_max_M: λm, λM [kg m^2].
        k_M, k_C: Eqs. (10), (11) [kg m^2].
        k_g: Eq. (12) [N m].
        k_J, k_Jp: Eqs. (5), (6).
        k_dJp: Eq. (7), variant A (valid for |q̇| <= V̄) [1/s].
        k_dJp_rate: k'_dJp of (7'), variant B [s].
        k_H: theory.md (D13), needed by E1.
    """

    lambda_min_M: float
    lambda_max_M: float
    k_M: float
    k_C: float
    k_g: float
    k_J: float
    k_Jp: float
    k_dJp: float
    k_dJp_rate: float
    k_H: float = 0.0

    def __post_init__(self) -> None:
        # theory.md §10, step 1.
        for name in ("lambda_min_M", "lambda_max_M", "k_M", "k_J", "k_Jp"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"constants.{name}", value, "a positive finite number")
        for name in ("k_C", "k_g", "k_dJp", "k_dJp_rate", "k_H"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"constants.{name}", value, "a finite number >= 0")
        if self.lambda_max_M < self.lambda_min_M:
            raise InputError("constants.lambda_max_M", self.lambda_max_M, f">= lambda_min_M = {self.lambda_min_M}")
        if self.k_M < self.lambda_max_M:
            raise InputError("constants.k_M", self.k_M, f">= lambda_max_M = {self.lambda_max_M} (theory.md W11)")

    @classmethod
    def from_bounds(cls, bounds: ModelBounds) -> ModelConstants:
        """The values (after safety factors) of a bounds file."""
        return cls(**{name: bounds.value(name) for name in cls.__dataclass_fields__})


@dataclass(frozen=True)
class TaskConstants:
    """What the certificate needs of the task and the secondary task.

    Attributes:
        B_v, B_a: sup |ẋ_d| [SI/s], sup |ẍ_d| [SI/s^2] (theory.md §6.5).
        r0: Bound on |z(t0)| (SI).
        c0, h0: E1 constants (theory.md §6.5), zero without a null-space term.
        nominal_initial_error: The part of r0 that is |z(t0)| at rest on h(q0) (0 when not computed).
    """

    B_v: float
    B_a: float
    r0: float
    c0: float = 0.0
    h0: float = 0.0
    nominal_initial_error: float = 0.0

    def __post_init__(self) -> None:
        for name in ("B_v", "B_a", "r0", "c0", "h0", "nominal_initial_error"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"task.{name}", value, "a finite number >= 0")

    @property
    def has_null_space(self) -> bool:
        return self.c0 > 0 or self.h0 > 0


@dataclass(frozen=True)
class AnalysisSettings:
    """Which bounds the analysis uses (theory.md §10, suggested modes).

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


@dataclass(frozen=True, eq=False)
class Split:
    """An analysis split of the actual PI gains: ``K_p = P + Γ``, ``K_i = A K_p`` (theory.md §8.1).

    Attributes:
        alpha: α_j = K_i,jj / K_p,jj [1/s], (n,).
        nominal: p_j > 0 [N m s/rad], (n,).
        extra: γ_j >= 0 [N m s/rad], (n,); None when only the nominal part is analysed.
        strategy: ``scalar``, ``S1`` (common nominal gain) or ``S2`` (common margin).
        parameter: The common p (S1, scalar) or γ̂ (S2) [N m s/rad].
    """

    alpha: np.ndarray
    nominal: np.ndarray
    extra: np.ndarray | None
    strategy: str
    parameter: float

    def __post_init__(self) -> None:
        for name in ("alpha", "nominal"):
            array = np.array(getattr(self, name), dtype=float).reshape(-1)
            array.setflags(write=False)
            object.__setattr__(self, name, array)
            if not np.all(np.isfinite(array) & (array > 0)):
                raise InputError(f"split.{name}", array.tolist(), "positive finite numbers")
        if self.extra is not None:
            extra = np.array(self.extra, dtype=float).reshape(-1)
            extra.setflags(write=False)
            object.__setattr__(self, "extra", extra)

    @classmethod
    def scalar(cls, k_p: float, k_i: float, n: int, gamma: float | None = None) -> Split:
        """Nominal k_p, k_i (so α = k_i / k_p) on n joints, with excess γ when given (Eqs. (17)-(20))."""
        extra = None if gamma is None else np.full(n, gamma)
        return cls(np.full(n, k_i / k_p), np.full(n, k_p), extra, "scalar", k_p)

    @classmethod
    def from_gains(cls, Kp: np.ndarray, Ki: np.ndarray, strategy: str, parameter: float) -> Split:
        """Split the actual gains: S1 ``p_j = parameter``; S2 ``γ_j = parameter`` (theory.md §8.1)."""
        alpha = Ki / Kp
        if strategy in ("S1", "scalar"):
            nominal = np.full_like(Kp, parameter)
        elif strategy == "S2":
            nominal = Kp - parameter
        else:
            raise InputError("split.strategy", strategy, "'scalar', 'S1' or 'S2'")
        return cls(alpha, nominal, Kp - nominal, strategy, float(parameter))

    @property
    def p_min(self) -> float:
        """min_j p_j: replaces k_p in Q and (39)."""
        return float(self.nominal.min())

    @property
    def q_xi(self) -> float:
        """min_j α_j^2 p_j: replaces α k_i in Q."""
        return float(np.min(self.alpha**2 * self.nominal))

    @property
    def gamma_min(self) -> float | None:
        """min_j γ_j: the excess gain available against (48)."""
        return None if self.extra is None else float(self.extra.min())

    def describe(self) -> dict[str, Any]:
        return {
            "strategy": self.strategy,
            "parameter": self.parameter,
            "alpha_per_s": self.alpha.tolist(),
            "nominal_Nm_s_per_rad": self.nominal.tolist(),
            "extra_Nm_s_per_rad": None if self.extra is None else self.extra.tolist(),
        }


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
            "margin": _finite(self.margin),
            "lhs": _finite(self.lhs),
            "rhs": _finite(self.rhs),
            "required": self.required,
        }


def _finite(value: float | None) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


# ----------------------------------------------------------------------------------------------
# The θ-independent analysis
# ----------------------------------------------------------------------------------------------


def _block_eigenvalues(p: np.ndarray, r: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (min, max) of symmetric 2x2 blocks [[p, r], [r, t]], closed form (theory.md §3)."""
    root = np.sqrt((p - t) ** 2 + 4 * r**2)
    high = 0.5 * (p + t + root)
    # λmin = det / λmax avoids the cancellation of (p + t - root) when λmin << λmax.
    with np.errstate(divide="ignore", invalid="ignore"):
        low = np.where(high > 0, (p * t - r * r) / high, 0.5 * (p + t - root))
    return low, high


def lyapunov_bounds(lambda_m: float, lambda_M: float, split: Split) -> dict[str, Any]:
    """λ1 and λ2 of Eq. (30) and Eq. (31), printed and improved, with the matrices (theory.md §3, §8.1).

    Lyapunov function Eq. (29) regrouped as (D1); λ1 <= V/|z|^2 <= λ2.

    The printed P1 is the chapter's, generalised to per-joint α as in theory.md §8.1:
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
    """Eq. (33), strict: the printed P1 > 0 (theory.md §3, E8), generalised to per-joint α (§8.1).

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
    ``α k_i -> min_j α_j^2 p_j`` (theory.md §8.1). (39), ``λmin(K) k_p > k_J^2 / 4``, is necessary and
    sufficient for Q > 0.
    """
    p_min, q_xi = split.p_min, split.q_xi
    block_low, _ = _block_eigenvalues(np.array(lambda_min_K), np.array(-0.5 * k_J), np.array(p_min))
    lambda3 = min(q_xi, float(block_low))
    q_matrix = ((lambda_min_K, 0.0, -0.5 * k_J), (0.0, q_xi, 0.0), (-0.5 * k_J, 0.0, p_min))
    condition = Condition.compare("eq39", "(39)", "Q > 0: k_J^2/(4 k_p) < λmin(K)", k_J**2 / (4 * p_min), lambda_min_K)
    return lambda3, q_matrix, condition


def disturbance_coefficients(
    constants: ModelConstants, task: TaskConstants, k_K: Any, alpha_max: Any, settings: AnalysisSettings
) -> dict[str, Any]:
    """ς0, ς1, ς2 of Eq. (26) by theory.md (D14); variant A reduces to (D10), B to (D11) without E1.

    They bound the disturbance d of Eq. (25): |d| <= ς2 |z|^2 + ς1 |z| + ς0.

    ``a = k_Jp B_v``, ``b = k_Jp k_K``; with E1, ``a_N = a + c0`` and
    ``c1 = c0 (k'_dJp k_J + k_Jp k_H) + h0``. α is α_max for per-joint gains (theory.md §8.1).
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


@dataclass(frozen=True)
class ThetaPoint:
    """Proposition 1's numbers at one θ = ε ς2 / λ3 in (0, 1) (theory.md §5.4).

    Attributes:
        theta, epsilon: θ and ε = θ λ3 / ς2 (49).
        eta_bar: η̄ of (51) (= D8).
        sigma: The uniform bound σ of (50), (52).
        rho_sigma: ρ(σ) = ς2 σ^2 + ς1 σ + ς0.
        gamma_required: ρ(σ) / (c ε), (48)/(D6).
        ultimate_bound: κ η̄, the limit of (53) as η̄' -> η̄.
    """

    theta: float
    epsilon: float
    eta_bar: float
    sigma: float
    rho_sigma: float
    gamma_required: float
    ultimate_bound: float

    def to_json(self) -> dict[str, float]:
        return {k: float(v) for k, v in self.__dict__.items()}


@dataclass(frozen=True, eq=False)
class Analysis:
    """The θ-independent part of the certificate for one split; methods evaluate θ-dependent numbers.

    Every attribute is an intermediate of theory.md §10's algorithm, steps 2-7.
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

    @property
    def kappa(self) -> float:
        """κ = sqrt(λ2 / λ1) of (50)."""
        return math.sqrt(self.lambda2 / self.lambda1)

    @property
    def epsilon_max(self) -> float:
        """Upper end of the admissible ε range (49): λ3 / ς2."""
        return self.lambda3 / self.varsigma[2] if self.varsigma[2] > 0 else math.inf

    @property
    def gamma_lower_bound(self) -> float:
        """γ_LB of (D9): ς0 ς2 (1 + κ)^2 / (c λ3), below every γ_req(θ)."""
        s0, _, s2 = self.varsigma
        return s0 * s2 * (1 + self.kappa) ** 2 / (self.settings.gamma_factor * self.lambda3)

    def rho(self, r: float) -> float:
        """ρ(r) = ς2 r^2 + ς1 r + ς0 >= |d| for |z| = r, Eq. (26)."""
        s0, s1, s2 = self.varsigma
        return s2 * r * r + s1 * r + s0

    def _ratios(self) -> tuple[float, float]:
        s0, s1, s2 = self.varsigma
        if not s2 > 0:
            raise InputError(
                "varsigma2",
                s2,
                "a positive ς2 (it is 0 only with k_C = 0 and no k'_dJp term; the θ parametrisation needs ς2 > 0)",
            )
        return s1 / s2, s0 / s2

    def eta_bar(self, theta: float) -> float:
        """η̄(θ) of (D8), equal to Eq. (51) with ε = θ λ3 / ς2.

        The square root is taken as sqrt(θ) sqrt(θ u^2 + 4 (1 - θ) v), which does not underflow for tiny θ.
        """
        u, v = self._ratios()
        root = math.sqrt(theta) * math.sqrt(theta * u**2 + 4 * (1 - theta) * v)
        return (theta * u + root) / (2 * (1 - theta))

    def _eta_bar_derivative(self, theta: float) -> float:
        u, v = self._ratios()
        root = math.sqrt(theta) * math.sqrt(theta * u**2 + 4 * (1 - theta) * v)
        numerator = theta * u + root
        d_numerator = u + (theta * u**2 + 2 * v * (1 - 2 * theta)) / root
        denominator = 2 * (1 - theta)
        return (d_numerator * denominator + 2 * numerator) / denominator**2

    def at(self, theta: float) -> ThetaPoint:
        """Proposition 1's numbers at θ in (0, 1).

        ε from Eq. (49), η̄ from Eq. (51), σ from Eq. (50) (the uniform bound of Eq. (52)), the required γ
        of Eq. (48) (c = 1) or (D6) (c = 4), and the ultimate bound κη̄ of Eq. (53).
        """
        if not 0 < theta < 1:
            raise InputError("theta", theta, "a number in (0, 1) (θ = ε ς2/λ3, Eq. (49))")
        eta = self.eta_bar(theta)
        sigma = self.kappa * max(self.r0, eta)
        rho = self.rho(sigma)
        epsilon = theta * self.epsilon_max
        gamma = rho / (self.settings.gamma_factor * epsilon)
        return ThetaPoint(theta, epsilon, eta, sigma, rho, gamma, self.kappa * eta)

    def _gamma_slope_sign(self, theta: float) -> float:
        """Sign-carrying numerator of dγ_req/dθ where η̄ > r0: ρ'(σ) κ η̄'(θ) θ - ρ(σ)."""
        _, s1, s2 = self.varsigma
        sigma = self.kappa * self.eta_bar(theta)
        return (2 * s2 * sigma + s1) * self.kappa * self._eta_bar_derivative(theta) * theta - self.rho(sigma)

    def _theta_at_r0(self) -> float:
        """θ where η̄(θ) = r0 (η̄ increases from 0 to infinity); 0 when r0 = 0."""
        low, high = 1e-300, 1 - 1e-15
        if self.r0 <= 0 or self.eta_bar(low) >= self.r0:
            return 0.0
        if self.eta_bar(high) <= self.r0:
            return high
        return optimize.brentq(lambda t: self.eta_bar(t) - self.r0, low, high, xtol=1e-300, rtol=1e-15, maxiter=500)

    def optimal_theta(self) -> ThetaPoint:
        """The θ minimising γ_req(θ) and the numbers there (theory.md §5.4).

        For η̄(θ) <= r0, σ is constant and γ_req decreases; beyond, the minimum is where the slope
        numerator vanishes (bracketed on a log grid, then Brent's root finder to machine precision),
        or at the kink η̄ = r0.
        """
        kink = self._theta_at_r0()
        lower = max(kink, 1e-12)
        if self._gamma_slope_sign(lower) >= 0:
            return self.at(max(kink, 1e-12))
        grid = np.unique(np.concatenate([lower + (1 - lower) * np.logspace(-12, 0, 241)[:-1], [lower]]))
        previous = lower
        for theta in grid[1:]:
            if self._gamma_slope_sign(theta) >= 0:
                root = optimize.brentq(self._gamma_slope_sign, previous, theta, xtol=1e-300, rtol=1e-15, maxiter=500)
                return self.at(root)
            previous = theta
        return self.at(previous)

    def smallest_feasible_theta(self, gamma: float) -> ThetaPoint | None:
        """The smallest θ with γ_req(θ) <= γ (best ultimate bound for this γ), or None (theory.md §5.4)."""
        best = self.optimal_theta()
        if best.gamma_required > gamma:
            return None
        if best.gamma_required == gamma:
            return best
        low = best.theta
        while self.at(low).gamma_required <= gamma:
            low *= 1e-3
            if low < 1e-300:
                return self.at(1e-300)
        root = optimize.brentq(
            lambda t: gamma - self.at(t).gamma_required, low, best.theta, xtol=1e-300, rtol=1e-15, maxiter=500
        )
        point = self.at(root)
        return point if point.gamma_required <= gamma else self.at(min(root * (1 + 4e-16), best.theta))

    def reaching_time(self, point: ThetaPoint, r0: float, factor: float = 1.1) -> dict[str, float]:
        """T of (D7) for η̄' = factor × η̄: ``T <= λ2 max(0, r0^2 - η̄'^2) / |g(η̄')|``."""
        s0, s1, s2 = self.varsigma
        eps = point.epsilon
        eta_prime = factor * point.eta_bar
        g = -(self.lambda3 - eps * s2) * eta_prime**2 + eps * s1 * eta_prime + eps * s0
        time = self.lambda2 * max(0.0, r0**2 - eta_prime**2) / abs(g)
        return {"eta_bar_prime": eta_prime, "g_eta_bar_prime": g, "reaching_time_s": time, "factor": factor}


def analyse(
    constants: ModelConstants,
    task: TaskConstants,
    K: np.ndarray,
    split: Split,
    settings: AnalysisSettings,
) -> Analysis:
    """Steps 2-7 of theory.md §10 for one split of the gains.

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


# ----------------------------------------------------------------------------------------------
# Certifying a gain set: split search, verdict, assumptions
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CertificateOptions:
    """Choices of the certificate.

    Attributes:
        mode: ``rigorous`` (default) or ``paper``.
        theta: Fixed θ in (0, 1); default: searched (the smallest feasible θ when certified,
            else the θ minimising γ_req).
        strategies: Split strategies to search (``S1``, ``S2``); uniform gains use ``scalar``.
        split_parameter: Fix the split parameter instead of searching it.
        reaching_factor: η̄' / η̄ for the reaching time T of (D7).
        settings: Override the mode's :class:`AnalysisSettings` (for reproducing theory.md tables).
    """

    mode: Mode = "rigorous"
    theta: float | None = None
    strategies: tuple[str, ...] = ("S1", "S2")
    split_parameter: float | None = None
    reaching_factor: float = 1.1
    settings: AnalysisSettings | None = None

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise InputError("mode", self.mode, "'paper' or 'rigorous'")
        if self.theta is not None and not 0 < self.theta < 1:
            raise InputError("theta", self.theta, "a number in (0, 1)")
        if not self.reaching_factor > 1:
            raise InputError("reaching_factor", self.reaching_factor, "a number > 1 (η̄' > η̄)")
        for strategy in self.strategies:
            if strategy not in ("S1", "S2"):
                raise InputError("strategies", strategy, "'S1' or 'S2'")

    def analysis_settings(self) -> AnalysisSettings:
        return self.settings or AnalysisSettings.for_mode(self.mode)


@dataclass(frozen=True)
class SplitOutcome:
    """How good one split is.

    Certified splits rank by ultimate bound, valid ones by γ_req/γ_min, invalid ones (a required
    condition fails) by the number of failed conditions, then by the margin of (33).
    """

    analysis: Analysis
    point: ThetaPoint | None
    ratio: float
    certified: bool

    @property
    def rank(self) -> tuple[float, ...]:
        if self.certified and self.point is not None:
            return (0, self.point.ultimate_bound)
        if self.analysis.valid:
            return (1, self.ratio)
        conditions = (self.analysis.eq33, self.analysis.eq39)
        failed = sum(1 for c in conditions if c.required and not c.holds)
        return (2 + failed, -self.analysis.eq33.margin)


def evaluate_split(analysis: Analysis, theta: float | None = None) -> SplitOutcome:
    """Best θ for a split: the smallest feasible θ if γ_min suffices, else the γ_req-optimal θ."""
    gamma = analysis.split.gamma_min
    if not analysis.valid or gamma is None or gamma <= 0:
        return SplitOutcome(analysis, None, math.inf, False)
    if theta is not None:
        point = analysis.at(theta)
        return SplitOutcome(analysis, point, point.gamma_required / gamma, point.gamma_required <= gamma)
    best = analysis.optimal_theta()
    ratio = best.gamma_required / gamma
    if ratio <= 1:
        feasible = analysis.smallest_feasible_theta(gamma)
        if feasible is not None:
            return SplitOutcome(analysis, feasible, ratio, True)
    return SplitOutcome(analysis, best, ratio, False)


def search_split(
    constants: ModelConstants,
    task: TaskConstants,
    K: np.ndarray,
    Kp: np.ndarray,
    Ki: np.ndarray,
    settings: AnalysisSettings,
    strategies: tuple[str, ...] = ("S1", "S2"),
    theta: float | None = None,
) -> tuple[SplitOutcome, dict[str, SplitOutcome]]:
    """Search the split parameter in (0, min_j K_p,jj) for each strategy (theory.md §5.6, §8.1).

    The grid is over the smallest nominal gain p_min that the split leaves (S1: the common p; S2:
    min K_p - γ̂): 99 values from 1 % to 99 % of min K_p, plus 40 log-spaced values from the (39)
    boundary ``k_J^2 / (4 λmin(K))`` up to 1 % (very large gains are certified, if at all, with a tiny
    nominal part). A bounded Brent refinement between the neighbours of the best grid point follows.
    Uniform gains have one family, reported as strategy ``scalar``.

    Returns:
        The best outcome overall and the best per strategy.
    """
    uniform = bool(np.all(Kp == Kp[0]) and np.all(Ki == Ki[0]))
    families = ("scalar",) if uniform else strategies
    top = float(Kp.min())
    floor = constants.k_J**2 / (4 * float(np.linalg.eigvalsh(K)[0])) * (1 + 1e-9)
    levels = SPLIT_FRACTIONS * top
    if floor < 0.01 * top:
        levels = np.unique(np.concatenate([np.logspace(math.log10(floor), math.log10(0.01 * top), 40), levels]))

    def parameter_of(strategy: str, level: float) -> float:
        return top - level if strategy == "S2" else level

    def outcome(strategy: str, level: float) -> SplitOutcome:
        split = Split.from_gains(Kp, Ki, strategy, parameter_of(strategy, level))
        return evaluate_split(analyse(constants, task, K, split, settings), theta)

    best_per: dict[str, SplitOutcome] = {}
    for strategy in families:
        grid = [outcome(strategy, level) for level in levels]
        index = min(range(len(grid)), key=lambda i: grid[i].rank)
        best = grid[index]
        if math.isfinite(best.rank[1]):
            low, high = levels[max(index - 1, 0)], levels[min(index + 1, len(grid) - 1)]
            found = optimize.minimize_scalar(
                _same_kind_score, bounds=(low, high), args=(outcome, strategy, best.rank[0]),
                method="bounded", options={"xatol": 1e-9 * (high - low)},
            )  # fmt: skip
            refined = outcome(strategy, float(found.x))
            if refined.rank < best.rank:
                best = refined
        best_per[strategy] = best
    overall = min(best_per.values(), key=lambda o: o.rank)
    return overall, best_per


def _same_kind_score(level: float, outcome: Any, strategy: str, kind: int) -> float:
    """Rank value of a split, infinite when it changes kind (certified versus not)."""
    rank = outcome(strategy, level).rank
    return rank[1] if rank[0] == kind and math.isfinite(rank[1]) else 1e300  # finite: Brent's steps stay defined


def nominal_initial_error(robot: Robot, task: Task, gains: GainSet) -> float:
    """|z(t0)| at rest on the start pose h(q0) (theory.md §5.5).

    x̃(t0) = 0 and ξ(t0) = 0, but ṽ(t0) = v_d(t0) = J†(q0) ẋ_d(0) + (I - J†J) q̇0(q0): the cycloid starts at
    rest, the null-space term of Eq. (55) does not, so z(t0) is not zero when λ > 0.
    """
    arm = ArmModel(robot)
    q0 = task.start_configuration_rad
    jacobian = arm.analytic_jacobian(q0)
    pinv = pseudo_inverse(jacobian)
    _, xdot_d, _ = task.desired(0.0, arm.pose(q0), robot.task_coordinates)
    v_d = pinv @ xdot_d
    if task.secondary is not None and gains.null_space_gain > 0:
        v_d = v_d + (np.eye(q0.size) - pinv @ jacobian) @ task.secondary.null_space_velocity(q0, gains.null_space_gain)
    return float(np.linalg.norm(v_d))


def task_constants(task: Task, gains: GainSet, robot: Robot | None = None) -> TaskConstants:
    """B_v, B_a, r0 of the task; c0, h0 of E1 when the task has a secondary task and λ > 0.

    With the robot, r0 becomes the task's r0 plus :func:`nominal_initial_error` (the triangle
    inequality: the task's r0 bounds the deviation from the nominal start state).
    """
    c0 = h0 = 0.0
    if task.secondary is not None and gains.null_space_gain > 0:
        c0, h0 = task.secondary.e1_constants(gains.null_space_gain)
    nominal = 0.0 if robot is None else nominal_initial_error(robot, task, gains)
    return TaskConstants(
        task.velocity_bound, task.acceleration_bound, task.initial_error_bound + nominal, c0, h0, nominal
    )


@dataclass(frozen=True, eq=False)
class Certificate:
    """What Proposition 1 certifies for a gain set, with every intermediate (theory.md §10).

    ``certified`` is True only when every required condition holds and the available excess gain
    γ_min is at least the required γ; False otherwise, including when the inner gains are unknown
    (``assessable`` False). False means "not certified", never "unstable".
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
    def verdict(self) -> str:
        if self.certified:
            return (
                "CERTIFIED (conditionally): uniform and ultimate boundedness of Proposition 1 hold "
                "under the assumptions listed"
            )
        if not self.assessable:
            return "NOT CERTIFIED: not assessable (" + self.cannot_assess[0] + "); this says nothing about stability"
        failed = [c.equation for c in self.conditions.values() if c.required and not c.holds]
        reason = f"condition {', '.join(failed)} not met" if failed else "conditions not met"
        if self.gap is not None and math.isfinite(self.gap):
            reason += f"; required γ exceeds the available γ by a factor {self.gap:.3g}"
        return (
            f"NOT CERTIFIED: {reason}. This is not a finding of instability: Proposition 1 gives "
            "sufficient conditions only and its bounds are very conservative"
        )

    def to_json(self) -> dict[str, Any]:
        """The certificate as a JSON document (keys as documented in the README)."""
        analysis, point = self.analysis, self.point
        document: dict[str, Any] = {
            "schema": "pa10_tuning.certificate",
            "schema_version": 1,
            "certified": self.certified,
            "assessable": self.assessable,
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
            "epsilon_max": None if analysis is None else _finite(analysis.epsilon_max),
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
            "gamma_gap": None if self.gap is None else _finite(self.gap),
            "ultimate_bound": self.ultimate_bound,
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


def _assumptions(
    settings: AnalysisSettings, task: TaskConstants, gains: GainSet, domain: Mapping[str, Any] | None,
    sampled: Mapping[str, Any] | None, point: ThetaPoint | None, analysis: Analysis | None,
) -> tuple[str, ...]:  # fmt: skip
    lines = []
    if domain is not None:
        lines.append(
            f"q(t) stays in D_q for all t: the {domain.get('box_source', 'joint-limit')} box with "
            f"sigma_min(J) >= {domain['s_min']:g} and |cos beta| >= {domain['c_min']:g}; the analysis does "
            "not ensure this (theory.md §7)."
        )
    else:
        lines.append("q(t) stays in the domain over which the model constants hold (theory.md §7).")
    lines.append(
        f"Continuous time: the implementation samples the RMRC at {gains.controller_period_s:g} s and the PI at "
        f"{gains.inner_period_s:g} s; sampled-data effects are not covered (theory.md §8.3)."
    )
    lines.append(
        "No friction, no torque saturation, no integrator wind-up; rigid links and joints (no harmonic-drive "
        "compliance); exact measurement of q and q̇."
    )
    if sampled is not None:
        lines.append(
            f"The model constants are sampled bounds ({sampled['samples']} configurations, seed {sampled['seed']}, "
            "refined locally, with safety factors): estimates, not proofs (theory.md W4)."
        )
    if task.nominal_initial_error > 0:
        lines.append(
            f"Initial error |z(t0)| <= r0 = {task.r0:.4g} (semi-global result, theory.md §5.5): the task's bound on"
            f" the deviation from the start state plus |z(t0)| = {task.nominal_initial_error:.4g} at rest on h(q0),"
            " where the null-space term already asks for a joint velocity."
        )
    else:
        lines.append(f"Initial error |z(t0)| <= r0 = {task.r0:g} (semi-global result, theory.md §5.5).")
    if gains.null_space_gain > 0:
        if settings.null_space and task.has_null_space:
            lines.append(
                f"The null-space term (λ = {gains.null_space_gain:g}) is covered by extension E1 (theory.md §6.5)."
            )
        else:
            lines.append(
                f"The null-space term (λ = {gains.null_space_gain:g}) used by the controller is NOT covered: "
                "the chapter's Proposition 1 excludes it (theory.md E17)."
            )
    if settings.variant == "A" and analysis is not None and point is not None and domain is not None:
        speed = float(domain["joint_speed_bound_rad_s"])
        needed = analysis.terms["a_N"] + (analysis.terms["b"] + 1) * point.sigma
        verdict = "holds" if needed <= speed else "FAILS"
        lines.append(
            f"Variant A treats |dJ†/dt| <= k_dJp as a constant, valid for |q̇| <= V̄ = {speed:.4g} rad/s;"
            f" the a-posteriori check a_N + (b+1) σ = {needed:.4g} <= V̄ {verdict} (theory.md W1)."
        )
    lines.append("|z| mixes m, rad and rad/s (SI); σ and the ultimate bound depend on that choice (theory.md W9).")
    return tuple(lines)


def _cannot_assess(gains: GainSet) -> tuple[str, ...]:
    lines = []
    if not gains.inner_gains_known:
        lines.append("the inner PI gains of the drives are unknown, so Proposition 1 cannot be evaluated for this set")
        lines.append("conditions (33), (39), (48) and the bounds σ and κη̄ depend on those gains")
    lines += [
        f"sampled-data effects of the {gains.controller_period_s:g} s RMRC and the {gains.inner_period_s:g} s PI",
        "friction, torque saturation and integrator wind-up",
        "harmonic-drive compliance, measurement noise and velocity estimation",
        "whether q(t) stays away from kinematic and representation singularities",
    ]
    if gains.location == "drives":
        lines.append("the drives' current loop and internal filtering (velocity mode)")
    return tuple(lines)


def drive_requirement(
    constants: ModelConstants, task: TaskConstants, K: np.ndarray, settings: AnalysisSettings, n: int
) -> dict[str, Any]:
    """What scalar PI gains the drives would need for a certificate with this K (Case B).

    Minimises the total ``K_p = k_p + min_θ γ_req`` over the nominal ``k_p`` and the ratio α on a
    log grid refined by Nelder-Mead in log coordinates. Also reports (39)'s lower bound on k_p.
    """
    lambda_min_K = float(np.linalg.eigvalsh(K)[0])
    kp_floor = constants.k_J**2 / (4 * lambda_min_K)

    def total(log_kp: float, log_alpha: float) -> float:
        kp, alpha = 10.0**log_kp, 10.0**log_alpha
        analysis = analyse(constants, task, K, Split.scalar(kp, alpha * kp, n), settings)
        if not analysis.valid:
            return math.inf
        return kp + analysis.optimal_theta().gamma_required

    grid = [(total(lk, la), lk, la) for lk in np.linspace(-2, 4, 25) for la in np.linspace(-2, 1.5, 15)]
    value, log_kp, log_alpha = min(grid)
    found = optimize.minimize(
        lambda x: total(x[0], x[1]),
        [log_kp, log_alpha],
        method="Nelder-Mead",
        options={"xatol": 1e-6, "fatol": 1e-9 * value},
    )
    if found.fun < value:
        value, (log_kp, log_alpha) = float(found.fun), found.x
    kp, alpha = 10.0**log_kp, 10.0**log_alpha
    return {
        "statement": "smallest scalar drive PI gain K_p that Proposition 1 would certify with this K",
        "Kp_required_Nm_s_per_rad": value,
        "Ki_required_Nm_per_rad": alpha * value,
        "alpha_per_s": alpha,
        "nominal_k_p": kp,
        "eq39_k_p_lower_bound": kp_floor,
    }


def certify(
    bounds: ModelBounds | ModelConstants,
    task: Task,
    gains: GainSet,
    options: CertificateOptions | None = None,
    robot: Robot | None = None,
) -> Certificate:
    """Assess a gain set with Proposition 1 (theory.md §10).

    Args:
        bounds: The model bounds (or bare constants).
        task: The task (trajectory bounds, r0, secondary task).
        gains: The gain set.
        options: Mode, θ and split choices.
        robot: The arm, to add |z(t0)| at rest on h(q0) to r0 (see :func:`task_constants`); without it,
            loaded from the bounds file's robot files when they exist, else r0 is the task's alone.

    Returns:
        The certificate with every intermediate, its verdict and its assumptions.
    """
    options = options or CertificateOptions()
    settings = options.analysis_settings()
    constants = bounds if isinstance(bounds, ModelConstants) else ModelConstants.from_bounds(bounds)
    domain = None if isinstance(bounds, ModelConstants) else bounds.domain.describe()
    sampled = None if isinstance(bounds, ModelConstants) else {"samples": bounds.samples, "seed": bounds.seed}
    n = int(task.start_configuration_rad.size)
    if robot is None and isinstance(bounds, ModelBounds):
        robot = robot_of_bounds(bounds)
    task_c = task_constants(task, gains, robot)
    provenance: dict[str, Any] = {"task": task.describe(), "gains_source": gains.source}
    if not isinstance(bounds, ModelConstants):
        provenance["bounds_model_hash"] = bounds.model_hash
        provenance["robot"] = bounds.robot.get("name")

    if not gains.inner_gains_known:
        requirement = drive_requirement(constants, task_c, gains.K, settings, n)
        return Certificate(
            certified=False, assessable=False, mode=options.mode, settings=settings, gains_name=gains.name,
            analysis=None, point=None, optimum=None, gamma_available=None, reaching=None, conditions={},
            split_search={}, constants=constants, task=task_c,
            assumptions=_assumptions(settings, task_c, gains, domain, sampled, None, None),
            cannot_assess=_cannot_assess(gains), requirement=requirement, provenance=provenance,
        )  # fmt: skip

    Kp, Ki = gains.joint_gains(n)
    if options.split_parameter is not None:
        uniform = bool(np.all(Kp == Kp[0]) and np.all(Ki == Ki[0]))
        strategy = "scalar" if uniform else options.strategies[0]
        if not 0 < options.split_parameter < Kp.min():
            raise InputError("split_parameter", options.split_parameter, f"a number in (0, {Kp.min():g}) (min K_p)")
        parameter = options.split_parameter
        if uniform and options.strategies[0] == "S2":  # the scalar family is parametrised by the nominal k_p
            parameter = float(Kp[0] - options.split_parameter)
        split = Split.from_gains(Kp, Ki, strategy, parameter)
        best = evaluate_split(analyse(constants, task_c, gains.K, split, settings), options.theta)
        per_strategy = {strategy: best}
    else:
        best, per_strategy = search_split(
            constants, task_c, gains.K, Kp, Ki, settings, options.strategies, options.theta
        )

    analysis = best.analysis
    point = best.point
    optimum = analysis.optimal_theta() if analysis.valid else None
    gamma_available = analysis.split.gamma_min
    conditions: dict[str, Condition] = {"eq33": analysis.eq33, "eq39": analysis.eq39}
    if point is not None and gamma_available is not None:
        searched = options.theta is None and optimum is not None
        required = optimum.gamma_required if searched and optimum is not None else point.gamma_required
        conditions["eq48"] = Condition.compare(
            "eq48",
            "(48)" if settings.gamma_factor == 1 else "(48)/(D6)",
            f"γ >= ρ(σ)/({settings.gamma_factor:g} ε) for some θ: "
            + ("min over θ of required γ" if searched else "required γ at the given θ")
            + " <= available γ_min",
            required,
            gamma_available,
            strict=False,
        )
        conditions["eq49"] = Condition.compare("eq49", "(49)", "0 < ε < λ3/ς2", point.epsilon, analysis.epsilon_max)
    certified = bool(best.certified and all(c.holds for c in conditions.values() if c.required))
    reaching = None
    if point is not None:
        reaching = analysis.reaching_time(point, task_c.r0, options.reaching_factor)
    search = {
        name: {
            "parameter": o.analysis.split.parameter,
            "certified": o.certified,
            "gamma_ratio": _finite(o.ratio),
            "ultimate_bound": None if o.point is None or not o.certified else o.point.ultimate_bound,
        }
        for name, o in per_strategy.items()
    }
    return Certificate(
        certified=certified, assessable=True, mode=options.mode, settings=settings, gains_name=gains.name,
        analysis=analysis, point=point, optimum=optimum, gamma_available=gamma_available, reaching=reaching,
        conditions=conditions, split_search=search, constants=constants, task=task_c,
        assumptions=_assumptions(settings, task_c, gains, domain, sampled, point, analysis),
        cannot_assess=_cannot_assess(gains), requirement=None, provenance=provenance,
    )  # fmt: skip


def format_certificate(certificate: Certificate) -> str:
    """Plain-text verdict table: conditions with margins, the bounds, required versus available γ."""
    c = certificate
    lines = [
        f"Certificate for gains '{c.gains_name}' ({c.mode} mode: {_settings_text(c.settings)})",
        f"  {c.verdict}",
        "",
    ]
    if c.analysis is not None:
        lines.append(f"  {'condition':<10} {'holds':<6} {'margin':>10}  {'required':<9} statement")
        for condition in c.conditions.values():
            margin = f"{condition.margin:.4g}" if math.isfinite(condition.margin) else "-inf"
            lines.append(
                f"  {condition.equation:<10} {'yes' if condition.holds else 'NO':<6} {margin:>10}  "
                f"{'yes' if condition.required else 'no':<9} {condition.statement}"
            )
        a = c.analysis
        split = a.split
        lines += [
            "",
            f"  split {split.strategy} at {split.parameter:.6g}: p_min = {split.p_min:.6g},"
            f" α in [{split.alpha.min():.4g}, {split.alpha.max():.4g}], γ_min = {c.gamma_available:.6g}",
            f"  λ1 = {a.lambda1:.6g} (printed P1: {a.lambda1_printed:.6g}, P1*: {a.lambda1_improved:.6g}),"
            f" λ2 = {a.lambda2:.6g}, λ3 = {a.lambda3:.6g}",
            f"  ς = ({a.varsigma[0]:.6g}, {a.varsigma[1]:.6g}, {a.varsigma[2]:.6g}), ε_max = {a.epsilon_max:.6g}",
        ]
        if c.point is not None:
            p = c.point
            lines += [
                f"  at θ = {p.theta:.6g}: η̄ = {p.eta_bar:.6g}, σ = {p.sigma:.6g}, κη̄ = {p.ultimate_bound:.6g}",
                f"  γ required = {p.gamma_required:.6g}  versus available γ_min = {c.gamma_available:.6g}"
                f"  (lower bound γ_LB = {a.gamma_lower_bound:.6g})",
            ]
        if c.optimum is not None:
            lines.append(
                f"  min over θ of γ_req = {c.optimum.gamma_required:.6g} at θ = {c.optimum.theta:.6g};"
                f" gap = {c.gap:.4g}"
            )
        if c.certified and c.reaching is not None and c.point is not None:
            lines.append(
                f"  uniform bound |z(t)| <= σ = {c.point.sigma:.6g}; ultimate bound κη̄ = {c.ultimate_bound:.6g}"
                f" after T <= {c.reaching['reaching_time_s']:.4g} s (to {c.reaching['factor']:g} η̄)"
            )
    if c.requirement is not None:
        r = c.requirement
        lines += [
            "",
            f"  the drives' PI would need K_p >= {r['Kp_required_Nm_s_per_rad']:.4g} N m s/rad (K_i = "
            f"{r['Ki_required_Nm_per_rad']:.4g} N m/rad) for a certificate with this K;"
            f" (39) alone needs a nominal k_p > {r['eq39_k_p_lower_bound']:.4g}",
        ]
    lines += ["", "  Assumptions:"] + [f"   - {a}" for a in c.assumptions]
    lines += ["  Not covered by any certificate:"] + [f"   - {a}" for a in c.cannot_assess]
    return "\n".join(lines)


def _settings_text(settings: AnalysisSettings) -> str:
    lyap = "printed P1, (33) required" if settings.lyapunov == "printed" else "P1*"
    e1 = ", E1" if settings.null_space else ""
    return f"{lyap}, c = {settings.gamma_factor:g}, ς variant {settings.variant}{e1}"


def robot_of_bounds(bounds: ModelBounds) -> Robot | None:
    """The robot a bounds file was computed for, from its recorded files (None if they are gone or changed)."""
    from .robot import load_robot

    spec = bounds.robot.get("sidecar") or bounds.robot.get("urdf")
    if not spec:
        return None
    try:
        robot = load_robot(str(spec), tip_frame=str(bounds.robot.get("tip_frame") or "") or None)
    except (InputError, OSError):
        return None
    return robot if robot.model_hash == bounds.model_hash else None


def check_same_robot(bounds: ModelBounds, robot_spec: str, field_name: str, relative_to: str = "") -> Robot | None:
    """Raise :class:`InputError` if ``robot_spec`` (a name or path) is not the robot of ``bounds``.

    Returns:
        The robot loaded from ``robot_spec`` (None when no robot is named).
    """
    from pathlib import Path

    from .robot import load_robot

    if not robot_spec:
        return None
    spec = robot_spec
    if relative_to and not Path(spec).is_absolute() and (Path(relative_to).parent / spec).exists():
        spec = str(Path(relative_to).parent / spec)
    try:  # the bounds may have been computed with a tip-frame override
        robot = load_robot(spec, tip_frame=str(bounds.robot.get("tip_frame") or "") or None)
    except RobotModelError:
        robot = load_robot(spec)
    if robot.model_hash != bounds.model_hash:
        raise InputError(
            "bounds.robot.model_hash",
            bounds.model_hash[:19] + "...",
            f"the hash of robot '{robot_spec}' named by {field_name} ({robot.model_hash[:19]}...): "
            "the bounds file belongs to another robot model",
        )
    return robot


def certify_files(
    bounds_path: str, gains_path: str, task_path: str, options: CertificateOptions | None = None
) -> Certificate:
    """Load the three files, check that they describe one robot, and certify."""
    from .gains import load_gains
    from .task import load_task

    bounds = ModelBounds.load(bounds_path)
    gains = load_gains(gains_path)
    task = load_task(task_path)
    robot = check_same_robot(bounds, task.robot, "the task", task.source)
    robot = check_same_robot(bounds, gains.robot, "the gains", gains.source) or robot
    n, m = int(bounds.robot["n_joints"]), len(bounds.robot["task_coordinates"])
    gains.check_dimensions(n, m)
    if task.start_configuration_rad.size != n:
        raise InputError(f"{task.source}: start_configuration_deg", task.start_configuration_rad.size, f"{n} angles")
    task.displacement_vector(tuple(bounds.robot["task_coordinates"]))
    return certify(bounds, task, gains, options, robot)
