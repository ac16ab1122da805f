"""The frozen-configuration sampled-data certificate (``pa10-tune verify``): its linear model against the
simulator's own components, its reduction to the per-axis check, and its verdicts on the chapter's sets."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pa10_tuning.bounds import ConfigurationDomain
from pa10_tuning.certificates import linear
from pa10_tuning.cli import main
from pa10_tuning.emulator import SERVO_ON, TORQUE_MODE, DriveBank, DriveSettings
from pa10_tuning.emulator.ticks import PythonTicks
from pa10_tuning.gains import load_gains
from pa10_tuning.model import ArmModel, pseudo_inverse
from pa10_tuning.robot import load_robot
from pa10_tuning.sampled_data import assess_loops
from pa10_tuning.simulation import RigidBodyPlant, SimulationOptions, simulate
from pa10_tuning.task import load_task

DATA = Path(__file__).parent / "data"
SYNTHESIZED_A = DATA / "gains_case_a_synthesized.yaml"
#: Few configurations: the tests check the machinery; the CLI's defaults are 500 + 100.
QUICK = {"configurations": 12, "task_configurations": 10, "lyapunov": False}


@pytest.fixture(scope="module")
def line_task():
    return load_task("paper_line")


@pytest.fixture(scope="module")
def domain(pa10):
    return ConfigurationDomain.for_robot(pa10)


def _rmrc_without_null_space(arm: ArmModel, gains, q_star: np.ndarray):
    """The RMRC law of Eq. (13) with the reference frozen at h(q*), ẋ_d = 0 and no secondary task."""
    target = arm.pose(q_star)

    def law(q: np.ndarray) -> np.ndarray:
        error = target - arm.pose(q)
        error[3:] = (error[3:] + np.pi) % (2 * np.pi) - np.pi
        return pseudo_inverse(arm.analytic_jacobian(q)) @ (gains.K @ error)

    return law


def _frame_map(robot, gains, case: str, q_star: np.ndarray):
    """The simulator's own closed loop over one frame, from its components (the drives' step and the rigid-body
    plant through the reference tick engine, the runtime controller's laws), with the wire's count quantisation
    bypassed: the commands reach the drives as floats."""
    n = robot.n_joints
    arm = ArmModel(robot)
    law = _rmrc_without_null_space(arm, gains, q_star)
    dt = DriveSettings().velocity_period_s
    engine = PythonTicks()
    Kp, Ki = gains.joint_gains(n) if gains.inner_gains_known else (None, None)

    def step(state: np.ndarray) -> np.ndarray:
        parts = np.split(state, len(state) // n)
        plant = RigidBodyPlant(robot, parts[0], friction=False)
        plant.qdot = parts[1].copy()
        drives = DriveBank()
        if case == "B":
            integrator, applied, command = parts[2], parts[3], parts[4]
            drives.set_command(np.full(7, SERVO_ON), np.zeros(7, np.int64), np.zeros(7, np.int64))
            drives._speed_target = command.copy()  # a float speed command: no count quantisation
            drives._integrator, drives._applied = integrator.copy(), applied.copy()
            engine.run(drives, plant, round(gains.controller_period_s / dt), dt)
            return np.concatenate([plant.q, plant.qdot, drives._integrator, drives._applied, law(parts[0])])
        applied, command, xi = parts[2], parts[3], parts[4]
        drives.set_command(np.full(7, SERVO_ON | TORQUE_MODE), np.zeros(7, np.int64), np.zeros(7, np.int64))
        drives._torque_reference = command.copy()  # a float torque command: no count quantisation
        drives._applied = applied.copy()
        engine.run(drives, plant, round(gains.inner_period_s / dt), dt)
        velocity = law(parts[0])
        speed_error = velocity - parts[1]
        return np.concatenate(
            [plant.q, plant.qdot, drives._applied, Kp * speed_error + Ki * xi, xi + gains.inner_period_s * speed_error]
        )

    return step


def _equilibrium(robot, gains, case: str, q_star: np.ndarray) -> np.ndarray:
    n = robot.n_joints
    gravity = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q_star)
    zero = np.zeros(n)
    if case == "B":
        return np.concatenate([q_star, zero, gravity, gravity, zero])
    _, Ki = gains.joint_gains(n)
    return np.concatenate([q_star, zero, gravity, gravity, gravity / Ki])


@pytest.mark.parametrize(("gains_name", "case"), [("paper_case_b", "B"), (SYNTHESIZED_A, "A")])
def test_eigenvalues_match_a_finite_difference_linearisation_of_the_simulator(pa10, line_task, gains_name, case):
    # At rest on a configuration (no secondary task, so that it is an equilibrium), the Jacobian of the
    # simulator's frame map by central differences against the certificate's lifted matrix (the simulator's
    # semi-implicit Euler, no friction): the matrices to 1e-9 relative, every eigenvalue of magnitude above 0.05
    # to 1e-4 relative. The drives' fast modes (|λ| ≈ 0.025 per frame, seven of them close together) are as
    # sensitive as a near-repeated cluster is: 1e-11 of difference in the matrix moves them by ~3e-6, so they
    # are compared to 1e-5 absolute.
    gains = dataclasses.replace(load_gains(gains_name), null_space_gain=0.0)
    options = linear.VerifyOptions(case=case, integration="semi-implicit-euler", friction=False)
    for q_star in (line_task.start_configuration_rad, line_task.start_configuration_rad + 0.2):
        step = _frame_map(pa10, gains, case, q_star)
        rest = _equilibrium(pa10, gains, case, q_star)
        np.testing.assert_allclose(step(rest), rest, atol=1e-9)  # it is an equilibrium of the simulator
        size = rest.size
        scales = np.maximum(np.abs(rest), 1.0)
        jacobian = np.empty((size, size))
        for j in range(size):
            h = 1e-5 * scales[j]
            plus, minus = rest.copy(), rest.copy()
            plus[j] += h
            minus[j] -= h
            jacobian[:, j] = (step(plus) - step(minus)) / (2 * h)
        model = linear.frozen_loop(pa10, gains, line_task, q_star, options).A
        assert np.max(np.abs(jacobian - model)) <= 1e-9 * np.max(np.abs(model))
        expected = np.linalg.eigvals(jacobian)
        got = np.linalg.eigvals(model)
        for value in got:
            nearest = expected[np.argmin(np.abs(expected - value))]
            tolerance = 1e-4 * abs(value) if abs(value) > 0.05 else 1e-5
            assert abs(nearest - value) <= tolerance, (value, nearest)
        assert linear.spectral_radius(model) == pytest.approx(max(abs(expected)), rel=1e-4)


def test_on_a_decoupled_arm_the_verdicts_equal_the_per_axis_check():
    # Diagonal, constant M and no gravity stiffness (a Cartesian arm): the frozen loop is the per-axis one, so
    # both say the same of comfortable, unstable and badly damped gain sets (torque mode, no current lag).
    robot = load_robot(DATA / "cartesian_3p")
    task = load_task(DATA / "cartesian_3p" / "task.yaml")
    domain = ConfigurationDomain.for_robot(robot)
    mass = np.diag(pin.crba(robot.model, robot.model.createData(), np.zeros(3)))
    base = load_gains(SYNTHESIZED_A)
    options = linear.VerifyOptions(
        case="A", drive_settings=DriveSettings(current_lag_s=None), friction=False, configurations=3,
        task_configurations=3, lyapunov_configurations=3, predict=False, lyapunov=False,
    )  # fmt: skip
    verdicts = []
    for k, (kp_per_mass, alpha) in {
        "comfortable": (20.0, 2.0),
        "unstable": (250.0, 2.0),
        "low margin": (90.0, 2.0),
    }.items():
        Kp = kp_per_mass * mass
        gains = dataclasses.replace(
            base, name=k, K=np.diag([3.0, 3.0, 3.0]), Kp=Kp, Ki=alpha * Kp, null_space_gain=0.0, robot=None
        )
        per_axis = assess_loops(gains.K, Kp, alpha * Kp, mass, mass, gains.controller_period_s, gains.inner_period_s)
        certificate = linear.verify(robot, gains, task, domain, options)
        frozen_ok = certificate.spectral_radius["max"] < 1 and (
            certificate.margins["gain_margin_min"] >= 2 and certificate.margins["phase_margin_deg_min"] >= 30
        )
        verdicts.append((k, per_axis.ok, frozen_ok))
    assert verdicts == [("comfortable", True, True), ("unstable", False, False), ("low margin", False, False)]


def test_the_chapters_case_a_is_not_certified_and_unstable_without_friction(pa10, line_task, domain):
    # As the simulator: it diverges at 0.38 s at joint 7.
    options = linear.VerifyOptions(case="A", **QUICK)
    certificate = linear.verify(pa10, load_gains("paper_case_a"), line_task, domain, options)
    assert not certificate.certified
    assert certificate.spectral_radius["max"] > 1.5 and certificate.spectral_radius["along_task_max"] > 1.5
    assert "unstable" in certificate.reasons[0] and "NOT CERTIFIED" in certificate.statement


def test_the_chapters_case_b_is_stable_with_a_uniform_K_margin_between_1_25_and_2(pa10, line_task, domain):
    # The simulator with K scaled: x1.25 tracks at 0.45 mm, x1.5 lightly damped, x2 at 32 mm, x3 diverges.
    options = linear.VerifyOptions(case="B", **QUICK)
    certificate = linear.verify(pa10, load_gains("paper_case_b"), line_task, domain, options)
    assert certificate.spectral_radius["max"] < 1.0
    assert 1.25 < certificate.margins["uniform_K_gain_margin_along_task"] < 2.0
    mode = certificate.slowest_mode
    assert mode["kind"] == "self-motion" and 0.999 < mode["rho"] < 1.0  # λ = 0.7: ≈ 2λ/range² per second
    assert mode["decay_time_s"] > 10.0


def test_the_predicted_peak_error_holds_in_simulation_for_the_chapters_case_b(pa10, line_task, domain):
    options = linear.VerifyOptions(case="B", **QUICK)
    predicted = linear.verify(pa10, load_gains("paper_case_b"), line_task, domain, options).predicted_peak_error
    simulated = simulate(pa10, load_gains("paper_case_b"), line_task, SimulationOptions(case="B")).summary
    peak = simulated["peak_position_error_after_settling_m"]
    assert predicted["after_s"] == simulated["settling_excluded_s"] == 0.5
    assert peak <= predicted["position_m"] <= 3.0 * peak  # it holds, and it is not vacuous
    assert simulated["peak_orientation_error_after_settling_rad"] <= predicted["orientation_rad"]


def test_margins_by_closed_loop_eigenvalues_equal_the_frequency_response_ones():
    import control

    from pa10_tuning.sampled_data import margins, pi_loop

    for ratio, alpha in ((30.0, 5.0), (60.0, 10.0), (10.0, 1.0)):
        loop = pi_loop(ratio, alpha, 0.01, 1)
        gm, pm = margins(loop)
        realisation = control.tf2ss(loop)
        A, b, c = realisation.A, realisation.B.ravel(), -realisation.C.ravel()  # L = −c (zI − A)⁻¹ b
        assert linear.phase_margin_deg(A, b, c) == pytest.approx(pm, abs=0.01)
        _, upper = linear.gain_interval(A, b, c)
        assert upper == pytest.approx(gm, rel=2e-3)


def test_common_lyapunov_function_is_verified_on_every_matrix():
    rng = np.random.default_rng(0)
    base = np.diag([0.9, 0.5, -0.3])
    family = [base + 0.02 * rng.normal(size=(3, 3)) for _ in range(12)]
    found, rho, P = linear.common_lyapunov(family, initial=3)
    assert found and P is not None and rho < 1
    for A in family:  # the certificate's ρ holds on all twelve, not only on the three it started with
        assert np.max(np.linalg.eigvalsh(A.T @ P @ A - rho**2 * P)) <= 1e-9 * np.max(np.abs(P))
    unstable = [np.diag([1.01, 0.5, 0.1])]
    assert linear.common_lyapunov(unstable) == (False, math.inf, None)


def test_verify_cli_writes_every_key_and_exits_1_when_not_certified(tmp_path, capsys):
    bounds = tmp_path / "bounds.json"
    assert main(["bounds", "--samples", "600", "--workers", "1", "--out", str(bounds)]) == 0
    out = tmp_path / "verify.json"
    code = main(["verify", "--gains", "paper_case_a", "--task", "paper_line", "--bounds", str(bounds),
                 "--configurations", "6", "--task-configurations", "4", "--json", str(out)])  # fmt: skip
    assert code == 1
    document = json.loads(out.read_text())
    for key, inner in {
        "spectral_radius": ("max", "at_q", "along_task_max"), "common_lyapunov": ("found", "rho"),
        "margins": ("gain_margin_min", "phase_margin_deg_min", "at_q", "uniform_K_gain_margin"),
        "slowest_mode": ("rho", "decay_time_s", "kind"), "predicted_peak_error": ("position_m", "orientation_rad"),
        "configurations": ("domain", "task"),
    }.items():  # fmt: skip
        assert set(inner) <= set(document[key]), key
    assert document["certified"] is False and document["case"] == "A" and "rho_max_required" in document
    assert "NOT CERTIFIED" in capsys.readouterr().out
    assert (
        main(["verify", "--gains", "paper_case_b", "--task", "paper_line", "--bounds", str(tmp_path / "none.json")])
        == 2
    )
