"""Certifying a gain set: the options, the verdict with its assumptions, and the three input files.

**Inner-loop architectures** (the gain set's ``inner_loop.architecture``, docs/theory.md §16, A4):

* ``pi``, the chapter's: Proposition 1 as the chapter states it.
* ``pi+gravity``: τ = ĝ(q) + K_p ṽ + K_i ξ. With the nominal model exact (ĝ ≡ g, the arm the bounds describe)
  the closed loop is the chapter's with g replaced by g − ĝ ≡ 0: Proposition 1 holds with k_g = 0 (Eq. (12)),
  whose only use is the constant term ς0 of the disturbance bound (Eq. (26), docs/theory.md D14). On a
  perturbed arm the residual g − ĝ is not bounded here: that case is not covered, and the assumptions say so.
* ``scheduled``: the PI's gains diag(M̂(q)) ω vary with q, which the chapter's proof (constant K_p, K_i) does not
  allow: the certificate is "not covered by Proposition 1" (:attr:`.Certificate.covered` False), with no bound.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import optimize

from ...architecture import DESCRIPTIONS
from ...bounds import ModelBounds
from ...errors import InputError, RobotModelError
from ...gains import GainSet
from ...robot import Robot
from ...task import Task
from .analysis import Analysis, analyse
from .certificate import Certificate
from .conditions import Condition, finite_or_none
from .constants import ModelConstants, TaskConstants, task_constants
from .settings import MODES, AnalysisSettings, Mode
from .split import Split, SplitOutcome, evaluate_split, search_split
from .task_terms import TaskTerms
from .theta import ThetaPoint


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
        settings: Override the mode's :class:`AnalysisSettings` (for reproducing docs/theory.md tables).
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


def _assumptions(
    settings: AnalysisSettings, task: TaskConstants, gains: GainSet, domain: Mapping[str, Any] | None,
    sampled: Mapping[str, Any] | None, point: ThetaPoint | None, analysis: Analysis | None,
) -> tuple[str, ...]:  # fmt: skip
    lines = []
    if domain is not None:
        lines.append(
            f"q(t) stays in D_q for all t: the {domain.get('box_source', 'joint-limit')} box with "
            f"sigma_min(J) >= {domain['s_min']:g} and |cos beta| >= {domain['c_min']:g}; the analysis does "
            "not ensure this (docs/theory.md §7)."
        )
    else:
        lines.append("q(t) stays in the domain over which the model constants hold (docs/theory.md §7).")
    lines.append(
        f"Continuous time: the implementation samples the RMRC at {gains.controller_period_s:g} s and the PI at "
        f"{gains.inner_period_s:g} s; sampled-data effects are not covered (docs/theory.md §8.3)."
    )
    lines.append(
        "No friction, no torque saturation, no integrator wind-up; rigid links and joints (no harmonic-drive "
        "compliance); exact measurement of q and q̇."
    )
    if sampled is not None:
        lines.append(
            f"The model constants are sampled bounds ({sampled['samples']} configurations, seed {sampled['seed']}, "
            "refined locally, with safety factors): estimates, not proofs (docs/theory.md W4)."
        )
    if task.nominal_initial_error > 0:
        lines.append(
            f"Initial error |z(t0)| <= r0 = {task.r0:.4g} (semi-global result, docs/theory.md §5.5): the task's bound"
            f" on the deviation from the start state plus |z(t0)| = {task.nominal_initial_error:.4g} at rest on h(q0),"
            " where the null-space term already asks for a joint velocity."
        )
    else:
        lines.append(f"Initial error |z(t0)| <= r0 = {task.r0:g} (semi-global result, docs/theory.md §5.5).")
    if gains.null_space_gain > 0:
        if settings.null_space and task.has_null_space:
            lines.append(
                f"The null-space term (λ = {gains.null_space_gain:g}) is covered by extension E1 (docs/theory.md §6.5)."
            )
        else:
            lines.append(
                f"The null-space term (λ = {gains.null_space_gain:g}) used by the controller is NOT covered: "
                "the chapter's Proposition 1 excludes it (docs/theory.md E17)."
            )
    if settings.variant == "A" and analysis is not None and point is not None:
        premise = variant_a_premise(settings, analysis, point, domain)
        if premise is None:
            lines.append(
                "Variant A treats |dJ†/dt| <= k_dJp as a constant, valid only for |q̇| <= V̄; without the bounds' "
                "domain V̄ is not known, so this premise is NOT checked (docs/theory.md W1)."
            )
        else:
            verdict = "holds" if premise.holds else "FAILS, so nothing is certified"
            lines.append(
                f"Variant A treats |dJ†/dt| <= k_dJp as a constant, valid for |q̇| <= V̄ = {premise.rhs:.4g} rad/s; "
                f"its premise a_N + (b+1) σ = {premise.lhs:.4g} <= V̄ (a required condition) {verdict} "
                "(docs/theory.md W1)."
            )
    if gains.architecture == "pi+gravity":
        lines.append(PI_GRAVITY_ASSUMPTION)
    lines.append("|z| mixes m, rad and rad/s (SI); σ and the ultimate bound depend on that choice (docs/theory.md W9).")
    return tuple(lines)


#: What Proposition 1 assumes of the ``pi+gravity`` law (module docstring, docs/theory.md A4).
PI_GRAVITY_ASSUMPTION = (
    "Inner loop pi+gravity (tau = g^(q) + Kp v~ + Ki xi): the controller's nominal model is exact (g^ = g, the model "
    "the bounds describe) and is evaluated at the measured q at every instant, so the closed loop is the chapter's "
    "with g replaced by g - g^ = 0 and k_g = 0 in the disturbance bound's ς0 (Eqs. (12), (26)); on a perturbed arm "
    "the residual g - g^ is not bounded here: not covered (docs/theory.md §16, A4)."
)
#: Why Proposition 1 does not cover the ``scheduled`` law (module docstring, docs/theory.md A4).
SCHEDULED_NOT_COVERED = (
    "the scheduled law's PI gains diag(M^(q)) w and diag(M^(q)) w a vary with q, and the chapter's proof of "
    "Proposition 1 assumes constant K_p and K_i (Eqs. (14), (27))"
)


def variant_a_premise(
    settings: AnalysisSettings, analysis: Analysis, point: ThetaPoint, domain: Mapping[str, Any] | None
) -> Condition | None:
    """The premise of ς variant A: ``a_N + (b+1) σ <= V̄`` (docs/theory.md §6.3, W1).

    Variant A's k_dJp bounds ‖dJ†/dt‖ only for ‖q̇‖ <= V̄ (the domain's joint-speed bound), and on the ball
    ‖z‖ <= σ the joint speed is bounded by a_N + (b+1) σ (I2). When that exceeds V̄, k_dJp, hence ς, hence
    every conclusion, is unfounded: the condition is required. None for variant B, or when V̄ is not known
    (bare model constants, no domain).
    """
    if settings.variant != "A" or domain is None:
        return None
    speed = float(domain["joint_speed_bound_rad_s"])
    needed = analysis.terms["a_N"] + (analysis.terms["b"] + 1) * point.sigma
    return Condition.compare(
        "variant_a_speed", "W1",
        "premise of ς variant A: the joint-speed bound a_N + (b+1) σ on the ball ‖z‖ <= σ is within V̄ [rad/s]",
        needed, speed, strict=False,
    )  # fmt: skip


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
    """Assess a gain set with Proposition 1 (docs/theory.md §10).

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
    architecture = gains.architecture if gains.location == "controller" else "pi"  # the drives' PI has no model
    domain = None if isinstance(bounds, ModelConstants) else bounds.domain.describe()
    sampled = None if isinstance(bounds, ModelConstants) else {"samples": bounds.samples, "seed": bounds.seed}
    n = int(task.start_configuration_rad.size)
    if robot is None and isinstance(bounds, ModelBounds):
        robot = robot_of_bounds(bounds)
    task_c = task_constants(task, gains, robot)
    provenance: dict[str, Any] = {"task": task.describe(), "gains_source": gains.source, "gains_robot": gains.robot}
    if not isinstance(bounds, ModelConstants):
        provenance["bounds_model_hash"] = bounds.model_hash
        provenance["robot"] = bounds.robot.get("name")
    provenance["inner_loop"] = {"architecture": architecture, "law": DESCRIPTIONS.get(architecture, architecture)}

    if architecture == "scheduled":  # module docstring: outside Proposition 1, no bound
        return Certificate(
            certified=False, assessable=False, mode=options.mode, settings=settings, gains_name=gains.name,
            analysis=None, point=None, optimum=None, gamma_available=None, reaching=None, conditions={},
            split_search={}, constants=constants, task=task_c,
            assumptions=_assumptions(settings, task_c, gains, domain, sampled, None, None),
            cannot_assess=_cannot_assess(gains),
            requirement=None, provenance=provenance, architecture=architecture, covered=False,
            not_covered=SCHEDULED_NOT_COVERED,
        )  # fmt: skip
    if architecture == "pi+gravity":  # the nominal model exact: g − ĝ ≡ 0, so k_g = 0 (module docstring)
        provenance["inner_loop"]["k_g_used_Nm"] = 0.0
        provenance["inner_loop"]["k_g_of_the_bounds_Nm"] = constants.k_g
        constants = dataclasses.replace(constants, k_g=0.0)

    if not gains.inner_gains_known:
        requirement = drive_requirement(constants, task_c, gains.K, settings, n)
        return Certificate(
            certified=False, assessable=False, mode=options.mode, settings=settings, gains_name=gains.name,
            analysis=None, point=None, optimum=None, gamma_available=None, reaching=None, conditions={},
            split_search={}, constants=constants, task=task_c,
            assumptions=_assumptions(settings, task_c, gains, domain, sampled, None, None),
            cannot_assess=_cannot_assess(gains), requirement=requirement, provenance=provenance,
            architecture=architecture,
        )  # fmt: skip

    Kp, Ki = gains.joint_gains(n)
    try:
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
    except InputError:
        raise
    except (ArithmeticError, ValueError, RuntimeError) as exc:  # overflow, and scipy's root finders on inf or NaN
        magnitudes = {"K": float(np.abs(gains.K).max()), "K_p": float(Kp.max()), "K_i": float(Ki.max())}
        raise InputError(
            f"{gains.source or gains.name}: gains",
            ", ".join(f"max {k} = {v:.3g}" for k, v in magnitudes.items()),
            "gains and model constants whose products stay within floating-point range (the certificate's"
            f" arithmetic failed: {type(exc).__name__}: {exc})",
        ) from exc

    def premise_holds(o: SplitOutcome) -> bool:
        if o.point is None:
            return True
        premise = variant_a_premise(settings, o.analysis, o.point, domain)
        return premise is None or premise.holds

    if best.certified and not premise_holds(best):  # another strategy's split may keep variant A's premise
        keeping = [o for o in per_strategy.values() if o.certified and premise_holds(o)]
        best = min(keeping, key=lambda o: o.rank) if keeping else best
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
        premise = variant_a_premise(settings, analysis, point, domain)
        if premise is not None:
            conditions[premise.name] = premise
    certified = bool(best.certified and all(c.holds for c in conditions.values() if c.required))
    reaching = None
    task_terms = None
    if point is not None:
        reaching = analysis.reaching_time(point, task_c.r0, options.reaching_factor)
        coordinates = robot.task_coordinates if robot is not None else tuple(_coordinates_of(bounds))
        task_terms = TaskTerms.of(
            point.sigma, point.ultimate_bound, reaching["reaching_time_s"], robot, tuple(coordinates)
        )

    search = {
        name: {
            "parameter": o.analysis.split.parameter,
            "certified": o.certified and premise_holds(o),
            "gamma_ratio": finite_or_none(o.ratio),
            "ultimate_bound": None if o.point is None or not o.certified else o.point.ultimate_bound,
            "variant_a_premise_holds": premise_holds(o) if settings.variant == "A" and domain is not None else None,
        }
        for name, o in per_strategy.items()
    }
    return Certificate(
        certified=certified, assessable=True, mode=options.mode, settings=settings, gains_name=gains.name,
        analysis=analysis, point=point, optimum=optimum, gamma_available=gamma_available, reaching=reaching,
        conditions=conditions, split_search=search, constants=constants, task=task_c,
        assumptions=_assumptions(settings, task_c, gains, domain, sampled, point, analysis),
        cannot_assess=_cannot_assess(gains), requirement=None, provenance=provenance, task_terms=task_terms,
        architecture=architecture,
    )  # fmt: skip


def _coordinates_of(bounds: ModelBounds | ModelConstants) -> list[str]:
    """The task coordinates recorded in a bounds file (none for bare constants)."""
    return [] if isinstance(bounds, ModelConstants) else [str(c) for c in bounds.robot.get("task_coordinates", [])]


def robot_of_bounds(bounds: ModelBounds) -> Robot | None:
    """The robot a bounds file was computed for, from its recorded files (None if they are gone or changed)."""
    from ...robot import load_robot

    spec = bounds.robot.get("sidecar") or bounds.robot.get("urdf")
    if not spec:
        return None
    try:
        robot = load_robot(str(spec), tip_frame=str(bounds.robot.get("tip_frame") or "") or None)
    except (InputError, OSError):
        return None
    return robot if robot.model_hash == bounds.model_hash else None


def check_same_robot(
    bounds: ModelBounds, robot_spec: str, field_name: str, relative_to: str = "", fits: Sequence[str] = ()
) -> Robot | None:
    """Raise :class:`InputError` if ``robot_spec`` (a name or path) is not the robot of ``bounds``.

    A task or gain file that lists the bounds' robot among the models it fits (``fits``, its ``robots``
    key) is accepted for it: one kinematic chain, other inertial parameters.

    Returns:
        The robot of the bounds when ``fits`` names it, else the robot loaded from ``robot_spec`` (None
        when no robot is named).
    """
    from pathlib import Path

    from ...robot import load_robot

    name = str(bounds.robot.get("name") or "")
    if name and name in fits:
        return robot_of_bounds(bounds)
    if not robot_spec:
        return None
    if fits and name and "/" not in robot_spec and not robot_spec.endswith((".urdf", ".yaml")):
        raise InputError(f"{field_name}: robots", list(fits), f"a file written for robot '{name}' (the bounds' robot)")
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
    from ...gains import load_gains
    from ...task import load_task

    bounds = ModelBounds.load(bounds_path)
    gains = load_gains(gains_path)
    task = load_task(task_path)
    robot = check_same_robot(bounds, task.robot, "the task", task.source, task.fits)
    robot = check_same_robot(bounds, gains.robot, "the gains", gains.source, gains.fits) or robot
    n, m = int(bounds.robot["n_joints"]), len(bounds.robot["task_coordinates"])
    gains.check_dimensions(n, m)
    if robot is not None:  # the task's path on this arm: inside the limits, away from singularities
        from ...taskfit import check_fits

        check_fits(robot, task, gains, s_min=bounds.domain.s_min, c_min=bounds.domain.c_min, check_names_too=False)
    if task.start_configuration_rad.size != n:
        raise InputError(f"{task.source}: start_configuration_deg", task.start_configuration_rad.size, f"{n} angles")
    task.displacement_vector(tuple(bounds.robot["task_coordinates"]))
    return certify(bounds, task, gains, options, robot)
