"""Tracking-driven gain synthesis (``tune --objective tracking``, the default): the best tracking of the task
among the gain sets that the frozen-configuration certificate accepts, on the nominal and perturbed arms.

**What is searched.** Few, physical parameters:

* Case A (torque mode, PI in the controller): the inner loop's bandwidths ω_arm (joints 1–4) and ω_wrist
  (the others) [rad/s], with ``K_p,j = ω M_ref,j`` where ``M_ref,j`` is the geometric mean of the sampled range
  of M_jj(q) (the bounds file); the integral ratio α [1/s] with ``K_i = α K_p``; the outer gains K_pos and K_ori
  [1/s] on the position and orientation coordinates;
* Case B (velocity mode, the drives' own PI as given): K_pos and K_ori.

**Objective.** The simulated tracking of the whole task (by default the compiled twin of the loop, with the
emulated cabinet; the chapter's Table 3 measure): ``RMS(p̃) + w RMS(φ̃)`` with ``w`` [m/rad] (default 0.1 m/rad:
an orientation error weighs as the position error it makes 10 cm from the flange).

**Constraints** (a candidate that fails one is not simulated, and scores a penalty that says how far it is):

* the frozen-configuration certificate's spectral radius below 1 at check configurations along the task's
  path and across the domain, on the nominal arm and on the perturbed ones (all link masses and inertias
  ×0.8 and ×1.2, and a 2 kg payload at the flange);
* the required loop-at-a-time gain and phase margins at every breaking point, at every check configuration of
  the nominal arm and at the configurations the full verifications added for each arm (the exact margins of
  :mod:`~pa10_tuning.certificates.linear.margins`, from the arms' cached frozen plants);
* the simulated run a success: no torque at a drive's limit in more than 1 % of frames, no speed beyond its
  limit, no limit cycle.

**Optimiser.** Nelder–Mead (scipy) on the logarithms of the parameters. Why: the constraints are spectral
radii and margins of lifted multirate loops, maxima over configurations and channels: nonsmooth, with kinks
where the worst configuration or eigenvalue changes, and the objective comes out of a simulation with count
quantisation and saturation, not a formula. casadi/Ipopt would need smooth surrogates of both and their
derivatives; a derivative-free simplex needs neither and, with two to five parameters, converges in a few
dozen evaluations (``bench/bench_tune.py`` measures it against a random search scored by the same checks).

**Constraint generation on the complete certificate.** The simplex's check configurations are few (they are
evaluated for every candidate); the certificate samples hundreds. So the best candidate is then verified in
full (:func:`~pa10_tuning.certificates.linear.verify_arms`: the same configurations on the nominal arm and
the three perturbed ones, ρ, the margins of every breaking point and the disk margins at every one of them):
every configuration where it is unstable or short of its margins joins that arm's checks, margins included,
the other candidates are re-judged there (their simulations stand), and the simplex searches again from the
best that still passes, for up to ``refinement_rounds`` rounds. A candidate that passes every arm's screen
gets the Lyapunov function (the ones found before first, the semidefinite program only if they fail); the
first certified on all four is recommended. The README gives the measured outcome on the PA10's default task.

**Evidence.** The recommended set's tightest loops (arm, breaking point, joint, gain and phase margins) and
the same set with every loop 25 % faster, simulated and checked (:func:`why_not_better`): what it would gain
and which constraint it breaks. Every evaluated candidate that met the constraints, with its uniform gain
margin in K along the task, forms the trade-off (the Pareto front of RMS(p̃) against the margin), with the
chapter's set of the same case on it.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from .bounds import ModelBounds
from .certificates import linear
from .emulator import DriveSettings
from .errors import InputError
from .gains import GainSet, check_pi_period, load_gains
from .model import ArmModel
from .robot import Robot
from .sampled_data import MarginRequirement
from .simulation import DEFAULT_ENGINE, SimulationOptions, simulate
from .task import Task
from .uncertainty import Perturbation

Case = Literal["A", "B"]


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
        refinement_rounds: Constraint-generation rounds: the configurations where the full verification finds
            the best candidate short of its margins join the constraints, and the simplex searches again.
        refinement_evaluations: Candidates of each of those searches (default: a third of ``evaluations``, at
            least 5); see :attr:`refinement_budget`.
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
    refinement_rounds: int = 4
    refinement_evaluations: int | None = None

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

    def __post_init__(self) -> None:
        if self.case not in ("A", "B"):
            raise InputError("case", self.case, "A (torque mode) or B (velocity mode)")
        if not (math.isfinite(self.orientation_weight_m) and self.orientation_weight_m >= 0):
            raise InputError("orientation_weight_m", self.orientation_weight_m, "a weight >= 0 [m/rad]")
        if isinstance(self.evaluations, bool) or not isinstance(self.evaluations, int) or self.evaluations < 5:
            raise InputError("evaluations", self.evaluations, "a whole number >= 5")
        for name in ("refinement_rounds", "refinement_evaluations", "final_candidates", "verify_configurations",
                     "verify_path_configurations"):  # fmt: skip
            value = getattr(self, name)
            if value is None and name in ("refinement_evaluations", "verify_path_configurations"):
                continue
            least = 1 if name == "final_candidates" else 0
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise InputError(name, value, f"a whole number >= {least}")
        if not (math.isfinite(self.null_space_gain) and self.null_space_gain >= 0):
            raise InputError("null_space_gain", self.null_space_gain, "a number >= 0")
        tick = DriveSettings().velocity_period_s  # the cabinet exchanges frames on drive ticks
        for name in ("controller_period_s", "inner_period_s"):
            period = getattr(self, name)
            if period is None:
                continue
            if isinstance(period, bool) or not isinstance(period, int | float) or not math.isfinite(period):
                raise InputError(name, period, "a positive period [s]")
            ticks = round(period / tick)
            if ticks < 1 or abs(ticks * tick - period) > 1e-9 * max(1.0, period):
                raise InputError(name, period, f"a positive whole number of the drives' {tick:g} s ticks [s]")
        if self.inner_period_s is not None:
            check_pi_period(self.controller_period_s, self.inner_period_s, "inner_period_s")


@dataclass(frozen=True, eq=False)
class Candidate:
    """One evaluated gain set."""

    parameters: dict[str, float]
    gains: GainSet
    feasible: bool
    violation: float
    objective: float
    rms_position_mm: float | None = None
    rms_orientation_rad: float | None = None
    spectral_radius: float | None = None
    reason: str = ""
    summary: dict[str, Any] = field(default_factory=dict)
    uniform_K_gain_margin: float | None = None

    def describe(self) -> dict[str, Any]:
        return {
            "parameters": self.parameters,
            "feasible": self.feasible,
            "violation": self.violation,
            "objective": self.objective,
            "rms_position_mm": self.rms_position_mm,
            "rms_orientation_rad": self.rms_orientation_rad,
            "spectral_radius": self.spectral_radius,
            "uniform_K_gain_margin": self.uniform_K_gain_margin,
            "reason": self.reason,
            "K_per_s": np.diag(self.gains.K).tolist(),
            "Kp": None if self.gains.Kp is None else np.asarray(self.gains.Kp).tolist(),
            "Ki": None if self.gains.Ki is None else np.asarray(self.gains.Ki).tolist(),
        }


@dataclass(frozen=True, eq=False)
class TrackingResult:
    """The recommended set, the evidence behind it and the trade-off.

    Attributes:
        verdicts: The recommended set's full verification on every arm (nominal first), None when nothing is
            recommended.
    """

    case: str
    recommended: Candidate | None
    verdicts: linear.ArmVerdicts | None
    candidates: tuple[Candidate, ...]
    pareto: tuple[Candidate, ...]
    chapter: Candidate | None
    options: TrackingOptions
    statement: str
    wall_time_s: float
    evaluations: int
    limits: tuple[str, ...] = ()
    refinement: tuple[dict[str, Any], ...] = ()
    limiting: dict[str, Any] = field(default_factory=dict)
    added_configurations: dict[str, list[list[float]]] = field(default_factory=dict)

    @property
    def certified(self) -> bool:
        """The recommended set is certified by the frozen-configuration certificate on every arm."""
        return self.recommended is not None and self.verdicts is not None and self.verdicts.certified

    @property
    def certificate(self) -> linear.LinearCertificate | None:
        """The nominal arm's certificate."""
        return None if self.verdicts is None else self.verdicts.nominal

    @property
    def perturbed_certificates(self) -> dict[str, dict[str, Any]]:
        """The perturbed arms' verdicts in a few numbers."""
        if self.verdicts is None:
            return {}
        return {name: c.verdict() for name, c in self.verdicts.certificates.items() if name != "nominal"}

    def to_json(self) -> dict[str, Any]:
        from .fileio import jsonable

        certificate = self.certificate
        return jsonable(  # type: ignore[no-any-return]
            {
                "schema": "pa10_tuning.tracking_synthesis",
                "certified": self.certified,
                "certified_on_every_arm": self.certified,
                "schema_version": 2,
                "case": self.case,
                "statement": self.statement,
                "recommended": None if self.recommended is None else self.recommended.describe(),
                "recommended_gains": None if self.recommended is None else self.recommended.gains.to_dict(),
                "simulation": None if self.recommended is None else self.recommended.summary,
                "verify": None if certificate is None else certificate.to_json(),
                "perturbed": self.perturbed_certificates,
                "arms": None if self.verdicts is None else self.verdicts.to_json(),
                "pareto": [c.describe() for c in self.pareto],
                "chapter": None if self.chapter is None else self.chapter.describe(),
                "candidates": [c.describe() for c in self.candidates],
                "evaluations": self.evaluations,
                "wall_time_s": self.wall_time_s,
                "out_of_reach": list(self.limits),
                "refinement": list(self.refinement),
                "limiting": self.limiting,
                "added_configurations": self.added_configurations,
                "payload_kg": self.options.payload_kg,
                "options": {
                    "case": self.options.case,
                    "orientation_weight_m": self.options.orientation_weight_m,
                    "gain_margin": self.options.margins.gain_margin,
                    "phase_margin_deg": self.options.margins.phase_margin_deg,
                    "robust": self.options.robust,
                    "null_space_gain": self.options.null_space_gain,
                    "verify_configurations": self.options.verify_configurations,
                    "verify_path_configurations": self.options.verify_path_count,
                },
            }
        )


def perturbed_arms(robot: Robot, payload_kg: float = 2.0) -> dict[str, Robot]:
    """The arms the set must also be certified on: masses and inertias ×0.8 and ×1.2, a flange payload."""
    n = robot.n_joints
    zero, one = np.zeros(n), np.ones(n)

    def perturbation(scale: float, payload: float) -> Perturbation:
        return Perturbation(
            mass_scale=scale * one, com_offset_m=np.zeros((n, 3)), inertia_scale=scale * one,
            payload_mass_kg=payload, payload_com_m=np.array([0.0, 0.0, 0.05]),
            viscous_Nm_s_per_rad=robot.viscous_friction_Nm_s_per_rad, coulomb_Nm=robot.coulomb_friction_Nm,
            angle_quantum_rad=0.0, velocity_noise_rad_s=0.0, period_jitter_s=0.0, lost_frame_probability=0.0,
            start_offset_rad=zero,
        )  # fmt: skip

    arms = {
        "masses and inertias x0.8": perturbation(0.8, 0.0).apply(robot),
        "masses and inertias x1.2": perturbation(1.2, 0.0).apply(robot),
    }
    if payload_kg > 0:
        arms[f"{payload_kg:g} kg payload at the flange"] = perturbation(1.0, payload_kg).apply(robot)
    return arms


class Problem:
    """The tracking synthesis of one case, built once (check configurations, perturbed arms, templates) and
    evaluated per candidate: inspectable before it is solved."""

    def __init__(self, robot: Robot, bounds: ModelBounds, task: Task, options: TrackingOptions) -> None:
        self.robot, self.bounds, self.task, self.options = robot, bounds, task, options
        self.arm = ArmModel(robot)
        n = robot.n_joints
        low, high = bounds.joint_inertia_range()
        self.inertia_reference = np.sqrt(np.asarray(low) * np.asarray(high))
        self.position_rows = [i for i, c in enumerate(robot.task_coordinates) if c in ("x", "y", "z")]
        self.angle_rows = [i for i, c in enumerate(robot.task_coordinates) if c in ("alpha", "beta", "gamma")]
        template_name = "paper_case_a" if options.case == "A" else "paper_case_b"
        template = load_gains(template_name)
        inner = options.inner_period_s or options.controller_period_s
        self.template = dataclasses.replace(
            template, name=f"tracking_case_{options.case.lower()}", robot=robot.name, source="",
            description=f"Synthesized by pa10-tune (tracking objective, case {options.case}).",
            controller_period_s=options.controller_period_s, inner_period_s=inner,
            null_space_gain=options.null_space_gain if task.secondary is not None else 0.0, notes=(),
        )  # fmt: skip
        self.wrist = np.arange(n) >= min(4, n)
        self.check_options = linear.VerifyOptions(case=options.case, margins=options.margins, predict=False,
                                                  lyapunov=False)  # fmt: skip
        self.key = linear.PlantKey.of(self.check_options, self.template, task)
        path, _ = linear.task_path_configurations(robot, self.template, task, options.path_configurations, self.arm)
        domain = linear.domain_configurations(robot, bounds.domain, options.domain_configurations, options.seed,
                                              self.arm)  # fmt: skip
        self.configurations = np.vstack([path, domain])
        self.verify_set = linear.configuration_set(
            robot, self.template, task, bounds.domain, options.verify_configurations, options.verify_path_count,
            options.seed, self.arm,
        )  # fmt: skip
        self.arms = {"nominal": robot} | (perturbed_arms(robot, options.payload_kg) if options.robust else {})
        self.cache = linear.PlantCache()  # frozen plants of every arm, shared by candidates, rounds and checks
        self.hints = linear.LyapunovHints()  # Lyapunov matrices found, tried before any program
        self.added: dict[str, list[np.ndarray]] = {name: [] for name in self.arms}
        self.history: list[Candidate] = []

    # --- parameters -> gains ---------------------------------------------------------------------------------

    @property
    def names(self) -> tuple[str, ...]:
        if self.options.case == "A":
            return ("omega_arm_rad_s", "omega_wrist_rad_s", "alpha_per_s", "K_position_per_s", "K_orientation_per_s")
        return ("K_position_per_s", "K_orientation_per_s")

    def point(self, candidate: Candidate) -> np.ndarray:
        """A candidate's parameters as the simplex's coordinates (logarithms)."""
        return np.log([candidate.parameters[name] for name in self.names])

    def start(self) -> np.ndarray:
        """The simplex's first vertex (logarithms): moderate bandwidths, the chapter's K scaled down for Case B."""
        if self.options.case == "A":
            return np.log([20.0, 32.0, 12.0, 2.84, 2.84])
        return np.log([15.0, 20.0])

    def gains(self, x: np.ndarray) -> GainSet:
        values = dict(zip(self.names, np.exp(x).tolist(), strict=True))
        m = self.robot.task_dim
        K = np.zeros((m, m))
        for i in range(m):
            K[i, i] = values["K_position_per_s"] if i in self.position_rows else values["K_orientation_per_s"]
        if self.options.case == "B":
            return dataclasses.replace(self.template, K=K)
        omega = np.where(self.wrist, values["omega_wrist_rad_s"], values["omega_arm_rad_s"])
        Kp = omega * self.inertia_reference
        return dataclasses.replace(self.template, K=K, Kp=Kp, Ki=values["alpha_per_s"] * Kp)

    # --- constraints and objective ------------------------------------------------------------------------------

    def constraints(
        self, gains: GainSet, only: Mapping[str, Sequence[np.ndarray]] | None = None
    ) -> tuple[float, float, str]:
        """``(violation, worst spectral radius, reason)``: 0 violation when every check passes. The spectral
        radius is checked at every check configuration of every arm; the margins at every check configuration
        of the nominal arm, and on each arm at the configurations the full verification added for it
        (:meth:`add_configurations`). ``only``: check just these configurations per arm, margins included."""
        worst, violation = 0.0, 0.0
        reasons: list[str] = []
        for name, arm in self.arms.items():
            if only is not None:
                qs = [np.asarray(q, dtype=float) for q in only.get(name, ())]
                with_margins = np.ones(len(qs), dtype=bool)
            else:
                qs = list(self.configurations) + self.added[name]
                with_margins = np.array([name == "nominal"] * len(self.configurations) + [True] * len(self.added[name]))
            if not qs:
                continue
            plants = self.cache.plants(arm, np.array(qs), self.key)
            loops = linear.close_many(plants, gains)
            eigen = linear.LoopEigen.of(np.array([loop.A for loop in loops]))
            radii = eigen.spectral_radius
            worst = max(worst, float(radii.max()))
            unstable = radii >= 1.0
            if unstable.any():  # instability weighs more than any shortfall of margins
                violation += float(np.sum(10.0 + 100.0 * (radii[unstable] - 1.0)))
                reasons.append(f"unstable on the {name} arm (ρ = {radii.max():.4g})")
            rows = np.nonzero(with_margins & ~unstable)[0]
            if rows.size:
                shared = linear.LoopEigen(eigen.values[rows], eigen.vectors[rows])
                margin = self.margin_violation([loops[i] for i in rows], [plants[i] for i in rows], shared)
                if margin > 0:
                    reasons.append(f"margins below the requirement on the {name} arm")
                violation += margin
        return violation, worst, "; ".join(reasons)

    def add_configurations(self, found: Mapping[str, Sequence[np.ndarray]]) -> int:
        """Constraint generation: configurations where the full verification found a candidate short of its
        margins (or unstable) join that arm's checks, margins included. Returns how many were new."""
        count = 0
        for name, configurations in found.items():
            for q in configurations:
                q = np.asarray(q, dtype=float)
                if not any(np.allclose(q, known, atol=1e-9) for known in self.added[name]):
                    self.added[name].append(q)
                    count += 1
        return count

    def recheck(self, found: Mapping[str, Sequence[np.ndarray]]) -> int:
        """Re-judge the feasible candidates of the history at newly added configurations (their simulations
        stand); returns how many stay feasible."""
        kept = 0
        for index, c in enumerate(self.history):
            if not c.feasible:
                continue
            violation, radius, reason = self.constraints(c.gains, only=found)
            if violation > 0:
                self.history[index] = dataclasses.replace(
                    c, feasible=False, violation=violation, objective=1.0 + 100.0 * violation, reason=reason,
                    spectral_radius=max(radius, c.spectral_radius or 0.0),
                )  # fmt: skip
            else:
                kept += 1
        return kept

    def least_violating(self, count: int = 8) -> Candidate:
        """The candidate closest to meeting the current constraints: the ``count`` with the smallest recorded
        violation are re-judged at every check configuration (a violation recorded before configurations were
        added understates it), their records updated."""
        order = sorted(range(len(self.history)), key=lambda i: self.history[i].violation)[:count]
        for index in order:
            c = self.history[index]
            if c.feasible:
                continue
            violation, radius, reason = self.constraints(c.gains)
            if c.summary:  # it was simulated, and the run failed: it stays that far from passing
                violation += 1e-3
            self.history[index] = dataclasses.replace(
                c, violation=violation, objective=1.0 + 100.0 * violation if not c.summary else c.objective,
                reason=reason or c.reason, spectral_radius=radius,
            )  # fmt: skip
        return min((self.history[i] for i in order), key=lambda c: c.violation)

    def margin_violation(
        self, loops: Sequence[linear.FrozenLoop], plants: Sequence[linear.FrozenPlant],
        eigen: linear.LoopEigen | None = None,
    ) -> float:  # fmt: skip
        """How far the loops' smallest gain and phase margins (every breaking point, exact, loop at a time) fall
        short of the requirement: the sum over configurations and breaking points of the relative shortfalls
        (``eigen``: the loops' eigenvalues and eigenvectors, when already computed)."""
        requirement = self.options.margins
        total = 0.0
        for name in loops[0].breaking_points:
            if name == "drive torque":  # depends on the drives and the arm only: computed once per plant
                margins = linear.fixed_margins(self.cache, list(plants), name)
            else:
                shared = eigen if loops[0].breaking_points[name].A is loops[0].A else None
                margins = linear.loop_margins([loop.breaking_points[name] for loop in loops], disk=False,
                                              confirm=False, eigen=shared)  # fmt: skip
            gain = np.maximum(0.0, requirement.gain_margin / np.maximum(margins.smallest_gain, 1e-9) - 1.0)
            phase = np.maximum(0.0, 1.0 - margins.smallest_phase / requirement.phase_margin_deg)
            short = (gain > 0) | (phase > 0)
            total += float(np.sum(gain + phase) + 1e-6 * np.sum(short))
        return total

    def evaluate(self, x: np.ndarray) -> Candidate:
        """Score a point of the search (:meth:`score`) and keep it in the history."""
        candidate = self.score(x)
        self.history.append(candidate)
        return candidate

    def score(self, x: np.ndarray) -> Candidate:
        """The constraints, then (when they hold) the simulated tracking, of the gains at ``x`` (logarithms)."""
        gains = self.gains(x)
        parameters = dict(zip(self.names, np.exp(x).tolist(), strict=True))
        violation, radius, reason = self.constraints(gains)
        if violation > 0:
            candidate = Candidate(parameters, gains, False, violation, 1.0 + 100.0 * violation, spectral_radius=radius,
                                  reason=reason)  # fmt: skip
        else:
            run_options = SimulationOptions(case=self.options.case, engine=self.options.engine)
            summary = dict(simulate(self.robot, gains, self.task, run_options).summary)
            rms_p = summary["rms_position_error_m"]
            rms_phi = summary["rms_orientation_error_rad"] if self.angle_rows else 0.0
            score = rms_p + self.options.orientation_weight_m * (rms_phi if math.isfinite(rms_phi) else 0.0)
            ok = bool(summary["success"])
            reason = "" if ok else ("; ".join(summary["flags"]) or summary["ended"])
            candidate = Candidate(
                parameters, gains, ok, 0.0 if ok else 1e-3, score if ok else 0.5 + score, 1e3 * rms_p, rms_phi,
                radius, reason, {k: v for k, v in summary.items() if k not in ("chapter_table_3", "inputs")},
            )  # fmt: skip
        return candidate

    def uniform_margin(self, gains: GainSet) -> float:
        """The uniform gain margin in K along the task (two of its path check configurations, nominal arm)."""
        path = self.configurations[: self.options.path_configurations]
        plants = self.cache.plants(self.robot, path[:: max(1, len(path) // 2)], self.key)
        return linear.uniform_gain_margin([p.close(gains) for p in plants])[0]


def pareto_front(candidates: Sequence[Candidate]) -> list[Candidate]:
    """The feasible candidates that no other beats in both RMS(p̃) (lower) and uniform gain margin (higher)."""
    points = [c for c in candidates if c.feasible and c.uniform_K_gain_margin is not None and c.rms_position_mm]
    front: list[Candidate] = []
    for c in points:
        if any(o.rms_position_mm == c.rms_position_mm and o.uniform_K_gain_margin == c.uniform_K_gain_margin
               for o in front):  # fmt: skip
            continue  # the simplex evaluated the same point twice
        dominated = any(
            o.rms_position_mm <= c.rms_position_mm  # type: ignore[operator]
            and o.uniform_K_gain_margin >= c.uniform_K_gain_margin  # type: ignore[operator]
            and (o.rms_position_mm < c.rms_position_mm or o.uniform_K_gain_margin > c.uniform_K_gain_margin)  # type: ignore[operator]
            for o in points
        )
        if not dominated:
            front.append(c)
    return sorted(front, key=lambda c: c.rms_position_mm or 0.0)


def synthesize_tracking(
    robot: Robot,
    bounds: ModelBounds,
    task: Task,
    options: TrackingOptions | None = None,
    progress: Callable[[str], None] | None = None,
) -> TrackingResult:
    """Choose the gains that track the task best under the frozen-configuration certificate (module docstring)."""
    from scipy.optimize import minimize

    options = options or TrackingOptions()
    if robot.n_joints != 7:
        raise InputError("robot", robot.name, "a 7-axis arm: tracking is scored on the emulated PA10 cabinet")
    started = time.perf_counter()
    limits: list[str] = []
    payloads = [options.payload_kg, options.payload_kg / 2, 0.0] if options.robust and options.payload_kg > 0 else [0.0]
    kept: _Outcome | None = None  # the outcome that stands, if no payload gives a certified set
    for payload in payloads:
        problem = Problem(robot, bounds, task, dataclasses.replace(options, payload_kg=payload))
        _search(problem, minimize, problem.start(), 0.5, options.evaluations, xatol=0.02)
        if progress:
            progress(f"case {options.case}, payload {payload:g} kg: {len(problem.history)} candidates evaluated in "
                     f"{time.perf_counter() - started:.0f} s")  # fmt: skip
        if not any(c.feasible for c in problem.history):
            best = min(problem.history, key=lambda c: c.violation)
            limits.append(_limit_analysis(problem, best, payload))
            continue
        outcome = _refine_and_verify(problem, options, minimize, progress, started)
        if outcome.certified or outcome.screens_passed:
            # certified, or the margins hold on every arm (a lighter payload would not change that)
            kept = outcome
            break
        last = next((e for e in reversed(outcome.refinement) if e.get("short_on")), None)
        detail = "" if last is None else (
            f" (the last one verified, {last['rms_position_mm']:.3g} mm, fell short on the "
            + "; ".join(f"{arm} arm: {', '.join(reasons)}" for arm, reasons in last["short_on"].items()) + ")"
        )  # fmt: skip
        limits.append(
            f"Out of reach with a {payload:g} kg payload in case {options.case}: in {len(outcome.refinement)} rounds "
            f"of full verification on every arm no candidate kept its margins on all of them{detail}."
        )
        if kept is None or (outcome.recommended is not None and kept.recommended is None):
            kept = outcome
    if kept is None:  # no payload gave any feasible candidate: the last problem's history stands
        kept = _Outcome(problem, None, None, None, [])
    problem, recommended, refinement = kept.problem, kept.recommended, kept.refinement
    margins = {index: problem.uniform_margin(c.gains) for index, c in enumerate(problem.history) if c.feasible}
    candidates = [dataclasses.replace(c, uniform_K_gain_margin=margins.get(index))
                  for index, c in enumerate(problem.history)]  # fmt: skip
    if recommended is not None:
        margin = margins[kept.index] if kept.index in margins else problem.uniform_margin(recommended.gains)
        recommended = dataclasses.replace(recommended, uniform_K_gain_margin=margin)
    chapter = _chapter_point(problem)
    evidence = why_not_better(problem, recommended, kept.verdicts) if recommended is not None and kept.verdicts else {}
    front = pareto_front(candidates)
    statement = _statement(problem.options, recommended, kept.verdicts, chapter)
    if limits:
        statement = " ".join(limits) + " " + statement
    return TrackingResult(
        options.case, recommended, kept.verdicts if recommended is not None else None, tuple(candidates), tuple(front),
        chapter, problem.options, statement, time.perf_counter() - started, len(problem.history), tuple(limits),
        tuple(refinement), evidence, {name: [q.tolist() for q in qs] for name, qs in problem.added.items() if qs},
    )  # fmt: skip


def binding_margins(verdicts: linear.ArmVerdicts) -> list[dict[str, Any]]:
    """Which loop limits a gain set: per arm and breaking point, the smallest gain and phase margins its full
    verification found (at every configuration, loop at a time), and the joint (channel) where each is reached."""
    rows: list[dict[str, Any]] = []
    for name, certificate in verdicts.certificates.items():
        if not certificate.stable:
            rows.append({"arm": name, "unstable": True})
        for point in certificate.breaking_points:
            gain, phase = certificate.gain_extreme(point), certificate.phase_extreme(point)
            rows.append({"arm": name, "breaking_point": point, "gain_margin": gain.value,
                         "gain_margin_channel": gain.channel, "phase_margin_deg": phase.value,
                         "phase_margin_channel": phase.channel, "disk_margin": certificate.disk_extreme(point).value,
                         "configurations": certificate.configurations.count})  # fmt: skip
    return rows


def why_not_better(
    problem: Problem, best: Candidate, verdicts: linear.ArmVerdicts, factor: float = 1.25
) -> dict[str, Any]:
    """The evidence of what stops the recommended set from tracking better: its tightest margins (which loop,
    which arm, which joint) against the requirement, and the same set with every loop ``factor`` faster (the
    bandwidths and K; the integral ratio kept), simulated and checked: how much better it would track, and
    which constraint it breaks."""
    requirement = problem.options.margins
    rows = binding_margins(verdicts)
    stable = [r for r in rows if "breaking_point" in r]
    scaled = {k: v * (1.0 if k == "alpha_per_s" else factor) for k, v in best.parameters.items()}
    bolder = problem.score(np.log([scaled[name] for name in problem.names]))  # an analysis point, not a candidate
    tight = sorted(stable, key=lambda r: min(r["gain_margin"] / requirement.gain_margin,
                                             r["phase_margin_deg"] / requirement.phase_margin_deg))[:3]  # fmt: skip
    loop_text = "; ".join(
        f"the {r['breaking_point']} breaking point on the {r['arm']} arm: gain margin "
        f"{r['gain_margin']:.3g} (joint {r['gain_margin_channel']}), phase margin {r['phase_margin_deg']:.3g}° (joint "
        f"{r['phase_margin_channel']})"
        for r in tight
    )
    if bolder.rms_position_mm is not None:
        outcome = f"would track at RMS(p̃) = {bolder.rms_position_mm:.3g} mm" + (
            "" if bolder.feasible else f" but fails the constraints ({bolder.reason})"
        )
    else:
        outcome = f"fails the constraints ({bolder.reason}) before it is simulated"
    count = next(iter(verdicts.certificates.values())).configurations.count if verdicts.certificates else 0
    text = (f"Tightest loops of the recommended set over the {count} configurations of every arm (required: gain "
            f"margin {requirement.gain_margin:g}, phase margin {requirement.phase_margin_deg:g}°): {loop_text}. With "
            f"every loop {100 * (factor - 1):.0f} % faster it {outcome}.")  # fmt: skip
    return {"margins": rows, "tightest": tight, "faster_by": factor, "faster_parameters": scaled,
            "faster_rms_position_mm": bolder.rms_position_mm, "faster_feasible": bolder.feasible,
            "faster_reason": bolder.reason, "statement": text}  # fmt: skip


def _verify_options(options: TrackingOptions, lyapunov: bool, predict: bool) -> linear.VerifyOptions:
    """The full verification of the synthesis: the same configurations on every arm; the Lyapunov program
    only when every arm passes every other check there."""
    return linear.VerifyOptions(
        case=options.case, margins=options.margins, configurations=options.verify_configurations,
        task_configurations=options.verify_path_count, seed=options.seed, predict=predict, lyapunov=lyapunov,
    )  # fmt: skip


def _short_of(certificate: linear.LinearCertificate) -> list[np.ndarray]:
    """Every configuration where a certificate found the loop unstable or short of its margins [rad]."""
    indices = sorted(set(certificate.unstable().tolist()) | set(certificate.short().tolist()))
    return [np.array(certificate.configurations.all[i]) for i in indices]


@dataclass(frozen=True, eq=False)
class _Outcome:
    """What the constraint generation of one payload leaves: the candidate it recommends (if any, with its index
    in the history) and its full verification on every arm, and the rounds."""

    problem: Problem
    recommended: Candidate | None
    index: int | None
    verdicts: linear.ArmVerdicts | None
    refinement: list[dict[str, Any]]

    @property
    def certified(self) -> bool:
        return self.recommended is not None and self.verdicts is not None and self.verdicts.certified

    @property
    def screens_passed(self) -> bool:
        return any(entry.get("screens_passed") for entry in self.refinement)


def _verify_all(problem: Problem, gains: GainSet, options: linear.VerifyOptions) -> linear.ArmVerdicts:
    """The full verification on every arm, the problem's configurations, plants and Lyapunov matrices shared."""
    return linear.verify_arms(problem.arms, gains, problem.task, problem.bounds.domain, options,
                              configurations=problem.verify_set, cache=problem.cache, hints=problem.hints)  # fmt: skip


def _refine_and_verify(
    problem: Problem,
    options: TrackingOptions,
    minimize: Callable[..., Any],
    progress: Callable[[str], None] | None,
    started: float,
) -> _Outcome:
    """Verify the best candidate in full on every arm; where that finds it unstable or short of its margins,
    add every such configuration to the constraints (constraint generation), re-judge the other candidates there,
    and let the simplex search again from the best that still passes. A candidate whose screens pass on every arm
    gets the Lyapunov function there; the first certified on all is recommended (else the best screened one,
    said to be not certified). Candidates are tracked by their index in the history."""
    verify_options = _verify_options(options, lyapunov=options.verify_lyapunov, predict=True)
    refinement: list[dict[str, Any]] = []
    fallback: tuple[int, linear.ArmVerdicts] | None = None
    lyapunov_tries = 0
    screened: set[int] = set()
    blind_violation = math.inf  # the least violation when the last search started where nothing passed

    def ranked() -> list[int]:
        return sorted(
            (i for i, c in enumerate(problem.history) if c.feasible), key=lambda i: problem.history[i].objective
        )

    for round_index in range(options.refinement_rounds + 1):
        feasible = [i for i in ranked() if i not in screened]
        if not feasible:
            least = problem.least_violating() if problem.history else None
            if round_index == options.refinement_rounds or least is None or least.violation >= blind_violation:
                break  # the searches from infeasible starts stopped getting closer: the rounds stop
            # nothing passes the grown constraints: search again from the least violating, towards gentler gains
            blind_violation = least.violation
            _search(problem, minimize, problem.point(least), -0.3, 2 * options.refinement_budget)
            refinement.append({"round": round_index, "rms_position_mm": None, "parameters": least.parameters,
                               "short_on": {}, "searched_from_least_violating": least.reason,
                               "least_violation": least.violation})  # fmt: skip
            if progress:
                elapsed = time.perf_counter() - started
                progress(f"case {options.case}, round {round_index + 1}: nothing passes; searched again from the "
                         f"least violating candidate (violation {least.violation:.3g}; {elapsed:.0f} s)")  # fmt: skip
            continue
        blind_violation = math.inf
        index = feasible[0]
        best = problem.history[index]
        screened.add(index)
        verdicts = _verify_all(problem, best.gains, verify_options)
        found = {name: _short_of(c) for name, c in verdicts.certificates.items()}
        found = {name: qs for name, qs in found.items() if qs}
        entry: dict[str, Any] = {
            "round": round_index, "rms_position_mm": best.rms_position_mm, "parameters": best.parameters,
            "short_on": {name: [r for r in verdicts.certificates[name].reasons if "Lyapunov" not in r]
                         for name in found},
            "configurations_checked": problem.verify_set.count,
        }  # fmt: skip
        if found:
            added = problem.add_configurations(found)
            kept = problem.recheck(found)
            entry |= {"configurations_added": added, "candidates_still_feasible": kept,
                      "short_configurations": {name: len(qs) for name, qs in found.items()}}  # fmt: skip
            refinement.append(entry)
            if progress:
                progress(f"case {options.case}, round {round_index + 1}: the best candidate "
                         f"({best.rms_position_mm:.3g} mm) falls short at "
                         + ", ".join(f"{len(qs)} configurations on the {name} arm" for name, qs in found.items())
                         + f"; {added} configurations added, {kept} candidates still pass "
                         f"({time.perf_counter() - started:.0f} s)")  # fmt: skip
            if round_index < options.refinement_rounds:
                still = ranked()
                if still:
                    _search(
                        problem, minimize, problem.point(problem.history[still[0]]), 0.15, options.refinement_budget
                    )
                else:  # from the least violating, towards gentler gains, with a longer budget
                    least = problem.least_violating()
                    blind_violation = least.violation
                    _search(problem, minimize, problem.point(least), -0.3, 2 * options.refinement_budget)
            continue
        # every arm's screen passes: the Lyapunov function, searched on every arm, decides
        lyapunov_tries += 1
        failed = verdicts.failing()
        entry |= {"screens_passed": True, "certified": not failed, "lyapunov_failed_on": failed,
                  "lyapunov_routes": {n: c.lyapunov.route for n, c in verdicts.certificates.items()}}  # fmt: skip
        refinement.append(entry)
        if progress:
            progress(f"case {options.case}, round {round_index + 1}: the best candidate ({best.rms_position_mm:.3g} mm)"
                     f" passes every screen on every arm; {'not certified' if failed else 'CERTIFIED on every arm'} "
                     f"({time.perf_counter() - started:.0f} s)")  # fmt: skip
        if not failed:
            return _Outcome(problem, best, index, verdicts, refinement)
        if fallback is None:
            fallback = (index, verdicts)
        if lyapunov_tries >= options.final_candidates:
            break
    if fallback is not None:
        return _Outcome(problem, problem.history[fallback[0]], fallback[0], fallback[1], refinement)
    remaining = ranked()
    if not remaining:
        return _Outcome(problem, None, None, None, refinement)
    index = remaining[0]  # the refinement ran out of rounds: the best left, with its full verdict
    best = problem.history[index]
    return _Outcome(problem, best, index, _verify_all(problem, best.gains, verify_options), refinement)


def _search(
    problem: Problem, minimize: Callable[..., Any], x0: np.ndarray, step: float, evaluations: int,
    xatol: float = 0.01,
) -> None:  # fmt: skip
    """A Nelder–Mead search from ``x0`` (logarithms), its first simplex ``step`` along each parameter."""
    simplex = np.vstack([x0] + [x0 + step * e for e in np.eye(x0.size)])
    minimize(
        lambda x: problem.evaluate(x).objective, x0, method="Nelder-Mead",
        options={"maxfev": evaluations, "initial_simplex": simplex, "xatol": xatol, "fatol": 2e-6},
    )  # fmt: skip


def _limit_analysis(problem: Problem, best: Candidate, payload_kg: float) -> str:
    """Why no candidate met the constraints: the arm and joint of the least-violating candidate's worst mode."""
    worst_radius, where = 0.0, ("nominal", 0)
    loops: dict[str, list[linear.FrozenLoop]] = {}
    for name, arm in problem.arms.items():
        loops[name] = [p.close(best.gains) for p in problem.cache.plants(arm, problem.configurations, problem.key)]
        radii = np.max(np.abs(np.linalg.eigvals(np.array([loop.A for loop in loops[name]]))), axis=1)
        if radii.max() > worst_radius:
            worst_radius, where = float(radii.max()), (name, int(np.argmax(radii)))
    name, index = where
    loop = loops[name][index]
    values, vectors = np.linalg.eig(loop.A)
    mode = vectors[:, int(np.argmax(np.abs(values)))]
    joint = int(np.argmax(np.abs(mode[loop.blocks["q"]]) + np.abs(mode[loop.blocks["qdot"]]))) + 1
    if worst_radius >= 1.0:
        cause = f"its worst mode, on the {name} arm, is unstable (ρ = {worst_radius:.4g}) and moves joint {joint} most"
    else:
        cause = "every arm is stable there but the margins fall short of the requirement"
    return (
        f"Out of reach with a {payload_kg:g} kg payload in case {problem.options.case}: after "
        f"{len(problem.history)} candidates none met the constraints; the least violating ({best.reason or 'margins'})"
        f" has {cause}."
    )


def _chapter_point(problem: Problem) -> Candidate | None:
    """The chapter's set of the same case on the trade-off: simulated RMS and uniform gain margin."""
    gains = load_gains("paper_case_a" if problem.options.case == "A" else "paper_case_b")
    run_options = SimulationOptions(case=problem.options.case, engine=problem.options.engine)
    summary = dict(simulate(problem.robot, gains, problem.task, run_options).summary)
    margin = problem.uniform_margin(gains)
    violation, radius, reason = problem.constraints(gains)
    return Candidate(
        {}, gains, violation == 0 and bool(summary["success"]), violation, math.nan,
        1e3 * summary["rms_position_error_m"], summary["rms_orientation_error_rad"], radius,
        reason or ("; ".join(summary["flags"]) or summary["ended"] if not summary["success"] else ""),
        {k: v for k, v in summary.items() if k not in ("chapter_table_3", "inputs")}, margin,
    )  # fmt: skip


def _statement(
    options: TrackingOptions, recommended: Candidate | None, verdicts: linear.ArmVerdicts | None,
    chapter: Candidate | None,
) -> str:  # fmt: skip
    if recommended is None:
        return (f"No candidate of case {options.case} met the frozen-configuration certificate's constraints and a "
                "healthy simulated run: nothing to recommend (see the candidates' reasons).")  # fmt: skip
    certified = verdicts is not None and verdicts.certified
    chapter_text = ""
    if chapter is not None:
        chapter_text = (f" The chapter's case {options.case} set: RMS(p̃) = {chapter.rms_position_mm:.3g} mm, "
                        f"uniform gain margin in K {chapter.uniform_K_gain_margin:.3g}"
                        + ("" if chapter.feasible else f" ({chapter.reason})") + ".")  # fmt: skip
    arms = [] if verdicts is None else list(verdicts.certificates)
    count = verdicts.certificates[arms[0]].configurations.count if verdicts is not None and arms else 0
    if certified:
        verdict = (f"CERTIFIED by the frozen-configuration certificate on every arm ({', '.join(arms)}): stable with "
                   f"the required margins at every breaking point at each of its {count} sampled configurations, and "
                   "a quadratic Lyapunov function decreasing along the path.")  # fmt: skip
    else:
        failing = [] if verdicts is None else [(n, c) for n, c in verdicts.certificates.items() if not c.certified]
        verdict = (
            "NOT certified by the frozen-configuration certificate: "
            + "; ".join(f"{name} arm: {', '.join(c.reasons)}" for name, c in failing)
            + "."
        )
    return (
        f"Recommended case {options.case} set: simulated RMS(p̃) = {recommended.rms_position_mm:.3g} mm, RMS(φ̃) = "
        f"{recommended.rms_orientation_rad:.3g} rad, uniform gain margin in K {recommended.uniform_K_gain_margin:.3g}; "
        + verdict
        + chapter_text
    )


def refinement_text(entry: Mapping[str, Any]) -> str:
    """One constraint-generation round in words."""
    if entry.get("rms_position_mm") is None:
        return "nothing passed the grown constraints; searched again from the least violating candidate"
    if entry.get("screens_passed"):
        failed = ", ".join(entry.get("lyapunov_failed_on", []))
        verdict = "certified on every arm" if entry.get("certified") else f"not certified on {failed}"
        verdict = f"passes every screen, {verdict}"
    else:
        verdict = "short on the " + ", ".join(entry.get("short_on", {})) + " arms"
    return f"best {entry['rms_position_mm']:.3g} mm, {verdict}"


def format_tracking(result: TrackingResult) -> str:
    """Plain-text report: the statement, the recommended gains and the Pareto front."""
    lines = [result.statement, f"  {result.evaluations} candidates in {result.wall_time_s:.0f} s"]
    if result.verdicts is not None:
        lines.append(f"  certified on every arm: {'yes' if result.certified else 'NO'}")
        for name, arm in result.verdicts.certificates.items():
            gain, phase, disk = arm.gain_extreme(), arm.phase_extreme(), arm.disk_extreme()
            lyapunov = f"{arm.lyapunov.rho:.6g} ({arm.lyapunov.route})" if arm.lyapunov.found else "not found"
            verdict = "certified" if arm.certified else "not certified"
            lines.append(f"    {name}: {verdict} at {arm.configurations.count} "
                         f"configurations; smallest gain margin {gain.value:.3g}, phase margin {phase.value:.3g}°, "
                         f"disk margin α {disk.value:.3g}; Lyapunov ρ {lyapunov}")  # fmt: skip
    if result.recommended is not None:
        gains = result.recommended.gains
        lines.append(f"  K [1/s] = {np.round(np.diag(gains.K), 4).tolist()}")
        if gains.inner_gains_known:
            lines.append(f"  K_p [N m s/rad] = {np.round(np.asarray(gains.Kp), 4).tolist()}")
            lines.append(f"  K_i [N m/rad] = {np.round(np.asarray(gains.Ki), 4).tolist()}")
    lines.append("  Pareto front (RMS(p̃) [mm] against the uniform gain margin in K along the task):")
    for c in result.pareto:
        lines.append(f"    {c.rms_position_mm:8.4g} mm   margin {c.uniform_K_gain_margin:6.3g}   K = "
                     f"{np.round(np.diag(c.gains.K)[:1], 3).tolist()}")  # fmt: skip
    if result.chapter is not None:
        c = result.chapter
        lines.append(f"    chapter's set: {c.rms_position_mm:.4g} mm, margin {c.uniform_K_gain_margin:.3g}"
                     + ("" if c.feasible else f" (fails: {c.reason})"))  # fmt: skip
    for entry in result.refinement:
        lines.append(f"  refinement round {entry['round'] + 1}: {refinement_text(entry)}")
    if result.limiting:
        lines.append("  What limits it: " + result.limiting["statement"])
    return "\n".join(lines)
