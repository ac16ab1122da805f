"""The analysis split of the actual gains (per-joint α, strategies S1 and S2) and the search over it."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import optimize

from ...errors import InputError
from .analysis import Analysis, analyse
from .constants import ModelConstants, TaskConstants
from .settings import AnalysisSettings
from .theta import ThetaPoint

SPLIT_FRACTIONS = np.linspace(0.01, 0.99, 99)


@dataclass(frozen=True, eq=False)
class Split:
    """An analysis split of the actual PI gains: ``K_p = P + Γ``, ``K_i = A K_p`` (docs/theory.md §8.1).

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
        """Split the actual gains: S1 ``p_j = parameter``; S2 ``γ_j = parameter`` (docs/theory.md §8.1)."""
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
    """Search the split parameter in (0, min_j K_p,jj) for each strategy (docs/theory.md §5.6, §8.1).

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
