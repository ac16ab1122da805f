"""Gain synthesis: known optima, re-certification, gain files and the tune command."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from pa10_tuning.bounds import ModelBounds, SamplingOptions, compute_model_bounds
from pa10_tuning.certificate import (
    AnalysisSettings,
    CertificateOptions,
    ModelConstants,
    Split,
    analyse,
    certify,
    task_constants,
)
from pa10_tuning.cli import main
from pa10_tuning.gainfiles import CERTIFIED_ONLY_FILE, IMPLEMENTABLE_FILES, write_gain_files
from pa10_tuning.gains import GainSet, load_gains
from pa10_tuning.robot import load_robot
from pa10_tuning.synthesis import Limits, Start, SynthesisOptions, build_problem, solve_problem, synthesize
from pa10_tuning.task import load_task

PLANAR = Path(__file__).parent / "data" / "planar_2r"


@pytest.fixture(scope="module")
def planar_setup(tmp_path_factory):
    robot = load_robot(PLANAR)
    bounds = compute_model_bounds(
        robot, options=SamplingOptions(3000, seed=2, workers=1, refine_starts=1, progress=False)
    )
    path = bounds.save(tmp_path_factory.mktemp("planar") / "bounds.json")
    return bounds, path, load_task(PLANAR / "task.yaml")


@pytest.fixture(scope="module")
def pa10_setup(tmp_path_factory, pa10):
    bounds = compute_model_bounds(
        pa10, options=SamplingOptions(4000, seed=0, workers=1, refine_starts=1, progress=False)
    )
    path = bounds.save(tmp_path_factory.mktemp("pa10") / "bounds.json")
    task = load_task("paper_line")
    return bounds, path, task, synthesize(bounds, task)


def _problem(bounds, task, fixed):
    options = SynthesisOptions()
    constants = ModelConstants.from_bounds(bounds)
    settings = AnalysisSettings.for_mode("rigorous")
    task_c = task_constants(task, GainSet("probe", np.eye(2), None, None, "drives", 0.01, 0.01))
    limits = Limits.compute(bounds, options)
    problem = build_problem("certified", constants, task_c, settings, limits, options, 2, 2, fixed=fixed)
    return problem, constants, task_c, settings, options


def test_certified_problem_with_fixed_gains_recovers_the_closed_form_gamma(planar_setup):
    # With K, p and α pinned, the smallest certifying γ is (1 + μ) min_θ γ_req(θ) of the certificate.
    bounds, _, task = planar_setup
    fixed = {"K": np.array([2.0, 2.0]), "p": np.array([5.0, 5.0]), "alpha": np.array([0.5, 0.5])}
    problem, constants, task_c, settings, options = _problem(bounds, task, fixed)
    values = solve_problem(problem, Start(fixed["K"], fixed["p"], fixed["alpha"], 1e6, 0.1))
    analysis = analyse(constants, task_c, np.diag(fixed["K"]), Split.scalar(5.0, 2.5, 2), settings)
    expected = (1 + options.condition_margin) * analysis.optimal_theta().gamma_required
    assert values["gamma"] == pytest.approx(expected, rel=1e-6)
    assert values["theta"] == pytest.approx(analysis.optimal_theta().theta, rel=1e-3)


def test_certified_problem_over_a_scalar_outer_gain_matches_a_fine_grid(planar_setup):
    # p and α pinned, K free: the optimum over K = k I from a 1500-point grid of the certificate's
    # closed forms (only k_K and λmin(K) matter, so equal entries are optimal).
    bounds, _, task = planar_setup
    fixed = {"p": np.array([5.0, 5.0]), "alpha": np.array([0.5, 0.5])}
    problem, constants, task_c, settings, options = _problem(bounds, task, fixed)
    values = solve_problem(problem, Start(np.array([3.0, 3.0]), fixed["p"], fixed["alpha"], 1e6, 0.1))
    grid = np.logspace(-1.5, 1.5, 1500)
    required = []
    for k in grid:
        analysis = analyse(constants, task_c, k * np.eye(2), Split.scalar(5.0, 2.5, 2), settings)
        floor = (1 + options.condition_margin) * constants.k_J**2 / 4 / 5.0  # (39) with the NLP's margin
        required.append(analysis.optimal_theta().gamma_required if analysis.valid and k >= floor else math.inf)
    best = int(np.argmin(required))
    assert values["gamma"] == pytest.approx((1 + options.condition_margin) * required[best], rel=5e-3)
    assert np.allclose(values["K"], values["K"][0], rtol=1e-3)
    assert values["K"][0] == pytest.approx(grid[best], rel=0.02)


def test_pa10_synthesis_states_the_gap_and_recertifies(pa10_setup):
    bounds, _, task, result = pa10_setup
    assert not result.both_possible
    assert "No gain set is both certified and implementable" in result.statement
    recommended, certified_set = result.recommended, result.certified
    assert recommended is not None and recommended.implementable and not recommended.certified
    assert certified_set is not None and certified_set.certified and not certified_set.implementable
    for item in (recommended, certified_set):  # the verdicts are certify's own, with its default split search
        again = certify(bounds, task, item.gains, CertificateOptions(mode="rigorous"))
        assert item.certified == again.certified and item.certificate.verdict == again.verdict
        assert item.certificate.gamma_available == again.gamma_available
    # σ = κη̄ ~ 54 (SI) against a workspace 2 m across: certified, and said to be vacuous (issue 11, item 18)
    assert certified_set.certificate.vacuous and certified_set.certificate.verdict.startswith("CERTIFIED (vacuous: ")
    assert result.sdp["lambda3_max_within_limits"] <= 0 or recommended.certificate.gap is not None
    assert np.all(recommended.effort_use <= 1.0) and recommended.sampled_data.ok


def test_gain_files_round_trip(pa10_setup, tmp_path):
    bounds, path, task, result = pa10_setup
    written = write_gain_files(result, bounds, task, tmp_path / "out", path, write_certified=True)
    names = sorted(p.name for p in written)
    # issue 19: each file's name says what it holds (gains.yaml is only ever the set 'pa10-tune run' chose to load)
    assert names == sorted([*IMPLEMENTABLE_FILES, CERTIFIED_ONLY_FILE])
    assert CERTIFIED_ONLY_FILE == "proposition1_certified_not_implementable.yaml"
    loaded = load_gains(tmp_path / "out" / "proposition1_implementable.yaml")
    original = result.recommended.gains
    np.testing.assert_allclose(loaded.K, original.K, rtol=1e-15)
    np.testing.assert_allclose(loaded.Kp, original.Kp, rtol=1e-15)
    np.testing.assert_allclose(loaded.Ki, original.Ki, rtol=1e-15)
    assert loaded.controller_period_s == original.controller_period_s
    assert loaded.null_space_gain == original.null_space_gain
    as_json = json.loads((tmp_path / "out" / "proposition1_implementable.json").read_text())
    assert as_json == yaml.safe_load((tmp_path / "out" / "proposition1_implementable.yaml").read_text())
    assert as_json["provenance"]["bounds_file_hash"].startswith("sha256:")
    assert as_json["provenance"]["model_hash"] == bounds.model_hash
    assert as_json["provenance"]["certificate"]["certified"] is False
    # One number from one place (issue 11, item 21): the file states what `certify` says of the file itself.
    from pa10_tuning.certificate import certify_files

    recorded = as_json["provenance"]["certificate"]
    for name in ("proposition1_implementable.yaml", CERTIFIED_ONLY_FILE):
        document = yaml.safe_load((tmp_path / "out" / name).read_text())["provenance"]["certificate"]
        again = certify_files(str(path), str(tmp_path / "out" / name), "paper_line").summary()
        for key in ("certified", "vacuous", "verdict", "gamma_available", "gamma_required_min", "gamma_gap", "sigma"):
            assert document[key] == again[key], (name, key)
    assert recorded["gamma_available"] == result.recommended.certificate.gamma_available
    assert "pin" in as_json["provenance"]["versions"]
    ros = yaml.safe_load((tmp_path / "out" / "proposition1_implementable.ros2_control.yaml").read_text())
    parameters = ros["pa10_joint_velocity_pi"]["ros__parameters"]
    joints = bounds.robot["joint_names"]
    assert parameters["dof_names"] == joints
    for j, joint in enumerate(joints):
        entry = parameters["gains"][joint]
        assert set(entry) >= {
            "p",
            "i",
            "d",
            "i_clamp_max",
            "i_clamp_min",
            "antiwindup_strategy",
            "u_clamp_max",
            "u_clamp_min",
        }
        assert entry["p"] == pytest.approx(original.Kp[j], rel=1e-15) and entry["i"] == pytest.approx(
            original.Ki[j], rel=1e-15
        )
        assert entry["u_clamp_max"] == bounds.robot["effort_limit_Nm"][j] == -entry["u_clamp_min"]
    assert ros["controller_manager"]["ros__parameters"]["update_rate"] == 100
    certified_only = (tmp_path / "out" / CERTIFIED_ONLY_FILE).read_text()
    assert "CERTIFIED BUT NOT IMPLEMENTABLE" in certified_only
    assert load_gains(tmp_path / "out" / CERTIFIED_ONLY_FILE).Kp.max() > 1e6


def test_certified_only_file_needs_the_flag(pa10_setup, tmp_path):
    bounds, path, task, result = pa10_setup
    names = {p.name for p in write_gain_files(result, bounds, task, tmp_path, path)}
    assert CERTIFIED_ONLY_FILE not in names and not (tmp_path / CERTIFIED_ONLY_FILE).exists()


def test_cli_tune_writes_files_and_exits_0(planar_setup, tmp_path, capsys):
    _, path, _ = planar_setup
    out = tmp_path / "gains"
    code = main(
        [
            "tune",
            "--bounds",
            str(path),
            "--task",
            str(PLANAR / "task.yaml"),
            "--out-dir",
            str(out),
            "--json",
            str(tmp_path / "s.json"),
            "--objective",
            "ultimate-bound",  # Proposition 1's synthesis (the default objective is tracking, for any arm)
        ]
    )
    printed = capsys.readouterr().out
    assert code == 0
    written = out / "proposition1_implementable.yaml"
    assert "recommended" in printed and "sampled data" in printed and f"wrote {written}" in printed
    assert (out / "proposition1_implementable.ros2_control.yaml").exists()
    assert json.loads((tmp_path / "s.json").read_text())["recommended"] and not (out / "gains.yaml").exists()
    assert main(["certify", "--bounds", str(path), "--gains", str(written), "--task", str(PLANAR / "task.yaml")]) in (
        0,
        1,
    )


def test_cli_tune_without_an_implementable_set_exits_1(planar_setup, tmp_path, capsys):
    # r0 so large that no PI torque fits the effort limits on the initial-error ball.
    _, path, _ = planar_setup
    task = tmp_path / "task.yaml"
    task.write_text(
        (PLANAR / "task.yaml")
        .read_text()
        .replace("initial_error_bound: 0.05", "initial_error_bound: 1.0e+6")
        .replace("robot: .", f"robot: {PLANAR}")
    )
    out = tmp_path / "gains"
    argv = ["tune", "--bounds", str(path), "--task", str(task), "--out-dir", str(out), "--objective", "ultimate-bound"]
    assert main(argv) == 1
    assert "There is no recommended set" in capsys.readouterr().out
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--period-s", "0"], "--period-s = 0.0: expected a positive period"),
        (["--gain-margin", "0.5"], "--gain-margin = 0.5: expected a number > 1"),
        (["--objective", "fastest"], "argument --objective: invalid choice"),
    ],
)
def test_cli_tune_bad_input_exits_2(planar_setup, tmp_path, capsys, arguments, message):
    _, path, _ = planar_setup
    out = tmp_path / "gains"
    assert (
        main(
            [
                "tune",
                "--bounds",
                str(path),
                "--task",
                str(PLANAR / "task.yaml"),
                "--out-dir",
                str(out),
                "--objective",
                "ultimate-bound",
                *arguments,
            ]
        )
        == 2
    )
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1
    assert not out.exists()


def test_bounds_file_without_effort_limits_is_rejected(planar_setup):
    _, path, task = planar_setup
    document = json.loads(Path(path).read_text())
    del document["robot"]["effort_limit_Nm"]
    with pytest.raises(Exception, match="effort_limit_Nm"):
        synthesize(ModelBounds.from_json(document), task)
