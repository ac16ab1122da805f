"""Benchmark of the exact loop-at-a-time margins on the tracking synthesis' hot path, against the implementation
before their speed-up (copied below as the baseline, measured in the same run).

    python bench/bench_margins.py [--samples 20000] [--repeats 5] [--per-arm 200]

On the PA10-7CE with the task paper_line, one BLAS thread (set before numpy loads), for case A
(``x = log([12, 20, 6, 2, 2])``, a gentle candidate) and case B (``x = log([13, 16])``): the tracking problem with
``--per-arm`` of its verification configurations added to each of the four arms (about 800 configurations in
all), and what ``Problem.constraints`` does for its margins there, per arm: the loops' eigen-decomposition
(``LoopEigen.of``, shared by the breaking points that live in the loop), then
``loop_margins(points, disk=False, confirm=False, eigen=...)`` of every breaking point but the drive torque (which
``fixed_margins`` computes once per plant) at the stable configurations. Printed per case:

1. the toolkit: that work, best of ``--repeats`` (process CPU time), per configuration;
2. the baseline: the same with the old ``sensitivity``/``diagonal``/``channel_terms``/``_refine``/``loop_margins``
   (the same LAPACK eigen-decomposition and V⁻¹), interleaved with the toolkit's repeats; and the ratio;
3. the same two without the eigen-decomposition (loop_margins with V⁻¹ and the sensitivity, given the loops'
   eigenvalues and vectors), the part this speed-up changed;
4. the largest relative differences of the smallest gain and phase margins per configuration, of every channel's
   gain and phase margins, and whether the same crossovers were found (the same channels with none);
5. ``Problem.constraints(gains)`` itself (wall time, plants cached), once.

The machine may be shared: process CPU time, best of the repeats, interleaved so that both see the same load.
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_name] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pa10_tuning.bounds import SamplingOptions, compute_model_bounds  # noqa: E402
from pa10_tuning.certificates import linear  # noqa: E402
from pa10_tuning.certificates.linear import frequency, margins  # noqa: E402
from pa10_tuning.robot import load_robot  # noqa: E402
from pa10_tuning.task import load_task  # noqa: E402
from pa10_tuning.tracking import TrackingOptions  # noqa: E402
from pa10_tuning.tracking.problem import Problem  # noqa: E402

# --- the baseline: frequency.py and margins.py before the speed-up (disk=False, confirm=False) --------------------


class BaselineSensitivity:
    """The old ``Sensitivity``: the parts ``loop_margins(disk=False, confirm=False)`` uses."""

    def __init__(self, poles: np.ndarray, left: np.ndarray, right: np.ndarray, schur: dict, eigenvalues: np.ndarray):
        self.poles, self.left, self.right, self.schur, self.eigenvalues = poles, left, right, schur, eigenvalues

    @property
    def count(self) -> int:
        return int(self.poles.shape[0])

    def diagonal(self, omega: np.ndarray, resolvent: np.ndarray | None = None) -> np.ndarray:
        z = np.exp(1j * omega)
        residues = self.left.transpose(0, 2, 1) * self.right
        if resolvent is None:
            resolvent = baseline_resolvent(self.poles, omega)
        values = 1.0 + resolvent @ residues
        for k, form in self.schur.items():
            values[k] = np.diagonal(frequency._schur_response(form, z[k]), axis1=1, axis2=2)
        return values

    def channel_residues(self, rows: np.ndarray, channels: np.ndarray) -> np.ndarray:
        return self.left[rows, channels, :] * self.right[rows, :, channels]  # type: ignore[no-any-return]

    def channel_terms(
        self, rows: np.ndarray, channels: np.ndarray, omega: np.ndarray, residues: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        z = np.exp(1j * omega)
        inverse = 1.0 / (z[:, None] - self.poles[rows])
        weighted = residues * inverse
        value = 1.0 + np.sum(weighted, axis=1)
        derivative = -1j * z * np.sum(weighted * inverse, axis=1)
        magnitude = 1.0 + np.sum(np.abs(weighted), axis=1)
        for k, form in self.schur.items():
            for r in np.nonzero(rows == k)[0]:
                first, second = frequency._schur_response(form, z[r : r + 1], derivative=True)
                value[r] = first[0, channels[r], channels[r]]
                derivative[r] = 1j * z[r] * second[0, channels[r], channels[r]]
                magnitude[r] = 1.0 + abs(value[r])
        return value, derivative, magnitude

    def significant_poles(self, count: int) -> np.ndarray:
        order = np.argsort(np.abs(1.0 - np.abs(self.poles)), axis=1)[:, :count]
        return np.take_along_axis(self.poles, order, axis=1)


def baseline_resolvent(poles: np.ndarray, omega: np.ndarray) -> np.ndarray:
    return 1.0 / (np.exp(1j * omega)[:, :, None] - poles[:, None, :])  # type: ignore[no-any-return]


def baseline_sensitivity(points: Sequence[linear.BreakingPoint], eigen: linear.LoopEigen | None) -> Any:
    A = np.array([p.A for p in points])
    B = frequency._stack([p.B for p in points]).astype(complex)
    C = frequency._stack([p.C for p in points])
    if eigen is None:
        eigen = linear.LoopEigen.of(A)
    poles, vectors = eigen.values, eigen.vectors
    schur: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    inverse, condition = eigen.inverse, eigen.condition
    right = inverse @ B
    left = C @ vectors
    structural = np.zeros(poles.shape, dtype=bool)
    if points[0].marginal:
        structural = np.abs(np.abs(poles) - 1.0) < frequency.STRUCTURAL_TOLERANCE
    eigenvalues = poles
    poles = np.where(structural, 0.0, poles)
    left = np.where(structural[:, None, :], 0.0, left)
    right = np.where(structural[:, :, None], 0.0, right)
    for k in np.nonzero(~np.isfinite(condition) | (condition > frequency.CONDITION_LIMIT))[0]:
        T, Q = scipy.linalg.schur(A[k].astype(complex), output="complex")
        schur[int(k)] = (T, Q.conj().T @ B[k], C[k] @ Q)
        left[k], right[k] = 0.0, 0.0
    return BaselineSensitivity(poles, left, right, schur, eigenvalues)


def baseline_refine(
    response: Any, rows: np.ndarray, channels: np.ndarray, low: np.ndarray, high: np.ndarray, real: bool,
    f_low: np.ndarray, f_high: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    def part(value: np.ndarray) -> np.ndarray:
        return value.real - 0.5 if real else value.imag

    residues = response.channel_residues(rows, channels)
    a, b, fa, fb = low.copy(), high.copy(), f_low.copy(), f_high.copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        x = a - fa * (b - a) / (fb - fa)
    x = np.where(np.isfinite(x) & (x > a) & (x < b), x, 0.5 * (a + b))
    active = np.arange(rows.size)
    for _ in range(60):
        if not active.size:
            break
        value, derivative, magnitude = response.channel_terms(rows[active], channels[active], x[active],
                                                              residues[active])  # fmt: skip
        fx, dfx = part(value), (derivative.real if real else derivative.imag)
        xa, aa, ba, faa, fba = x[active], a[active], b[active], fa[active], fb[active]
        same = np.signbit(fx) == np.signbit(faa)
        aa, faa, ba, fba = (np.where(same, xa, aa), np.where(same, fx, 0.5 * faa), np.where(same, ba, xa),
                            np.where(same, 0.5 * fba, fx))  # fmt: skip
        with np.errstate(divide="ignore", invalid="ignore"):
            step = xa - fx / dfx
            secant = aa - faa * (ba - aa) / (fba - faa)
        inside = np.isfinite(step) & (step >= aa) & (step <= ba)
        fallback = np.where(np.isfinite(secant) & (secant > aa) & (secant < ba), secant, 0.5 * (aa + ba))
        new = np.where(inside, step, fallback)
        done = ((np.abs(new - xa) <= 1e-13 * np.maximum(1.0, xa)) | (ba - aa <= 1e-14 * np.maximum(1.0, ba))
                | (np.abs(fx) <= margins.ROUND_OFF * magnitude))  # fmt: skip
        new = np.where(np.abs(fx) <= margins.ROUND_OFF * magnitude, xa, new)
        x[active], a[active], b[active], fa[active], fb[active] = new, aa, ba, faa, fba
        active = active[~done]
    return x, response.channel_terms(rows, channels, x, residues)[0]


def baseline_loop_margins(points: Sequence[linear.BreakingPoint], eigen: linear.LoopEigen | None) -> dict:
    """The old ``loop_margins(points, disk=False, confirm=False, eigen=eigen)``: gain_upper, gain_lower,
    phase_deg per (K, n), the unstable rows overwritten as there."""
    response = baseline_sensitivity(points, eigen)
    K, n = response.count, points[0].channels

    def grid() -> tuple[np.ndarray, np.ndarray]:
        omega = frequency.frequency_grid(
            response.significant_poles(min(margins.REFINED_POLES, response.poles.shape[1])),
            base=120, widths=(-3.0, -1.0, -0.3, 0.0, 0.3, 1.0, 3.0),
        )  # fmt: skip
        return omega, baseline_resolvent(response.poles, omega)

    omega, resolvent = grid() if eigen is None or points[0].marginal else eigen.shared("baseline grid", grid)
    values = response.diagonal(omega, resolvent)
    k, f, i = margins._crossings(values.imag)
    _, s_phase = baseline_refine(response, k, i, omega[k, f], omega[k, f + 1], False, values.imag[k, f, i],
                                 values.imag[k, f + 1, i])  # fmt: skip
    ends = response.diagonal(np.tile([0.0, math.pi], (K, 1)))
    k_end, f_end, i_end = np.nonzero(np.ones_like(ends, dtype=bool))
    k_all, i_all = np.concatenate([k, k_end]), np.concatenate([i, i_end])
    s_real = np.concatenate([s_phase.real, ends[k_end, f_end, i_end].real])
    with np.errstate(divide="ignore", invalid="ignore"):
        g = s_real / (s_real - 1.0)
    group = k_all * n + i_all
    up, down = g > 1.0, (g > 0.0) & (g < 1.0)
    upper, _ = margins._extreme(g[up], group[up], K * n, smallest=True)
    lower, at_lower = margins._extreme(g[down], group[down], K * n, smallest=False)
    lower = np.where(at_lower >= 0, lower, 0.0)
    shifted = values.real - 0.5
    k, f, i = margins._crossings(shifted)
    _, s_gain = baseline_refine(response, k, i, omega[k, f], omega[k, f + 1], True, shifted[k, f, i],
                                shifted[k, f + 1, i])  # fmt: skip
    with np.errstate(divide="ignore", invalid="ignore"):
        phase = np.degrees(np.abs(np.angle(s_gain / (s_gain - 1.0))))
    phase_margin, _ = margins._extreme(phase, k * n + i, K * n, smallest=True)
    radius = np.max(np.abs(response.eigenvalues), axis=1)
    unstable = (radius >= (1.0 + frequency.STRUCTURAL_TOLERANCE if points[0].marginal else 1.0))[:, None]
    return {"gain_upper": np.where(unstable, 1.0, upper.reshape(K, n)),
            "gain_lower": np.where(unstable, 1.0, lower.reshape(K, n)),
            "phase_deg": np.where(unstable, 0.0, phase_margin.reshape(K, n))}  # fmt: skip


# --- the measurement ------------------------------------------------------------------------------------------------


def _gain_margin(upper: np.ndarray, lower: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.minimum(upper, np.where(lower > 0, 1.0 / lower, np.inf))


def _work(problem: Problem, gains: Any) -> list[tuple[list[linear.FrozenLoop], np.ndarray]]:
    """Per arm: the loops at every configuration the constraints check margins at, and their A stacked."""
    work = []
    for name, arm in problem.arms.items():
        qs = list(problem.configurations) + problem.added[name]
        loops = linear.close_many(problem.cache.plants(arm, np.array(qs), problem.key), gains)
        work.append((loops, np.array([loop.A for loop in loops])))
    return work


def _margins_pass(work: list, compute: Callable, with_eigen: bool, decompositions: list | None) -> tuple[float, list]:
    """The constraints' margin work on every arm: (process CPU seconds, per breaking point (upper, lower, phase))."""
    results = []
    started = time.process_time()
    for index, (loops, A) in enumerate(work):
        if with_eigen:
            eigen = linear.LoopEigen.of(A)
            values, vectors = eigen.values, eigen.vectors
        else:
            values, vectors = decompositions[index]  # type: ignore[index]
        rows = np.nonzero(np.max(np.abs(values), axis=1) < 1.0)[0]
        shared = linear.LoopEigen(values[rows], vectors[rows])
        chosen = [loops[i] for i in rows]
        for name, point in chosen[0].breaking_points.items():
            if name == "drive torque":
                continue
            points = [loop.breaking_points[name] for loop in chosen]
            results.append(compute(points, shared if point.A is chosen[0].A else None))
    return time.process_time() - started, results


def _toolkit(points: Sequence[linear.BreakingPoint], eigen: linear.LoopEigen | None) -> dict:
    m = linear.loop_margins(points, disk=False, confirm=False, eigen=eigen)
    return {"gain_upper": m.gain_upper, "gain_lower": m.gain_lower, "phase_deg": m.phase_deg}


def _differences(new: list[dict], old: list[dict]) -> tuple[float, float, float, float, bool]:
    """Largest relative differences: smallest gain margin, smallest phase margin per configuration, every channel's
    gain margin and phase margin; and whether the channels without a crossover are the same."""
    worst = [0.0, 0.0, 0.0, 0.0]
    same = True
    for a, b in zip(new, old, strict=True):
        gain_a, gain_b = _gain_margin(a["gain_upper"], a["gain_lower"]), _gain_margin(b["gain_upper"], b["gain_lower"])
        pairs = ((gain_a.min(axis=1), gain_b.min(axis=1)), (a["phase_deg"].min(axis=1), b["phase_deg"].min(axis=1)),
                 (gain_a, gain_b), (a["phase_deg"], b["phase_deg"]))  # fmt: skip
        for position, (x, y) in enumerate(pairs):
            same &= bool(np.array_equal(np.isfinite(x), np.isfinite(y)))
            finite = np.isfinite(x) & np.isfinite(y) & (y != 0)
            if finite.any():
                worst[position] = max(worst[position], float(np.max(np.abs(x[finite] / y[finite] - 1.0))))
    return (*worst, same)  # type: ignore[return-value]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=20000, help="model-bound samples (as the synthesis)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--per-arm", type=int, default=200, help="verification configurations added per arm")
    args = parser.parse_args()

    robot, task = load_robot(), load_task("paper_line")
    bounds = compute_model_bounds(robot, options=SamplingOptions(args.samples, seed=0, progress=False))
    print(f"PA10-7CE, task paper_line, {args.samples} bound samples, one BLAS thread, best of {args.repeats} "
          "(process CPU time, toolkit and baseline interleaved)")  # fmt: skip
    for case, x in (("A", np.log([12.0, 20.0, 6.0, 2.0, 2.0])), ("B", np.log([13.0, 16.0]))):
        problem = Problem(robot, bounds, task, TrackingOptions(case=case, payload_kg=2.0))
        names, qs = list(problem.arms), problem.verify_set.all
        problem.add_configurations({n: list(qs[i::3][: args.per_arm]) for i, n in enumerate(names)})
        gains = problem.gains(x)
        problem.constraints(gains)  # the plants built and cached
        started = time.perf_counter()
        violation, radius, _ = problem.constraints(gains)
        constraints_s = time.perf_counter() - started
        work = _work(problem, gains)
        decompositions = []
        for _, A in work:
            eigen = linear.LoopEigen.of(A)
            decompositions.append((eigen.values, eigen.vectors))
        count = sum(len(loops) for loops, _ in work)
        rows = sum(int(np.sum(np.max(np.abs(v), axis=1) < 1.0)) for v, _ in decompositions)
        print(f"\ncase {case}: {count} configurations on {len(work)} arms ({rows} stable, their margins computed), "
              f"constraints: violation {violation:.4g}, ρ max {radius:.4f}")  # fmt: skip
        for with_eigen, label in ((True, "LoopEigen.of + loop_margins"), (False, "loop_margins (eigen given)")):
            best = {"toolkit": math.inf, "baseline": math.inf}
            outputs: dict[str, list] = {}
            for _ in range(args.repeats):
                for which, compute in (("toolkit", _toolkit), ("baseline", baseline_loop_margins)):
                    seconds, outputs[which] = _margins_pass(work, compute, with_eigen, decompositions)
                    best[which] = min(best[which], seconds)
            toolkit, baseline = (1e3 * best[w] / count for w in ("toolkit", "baseline"))
            print(f"  {label:28s} toolkit {toolkit:6.3f} ms CPU per configuration, baseline (old code) "
                  f"{baseline:6.3f} ms, ratio {baseline / toolkit:4.2f}")  # fmt: skip
        gain_min, phase_min, gain_all, phase_all, same = _differences(outputs["toolkit"], outputs["baseline"])
        print(f"  largest relative differences: smallest gain margin {gain_min:.1e}, smallest phase margin "
              f"{phase_min:.1e}; every channel: gain {gain_all:.1e}, phase {phase_all:.1e}; "
              f"the same crossovers found: {same}")  # fmt: skip
        print(f"  Problem.constraints (plants cached, toolkit): {constraints_s:.2f} s wall")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
