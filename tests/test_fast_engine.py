"""The compiled tick engine against the reference: the casadi dynamics, one frame, whole runs, the fallback.

The reference is the Python path (the drives' :meth:`DriveBank.step` and Pinocchio's ABA per tick). Whole runs
are compared two ways:

* frame by frame along a reference run (a *shadow* engine advances a copy of every frame's state with the
  compiled ticks and compares): the compiled path reproduces the Python path at every state the 20 s run
  visits, Cases A and B, with and without friction;
* end to end: Case B runs agree to round-off over 20 s. A closed loop with the wire's count quantisation turns
  the first count that round-off flips into a different (equally valid) quantisation-noise realisation, after
  which two correct implementations part by a few counts; end to end, Case A is therefore compared up to the
  first differing count, and the shadow comparison covers its whole run.
"""

from __future__ import annotations

import copy
from pathlib import Path

import casadi as cs
import numpy as np
import pinocchio as pin
import pytest

from pa10_tuning.emulator import SERVO_ON, TORQUE_MODE, Cabinet, DriveBank, DriveSettings, LockstepLink
from pa10_tuning.emulator.ticks import PythonTicks
from pa10_tuning.gains import load_gains
from pa10_tuning.robot import load_robot
from pa10_tuning.simulation import RigidBodyPlant, SimulationOptions, fast, make_engine, simulate
from pa10_tuning.simulation import casadi_dynamics as cd

DATA = Path(__file__).parent / "data"
VISCOUS = (10.0, 10.0, 5.0, 5.0, 2.0, 2.0, 2.0)  # the HuMAnS placeholders, docs/model.md §3.5
COULOMB = (3.0, 3.0, 1.4, 1.4, 0.35, 0.35, 0.35)  # the top of the default uncertainty file's range
SYNTHESIZED_A = DATA / "gains_case_a_synthesized.yaml"


@pytest.fixture(scope="module")
def compiled(pa10):
    engine = make_engine("fast", pa10.model)
    assert engine.name == "fast", "the test machine has a C compiler (the fast engine must build here)"
    return engine


@pytest.mark.parametrize("name", ["pa10_7ce", "pa10_7ce_humans"])
def test_casadi_aba_and_mass_diagonal_match_pinocchio(name):
    robot = load_robot(name)
    model, data, n = robot.model, robot.model.createData(), robot.n_joints
    q, v, tau = cs.SX.sym("q", n), cs.SX.sym("v", n), cs.SX.sym("tau", n)
    inertias, armature = cs.SX.sym("I", n, 10), cs.SX.sym("a", n)
    function = cs.Function(
        "f",
        [q, v, tau, inertias, armature],
        [
            cd.articulated_body_accelerations(model, q, v, tau, inertias, armature),
            cd.joint_inertia_diagonal(model, q, inertias, armature),
        ],
    )
    parameters = cd.inertia_parameters(model)
    rng = np.random.default_rng(3)
    for _ in range(20):
        qq, vv, tt = rng.uniform(-2, 2, n), rng.normal(0, 1, n), rng.normal(0, 30, n)
        acceleration, diagonal = (np.asarray(x).ravel() for x in function(qq, vv, tt, parameters, model.armature))
        reference = pin.aba(model, data, qq, vv, tt)
        assert np.max(np.abs(acceleration - reference) / np.maximum(1.0, np.abs(reference))) < 1e-12
        np.testing.assert_allclose(diagonal, np.diag(pin.crba(model, data, qq)), rtol=1e-13, atol=1e-14)


def test_casadi_aba_on_the_planar_arm_with_a_point_mass_payload():
    # The inertias are inputs: a changed mass distribution needs no new function (the campaign's case).
    robot = load_robot(DATA / "planar_2r")
    model = robot.model.copy()
    model.inertias[2] = model.inertias[2] + pin.Inertia(1.5, np.array([0.3, 0.1, 0.0]), np.zeros((3, 3)))
    n = robot.n_joints
    q, v, tau = cs.SX.sym("q", n), cs.SX.sym("v", n), cs.SX.sym("t", n)
    inertias, armature = cs.SX.sym("I", n, 10), cs.SX.sym("a", n)
    function = cs.Function("f", [q, v, tau, inertias, armature], [cd.articulated_body_accelerations(
        robot.model, q, v, tau, inertias, armature)])  # fmt: skip
    qq, vv, tt = np.array([0.4, -0.9]), np.array([1.0, -2.0]), np.array([3.0, 0.5])
    value = np.asarray(function(qq, vv, tt, cd.inertia_parameters(model), model.armature)).ravel()
    np.testing.assert_allclose(value, pin.aba(model, model.createData(), qq, vv, tt), rtol=1e-12)


def test_unsupported_joints_are_named():
    model = pin.Model()
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(cd.UnsupportedModel, match="ball"):
        cd.chain_structure(model)


def _frame_state(engine, robot, statuses, torque_counts, speed_counts, *, lag=0.0001, brake_axis=None, **plant_kw):
    plant = RigidBodyPlant(robot, np.array([0.1, -0.7, 0.4, -1.2, 0.3, 1.0, -0.5]), **plant_kw)
    plant.qdot = np.linspace(-0.4, 0.5, 7)
    drives = DriveBank(DriveSettings(current_lag_s=lag))
    drives.set_command(statuses, torque_counts, speed_counts)
    if brake_axis is not None:
        drives.set_alarm(3, [brake_axis])
    for _ in range(3):  # three frames, so that integrators and lag carry over between calls
        engine.run(drives, plant, 25, 0.0004)
    integrator, applied = drives.tick_state()
    return np.concatenate([plant.q, plant.qdot, integrator, applied])


@pytest.mark.parametrize("mode", ["torque", "velocity"])
@pytest.mark.parametrize("lag", [0.0001, None])
@pytest.mark.parametrize("friction", ["none", "viscous", "viscous+coulomb"])
def test_one_frame_agrees_with_the_reference(pa10, compiled, mode, lag, friction):
    status = SERVO_ON | (TORQUE_MODE if mode == "torque" else 0)
    statuses = np.full(7, status, dtype=np.int64)
    torque = np.array([2500, -3000, 900, -400, 200, -150, 90], dtype=np.int64)  # near the limits, some clipped
    speed = np.array([900, -1500, 300, 600, -2000, 1200, -700], dtype=np.int64)  # drives saturate: anti-windup
    friction_kw = {
        "none": {"friction": False},
        "viscous": {"viscous_Nm_s_per_rad": np.array(VISCOUS)},
        "viscous+coulomb": {"viscous_Nm_s_per_rad": np.array(VISCOUS), "coulomb_Nm": np.array(COULOMB)},
    }[friction]
    args = (pa10, statuses, torque, speed)
    fast_state = _frame_state(compiled, *args, lag=lag, brake_axis=5, **friction_kw)
    reference = _frame_state(PythonTicks(), *args, lag=lag, brake_axis=5, **friction_kw)
    assert np.max(np.abs(fast_state - reference) / np.maximum(1e-9, np.abs(reference))) < 1e-12
    assert fast_state[7 + 5] == 0.0  # the alarmed axis is braked: speed exactly zero, as in the reference


class ShadowTicks:
    """Runs the reference; advances a copy of every span's state with the compiled engine and compares."""

    name = "reference"

    def __init__(self, compiled) -> None:
        self.compiled, self.reference, self.worst, self.spans = compiled, PythonTicks(), 0.0, 0

    def run(self, drives, plant, ticks, dt):
        shadow_drives, shadow_plant = copy.deepcopy(drives), copy.copy(plant)
        shadow_plant.q, shadow_plant.qdot = plant.q.copy(), plant.qdot.copy()
        self.compiled.run(shadow_drives, shadow_plant, ticks, dt)
        self.reference.run(drives, plant, ticks, dt)
        integrator, applied = drives.tick_state()
        shadow_integrator, shadow_applied = shadow_drives.tick_state()
        expected = np.concatenate([plant.q, plant.qdot, integrator, applied])
        got = np.concatenate([shadow_plant.q, shadow_plant.qdot, shadow_integrator, shadow_applied])
        scale = np.maximum(np.abs(expected), 1e-6)
        self.worst = max(self.worst, float(np.max(np.abs(got - expected) / scale)))
        self.spans += 1


@pytest.mark.slow
@pytest.mark.parametrize(
    ("gains", "case", "viscous", "coulomb"),
    [
        ("paper_case_b", "B", None, None),
        ("paper_case_b", "B", VISCOUS, COULOMB),
        (SYNTHESIZED_A, "A", None, None),
        (SYNTHESIZED_A, "A", VISCOUS, COULOMB),
        ("paper_case_a", "A", VISCOUS, None),  # the chapter's Case A: a limit cycle at the torque limit
    ],
)
def test_compiled_ticks_reproduce_every_frame_of_a_full_run(
    pa10, line_task, compiled, monkeypatch, gains, case, viscous, coulomb
):
    import importlib

    simulate_module = importlib.import_module("pa10_tuning.simulation.simulate")  # the module, not the function
    shadow = ShadowTicks(compiled)
    monkeypatch.setattr(simulate_module, "make_engine", lambda name, model: shadow)
    options = SimulationOptions(case=case, viscous_Nm_s_per_rad=viscous, coulomb_Nm=coulomb, engine="reference")
    result = simulate(pa10, load_gains(gains), line_task, options)
    assert result.summary["simulated_s"] == pytest.approx(20.0)
    assert shadow.spans == 2001
    assert shadow.worst < 1e-9


@pytest.mark.slow
@pytest.mark.parametrize(("viscous", "coulomb"), [(None, None), (VISCOUS, COULOMB)])
def test_case_b_runs_agree_end_to_end_over_20_s(pa10, line_task, viscous, coulomb):
    runs = {
        engine: simulate(
            pa10, load_gains("paper_case_b"), line_task,
            SimulationOptions(case="B", viscous_Nm_s_per_rad=viscous, coulomb_Nm=coulomb, engine=engine),
        )
        for engine in ("fast", "reference")
    }  # fmt: skip
    fast_log, reference_log = runs["fast"].log, runs["reference"].log
    assert runs["fast"].summary["engine"] == "fast" and runs["reference"].summary["engine"] == "reference"
    for key in ("q", "qdot", "tau", "xi", "x_error"):
        scale = np.max(np.abs(reference_log[key]))
        assert np.max(np.abs(fast_log[key] - reference_log[key])) <= 1e-9 * scale, key


@pytest.mark.slow
def test_case_a_runs_agree_end_to_end_until_the_first_count_differs(pa10, line_task):
    runs = {
        engine: simulate(pa10, load_gains(SYNTHESIZED_A), line_task, SimulationOptions(case="A", engine=engine))
        for engine in ("fast", "reference")
    }
    fast_log, reference_log = runs["fast"].log, runs["reference"].log
    same_q = np.all(fast_log["q"] == reference_log["q"], axis=1)
    same = same_q & np.all(fast_log["qdot"] == reference_log["qdot"], axis=1)
    first = int(np.argmin(same)) if not np.all(same) else same.size
    assert first > 200  # 2 s of identical counts at least before round-off flips one
    scale = np.max(np.abs(reference_log["tau"]))
    assert np.max(np.abs(fast_log["tau"][:first] - reference_log["tau"][:first])) <= 1e-9 * scale
    if first < same.size:  # after it, the two runs stay within the quantisation noise of the loop
        rms = [runs[engine].summary["rms_position_error_mm"] for engine in ("fast", "reference")]
        assert abs(rms[0] - rms[1]) < 0.05


def test_watchdog_trips_at_the_same_tick_with_either_engine(pa10, compiled):
    # 'C' stops after 3 frames: the span logic must end the compiled call where the watchdog trips.
    trips = {}
    for name, engine in (("fast", compiled), ("reference", PythonTicks())):
        plant = RigidBodyPlant(pa10, np.array([0.1, -0.7, 0.4, -1.2, 0.3, 1.0, -0.5]))
        cabinet = Cabinet(plant, engine=engine)
        link = LockstepLink(cabinet)
        from pa10_tuning.emulator import ControlCommand, SimpleCommand, command_packet

        link.exchange(command_packet(SimpleCommand(1, "S")))
        for k in range(3):
            command = ControlCommand.from_arrays(2 + k, SERVO_ON, speed_counts=200)
            link.exchange(command_packet(command))
            link.advance(0.01)
        link.advance(0.1)
        trips[name] = (cabinet.stats_snapshot().watchdog_trip_times_s, plant.q.copy(), cabinet.state)
    assert trips["fast"][0] == trips["reference"][0] and len(trips["fast"][0]) == 1
    assert trips["fast"][2] == trips["reference"][2]
    np.testing.assert_allclose(trips["fast"][1], trips["reference"][1], rtol=1e-12)


def test_without_a_compiler_the_fast_engine_falls_back_with_a_notice(pa10, line_task, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PA10_TUNING_CACHE_DIR", str(tmp_path / "empty-cache"))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    library, reason = fast.load_tick_library(pa10.model)
    assert library is None and "no C compiler" in reason
    options = SimulationOptions(case="B", duration_s=0.3, engine="fast")
    result = simulate(pa10, load_gains("paper_case_b"), line_task, options)
    assert result.summary["ended"] == "completed" and result.summary["engine"] == "reference"
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "notice: the fast engine is not available (no C compiler" in err


def test_a_failing_compiler_falls_back_too(pa10, tmp_path, monkeypatch):
    failing = tmp_path / "cc"
    failing.write_text("#!/bin/sh\necho 'cc: internal error' >&2\nexit 1\n")
    failing.chmod(0o755)
    monkeypatch.setenv("PA10_TUNING_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", str(failing))
    library, reason = fast.load_tick_library(pa10.model)
    assert library is None and "failed" in reason and "internal error" in reason
    assert not list((tmp_path / "cache").glob("*.so"))  # nothing half-written is left to be loaded later


def test_engine_option_is_validated():
    from pa10_tuning.errors import InputError

    with pytest.raises(InputError, match=r"engine = 'turbo': expected compiled .*, fast .* or reference"):
        SimulationOptions(engine="turbo")
