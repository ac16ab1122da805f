"""Sampled-data checks: the loops as implemented, discretised, with python-control.

The certificate speaks of continuous time, where a larger γ is always better. A real PA10 runs the
RMRC at 10 ms and the PI either at the controller period (torque mode) or at 400 µs inside the
drives. This module checks every loop at its period, per axis and decoupled:

* the inner PI of joint j on a pure inertia ``M_jj`` (over the sampled range of the diagonal of
  M(q)), torque through a zero-order hold, the integrator by forward Euler
  (``ξ_{k+1} = ξ_k + T ṽ_k``, ``τ_k = K_p ṽ_k + K_i ξ_k``) and a computation delay of
  ``delay_steps`` samples::

      L_j(z) = (K_p/M) T (z - 1 + α T) / ((z - 1)^2 z^d),   α = K_i/K_p;

* the RMRC loop of task coordinate i with an ideal inner loop, ``L_i(z) = k_i T / ((z - 1) z^d)``,
  and, when the PI runs at the controller period, in cascade with the slowest joint's inner
  closed loop ``k_i T / (z - 1) · T_j(z)`` (the delay is counted once: v_d and τ are computed from
  the same sample, and T_j already contains it).

A loop passes when it is stable, stays stable with its gain multiplied or divided by the required
gain margin, and has the required phase margin. Decoupling the joints (ignoring the off-diagonal
terms of M and the coupling through J) is an approximation, stated in every report.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class MarginRequirement:
    """Required robustness of every sampled loop.

    Attributes:
        gain_margin: The loop must stay stable with its gain multiplied and divided by this (> 1).
        phase_margin_deg: Smallest phase margin [deg] at the gain crossover(s).
    """

    gain_margin: float = 2.0
    phase_margin_deg: float = 30.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gain_margin) and self.gain_margin > 1):
            raise InputError("gain_margin", self.gain_margin, "a number > 1")
        if not (0 <= self.phase_margin_deg < 90):
            raise InputError("phase_margin_deg", self.phase_margin_deg, "a number in [0, 90) [deg]")


def pi_loop(ratio_per_s: float, alpha_per_s: float, period_s: float, delay_steps: int = 1) -> control.TransferFunction:
    """Open loop L(z) of a discrete PI on a pure inertia, normalised by M (``ratio = K_p / M`` [1/s]).

    With ``alpha = 0`` it is the P controller. See the module docstring for the law.
    """
    T = period_s
    numerator = ratio_per_s * T * np.array([1.0, -1.0 + alpha_per_s * T])
    denominator = np.polymul([1.0, -2.0, 1.0], np.concatenate([[1.0], np.zeros(delay_steps)]))
    if alpha_per_s == 0:
        numerator = np.array([ratio_per_s * T])
        denominator = np.polymul([1.0, -1.0], np.concatenate([[1.0], np.zeros(delay_steps)]))
    return control.tf(numerator, denominator, T)


def rmrc_loop(
    gain_per_s: float, period_s: float, delay_steps: int = 1, inner: control.TransferFunction | None = None
) -> control.TransferFunction:
    """Open loop of one RMRC task coordinate: ``k T / ((z - 1) z^d)``, times an inner closed loop."""
    T = period_s
    loop = control.tf([gain_per_s * T], np.polymul([1.0, -1.0], np.concatenate([[1.0], np.zeros(delay_steps)])), T)
    return loop if inner is None else loop * inner


def inner_closed_loop(
    ratio_per_s: float, alpha_per_s: float, period_s: float, delay_steps: int = 1
) -> control.TransferFunction:
    """Closed inner loop from the velocity reference to the joint velocity, ``L / (1 + L)``."""
    return control.feedback(pi_loop(ratio_per_s, alpha_per_s, period_s, delay_steps), 1)


@dataclass(frozen=True)
class LoopCheck:
    """Stability and margins of one sampled loop.

    Attributes:
        stable: All closed-loop poles strictly inside the unit circle.
        spectral_radius: Largest closed-loop pole magnitude.
        gain_margin_ok: Still stable with the gain times and divided by the required margin.
        gain_margin: Smallest gain factor at a -180° crossing, from the frequency response (inf if none).
        phase_margin_deg: Smallest phase margin [deg] over the gain crossovers (inf if none).
        ok: Everything required holds.
    """

    stable: bool
    spectral_radius: float
    gain_margin_ok: bool
    gain_margin: float
    phase_margin_deg: float
    ok: bool
    poles: tuple[complex, ...] = ()

    def to_json(self) -> dict[str, Any]:
        def finite(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        return {
            "stable": self.stable,
            "spectral_radius": self.spectral_radius,
            "gain_margin_ok": self.gain_margin_ok,
            "gain_margin": finite(self.gain_margin),
            "phase_margin_deg": finite(self.phase_margin_deg),
            "ok": self.ok,
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
        }


def _spectral_radius(loop: control.TransferFunction) -> float:
    poles = control.feedback(loop, 1).poles()
    return float(np.max(np.abs(poles))) if poles.size else 0.0


def _closed_loop_radius(loop: control.TransferFunction, factor: float = 1.0) -> float:
    """Largest root magnitude of den + factor * num (the closed loop's poles), by numpy."""
    num, den = loop.num[0][0], loop.den[0][0]
    characteristic = np.polyadd(den, factor * num)
    roots = np.roots(characteristic)
    return float(np.max(np.abs(roots))) if roots.size else 0.0


def _gain_robust(loop: control.TransferFunction, requirement: MarginRequirement) -> bool:
    return all(
        _closed_loop_radius(loop, factor) < 1.0
        for factor in (1.0, requirement.gain_margin, 1 / requirement.gain_margin)
    )


def margins(loop: control.TransferFunction, points: int = 4000) -> tuple[float, float]:
    """Gain margin and phase margin [deg] from the loop's frequency response (python-control evaluation).

    The response is evaluated on a log grid from 1e-7/T to the Nyquist frequency π/T; crossovers are
    located where |L| crosses 1 (phase, unwrapped from the lowest frequency) and where the phase
    crosses -180° + k 360° (gain). python-control's ``stability_margins`` misses the very-low-frequency
    crossovers of PI loops with slow integrators, hence this dense evaluation. Returns ``inf`` where
    there is no crossover.
    """
    T = loop.dt
    omega = np.logspace(-7, math.log10(math.pi), points) / T
    response = np.atleast_1d(np.squeeze(loop(np.exp(1j * omega * T))))
    magnitude = np.abs(response)
    phase = np.degrees(np.unwrap(np.angle(response)))
    phase_margin = math.inf
    above = magnitude > 1.0
    for i in np.flatnonzero(above[:-1] != above[1:]):
        w = (1.0 - magnitude[i]) / (magnitude[i + 1] - magnitude[i])
        crossing = phase[i] + w * (phase[i + 1] - phase[i])
        margin = (crossing + 180.0) % 360.0  # distance above -180 deg, in (-180, 180]
        phase_margin = min(phase_margin, margin - 360.0 if margin > 180.0 else margin)
    gain_margin = math.inf
    wrapped = (phase + 180.0) % 360.0 - 180.0  # -180 deg maps to the wrap point
    for i in np.flatnonzero(np.abs(np.diff(wrapped)) > 180.0):
        level = 0.5 * (magnitude[i] + magnitude[i + 1])
        if level > 0:
            gain_margin = min(gain_margin, 1.0 / level)
    return gain_margin, phase_margin


def check_loop(loop: control.TransferFunction, requirement: MarginRequirement) -> LoopCheck:
    """Closed-loop poles (python-control), gain-margin robustness both ways, and the phase margin."""
    poles = control.feedback(loop, 1).poles()
    radius = float(np.max(np.abs(poles))) if poles.size else 0.0
    stable = radius < 1.0
    robust = stable and _gain_robust(loop, requirement)
    gm_value, pm_value = margins(loop)
    ok = bool(robust and pm_value >= requirement.phase_margin_deg)
    return LoopCheck(bool(stable), radius, bool(robust), gm_value, pm_value, ok, tuple(complex(p) for p in poles))


def _pi_polynomials(gain: float, zero: float, delay_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of the normalised PI loop: ``gain (z - 1 + zero) / ((z - 1)^2 z^d)``."""
    return gain * np.array([1.0, zero - 1.0]), np.polymul(
        [1.0, -2.0, 1.0], np.concatenate([[1.0], np.zeros(delay_steps)])
    )


@functools.lru_cache(maxsize=256)
def _normalised_pi_interval(
    zero: float, delay_steps: int, gain_margin: float, phase_margin_deg: float
) -> tuple[float, float] | None:
    """Interval of ``K_p T / M`` for which the PI loop with ``α T = zero`` passes (period-free).

    The loop depends on ``K_p T / M`` and ``α T`` only, so one table serves every period. Scan on a
    log grid with numpy roots (gain-margin robustness), then python-control's phase margin on the
    robust points; both edges refined by bisection with the full check.
    """
    requirement = MarginRequirement(gain_margin, phase_margin_deg)

    def robust(gain: float) -> bool:
        num, den = _pi_polynomials(gain, zero, delay_steps)
        return all(
            float(np.max(np.abs(np.roots(np.polyadd(den, f * num))))) < 1.0
            for f in (1.0, gain_margin, 1.0 / gain_margin)
        )

    def full(gain: float) -> bool:
        num, den = _pi_polynomials(gain, zero, delay_steps)
        return robust(gain) and check_loop(control.tf(num, den, 1.0), requirement).ok

    grid = np.logspace(-4, 1, 51)
    passing = [g for g in grid if robust(g) and full(g)]
    if not passing:
        return None
    low, high = passing[0], passing[-1]

    def edge(inside: float, outside: float) -> float:
        for _ in range(24):
            middle = math.sqrt(inside * outside)
            inside, outside = (middle, outside) if full(middle) else (inside, middle)
        return inside

    index_low, index_high = int(np.searchsorted(grid, low)), int(np.searchsorted(grid, high))
    if index_low > 0:
        low = edge(low, grid[index_low - 1])
    if index_high < len(grid) - 1:
        high = edge(high, grid[index_high + 1])
    return float(low), float(high)


def pi_ratio_interval(
    alpha_per_s: float, period_s: float, delay_steps: int, requirement: MarginRequirement
) -> tuple[float, float] | None:
    """The interval of ``K_p / M`` [1/s] for which the PI loop passes :func:`check_loop`, or None.

    Too little gain leaves the integrator's phase lag uncovered, too much meets the delay.
    """
    interval = _normalised_pi_interval(
        round(alpha_per_s * period_s, 12), delay_steps, requirement.gain_margin, requirement.phase_margin_deg
    )
    return None if interval is None else (interval[0] / period_s, interval[1] / period_s)


def rmrc_gain_limit(period_s: float, delay_steps: int, requirement: MarginRequirement) -> float:
    """Largest RMRC gain k [1/s] for which ``k T / ((z - 1) z^d)`` passes :func:`check_loop`."""
    T = period_s
    inside, outside = 1e-6 / T, 10.0 / T
    if not check_loop(rmrc_loop(inside, T, delay_steps), requirement).ok:
        return 0.0
    for _ in range(60):
        middle = math.sqrt(inside * outside)
        if check_loop(rmrc_loop(middle, T, delay_steps), requirement).ok:
            inside = middle
        else:
            outside = middle
    return float(inside)


def slowest_inner_loop(
    Kp: np.ndarray, Ki: np.ndarray, inertia_min: np.ndarray, inertia_max: np.ndarray, period_s: float, delay_steps: int
) -> control.TransferFunction | None:
    """The stable inner closed loop with the largest pole magnitude over joints and inertia extremes."""
    slowest, slowest_radius = None, -1.0
    for j in range(Kp.size):
        alpha = float(Ki[j] / Kp[j])
        for inertia in (inertia_min[j], inertia_max[j]):
            loop = pi_loop(float(Kp[j] / inertia), alpha, period_s, delay_steps)
            radius = _spectral_radius(loop)
            if slowest_radius < radius < 1.0:
                slowest, slowest_radius = control.feedback(loop, 1), radius
    return slowest


@dataclass(frozen=True)
class SampledDataReport:
    """Every loop of a gain set as implemented.

    Attributes:
        inner: Per joint, the checks at the smallest and the largest M_jj (None when the PI gains
            are unknown, as for the PA10 drives' internal PI).
        outer: Per task coordinate, the RMRC check (ideal inner loop, and in cascade when the PI
            runs at the controller period).
        ok: Every assessed loop passes.
    """

    requirement: MarginRequirement
    controller_period_s: float
    inner_period_s: float
    delay_steps: int
    inner: tuple[dict[str, Any], ...] | None
    outer: tuple[dict[str, Any], ...]
    ok: bool
    statement: str = field(
        default="decoupled per-axis analysis: off-diagonal inertia and Jacobian coupling are neglected"
    )

    def failing_joints(self) -> list[int]:
        """1-based joints whose inner loop fails."""
        if self.inner is None:
            return []
        return [j + 1 for j, record in enumerate(self.inner) if not record["ok"]]

    def to_json(self) -> dict[str, Any]:
        return {
            "requirement": {
                "gain_margin": self.requirement.gain_margin,
                "phase_margin_deg": self.requirement.phase_margin_deg,
            },
            "controller_period_s": self.controller_period_s,
            "inner_period_s": self.inner_period_s,
            "delay_steps": self.delay_steps,
            "inner": None if self.inner is None else [dict(r) for r in self.inner],
            "outer": [dict(r) for r in self.outer],
            "ok": self.ok,
            "statement": self.statement,
        }


def assess_loops(
    K: np.ndarray,
    Kp: np.ndarray | None,
    Ki: np.ndarray | None,
    inertia_min: np.ndarray,
    inertia_max: np.ndarray,
    controller_period_s: float,
    inner_period_s: float,
    requirement: MarginRequirement | None = None,
    delay_steps: int = 1,
) -> SampledDataReport:
    """Check every loop of a gain set (see the module docstring).

    Args:
        K: Outer gain [1/s], (m, m); its diagonal is used (decoupled task coordinates).
        Kp, Ki: PI gains (n,) [N m s/rad], [N m/rad], or None when unknown.
        inertia_min, inertia_max: Range of M_jj [kg m^2], (n,).
        controller_period_s, inner_period_s: Sampling periods [s].
        requirement: Margins; default :class:`MarginRequirement`.
        delay_steps: Computation delay of every loop [samples].
    """
    requirement = requirement or MarginRequirement()
    inner: list[dict[str, Any]] | None = None
    slowest: control.TransferFunction | None = None
    if Kp is not None and Ki is not None:
        inner = []
        for j in range(Kp.size):
            alpha = float(Ki[j] / Kp[j])
            checks = {
                label: check_loop(pi_loop(float(Kp[j] / inertia), alpha, inner_period_s, delay_steps), requirement)
                for label, inertia in (("at_M_min", inertia_min[j]), ("at_M_max", inertia_max[j]))
            }
            inner.append(
                {
                    "joint": j + 1,
                    "Kp_over_M_per_s": [float(Kp[j] / inertia_max[j]), float(Kp[j] / inertia_min[j])],
                    "alpha_per_s": alpha,
                    "at_M_min": checks["at_M_min"].to_json(),
                    "at_M_max": checks["at_M_max"].to_json(),
                    "ok": checks["at_M_min"].ok and checks["at_M_max"].ok,
                }
            )
        slowest = slowest_inner_loop(Kp, Ki, inertia_min, inertia_max, inner_period_s, delay_steps)
    cascade = inner is not None and math.isclose(inner_period_s, controller_period_s) and slowest is not None
    outer = []
    for i, gain in enumerate(np.diag(K)):
        ideal = check_loop(rmrc_loop(float(gain), controller_period_s, delay_steps), requirement)
        record: dict[str, Any] = {"coordinate": i + 1, "K_per_s": float(gain), "ideal_inner": ideal.to_json()}
        ok = ideal.ok
        if cascade:
            # One delay in all: v_d and τ come from the same sample; the inner closed loop already holds it.
            with_inner = check_loop(rmrc_loop(float(gain), controller_period_s, 0, slowest), requirement)
            record["with_slowest_inner"] = with_inner.to_json()
            ok = ok and with_inner.ok
        record["ok"] = ok
        outer.append(record)
    all_ok = all(r["ok"] for r in outer) and (inner is None or all(r["ok"] for r in inner))
    return SampledDataReport(
        requirement, controller_period_s, inner_period_s, delay_steps,
        None if inner is None else tuple(inner), tuple(outer), bool(all_ok),
    )  # fmt: skip
