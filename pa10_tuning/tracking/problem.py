"""The tracking synthesis of one case and payload as an inspectable problem: its candidates, the perturbed arms,
the check configurations and frozen plants built once, the constraints and the simulated objective."""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..bounds import ModelBounds
from ..certificates import linear
from ..gains import GainSet, load_gains
from ..model import ArmModel
from ..robot import Robot
from ..simulation import SimulationOptions, simulate
from ..task import Task
from ..uncertainty import Perturbation
from ..wording import plural
from .options import TrackingOptions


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
class Shortfall:
    """How far one gain set is from the constraints at each of one arm's configurations.

    Attributes:
        configurations: The configurations [rad], (K, n).
        radius: The closed loop's spectral radius per RMRC period at each, (K,).
        margin: The margins' relative shortfall at each (:meth:`Problem.margin_shortfalls`; 0 where they are
            met, or not checked, or the loop is unstable), (K,).
        binding: What binds at each (breaking point, joint, gain or phase; "" where nothing is short).
        margins_checked: Where the margins were computed, (K,).
    """

    configurations: np.ndarray
    radius: np.ndarray
    margin: np.ndarray
    binding: tuple[str, ...]
    margins_checked: np.ndarray

    @property
    def unstable(self) -> np.ndarray:
        return self.radius >= 1.0  # type: ignore[no-any-return]

    @property
    def violation(self) -> np.ndarray:
        """Per configuration: 10 + 100 (ρ − 1) where unstable (instability weighs more than any shortfall of the
        margins), else the margins' shortfall, (K,)."""
        return np.where(self.unstable, 10.0 + 100.0 * (self.radius - 1.0), self.margin)  # type: ignore[no-any-return]

    @property
    def short(self) -> np.ndarray:
        """The configurations (indices) where some check fails."""
        return np.nonzero(self.violation > 0)[0]

    def worst(self, count: int) -> list[np.ndarray]:
        """Up to ``count`` of the configurations where some check fails [rad]: first the worst one of each
        binding constraint (instability counts as one), the worst of those first, then the next worst overall."""
        bad = self.short
        order = bad[np.argsort(-self.violation[bad], kind="stable")]
        chosen: list[int] = []
        seen: set[str] = set()
        for i in order.tolist():
            label = "unstable" if self.unstable[i] else self.binding[i]
            if label not in seen:
                seen.add(label)
                chosen.append(i)
        chosen = chosen[:count]
        for i in order.tolist():
            if len(chosen) >= count:
                break
            if i not in chosen:
                chosen.append(i)
        return [np.array(self.configurations[i]) for i in chosen]

    def reasons(self, requirement: Any) -> list[str]:
        """What fails, in words: the unstable configurations and the configurations short of the margins."""
        out = []
        if self.unstable.any():
            out.append(f"unstable at {plural(int(self.unstable.sum()), 'configuration')} (ρ up to "
                       f"{self.radius.max():.4g})")  # fmt: skip
        short = self.margin > 0
        if short.any():
            out.append(f"below the required gain margin {requirement.gain_margin:g} or phase margin "
                       f"{requirement.phase_margin_deg:g}° at {plural(int(short.sum()), 'configuration')}")  # fmt: skip
        return out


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


def every_arm(robot: Robot, payload_kg: float = 2.0) -> dict[str, Robot]:
    """The arms "certified on every arm" covers: the model's, named ``nominal`` and first, then
    :func:`perturbed_arms`."""
    return {"nominal": robot} | perturbed_arms(robot, payload_kg)


class SimulationMemo:
    """The simulated runs' summaries of the gain sets already simulated, by gains: the same gains on the same arm,
    task, case and engine give the same run, so a candidate evaluated again (by the simplex, in a later round or in
    the problem of a lighter payload) is not simulated again. Shared by the problems of one synthesis run here.

    Attributes:
        runs: Simulations run; hits: summaries given again without a simulation.
    """

    def __init__(self) -> None:
        self._summaries: dict[bytes, dict[str, Any]] = {}
        self.runs = 0
        self.hits = 0

    @staticmethod
    def key(robot: Robot, gains: GainSet, task: Task, options: TrackingOptions) -> bytes:
        """The digest of what a run depends on: the arm (its files' hash and inertial parameters: a perturbed arm
        keeps the nominal files' hash), the task, the case, the engine and the gains (their architecture too)."""
        parts = [linear.controller_model_id(robot), repr(task.describe()), options.case, options.engine,
                 repr(gains.to_dict())]  # fmt: skip
        return hashlib.sha1("\x1f".join(parts).encode()).digest()

    def summary(self, robot: Robot, gains: GainSet, task: Task, options: TrackingOptions) -> dict[str, Any]:
        """The run's summary (a copy), simulated only the first time these gains are asked for."""
        key = self.key(robot, gains, task, options)
        if key in self._summaries:
            self.hits += 1
        else:
            run_options = SimulationOptions(case=options.case, engine=options.engine)
            self._summaries[key] = dict(simulate(robot, gains, task, run_options).summary)
            self.runs += 1
        return dict(self._summaries[key])


class Problem:
    """The tracking synthesis of one case, built once (check configurations, perturbed arms, templates) and
    evaluated per candidate: inspectable before it is solved."""

    def __init__(
        self, robot: Robot, bounds: ModelBounds, task: Task, options: TrackingOptions,
        memo: SimulationMemo | None = None,
    ) -> None:  # fmt: skip
        self.robot, self.bounds, self.task, self.options = robot, bounds, task, options
        self.memo = memo if memo is not None else SimulationMemo()
        self.arm = ArmModel(robot)
        n = robot.n_joints
        low, high = bounds.joint_inertia_range()
        self.inertia_reference = np.sqrt(np.asarray(low) * np.asarray(high))
        self.position_rows = [i for i, c in enumerate(robot.task_coordinates) if c in ("x", "y", "z")]
        self.angle_rows = [i for i, c in enumerate(robot.task_coordinates) if c in ("alpha", "beta", "gamma")]
        template_name = "paper_case_a" if options.case == "A" else "paper_case_b"
        template = load_gains(template_name)
        if template.Kp is not None and template.Kp.size not in (1, n):  # the chapter's 7 gains on another arm:
            template = dataclasses.replace(template, Kp=np.ones(n), Ki=np.ones(n))  # placeholders until gains()
        if template.K.shape != (robot.task_dim, robot.task_dim):  # and its 6 x 6 K until gains() sets the m x m one
            template = dataclasses.replace(template, K=np.eye(robot.task_dim))
        if (
            robot.name not in template.fits
        ):  # the chapter's sets fit the PA10 models; a set for another arm fits it alone
            template = dataclasses.replace(template, robots=())
        inner = options.inner_period_s or options.controller_period_s
        self.template = dataclasses.replace(
            template, name=options.name, robot=robot.name, source="", architecture=options.architecture,
            description=f"Synthesized by pa10-tune (tracking objective, {options.label}).",
            controller_period_s=options.controller_period_s, inner_period_s=inner,
            null_space_gain=options.null_space_gain if task.secondary is not None else 0.0, notes=(),
        )  # fmt: skip
        self.wrist = np.arange(n) >= max(n - 3, 0)  # the last three joints: the PA10's 5-7, a UR5's 4-6
        self.check_options = linear.VerifyOptions(case=options.case, margins=options.margins, predict=False,
                                                  lyapunov=False)  # fmt: skip
        # the perturbed arms are controlled with the nominal model (pi+gravity, scheduled: docs/theory.md A3)
        self.key = linear.PlantKey.of(self.check_options, self.template, task, model=robot)
        self._keys = {self.key.architecture: self.key}  # another law's plants (the chapter's set, pi) apart
        path, _ = linear.task_path_configurations(robot, self.template, task, options.path_configurations, self.arm)
        domain = linear.domain_configurations(robot, bounds.domain, options.domain_configurations, options.seed,
                                              self.arm)  # fmt: skip
        self.configurations = np.vstack([path, domain])
        self.verify_set = linear.configuration_set(
            robot, self.template, task, bounds.domain, options.verify_configurations, options.verify_path_count,
            options.seed, self.arm,
        )  # fmt: skip
        self.arms = every_arm(robot, options.payload_kg) if options.robust else {"nominal": robot}
        self.cache = linear.PlantCache()  # frozen plants of every arm, shared by candidates, rounds and checks
        self.hints = linear.LyapunovHints()  # Lyapunov matrices found, tried before any program
        self.added: dict[str, list[np.ndarray]] = {name: [] for name in self.arms}
        self._added_keys: dict[str, set[bytes]] = {name: set() for name in self.arms}
        self.history: list[Candidate] = []
        self._judged: dict[int, int] = {}  # candidate index -> configurations added when it was judged at all of them
        self.on_candidate: Callable[[int], None] | None = None  # told the number of candidates after each one

    # --- parameters -> gains ---------------------------------------------------------------------------------

    @property
    def names(self) -> tuple[str, ...]:
        if self.options.case == "B":
            return ("K_position_per_s", "K_orientation_per_s")
        if self.options.parametrisation == "per-joint":
            n = self.robot.n_joints
            return (*(f"omega_{j + 1}_rad_s" for j in range(n)), *(f"alpha_{j + 1}_per_s" for j in range(n)),
                    "K_position_per_s", "K_orientation_per_s")  # fmt: skip
        return ("omega_arm_rad_s", "omega_wrist_rad_s", "alpha_per_s", "K_position_per_s", "K_orientation_per_s")

    def point(self, candidate: Candidate) -> np.ndarray:
        """A candidate's parameters as the search's coordinates (logarithms)."""
        return np.log([candidate.parameters[name] for name in self.names])

    def start(self) -> np.ndarray:
        """The search's first point (logarithms): moderate bandwidths, the chapter's K scaled down for Case B. The
        scheduled law's bandwidth is the same at every configuration (the fixed PI's is higher at the lighter ones),
        and its integral carries only what the model gets wrong (g − ĝ), so it starts at one bandwidth for every
        joint and a lower integral ratio, well inside the one-frame delay's limit."""
        if self.options.case == "B":
            return np.log([15.0, 20.0])
        arm_omega, wrist_omega, alpha = (20.0, 20.0, 4.0) if self.options.scheduled else (20.0, 32.0, 12.0)
        if self.options.parametrisation == "per-joint":
            omega = np.where(self.wrist, wrist_omega, arm_omega)
            return np.log(np.concatenate([omega, np.full(self.robot.n_joints, alpha), [2.84, 2.84]]))
        return np.log([arm_omega, wrist_omega, alpha, 2.84, 2.84])

    def gains(self, x: np.ndarray) -> GainSet:
        values = dict(zip(self.names, np.exp(x).tolist(), strict=True))
        m = self.robot.task_dim
        K = np.zeros((m, m))
        for i in range(m):
            K[i, i] = values["K_position_per_s"] if i in self.position_rows else values["K_orientation_per_s"]
        if self.options.case == "B":
            return dataclasses.replace(self.template, K=K)
        n = self.robot.n_joints
        if self.options.parametrisation == "per-joint":
            omega = np.array([values[f"omega_{j + 1}_rad_s"] for j in range(n)])
            alpha = np.array([values[f"alpha_{j + 1}_per_s"] for j in range(n)])
        else:
            omega = np.where(self.wrist, values["omega_wrist_rad_s"], values["omega_arm_rad_s"])
            alpha = np.full(n, values["alpha_per_s"])
        if self.options.scheduled:  # docs/theory.md A2: ω and ω α per unit of the nominal diag(M̂(q))
            return dataclasses.replace(self.template, K=K, Kp=omega, Ki=alpha * omega)
        Kp = omega * self.inertia_reference
        return dataclasses.replace(self.template, K=K, Kp=Kp, Ki=alpha * Kp)

    # --- constraints and objective ------------------------------------------------------------------------------

    def key_for(self, gains: GainSet) -> linear.PlantKey:
        """The plants' key for ``gains``: the synthesis' own (:attr:`key`), or, for a set of another inner loop
        (the chapter's set, ``pi``, beside a ``scheduled`` synthesis), that law's plants, built with the same
        nominal model."""
        architecture = linear.loop_architecture(self.options.case, gains)
        if architecture not in self._keys:
            self._keys[architecture] = linear.PlantKey.of(self.check_options, gains, self.task, model=self.robot)
        return self._keys[architecture]

    def shortfalls(
        self, gains: GainSet, only: Mapping[str, Sequence[np.ndarray] | np.ndarray] | None = None
    ) -> dict[str, Shortfall]:
        """How far ``gains`` are from the constraints at each configuration of each arm (:class:`Shortfall`). By
        default the search's checks: the spectral radius at every check configuration of every arm; the margins
        at every check configuration of the nominal arm, and on each arm at the configurations constraint
        generation added for it (:meth:`add_configurations`). ``only``: just these configurations per arm,
        margins included (:attr:`everywhere`: the screen of a round's best candidate)."""
        found: dict[str, Shortfall] = {}
        for name, arm in self.arms.items():
            if only is not None:
                qs = [np.asarray(q, dtype=float) for q in only.get(name, ())]
                with_margins = np.ones(len(qs), dtype=bool)
            else:
                qs = list(self.configurations) + self.added[name]
                with_margins = np.array([name == "nominal"] * len(self.configurations) + [True] * len(self.added[name]))
            if not qs:
                continue
            plants = self.cache.plants(arm, np.array(qs), self.key_for(gains), model=self.robot)
            loops = linear.close_many(plants, gains)
            eigen = linear.LoopEigen.of(np.array([loop.A for loop in loops]))
            radii = eigen.spectral_radius
            unstable = radii >= 1.0
            margin = np.zeros(len(qs))
            binding = [""] * len(qs)
            rows = np.nonzero(with_margins & ~unstable)[0]
            if rows.size:
                shared = linear.LoopEigen(eigen.values[rows], eigen.vectors[rows])
                short, where = self.margin_shortfalls([loops[i] for i in rows], [plants[i] for i in rows], shared)
                margin[rows] = short
                for r, label in zip(rows.tolist(), where, strict=True):
                    binding[r] = label
            found[name] = Shortfall(np.array(qs), radii, margin, tuple(binding), with_margins)
        return found

    @property
    def everywhere(self) -> dict[str, np.ndarray]:
        """Every configuration of the full verification (:attr:`verify_set`, the same on every arm), per arm."""
        return {name: self.verify_set.all for name in self.arms}

    def constraints(
        self, gains: GainSet, only: Mapping[str, Sequence[np.ndarray]] | None = None
    ) -> tuple[float, float, str]:
        """``(violation, worst spectral radius, reason)`` of the search's checks (:meth:`shortfalls`): 0 violation
        when every check passes. ``only``: check just these configurations per arm, margins included."""
        worst, violation = 0.0, 0.0
        reasons: list[str] = []
        for name, found in self.shortfalls(gains, only).items():
            worst = max(worst, float(found.radius.max()))
            violation += float(found.violation.sum())
            if found.unstable.any():
                reasons.append(f"unstable on the {name} arm (ρ = {found.radius.max():.4g})")
            if (found.margin > 0).any():
                reasons.append(f"margins below the requirement on the {name} arm")
        return violation, worst, "; ".join(reasons)

    def add_configurations(self, found: Mapping[str, Sequence[np.ndarray]]) -> int:
        """Constraint generation: configurations where the full verification found a candidate short of its
        margins (or unstable) join that arm's checks, margins included. Returns how many were new."""
        count = 0
        for name, configurations in found.items():
            for q in configurations:
                q = np.asarray(q, dtype=float)
                key = np.round(q, 9).tobytes()  # the same configuration to 1e-9 rad, found again
                if key not in self._added_keys[name]:
                    self._added_keys[name].add(key)
                    self.added[name].append(q)
                    count += 1
        return count

    @property
    def _added_count(self) -> int:
        return sum(len(qs) for qs in self.added.values())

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
                self._judged.pop(index, None)  # its violation sums the new configurations only
            else:
                kept += 1
                if self._judged.get(index) is not None:  # it passed everywhere before and passes there too
                    self._judged[index] = self._added_count
        return kept

    def least_violating(self, count: int = 8) -> Candidate:
        """The candidate closest to meeting the current constraints: the ``count`` with the smallest recorded
        violation are re-judged at every check configuration (a violation recorded before configurations were
        added understates it), their records updated."""
        order = sorted(range(len(self.history)), key=lambda i: self.history[i].violation)[:count]
        for index in order:
            c = self.history[index]
            if c.feasible or self._judged.get(index) == self._added_count:
                continue  # feasible, or judged at every check configuration since the last were added
            self._judged[index] = self._added_count
            violation, radius, reason = self.constraints(c.gains)
            if c.summary:  # it was simulated, and the run failed: it stays that far from passing
                violation += 1e-3
            self.history[index] = dataclasses.replace(
                c, violation=violation, objective=1.0 + 100.0 * violation if not c.summary else c.objective,
                reason=reason or c.reason, spectral_radius=radius,
            )  # fmt: skip
        return min((self.history[i] for i in order), key=lambda c: c.violation)

    def margin_shortfalls(
        self, loops: Sequence[linear.FrozenLoop], plants: Sequence[linear.FrozenPlant],
        eigen: linear.LoopEigen | None = None,
    ) -> tuple[np.ndarray, list[str]]:  # fmt: skip
        """How far the loops' smallest gain and phase margins (every breaking point, exact, loop at a time) fall
        short of the requirement, per configuration: the sum over breaking points of the relative shortfalls
        (plus 1e-6 per breaking point short, so that a shortfall at round-off still counts), and what binds there
        (``"<breaking point>, joint <j>, gain"`` or ``... phase``; "" where nothing is short). ``eigen``: the
        loops' eigenvalues and eigenvectors, when already computed."""
        requirement = self.options.margins
        total = np.zeros(len(loops))
        worst = np.zeros(len(loops))
        binding = [""] * len(loops)
        for name in loops[0].breaking_points:
            if name == "drive torque":  # depends on the drives and the arm only: computed once per plant
                margins = linear.fixed_margins(self.cache, list(plants), name)
            else:
                shared = eigen if loops[0].breaking_points[name].A is loops[0].A else None
                margins = linear.loop_margins([loop.breaking_points[name] for loop in loops], disk=False,
                                              confirm=False, eigen=shared)  # fmt: skip
            with np.errstate(divide="ignore", invalid="ignore"):
                gain = np.maximum(0.0, requirement.gain_margin / np.maximum(margins.gain_margin, 1e-9) - 1.0)
            phase = np.maximum(0.0, 1.0 - margins.phase_deg / requirement.phase_margin_deg)
            short = (gain.max(axis=1) > 0) | (phase.max(axis=1) > 0)
            total += gain.max(axis=1) + phase.max(axis=1) + 1e-6 * short
            for kind, values in (("gain", gain), ("phase", phase)):
                channel = np.argmax(values, axis=1)
                largest = values[np.arange(len(loops)), channel]
                for r in np.nonzero(largest > worst)[0].tolist():
                    worst[r] = largest[r]
                    binding[r] = f"{name}, joint {channel[r] + 1}, {kind}"
        return total, binding

    def evaluate(self, x: np.ndarray) -> Candidate:
        """Score a point of the search (:meth:`score`) and keep it in the history."""
        candidate = self.score(x)
        self._judged[len(self.history)] = self._added_count  # judged at every check configuration there is
        self.history.append(candidate)
        if self.on_candidate is not None:
            self.on_candidate(len(self.history))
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
            summary = self.memo.summary(self.robot, gains, self.task, self.options)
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
        plants = self.cache.plants(self.robot, path[:: max(1, len(path) // 2)], self.key_for(gains), model=self.robot)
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
