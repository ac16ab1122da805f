"""Exact margins of every breaking point at every configuration, from the unit circle (docs/theory.md §15.3).

**Loop at a time.** With channel i opened and the others closed, the return ratio is
``L_i = 1/S_ii − 1`` (S the closed loop's sensitivity, :mod:`.frequency`). A closed-loop pole reaches the unit
circle at ``e^{jω}`` when the channel's gain is scaled by g with ``1 + g L_i(e^{jω}) = 0``, i.e.

* at a **phase crossover**, where S_ii is real (Im S_ii = 0), at ``g = S_ii/(S_ii − 1)``: the upper gain margin
  is the smallest such g above 1, the lower one the largest below 1 (loops unstable when opened, such as a
  joint under negative gravity stiffness, have one; ω = 0 and π are phase crossovers of every real loop);
* at a **gain crossover**, where |L_i| = 1, i.e. Re S_ii = 1/2, at the phase shift
  ``φ = arg(S_ii/(S_ii − 1))``: the phase margin is the smallest |φ|.

Since the loop is stable at g = 1 and φ = 0 (the spectral radius, checked first), nothing crosses the circle
between 1 and the nearest such g (or 0 and the nearest φ): these are the exact margins, with no Nyquist
encirclement count to take (the eigenvalues of the closed loop, which the spectral radius already gives,
are that count), for loops unstable when opened as for stable ones, with every crossover found. The
crossovers are bracketed on a grid refined around the lightly damped poles and solved by safeguarded Newton
steps on the exact derivative. The smallest gain and phase margins of every breaking point at every
configuration are then **confirmed** by the eigenvalues of the closed loop with that channel's gain scaled
(or phase-shifted): one lies on the unit circle at the crossover and none outside. A configuration where this
fails is rescanned with :mod:`.scan`.

**All channels at once.** The disk margin α of a breaking point, every channel perturbed together by one
complex factor in the disk of radius α/2 around 1 (skew 0), is at least ``1 / max_ω σ̄(S − I/2)``
(``S − I/2 = (S − T)/2``): the unstructured bound, a lower bound of the disk margin with independent
perturbations per channel (python-control's ``disk_margins`` computes that one through SLICOT's μ routine,
which needs slycot; for one channel both are equal). It guarantees the gain interval
``[(1 − α/2)/(1 + α/2), (1 + α/2)/(1 − α/2)]`` and the phase ``±2 atan(α/2)`` in every channel at once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .frequency import (
    LOWEST_FREQUENCY,
    STRUCTURAL_TOLERANCE,
    ChannelSums,
    LoopEigen,
    Sensitivity,
    frequency_grid,
    resolvent_of,
    sensitivity,
)
from .loop import BreakingPoint, FrozenLoop
from .plant import readonly
from .scan import scan_point

#: Poles per configuration around which the frequency grid of the loop-at-a-time margins is refined.
REFINED_POLES = 10
#: The disk margin's grid: logarithmic points, and poles around which it is refined.
DISK_BASE, DISK_POLES = 60, 8
#: A confirmed margin's eigenvalue lies within this of e^{jω}, and no eigenvalue beyond 1 + this.
CONFIRMATION_TOLERANCE = 1e-6


@dataclass(frozen=True, eq=False)
class Margins:
    """Margins of one breaking point at K configurations (rows) and its n channels (columns). Read-only arrays.

    Attributes:
        breaking_point: Its name; period_s: its sampling period [s].
        gain_upper: The factor > 1 on the channel's gain at which the loop loses stability (inf: none), (K, n).
        gain_lower: The factor < 1 at which it does (0: none), (K, n).
        gain_upper_frequency_rad_s, gain_lower_frequency_rad_s: Where the pole crosses the unit circle there,
            ω/period [rad/s] (nan: none), (K, n).
        phase_deg: The phase margin [deg] (inf: no gain crossover), (K, n); phase_frequency_rad_s: its gain
            crossover [rad/s].
        disk: The disk margin α, all channels at once (the unstructured bound), (K,); disk_frequency_rad_s: where.
        confirmed: The smallest gain and phase margins confirmed by the closed loop's eigenvalues, (K,).
        rescanned: Configurations whose margins come from the eigenvalue scan (the confirmation failed), (K,).
        spectral_radius: ρ of the breaking point's closed loop, (K,); where it is not below 1 (beyond 1 + 1e-9 for
            a marginal point) the loop is unstable and its margins are zero (gain factors 1, phase 0, α 0).
    """

    breaking_point: str
    period_s: float
    gain_upper: np.ndarray
    gain_upper_frequency_rad_s: np.ndarray
    gain_lower: np.ndarray
    gain_lower_frequency_rad_s: np.ndarray
    phase_deg: np.ndarray
    phase_frequency_rad_s: np.ndarray
    disk: np.ndarray
    disk_frequency_rad_s: np.ndarray
    confirmed: np.ndarray
    rescanned: np.ndarray
    spectral_radius: np.ndarray

    def __post_init__(self) -> None:
        for name in _ARRAYS:
            object.__setattr__(self, name, readonly(getattr(self, name)))

    @property
    def count(self) -> int:
        return int(self.gain_upper.shape[0])

    @property
    def gain_margin(self) -> np.ndarray:
        """The gain margin both ways, ``min(upper, 1/lower)``, (K, n)."""
        with np.errstate(divide="ignore"):
            return np.minimum(self.gain_upper, np.where(self.gain_lower > 0, 1.0 / self.gain_lower, np.inf))

    @property
    def smallest_gain(self) -> np.ndarray:
        """The smallest gain margin over the channels per configuration, (K,)."""
        return self.gain_margin.min(axis=1)

    @property
    def smallest_phase(self) -> np.ndarray:
        """The smallest phase margin [deg] over the channels per configuration, (K,)."""
        return self.phase_deg.min(axis=1)

    @property
    def disk_gain(self) -> np.ndarray:
        """The gain factor every channel may take at once (both ways), ``(1 + α/2)/(1 − α/2)``, (K,)."""
        with np.errstate(divide="ignore"):
            return np.where(self.disk < 2, (1 + self.disk / 2) / (1 - self.disk / 2), np.inf)

    @property
    def disk_phase_deg(self) -> np.ndarray:
        """The phase [deg] every channel may take at once, ``2 atan(α/2)``, (K,)."""
        return np.degrees(2 * np.arctan(self.disk / 2))

    def take(self, rows: Sequence[int] | np.ndarray) -> Margins:
        """The margins at the configurations ``rows``."""
        rows = np.asarray(rows, dtype=int)
        return Margins(self.breaking_point, self.period_s, *(getattr(self, name)[rows] for name in _ARRAYS))

    @staticmethod
    def join(parts: Sequence[Margins]) -> Margins:
        """The margins of several sets of configurations, in order."""
        first = parts[0]
        return Margins(first.breaking_point, first.period_s,
                       *(np.concatenate([getattr(p, name) for p in parts]) for name in _ARRAYS))  # fmt: skip

    def short(self, gain_margin: float, phase_margin_deg: float) -> np.ndarray:
        """Configurations where some channel's gain margin or phase margin is below the requirement, (K,)."""
        return (self.smallest_gain < gain_margin) | (self.smallest_phase < phase_margin_deg)


_ARRAYS = ("gain_upper", "gain_upper_frequency_rad_s", "gain_lower", "gain_lower_frequency_rad_s", "phase_deg",
           "phase_frequency_rad_s", "disk", "disk_frequency_rad_s", "confirmed", "rescanned",
           "spectral_radius")  # fmt: skip


def _crossings(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(config, frequency index, channel) of the sign changes of ``values`` (K, F, n) between f and f + 1."""
    sign = np.signbit(values)
    k, f, i = np.nonzero(sign[:, :-1, :] != sign[:, 1:, :])
    return k, f, i


#: A crossover's function value is zero to machine precision when it is below this fraction of the magnitude of
#: the terms it sums (:meth:`~.frequency.Sensitivity.channel_terms`).
ROUND_OFF = 4.0 * np.finfo(float).eps


def _refine(
    response: Sensitivity, rows: np.ndarray, channels: np.ndarray, low: np.ndarray, high: np.ndarray, real: bool,
    f_low: np.ndarray, f_high: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The roots of Im S_ii (``real`` False) or Re S_ii − 1/2 (True) in [low, high] [rad per sample], where the
    function is ``f_low`` and ``f_high`` (of opposite signs): from the secant's root, Newton steps on the exact
    derivative while they stay inside the bracket, else the Illinois variant of regula falsi. A root is done when
    the step or the bracket is at the precision of ω, or the function value at the round-off of the terms it sums.
    Returns (ω, S_ii(ω)).

    The rows' poles and residues are gathered once into contiguous arrays on reused buffers
    (:class:`~.frequency.ChannelSums`), and the state of the rows still iterating is compacted whenever some
    finish: each step evaluates those rows alone. S_ii at the roots is the last step's value where the root did not
    move after it."""

    def part(value: np.ndarray) -> np.ndarray:
        return value.real - 0.5 if real else value.imag

    sums = ChannelSums(response.poles[rows], response.channel_residues(rows, channels))
    a, b = low, high
    fa, fb = f_low, f_high
    with np.errstate(divide="ignore", invalid="ignore"):
        x = a - fa * (b - a) / (fb - fa)
    x = np.where(np.isfinite(x) & (x > a) & (x < b), x, 0.5 * (a + b))
    evaluated = np.full(rows.size, np.nan)  # ω of each row's last evaluation, and S_ii there
    value_there = np.zeros(rows.size, dtype=complex)
    # the rows still iterating: their positions, state, poles and residues (in sums), compacted as they finish
    at, xa, active_rows, active_channels = np.arange(rows.size), x.copy(), rows, channels
    for _ in range(60):
        if not at.size:
            break
        value, derivative, magnitude = sums.terms(xa)
        response.schur_terms(active_rows, active_channels, xa, value, derivative, magnitude)
        evaluated[at], value_there[at] = xa, value
        fx, dfx = part(value), (derivative.real if real else derivative.imag)
        same = np.signbit(fx) == np.signbit(fa)  # the root lies in [x, b]: x becomes a; else in [a, x]
        # Illinois: the end kept has its value halved, so that the next secant moves towards it
        a, fa, b, fb = (np.where(same, xa, a), np.where(same, fx, 0.5 * fa), np.where(same, b, xa),
                        np.where(same, 0.5 * fb, fx))  # fmt: skip
        with np.errstate(divide="ignore", invalid="ignore"):
            step = xa - fx / dfx
            secant = a - fa * (b - a) / (fb - fa)
        inside = np.isfinite(step) & (step >= a) & (step <= b)  # a root at an end (ω = π, by symmetry) is one
        fallback = np.where(np.isfinite(secant) & (secant > a) & (secant < b), secant, 0.5 * (a + b))
        new = np.where(inside, step, fallback)
        small = np.abs(fx) <= ROUND_OFF * magnitude
        done = (np.abs(new - xa) <= 1e-13 * np.maximum(1.0, xa)) | (b - a <= 1e-14 * np.maximum(1.0, b)) | small
        new = np.where(small, xa, new)
        x[at] = new
        if done.any():
            keep = np.nonzero(~done)[0]
            at, new, a, b, fa, fb = at[keep], new[keep], a[keep], b[keep], fa[keep], fb[keep]
            active_rows, active_channels = active_rows[keep], active_channels[keep]
            sums.keep(keep)
        xa = new
    moved = np.nonzero(x != evaluated)[0]
    if moved.size:
        residues = response.channel_residues(rows[moved], channels[moved])
        value = ChannelSums(response.poles[rows[moved]], residues).value(x[moved])
        response.schur_terms(rows[moved], channels[moved], x[moved], value)
        value_there[moved] = value
    return x, value_there


def _extreme(values: np.ndarray, groups: np.ndarray, size: int, smallest: bool) -> tuple[np.ndarray, np.ndarray]:
    """Per group (0..size−1): the smallest (or largest) value and the position of it in ``values`` (−1: none)."""
    best = np.full(size, np.inf if smallest else -np.inf)
    where = np.full(size, -1)
    if values.size:
        order = np.lexsort((values if smallest else -values, groups))
        first = np.ones(order.size, dtype=bool)
        first[1:] = groups[order][1:] != groups[order][:-1]
        chosen = order[first]
        best[groups[chosen]] = values[chosen]
        where[groups[chosen]] = chosen
    return best, where


def loop_margins(
    points: Sequence[BreakingPoint], disk: bool = True, confirm: bool = True,
    eigen: LoopEigen | tuple[np.ndarray, np.ndarray] | None = None,
) -> Margins:  # fmt: skip
    """The loop-at-a-time margins of every channel and the disk margin of one breaking point at every
    configuration (``points``: the breaking point at each, one name), module docstring. ``eigen``: the
    eigenvalues and eigenvectors of the points' closed loops, when already computed."""
    if eigen is not None and not isinstance(eigen, LoopEigen):
        eigen = LoopEigen(*eigen)
    response = sensitivity(points, eigen)
    K, n = response.count, points[0].channels
    period = points[0].period_s

    def grid() -> tuple[np.ndarray, np.ndarray]:
        omega = frequency_grid(
            response.significant_poles(min(REFINED_POLES, response.poles.shape[1])),
            base=120,
            widths=(-3.0, -1.0, -0.3, 0.0, 0.3, 1.0, 3.0),
        )
        return omega, resolvent_of(response.poles, omega)

    # breaking points of one loop without structural modes have the loop's poles: they share the grid
    omega, resolvent = grid() if eigen is None or points[0].marginal else eigen.shared("margin grid", grid)
    values = response.diagonal(omega, resolvent)
    # phase crossovers: the grid's sign changes of Im S_ii, refined, and ω = 0 and π
    k, f, i = _crossings(values.imag)
    w_phase, s_phase = _refine(response, k, i, omega[k, f], omega[k, f + 1], False, values.imag[k, f, i],
                               values.imag[k, f + 1, i])  # fmt: skip
    ends = response.diagonal(np.tile([0.0, math.pi], (K, 1)))  # (K, 2, n)
    k_end, f_end, i_end = np.nonzero(np.ones_like(ends, dtype=bool))
    k_all = np.concatenate([k, k_end])
    i_all = np.concatenate([i, i_end])
    w_all = np.concatenate([w_phase, np.array([0.0, math.pi])[f_end]])
    s_real = np.concatenate([s_phase.real, ends[k_end, f_end, i_end].real])
    with np.errstate(divide="ignore", invalid="ignore"):
        g = s_real / (s_real - 1.0)
    group = k_all * n + i_all
    up = g > 1.0
    upper, at_upper = _extreme(g[up], group[up], K * n, smallest=True)
    down = (g > 0.0) & (g < 1.0)
    lower, at_lower = _extreme(g[down], group[down], K * n, smallest=False)
    lower = np.where(at_lower >= 0, lower, 0.0)
    upper_w = w_all[up][at_upper] if up.any() else np.zeros(K * n)
    upper_w = np.where(at_upper >= 0, upper_w, np.nan)
    lower_w = w_all[down][at_lower] if down.any() else np.zeros(K * n)
    lower_w = np.where(at_lower >= 0, lower_w, np.nan)
    # gain crossovers: Re S_ii = 1/2
    shifted = values.real - 0.5
    k, f, i = _crossings(shifted)
    w_gain, s_gain = _refine(response, k, i, omega[k, f], omega[k, f + 1], True, shifted[k, f, i],
                             shifted[k, f + 1, i])  # fmt: skip
    with np.errstate(divide="ignore", invalid="ignore"):
        phase = np.degrees(np.abs(np.angle(s_gain / (s_gain - 1.0))))
    phase_margin, at_phase = _extreme(phase, k * n + i, K * n, smallest=True)
    phase_w = np.where(at_phase >= 0, w_gain[at_phase] if w_gain.size else 0.0, np.nan)
    if disk:
        alpha, alpha_w = disk_margins(response)
    else:
        alpha, alpha_w = np.full(K, np.nan), np.full(K, np.nan)
    shape = (K, n)
    radius = np.max(np.abs(response.eigenvalues), axis=1)
    unstable = radius >= (1.0 + STRUCTURAL_TOLERANCE if points[0].marginal else 1.0)
    rows = unstable[:, None]
    margins = Margins(
        points[0].name, period, np.where(rows, 1.0, upper.reshape(shape)),
        np.where(rows, np.nan, upper_w.reshape(shape) / period), np.where(rows, 1.0, lower.reshape(shape)),
        np.where(rows, np.nan, lower_w.reshape(shape) / period), np.where(rows, 0.0, phase_margin.reshape(shape)),
        np.where(rows, np.nan, phase_w.reshape(shape) / period), np.where(unstable, 0.0, alpha),
        np.where(unstable, np.nan, alpha_w / period), ~unstable, np.zeros(K, dtype=bool), radius,
    )  # fmt: skip
    if not confirm:
        return margins
    confirmed = _confirm(points, margins) | unstable
    if confirmed.all():
        return margins
    return _rescan(points, margins, confirmed)


def _confirm(points: Sequence[BreakingPoint], margins: Margins) -> np.ndarray:
    """Whether the smallest gain margin and the smallest phase margin of each configuration are where the closed
    loop's eigenvalues say: the loop with that channel's gain scaled by the margin (or its phase shifted) has an
    eigenvalue on the unit circle at the crossover frequency, and none beyond it, (K,)."""
    K = margins.count
    ok = np.ones(K, dtype=bool)
    stable = margins.confirmed  # the unstable configurations have nothing to confirm
    factor = margins.gain_margin
    channel = np.argmin(factor, axis=1)
    rows = np.arange(K)
    value = factor[rows, channel]
    upper_binds = margins.gain_upper[rows, channel] <= value * (1 + 1e-12)
    g = np.where(upper_binds, margins.gain_upper[rows, channel], margins.gain_lower[rows, channel])
    w = np.where(upper_binds, margins.gain_upper_frequency_rad_s[rows, channel],
                 margins.gain_lower_frequency_rad_s[rows, channel]) * margins.period_s  # fmt: skip
    phase_channel = np.argmin(margins.phase_deg, axis=1)
    phase = margins.phase_deg[rows, phase_channel]
    phase_w = margins.phase_frequency_rad_s[rows, phase_channel] * margins.period_s
    for kind, finite, scale, where, columns in (
        ("gain", np.isfinite(value) & stable, g - 1.0, w, channel),
        ("phase", np.isfinite(phase) & stable, None, phase_w, phase_channel),
    ):
        todo = [int(r) for r in np.nonzero(finite)[0]]
        if not todo:
            continue
        A = np.array([points[r].A for r in todo], dtype=complex if kind == "phase" else float)
        b = np.array([points[r].B[:, columns[r]] for r in todo])
        c = np.array([points[r].C[columns[r]] for r in todo])
        z = np.exp(1j * np.asarray(where)[todo])
        if kind == "phase":
            # the shift e^{jφ} that puts a pole at e^{jω}: −1/L_i there, with L_i from the channel's S_ii
            s = np.array([_channel_value(points[r], columns[r], z[j]) for j, r in enumerate(todo)])
            delta = s / (s - 1.0) - 1.0
        else:
            delta = np.asarray(scale)[todo]
        perturbed = A + delta[:, None, None] * (b[:, :, None] * c[:, None, :])
        eigenvalues = np.linalg.eigvals(perturbed)
        on_circle = np.min(np.abs(eigenvalues - z[:, None]), axis=1) <= CONFIRMATION_TOLERANCE
        inside = np.max(np.abs(eigenvalues), axis=1) <= 1.0 + CONFIRMATION_TOLERANCE
        ok[todo] &= on_circle & inside
    return ok


def _channel_value(point: BreakingPoint, channel: int, z: complex) -> complex:
    """``S_ii(z) = 1 + c_i (zI − A)⁻¹ b_i`` by a direct solve (independent of the modal form)."""
    A = point.A
    x = np.linalg.solve(z * np.eye(A.shape[0]) - A, point.B[:, channel].astype(complex))
    return complex(1.0 + point.C[channel] @ x)


def _rescan(points: Sequence[BreakingPoint], margins: Margins, confirmed: np.ndarray) -> Margins:
    """The margins with the unconfirmed configurations' loop-at-a-time values from the eigenvalue scan."""
    arrays = {name: np.array(getattr(margins, name)) for name in _ARRAYS}
    for r in [int(i) for i in np.nonzero(~confirmed)[0]]:
        scanned = scan_point(points[r])
        arrays["gain_lower"][r], arrays["gain_upper"][r], arrays["phase_deg"][r] = scanned.T
        for name in ("gain_upper_frequency_rad_s", "gain_lower_frequency_rad_s", "phase_frequency_rad_s"):
            arrays[name][r] = np.nan
        arrays["confirmed"][r] = False
        arrays["rescanned"][r] = True
    return Margins(margins.breaking_point, margins.period_s, *(arrays[name] for name in _ARRAYS))


def _largest_singular_value(M: np.ndarray) -> np.ndarray:
    """σ̄ of a stack of square matrices (..., n, n): the square root of the largest eigenvalue of Mᴴ M."""
    gram = np.conj(np.swapaxes(M, -1, -2)) @ M
    return np.sqrt(np.maximum(np.linalg.eigvalsh(gram)[..., -1], 0.0))  # type: ignore[no-any-return]


def disk_margins(response: Sensitivity, chunk: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """α = 1 / max_ω σ̄(S − I/2) per configuration and the frequency of the maximum [rad per sample].

    σ̄ is computed on a grid refined around the lightly damped poles, where the peaks are, without a singular
    value decomposition at every frequency: ``min(‖S − I/2‖_F, 1/2 + ‖S − I‖_F, 1/2 + ‖S‖_F)`` bounds σ̄ from
    above, so
    frequencies where that bound is below the largest σ̄ found cannot hold the maximum. The largest is then refined by a
    golden-section search between its neighbours."""
    K = response.count
    n = response.left.shape[1]
    half = 0.5 * np.eye(n)
    poles = response.significant_poles(min(DISK_POLES, response.poles.shape[1]))
    omega = np.concatenate([np.zeros((K, 1)), frequency_grid(poles, base=DISK_BASE, widths=(-1.0, 0.0, 1.0))], axis=1)
    best, where = np.zeros(K), np.zeros(K)
    for start in range(0, K, chunk):
        rows = np.arange(start, min(K, start + chunk))
        grid = omega[rows]
        S = response.full(grid, rows)
        M = S - half

        def frobenius_of(X: np.ndarray) -> np.ndarray:
            return np.sqrt(np.sum(X.real**2 + X.imag**2, axis=(2, 3)))  # type: ignore[no-any-return]

        # σ̄(S − I/2) ≤ min(‖S − I/2‖_F, 1/2 + ‖S − I‖_F, 1/2 + ‖S‖_F): tight where S is near I or near 0
        frobenius = np.minimum(frobenius_of(M), 0.5 + np.minimum(frobenius_of(S - np.eye(n)), frobenius_of(S)))
        local = np.arange(rows.size)
        top = np.argsort(-frobenius, axis=1)[:, :3]
        sigma_top = _largest_singular_value(M[local[:, None], top])
        threshold = sigma_top.max(axis=1)
        first = top[local, np.argmax(sigma_top, axis=1)]
        k, f = np.nonzero(frobenius > threshold[:, None] * (1 + 1e-12))
        sigma = _largest_singular_value(M[k, f]) if k.size else np.zeros(0)
        peak, at = _extreme(np.concatenate([threshold, sigma]), np.concatenate([local, k]), rows.size, smallest=False)
        index = np.concatenate([first, f])[at]
        best[rows], where[rows] = peak, grid[local, index]
    ratio = (math.sqrt(5) - 1) / 2

    def sigma_at(w: np.ndarray) -> np.ndarray:
        return _largest_singular_value(response.full(w[:, None])[:, 0] - half)

    # a local scan over the base grid's spacing on either side of the best point, then a golden section between
    # the neighbours of the best point of that scan
    spread = (math.pi / LOWEST_FREQUENCY) ** (1.0 / (DISK_BASE - 1))
    local_grid = np.clip(where[:, None] * spread ** np.linspace(-1.0, 1.0, 9)[None, :], 0.0, math.pi)
    local_grid = np.where(where[:, None] > 0, local_grid, np.linspace(0.0, LOWEST_FREQUENCY * spread, 9)[None, :])
    values = _largest_singular_value(response.full(local_grid) - half)
    index = np.argmax(values, axis=1)
    rows = np.arange(K)
    better = values[rows, index] > best
    best, where = np.where(better, values[rows, index], best), np.where(better, local_grid[rows, index], where)
    low = local_grid[rows, np.maximum(index - 1, 0)]
    high = local_grid[rows, np.minimum(index + 1, local_grid.shape[1] - 1)]
    a, b = low, high
    c, d = b - ratio * (b - a), a + ratio * (b - a)
    fc, fd = sigma_at(c), sigma_at(d)
    for _ in range(10):
        left = fc > fd  # the maximum lies in [a, d]: d moves to c
        a, b = np.where(left, a, c), np.where(left, d, b)
        c_next = np.where(left, b - ratio * (b - a), d)
        d_next = np.where(left, c, a + ratio * (b - a))
        known = np.where(left, fc, fd)
        fresh = sigma_at(np.where(left, c_next, d_next))
        fc, fd = np.where(left, fresh, known), np.where(left, known, fresh)
        c, d = c_next, d_next
    for candidate, value in ((c, fc), (d, fd)):
        better = value > best
        best, where = np.where(better, value, best), np.where(better, candidate, where)
    with np.errstate(divide="ignore"):
        return np.where(best > 0, 1.0 / best, np.inf), where


def uniform_gain_margin(
    loops: Sequence[FrozenLoop], limit: float = 50.0, tolerance: float = 1e-3
) -> tuple[float, int | None]:
    """The smallest factor c > 1 on all of K at which one of the frozen loops loses stability (inf within
    ``limit``), and at which of ``loops``.

    K enters the loop through the velocity command only, linearly: with K scaled by c the loop is
    ``A + (c − 1) B_v [−J†K J, 0]`` (B_v where the command enters, :mod:`.loop`). c grows by 25 % until some loop
    is unstable, then a bisection keeps the loops unstable at its upper end: the smallest such c over all of
    them, their eigenvalues computed together."""
    if not loops:
        return math.inf, None
    A = np.array([loop.A for loop in loops])
    n = loops[0].gain_part.shape[0]
    step = np.array([loop.breaking_points["velocity command"].B @ loop.gain_part for loop in loops])  # (K, N, n)
    alive = np.arange(len(loops))

    def unstable(indices: np.ndarray, scale: float) -> np.ndarray:
        matrices = A[indices].copy()
        matrices[:, :, :n] += (scale - 1.0) * step[indices]
        return np.max(np.abs(np.linalg.eigvals(matrices)), axis=1) >= 1.0  # type: ignore[no-any-return]

    at_one = np.max(np.abs(np.linalg.eigvals(A)), axis=1) >= 1.0
    if at_one.any():
        return 1.0, int(alive[at_one][0])
    low, high = 1.0, 1.25
    while True:
        hit = unstable(alive, high)
        if hit.any():
            alive = alive[hit]
            break
        low, high = high, high * 1.25
        if high > limit:
            return math.inf, None
    while high - low > tolerance:
        middle = 0.5 * (low + high)
        hit = unstable(alive, middle)
        if hit.any():
            high, alive = middle, alive[hit]
        else:
            low = middle
    return 0.5 * (low + high), int(alive[0])
