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


def _rmrc_without_null_space(arm: ArmModel, gains, q_star: np.ndarray):
    """The RMRC law of Eq. (13) with the reference frozen at h(q*), ẋ_d = 0 and no secondary task."""
    target = arm.pose(q_star)

    def law(q: np.ndarray) -> np.ndarray:
        error = target - arm.pose(q)
        error[3:] = (error[3:] + np.pi) % (2 * np.pi) - np.pi
        return pseudo_inverse(arm.analytic_jacobian(q)) @ (gains.K @ error)

    return law


def _rmrc_with_null_space(arm: ArmModel, gains, task, q_star: np.ndarray):
    """Eq. (13) with the null-space term of Eq. (55), the reference frozen at h(q*) and ẋ_d = 0."""
    task_part = _rmrc_without_null_space(arm, gains, q_star)

    def law(q: np.ndarray) -> np.ndarray:
        jacobian = arm.analytic_jacobian(q)
        null = np.eye(q.size) - pseudo_inverse(jacobian) @ jacobian
        return task_part(q) + null @ task.secondary.null_space_velocity(q, gains.null_space_gain)

    return law


def _frame_map(robot, gains, case: str, q_star: np.ndarray, task=None):
    """The simulator's own closed loop over one frame, from its components (the drives' step and the rigid-body
    plant through the reference tick engine, the runtime controller's laws), with the wire's count quantisation
    bypassed: the commands reach the drives as floats. With ``task``, the RMRC has its null-space term."""
    n = robot.n_joints
    arm = ArmModel(robot)
    law = (
        _rmrc_without_null_space(arm, gains, q_star)
        if task is None
        else _rmrc_with_null_space(arm, gains, task, q_star)
    )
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
        jacobian = _central_differences(step, rest)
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


# --- The complete certificate (issue 15): exact margins at every configuration, cheap Lyapunov routes -----------

#: The recommended Case B set the README called certified on every arm before margins were checked everywhere.
RECOMMENDED_B_K = np.diag([15.16] * 3 + [22.58] * 3)


def _case_b_gains(scale: float = 1.0):
    return dataclasses.replace(load_gains("paper_case_b"), K=scale * RECOMMENDED_B_K, null_space_gain=2.5)


def _loops(robot, gains, task, configurations, case):
    key = linear.PlantKey.of(linear.VerifyOptions(case=case), gains, task)
    return [plant.close(gains) for plant in linear.build_plants(robot, configurations, key)]


@pytest.mark.parametrize(
    ("case", "arm_name"), [("B", "nominal"), ("B", "2 kg payload at the flange"), ("A", "nominal")]
)
def test_the_margins_equal_the_eigenvalue_scan_at_random_configurations(pa10, line_task, domain, case, arm_name):
    # Oracle: today's scan (gain bisection on the closed loop's spectral radius, 5° phase scan bisected), which
    # stops at 0.1 % in gain and 0.001° in phase. The new margins come from the unit circle and are confirmed by
    # eigenvalues. Lower gain margins below 0.05 (a factor of 20 down) are compared to the scan's 0.1 % too only
    # where the scan's marginal threshold (ρ ≤ 1 + 1e-9 counts as stable) does not move them: above 0.05.
    from pa10_tuning.tracking import perturbed_arms

    robot = ({"nominal": pa10} | perturbed_arms(pa10, 2.0))[arm_name]
    gains = _case_b_gains() if case == "B" else dataclasses.replace(load_gains(SYNTHESIZED_A), null_space_gain=2.5)
    configurations = linear.domain_configurations(robot, domain, 3, seed=11)
    loops = _loops(robot, gains, line_task, configurations, case)
    for name in loops[0].breaking_points:
        margins = linear.loop_margins([loop.breaking_points[name] for loop in loops])
        assert margins.confirmed.all() and not margins.rescanned.any()
        for k, loop in enumerate(loops):
            scanned = linear.scan_point(loop.breaking_points[name])
            for channel, (lower, upper, phase) in enumerate(scanned):
                if math.isfinite(upper) and upper < 1e3:
                    assert margins.gain_upper[k, channel] == pytest.approx(upper, rel=1e-3), (name, k, channel)
                if math.isfinite(phase):
                    assert margins.phase_deg[k, channel] == pytest.approx(phase, rel=1e-3), (name, k, channel)
                if lower > 0.05:
                    assert margins.gain_lower[k, channel] == pytest.approx(lower, rel=1e-3), (name, k, channel)


def test_the_disk_margin_of_one_channel_equals_python_controls():
    # A single loop (the per-axis PI on an inertia, sampled, one-step delay): its disk margin (skew 0) from
    # python-control's disk_margins on a dense grid, its gain and phase margins from margin().
    import control

    from pa10_tuning.sampled_data import pi_loop

    L = pi_loop(30.0, 5.0, 0.01, 1)
    realisation = control.tf2ss(L)
    A_open, b, c = realisation.A, realisation.B.ravel(), -realisation.C.ravel()  # L = −c (zI − A_open)⁻¹ b
    point = linear.BreakingPoint("loop", A_open + np.outer(b, c), b[:, None], c[None, :], 0.01)
    margins = linear.loop_margins([point])
    omega = np.linspace(1e-4, np.pi / 0.01, 200_000)
    alpha, _, _ = control.disk_margins(L, omega, skew=0.0)
    assert margins.disk[0] == pytest.approx(alpha, rel=1e-4)
    gm, pm, _, _ = control.margin(L)
    assert margins.gain_upper[0, 0] == pytest.approx(gm, rel=1e-6)
    assert margins.phase_deg[0, 0] == pytest.approx(pm, rel=1e-6)


def test_the_margin_shortfall_at_configurations_rho_ranks_low_is_caught(pa10, line_task, domain):
    # The counterexample: the recommended Case B set on the 2 kg payload arm, with the synthesis's
    # configurations of then (200 domain + 50 path, seed 0). The old certificate took margins at the 10 domain
    # configurations of largest ρ and 10 along the path and found them all above GM 2 / PM 30°; margins at every
    # configuration find it short elsewhere.
    from pa10_tuning.tracking import perturbed_arms

    arm = perturbed_arms(pa10, 2.0)["2 kg payload at the flange"]
    options = linear.VerifyOptions(case="B", configurations=200, task_configurations=50, lyapunov=False, predict=False)
    certificate = linear.verify(arm, _case_b_gains(), line_task, domain, options, arm="2 kg payload")
    assert not certificate.certified and certificate.stable
    assert any("below 2 at the velocity command" in r or "below 30° at the velocity command" in r
               for r in certificate.reasons)  # fmt: skip
    short = certificate.short()
    domain_count = len(certificate.configurations.domain)
    by_rho = np.argsort(-certificate.radii[:domain_count])
    old_picks = set(by_rho[:10].tolist())  # the old certificate's domain picks
    outside = [int(i) for i in short if i < domain_count and int(i) not in old_picks]
    assert outside, "every shortfall was at a configuration the old picks covered"
    ranks = [int(np.nonzero(by_rho == i)[0][0]) for i in outside]
    assert max(ranks) > 50  # ρ ranks some of them low
    velocity = certificate.breaking_points["velocity command"]
    assert velocity.confirmed.all()
    worst = certificate.gain_extreme("velocity command")
    assert worst.value < 2.0 or certificate.phase_extreme("velocity command").value < 30.0
    assert "configurations" in certificate.statement and "margin_configurations" not in certificate.statement


def test_a_small_case_b_problem_is_certified_with_the_lyapunov_program(pa10, line_task, domain):
    # The recommended Case B K scaled by 0.6 (RMS 0.531 mm in simulation): stable with the margins at every one of
    # 40 + 10 configurations; the Lyapunov equation's P fails along the turning self-motion mode, so the
    # semidefinite program decides; its P is checked at all 10 path configurations.
    options = linear.VerifyOptions(case="B", configurations=40, task_configurations=10, predict=False)
    hints = linear.LyapunovHints()
    certificate = linear.verify(pa10, _case_b_gains(0.6), line_task, domain, options, hints=hints)
    assert certificate.certified, certificate.reasons
    assert certificate.statement.startswith("CERTIFIED")
    lyapunov = certificate.lyapunov
    assert lyapunov.found and lyapunov.rho < 1.0 and lyapunov.checked == 10
    assert lyapunov.route in (linear.lyapunov.PROGRAM, linear.lyapunov.EQUATION)
    P = lyapunov.P
    path = np.array([loop_matrix for loop_matrix in _path_matrices(pa10, _case_b_gains(0.6), line_task, certificate)])
    assert np.all(linear.lyapunov_rates(path, P) < 1.0)
    checks = {c.name: c for c in certificate.checks}
    assert checks["velocity command margins (loop at a time)"].domain == 40
    assert checks["velocity command margins (loop at a time)"].path == 10
    assert checks["Lyapunov decrease"].path == 10 and checks["Lyapunov decrease"].passed
    document = certificate.to_json()
    assert document["common_lyapunov"]["route"] == lyapunov.route
    assert document["common_lyapunov"]["configurations_checked"] == 10
    # the P found is the first route tried the next time: the same set is certified without a program
    again = linear.verify(pa10, _case_b_gains(0.6), line_task, domain, options, hints=hints)
    assert again.certified and again.lyapunov.route == linear.lyapunov.GIVEN
    assert again.lyapunov.program_configurations == ()


def _path_matrices(robot, gains, task, certificate):
    return [loop.A for loop in _loops(robot, gains, task, certificate.configurations.path, "B")]


def test_the_lyapunov_program_is_not_solved_when_an_arm_already_fails(pa10, line_task, domain):
    from pa10_tuning.tracking import perturbed_arms

    arms = {"nominal": pa10} | perturbed_arms(pa10, 2.0)
    options = linear.VerifyOptions(case="B", configurations=200, task_configurations=50, predict=False)
    verdicts = linear.verify_arms(arms, _case_b_gains(), line_task, domain, options)
    assert not verdicts.certified and "2 kg payload at the flange" in verdicts.failing()
    assert "2 kg payload" in verdicts.lyapunov_skipped
    for certificate in verdicts.certificates.values():
        assert certificate.lyapunov.program_configurations == ()  # no program anywhere
        assert not any("Lyapunov program" in key for key in verdicts.timings_s)
    assert verdicts.to_json()["certified_on_every_arm"] is False


def test_multirate_case_a_has_a_lifted_velocity_breaking_point(pa10, line_task, domain):
    # The PI at 2 ms under a 10 ms RMRC: the velocity command's breaking point is lifted over the five PI frames
    # of one RMRC period. Opening channel i and scaling it by g equals rebuilding the loop with row i of the RMRC
    # scaled by g; its margins equal the scan's; verify runs at every configuration.
    from pa10_tuning.certificates.linear import loop as loop_module

    gains = dataclasses.replace(load_gains(SYNTHESIZED_A), inner_period_s=0.002, null_space_gain=2.5)
    q = line_task.start_configuration_rad
    plant = linear.build_plants(pa10, q[None, :], linear.PlantKey.of(linear.VerifyOptions(case="A"), gains,
                                                                       line_task))[0]  # fmt: skip
    assert plant.frames_per_rmrc == 5
    point = plant.close(gains).breaking_points["velocity command"]
    assert point.period_s == pytest.approx(0.01)
    scale = np.eye(7)
    scale[2, 2] = 1.7
    rebuilt = loop_module._torque_mode(
        plant, gains, scale @ plant.gain_part(gains), scale @ plant.null_space_part(gains)
    )
    A_open, b, c = point.opened(2)
    np.testing.assert_allclose(A_open + 1.7 * np.outer(b, c), rebuilt.A, atol=1e-12)
    margins = linear.loop_margins([point])
    scanned = linear.scan_point(point)
    np.testing.assert_allclose(margins.gain_upper[0], scanned[:, 1], rtol=1e-3)
    np.testing.assert_allclose(margins.phase_deg[0], scanned[:, 2], rtol=1e-3)
    options = linear.VerifyOptions(case="A", configurations=12, task_configurations=4, lyapunov=False, predict=False)
    certificate = linear.verify(pa10, gains, line_task, domain, options)
    assert certificate.breaking_points["velocity command"].count == 16
    assert certificate.period_s == pytest.approx(0.01)


def test_the_exact_discretisation_matches_the_simulator_with_the_null_space_term_on(pa10, line_task):
    # The secondary task of Eq. (55) centred on q* (so that q* is an equilibrium of the simulator with λ > 0):
    # the simulator's frame map, linearised by central differences, against the certificate's lifted matrix
    # with the null-space term λ N ∂q̇0/∂q. With the simulator's own integrator (semi-implicit Euler) they agree
    # to 1e-9; the certificate's default, the exact discretisation, differs from it by the integrator's error only,
    # which grows with the mode's frequency: the slowest mode (the spectral radius) within 1e-6 relative, every
    # eigenvalue of modulus above 0.5 within 0.5 %, the faster drive modes within 0.01.
    q_star = line_task.start_configuration_rad + 0.2
    task = dataclasses.replace(line_task, secondary=dataclasses.replace(line_task.secondary, joint_center_rad=q_star))
    gains = dataclasses.replace(load_gains("paper_case_b"), null_space_gain=2.5)
    step = _frame_map(pa10, gains, "B", q_star, task)
    rest = _equilibrium(pa10, gains, "B", q_star)
    np.testing.assert_allclose(step(rest), rest, atol=1e-9)
    jacobian = _central_differences(step, rest)
    euler = linear.VerifyOptions(case="B", integration="semi-implicit-euler", friction=False)
    assert np.max(np.abs(jacobian - linear.frozen_loop(pa10, gains, task, q_star, euler).A)) <= 1e-9 * np.max(
        np.abs(jacobian)
    )
    exact = linear.frozen_loop(pa10, gains, task, q_star, linear.VerifyOptions(case="B", friction=False)).A
    expected = np.linalg.eigvals(jacobian)
    for value in np.linalg.eigvals(exact):
        tolerance = 5e-3 * abs(value) if abs(value) > 0.5 else 0.01
        assert np.min(np.abs(expected - value)) <= tolerance, value
    assert linear.spectral_radius(exact) == pytest.approx(max(abs(expected)), rel=1e-6)
    null_part = linear.frozen_loop(pa10, gains, task, q_star, euler).null_space_gain_part
    assert np.max(np.abs(null_part)) > 1e-3  # the term is on


def _central_differences(step, rest: np.ndarray) -> np.ndarray:
    size = rest.size
    scales = np.maximum(np.abs(rest), 1.0)
    jacobian = np.empty((size, size))
    for j in range(size):
        h = 1e-5 * scales[j]
        plus, minus = rest.copy(), rest.copy()
        plus[j] += h
        minus[j] -= h
        jacobian[:, j] = (step(plus) - step(minus)) / (2 * h)
    return jacobian


def test_the_readme_consistency_numbers(pa10, line_task, domain):
    # Pinned at ±10 % (README, "verify"; measured with the default 500 + 100 configurations, seed 0):
    # the chapter's Case A is unstable with ρ ≈ 5.2 per frame (the simulator diverges); the chapter's Case B has
    # a uniform gain margin in K of 1.51 along the task (the simulator: ×1.5 lightly damped); its predicted peak
    # after 0.5 s is 0.63 mm against 0.46 mm simulated (RMS 0.433 mm, the fast engine, deterministic).
    options_a = linear.VerifyOptions(case="A", lyapunov=False, predict=False)
    case_a = linear.verify(pa10, load_gains("paper_case_a"), line_task, domain, options_a)
    assert case_a.spectral_radius["max"] == pytest.approx(5.2, rel=0.1)
    case_b = linear.verify(pa10, load_gains("paper_case_b"), line_task, domain, linear.VerifyOptions(lyapunov=False))
    assert case_b.margins["uniform_K_gain_margin_along_task"] == pytest.approx(1.51, rel=0.1)
    assert case_b.predicted_peak_error["position_m"] == pytest.approx(0.63e-3, rel=0.1)
    simulated = simulate(pa10, load_gains("paper_case_b"), line_task, SimulationOptions(case="B")).summary
    assert simulated["peak_position_error_after_settling_m"] == pytest.approx(0.46e-3, rel=0.1)
    assert simulated["rms_position_error_mm"] == pytest.approx(0.433, rel=0.1)


def test_verify_cli_requires_the_disk_margin_only_when_asked(tmp_path, capsys):
    bounds = tmp_path / "bounds.json"
    assert main(["bounds", "--samples", "600", "--workers", "1", "--out", str(bounds)]) == 0
    common = ["verify", "--gains", "paper_case_b", "--task", "paper_line", "--bounds", str(bounds),
              "--configurations", "6", "--task-configurations", "4"]  # fmt: skip
    out = tmp_path / "verify.json"
    main([*common, "--json", str(out)])
    plain = json.loads(out.read_text())
    assert plain["margins"]["disk_margin_required"] is None
    assert all("disk margin" not in r for r in plain["reasons"])
    main([*common, "--require-disk-margin", "1.9", "--json", str(out)])
    required = json.loads(out.read_text())
    assert any("disk margin α" in r and "below the required 1.9" in r for r in required["reasons"])
    capsys.readouterr()
    assert main([*common, "--require-disk-margin", "2.5"]) == 2
    assert "--require-disk-margin" in capsys.readouterr().err
