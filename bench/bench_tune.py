"""Benchmark of the tune stage on the PA10 default against a bare random search.

    python bench/bench_tune.py [--samples 100000] [--baseline-budget-s 60] [--workers W] [--skip-tracking]
        [--skip-proposition1] [--per-joint-budget 300] [--skip-per-joint]

Tracking synthesis (``--objective tracking``, the default), for each case: the wall time of
``synthesize_tracking`` (Nelder–Mead on the simulated tracking under the frozen-configuration constraints, the
constraint-generation rounds and the full verification on four arms), then a bare random search over the same
parameter box (log-uniform, a factor 4 around the simplex's start) scored by the same checks (the same
:meth:`Problem.evaluate`: constraints, with the configurations the toolkit's rounds added, then the
simulation), for the same number of candidates; the best score each reached and the time ratio. The random
search's best is not verified in full: its score is what the toolkit's recommended set is compared with.

Per-joint Case A (``--parametrisation per-joint``: a bandwidth and an integral ratio per joint, 16 parameters with
K): the synthesis with Nelder–Mead and with CMA-ES on the same budget of candidates per search
(``--per-joint-budget``), each its wall time, candidates, the payload it is certified with and the recommended
RMS(p̃); the shared 5-parameter search with the same budget beside them.

Proposition 1 synthesis (``--objective ultimate-bound``):
Prints, from one run: the wall time of ``synthesize`` (SDP bounds, Ipopt programs, re-certification)
on the PA10-7CE with the default task; then a bare random search that draws implementable gain sets
(log-uniform inside the same sampled-data limits) and scores each with the same certificate code,
until it matches the toolkit's recommended set or exhausts its time budget; and the time ratio.

Quality of an implementable set: 1/gap when (39) holds, else the (39) ratio λmin(K) k_p/(k_J^2/4)
(larger is closer to certification).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pa10_tuning.bounds import SamplingOptions, compute_model_bounds
from pa10_tuning.certificate import Certificate, CertificateOptions, certify
from pa10_tuning.gains import GainSet
from pa10_tuning.robot import load_robot
from pa10_tuning.sampled_data import assess_loops
from pa10_tuning.synthesis import Limits, SynthesisOptions, effort_radius, effort_use, synthesize
from pa10_tuning.task import load_task


def quality(certificate: Certificate) -> float:
    if certificate.gap is not None and math.isfinite(certificate.gap):
        return 1.0 / certificate.gap
    eq39 = certificate.conditions.get("eq39")
    return 0.0 if eq39 is None else min(1.0, eq39.rhs / eq39.lhs) * 1e-30


def tracking(robot, bounds, task, seed: int, workers: int | None) -> None:
    """The tracking synthesis of each case (its payloads' pieces on ``workers`` Dask workers) against a random
    search with as many candidates, in this process."""
    from pa10_tuning.cluster import describe_executor, executor_for
    from pa10_tuning.tracking import Problem, TrackingOptions, synthesize_tracking

    for case in ("A", "B"):
        with executor_for(workers) as executor:
            where = describe_executor(executor)
            started = time.perf_counter()
            result = synthesize_tracking(robot, bounds, task, TrackingOptions(case=case), executor=executor)
            toolkit_s = time.perf_counter() - started
        best = result.recommended.objective if result.recommended is not None else math.inf
        problem = Problem(robot, bounds, task, TrackingOptions(case=case, payload_kg=result.options.payload_kg))
        problem.add_configurations(result.added_configurations)  # type: ignore[arg-type]  # lists of angles
        rng = np.random.default_rng(seed)
        start = problem.start()
        started = time.perf_counter()
        random_best = math.inf
        for _ in range(result.evaluations):
            random_best = min(
                random_best, problem.evaluate(start + rng.uniform(-math.log(4), math.log(4), start.size)).objective
            )
        baseline_s = time.perf_counter() - started
        # the objective RMS(p̃) + w RMS(φ̃) [m]; an infeasible candidate scores 0.5 or more
        score = lambda v: f"objective {1e3 * v:.4g} mm" if v < 0.5 else "no feasible candidate"  # noqa: E731
        verdict = "certified on every arm" if result.certified else "not certified"
        print(
            f"tracking synthesis, case {case} ({result.evaluations} candidates, payload "
            f"{result.options.payload_kg:g} kg, on {where}): {toolkit_s:8.1f} s, recommended "
            f"{score(best)}, RMS(p̃) {result.recommended.rms_position_mm if result.recommended else math.nan:.4g} mm "
            f"({verdict})"
        )
        print(f"bare random search, same box and checks, as many: {baseline_s:8.1f} s, best {score(random_best)}")
        print(
            f"ratio baseline time / toolkit time: {baseline_s / toolkit_s:.2f}"
            " (the toolkit's time includes the full verification of its recommended set)"
        )


def per_joint(robot, bounds, task, workers: int | None, budget: int) -> None:
    """Case A's synthesis over 16 parameters with each optimiser, and over the shared 5, on one budget."""
    from pa10_tuning.cluster import describe_executor, executor_for
    from pa10_tuning.tracking import TrackingOptions, synthesize_tracking

    runs = (("shared", "nelder-mead"), ("per-joint", "nelder-mead"), ("per-joint", "cma"))
    for parametrisation, optimizer in runs:
        options = TrackingOptions(case="A", evaluations=budget, parametrisation=parametrisation, optimizer=optimizer)
        with executor_for(workers) as executor:
            where = describe_executor(executor)
            started = time.perf_counter()
            result = synthesize_tracking(robot, bounds, task, options, executor=executor)
            seconds = time.perf_counter() - started
        rms = result.recommended.rms_position_mm if result.recommended is not None else math.nan
        verdict = "certified on every arm" if result.certified else "not certified"
        print(f"case A, {parametrisation} parameters, {optimizer}, budget {budget} (on {where}): {seconds:8.1f} s, "
              f"{result.evaluations} candidates kept, payload {result.options.payload_kg:g} kg, RMS(p̃) {rms:.4g} mm "
              f"({verdict})")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100_000, help="bounds samples (not timed)")
    parser.add_argument("--baseline-budget-s", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--skip-tracking", action="store_true")
    parser.add_argument("--workers", type=int, default=None, help="Dask workers of the tracking synthesis")
    parser.add_argument("--skip-proposition1", action="store_true")
    parser.add_argument("--per-joint-budget", type=int, default=300, help="candidates of each per-joint search")
    parser.add_argument("--skip-per-joint", action="store_true")
    args = parser.parse_args()

    robot = load_robot("pa10_7ce")
    bounds = compute_model_bounds(robot, options=SamplingOptions(args.samples, seed=args.seed, progress=False))
    task = load_task("paper_line")
    if not args.skip_tracking:
        tracking(robot, bounds, task, args.seed, args.workers)
    if not args.skip_per_joint:
        per_joint(robot, bounds, task, args.workers, args.per_joint_budget)
    if args.skip_proposition1:
        return
    options = SynthesisOptions()

    started = time.perf_counter()
    result = synthesize(bounds, task, options)
    toolkit_s = time.perf_counter() - started
    target = quality(result.recommended.certificate) if result.recommended is not None else 0.0

    limits = Limits.compute(bounds, options)
    rng = np.random.default_rng(args.seed)
    n, m = robot.n_joints, robot.task_dim
    best, tried = 0.0, 0
    started = time.perf_counter()
    while time.perf_counter() - started < args.baseline_budget_s and best < target:
        log_alpha = rng.uniform(limits.log_alpha[0], limits.log_alpha[-1], n)
        low = np.exp(np.interp(log_alpha, limits.log_alpha, limits.log_ratio_low)) * limits.inertia_max
        high = np.exp(np.interp(log_alpha, limits.log_alpha, limits.log_ratio_high)) * limits.inertia_min
        Kp = np.exp(rng.uniform(np.log(np.minimum(low, high)), np.log(high)))
        K = np.diag(np.exp(rng.uniform(math.log(1e-2), math.log(limits.rmrc_gain_max), m)))
        gains = GainSet("random", K, Kp, np.exp(log_alpha) * Kp, "controller", 0.01, 0.01, 2.5)
        tried += 1
        report = assess_loops(K, gains.Kp, gains.Ki, limits.inertia_min, limits.inertia_max, 0.01, 0.01)
        if not report.ok:
            continue
        certificate = certify(bounds, task, gains, CertificateOptions())
        if np.all(effort_use(gains, effort_radius(certificate), limits.effort_Nm) <= 1.0):
            best = max(best, quality(certificate))
    baseline_s = time.perf_counter() - started

    print(f"toolkit synthesize (PA10-7CE, paper_line): {toolkit_s:8.2f} s, quality {target:.4g}")
    reached = "reached" if best >= target else "did NOT reach"
    print(f"bare random search ({tried} sets)        : {baseline_s:8.2f} s, quality {best:.4g} ({reached} it)")
    print(f"ratio baseline time / toolkit time       : {baseline_s / toolkit_s:8.2f}")


if __name__ == "__main__":
    main()
