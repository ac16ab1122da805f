"""Proposition 1 pinned to docs/theory.md §11 (Examples 1 and 2), properties, files and the certify CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pa10_tuning.bounds import ModelBounds
from pa10_tuning.certificate import (
    AnalysisSettings,
    CertificateOptions,
    ModelConstants,
    Split,
    TaskConstants,
    analyse,
    certify,
    search_split,
)
from pa10_tuning.cli import main
from pa10_tuning.gains import gains_from_dict, load_gains
from pa10_tuning.task import load_task

RTOL = 1e-9
PLANAR = Path(__file__).parent / "data" / "planar_2r"

# docs/theory.md §11, Example 1 (made-up constants, SI).
EXAMPLE_CONSTANTS = ModelConstants(
    lambda_min_M=0.05, lambda_max_M=3, k_M=3, k_C=0.5, k_g=20, k_J=1.5, k_Jp=3, k_dJp=2, k_dJp_rate=4, k_H=2
)
K1 = np.diag([2.0, 2, 2, 1, 1, 1])
PAPER_A = AnalysisSettings("printed", 1.0, "A", False)
IMPROVED_A = AnalysisSettings("improved", 4.0, "A", False)
PAPER_B = AnalysisSettings("printed", 1.0, "B", False)
IMPROVED_B = AnalysisSettings("improved", 4.0, "B", False)


def example1(settings_: AnalysisSettings, r0: float = 0.1, c0: float = 0.0, h0: float = 0.0):
    task = TaskConstants(B_v=0.2, B_a=0.5, r0=r0, c0=c0, h0=h0)
    return analyse(EXAMPLE_CONSTANTS, task, K1, Split.scalar(20, 4, 7), settings_)


def close(actual: float, expected: float, rtol: float = RTOL) -> None:
    assert actual == pytest.approx(expected, rel=rtol), (actual, expected)


def test_example1_admissibility_and_lyapunov_quantities():
    a = example1(PAPER_A)
    close(a.split.alpha[0], 0.2)
    close(a.split.q_xi, 0.8)
    close(a.eq33.rhs / a.eq33.lhs * 4, 4.445679355)  # (33) bound on k_i, k_i = 4 (uniform gains)
    assert a.eq33.holds
    np.testing.assert_allclose(a.P1, [[0.5, 0, 0], [0, 4.001, -0.3], [0, -0.3, 0.025]], rtol=RTOL)
    np.testing.assert_allclose(a.P1_star, [[0.5, 0, 0], [0, 4.001, 0.005], [0, 0.005, 0.025]], rtol=RTOL)
    np.testing.assert_allclose(a.P2, [[0.5, 0, 0], [0, 4.06, 0.3], [0, 0.3, 1.5]], rtol=RTOL)
    close(a.lambda1_printed, 0.002491606583)
    close(a.lambda1_improved, 0.02499371228)
    close(a.lambda2, 4.094686274)
    close(a.eq39.lhs, 0.028125)
    assert a.eq39.holds and a.eq39.rhs == 1
    np.testing.assert_allclose(a.Q, [[1, 0, -0.75], [0, 0.8, 0], [-0.75, 0, 20]], rtol=RTOL)
    close(a.lambda3, 0.8)
    close(a.terms["a"], 0.6)
    close(a.terms["b"], 6)


@pytest.mark.parametrize(
    ("settings_", "expected"),
    [
        (
            PAPER_A,
            {"varsigma": (25.88, 79.56, 21.7), "epsilon_max": 0.03686635945, "epsilon": 0.01843317972,
             "eta_bar": 3.966996639, "kappa": 40.53877131, "sigma": 160.8171695, "rho": 574029.4097,
             "gamma": 31141095.47, "ultimate": 160.8171695, "gamma_lb": 1211270.977, "theta_opt": 0.0158946224,
             "gamma_min": 2778648.233, "ultimate_opt": 6.953245352,
             "at_1e7": (7.050225241e-05, 2.085485356, 4.053877131)},
        ),
        (
            IMPROVED_A,
            {"varsigma": (25.88, 79.56, 21.7), "epsilon_max": 0.03686635945, "epsilon": 0.01843317972,
             "eta_bar": 3.966996639, "kappa": 12.79955684, "sigma": 50.77579896, "rho": 60012.14675,
             "gamma": 813914.7404, "gamma_lb": 33419.83542, "theta_opt": 0.03874379254, "gamma_min": 116914.8759,
             "at_1e7": (4.08160231e-06, 0.1497070416, 1.279955684)},
        ),
        (
            PAPER_B,
            {"varsigma": (26.12, 98.76, 189.7), "epsilon_max": 0.004217185029, "epsilon": 0.002108592514,
             "eta_bar": 0.7135718626, "sigma": 28.92732655, "rho": 161622.0878, "gamma": 76649275.13,
             "gamma_lb": 10687049.21, "theta_opt": 0.05006201673, "gamma_min": 16786577.64, "at_1e7": None},
        ),
        (
            IMPROVED_B,
            {"varsigma": (26.12, 98.76, 189.7), "epsilon_max": 0.004217185029, "epsilon": 0.002108592514,
             "eta_bar": 0.7135718626, "sigma": 9.133403615, "rho": 16752.73093, "gamma": 1986245.66,
             "gamma_lb": 294863.3562, "theta_opt": 0.05313769819, "gamma_min": 548384.3845,
             "at_1e7": (1.158278456e-05, 0.2585979807, None)},
        ),
    ],
    ids=["A-paper", "A-improved", "B-paper", "B-improved"],
)  # fmt: skip
def test_example1_every_mode_and_variant(settings_, expected):
    a = example1(settings_)
    np.testing.assert_allclose(a.varsigma, expected["varsigma"], rtol=RTOL)
    close(a.epsilon_max, expected["epsilon_max"])
    point = a.at(0.5)
    close(point.epsilon, expected["epsilon"])
    close(point.eta_bar, expected["eta_bar"])
    if "kappa" in expected:
        close(a.kappa, expected["kappa"])
    close(point.sigma, expected["sigma"])
    close(point.rho_sigma, expected["rho"])
    close(point.gamma_required, expected["gamma"])
    if "ultimate" in expected:
        close(point.ultimate_bound, expected["ultimate"])
    close(a.gamma_lower_bound, expected["gamma_lb"])
    optimum = a.optimal_theta()
    close(optimum.gamma_required, expected["gamma_min"])
    # θ_opt sits at a flat minimum: γ_req there is pinned to 1e-9 above, but θ itself is determined only
    # to ~sqrt(machine epsilon) by γ values, which is what docs/theory.md's reference calculator resolved. We
    # find θ_opt as the root of the analytic derivative; it agrees with the reference to 1e-7 and gives
    # a γ_req no larger than the reference θ does.
    close(optimum.theta, expected["theta_opt"], rtol=1e-7)
    assert optimum.gamma_required <= a.at(expected["theta_opt"]).gamma_required * (1 + 1e-15)
    if "ultimate_opt" in expected:
        close(optimum.ultimate_bound, expected["ultimate_opt"], rtol=1e-7)
    assert a.gamma_lower_bound <= optimum.gamma_required
    feasible = a.smallest_feasible_theta(1e7)
    if expected["at_1e7"] is None:
        assert feasible is None  # "γ = 10^7: not certified"
    else:
        epsilon, ultimate, sigma = expected["at_1e7"]
        close(feasible.epsilon, epsilon)
        close(feasible.ultimate_bound, ultimate)
        if sigma is not None:
            close(feasible.sigma, sigma)
        assert feasible.gamma_required <= 1e7


def test_example1_reaching_time():
    # docs/theory.md §11: variant A, paper mode, r0 = 5, θ = 0.5, η̄' = 1.1 η̄.
    a = example1(PAPER_A, r0=5.0)
    point = a.at(0.5)
    close(point.sigma, 202.6938566)
    close(point.gamma_required, 49242310.1)
    reaching = a.reaching_time(point, r0=5.0, factor=1.1)
    close(reaching["eta_bar_prime"], 4.363696302)
    close(reaching["g_eta_bar_prime"], -0.7401358116)
    close(reaching["reaching_time_s"], 32.96256363)


def test_example1_e1_constants_of_the_secondary_task():
    # docs/theory.md §11: λ = 2.5 and the Table 2 ranges (in deg, range = 2 x limit).
    task = load_task("paper_line")
    c0, h0 = task.secondary.e1_constants(2.5)
    close(c0, 1.188133888)
    close(h0, 0.4361258303)
    a = example1(AnalysisSettings("improved", 4.0, "A", True), c0=c0, h0=h0)
    close(a.terms["c1"], 14.69373249)
    close(a.terms["a_N"], 1.788133888)
    np.testing.assert_allclose(a.varsigma, (106.1217944, 395.970066, 21.7), rtol=RTOL)
    b = example1(AnalysisSettings("improved", 4.0, "B", True), c0=c0, h0=h0)
    np.testing.assert_allclose(b.varsigma, (109.2133158, 443.6852793, 189.7), rtol=RTOL)
    np.testing.assert_allclose(b.terms["D0"], 0.48 + 4 * 1.188133888 * 0.2, rtol=1e-8)


KP_EXPERIMENT = np.array([80, 120, 40, 48, 5, 8, 15.0])
KI_EXPERIMENT = np.array([36, 50, 24, 20, 10, 10, 10.0])
K2 = np.diag([40, 50, 40, 12, 12, 12.0])
TASK2 = TaskConstants(B_v=0.2, B_a=0.5, r0=0.05)


def test_example2_experimental_diagonal_gains():
    # docs/theory.md §11 Example 2: per-joint blocks for λ1, λ2, variant A, c = 1, split S2 with γ̂ = 2.5.
    split = Split.from_gains(KP_EXPERIMENT, KI_EXPERIMENT, "S2", 2.5)
    a = analyse(EXAMPLE_CONSTANTS, TASK2, K2, split, AnalysisSettings("improved", 1.0, "A", False))
    np.testing.assert_allclose(split.alpha, [0.45, 5 / 12, 0.6, 5 / 12, 2, 1.25, 2 / 3], rtol=RTOL)
    np.testing.assert_allclose(split.nominal, [77.5, 117.5, 37.5, 45.5, 2.5, 5.5, 12.5], rtol=RTOL)
    close(split.q_xi, 5.555555556)
    close(split.gamma_min, 2.5)
    close(a.lambda1, 0.02450743697)
    close(a.lambda2, 49.22693458)
    close(a.lambda1_printed, -1.38384976)
    assert not a.eq33.holds
    close(a.eq39.lhs, 0.225)
    close(a.lambda3, 2.441153985)
    close(a.terms["a"], 0.6)
    close(a.terms["b"], 150)
    np.testing.assert_allclose(a.varsigma, (25.88, 23571.9, 11476), rtol=RTOL)
    point = a.at(0.5)
    close(a.epsilon_max, 2.127181931e-04)
    close(point.epsilon, 1.063590966e-04)
    close(point.eta_bar, 2.05511441)
    close(a.kappa, 44.81799761)
    close(point.sigma, 92.10611273)
    close(point.rho_sigma, 99528201.13)
    close(point.gamma_required, 9.357751648e11)
    close(a.gamma_lower_bound, 2.55406442e08)
    optimum = a.optimal_theta()
    close(optimum.theta, 0.02326533757, rtol=1e-7)
    close(optimum.gamma_required, 2.232315217e10)
    assert optimum.gamma_required > split.gamma_min  # "certified? no: γ_min = 2.5"


@pytest.mark.parametrize(
    ("settings_", "expected"),
    [
        (AnalysisSettings("improved", 1.0, "A", False), 8.93e9),
        (AnalysisSettings("improved", 4.0, "A", False), 2.23e9),
        (AnalysisSettings("improved", 1.0, "B", False), 5.50e10),
        (AnalysisSettings("improved", 4.0, "B", False), 1.37e10),
    ],
)
def test_example2_split_search_table(settings_, expected):
    # docs/theory.md §11: best min γ_req / γ_min over S1 and S2 is S2 near 2.5 (table given to 3 digits).
    best, per_strategy = search_split(EXAMPLE_CONSTANTS, TASK2, K2, KP_EXPERIMENT, KI_EXPERIMENT, settings_)
    assert best.analysis.split.strategy == "S2"
    assert best.ratio == pytest.approx(expected, rel=5e-3)
    assert best.ratio <= per_strategy["S1"].ratio
    assert best.analysis.split.parameter == pytest.approx(2.5, abs=0.1)


def _gain_set(Kp, Ki, K=K1, gain=0.0):
    return gains_from_dict(
        {
            "schema": "pa10_tuning.gains",
            "schema_version": 1,
            "name": "test",
            "outer_loop": {"K_per_s": np.diag(K).tolist()},
            "inner_loop": {"location": "controller", "Kp_Nm_s_per_rad": Kp, "Ki_Nm_per_rad": Ki, "period_s": 0.01},
            "controller": {"period_s": 0.01},
            "null_space": {"gain": gain},
        }
    )


def test_uniform_diagonal_gains_give_the_scalar_numbers(line_task):
    scalar = certify(EXAMPLE_CONSTANTS, line_task, _gain_set(1e6, 2e5, gain=2.5))
    uniform = certify(EXAMPLE_CONSTANTS, line_task, _gain_set([1e6] * 7, [2e5] * 7, gain=2.5))
    assert scalar.to_json() | {"provenance": None} == uniform.to_json() | {"provenance": None}
    assert scalar.analysis.split.strategy == "scalar"


def test_diagonal_with_equal_alpha_and_split_reduces_to_scalar():
    # docs/theory.md §8.1: with α_j = α and p_j = k_p, every quantity reduces to the scalar formulas.
    diagonal = Split(np.full(7, 0.2), np.full(7, 20.0), np.full(7, 1e7), "S1", 20.0)
    for settings_ in (PAPER_A, IMPROVED_B):
        a = analyse(EXAMPLE_CONSTANTS, TaskConstants(0.2, 0.5, 0.1), K1, diagonal, settings_)
        b = example1(settings_)
        assert (a.lambda1, a.lambda2, a.lambda3, a.varsigma) == (b.lambda1, b.lambda2, b.lambda3, b.varsigma)
        assert a.at(0.3) == b.at(0.3)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(st.floats(0.0, 2.0), st.floats(0.0, 2.0), st.floats(0.01, 0.99))
def test_required_gamma_is_monotone_in_r0_and_above_the_lower_bound(r0_a, r0_b, theta):
    low, high = sorted((r0_a, r0_b))
    for settings_ in (PAPER_A, IMPROVED_B):
        a_low, a_high = example1(settings_, r0=low), example1(settings_, r0=high)
        assert a_low.at(theta).sigma <= a_high.at(theta).sigma
        assert a_low.at(theta).gamma_required <= a_high.at(theta).gamma_required
        assert a_low.optimal_theta().gamma_required <= a_high.optimal_theta().gamma_required * (1 + 1e-12)
        for a in (a_low, a_high):
            assert a.at(theta).gamma_required >= a.gamma_lower_bound * (1 - 1e-12)  # (D9)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(st.floats(0.1, 100.0), st.floats(0.01, 10.0), st.floats(1e-3, 1.0))
def test_condition_33_boundary(k_p, lambda_m, ratio):
    # (33) strict: k_i just below 2 k_p^2 λm/(λM^2 - λm^2) holds, just above fails.
    lambda_M = lambda_m / ratio if ratio < 1 else lambda_m * 1.5
    bound = 2 * k_p**2 * lambda_m / (lambda_M**2 - lambda_m**2)
    constants = ModelConstants(lambda_m, lambda_M, lambda_M, 0.5, 20, 1.5, 3, 2, 4, 2)
    for factor, holds in ((1 - 1e-9, True), (1 + 1e-9, False)):
        split = Split.scalar(k_p, bound * factor, 7)
        a = analyse(constants, TaskConstants(0.2, 0.5, 0.1), K1, split, PAPER_A)
        assert a.eq33.holds is holds
        assert bool(a.lambda1_printed > 0) is holds  # (33) is exactly the condition for P1 > 0
        assert a.lambda1_improved > 0  # P1* > 0 for every α, k_p > 0 (D2)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(st.floats(0.1, 100.0), st.floats(0.1, 10.0))
def test_condition_39_boundary(lambda_min_K, k_J):
    # (39): λmin(K) k_p > k_J^2 / 4 is necessary and sufficient for Q > 0.
    constants = ModelConstants(0.05, 3, 3, 0.5, 20, k_J, 3, 2, 4, 2)
    boundary = k_J**2 / (4 * lambda_min_K)
    K = np.diag([lambda_min_K] * 3 + [2 * lambda_min_K] * 3)

    def at(factor: float):
        return analyse(constants, TaskConstants(0.2, 0.5, 0.1), K, Split.scalar(boundary * factor, 1.0, 7), IMPROVED_B)

    for factor, holds in ((1 + 1e-9, True), (1 - 1e-9, False)):
        assert at(factor).eq39.holds is holds
    for factor, holds in ((1 + 1e-6, True), (1 - 1e-6, False)):  # LAPACK resolves λmin(Q) at this distance
        assert bool(min(np.linalg.eigvalsh(np.array(at(factor).Q))) > 0) is holds
    a = at(3.0)
    assert a.lambda3 == pytest.approx(min(np.linalg.eigvalsh(np.array(a.Q))), rel=1e-9)  # (D3)


def test_one_dof_counterexample_to_smallest_entries():
    # docs/theory.md §8.2: J = 1, M = m, C = g = 0 is linear with characteristic polynomial
    # μ^3 + (k_p/m) μ^2 + ((k_i + k k_p)/m) μ + k k_i / m; Hurwitz iff k_i (k m - k_p) < k k_p^2.
    m, k, k_p = 1.0, 12.0, 5.0

    def largest_real_part(k_i: float) -> float:
        return float(np.max(np.roots([1, k_p / m, (k_i + k * k_p) / m, k * k_i / m]).real))

    boundary = k * k_p**2 / (k * m - k_p)
    assert boundary == pytest.approx(42.857142857, rel=1e-9)
    assert largest_real_part(40.0) == pytest.approx(-0.081, abs=5e-4)
    assert largest_real_part(45.0) == pytest.approx(0.057, abs=5e-4)
    assert largest_real_part(boundary * (1 - 1e-6)) < 0 < largest_real_part(boundary * (1 + 1e-6))
    # The smallest entries of Kp = diag(5, 5), Ki = diag(40, 45) form the stable pair (5, 40), yet joint 2
    # is unstable: the certificate uses α_max, so the pair is never judged by its smallest entries.
    split = Split.from_gains(np.array([5.0, 5.0]), np.array([40.0, 45.0]), "S1", 2.5)
    smallest = Split.from_gains(np.array([5.0, 5.0]), np.array([40.0, 40.0]), "S1", 2.5)
    constants = ModelConstants(1.0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0)
    task = TaskConstants(0.0, 0.0, 0.1)
    pair = analyse(constants, task, np.eye(1) * k, split, IMPROVED_B)
    alone = analyse(constants, task, np.eye(1) * k, smallest, IMPROVED_B)
    assert pair.split.alpha.max() == 9.0 and alone.split.alpha.max() == 8.0
    assert pair.varsigma[1] > alone.varsigma[1]


def test_paper_case_a_in_both_modes(pa10, line_task):
    from pa10_tuning.bounds import SamplingOptions, compute_model_bounds

    bounds = compute_model_bounds(pa10, options=SamplingOptions(2000, workers=1, refine_starts=1, progress=False))
    gains = load_gains("paper_case_a")
    rigorous = certify(bounds, line_task, gains)
    paper = certify(bounds, line_task, gains, CertificateOptions(mode="paper"))
    assert not rigorous.certified and not paper.certified
    assert rigorous.gap > 1e6  # docs/theory.md key finding 6: many orders of magnitude
    assert not paper.conditions["eq33"].holds and paper.conditions["eq33"].required
    assert not rigorous.conditions["eq33"].required
    for certificate in (rigorous, paper):
        text = certificate.verdict.lower()
        assert "not certified" in text and "unstable" not in text.replace("not a finding of instability", "")
        assert any("D_q" in a for a in certificate.assumptions)
        assert any("Continuous time" in a for a in certificate.assumptions)
        assert any("friction" in a for a in certificate.assumptions)
    assert any("covered by extension E1" in a for a in rigorous.assumptions)
    assert any("NOT covered" in a for a in paper.assumptions)


def test_paper_case_b_reports_what_it_cannot_assess(line_task):
    certificate = certify(EXAMPLE_CONSTANTS, line_task, load_gains("paper_case_b"))
    assert not certificate.certified and not certificate.assessable
    assert "unknown" in certificate.cannot_assess[0]
    assert certificate.requirement["Kp_required_Nm_s_per_rad"] > certificate.requirement["eq39_k_p_lower_bound"]
    assert certificate.to_json()["gamma_required"] is None


# ----------------------------------------------------------------------------------------------
# The certify command
# ----------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def planar_bounds(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bounds") / "planar.json"
    assert main(["bounds", "--robot", str(PLANAR), "--samples", "3000", "--workers", "1", "--out", str(out)]) == 0
    return out


def test_cli_certify_certified_exits_0_and_writes_json(planar_bounds, tmp_path, capsys):
    out = tmp_path / "certificate.json"
    arguments = ["--gains", str(PLANAR / "gains_high.yaml"), "--task", str(PLANAR / "task.yaml"), "--json", str(out)]
    assert main(["certify", "--bounds", str(planar_bounds), *arguments]) == 0
    assert "CERTIFIED (conditionally)" in capsys.readouterr().out
    document = json.loads(out.read_text())
    for key in ("certified", "mode", "conditions", "lambda1", "lambda2", "lambda3", "varsigma", "epsilon_max",
                "theta", "eta_bar", "sigma", "gamma_required", "gamma_available", "gamma_lower_bound",
                "ultimate_bound"):  # fmt: skip
        assert key in document
    assert document["certified"] is True and document["mode"] == "rigorous"
    assert {"holds", "margin"} <= set(document["conditions"]["eq33"]) and document["conditions"]["eq39"]["holds"]
    assert len(document["varsigma"]) == 3
    assert document["ultimate_bound"] < document["sigma"]
    assert document["gamma_required"] <= document["gamma_available"]


def test_cli_certify_not_certified_exits_1(planar_bounds, tmp_path, capsys):
    gains = tmp_path / "low.yaml"
    text = (PLANAR / "gains_high.yaml").read_text().replace("2.0e7", "50").replace("1.0e7", "20")
    gains.write_text(text.replace("robot: .", f"robot: {PLANAR}"))
    code = main(["certify", "--bounds", str(planar_bounds), "--gains", str(gains), "--task", str(PLANAR / "task.yaml")])
    assert code == 1
    printed = capsys.readouterr().out
    assert "NOT CERTIFIED" in printed and "not a finding of instability" in printed


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("K_per_s: [2, 2]", "K_per_s: [[2, 1], [1, 0.2]]"), "K_per_s = [[2, 1], [1, 0.2]]: expected a symmetric pos"),
        (("K_per_s: [2, 2]", "K_per_s: [[2, 1], [0, 2]]"), "symmetric positive definite matrix (K is not sym"),
        (("Kp_Nm_s_per_rad: 2.0e7", "Kp_Nm_s_per_rad: -3"), "Kp_Nm_s_per_rad = -3: expected a positive finite number"),
        (("Ki_Nm_per_rad: 1.0e7", "Ki_Nm_per_rad: .nan"), "Ki_Nm_per_rad = nan: expected a positive finite number"),
        (("K_per_s: [2, 2]", "K_per_s: [2, 2, 2]"), "expected 2 diagonal entries or an 2x2 matrix"),
        (("Kp_Nm_s_per_rad: 2.0e7", "Kp_Nm_s_per_rad: [1, 2, 3]"), "expected one number or 2 numbers"),
    ],
)  # fmt: skip
def test_cli_certify_bad_gains_exit_2(planar_bounds, tmp_path, capsys, edit, message):
    gains = tmp_path / "bad.yaml"
    text = (PLANAR / "gains_high.yaml").read_text()
    assert edit[0] in text
    gains.write_text(text.replace(*edit).replace("robot: .", f"robot: {PLANAR}"))
    if "[1, 2, 3]" in edit[1]:
        gains.write_text(gains.read_text().replace("Ki_Nm_per_rad: 1.0e7", "Ki_Nm_per_rad: [1, 2, 3]"))
    code = main(["certify", "--bounds", str(planar_bounds), "--gains", str(gains), "--task", str(PLANAR / "task.yaml")])
    error = capsys.readouterr().err
    assert code == 2 and message in error and error.count("\n") == 1


def test_cli_certify_negative_r0_exits_2(planar_bounds, tmp_path, capsys):
    task = tmp_path / "task.yaml"
    text = (PLANAR / "task.yaml").read_text().replace("initial_error_bound: 0.05", "initial_error_bound: -0.1")
    task.write_text(text.replace("robot: .", f"robot: {PLANAR}"))
    code = main(
        ["certify", "--bounds", str(planar_bounds), "--gains", str(PLANAR / "gains_high.yaml"), "--task", str(task)]
    )
    error = capsys.readouterr().err
    assert code == 2 and "initial_error_bound = -0.1: expected a number >= 0" in error


def test_cli_certify_bounds_of_another_robot_exits_2(tmp_path, capsys, pa10):
    from pa10_tuning.bounds import SamplingOptions, compute_model_bounds

    bounds = compute_model_bounds(pa10, options=SamplingOptions(500, workers=1, refine_starts=0, progress=False))
    path = bounds.save(tmp_path / "pa10.json")
    code = main(
        [
            "certify",
            "--bounds",
            str(path),
            "--gains",
            str(PLANAR / "gains_high.yaml"),
            "--task",
            str(PLANAR / "task.yaml"),
        ]
    )
    error = capsys.readouterr().err
    assert code == 2 and "bounds.robot.model_hash" in error and "belongs to another robot model" in error
    assert error.count("\n") == 1


def test_certificate_theta_is_validated():
    with pytest.raises(Exception, match=r"theta = 1.5: expected a number in \(0, 1\)"):
        CertificateOptions(theta=1.5)
    assert math.isfinite(example1(IMPROVED_B).at(0.9).gamma_required)


# ----------------------------------------------------------------------------------------------
# Variant A's premise (issue 11, item 17) and the bounds in the task's terms (item 18)
# ----------------------------------------------------------------------------------------------


def _planar_gains(tmp_path: Path, kp: str, ki: str, k: str = "2") -> Path:
    """gains_high.yaml with other PI gains and outer gain, the robot named by its absolute path."""
    text = (PLANAR / "gains_high.yaml").read_text().replace("2.0e7", kp).replace("1.0e7", ki)
    text = text.replace("K_per_s: [2, 2]", f"K_per_s: [{k}, {k}]").replace("robot: .", f"robot: {PLANAR}")
    path = tmp_path / f"gains_{kp}_{k}.yaml"
    path.write_text(text)
    return path


def _planar_task(tmp_path: Path, duration_s: float, r0: float) -> Path:
    text = (PLANAR / "task.yaml").read_text().replace("duration_s: 4.0", f"duration_s: {duration_s}")
    text = text.replace("initial_error_bound: 0.05", f"initial_error_bound: {r0}")
    text = text.replace("robot: .", f"robot: {PLANAR}")
    path = tmp_path / "task.yaml"
    path.write_text(text)
    return path


def test_paper_mode_is_not_certified_when_variant_a_premise_fails(planar_bounds, tmp_path, capsys):
    # K_p = 2e8, K_i = 1e8: (33), (39), (48) and (49) all hold in paper mode, but on the ball |z| <= σ the joint
    # speed bound a_N + (b+1)σ (~45 rad/s) is far above V̄ = |(3, 3)| = 4.24 rad/s, the speed for which the
    # constant k_dJp of variant A was computed (docs/theory.md §6.3, W1). The old code printed CERTIFIED.
    out = tmp_path / "paper.json"
    arguments = ["--gains", str(_planar_gains(tmp_path, "2.0e8", "1.0e8")), "--task", str(PLANAR / "task.yaml")]
    assert main(["certify", "--bounds", str(planar_bounds), *arguments, "--mode", "paper", "--json", str(out)]) == 1
    printed = capsys.readouterr().out
    assert "NOT CERTIFIED: the premise of ς variant A fails: a_N + (b+1) σ = " in printed
    assert "not a finding of instability" in printed
    document = json.loads(out.read_text())
    assert document["certified"] is False and document["ultimate_bound"] is None
    premise = document["conditions"]["variant_a_speed"]
    assert premise["required"] and not premise["holds"]
    assert premise["rhs"] == pytest.approx(math.hypot(3.0, 3.0), rel=1e-12)  # the planar arm's speed limits
    assert premise["lhs"] > 10 * premise["rhs"]
    others = ("eq33", "eq39", "eq48", "eq49")
    assert all(document["conditions"][name]["holds"] for name in others)  # the premise alone fails
    assert document["verdict"].startswith("NOT CERTIFIED: the premise of ς variant A fails")
    assert all(not entry["certified"] for entry in document["split_search"].values())


def test_paper_mode_certifies_when_variant_a_premise_holds(tmp_path):
    # The same arm with V̄ = 100 rad/s (k_dJp = k'_dJp V̄ grows with it) and K_p = 2e10: the premise
    # a_N + (b+1)σ ~ 24 rad/s <= 100 rad/s holds, and the certificate is granted.
    from pa10_tuning.bounds import ConfigurationDomain, SamplingOptions, compute_model_bounds
    from pa10_tuning.robot import load_robot

    robot = load_robot(PLANAR)
    domain = ConfigurationDomain.for_robot(robot, joint_speed_bound_rad_s=100.0)
    bounds = compute_model_bounds(robot, domain, SamplingOptions(3000, seed=0, workers=1, progress=False))
    gains = load_gains(_planar_gains(tmp_path, "2.0e10", "1.0e10", "1"))
    certificate = certify(bounds, load_task(PLANAR / "task.yaml"), gains, CertificateOptions(mode="paper"), robot)
    premise = certificate.conditions["variant_a_speed"]
    assert premise.holds and premise.rhs == 100.0 and premise.lhs < 100.0
    assert certificate.certified and certificate.failed_premise is None
    assert any("premise a_N + (b+1) σ" in a and "holds" in a for a in certificate.assumptions)


def test_variant_b_has_no_speed_premise(planar_bounds):
    bounds = ModelBounds.load(planar_bounds)
    certificate = certify(bounds, load_task(PLANAR / "task.yaml"), load_gains(PLANAR / "gains_high.yaml"))
    assert certificate.certified and "variant_a_speed" not in certificate.conditions


def test_workspace_reach_of_the_planar_arm_and_the_pa10(pa10):
    # Planar 2R URDF: links of 1.0 m and 0.8 m. PA10-7CE to the flange: 0.45 + 0.48 + 0.07 m after the shoulder
    # (docs/model.md's link lengths; the 0.317 m base-to-shoulder offset does not move with the joints).
    from pa10_tuning.certificates.proposition1 import workspace_reach
    from pa10_tuning.robot import load_robot

    assert workspace_reach(load_robot(PLANAR)) == pytest.approx(1.8, abs=1e-12)
    assert workspace_reach(pa10) == pytest.approx(1.0, abs=1e-12)


def test_task_terms_criterion():
    from pa10_tuning.certificates.proposition1 import TaskTerms

    six = ("x", "y", "z", "alpha", "beta", "gamma")
    empty = TaskTerms(sigma=54.0, ultimate_bound=54.0, reaching_time_s=0.0, reach_m=1.0, has_position=True,
                      has_orientation=True)  # fmt: skip
    assert empty.vacuous and empty.sigma_vacuous and empty.workspace_diameter_m == 2.0
    assert "position errors up to 54 m and orientation errors up to 54 rad" in empty.describe()
    assert "from the start (T = 0" in empty.describe() and "about 2 m across" in empty.describe()
    edge = TaskTerms.of(2.0, 1.999, 3.0, None, six)
    assert not edge.vacuous and edge.allows_everything(5.0) is None  # no robot: the reach is unknown
    useful = TaskTerms(0.5, 0.01, 2.0, 1.0, True, True)
    assert not useful.vacuous and not useful.sigma_vacuous and useful.allows_everything(2.0)
    orientation_only = TaskTerms(4.0, 3.2, 1.0, None, False, True)
    assert orientation_only.vacuous  # beyond π rad any orientation is allowed


def test_a_certificate_whose_bound_exceeds_the_workspace_is_reported_vacuous(planar_bounds, tmp_path, capsys):
    # A 0.1 s cycloid with r0 = 5 and K_p = 2e10: certified, but κη̄ ~ 21 m against a workspace 3.6 m across.
    task = _planar_task(tmp_path, 0.1, 5.0)
    out = tmp_path / "vacuous.json"
    gains = _planar_gains(tmp_path, "2.0e10", "1.0e10")
    arguments = ["--bounds", str(planar_bounds), "--gains", str(gains), "--task", str(task), "--json", str(out)]
    assert main(["certify", *arguments]) == 0
    printed = capsys.readouterr().out
    document = json.loads(out.read_text())
    assert document["certified"] is True and document["vacuous"] is True
    terms = document["bound_in_task_terms"]
    assert terms["workspace_diameter_m"] == pytest.approx(3.6, abs=1e-12) and terms["vacuous"] is True
    assert terms["position_error_allowed_m"]["ultimate"] == document["ultimate_bound"] >= 3.6
    assert terms["position_error_allowed_m"]["uniform"] == document["sigma"]
    assert document["verdict"].startswith(
        f"CERTIFIED (vacuous: the ultimate bound κη̄ = {document['ultimate_bound']:.3g} allows position errors up to "
    )
    assert "a workspace about 3.6 m across" in document["verdict"] and "VACUOUS" in printed
    # the same gains on the 4 s task with r0 = 0.05: a useful bound, stated in the task's terms
    assert main(["certify", *arguments[:4], "--task", str(PLANAR / "task.yaml"), "--json", str(out)]) == 0
    document = json.loads(out.read_text())
    assert document["vacuous"] is False and document["bound_in_task_terms"]["vacuous"] is False
    assert document["verdict"].startswith("CERTIFIED (conditionally)")
    assert f"allows position errors up to {document['ultimate_bound']:.3g} m" in document["verdict"]
