"""The θ parametrisation of Proposition 1: η̄, σ, the required γ, the optimal θ and the reaching time.

:class:`ThetaPoint` holds the numbers at one θ; :class:`ThetaParametrisation` computes them from the
θ-independent numbers of an :class:`~.analysis.Analysis`, which inherits its methods.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from ...errors import InputError
from .settings import AnalysisSettings


@dataclass(frozen=True)
class ThetaPoint:
    """Proposition 1's numbers at one θ = ε ς2 / λ3 in (0, 1) (docs/theory.md §5.4).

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


class ThetaParametrisation:
    """The θ-dependent numbers of Proposition 1, mixed into :class:`~.analysis.Analysis`.

    The methods read only the θ-independent numbers declared below, which the analysis holds as fields.
    """

    settings: AnalysisSettings
    lambda1: float
    lambda2: float
    lambda3: float
    varsigma: tuple[float, float, float]
    r0: float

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
        """The θ minimising γ_req(θ) and the numbers there (docs/theory.md §5.4).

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
        """The smallest θ with γ_req(θ) <= γ (best ultimate bound for this γ), or None (docs/theory.md §5.4)."""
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
