"""Sampled-data checks against closed forms (zero-order hold, forward-Euler PI, computation delay)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pa10_tuning.bounds import ModelBounds
from pa10_tuning.gains import load_gains
from pa10_tuning.sampled_data import (
    MarginRequirement,
    assess_loops,
    check_loop,
    margins,
    pi_loop,
    pi_ratio_interval,
    rmrc_gain_limit,
)

ANY_MARGIN = MarginRequirement(gain_margin=1.0 + 1e-9, phase_margin_deg=0.0)  # plain stability


def stable(ratio: float, alpha: float, period: float, delay: int) -> bool:
    return check_loop(pi_loop(ratio, alpha, period, delay), ANY_MARGIN).stable


@pytest.mark.parametrize("period", [0.01, 0.0004])
@pytest.mark.parametrize("inertia", [0.0058, 1.0, 6.6])
def test_p_control_of_an_inertia_with_zoh_is_stable_exactly_for_t_kp_over_m_below_2(period, inertia):
    # Closed loop z - 1 + T Kp / M = 0: |1 - T Kp/M| < 1.
    for product, expected in ((1.98, True), (2.02, False), (0.01, True)):
        kp = product * inertia / period
        assert stable(kp / inertia, 0.0, period, 0) is expected


def test_p_control_with_one_sample_delay_is_stable_for_t_kp_over_m_below_1():
    # z (z - 1) + a = 0 is Schur stable iff 0 < a < 1.
    for product, expected in ((0.99, True), (1.01, False)):
        assert stable(product / 0.01, 0.0, 0.01, 1) is expected


def jury_quadratic(c1: float, c0: float) -> bool:
    """Schur stability of z^2 + c1 z + c0 (Jury): |c0| < 1, 1 + c1 + c0 > 0, 1 - c1 + c0 > 0."""
    return abs(c0) < 1 and 1 + c1 + c0 > 0 and 1 - c1 + c0 > 0


def jury_cubic(a2: float, a1: float, a0: float) -> bool:
    """Schur stability of z^3 + a2 z^2 + a1 z + a0 (Jury's conditions for a cubic)."""
    return 1 + a2 + a1 + a0 > 0 and 1 - a2 + a1 - a0 > 0 and abs(a0) < 1 and abs(a0**2 - 1) > abs(a0 * a2 - a1)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.floats(0.01, 3.0), st.floats(0.001, 0.9))
def test_pi_without_delay_matches_jury(a, b):
    # M (z-1)^2 + T (Kp (z-1) + Ki T) = 0  ->  z^2 + (a - 2) z + (1 - a + a b), a = T Kp/M, b = α T.
    period = 0.01
    expected = jury_quadratic(a - 2, 1 - a + a * b)
    assert stable(a / period, b / period, period, 0) is expected


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.floats(0.01, 2.0), st.floats(0.001, 0.9))
def test_pi_with_one_sample_delay_matches_jury(a, b):
    # z (z-1)^2 + a (z - 1 + b) = 0  ->  z^3 - 2 z^2 + (1 + a) z + a (b - 1).
    period = 0.0004
    expected = jury_cubic(-2.0, 1 + a, a * (b - 1))
    assert stable(a / period, b / period, period, 1) is expected


def test_gain_and_phase_margin_of_p_control_with_delay():
    # L = a / (z (z - 1)) on z = e^{jw}: phase -(3w/2 + pi/2) reaches -180 deg at w = pi/3, where
    # |z (z - 1)| = 2 sin(w/2) = 1, so GM = 1/a (the stability limit a < 1 again). With a = 0.5 the gain
    # crossover is at 2 sin(w/2) = 0.5 and PM = 180 - (3w/2 + 90) deg.
    a = 0.5
    gm, pm = margins(pi_loop(a / 0.01, 0.0, 0.01, 1))
    assert gm == pytest.approx(1 / a, rel=1e-3)
    crossover = 2 * np.arcsin(a / 2)
    assert pm == pytest.approx(180 - np.degrees(1.5 * crossover) - 90, abs=0.05)


def test_margin_requirement_shrinks_the_admissible_interval():
    loose = pi_ratio_interval(2.0, 0.01, 1, MarginRequirement(1.01, 1.0))
    strict = pi_ratio_interval(2.0, 0.01, 1, MarginRequirement(2.0, 30.0))
    assert loose[0] <= strict[0] < strict[1] <= loose[1]
    for ratio in (strict[0] * 1.01, strict[1] * 0.99):
        assert check_loop(pi_loop(ratio, 2.0, 0.01, 1), MarginRequirement(2.0, 30.0)).ok
    assert not check_loop(pi_loop(strict[1] * 1.02, 2.0, 0.01, 1), MarginRequirement(2.0, 30.0)).ok


def test_rmrc_gain_limit_with_delay():
    # k T / (z (z - 1)) keeps a gain margin of 2 up to k T = 1/2.
    assert rmrc_gain_limit(0.01, 1, MarginRequirement(2.0, 0.0)) == pytest.approx(50.0, rel=1e-6)


def test_chapter_case_a_pi_at_10_ms_is_flagged(tmp_path, pa10):
    # The chapter's Case A runs its PI at 10 ms in torque mode. On the rigid, frictionless model the
    # wrist loops (tiny inertia, K_p T / M >> 1) are unstable: the check must say so.
    from pa10_tuning.bounds import SamplingOptions, compute_model_bounds

    bounds: ModelBounds = compute_model_bounds(
        pa10, options=SamplingOptions(2000, workers=1, refine_starts=0, progress=False)
    )
    gains = load_gains("paper_case_a")
    low, high = bounds.joint_inertia_range()
    report = assess_loops(gains.K, gains.Kp, gains.Ki, low, high, 0.01, 0.01)
    assert not report.ok
    assert {5, 6, 7} <= set(report.failing_joints())
    for joint in (5, 6, 7):
        assert not report.inner[joint - 1]["at_M_min"]["stable"]
    assert all(record["ideal_inner"]["stable"] for record in report.outer)
