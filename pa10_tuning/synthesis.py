"""Stage 3: gains chosen by optimisation, checked against what an implementation can do.

Decision variables: the outer gain K (diagonal, m entries), the analysis split of the PI gains
(nominal p_j, ratio α_j = K_i,jj/K_p,jj, a common excess γ, so K_p,jj = p_j + γ; strategy S2 of
docs/theory.md §8.1) and θ. Three problems share one formulation:

* ``recommended``: certified (docs/theory.md §10 conditions with a margin) *and* implementable (PI torque
  within the effort limits at the certified σ; every loop passing the sampled-data check at its
  period); objective: the smallest certified ultimate bound κη̄, or the smallest γ for a target
  ultimate bound;
* ``certified``: certified only (effort and sampled-data limits ignored): the cheapest certificate,
  the smallest γ (with κη̄ <= target when one is given), because without the limits a larger γ always
  shrinks κη̄ and the problem has no minimum;
* ``implementable``: within the limits, as close to certification as possible: the smallest gap
  ``min_θ γ_req(θ) / γ`` (with (39) enforced; if even (39) is out of reach, the largest (39) ratio).

Who does what:

* casadi + Ipopt solve the smooth nonconvex programs. Minima and maxima (λ1, λ2, λ3, k_K, α_max,
  p_min, σ) become epigraph variables; everything is in logarithms, because γ spans 20 orders of
  magnitude. The sampled-data limits enter as interpolants of the admissible K_p/M interval against
  α (a table computed with python-control, see :mod:`pa10_tuning.certificates.per_axis`).
* cvxpy with Clarabel solves the semidefinite parts: the largest decay rate λ3 (Q >= λ3 I as an LMI)
  within the gain limits, which proves (39) infeasible when it is, and the smallest κ = sqrt(λ2/λ1)
  of the per-joint blocks (B_j^- >= λ1 I, B_j^+ <= t λ1 I, quasiconvex, by bisection on t), whose
  solution starts Ipopt and whose value bounds the ultimate bound from below.
* Every candidate is re-certified by :func:`pa10_tuning.certificates.proposition1.certify`, re-checked by
  :func:`pa10_tuning.certificates.per_axis.assess_loops` and the effort check; the solvers' status is never
  trusted.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import casadi as ca
import cvxpy as cp
import numpy as np

from .bounds import ModelBounds
from .certificates.per_axis import (
    MarginRequirement,
    SampledDataReport,
    assess_loops,
    pi_ratio_interval,
    rmrc_gain_limit,
)
from .certificates.proposition1 import (
    AnalysisSettings,
    Certificate,
    CertificateOptions,
    Mode,
    ModelConstants,
    TaskConstants,
    certify,
    disturbance_coefficients,
    robot_of_bounds,
    task_constants,
)
from .errors import InputError
from .gains import GainSet, check_pi_period
from .robot import Robot
from .task import Task

Objective = Literal["ultimate-bound", "gamma"]
Kind = Literal["recommended", "certified", "implementable"]
ALPHA_GRID_POINTS = 25


@dataclass(frozen=True)
class SynthesisOptions:
    """Choices of the synthesis.

    Attributes:
        objective: ``ultimate-bound`` (smallest certified κη̄) or ``gamma`` (smallest γ, with
            ``target_ultimate_bound`` if given).
        target_ultimate_bound: Target κη̄ for the ``gamma`` objective (SI, like |z|).
        mode: Certificate mode used for every candidate (default ``rigorous``).
        controller_period_s: RMRC period [s].
        inner_period_s: PI period [s]; default: the controller period (PI in the controller, drives
            in torque mode, like the chapter's Case A).
        delay_steps: Computation delay of every sampled loop [samples].
        margins: Required gain and phase margins of the sampled loops.
        condition_margin: Relative margin μ on (39) and (48) (the NLP asks 1 + μ times the bound).
        null_space_gain: λ of the secondary task; default 2.5 (the chapter's Case A) when the task has
            a secondary task, else 0.
        starts: Ipopt starts per problem (from the SDP start and perturbations of it).
        seed: Seed of the start perturbations.
    """

    objective: Objective = "ultimate-bound"
    target_ultimate_bound: float | None = None
    mode: Mode = "rigorous"
    controller_period_s: float = 0.01
    inner_period_s: float | None = None
    delay_steps: int = 1
    margins: MarginRequirement = field(default_factory=MarginRequirement)
    condition_margin: float = 0.05
    null_space_gain: float | None = None
    starts: int = 3
    seed: int = 0

    def __post_init__(self) -> None:
        if self.objective not in ("ultimate-bound", "gamma"):
            raise InputError("objective", self.objective, "'ultimate-bound' or 'gamma'")
        if self.target_ultimate_bound is not None and not self.target_ultimate_bound > 0:
            raise InputError("target_ultimate_bound", self.target_ultimate_bound, "a positive number")
        for name in ("controller_period_s", "inner_period_s"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise InputError(name, value, "a positive period [s]")
        if self.inner_period_s is not None:
            check_pi_period(self.controller_period_s, self.inner_period_s, "inner_period_s")
        if not isinstance(self.delay_steps, int) or self.delay_steps < 0:
            raise InputError("delay_steps", self.delay_steps, "a whole number >= 0")
        if not 0 <= self.condition_margin < 1:
            raise InputError("condition_margin", self.condition_margin, "a number in [0, 1)")
        if self.null_space_gain is not None and not self.null_space_gain >= 0:
            raise InputError("null_space_gain", self.null_space_gain, "a number >= 0")
        if not isinstance(self.starts, int) or self.starts < 1:
            raise InputError("starts", self.starts, "a whole number >= 1")

    @property
    def pi_period_s(self) -> float:
        return self.inner_period_s if self.inner_period_s is not None else self.controller_period_s


@dataclass(frozen=True, eq=False)
class Limits:
    """What an implementation allows (the inputs of the ``recommended`` and ``implementable`` problems).

    Attributes:
        effort_Nm: Joint torque limits [N m], (n,).
        inertia_min, inertia_max: Range of M_jj [kg m^2], (n,).
        log_alpha: Grid of log α [log 1/s] where the PI loop has an admissible K_p/M interval.
        log_ratio_low, log_ratio_high: log of that interval's ends [log 1/s] on the grid.
        rmrc_gain_max: Largest admissible RMRC gain [1/s].
        cascade_ratio: The RMRC gains stay below this fraction of the slowest inner loop's K_p/M_max
            (outer loop slower than the inner one); halved when the cascade check still fails.
    """

    effort_Nm: np.ndarray
    inertia_min: np.ndarray
    inertia_max: np.ndarray
    log_alpha: np.ndarray
    log_ratio_low: np.ndarray
    log_ratio_high: np.ndarray
    rmrc_gain_max: float
    cascade_ratio: float = 0.5

    @classmethod
    def compute(cls, bounds: ModelBounds, options: SynthesisOptions) -> Limits:
        """Tabulate the sampled-data limits (python-control) for the options' periods and margins."""
        effort = np.array(bounds.robot.get("effort_limit_Nm") or [], dtype=float)
        n = int(bounds.robot["n_joints"])
        if effort.shape != (n,) or not np.all(effort > 0):
            raise InputError("bounds.robot.effort_limit_Nm", effort.tolist(), f"{n} positive torque limits [N m]")
        low, high = bounds.joint_inertia_range()
        period = options.pi_period_s
        alphas, lows, highs = [], [], []
        for alpha in np.logspace(-2, math.log10(0.5 / period), ALPHA_GRID_POINTS):
            interval = pi_ratio_interval(float(alpha), period, options.delay_steps, options.margins)
            if interval is not None and interval[1] > interval[0]:
                alphas.append(math.log(alpha))
                lows.append(math.log(interval[0]))
                highs.append(math.log(interval[1]))
        if len(alphas) < 2:
            margins = options.margins
            raise InputError(
                "margins",
                f"gain margin {margins.gain_margin:g}, phase margin {margins.phase_margin_deg:g} deg",
                f"margins that a PI loop at {period:g} s can meet (none of {ALPHA_GRID_POINTS} integral ratios"
                f" K_i/K_p from 0.01 to {0.5 / period:g} 1/s meets both): ask for a smaller margin",
            )
        gain_max = rmrc_gain_limit(options.controller_period_s, options.delay_steps, options.margins)
        return cls(effort, low, high, np.array(alphas), np.array(lows), np.array(highs), gain_max)

    def describe(self) -> dict[str, Any]:
        return {
            "effort_Nm": self.effort_Nm.tolist(),
            "inertia_min_kg_m2": self.inertia_min.tolist(),
            "inertia_max_kg_m2": self.inertia_max.tolist(),
            "alpha_range_per_s": [float(np.exp(self.log_alpha[0])), float(np.exp(self.log_alpha[-1]))],
            "rmrc_gain_max_per_s": self.rmrc_gain_max,
            "pi_Kp_max_Nm_s_per_rad_at_alpha_min": (self.inertia_min * np.exp(self.log_ratio_high[0])).tolist(),
        }


# ----------------------------------------------------------------------------------------------
# Semidefinite parts (cvxpy + Clarabel)
# ----------------------------------------------------------------------------------------------


def sdp_decay_bound(constants: ModelConstants, alpha: np.ndarray, k_max: float, p_max: np.ndarray) -> dict[str, Any]:
    """Largest λ3 with Q >= λ3 I (Eqs. (36)-(38)) for K <= k_max I and nominal p_j <= p_max,j.

    An LMI in (λmin(K), p_min, p_j, λ3) for fixed α; solved with Clarabel. λ3 <= 0 proves that (39)
    cannot hold within these limits.
    """
    n = alpha.size
    k_min, p_min, lam = cp.Variable(), cp.Variable(), cp.Variable()
    p = cp.Variable(n)
    block = cp.bmat([[k_min - lam, -0.5 * constants.k_J], [-0.5 * constants.k_J, p_min - lam]])
    constraints = [
        0.5 * (block + block.T) >> 0,
        k_min <= k_max,
        p <= p_max,
        p_min <= p,
        cp.multiply(alpha**2, p) >= lam,
        p >= 0,
    ]
    problem = cp.Problem(cp.Maximize(lam), constraints)
    with warnings.catch_warnings():  # "inaccurate" is reported in the status
        warnings.simplefilter("ignore", UserWarning)
        problem.solve(solver=cp.CLARABEL)
    return {"status": problem.status, "lambda3_max": float(lam.value) if lam.value is not None else -math.inf}


def sdp_kappa_bound(
    constants: ModelConstants, alpha: np.ndarray, p_min_floor: float, p_max: np.ndarray
) -> dict[str, Any]:
    """Smallest κ = sqrt(λ2/λ1) of the per-joint blocks B_j^-, B_j^+ (docs/theory.md §8.1) over p_j.

    For fixed α and t, ``B_j^- >= λ1 I``, ``B_j^+ <= t λ1 I``, ``1/2 >= λ1``, ``t λ1 >= 1/2`` are LMIs
    in (p, λ1) (the constant 1/2 entry of V is included); κ^2 is the smallest feasible t, found by
    bisection. Returns κ and the nominal gains p_j that achieve it (a start point for Ipopt).
    """
    n = alpha.size
    lm, lM = constants.lambda_min_M, constants.lambda_max_M

    def feasible(t: float) -> np.ndarray | None:
        p, lam1 = cp.Variable(n), cp.Variable()
        constraints = [p >= p_min_floor, p <= p_max, lam1 <= 0.5, t * lam1 >= 0.5]
        for j in range(n):
            minus = cp.bmat([[alpha[j] * p[j] + 0.5 * lm * alpha[j] ** 2 - lam1, 0.5 * lm * alpha[j]],
                             [0.5 * lm * alpha[j], 0.5 * lm - lam1]])  # fmt: skip
            plus = cp.bmat([[t * lam1 - alpha[j] * p[j] - 0.5 * lM * alpha[j] ** 2, -0.5 * lM * alpha[j]],
                            [-0.5 * lM * alpha[j], t * lam1 - 0.5 * lM]])  # fmt: skip
            constraints += [0.5 * (minus + minus.T) >> 0, 0.5 * (plus + plus.T) >> 0]
        problem = cp.Problem(cp.Minimize(cp.sum(p)), constraints)
        try:
            with warnings.catch_warnings():  # "inaccurate" is judged by the status below
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver=cp.CLARABEL)
        except cp.SolverError:
            return None
        return None if problem.status not in ("optimal", "optimal_inaccurate") else np.asarray(p.value)

    low, high = 1.0, 4.0
    while feasible(high) is None and high < 1e14:
        low, high = high, high * 4
    solution = feasible(high)
    if solution is None:
        return {"kappa_min": math.inf, "p": None}
    for _ in range(30):
        middle = math.sqrt(low * high)
        found = feasible(middle)
        if found is None:
            low = middle
        else:
            high, solution = middle, found
    return {"kappa_min": math.sqrt(high), "p": np.maximum(solution, p_min_floor)}


# ----------------------------------------------------------------------------------------------
# The nonconvex program (casadi + Ipopt)
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SynthesisProblem:
    """A built, inspectable program: the casadi ``Opti``, its variables and the constraint names."""

    kind: Kind
    objective: str
    opti: ca.Opti
    variables: Mapping[str, Any]
    constraint_names: tuple[str, ...]
    n: int
    m: int


def _block_max(p: Any, r: Any, t: Any) -> Any:
    return 0.5 * (p + t + ca.sqrt((p - t) ** 2 + 4 * r**2))


def build_problem(
    kind: Kind,
    constants: ModelConstants,
    task: TaskConstants,
    settings: AnalysisSettings,
    limits: Limits,
    options: SynthesisOptions,
    n: int,
    m: int,
    relax_39: bool = False,
    fixed: Mapping[str, np.ndarray] | None = None,
    ratio_floor: float | None = None,
) -> SynthesisProblem:
    """Formulate one of the three problems (see the module docstring) as a casadi ``Opti``.

    With ``relax_39`` (the ``implementable`` problem when no set within the limits satisfies (39)),
    the program maximises the (39) ratio ``λmin(K) p_min / (k_J^2/4)`` instead, with the effort checked
    at |z| = r0 (there is no σ without (39)); with ``ratio_floor`` as well, it keeps that (39) ratio and
    maximises the integral action Σ log α_j instead (the second, lexicographic stage). ``fixed`` pins
    some of ``K``, ``p``, ``alpha`` (arrays) to given values, which turns the program into one whose
    optimum is known in closed form.
    """
    opti = ca.Opti()
    lk, lp, la = opti.variable(m), opti.variable(n), opti.variable(n)
    lg, t_theta = opti.variable(), opti.variable()
    lkK, lkmin, lpmin, lamax = opti.variable(), opti.variable(), opti.variable(), opti.variable()
    l1, l2, l3, lsigma = opti.variable(), opti.variable(), opti.variable(), opti.variable()
    p, a, g = ca.exp(lp), ca.exp(la), ca.exp(lg)
    theta = 1 / (1 + ca.exp(-t_theta))
    names: list[str] = []

    def require(name: str, expression: Any) -> None:
        opti.subject_to(expression)
        names.append(name)

    c = constants
    lm, lM, mu = c.lambda_min_M, c.lambda_max_M, options.condition_margin
    require("k_K >= k_i, λmin(K) <= k_i", opti.bounded(lkmin, lk, lkK))
    require("p_min <= p_j", lpmin <= lp)
    require("α_max >= α_j", la <= lamax)
    if settings.lyapunov == "printed" and not relax_39:
        # Paper mode: λ1 = λmin of the printed P1, generalised per joint (docs/theory.md §8.1), which needs (33).
        # (With (39) out of reach the relaxed problem keeps P1* only to size the effort radius κ r0.)
        lamin, lap = opti.variable(), opti.variable()
        require("α_min <= α_j", lamin <= la)
        require("min_j α_j p_j", lap <= la + lp)
        block_p = ca.exp(lap) + 0.5 * lm * ca.exp(2 * lamin)
        block_r = 0.5 * lM * ca.exp(lamax)
        printed_det = block_p * 0.5 * lm - block_r**2
        require("(33) with margin", block_p * 0.5 * lm >= (1 + mu) * block_r**2)
        require("λ1 <= λmin(P1)", ca.exp(l1) * _block_max(block_p, block_r, 0.5 * lm) <= printed_det)
    else:
        # λ1 <= λmin(B_j^-) = det / λmax with det = λm α_j p_j / 2 (docs/theory.md (D2), §8.1).
        minus_max = _block_max(a * p + 0.5 * lm * a**2, 0.5 * lm * a, 0.5 * lm)
        require("λ1 <= λmin(B_j^-)", l1 <= ca.log(0.5 * lm * a * p) - ca.log(minus_max))
    require("λ1 <= 1/2", l1 <= math.log(0.5))
    plus_max = _block_max(a * p + 0.5 * lM * a**2, 0.5 * lM * a, 0.5 * lM)
    require("λ2 >= λmax(B_j^+)", l2 >= ca.log(plus_max))
    require("λ2 >= 1/2", l2 >= math.log(0.5))
    # (39) with margin, then λ3 <= λmin(Q) (D3, §8.1).
    kmin, pmin = ca.exp(lkmin), ca.exp(lpmin)
    kK, alpha = ca.exp(lkK), ca.exp(lamax)
    log_kappa = 0.5 * (l2 - l1)
    if relax_39:
        # No certified σ without (39): the effort is checked for errors of the size r0 of the initial error.
        require("σ = r0 (effort radius)", lsigma == math.log(max(task.r0, 1e-12)))
        log_gamma_required = lg
        log_ultimate = log_kappa
    else:
        require("(39) with margin", lkmin + lpmin >= math.log((1 + mu) * c.k_J**2 / 4))
        q_det = kmin * pmin - c.k_J**2 / 4  # λ3 λmax(Q block) <= det: no logarithm of a possibly negative det
        require("λ3 <= λmin(Q block)", ca.exp(l3) * _block_max(kmin, 0.5 * c.k_J, pmin) <= q_det)
        require("λ3 <= α_j^2 p_j", l3 <= 2 * la + lp)
        # ς of (D14) at k_K and α_max.
        terms = disturbance_coefficients(constants, task, kK, alpha, settings)  # (D14), on casadi expressions
        s0, s1, s2 = terms["varsigma0"], terms["varsigma1"], terms["varsigma2"]
        u, v = s1 / s2, s0 / s2
        eta = (theta * u + ca.sqrt(theta**2 * u**2 + 4 * theta * (1 - theta) * v)) / (2 * (1 - theta))
        require("σ >= κ η̄", lsigma >= log_kappa + ca.log(eta))
        if task.r0 > 0:
            require("σ >= κ r0", lsigma >= log_kappa + math.log(task.r0))
        sigma = ca.exp(lsigma)
        rho = s2 * sigma**2 + s1 * sigma + s0
        log_gamma_required = ca.log(rho) + ca.log(s2) - math.log(settings.gamma_factor) - ca.log(theta) - l3
        log_ultimate = log_kappa + ca.log(eta)
    require("θ in (0, 1)", opti.bounded(-30, t_theta, 30))
    require("gains within 1e-6 .. 1e30", opti.bounded(math.log(1e-6), ca.vertcat(lk, lp, lg), math.log(1e30)))

    for key, variable in (("K", lk), ("p", lp), ("alpha", la)):
        if fixed and key in fixed:
            require(f"{key} fixed", variable == np.log(np.asarray(fixed[key], dtype=float)))
    certified = kind in ("recommended", "certified")
    implementable = kind in ("recommended", "implementable")
    if certified:
        require("(48)/(D6) with margin", lg >= math.log(1 + mu) + log_gamma_required)
        if options.objective == "gamma" and options.target_ultimate_bound is not None:
            require("κη̄ <= target", log_ultimate <= math.log(options.target_ultimate_bound))
    if implementable:
        kp = p + g
        require("effort: |K_p ṽ + K_i ξ| <= τ_max at σ",
                ca.log(kp) + 0.5 * ca.log(1 + a**2) + lsigma <= np.log(limits.effort_Nm) - math.log(1.01))  # fmt: skip
        inset = math.log(1.02)  # stay 2 % inside the tabulated interval: its edges are where a margin is exactly met
        low_table = ca.interpolant(
            "ratio_low", "linear", [limits.log_alpha.tolist()], (limits.log_ratio_low + inset).tolist()
        )
        high_table = ca.interpolant(
            "ratio_high", "linear", [limits.log_alpha.tolist()], (limits.log_ratio_high - inset).tolist()
        )
        require("α in the sampled-data table", opti.bounded(limits.log_alpha[0], la, limits.log_alpha[-1]))
        for j in range(n):
            require(
                f"PI {j + 1}: K_p/M_min <= upper ratio",
                ca.log(kp[j]) - math.log(limits.inertia_min[j]) <= high_table(la[j]),
            )
            require(
                f"PI {j + 1}: K_p/M_max >= lower ratio",
                ca.log(kp[j]) - math.log(limits.inertia_max[j]) >= low_table(la[j]),
            )
        require("RMRC gains <= sampled-data limit", lk <= math.log(limits.rmrc_gain_max))
        slowest_inner = ca.log(kp) - np.log(limits.inertia_max)  # log of K_p/M_max per joint
        for j in range(n):
            require(f"RMRC slower than inner loop {j + 1}", lkK <= math.log(limits.cascade_ratio) + slowest_inner[j])

    if kind == "implementable" and relax_39 and ratio_floor is not None:
        require("(39) ratio >= floor", lkmin + lpmin >= math.log(ratio_floor * c.k_J**2 / 4))
        objective = "-Σ log α_j (integral action), keeping the (39) ratio"
        opti.minimize(-ca.sum1(la))
    elif kind == "implementable" and relax_39:
        objective = "-log((39) ratio) = -log(λmin(K) p_min / (k_J^2/4))"
        opti.minimize(-(lkmin + lpmin))
    elif kind == "implementable":
        objective = "log gap = log(γ_req) - log(γ)"
        opti.minimize(log_gamma_required - lg)
    elif kind == "certified" or options.objective == "gamma":
        objective = "log γ"
        opti.minimize(lg)
    else:
        objective = "log κη̄"
        opti.minimize(log_ultimate)
    variables = {
        "log_K": lk, "log_p": lp, "log_alpha": la, "log_gamma": lg, "theta_logit": t_theta,
        "log_k_K": lkK, "log_k_min": lkmin, "log_p_min": lpmin, "log_alpha_max": lamax,
        "log_lambda1": l1, "log_lambda2": l2, "log_lambda3": l3, "log_sigma": lsigma,
        "log_gamma_required": log_gamma_required, "log_ultimate_bound": log_ultimate,
    }  # fmt: skip
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "max_iter": 3000, "tol": 1e-9})
    return SynthesisProblem(kind, objective, opti, variables, tuple(names), n, m)


@dataclass(frozen=True)
class Start:
    """An initial point: K diagonal, nominal p, α, γ, θ."""

    K: np.ndarray
    p: np.ndarray
    alpha: np.ndarray
    gamma: float
    theta: float


def solve_problem(problem: SynthesisProblem, start: Start) -> dict[str, Any]:
    """Run Ipopt from ``start``; return the variable values and the solver's report (not trusted)."""
    opti, x = problem.opti, problem.variables
    opti.set_initial(x["log_K"], np.log(start.K))
    opti.set_initial(x["log_p"], np.log(start.p))
    opti.set_initial(x["log_alpha"], np.log(start.alpha))
    opti.set_initial(x["log_gamma"], math.log(start.gamma))
    opti.set_initial(x["theta_logit"], math.log(start.theta / (1 - start.theta)))
    opti.set_initial(x["log_k_K"], math.log(float(np.max(start.K))))
    opti.set_initial(x["log_k_min"], math.log(float(np.min(start.K))))
    opti.set_initial(x["log_p_min"], math.log(float(np.min(start.p))))
    opti.set_initial(x["log_alpha_max"], math.log(float(np.max(start.alpha))))
    try:
        solution = opti.solve()
        values, stats = solution.value, solution.stats()
    except RuntimeError:  # Ipopt failed: take the last iterate, the re-check decides
        values, stats = opti.debug.value, opti.stats()
    return {
        "K": np.exp(np.atleast_1d(values(x["log_K"]))),
        "p": np.exp(np.atleast_1d(values(x["log_p"]))),
        "alpha": np.exp(np.atleast_1d(values(x["log_alpha"]))),
        "gamma": float(np.exp(values(x["log_gamma"]))),
        "theta": float(1 / (1 + np.exp(-values(x["theta_logit"])))),
        "status": str(stats.get("return_status", "unknown")),
        "iterations": int(stats.get("iter_count", -1)),
        "objective": float(values(problem.opti.f)),
    }


# ----------------------------------------------------------------------------------------------
# Results, re-checked
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SynthesizedSet:
    """One gain set with its re-checked certificate, sampled-data report and effort use.

    Attributes:
        kind: Which problem produced it.
        gains: The gain set (K, K_p, K_i, periods, λ).
        certificate: :func:`~pa10_tuning.certificates.proposition1.certify` of the set (the verdict that counts).
        sampled_data: :func:`~pa10_tuning.certificates.per_axis.assess_loops` of the set.
        effort_use: Per joint, ``sqrt(K_p^2 + K_i^2) σ / τ_max`` at the certificate's σ (<= 1 fits).
        solver: Ipopt's report (status, iterations, objective) — informative only.
    """

    kind: Kind
    gains: GainSet
    certificate: Certificate
    sampled_data: SampledDataReport
    effort_use: np.ndarray
    solver: Mapping[str, Any]

    @property
    def implementable(self) -> bool:
        return bool(self.sampled_data.ok and np.all(self.effort_use <= 1.0))

    @property
    def certified(self) -> bool:
        return self.certificate.certified

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "gains": self.gains.to_dict(),
            "certified": self.certified,
            "implementable": self.implementable,
            "certificate": self.certificate.summary(),
            "effort_use": self.effort_use.tolist(),
            "sampled_data": self.sampled_data.to_json(),
            "solver": dict(self.solver),
        }


@dataclass(frozen=True, eq=False)
class SynthesisResult:
    """The answer to "which gains should I load?".

    Attributes:
        recommended: The set to load: certified and implementable when possible, else the
            implementable set closest to certification; None when nothing is implementable.
        certified: The cheapest certified set (effort and sampled-data limits ignored) when no set is
            both; None otherwise (the recommended set is then certified itself).
        implementable: The implementable set closest to certification (None if nothing is).
        both_possible: Whether a set is both certified and implementable.
        limits: The limits used.
        sdp: The semidefinite bounds (λ3 max within the limits, κ min).
        statement: One paragraph saying plainly what was found.
    """

    recommended: SynthesizedSet | None
    certified: SynthesizedSet | None
    implementable: SynthesizedSet | None
    both_possible: bool
    limits: Limits
    sdp: Mapping[str, Any]
    options: SynthesisOptions
    statement: str

    def to_json(self) -> dict[str, Any]:
        def describe(item: SynthesizedSet | None) -> dict[str, Any] | None:
            return None if item is None else item.describe()

        return {
            "schema": "pa10_tuning.synthesis",
            "schema_version": 1,
            "statement": self.statement,
            "both_possible": self.both_possible,
            "recommended": describe(self.recommended),
            "certified_not_implementable": describe(self.certified),
            "implementable_closest": describe(self.implementable),
            "limits": self.limits.describe(),
            "sdp": {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.sdp.items()},
            "options": {
                "objective": self.options.objective,
                "target_ultimate_bound": self.options.target_ultimate_bound,
                "mode": self.options.mode,
                "controller_period_s": self.options.controller_period_s,
                "inner_period_s": self.options.pi_period_s,
                "delay_steps": self.options.delay_steps,
                "gain_margin": self.options.margins.gain_margin,
                "phase_margin_deg": self.options.margins.phase_margin_deg,
                "condition_margin": self.options.condition_margin,
            },
        }


def effort_radius(certificate: Certificate) -> float | None:
    """The |z| radius at which the effort is checked: the certificate's σ at its reported θ (a certified
    bound when the set is certified); when (39) fails there is no σ, and the initial-error bound r0 is used
    (the PI torque for errors of the size the run starts with must fit), which certifies nothing."""
    if certificate.point is not None:
        return certificate.point.sigma
    return certificate.task.r0


def effort_use(gains: GainSet, sigma: float | None, effort_Nm: np.ndarray) -> np.ndarray:
    """``sqrt(K_p,jj^2 + K_i,jj^2) σ / τ_max,j``: the PI torque bound at |z| <= σ over the limit.

    Since |ṽ_j|^2 + |ξ_j|^2 <= |z|^2 <= σ^2, Cauchy-Schwarz bounds |K_p ṽ_j + K_i ξ_j| by
    ``sqrt(K_p^2 + K_i^2) σ``. ``σ`` is the certificate's at its reported θ; when (39) fails there is
    none, and κ r0 (the image of the initial-error ball) is used instead.
    """
    n = effort_Nm.size
    Kp, Ki = gains.joint_gains(n)
    if sigma is None:
        return np.full(n, math.inf)
    return np.sqrt(Kp**2 + Ki**2) * sigma / effort_Nm


def _gain_set(
    values: Mapping[str, Any], options: SynthesisOptions, null_space_gain: float, robot: str, kind: str
) -> GainSet:
    kp = values["p"] + values["gamma"]
    return GainSet(
        name=f"synthesized_{kind}",
        K=np.diag(values["K"]),
        Kp=kp,
        Ki=values["alpha"] * kp,
        location="controller",
        inner_period_s=options.pi_period_s,
        controller_period_s=options.controller_period_s,
        null_space_gain=null_space_gain,
        robot=robot,
        description=f"Synthesized by pa10-tune ({kind} problem, objective {options.objective}).",
    )


def _recheck(
    kind: Kind,
    gains: GainSet,
    values: Mapping[str, Any],
    bounds: ModelBounds,
    task: Task,
    options: SynthesisOptions,
    limits: Limits,
    robot: Robot | None = None,
) -> SynthesizedSet:
    """Re-certify and re-check the limits.

    The certificate is :func:`certify` of the set with its default split search: the one that
    ``pa10-tune certify --gains gains.yaml`` gives for the written file, so the synthesis, the gain file and
    the certify command state one verdict and one γ (the NLP's own split is not trusted, and not kept).
    """
    certificate = certify(bounds, task, gains, CertificateOptions(mode=options.mode), robot)
    sigma = effort_radius(certificate)
    Kp, Ki = gains.joint_gains(limits.effort_Nm.size)
    report = assess_loops(
        gains.K, Kp, Ki, limits.inertia_min, limits.inertia_max, options.controller_period_s, options.pi_period_s,
        options.margins, options.delay_steps,
    )  # fmt: skip
    solver = {k: values[k] for k in ("status", "iterations", "objective")}
    return SynthesizedSet(kind, gains, certificate, report, effort_use(gains, sigma, limits.effort_Nm), solver)


def _robot_spec(bounds: ModelBounds) -> str:
    """How gain files name the robot: the shipped name when it is a shipped robot, else its file path."""
    from .robot import robot_params_dir

    name = str(bounds.robot.get("name", ""))
    if name and (robot_params_dir() / name / "robot.yaml").is_file():
        return name
    return str(bounds.robot.get("sidecar") or bounds.robot.get("urdf") or name)


def synthesize(bounds: ModelBounds, task: Task, options: SynthesisOptions | None = None) -> SynthesisResult:
    """Choose gains: the recommended set, and when no set is both certified and implementable, the
    certified set and the implementable set closest to certification (see the module docstring).
    """
    options = options or SynthesisOptions()
    n, m = int(bounds.robot["n_joints"]), len(bounds.robot["task_coordinates"])
    constants = ModelConstants.from_bounds(bounds)
    settings = AnalysisSettings.for_mode(options.mode)
    null_space_gain = options.null_space_gain
    if null_space_gain is None:
        null_space_gain = 2.5 if task.secondary is not None else 0.0
    placeholder = GainSet(
        "probe", np.eye(m), None, None, "drives", options.pi_period_s, options.controller_period_s, null_space_gain
    )
    robot = robot_of_bounds(bounds)
    task_c = task_constants(task, placeholder, robot)
    limits = Limits.compute(bounds, options)
    robot_name = _robot_spec(bounds)

    # Semidefinite bounds and the start point.
    alpha0 = float(np.exp(np.median(limits.log_alpha)))
    alpha = np.full(n, alpha0)
    kp_cap = limits.inertia_min * float(np.exp(np.interp(math.log(alpha0), limits.log_alpha, limits.log_ratio_high)))
    k_cap = min(limits.rmrc_gain_max, limits.cascade_ratio * float(np.min(kp_cap / limits.inertia_max)))
    decay = sdp_decay_bound(constants, alpha, k_cap, kp_cap)
    floor = constants.k_J**2 / (4 * limits.rmrc_gain_max) * (1 + options.condition_margin) * 1.01
    kappa = sdp_kappa_bound(constants, alpha, min(floor, float(kp_cap.min()) * 0.5), kp_cap * 0.5)
    sdp = {"lambda3_max_within_limits": decay["lambda3_max"], "kappa_min": kappa["kappa_min"], "alpha_start": alpha0}
    p_start = kappa["p"] if kappa["p"] is not None else kp_cap * 0.5
    K_start = np.full(m, 0.5 * limits.rmrc_gain_max)
    rng = np.random.default_rng(options.seed)

    def starts(gamma: float) -> list[Start]:
        base = Start(K_start, np.asarray(p_start, float), alpha, gamma, 0.05)
        out = [base]
        for _ in range(options.starts - 1):
            jitter = np.exp(rng.normal(0, 0.3, m + 2 * n))
            out.append(
                replace(
                    base, K=base.K * jitter[:m], p=base.p * jitter[m : m + n], alpha=base.alpha * jitter[m + n :],
                    theta=float(rng.uniform(0.01, 0.3)),
                )
            )  # fmt: skip
        return out

    def best_of(
        kind: Kind, gamma0: float, relax_39: bool = False, ratio_floor: float | None = None
    ) -> SynthesizedSet | None:
        candidates = []
        problem_limits = limits
        for _ in range(3):  # tighten the RMRC limit when the cascade with the chosen inner loops fails
            problem = build_problem(
                kind, constants, task_c, settings, problem_limits, options, n, m, relax_39, ratio_floor=ratio_floor
            )
            round_candidates = []
            for start in starts(gamma0):
                start = replace(start, K=np.minimum(start.K, 0.9 * problem_limits.rmrc_gain_max))
                values = solve_problem(problem, start)
                if not all(np.all(np.isfinite(np.atleast_1d(values[k]))) for k in ("K", "p", "alpha", "gamma")):
                    continue
                gains = _gain_set(values, options, null_space_gain, robot_name, kind)
                round_candidates.append(_recheck(kind, gains, values, bounds, task, options, limits, robot))
            candidates += round_candidates
            failing_outer = [c for c in round_candidates if not all(r["ok"] for r in c.sampled_data.outer)]
            if kind == "certified" or not round_candidates or len(failing_outer) < len(round_candidates):
                break
            problem_limits = replace(problem_limits, cascade_ratio=0.5 * problem_limits.cascade_ratio)
        if not candidates:
            return None

        def rank(s: SynthesizedSet) -> tuple[float, ...]:
            feasible = (s.certified or kind == "implementable") and (s.implementable or kind == "certified")
            c = s.certificate
            if kind == "implementable":
                ratio_39 = c.conditions["eq39"].rhs / c.conditions["eq39"].lhs if "eq39" in c.conditions else 0.0
                if ratio_floor is not None:  # second stage: the most integral action above the ratio floor
                    Kp, Ki = s.gains.joint_gains(n)
                    integral = float(np.sum(np.log(Ki / Kp)))
                    return (0 if s.implementable and ratio_39 >= 0.99 * ratio_floor else 1, -integral)
                return (0 if s.implementable else 1, c.gap if c.gap is not None else math.inf, -ratio_39)
            score = (
                c.ultimate_bound
                if options.objective == "ultimate-bound" and kind == "recommended"
                else c.gamma_available
            )
            return (0 if feasible else 1, score if score is not None else math.inf)

        return min(candidates, key=rank)

    recommended = best_of("recommended", 1.0) if decay["lambda3_max"] > 0 else None
    if recommended is not None and recommended.certified and recommended.implementable:
        statement = (
            f"A gain set is both certified (Proposition 1, {options.mode} mode) and implementable within the"
            " effort and sampled-data limits: it is the recommended set."
        )
        return SynthesisResult(recommended, None, None, True, limits, sdp, options, statement)

    certified_set = best_of("certified", 1e3)
    implementable_set = best_of("implementable", 1.0) if decay["lambda3_max"] > 0 else None
    if implementable_set is None or not implementable_set.implementable:
        implementable_set = best_of("implementable", 1.0, relax_39=True)
        if implementable_set is not None and implementable_set.implementable:
            # (39) is out of reach: keep 95 % of the best (39) ratio and take as much integral action as the
            # limits then allow (the first stage alone drives α to its lower limit, which no arm can use).
            eq39 = implementable_set.certificate.conditions["eq39"]
            second = best_of("implementable", 1.0, relax_39=True, ratio_floor=0.95 * eq39.rhs / eq39.lhs)
            if second is not None and second.implementable:
                implementable_set = second
    if implementable_set is not None and not implementable_set.implementable:
        implementable_set = None
    if implementable_set is None:
        closest = "no set satisfies the effort and sampled-data limits"
    elif implementable_set.certificate.gap is not None:
        closest = (
            "the implementable set closest to certification falls short by a factor "
            f"{implementable_set.certificate.gap:.3g} (required over available γ)"
        )
    else:
        eq39 = implementable_set.certificate.conditions["eq39"]
        closest = (
            "even condition (39) cannot hold within the limits (SDP bound on λ3: "
            f"{decay['lambda3_max']:.3g}); the implementable set closest to certification reaches "
            f"λmin(K) k_p/(k_J^2/4) = {eq39.rhs / eq39.lhs:.3g} of the 1 that (39) needs, so the γ gap is infinite"
        )
    if certified_set is None or not certified_set.certified:
        certified_text = "no certified set was found"
    else:
        certified_text = (
            f"the cheapest certified set needs γ = {certified_set.certificate.gamma_available:.3g} N m s/rad and is "
            "not implementable"
        )
    statement = f"No gain set is both certified and implementable within the limits: {certified_text}; {closest}. " + (
        "The recommended set is that implementable set; it is NOT certified, which does not make it unstable."
        if implementable_set is not None
        else "There is no recommended set."
    )
    return SynthesisResult(implementable_set, certified_set, implementable_set, False, limits, sdp, options, statement)


def format_synthesis(result: SynthesisResult) -> str:
    """Plain-text summary: the chosen gains, verdicts, per-joint sampled-data margins and effort use."""
    lines = [result.statement, ""]
    for label, item in (("recommended", result.recommended), ("certified, not implementable", result.certified)):
        if item is None:
            continue
        g, c = item.gains, item.certificate
        Kp, Ki = g.joint_gains(g.Kp.size if g.Kp is not None else 0)
        lines += [
            f"{label}: {'CERTIFIED' if item.certified else 'NOT CERTIFIED'},"
            f" {'implementable' if item.implementable else 'NOT implementable'}",
            f"  K [1/s]          = {np.array2string(np.diag(g.K), precision=4)}",
            f"  Kp [N m s/rad]   = {np.array2string(Kp, precision=4)}",
            f"  Ki [N m/rad]     = {np.array2string(Ki, precision=4)}",
            f"  {c.verdict}",
        ]
        if c.gap is not None:
            lines.append(f"  gap min γ_req / γ_min = {c.gap:.4g}")
        if item.sampled_data.inner is not None:
            lines.append(
                f"  sampled data (PI at {item.sampled_data.inner_period_s:g} s,"
                f" RMRC at {item.sampled_data.controller_period_s:g} s):"
            )
            for record in item.sampled_data.inner:
                low, high = record["at_M_max"], record["at_M_min"]
                lines.append(
                    f"    joint {record['joint']}: {'ok ' if record['ok'] else 'NO '}"
                    f" |pole| {high['spectral_radius']:.3f},"
                    f" PM {_deg(low['phase_margin_deg'])}..{_deg(high['phase_margin_deg'])},"
                    f" effort use {item.effort_use[record['joint'] - 1]:.3g}"
                )
        outer_ok = all(r["ok"] for r in item.sampled_data.outer)
        lines.append(f"    RMRC loops: {'ok' if outer_ok else 'NO'}")
        lines.append("")
    return "\n".join(lines)


def _deg(value: float | None) -> str:
    return "inf" if value is None else f"{value:.0f}°"


def candidate_sets(result: SynthesisResult) -> Sequence[SynthesizedSet]:
    """The distinct sets of a result, recommended first."""
    out: list[SynthesizedSet] = []
    for item in (result.recommended, result.certified, result.implementable):
        if item is not None and all(item is not other for other in out):
            out.append(item)
    return out
