"""The torque-mode inner-loop architectures (docs/theory.md §16) in the certificates: verify's linearisation
against a finite-difference linearisation of the simulator for each law, on the nominal arm and on a perturbed arm
controlled with the nominal model; the plants refusing another law's gains; verify's statement of the model;
what Proposition 1 covers (A4); and what the ros2_control files say of the model terms."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from pa10_tuning.architecture import ARCHITECTURES, ControllerModel
from pa10_tuning.certificates import linear
from pa10_tuning.certificates.linear.model_terms import controller_model_id, inertia_diagonal_slope
from pa10_tuning.certificates.proposition1 import CertificateOptions, ModelConstants, certify
from pa10_tuning.cluster import InProcess
from pa10_tuning.emulator import SERVO_ON, TORQUE_MODE, DriveBank, DriveSettings
from pa10_tuning.emulator.ticks import PythonTicks
from pa10_tuning.errors import InputError
from pa10_tuning.gainfiles import ros2_control_document
from pa10_tuning.gains import load_gains
from pa10_tuning.model import ArmModel
from pa10_tuning.runtime import TwoLoopController
from pa10_tuning.simulation import RigidBodyPlant

#: The Case A set of the engine-agreement tests (tests/test_linear_certificate.py), PI at 10 ms.
SYNTHESIZED_A = Path(__file__).parent / "data" / "gains_case_a_synthesized.yaml"
#: docs/theory.md §11, Example 1 (made-up constants, SI), as tests/test_certificate.py.
EXAMPLE_CONSTANTS = ModelConstants(
    lambda_min_M=0.05, lambda_max_M=3, k_M=3, k_C=0.5, k_g=20, k_J=1.5, k_Jp=3, k_dJp=2, k_dJp_rate=4, k_H=2
)
#: Few configurations: the tests check the machinery (the CLI's defaults are 500 + 100).
QUICK = {"configurations": 6, "task_configurations": 4, "lyapunov": False}
#: The scheduled law's ω [rad/s] per joint and α [1/s] (the tracking synthesis's start, docs/theory.md A2).
OMEGA = np.array([20.0, 20, 20, 20, 32, 32, 32])
ALPHA = 12.0


def gains_of(architecture: str, null_space_gain: float = 0.0, inner_period_s: float | None = None):
    """A Case A set of each law: the synthesized PI's gains (``pi``, ``pi+gravity``) or ω, ωα per unit inertia."""
    base = dataclasses.replace(load_gains(SYNTHESIZED_A), null_space_gain=null_space_gain, architecture=architecture)
    if inner_period_s is not None:
        base = dataclasses.replace(base, inner_period_s=inner_period_s)
    if architecture == "scheduled":
        return dataclasses.replace(base, Kp=OMEGA, Ki=ALPHA * OMEGA)
    return base


def _frame_map(plant_robot, gains, task, q_star: np.ndarray, model):
    """The simulator's closed loop over one RMRC period, from its own components: the drives' torque hold and the
    rigid-body plant through the reference tick engine, and the runtime controller's command
    (:meth:`~pa10_tuning.runtime.TwoLoopController.compute`, which evaluates the nominal ``model`` at the measured
    q), with the wire's count quantisation bypassed. The reference is frozen at h(q*) (the task starting there,
    t = 0: ẋ_d = 0). State: [q, q̇, applied torque, latched command, ξ] and, with several PI frames per RMRC period,
    the held RMRC output v."""
    n = plant_robot.n_joints
    at_rest = dataclasses.replace(task, start_configuration_rad=q_star, secondary=None)
    dt = DriveSettings().velocity_period_s
    ticks = round(gains.inner_period_s / dt)
    frames = round(gains.controller_period_s / gains.inner_period_s)
    engine = PythonTicks()

    def step(state: np.ndarray) -> np.ndarray:
        q, qdot, applied, command, xi = (state[i * n : (i + 1) * n] for i in range(5))
        plant = RigidBodyPlant(plant_robot, q, friction=False)
        plant.qdot = qdot.copy()
        drives = DriveBank()
        drives.set_command(np.full(7, SERVO_ON | TORQUE_MODE), np.zeros(7, np.int64), np.zeros(7, np.int64))
        drives._applied = applied.copy()
        controller = TwoLoopController(plant_robot, gains, at_rest, "A", model=model)
        controller.xi = xi.copy()
        for frame in range(frames):
            # the command of the next frame from the state measured at this frame's start (one frame of delay)
            _, control = controller.compute(frame * gains.inner_period_s, plant.q.copy(), plant.qdot.copy())
            drives._torque_reference = command.copy()  # a float torque command: no count quantisation
            engine.run(drives, plant, ticks, dt)
            command = control.torque
        parts = [plant.q, plant.qdot, drives._applied[:n], command, controller.xi]
        return np.concatenate(parts + ([control.v_desired] if frames > 1 else []))

    return step


def _equilibrium(plant_robot, gains, q_star: np.ndarray, model) -> np.ndarray:
    """At rest on q*: the torque balances the plant's gravity g, and the integral carries what the law's model
    does not: K_i ξ* = g − ĝ (g for ``pi``; K_i D̂(q*) ξ* when scheduled), docs/theory.md A3."""
    n = plant_robot.n_joints
    gravity = pin.computeGeneralizedGravity(plant_robot.model, plant_robot.model.createData(), q_star)
    nominal = ControllerModel(model)
    _, Ki = gains.joint_gains(n)
    if gains.architecture == "pi":
        xi = gravity / Ki
    elif gains.architecture == "pi+gravity":
        xi = (gravity - nominal.gravity(q_star)) / Ki
    else:
        xi = (gravity - nominal.gravity(q_star)) / (nominal.inertia_diagonal(q_star) * Ki)
    frames = round(gains.controller_period_s / gains.inner_period_s)
    return np.concatenate([q_star, np.zeros(n), gravity, gravity, xi] + ([np.zeros(n)] if frames > 1 else []))


def _central_differences(step, rest: np.ndarray) -> np.ndarray:
    """The Jacobian of ``step`` at ``rest`` by central differences (steps 1e-5 of max(|x|, 1))."""
    scales = np.maximum(np.abs(rest), 1.0)
    jacobian = np.empty((rest.size, rest.size))
    for j in range(rest.size):
        h = 1e-5 * scales[j]
        plus, minus = rest.copy(), rest.copy()
        plus[j] += h
        minus[j] -= h
        jacobian[:, j] = (step(plus) - step(minus)) / (2 * h)
    return jacobian


def _assert_eigenvalues_match(model: np.ndarray, jacobian: np.ndarray) -> None:
    # as tests/test_linear_certificate.py: every eigenvalue above 0.05 in modulus to 1e-4 relative, the drives'
    # fast cluster (|λ| ≈ 0.025 per frame, near-repeated) to 1e-5 absolute
    expected = np.linalg.eigvals(jacobian)
    for value in np.linalg.eigvals(model):
        nearest = expected[np.argmin(np.abs(expected - value))]
        tolerance = 1e-4 * abs(value) if abs(value) > 0.05 else 1e-5
        assert abs(nearest - value) <= tolerance, (value, nearest)


@pytest.mark.parametrize("arm_name", ["nominal", "heavy"])
@pytest.mark.parametrize("architecture", ARCHITECTURES)
def test_eigenvalues_match_a_finite_difference_linearisation_of_the_simulator(
    pa10, heavy, line_task, domain, architecture, arm_name
):
    # The simulator's frame map, linearised by central differences at rest (no secondary task, so that q* is an
    # equilibrium), against verify's lifted loop with the simulator's integrator (semi-implicit Euler, no
    # friction): the matrices to 1e-9 relative, the eigenvalues as in the chapter's-PI test. On the heavy arm the
    # controller's model is the nominal arm's; verify then runs at that very configuration and reports the same
    # spectral radius.
    plant_robot = pa10 if arm_name == "nominal" else heavy
    gains = gains_of(architecture)
    options = linear.VerifyOptions(case="A", integration="semi-implicit-euler", friction=False, **QUICK)
    q_star = line_task.start_configuration_rad + 0.2
    step = _frame_map(plant_robot, gains, line_task, q_star, pa10)
    rest = _equilibrium(plant_robot, gains, q_star, pa10)
    np.testing.assert_allclose(step(rest), rest, atol=1e-9)  # it is an equilibrium of the simulator
    jacobian = _central_differences(step, rest)
    model = linear.frozen_loop(plant_robot, gains, line_task, q_star, options, model=pa10).A
    assert np.max(np.abs(jacobian - model)) <= 1e-9 * np.max(np.abs(model))
    _assert_eigenvalues_match(model, jacobian)
    at_q_star = linear.ConfigurationSet(q_star[None, :], np.empty((0, 7)), np.empty((0, 6)))
    verdicts = linear.verify_arms({"nominal": pa10, arm_name: plant_robot} if arm_name != "nominal" else
                                  {"nominal": pa10}, gains, line_task, domain, options,
                                  configurations=at_q_star)  # fmt: skip
    radius = verdicts.certificates[arm_name].radii[0]
    assert radius == pytest.approx(max(abs(np.linalg.eigvals(jacobian))), rel=1e-6)
    if arm_name == "heavy" and architecture != "pi":
        # the residual term shows: the heavy arm as its own model (ĝ = g) is another loop, which the simulator's
        # nominal-model controller does not run
        own = linear.frozen_loop(heavy, gains, line_task, q_star, options).A
        assert np.max(np.abs(jacobian - own)) > 1e-3 * np.max(np.abs(own))
        gap = np.max([np.min(np.abs(np.linalg.eigvals(own) - value)) for value in np.linalg.eigvals(jacobian)])
        assert gap > 1e-4


def test_the_multirate_scheduled_loop_on_the_heavy_arm_matches_the_simulator(pa10, heavy, line_task):
    # The PI at 2 ms under the 10 ms RMRC (five frames per RMRC period, the RMRC output held): the lifted loop
    # A = H⁴ U with the scheduled law's terms against the simulator's map over one RMRC period.
    gains = gains_of("scheduled", inner_period_s=0.002)
    options = linear.VerifyOptions(case="A", integration="semi-implicit-euler", friction=False)
    q_star = line_task.start_configuration_rad - 0.1
    step = _frame_map(heavy, gains, line_task, q_star, pa10)
    rest = _equilibrium(heavy, gains, q_star, pa10)
    np.testing.assert_allclose(step(rest), rest, atol=1e-9)
    jacobian = _central_differences(step, rest)
    model = linear.frozen_loop(heavy, gains, line_task, q_star, options, model=pa10).A
    assert np.max(np.abs(jacobian - model)) <= 1e-9 * np.max(np.abs(model))
    _assert_eigenvalues_match(model, jacobian)


def test_the_model_terms_equal_pinocchios_on_the_heavy_arm(pa10, heavy, line_task):
    # Independent of the linearisation code: g, ĝ and their derivatives from Pinocchio, ∂diag(M̂)/∂q by central
    # differences of the composite-rigid-body algorithm (to 1e-6 relative).
    q = line_task.start_configuration_rad + 0.2
    options = linear.VerifyOptions(case="A", friction=False)
    key = linear.PlantKey.of(options, gains_of("scheduled"), line_task, model=pa10)
    plant = linear.build_plants(heavy, q[None, :], key, model=pa10)[0]
    nominal, data = pa10.model, pa10.model.createData()
    g_heavy = pin.computeGeneralizedGravity(heavy.model, heavy.model.createData(), q)
    g_hat = pin.computeGeneralizedGravity(nominal, data, q)
    S_hat = pin.computeGeneralizedGravityDerivatives(nominal, data, q)
    np.testing.assert_allclose(plant.gravity_residual, g_heavy - g_hat, atol=1e-9)
    np.testing.assert_allclose(plant.model_stiffness, S_hat, atol=1e-9)
    assert np.linalg.norm(plant.gravity_residual) > 1.0  # the ×1.2 arm with 2 kg is far from the model [N m]

    def diagonal(angles: np.ndarray) -> np.ndarray:
        return np.diag(ArmModel(pa10).mass_matrix(angles)).copy()

    slope = np.column_stack([(diagonal(q + 1e-6 * e) - diagonal(q - 1e-6 * e)) / 2e-6 for e in np.eye(7)])
    np.testing.assert_allclose(inertia_diagonal_slope(ArmModel(pa10), q), slope, rtol=1e-6, atol=1e-9)
    d_hat = diagonal(q)
    np.testing.assert_allclose(plant.inertia_schedule, d_hat, rtol=1e-12)
    expected = S_hat + ((g_heavy - g_hat) / d_hat)[:, None] * slope  # docs/theory.md A3, A2's last term
    np.testing.assert_allclose(plant.position_feedback, expected, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(plant.loop_stiffness, plant.gravity_stiffness - expected, rtol=1e-6, atol=1e-8)
    # on the nominal arm pi+gravity cancels the gravity stiffness: the loop sees G − Ŝ = 0
    own = linear.build_plants(pa10, q[None, :], linear.PlantKey.of(options, gains_of("pi+gravity"), line_task))[0]
    np.testing.assert_allclose(own.loop_stiffness, 0.0, atol=1e-9)
    np.testing.assert_allclose(own.gravity_residual, 0.0, atol=1e-9)


def test_plants_of_one_architecture_refuse_the_gains_of_another(pa10, heavy, line_task):
    q = line_task.start_configuration_rad[None, :]
    options = linear.VerifyOptions(case="A", friction=False)
    pi_key = linear.PlantKey.of(options, gains_of("pi"), line_task)
    plants = linear.build_plants(pa10, q, pi_key)
    with pytest.raises(InputError) as caught:
        plants[0].close(gains_of("pi+gravity"))
    source = load_gains(SYNTHESIZED_A).source
    assert str(caught.value) == (
        f"{source}: inner_loop.architecture = 'pi+gravity': expected pi, the architecture the frozen plants were "
        "built for (build plants for pi+gravity: PlantKey.of with this gain set)"
    )
    scheduled_key = linear.PlantKey.of(options, gains_of("scheduled"), line_task, model=pa10)
    assert scheduled_key != linear.PlantKey.of(options, gains_of("pi+gravity"), line_task, model=pa10)
    assert scheduled_key.controller_model == controller_model_id(pa10) != controller_model_id(heavy)
    with pytest.raises(InputError, match=r"inner_loop\.architecture = 'pi'"):
        linear.close_many(linear.build_plants(heavy, q, scheduled_key, model=pa10), gains_of("pi"))
    # the key names the nominal model: the heavy arm as its own model is refused
    with pytest.raises(InputError, match="the controller model the plant key was built for"):
        linear.PlantCache().plants(heavy, q, scheduled_key, model=heavy)
    with pytest.raises(InputError, match="the controller model the plant key was built for"):
        linear.build_plants(heavy, q, scheduled_key)


@pytest.mark.parametrize("architecture", ARCHITECTURES)
def test_verify_runs_for_each_architecture_with_the_nominal_model_on_every_arm(
    pa10, heavy, line_task, domain, architecture
):
    gains = gains_of(architecture, null_space_gain=2.5)
    options = linear.VerifyOptions(case="A", **QUICK)
    verdicts = linear.verify_arms({"nominal": pa10, "heavy": heavy}, gains, line_task, domain, options)
    certificate = verdicts.certificates["heavy"]
    # the model defaults to the first arm's: the heavy arm's loops are those with the nominal model
    configurations = certificate.configurations.all
    key = linear.PlantKey.of(options, gains, line_task, model=pa10)
    loops = linear.close_many(linear.build_plants(heavy, configurations, key, model=pa10), gains)
    np.testing.assert_allclose(certificate.radii, [linear.spectral_radius(loop.A) for loop in loops], rtol=1e-9)
    document = certificate.to_json()
    assert document["inner_loop"]["architecture"] == architecture
    if architecture == "pi":
        assert document["inner_loop"]["controller_model"] is None
        assert "Inner loop:" not in certificate.statement
        return
    assert document["inner_loop"]["controller_model_hash"] == pa10.model_hash
    assert document["inner_loop"]["controller_model_id"] == controller_model_id(pa10)
    assert "at the measured q of every frame" in certificate.statement
    assert f"the nominal model is pa10_7ce ({controller_model_id(pa10)})" in certificate.statement
    assert any("∂ĝ/∂q" in line for line in certificate.covers)
    alone = linear.verify(heavy, gains, line_task, domain, options, configurations=certificate.configurations)
    assert np.max(np.abs(alone.radii - certificate.radii)) > 1e-6  # as its own model: another loop
    assert alone.inner_loop.controller_model_id == controller_model_id(heavy) != controller_model_id(pa10)
    assert f"the nominal model is pa10_7ce ({controller_model_id(heavy)})" in alone.statement
    # the executor's path builds every chunk with the same nominal model and gives the same verdicts
    remote = linear.verify_arms({"nominal": pa10, "heavy": heavy}, gains, line_task, domain, options,
                                configurations=verdicts.certificates["nominal"].configurations,
                                executor=InProcess())  # fmt: skip
    for name in ("nominal", "heavy"):
        np.testing.assert_allclose(remote.certificates[name].radii, verdicts.certificates[name].radii, rtol=1e-12)


def test_the_prediction_uses_the_stiffness_the_loop_sees(pa10, heavy, line_task, domain):
    # docs/theory.md §15.4 with A3: the gravity torque's rate the loop must supply is (G − P) J† ẋ_d, zero for
    # pi+gravity on the nominal arm (ĝ = g), and the start state's integral is short of g − ĝ only.
    options = linear.VerifyOptions(case="A", configurations=4, task_configurations=6, lyapunov=False)
    rates = {}
    for architecture in ("pi", "pi+gravity"):
        certificate = linear.verify(pa10, gains_of(architecture, null_space_gain=2.5), line_task, domain, options)
        rates[architecture] = certificate.predicted_peak_error["gravity_torque_rate_bound_Nm_per_s"]
    assert rates["pi"] > 0.1 and rates["pi+gravity"] == pytest.approx(0.0, abs=1e-9)
    q0 = line_task.start_configuration_rad
    gains = gains_of("pi+gravity")
    g_heavy = pin.computeGeneralizedGravity(heavy.model, heavy.model.createData(), q0)
    g_hat = pin.computeGeneralizedGravity(pa10.model, pa10.model.createData(), q0)
    for arm, residual in ((pa10, np.zeros(7)), (heavy, g_heavy - g_hat)):
        loop = linear.frozen_loop(arm, gains, line_task, q0, options, model=pa10)
        state = linear.start_state(loop, arm, gains)
        gravity = g_hat if arm is pa10 else g_heavy
        np.testing.assert_allclose(state[loop.blocks["command"]], -gravity, atol=1e-9)
        np.testing.assert_allclose(state[loop.blocks["xi"]], -residual / gains.joint_gains(7)[1], atol=1e-12)


def test_proposition1_per_architecture(line_task):
    # docs/theory.md A4: pi+gravity with the nominal model exact is the chapter's loop with k_g = 0, which enters
    # only ς0 of Eq. (26): ς0 drops by k_g exactly (20 N m in Example 1), everything else unchanged; the
    # scheduled law is not covered, with no bound. One split for both (the search's choice depends on ς).
    fixed = CertificateOptions(strategies=("S1",), split_parameter=0.1)
    pi, with_gravity, scheduled = (certify(EXAMPLE_CONSTANTS, line_task, gains_of(a), fixed) for a in ARCHITECTURES)
    assert with_gravity.analysis.varsigma[0] == pytest.approx(pi.analysis.varsigma[0] - EXAMPLE_CONSTANTS.k_g,
                                                              rel=1e-12)  # fmt: skip
    assert with_gravity.analysis.varsigma[1:] == pi.analysis.varsigma[1:]
    assert with_gravity.analysis.lambda1 == pi.analysis.lambda1
    assert with_gravity.constants.k_g == 0.0
    assert with_gravity.provenance["inner_loop"]["k_g_of_the_bounds_Nm"] == EXAMPLE_CONSTANTS.k_g
    assert any("nominal model is exact" in line and "not covered" in line for line in with_gravity.assumptions)
    assert not any("pi+gravity" in line for line in pi.assumptions)
    assert pi.covered and with_gravity.covered
    assert pi.status in ("certified", "not certified")
    assert certify(EXAMPLE_CONSTANTS, line_task, gains_of("pi+gravity")).covered  # the default split search too
    assert scheduled.status == "not covered" and not scheduled.covered
    assert not scheduled.certified and scheduled.ultimate_bound is None and scheduled.analysis is None
    assert scheduled.verdict.startswith("NOT COVERED BY PROPOSITION 1 (scheduled inner loop): the scheduled law's")
    assert "not a finding of instability" in scheduled.verdict
    document = scheduled.to_json()
    assert (document["status"], document["covered_by_proposition1"]) == ("not covered", False)
    assert "vary with q" in document["not_covered"]
    assert scheduled.summary()["status"] == "not covered"


def test_the_ros2_control_file_says_what_it_cannot_express(pa10):
    joints = [f"j{j + 1}" for j in range(7)]
    effort = np.array([232.0, 232, 100, 100, 14.5, 14.5, 14.5])
    inertia_min = np.linspace(0.1, 0.01, 7)
    plain = ros2_control_document(gains_of("pi"), joints, effort, model_name="pa10_7ce", model_hash=pa10.model_hash)
    assert "inner_loop_model" not in plain
    documents = {}
    for architecture in ("pi+gravity", "scheduled"):
        text = yaml.safe_dump(ros2_control_document(gains_of(architecture), joints, effort, model_name="pa10_7ce",
                                                    model_hash=pa10.model_hash,
                                                    joint_inertia_min_kg_m2=inertia_min))  # fmt: skip
        documents[architecture] = yaml.safe_load(text)
        block = documents[architecture]["inner_loop_model"]["ros__parameters"]
        assert block["architecture"] == architecture
        assert (block["nominal_model"], block["nominal_model_hash"]) == ("pa10_7ce", pa10.model_hash)
        assert block["ros2_control_expresses_model_terms"] is False
        assert "g^(q)" in block["runtime_must"] and "measured joint angles" in block["model_evaluated_at"]
        assert all(value is not None for value in block.values())  # ROS parameters hold no null
        assert "saturate the torque it sends" in block["effort_limit"]  # the clamps bound the PI part only
    scheduled = documents["scheduled"]
    block = scheduled["inner_loop_model"]["ros__parameters"]
    assert block["pid_gains_per_unit_inertia"] is True and "M^_jj(q)" in block["runtime_must"]
    assert block["pid_gain_units"] == {"p": "Kp_per_s [1/s]", "i": "Ki_per_s2 [1/s^2]"}
    gains = scheduled["pa10_joint_velocity_pi"]["ros__parameters"]["gains"]
    assert [gains[j]["p"] for j in joints] == OMEGA.tolist()
    np.testing.assert_allclose([gains[j]["u_clamp_max"] for j in joints], effort / inertia_min, rtol=1e-12)
    assert "pid_gains_per_unit_inertia" not in documents["pi+gravity"]["inner_loop_model"]["ros__parameters"]
    with_gravity = documents["pi+gravity"]["pa10_joint_velocity_pi"]["ros__parameters"]["gains"]
    assert [with_gravity[j]["u_clamp_max"] for j in joints] == effort.tolist()
