"""The loop-at-a-time margins after their speed-up (``linear.loop_margins(..., disk=False, confirm=False)``): the
same margins as the straightforward implementation they replaced, kept below as the reference, and the modal
sums they now evaluate against direct solves of ``(zI − A) x = b``.

The reference is the code of ``frequency.py``/``margins.py`` before the speed-up: every Newton/Illinois step of
the crossover refinement gathers its rows' poles and residues anew and sums with ``np.sum``; the resolvent is
``1.0 / (z − λ)``. Both are the same computation, so the margins agree to round-off (a few 1e-14 measured on the
synthesis' loops; the tolerances below are 1e-9).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from pa10_tuning.bounds import ConfigurationDomain
from pa10_tuning.certificates import linear
from pa10_tuning.certificates.linear import frequency, margins
from pa10_tuning.gains import load_gains

DATA = Path(__file__).parent / "data"
#: Relative agreement required of the margins and their crossover frequencies [-].
RELATIVE = 1e-9
#: Lower gain factors below this are round-off of S_ii ≈ 0 (a loop with an integrator at ω = 0): their sign,
#: hence whether they count, is noise in both implementations [-].
NOISE_FACTOR = 1e-8


# --- the reference: the implementation before the speed-up -------------------------------------------------------


def _reference_terms(response, rows, channels, omega, residues):
    """The old ``Sensitivity.channel_terms``: value, derivative and magnitude of S_ii by elementwise sums."""
    z = np.exp(1j * omega)
    inverse = 1.0 / (z[:, None] - response.poles[rows])
    weighted = residues * inverse
    value = 1.0 + np.sum(weighted, axis=1)
    derivative = -1j * z * np.sum(weighted * inverse, axis=1)
    magnitude = 1.0 + np.sum(np.abs(weighted), axis=1)
    for k, form in response.schur.items():
        for r in np.nonzero(rows == k)[0]:
            first, second = frequency._schur_response(form, z[r : r + 1], derivative=True)
            value[r] = first[0, channels[r], channels[r]]
            derivative[r] = 1j * z[r] * second[0, channels[r], channels[r]]
            magnitude[r] = 1.0 + abs(value[r])
    return value, derivative, magnitude


def _reference_refine(response, rows, channels, low, high, real, f_low, f_high):
    """The old ``margins._refine``: the full state indexed by the active rows at every step."""

    def part(value):
        return value.real - 0.5 if real else value.imag

    residues = response.left[rows, channels, :] * response.right[rows, :, channels]
    a, b, fa, fb = low.copy(), high.copy(), f_low.copy(), f_high.copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        x = a - fa * (b - a) / (fb - fa)
    x = np.where(np.isfinite(x) & (x > a) & (x < b), x, 0.5 * (a + b))
    active = np.arange(rows.size)
    for _ in range(60):
        if not active.size:
            break
        value, derivative, magnitude = _reference_terms(response, rows[active], channels[active], x[active],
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
    return x, _reference_terms(response, rows, channels, x, residues)[0]


def _reference_diagonal(response, omega):
    z = np.exp(1j * omega)
    residues = response.left.transpose(0, 2, 1) * response.right
    values = 1.0 + (1.0 / (z[:, :, None] - response.poles[:, None, :])) @ residues
    for k, form in response.schur.items():
        values[k] = np.diagonal(frequency._schur_response(form, z[k]), axis1=1, axis2=2)
    return values


def _reference_extreme(values, groups, size, smallest):
    best, where = np.full(size, np.inf if smallest else -np.inf), np.full(size, -1)
    for position in range(values.size):
        g = groups[position]
        if (values[position] < best[g]) if smallest else (values[position] > best[g]):
            best[g], where[g] = values[position], position
    return best, where


def _pick(values, at):
    """values[at], nan where at is −1 (none)."""
    return np.where(at >= 0, values[np.maximum(at, 0)] if values.size else 0.0, np.nan)


def _reference_margins(points, eigen=None):
    """The old ``loop_margins(points, disk=False, confirm=False)``: (upper, lower, phase [deg], upper ω, lower ω,
    phase ω [rad per sample]), (K, n) each, before the unstable rows are overwritten."""
    response = linear.sensitivity(points, eigen)
    K, n = response.count, points[0].channels
    poles = response.significant_poles(min(margins.REFINED_POLES, response.poles.shape[1]))
    omega = frequency.frequency_grid(poles, base=120, widths=(-3.0, -1.0, -0.3, 0.0, 0.3, 1.0, 3.0))
    values = _reference_diagonal(response, omega)

    def crossings(v):
        sign = np.signbit(v)
        return np.nonzero(sign[:, :-1, :] != sign[:, 1:, :])

    k, f, i = crossings(values.imag)
    w_phase, s_phase = _reference_refine(response, k, i, omega[k, f], omega[k, f + 1], False, values.imag[k, f, i],
                                         values.imag[k, f + 1, i])  # fmt: skip
    ends = _reference_diagonal(response, np.tile([0.0, math.pi], (K, 1)))
    k_end, f_end, i_end = np.nonzero(np.ones_like(ends, dtype=bool))
    group = np.concatenate([k, k_end]) * n + np.concatenate([i, i_end])
    w_all = np.concatenate([w_phase, np.array([0.0, math.pi])[f_end]])
    s_real = np.concatenate([s_phase.real, ends[k_end, f_end, i_end].real])
    with np.errstate(divide="ignore", invalid="ignore"):
        g = s_real / (s_real - 1.0)
    up, down = g > 1.0, (g > 0.0) & (g < 1.0)
    upper, at_upper = _reference_extreme(g[up], group[up], K * n, smallest=True)
    lower, at_lower = _reference_extreme(g[down], group[down], K * n, smallest=False)
    upper_w, lower_w = _pick(w_all[up], at_upper), _pick(w_all[down], at_lower)
    lower = np.where(at_lower >= 0, lower, 0.0)
    shifted = values.real - 0.5
    k, f, i = crossings(shifted)
    w_gain, s_gain = _reference_refine(response, k, i, omega[k, f], omega[k, f + 1], True, shifted[k, f, i],
                                       shifted[k, f + 1, i])  # fmt: skip
    with np.errstate(divide="ignore", invalid="ignore"):
        phase = np.degrees(np.abs(np.angle(s_gain / (s_gain - 1.0))))
    phase_margin, at_phase = _reference_extreme(phase, k * n + i, K * n, smallest=True)
    phase_w = _pick(w_gain, at_phase)
    shape = (K, n)
    return tuple(a.reshape(shape) for a in (upper, lower, phase_margin, upper_w, lower_w, phase_w))


# --- the loops ------------------------------------------------------------------------------------------------------


def _gains(case: str):
    if case == "B":
        return dataclasses.replace(load_gains("paper_case_b"), K=np.diag([15.16] * 3 + [22.58] * 3),
                                   null_space_gain=2.5)  # fmt: skip
    return dataclasses.replace(load_gains(DATA / "gains_case_a_synthesized.yaml"), null_space_gain=2.5)


@pytest.fixture(scope="module", params=["A", "B"])
def loops(request, pa10, line_task):
    case = request.param
    domain = ConfigurationDomain.for_robot(pa10)
    configurations = np.concatenate([linear.domain_configurations(pa10, domain, 5, seed=3),
                                     line_task.start_configuration_rad[None, :]])  # fmt: skip
    gains = _gains(case)
    key = linear.PlantKey.of(linear.VerifyOptions(case=case), gains, line_task)
    return [plant.close(gains) for plant in linear.build_plants(pa10, configurations, key)]


def _assert_same(found: linear.Margins, reference: tuple[np.ndarray, ...], name: str) -> None:
    upper, lower, phase, upper_w, lower_w, phase_w = reference
    stable = found.confirmed  # the unstable rows are overwritten by loop_margins (gain factors 1, phase 0)
    period = found.period_s
    counted = (lower > NOISE_FACTOR) | (found.gain_lower > NOISE_FACTOR)
    pairs = {
        "gain_upper": (found.gain_upper, upper),
        "gain_upper_frequency": (found.gain_upper_frequency_rad_s * period, upper_w),
        "gain_lower": (np.where(counted, found.gain_lower, 0.0), np.where(counted, lower, 0.0)),
        "gain_lower_frequency": (
            np.where(counted, found.gain_lower_frequency_rad_s * period, 0.0),
            np.where(counted, lower_w, 0.0),
        ),
        "phase_deg": (found.phase_deg, phase),
        "phase_frequency": (found.phase_frequency_rad_s * period, phase_w),
    }
    for label, (new, old) in pairs.items():
        new, old = new[stable], old[stable]
        # the same crossovers found: the same rows and channels without one, and the same values where there is
        np.testing.assert_array_equal(np.isfinite(new), np.isfinite(old), err_msg=f"{name}: {label}")
        finite = np.isfinite(old)
        np.testing.assert_allclose(new[finite], old[finite], rtol=RELATIVE, atol=0.0, err_msg=f"{name}: {label}")


# --- the tests ------------------------------------------------------------------------------------------------------


def test_the_margins_equal_the_reference_implementation(loops):
    # The synthesis' call: the loops' eigen-decomposition shared by the breaking points that live in the loop; the
    # others (the drive torque, marginal, in its own loop) decompose their own.
    eigen = linear.LoopEigen.of(np.array([loop.A for loop in loops]))
    for name in loops[0].breaking_points:
        points = [loop.breaking_points[name] for loop in loops]
        shared = eigen if points[0].A is loops[0].A else None
        found = linear.loop_margins(points, disk=False, confirm=False, eigen=shared)
        assert found.confirmed.any(), name  # some stable rows to compare
        _assert_same(found, _reference_margins(points, shared), name)


def test_the_schur_route_gives_the_modal_margins(loops, monkeypatch):
    # With the condition limit at 0 every configuration goes through the complex Schur form (back-substitution,
    # independent of the eigenvectors): the refinement then patches every row from it. Both forms are exact, so
    # they agree to the round-off of the modal sums (about κ(V)·eps; 1e-7 allowed).
    name = "velocity command"
    points = [loop.breaking_points[name] for loop in loops[:3]]
    modal = linear.loop_margins(points, disk=False, confirm=False)
    monkeypatch.setattr(frequency, "CONDITION_LIMIT", 0.0)
    assert len(linear.sensitivity(points).schur) == len(points)
    schur = linear.loop_margins(points, disk=False, confirm=False)
    np.testing.assert_array_equal(schur.confirmed, modal.confirmed)
    for field in ("gain_upper", "phase_deg", "gain_upper_frequency_rad_s", "phase_frequency_rad_s"):
        new, old = getattr(schur, field), getattr(modal, field)
        np.testing.assert_array_equal(np.isfinite(new), np.isfinite(old), err_msg=field)
        np.testing.assert_allclose(new[np.isfinite(old)], old[np.isfinite(old)], rtol=1e-7, err_msg=field)


def test_the_channel_terms_equal_direct_solves_and_a_finite_difference(loops):
    # S_ii(z) = 1 + c_i (zI − A)⁻¹ b_i by a linear solve at each point (independent of the modal form), its
    # derivative −j z c_i (zI − A)⁻² b_i, and the magnitude 1 + Σ|r_k/(z − λ_k)| from its definition.
    points = [loop.breaking_points["velocity command"] for loop in loops]
    response = linear.sensitivity(points)
    rng = np.random.default_rng(5)
    rows = np.repeat(np.arange(len(points)), 4)
    channels = rng.integers(0, points[0].channels, rows.size)
    omega = rng.uniform(1e-3, math.pi, rows.size)
    value, derivative, magnitude = response.channel_terms(rows, channels, omega)
    for r, (k, i, w) in enumerate(zip(rows, channels, omega, strict=True)):
        point, z = points[k], np.exp(1j * w)
        resolvent = np.linalg.inv(z * np.eye(point.A.shape[0]) - point.A)
        assert value[r] == pytest.approx(1.0 + point.C[i] @ resolvent @ point.B[:, i], rel=1e-9, abs=1e-11)
        exact = -1j * z * (point.C[i] @ resolvent @ resolvent @ point.B[:, i])
        assert derivative[r] == pytest.approx(exact, rel=1e-7, abs=1e-9)
    residues = response.channel_residues(rows, channels)
    weighted = residues / (np.exp(1j * omega)[:, None] - response.poles[rows])
    np.testing.assert_allclose(magnitude, 1.0 + np.abs(weighted).sum(axis=1), rtol=1e-12)
    h = 1e-6  # central difference of the value [rad per sample]
    ahead = response.channel(rows, channels, omega + h)[0]
    behind = response.channel(rows, channels, omega - h)[0]
    np.testing.assert_allclose(derivative, (ahead - behind) / (2 * h), rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("block", [7, frequency.BLOCK_ROWS])
def test_the_modal_sums_equal_elementwise_sums_on_random_poles(block, monkeypatch):
    # modal_terms and ChannelSums (products with a vector of ones, blocks of rows) against np.sum of the same terms.
    monkeypatch.setattr(frequency, "BLOCK_ROWS", block)
    rng = np.random.default_rng(0)
    poles = rng.uniform(0.2, 0.999, (50, 35)) * np.exp(1j * rng.uniform(-math.pi, math.pi, (50, 35)))
    residues = rng.normal(size=(50, 35)) + 1j * rng.normal(size=(50, 35))
    omega = rng.uniform(0.0, math.pi, 50)
    z = np.exp(1j * omega)
    inverse = 1.0 / (z[:, None] - poles)
    value, derivative, magnitude = frequency.modal_terms(poles, residues, omega)
    scale = 1.0 + np.abs(residues * inverse).sum(axis=1)  # the round-off scale of each sum
    np.testing.assert_allclose(value, 1.0 + (residues * inverse).sum(axis=1), rtol=0, atol=1e-14 * scale.max())
    sums = frequency.ChannelSums(poles, residues)
    np.testing.assert_allclose(sums.value(omega), value, rtol=1e-15, atol=1e-15)
    kept = np.arange(0, 50, 3)  # dropping rows keeps the others' terms
    sums.keep(kept)
    np.testing.assert_allclose(sums.terms(omega[kept])[1], derivative[kept], rtol=1e-15, atol=1e-15)
    sums.keep(np.array([1, 4]))
    np.testing.assert_allclose(sums.value(omega[kept[[1, 4]]]), value[kept[[1, 4]]], rtol=1e-15, atol=1e-15)
    exact = -1j * z * (residues * inverse**2).sum(axis=1)
    np.testing.assert_allclose(derivative, exact, rtol=1e-12)
    np.testing.assert_allclose(magnitude, scale, rtol=1e-13)
    np.testing.assert_allclose(frequency.resolvent_of(poles, omega[:, None])[:, 0], inverse, rtol=1e-15)


def test_the_refinement_of_no_crossover_returns_empty_arrays(loops):
    response = linear.sensitivity([loop.breaking_points["velocity command"] for loop in loops])
    empty = np.zeros(0)
    x, value = margins._refine(response, empty.astype(int), empty.astype(int), empty, empty, True, empty, empty)
    assert x.shape == value.shape == (0,) and value.dtype == complex
