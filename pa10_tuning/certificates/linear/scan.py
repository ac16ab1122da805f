"""Margins by scanning the closed loop's eigenvalues: the certificate's first method, kept as the oracle of
:mod:`.margins` (its tests compare them) and as its fallback where a frequency-domain margin is not confirmed.

One channel is opened (``A = A_open + b c``). The gain interval is bracketed by doubling the channel's gain
factor g (and halving it) and bisected on the spectral radius of ``A_open + g b c``; the phase margin is the
first phase φ of a 5° scan at which ``A_open + e^{jφ} b c`` has an eigenvalue on or outside the unit circle,
bisected. Each margin costs tens of eigenvalue problems; a narrow window of instability between two scanned
values can be missed, which the frequency-domain margins do not.
"""

from __future__ import annotations

import math

import numpy as np

from .loop import BreakingPoint


def spectral_radius(A: np.ndarray) -> float:
    """Largest eigenvalue magnitude."""
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def gain_interval(
    A_open: np.ndarray, b: np.ndarray, c: np.ndarray, limit: float = 1e3, marginal: bool = False
) -> tuple[float, float]:
    """The factors (lower < 1 < upper) on one broken channel's gain at which the loop loses stability
    (0 and inf when it does not within [1/limit, limit]); by bisection on the closed loop's spectral radius,
    to 0.1 % in both directions.

    Args:
        marginal: The loop has structural modes on the unit circle whatever the gain (the drive loop with the
            outer loop open: the integrator state and the position it stiffens): ρ up to 1 + 1e-9 is stable.
    """
    threshold = 1.0 + 1e-9 if marginal else 1.0

    def unstable(g: float) -> bool:
        return spectral_radius(A_open + g * np.outer(b, c)) >= threshold

    def edge(stable_gain: float, unstable_gain: float) -> float:
        for _ in range(60):
            middle = math.sqrt(stable_gain * unstable_gain)
            if unstable(middle):
                unstable_gain = middle
            else:
                stable_gain = middle
            if max(stable_gain, unstable_gain) / min(stable_gain, unstable_gain) < 1.001:
                break
        return math.sqrt(stable_gain * unstable_gain)

    if unstable(1.0):
        return 1.0, 1.0
    upper, g = math.inf, 1.0
    while g < limit:
        if unstable(g * 2):
            upper = edge(g, g * 2)
            break
        g *= 2
    lower, g = 0.0, 1.0
    while g > 1 / limit:
        if unstable(g / 2):
            lower = edge(g, g / 2)
            break
        g /= 2
    return lower, upper


def phase_margin_deg(
    A_open: np.ndarray, b: np.ndarray, c: np.ndarray, marginal: bool = False, step_deg: float = 5.0
) -> float:
    """The phase margin [deg] of one broken channel: the smallest phase shift φ of its loop gain,
    ``A_open + e^{jφ} b c``, that puts a closed-loop pole on or outside the unit circle (inf if none up to 180°).

    This is the classical margin at the gain crossover where there is one, and stays right for loops that are
    unstable when opened (gravity) or have several crossovers. A coarse scan in ``step_deg`` finds the first
    unstable phase, a bisection refines it.
    """
    threshold = 1.0 + 1e-9 if marginal else 1.0
    feedback = np.outer(b, c).astype(complex)

    def unstable(phase_deg: float) -> bool:
        shift = complex(math.cos(math.radians(phase_deg)), math.sin(math.radians(phase_deg)))
        return float(np.max(np.abs(np.linalg.eigvals(A_open + shift * feedback)))) >= threshold

    if unstable(0.0):
        return 0.0
    stable_phase = 0.0
    phase = step_deg
    while phase <= 180.0 + 1e-9:
        if unstable(phase):
            low, high = stable_phase, phase
            for _ in range(12):
                middle = 0.5 * (low + high)
                if unstable(middle):
                    high = middle
                else:
                    low = middle
            return 0.5 * (low + high)
        stable_phase, phase = phase, phase + step_deg
    return math.inf


def scan_point(point: BreakingPoint) -> np.ndarray:
    """The scan's ``(lower, upper, phase margin [deg])`` of every channel of ``point``, (n, 3)."""
    rows = []
    for i in range(point.channels):
        A_open, b, c = point.opened(i)
        lower, upper = gain_interval(A_open, b, c, marginal=point.marginal)
        rows.append((lower, upper, phase_margin_deg(A_open, b, c, marginal=point.marginal)))
    return np.array(rows, dtype=float)
