"""The torque-mode inner loops (``pi``, ``pi+gravity``, ``scheduled``; docs/theory.md §16) in the three engines,
the campaign and ``control``, with the controller's nominal model apart from the plant.

How the engines are compared follows tests/test_compiled_engine.py: the compiled twin and the fast engine run the
same generated ticks, so every count on the wire is identical over the 20 s task; the reference (Pinocchio's ABA
at every tick) is identical until a tick's round-off flips one torque count (after 2 s at least), which the fast
engine flips at the very same frame, and after that tracks to 5 % in RMS. The laws' model terms are computed by
casadi in the twin and by Pinocchio in the Python engines: they agree to ~1e-14 (pinned below to 1e-10), a
difference that the wire's counts do not show over these runs.

On the perturbed arm (masses and inertias ×1.2, 2 kg at the flange, as tracking.problem's robust arms) the
controller runs the nominal arm's ĝ(q) and diag(M̂(q)) (``model=``): the run differs from one whose controller
knows the perturbed arm, and the summary's ``inner_loop`` says which model ran.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from conftest import assert_logs_close, same_frames

from pa10_tuning.architecture import ControllerModel
from pa10_tuning.campaign import (
    CampaignInputs,
    CampaignSpec,
    run_perturbation,
    run_row,
    simulate_perturbed,
    simulation_options,
)
from pa10_tuning.cli import main
from pa10_tuning.emulator import Cabinet, CabinetSettings, UdpCabinetServer
from pa10_tuning.gains import load_gains
from pa10_tuning.simulation import RigidBodyPlant, SimulationOptions, format_summary, simulate
from pa10_tuning.simulation.compiled import controller_model_function, controller_model_parameters
from pa10_tuning.uncertainty import load_uncertainty

SYNTHESIZED_A = Path(__file__).parent / "data" / "gains_case_a_synthesized.yaml"
#: The scheduled law's gains per unit inertia: ω = 30 rad/s, α = 3 1/s. Stable on the default task (0.39 mm
#: nominal); at ω = 40 rad/s the 10 ms frame with its one-frame delay limit-cycles at the drives' torque limit.
OMEGA_PER_S, ALPHA_PER_S = 30.0, 3.0


@pytest.fixture(scope="module")
def gain_sets():
    base = load_gains(SYNTHESIZED_A)
    omega = np.full(7, OMEGA_PER_S)
    return {
        "pi": base,
        "pi+gravity": dataclasses.replace(base, architecture="pi+gravity"),
        "scheduled": dataclasses.replace(base, architecture="scheduled", Kp=omega, Ki=ALPHA_PER_S * omega),
    }


def run(robot, gains, task, engine, model, duration_s=None):
    options = SimulationOptions(case="A", engine=engine, duration_s=duration_s)
    result = simulate(robot, gains, task, options, model=model, record_wire=True)
    assert result.summary["engine"] == engine, "this machine has a C compiler: every engine must build here"
    return result


def test_the_twins_gravity_and_inertia_diagonal_are_pinocchios(pa10, heavy):
    # The twin's ĝ(q) and diag(M̂(q)) (casadi's Newton-Euler and composite inertias, with the model's parameters
    # as inputs) against Pinocchio's computeGeneralizedGravity and crba's diagonal, which the Python engines'
    # ControllerModel evaluates, at random q over the joint ranges, for the nominal and the heavy parameters.
    function = controller_model_function(pa10.model, inertia=True)
    gravity_only = controller_model_function(pa10.model, inertia=False)
    rng = np.random.default_rng(17)
    for arm in (pa10, heavy):
        data, parameters = arm.model.createData(), controller_model_parameters(arm.model)
        controller = ControllerModel(arm)
        for _ in range(100):
            q = rng.uniform(pa10.lower_limit_rad, pa10.upper_limit_rad)
            gravity, diagonal = (np.asarray(value).ravel() for value in function(q, parameters))
            expected_gravity = pin.computeGeneralizedGravity(arm.model, data, q)
            expected_diagonal = np.diag(pin.crba(arm.model, data, q))
            assert np.max(np.abs(gravity - expected_gravity)) < 1e-10 * max(1.0, np.max(np.abs(expected_gravity)))
            assert np.max(np.abs(diagonal - expected_diagonal)) < 1e-10 * max(1.0, np.max(expected_diagonal))
            np.testing.assert_array_equal(np.asarray(gravity_only(q, parameters)).ravel(), gravity)
            np.testing.assert_allclose(controller.gravity(q), expected_gravity, rtol=0, atol=1e-12)
            np.testing.assert_allclose(controller.inertia_diagonal(q), expected_diagonal, rtol=0, atol=1e-12)
    # The heavy arm's terms are not the nominal's: the parameters are inputs, not constants of the code.
    q = pa10.lower_limit_rad / 2
    nominal, perturbed = (np.asarray(function(q, controller_model_parameters(a.model))[0]) for a in (pa10, heavy))
    assert np.max(np.abs(perturbed - nominal)) > 5.0  # [N m]: ×1.2 masses and 2 kg at the tip


@pytest.mark.parametrize("arm", ["nominal", "heavy"])
@pytest.mark.parametrize("architecture", ["pi", "pi+gravity", "scheduled"])
def test_the_three_engines_agree_for_each_architecture_with_the_nominal_model(
    pa10, heavy, line_task, gain_sets, architecture, arm
):
    plant = pa10 if arm == "nominal" else heavy
    gains = gain_sets[architecture]
    twin, fast, reference = (run(plant, gains, line_task, e, model=pa10) for e in ("compiled", "fast", "reference"))
    assert twin.summary["ended"] == "completed" and twin.wire["frame"].size == 2001
    assert twin.summary["flags"] == []  # healthy: no saturation, no limit cycle, so the comparison means something
    for name, values in twin.wire.items():  # the same ticks: every count of the 20 s
        np.testing.assert_array_equal(values, fast.wire[name], err_msg=name)
    assert_logs_close(twin.log, fast.log)
    flip = same_frames(twin.wire, reference.wire)
    assert flip > 200  # 2 s at least before round-off flips a count
    assert flip == same_frames(fast.wire, reference.wire)
    assert_logs_close(twin.log, reference.log, rows=flip)
    rms = [r.summary["rms_position_error_mm"] for r in (twin, fast, reference)]
    assert rms[0] == pytest.approx(rms[1], rel=1e-9)
    assert abs(rms[0] - rms[2]) < 0.05 * rms[2]  # after the flip: the same loop, another noise realisation
    for result in (twin, fast, reference):
        inner = result.summary["inner_loop"]
        assert inner["architecture"] == architecture and inner["runs_in"] == "controller"
        if architecture == "pi":
            assert inner["controller_model"] is None and inner["controller_model_is_plant"] is None
        else:
            assert inner["controller_model"] == "pa10_7ce" and inner["controller_model_hash"] == pa10.model_hash
            assert inner["controller_model_is_plant"] is (arm == "nominal")


def test_the_architectures_track_as_the_model_promises_on_the_nominal_arm(pa10, line_task, gain_sets):
    # The compiled runs of the test above, pinned (20 s of paper_line, frictionless; measured with every engine
    # to the 5 % above): ĝ relieves the integral of gravity, and the schedule holds the bandwidth over D_q.
    rms = {a: run(pa10, g, line_task, "compiled", pa10).summary["rms_position_error_mm"] for a, g in gain_sets.items()}
    assert rms["pi"] == pytest.approx(5.447, abs=0.005)
    assert rms["pi+gravity"] == pytest.approx(0.5227, abs=0.0005)
    assert rms["scheduled"] == pytest.approx(0.3943, abs=0.0005)


@pytest.mark.parametrize("architecture", ["pi+gravity", "scheduled"])
def test_on_the_heavy_arm_the_controller_runs_the_nominal_model_it_is_given(
    pa10, heavy, line_task, gain_sets, architecture
):
    gains = gain_sets[architecture]
    nominal_model = run(heavy, gains, line_task, "compiled", model=pa10)
    own_model = run(heavy, gains, line_task, "compiled", model=heavy)
    default = run(heavy, gains, line_task, "compiled", model=None)
    # Without model= the controller knows the plant; with the nominal model ĝ misses ×1.2 and the payload, and the
    # integral carries the residual: 1.8 mm against 13.0 mm with pi+gravity, 4.3 against 33.9 mm scheduled.
    for name, values in own_model.wire.items():
        np.testing.assert_array_equal(values, default.wire[name], err_msg=name)
    rms_nominal, rms_own = (r.summary["rms_position_error_mm"] for r in (nominal_model, own_model))
    assert rms_nominal > 5 * rms_own
    inner_nominal, inner_own = nominal_model.summary["inner_loop"], own_model.summary["inner_loop"]
    assert inner_nominal["controller_model_is_plant"] is False and inner_own["controller_model_is_plant"] is True
    # The files' hash is the same (a perturbation keeps the nominal robot's files); the id tells the two apart.
    assert inner_nominal["controller_model_hash"] == inner_own["controller_model_hash"] == pa10.model_hash
    assert inner_nominal["controller_model_id"] != inner_own["controller_model_id"]
    inertia = inner_nominal["controller_model_id"].rsplit("+", 1)[1]
    assert (
        f"  inner loop: {architecture}, with the nominal model pa10_7ce ({inertia}), not the plant (a perturbed arm)"
        in format_summary(nominal_model).splitlines()
    )
    assert "inner loop: " not in format_summary(run(heavy, gain_sets["pi"], line_task, "compiled", pa10, 0.1))
    assert (
        inner_nominal["controller_model_id"]
        == run(pa10, gains, line_task, "compiled", pa10, 0.1).summary["inner_loop"]["controller_model_id"]
    )
    # The Python engines take the same model: the fast engine's counts are the twin's with the plant's model too.
    fast = run(heavy, gains, line_task, "fast", model=heavy, duration_s=5.0)
    assert same_frames(fast.wire, own_model.wire) == fast.wire["frame"].size == 501


def test_a_law_without_a_model_ignores_the_one_it_is_given(pa10, heavy, line_task, gain_sets):
    runs = [run(heavy, gain_sets["pi"], line_task, "compiled", model, duration_s=5.0) for model in (pa10, heavy)]
    assert same_frames(*(r.wire for r in runs)) == 501
    assert runs[0].summary["inner_loop"] == runs[1].summary["inner_loop"]


def test_the_campaign_controls_its_perturbed_arms_with_the_nominal_model(pa10, line_task, gain_sets):
    gains = gain_sets["pi+gravity"]
    spec = CampaignSpec(runs=2, case="A", duration_s=3.0, seed=3)
    inputs = CampaignInputs(pa10, gains, line_task, load_uncertainty("pa10_default"), spec)
    perturbation = run_perturbation(inputs, 1)
    assert perturbation.payload_mass_kg > 0 or np.any(perturbation.mass_scale != 1.0)  # a plant apart from the model
    result = simulate_perturbed(inputs, perturbation)
    inner = result.summary["inner_loop"]
    assert inner["architecture"] == "pi+gravity" and inner["controller_model_is_plant"] is False
    expected = simulate(pa10, gains, line_task, SimulationOptions(case="A", duration_s=0.1)).summary["inner_loop"]
    assert inner["controller_model_id"] == expected["controller_model_id"]
    # The row is that run (the nominal model), not the one whose controller would know the perturbed arm.
    row = run_row(inputs, 1)
    assert row["rms_position_error_mm"] == result.summary["rms_position_error_mm"]
    knowing = simulate(perturbation.apply(pa10), gains, line_task, simulation_options(spec, perturbation))
    assert knowing.summary["inner_loop"]["controller_model_is_plant"] is True
    assert knowing.summary["rms_position_error_mm"] != pytest.approx(row["rms_position_error_mm"], rel=1e-3)


def test_control_against_the_emulator_runs_pi_plus_gravity_as_the_simulation_does(pa10, line_task, tmp_path):
    # A 2 s session over UDP on loopback (2 s of wall time) of the pi+gravity set. Every logged frame's torque is
    # the law's, τ = ĝ(q) + K_p ṽ + K_i ξ with the nominal ĝ at the measured q, to round-off; the RMS matches the
    # fast engine's lockstep run to 25 %: over UDP the reply leaves when the 'C' arrives, a fraction of a frame
    # before the lockstep's (measured: 1.47-1.53 mm against 1.645 mm), and the wall clock jitters. The pi set's
    # RMS over the same 2 s is 17.1 mm: a session that dropped ĝ would be far outside.
    document = yaml.safe_load(SYNTHESIZED_A.read_text())
    document["name"] = "synthesized_pi_gravity"
    document["inner_loop"]["architecture"] = "pi+gravity"
    gain_file = tmp_path / "pi_gravity.yaml"
    gain_file.write_text(yaml.safe_dump(document))
    gains = load_gains(gain_file)
    cabinet = Cabinet(RigidBodyPlant(pa10, line_task.start_configuration_rad), CabinetSettings(watchdog_s=0.5))
    out = tmp_path / "session"
    with UdpCabinetServer(cabinet, port=0) as server:
        port = str(server.address[1])
        arguments = ["--task", "paper_line", "--port", port, "--duration-s", "2", "--out", str(out)]
        assert main(["control", "--gains", str(gain_file), *arguments]) == 0
    summary = json.loads((out / "summary.json").read_text())
    log = np.load(out / "log.npz")
    assert summary["ended"] == "completed" and log["t"].size == 201
    model = ControllerModel(pa10)
    law = np.array([model.gravity(q) for q in log["q"]]) + gains.Kp * log["v_error"] + gains.Ki * log["xi"]
    np.testing.assert_allclose(log["tau"], law, rtol=0, atol=1e-9)
    simulated = simulate(pa10, gains, line_task, SimulationOptions(case="A", duration_s=2.0, engine="fast"))
    assert simulated.summary["rms_position_error_mm"] == pytest.approx(1.645, abs=0.002)
    assert summary["rms_position_error_mm"] == pytest.approx(simulated.summary["rms_position_error_mm"], rel=0.25)
