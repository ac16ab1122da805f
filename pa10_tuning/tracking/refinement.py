"""Constraint generation on the complete certificate: the best candidate screened at every configuration of the
full verification on every arm, the worst configurations where it falls short joined to the checks, and the
simplex searching again; a candidate that passes the screen everywhere is verified in full (disk margins,
confirmed margins, the Lyapunov function).

**Why the worst, not all.** A round's best candidate typically falls short at hundreds of the 2400 configurations
(600 on each of four arms), most of them on the same constraint: the same joint's margin near the same inertia
extreme. Joining them all made every later candidate pay for ~800 configurations (≈ 1 s each); the worst one
of each binding constraint, then the next worst, up to ``refinement_configurations`` per arm, constrain the
simplex in the same directions for a tenth of that, and the next round's screen, at every configuration again,
finds what they missed. What is verified is unchanged: a candidate is recommended only after the full
verification at every configuration of every arm."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..certificates import linear
from ..gains import GainSet
from ..wording import plural
from .options import TrackingOptions
from .problem import Candidate, Problem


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
                              configurations=problem.verify_set, cache=problem.cache, hints=problem.hints,
                              model=problem.robot)  # fmt: skip


def _refine_and_verify(
    problem: Problem,
    options: TrackingOptions,
    minimize: Callable[..., Any],
    progress: Callable[[str], None] | None,
    started: float,
) -> _Outcome:
    """Screen the best candidate at every configuration of the full verification on every arm; where it is
    unstable or short of its margins, add the worst such configurations to the constraints (constraint generation,
    module docstring), re-judge the other candidates there, and let the simplex search again from the best that
    still passes. A candidate that passes the screen everywhere is verified in full; where that finds it short
    (a margin the confirmation rescanned), those configurations are added. One whose full screens pass on every
    arm gets the Lyapunov function there; the first certified on all is recommended (else the best screened one,
    said to be not certified). Candidates are tracked by their index in the history."""
    verify_options = _verify_options(options, lyapunov=options.verify_lyapunov, predict=True)
    refinement: list[dict[str, Any]] = []
    fallback: tuple[int, linear.ArmVerdicts] | None = None
    lyapunov_tries = 0
    screened: set[int] = set()
    blind_violation = math.inf  # the least violation when the last search started where nothing passed
    piece = f"{options.label}, {options.payload_kg:g} kg"  # the lines' prefix: pieces run side by side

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
                progress(f"{piece}, round {round_index + 1}: nothing passes; searched again from the "
                         f"least violating candidate (violation {least.violation:.3g}; {elapsed:.0f} s since the "
                         "search began)")  # fmt: skip
            continue
        blind_violation = math.inf
        index = feasible[0]
        best = problem.history[index]
        screened.add(index)
        # the screen at every configuration of every arm (ρ and the exact loop-at-a-time margins): the cheap part
        # of the full verification, which only a candidate that passes it gets
        screen = {name: found for name, found in problem.shortfalls(best.gains, problem.everywhere).items()
                  if found.short.size}  # fmt: skip
        verdicts = None
        which = "the worst " if screen else ""  # the screen's worst joins; the full verification's all
        if screen:
            found = {name: shortfall.worst(options.refinement_configurations) for name, shortfall in screen.items()}
            short_on = {name: shortfall.reasons(options.margins) for name, shortfall in screen.items()}
            counts = {name: int(shortfall.short.size) for name, shortfall in screen.items()}
        else:
            verdicts = _verify_all(problem, best.gains, verify_options)
            found = {name: _short_of(c) for name, c in verdicts.certificates.items()}
            found = {name: qs for name, qs in found.items() if qs}
            short_on = {name: [r for r in verdicts.certificates[name].reasons if "Lyapunov" not in r] for name in found}
            counts = {name: len(qs) for name, qs in found.items()}
        entry: dict[str, Any] = {
            "round": round_index, "rms_position_mm": best.rms_position_mm, "parameters": best.parameters,
            "short_on": short_on, "configurations_checked": problem.verify_set.count,
        }  # fmt: skip
        if found:
            added = problem.add_configurations(found)
            kept = problem.recheck(found)
            entry |= {"configurations_added": added, "candidates_still_feasible": kept,
                      "short_configurations": counts}  # fmt: skip
            refinement.append(entry)
            if progress:
                progress(f"{piece}, round {round_index + 1}: the best candidate "
                         f"({best.rms_position_mm:.3g} mm) falls short at "
                         + ", ".join(f"{plural(count, 'configuration')} on the {name} arm"
                                     for name, count in counts.items())
                         + f"; {which}{plural(added, 'configuration')} added, {plural(kept, 'candidate')} still "
                         f"{'passes' if kept == 1 else 'pass'} ({time.perf_counter() - started:.0f} s since the "
                         "search began)")  # fmt: skip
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
        assert verdicts is not None  # the screen passed everywhere, and so did the full verification
        # every arm's screen passes: the Lyapunov function, searched on every arm, decides
        lyapunov_tries += 1
        failed = verdicts.failing()
        entry |= {"screens_passed": True, "certified": not failed, "lyapunov_failed_on": failed,
                  "lyapunov_routes": {n: c.lyapunov.route for n, c in verdicts.certificates.items()}}  # fmt: skip
        refinement.append(entry)
        if progress:
            progress(f"{piece}, round {round_index + 1}: the best candidate ({best.rms_position_mm:.3g} mm)"
                     f" passes every screen on every arm; {'not certified' if failed else 'CERTIFIED on every arm'} "
                     f"({time.perf_counter() - started:.0f} s since the search began)")  # fmt: skip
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
    """A search of at most ``evaluations`` candidates from ``x0`` (logarithms) with the problem's optimiser:
    Nelder–Mead (``minimize``, scipy's), its first simplex ``step`` along each parameter; or CMA-ES
    (:func:`_cma_search`), its first mean ``x0`` shifted by ``step`` when it is negative (towards gentler gains) and
    its spread ``|step|``."""
    if problem.options.optimizer == "cma":
        _cma_search(problem, x0 + min(step, 0.0), abs(step), evaluations)
        return
    simplex = np.vstack([x0] + [x0 + step * e for e in np.eye(x0.size)])
    minimize(
        lambda x: problem.evaluate(x).objective, x0, method="Nelder-Mead",
        options={"maxfev": evaluations, "initial_simplex": simplex, "xatol": xatol, "fatol": 2e-6},
    )  # fmt: skip


def _cma_search(problem: Problem, mean: np.ndarray, spread: float, evaluations: int) -> None:
    """CMA-ES (Hansen's ``cma``) from ``mean`` with step size ``spread`` (logarithms), whole generations only, so
    that it evaluates at most ``evaluations`` candidates (the population is cut to the budget when one default
    generation would not fit). Its samples come from a generator of its own, seeded from the options' seed and the
    candidates so far (numpy's global one is neither used nor reseeded), so that the same problem gives the same
    candidates on any worker, whatever else runs in that process."""
    import cma

    rng = np.random.default_rng([problem.options.seed & 0xFFFFFFFF, len(problem.history)])
    options = {"randn": lambda *shape: rng.standard_normal(shape), "seed": np.nan, "verbose": -9,
               "maxfevals": evaluations}  # fmt: skip
    strategy = cma.CMAEvolutionStrategy(mean, spread, options)
    if strategy.popsize > evaluations:  # one generation of cma's default population would not fit
        strategy = cma.CMAEvolutionStrategy(mean, spread, options | {"popsize": max(2, evaluations)})
    used = 0
    while not strategy.stop() and used + strategy.popsize <= evaluations:
        points = strategy.ask()
        strategy.tell(points, [problem.evaluate(np.asarray(x, dtype=float)).objective for x in points])
        used += len(points)
