"""``pa10-tune verify``: the frozen-configuration certificate of a gain set, on one arm or on every arm a set must
hold on (docs/theory.md §15).

Per arm, the **screen** (everything but the semidefinite program): the closed loops at every sampled
configuration from the arm's cached frozen plants; their spectral radii; the exact loop-at-a-time and disk
margins of every breaking point at every configuration (the drive torque's once per arm: they do not depend
on the gains); the Lyapunov matrices already known, and the Lyapunov equation's, checked at every path
configuration; the uniform gain margin in K (along the whole path, and at the domain configurations with the
smallest velocity-command gain margins); the slowest mode; the predicted peak error. Then, only when every
arm's screen passes and an arm still lacks a Lyapunov function, the semidefinite program on that arm, its
solution tried on the next arms first.

**The controller model.** In torque mode with ``pi+gravity`` or ``scheduled`` (docs/theory.md §16) the inner loop
evaluates the controller's nominal model ĝ(q), diag(M̂(q)) at the measured q every frame. Every arm's plants are
built with one such model (``model=``; :func:`verify_arms` defaults to its first arm, the nominal one by
convention: a perturbed arm is a plant the controller does not know, controlled with the model the gains were
tuned for), so that the residual g − ĝ and the stiffness G − Ŝ of a perturbed arm are in its loops.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ...architecture import loop_architecture, uses_model
from ...errors import InputError
from ...gains import GainSet
from ...robot import Robot
from ...task import Task
from ...wording import format_number
from .chunks import ChunkedPlants, PlantChunk
from .configurations import ConfigurationSet, configuration_set
from .frequency import LoopEigen
from .loop import FrozenLoop, close_many
from .lyapunov import LyapunovHints, LyapunovResult, screen_lyapunov, solve_lyapunov
from .margins import Margins, loop_margins, uniform_gain_margin
from .options import VerifyOptions
from .plant import FrozenPlant, PlantCache, PlantKey
from .prediction import predict
from .text import COVERS, DOES_NOT_COVER, drive_texts, inner_loop_terms, statement
from .verdict import DRIVE_NOTE, ArmVerdicts, Check, Extreme, InnerLoopTerms, LinearCertificate

#: Domain configurations of the uniform gain margin in K: those with the smallest velocity-command gain margins
#: (it is reported, not required; along the path it is computed at every configuration).
UNIFORM_DOMAIN_CONFIGURATIONS = 50


@dataclass(frozen=True, eq=False)
class Screening:
    """One arm's checks before the semidefinite program (module docstring).

    Attributes:
        arm: The arm's name; robot: the arm (None in what a worker sends back).
        loops: The closed loops at every configuration (the domain's first); empty when the screen ran on a worker
            (:func:`screen_chunks`: only what the certificate keeps comes back).
        path: The closed loops' matrices at the path configurations, (P, N, N) (the Lyapunov function's).
        period_s: The RMRC period [s].
        radii: Their spectral radii per RMRC period, (D + P,).
        breaking_points: Name → :class:`~.margins.Margins`.
        lyapunov: The cheap routes' outcome (not searched when off or unstable).
        reasons: Why not certified, the Lyapunov function aside.
        seconds: Wall time of the screen [s].
    """

    arm: str
    robot: Robot | None
    gains: GainSet
    options: VerifyOptions
    configurations: ConfigurationSet
    loops: tuple[FrozenLoop, ...]
    path: np.ndarray
    period_s: float
    radii: np.ndarray
    breaking_points: dict[str, Margins]
    lyapunov: LyapunovResult
    uniform: dict[str, Extreme]
    slowest_mode: dict[str, Any]
    prediction: dict[str, Any]
    reasons: tuple[str, ...]
    seconds: float

    @property
    def stable(self) -> bool:
        return bool(np.all(self.radii < 1.0))

    @property
    def passed(self) -> bool:
        """Every check but the Lyapunov function passed."""
        return not self.reasons

    def path_matrices(self) -> np.ndarray:
        """The closed loops of the path configurations, (P, N, N)."""
        return self.path


class FixedStore(Protocol):
    """Where the results that depend on a plant alone are kept (:class:`PlantCache`, :class:`~.chunks.PlantChunk`)."""

    def fixed(self, plant: FrozenPlant, what: str) -> Any: ...

    def keep(self, plant: FrozenPlant, what: str, result: Any) -> None: ...


def fixed_margins(cache: FixedStore, plants: Sequence[FrozenPlant], name: str) -> Margins:
    """The margins of a breaking point that depends on the plant alone (the drive torque), computed once per plant
    and kept in the cache."""
    missing = [i for i, p in enumerate(plants) if cache.fixed(p, name) is None]
    if missing:
        computed = loop_margins([plants[i].drive_loop for i in missing])  # type: ignore[misc]
        for row, i in enumerate(missing):
            cache.keep(plants[i], name, computed.take([row]))
    return Margins.join([cache.fixed(p, name) for p in plants])


def screen(
    robot: Robot, gains: GainSet, task: Task, configurations: ConfigurationSet, options: VerifyOptions,
    cache: PlantCache, hints: LyapunovHints, arm: str = "nominal", *, model: Robot | None = None,
) -> Screening:  # fmt: skip
    """One arm's checks before the semidefinite program (module docstring); ``model``: the controller's nominal
    model (default: ``robot`` itself)."""
    started = time.perf_counter()
    key = PlantKey.of(options, gains, task, model=model, robot=robot)
    plants = cache.plants(robot, configurations.all, key, model=model)
    screening = screen_plants(robot, gains, task, configurations, options, [(plants, cache)], arm)
    return with_lyapunov(screening, hints, time.perf_counter() - started)


def screen_chunks(
    robot: Robot, gains: GainSet, task: Task, configurations: ConfigurationSet, options: VerifyOptions,
    chunks: Sequence[PlantChunk], arm: str = "nominal",
) -> Screening:  # fmt: skip
    """One arm's checks before any Lyapunov function (:func:`screen_plants`) from its plants in chunks (a piece
    of work for an executor, where the chunks are kept); what comes back holds no loops."""
    screening = screen_plants(robot, gains, task, configurations, options, [(c.plants, c) for c in chunks], arm)
    return dataclasses.replace(screening, loops=(), robot=None)


def screen_plants(
    robot: Robot, gains: GainSet, task: Task, configurations: ConfigurationSet, options: VerifyOptions,
    parts: Sequence[tuple[Sequence[FrozenPlant], FixedStore]], arm: str = "nominal",
) -> Screening:  # fmt: skip
    """One arm's checks but the Lyapunov function (module docstring; :func:`with_lyapunov` adds the cheap routes)
    from its plants at ``configurations.all``, given in parts, each with the store of its plant-only results."""
    started = time.perf_counter()
    plants = [plant for part, _ in parts for plant in part]
    if len(plants) != configurations.count:
        raise InputError("plants", len(plants), f"one plant per configuration ({configurations.count})")
    loops = tuple(close_many(plants, gains))
    eigen = LoopEigen.of(np.array([loop.A for loop in loops]))  # the loops' own, shared by their breaking points
    margins: dict[str, Margins] = {}
    for name, point in loops[0].breaking_points.items():
        if name == "drive torque":
            margins[name] = Margins.join([fixed_margins(store, part, name) for part, store in parts])
        else:
            shared = eigen if point.A is loops[0].A else None
            margins[name] = loop_margins([loop.breaking_points[name] for loop in loops], eigen=shared)
    radii = eigen.spectral_radius
    domain = len(configurations.domain)
    reasons: list[str] = []
    stable = bool(np.all(radii < 1.0))
    if not stable:
        reasons.append(f"unstable at {int(np.sum(radii >= 1.0))} of {radii.size} configurations (ρ up to "
                       f"{format_number(float(radii.max()))})")  # fmt: skip
    elif options.rho_max is not None and radii.max() > options.rho_max:
        reasons.append(f"spectral radius {format_number(float(radii.max()))} above the required {options.rho_max:g}")
    if stable:
        reasons += _margin_reasons(margins, options)
    path_loops = loops[domain:]
    if not options.lyapunov:
        lyapunov = LyapunovResult(False, math.inf, "", None, 0, searched=False, note="the search is off")
    elif not stable:
        lyapunov = LyapunovResult(False, math.inf, "", None, 0, searched=False, note="a frozen loop is unstable")
    elif not path_loops:
        lyapunov = LyapunovResult(False, math.inf, "", None, 0, searched=False, note="no path configurations")
    else:
        lyapunov = LyapunovResult(False, math.inf, "", None, 0, searched=True, note=_NOT_YET)
    uniform = {}
    velocity = margins["velocity command"].smallest_gain
    ranked = [int(i) for i in np.argsort(velocity[:domain], kind="stable")[:UNIFORM_DOMAIN_CONFIGURATIONS]]
    for label, indices in (("domain", ranked), ("path", list(range(domain, len(loops))))):
        if indices:
            value, where = uniform_gain_margin([loops[i] for i in indices])
            uniform[label] = Extreme(value, None if where is None else indices[where])
    worst = int(np.argmax(radii))
    slowest = _slowest_mode(loops[worst])
    period = loops[0].period_s
    decay = -period / math.log(slowest[0]) if 0 < slowest[0] < 1 else math.inf
    slowest_mode = {"rho": slowest[0], "decay_time_s": decay, "kind": slowest[1], "per": f"RMRC period ({period:g} s)",
                    "null_space_dimension": loops[worst].plant.null_space_dimension}  # fmt: skip
    prediction: dict[str, Any] = {"position_m": None, "orientation_rad": None}
    if options.predict and stable and path_loops:
        prediction = predict(robot, gains, task, path_loops, configurations.path_velocity)
    path = np.array([loop.A for loop in path_loops])
    return Screening(arm, robot, gains, options, configurations, loops, path, period, radii, margins, lyapunov, uniform,
                     slowest_mode, prediction, tuple(reasons), time.perf_counter() - started)  # fmt: skip


#: The note of a Lyapunov search that :func:`with_lyapunov` has still to make.
_NOT_YET = "not tried yet"


def with_lyapunov(screening: Screening, hints: LyapunovHints, seconds: float | None = None) -> Screening:
    """The screening with the cheap Lyapunov routes tried (the matrices in ``hints``, then the Lyapunov
    equation's, each checked at every path configuration), where a search is due."""
    lyapunov = screening.lyapunov
    if lyapunov.searched and lyapunov.note == _NOT_YET:
        lyapunov = screen_lyapunov(screening.path, hints.matrices)
    return dataclasses.replace(screening, lyapunov=lyapunov,
                               seconds=screening.seconds if seconds is None else seconds)  # fmt: skip


def _margin_reasons(margins: Mapping[str, Margins], options: VerifyOptions) -> list[str]:
    """The margins' shortfalls, per breaking point: how far, at how many configurations, which joint."""
    reasons = []
    required = options.margins
    for name, m in margins.items():
        count = m.count
        gain = m.gain_margin
        short_gain = int(np.sum(m.smallest_gain < required.gain_margin))
        if short_gain:
            k, i = np.unravel_index(int(np.argmin(gain)), gain.shape)
            worst = format_number(float(gain[k, i]))
            reasons.append(f"gain margin {worst} below {required.gain_margin:g} at the {name} breaking point "
                           f"(joint {i + 1}; short at {short_gain} of {count} configurations)")  # fmt: skip
        short_phase = int(np.sum(m.smallest_phase < required.phase_margin_deg))
        if short_phase:
            k, i = np.unravel_index(int(np.argmin(m.phase_deg)), m.phase_deg.shape)
            worst = format_number(float(m.phase_deg[k, i]))
            reasons.append(f"phase margin {worst}° below {required.phase_margin_deg:g}° at the "
                           f"{name} breaking point (joint {i + 1}; short at {short_phase} of {count} "
                           "configurations)")  # fmt: skip
        if options.disk_margin is not None:
            short_disk = int(np.sum(m.disk < options.disk_margin))
            if short_disk:
                worst = format_number(float(np.min(m.disk)))
                reasons.append(f"disk margin α = {worst} below the required {options.disk_margin:g} "
                               f"at the {name} breaking point (short at {short_disk} of {count} "
                               "configurations)")  # fmt: skip
    return reasons


def _slowest_mode(loop: FrozenLoop) -> tuple[float, str]:
    """The slowest mode's |eigenvalue| and kind: ``self-motion`` when it moves the joints in the null space of
    J (|J δq| small against |J| |δq|), ``task`` otherwise; always ``task`` on an arm without a null space (n = m:
    a small |J δq| is then a near-singular J, not a self-motion)."""
    values, vectors = np.linalg.eig(loop.A)
    index = int(np.argmax(np.abs(values)))
    joints = vectors[loop.blocks["q"], index]
    moving = np.linalg.norm(joints)
    if moving < 1e-12 or loop.plant.null_space_dimension == 0:
        return float(abs(values[index])), "task"
    ratio = np.linalg.norm(loop.jacobian @ joints) / (np.linalg.norm(loop.jacobian, 2) * moving)
    return float(abs(values[index])), "self-motion" if ratio < 0.05 else "task"


def slowest_mode(loop: FrozenLoop) -> tuple[float, str]:
    """The slowest mode of a frozen loop: (|λ|, ``task`` or ``self-motion``)."""
    return _slowest_mode(loop)


def finish(
    screening: Screening, lyapunov: LyapunovResult, inner_loop: InnerLoopTerms | None = None
) -> LinearCertificate:
    """The certificate of a screened arm with its Lyapunov outcome; ``inner_loop``: what the loop's inner law is
    and which controller model it evaluates (:func:`~.text.inner_loop_terms`; default: the gain set's law with
    the arm as its own model)."""
    s, options = screening, screening.options
    if inner_loop is None:
        inner_loop = inner_loop_terms(loop_architecture(options.case, s.gains), s.robot)
    reasons = list(s.reasons)
    if not lyapunov.found:
        if lyapunov.searched:
            reasons.append("no common quadratic Lyapunov function with ρ < 1 over the task path's configurations "
                           f"(tried: {', '.join(lyapunov.tried) or 'nothing'})")  # fmt: skip
        elif s.stable and lyapunov.tried:
            reasons.append(f"no common quadratic Lyapunov function from {' or '.join(lyapunov.tried)}; "
                           f"{lyapunov.note}")  # fmt: skip
        elif s.stable:
            reasons.append(f"the common Lyapunov function was not searched ({lyapunov.note})")
    elif options.rho_max is not None and lyapunov.rho > options.rho_max:
        reasons.append(
            f"the common Lyapunov function's ρ = {format_number(float(lyapunov.rho))} is above the required "
            f"{options.rho_max:g}"
        )
    certified = s.stable and lyapunov.found and not reasons
    covers: tuple[str, ...] = COVERS
    does_not_cover: tuple[str, ...] = DOES_NOT_COVER
    drive_note = DRIVE_NOTE
    if s.robot is not None:  # the arm's drives in words (the PA10's with the emulator's drives: the constants)
        covers, does_not_cover, drive_note = drive_texts(options.drives_for(s.robot), s.robot)
    domain, path = len(s.configurations.domain), len(s.configurations.path)
    requirement = options.margins
    checks = [Check("spectral radius", domain, path, True, s.stable)]
    for name, m in s.breaking_points.items():
        short = m.short(requirement.gain_margin, requirement.phase_margin_deg)
        checks.append(Check(f"{name} margins (loop at a time)", domain, path, True, s.stable and not short.any(),
                            drive_note if name == "drive torque" else ""))  # fmt: skip
        disk_ok = None if options.disk_margin is None else bool(np.all(m.disk >= options.disk_margin))
        checks.append(Check(f"{name} disk margin (all joints at once)", domain, path, options.disk_margin is not None,
                            disk_ok if options.disk_margin is not None else s.stable))  # fmt: skip
    checks.append(Check("Lyapunov decrease", 0, lyapunov.checked if lyapunov.searched else 0, True,
                        lyapunov.found if lyapunov.searched else None))  # fmt: skip
    text = statement(certified, options.case, s.arm, s.configurations.count, domain, path, reasons, s.stable, checks,
                     inner_loop)  # fmt: skip
    return LinearCertificate(
        certified, options.case, s.arm, s.configurations, s.radii, s.breaking_points, requirement, options.disk_margin,
        options.rho_max, lyapunov, s.uniform, s.slowest_mode, s.prediction, tuple(checks), tuple(reasons), text,
        covers + inner_loop.covers, does_not_cover + inner_loop.does_not_cover, s.period_s, inner_loop,
    )  # fmt: skip


def verify_arms(
    arms: Mapping[str, Robot], gains: GainSet, task: Task, domain: Any, options: VerifyOptions | None = None, *,
    configurations: ConfigurationSet | None = None, cache: PlantCache | None = None,
    hints: LyapunovHints | None = None, executor: Any = None, plants: ChunkedPlants | None = None,
    model: Robot | None = None,
) -> ArmVerdicts:  # fmt: skip
    """The certificate on every arm (the first named ``nominal`` by convention), the same configurations on each:
    every arm screened first; the semidefinite program only when every screen passed, on the arms that still
    lack a Lyapunov function (module docstring). The peak error is predicted on the first arm only.

    Args:
        domain: The configuration domain D_q (:class:`~pa10_tuning.bounds.ConfigurationDomain`).
        configurations: The configurations to check (default: sampled for the first arm with these gains).
        cache: Frozen plants to reuse and keep, in this process (default: a new one).
        hints: Lyapunov matrices to try first; those found here are added.
        executor: Screen the arms as pieces of work of this executor (:mod:`pa10_tuning.cluster`), from plants kept
            there in chunks (``plants``, default new ones), and solve the arms' programs side by side when it has
            several workers. The verdicts are the same as in this process: the cheap Lyapunov routes are tried
            here, arm after arm, and a program's result is used only where the Lyapunov functions found on the
            arms before it do not hold, as when the programs run one after the other.
        model: The controller's nominal model every arm is controlled with when the torque-mode inner loop uses
            one (``pi+gravity``, ``scheduled``: ĝ(q) and diag(M̂(q)) evaluated at the measured q every frame).
            Default: the **first** arm, the nominal one by convention, so that the perturbed arms are checked as the
            plants the nominal model does not match (their residual g − ĝ in the loop), never as their own models.
            Ignored by ``pi`` and in velocity mode.
    """
    options = options or VerifyOptions()
    if not arms:
        raise InputError("arms", {}, "at least one arm")
    architecture = loop_architecture(options.case, gains)
    if model is None and uses_model(architecture):
        model = next(iter(arms.values()))  # the nominal arm's model on every arm (docstring)
    inner_loop = inner_loop_terms(architecture, model if uses_model(architecture) else None)
    if options.case == "A" and not gains.inner_gains_known:
        raise InputError("case", "A", "known PI gains for torque mode (the gain file has none): use case B")
    cache = cache if cache is not None else PlantCache()
    hints = hints if hints is not None else LyapunovHints()
    first = next(iter(arms.values()))
    if configurations is None:
        configurations = configuration_set(first, gains, task, domain, options.configurations,
                                           options.task_configurations, options.seed, cache.arm(first))  # fmt: skip
    arm_options = {name: options if position == 0 else dataclasses.replace(options, predict=False)
                   for position, name in enumerate(arms)}  # fmt: skip
    timings: dict[str, float] = {}
    screenings: dict[str, Screening] = {}
    if executor is None:
        for name, robot in arms.items():
            screenings[name] = screen(robot, gains, task, configurations, arm_options[name], cache, hints, name,
                                      model=model)  # fmt: skip
            hints.add(screenings[name].lyapunov.P)
    else:
        key = PlantKey.of(options, gains, task, model=model, robot=first)
        for name, robot in arms.items():  # one key for the chunks of every arm: the same drives on each
            if PlantKey.of(options, gains, task, model=model, robot=robot) != key:
                raise InputError(f"arms[{name!r}] drives", PlantKey.of(options, gains, task, model=model,
                                 robot=robot).drive, f"the drives of the first arm, {key.drive} (the chunked plants "
                                 "of every arm share one plant key): verify such arms one at a time")  # fmt: skip
        plants = plants if plants is not None else ChunkedPlants(executor, key, model if uses_model(architecture)
                                                                 else None)  # fmt: skip
        if plants.key != key:
            raise InputError("plants", plants.key, f"frozen plants built for {key}")
        if key.controller_model is not None and plants.model is None:
            raise InputError("plants.model", None, f"the controller model {key.controller_model} the plant key names "
                             "(ChunkedPlants(executor, key, model))")  # fmt: skip
        handles = [executor.submit(screen_chunks, plants.robot(robot), gains, task, configurations, arm_options[name],
                                   plants.chunks(robot, configurations.all), name)
                   for name, robot in arms.items()]  # fmt: skip
        for (name, robot), remote in zip(arms.items(), executor.gather(handles), strict=True):
            started = time.perf_counter()
            screenings[name] = with_lyapunov(dataclasses.replace(remote, robot=robot), hints)
            screenings[name] = dataclasses.replace(
                screenings[name], seconds=remote.seconds + time.perf_counter() - started
            )
            hints.add(screenings[name].lyapunov.P)
    for name, s in screenings.items():
        timings[f"{name}: screen"] = s.seconds
    failing = [name for name, s in screenings.items() if not s.passed]
    skipped = ""
    if failing:
        skipped = f"the set already fails on the {', '.join(failing)} arm" + ("s" if len(failing) > 1 else "")
    due = [name for name, s in screenings.items()
           if options.lyapunov and s.stable and not s.lyapunov.found and s.lyapunov.searched]  # fmt: skip
    programs: dict[str, Any] = {}
    if executor is not None and executor.workers > 1 and not failing and len(due) > 1:
        # side by side: each arm's program does not depend on the others' (used or not, below, in arm order)
        programs = {name: executor.submit(solve_lyapunov, screenings[name].path_matrices(),
                                          options.lyapunov_configurations, options.lyapunov_rounds,
                                          options.lyapunov_steps, screenings[name].lyapunov.tried)
                    for name in due}  # fmt: skip
    certificates = {}
    for name, s in screenings.items():
        lyapunov = s.lyapunov
        if name in due:
            if failing:
                lyapunov = LyapunovResult(False, math.inf, "", None, 0, (), lyapunov.tried, searched=False,
                                          note=f"the semidefinite program was not solved: {skipped}")  # fmt: skip
            else:
                started = time.perf_counter()
                matrices = s.path_matrices()
                retry = screen_lyapunov(matrices, hints.matrices)  # a P found on an arm before this one
                if retry.found:
                    lyapunov = retry
                elif name in programs:
                    lyapunov = executor.gather([programs[name]])[0]
                else:
                    lyapunov = solve_lyapunov(matrices, options.lyapunov_configurations, options.lyapunov_rounds,
                                              options.lyapunov_steps, lyapunov.tried)  # fmt: skip
                hints.add(lyapunov.P)
                timings[f"{name}: Lyapunov program"] = time.perf_counter() - started
        certificates[name] = finish(s, lyapunov, inner_loop)
    return ArmVerdicts(certificates, skipped, timings)


def verify(
    robot: Robot, gains: GainSet, task: Task, domain: Any, options: VerifyOptions | None = None, *,
    configurations: ConfigurationSet | None = None, cache: PlantCache | None = None,
    hints: LyapunovHints | None = None, arm: str = "nominal", executor: Any = None, model: Robot | None = None,
) -> LinearCertificate:  # fmt: skip
    """The frozen-configuration sampled-data certificate of a gain set on one arm (:func:`verify_arms`).

    Spectral radius, loop-at-a-time margins of every breaking point and disk margins at every sampled
    configuration (the domain's and the task path's); the common quadratic Lyapunov function over the
    configurations the task visits (its path), checked at all of them (over the whole of D_q none usually exists
    for a redundant arm: the self-motion's slow modes point in different directions across the domain); the
    uniform gain margin in K at every configuration. With ``executor``, the arm's screen runs there. ``model``:
    the controller's nominal model for ``pi+gravity`` and ``scheduled`` (default: ``robot`` itself; on a perturbed
    arm, pass the nominal arm).
    """
    verdicts = verify_arms({arm: robot}, gains, task, domain, options, configurations=configurations, cache=cache,
                           hints=hints, executor=executor, model=model)  # fmt: skip
    return verdicts.certificates[arm]
