"""The torque-mode inner-loop architectures (issue 17 §2, docs/theory.md §16) in the gain file, the runtime
controller and the command line: a gain file with an unknown architecture is refused in one line; the runtime's
law is ĝ(q) + PI, or ĝ(q) + diag(M̂(q)) PI, with Pinocchio's gravity and inertia of the NOMINAL model; the
tracking synthesis tells its architectures apart. The engines per architecture are checked in
tests/test_architecture_engines.py, the linearisation in tests/test_architecture_linear.py."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from pa10_tuning.architecture import ARCHITECTURES, ControllerModel, inner_torque
from pa10_tuning.cli import main
from pa10_tuning.errors import SchemaError
from pa10_tuning.gains import gains_from_dict, load_gains
from pa10_tuning.recommendation import label_of
from pa10_tuning.robot import load_robot
from pa10_tuning.runtime import TwoLoopController
from pa10_tuning.sampled_data import MarginRequirement
from pa10_tuning.task import load_task
from pa10_tuning.tracking import TrackingOptions

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def robot():
    return load_robot("pa10_7ce")


def _document(architecture: str | None, **inner) -> dict:
    document = load_gains("paper_case_a").to_dict()
    if architecture is None:
        document["inner_loop"].pop("architecture")
    else:
        document["inner_loop"]["architecture"] = architecture
    document["inner_loop"].update(inner)
    return document


def _scheduled_keys(document: dict) -> dict:
    inner = document["inner_loop"]
    inner["Kp_per_s"] = [40.0] * 7
    inner["Ki_per_s2"] = [120.0] * 7
    inner.pop("Kp_Nm_s_per_rad")
    inner.pop("Ki_Nm_per_rad")
    return document


# --- the gain file -------------------------------------------------------------------------------------------------


def test_the_default_architecture_is_the_chapters_pi():
    assert gains_from_dict(_document(None)).architecture == "pi"
    assert load_gains("paper_case_a").architecture == "pi"
    assert load_gains("paper_case_b").architecture == "pi"


@pytest.mark.parametrize("architecture", ARCHITECTURES)
def test_each_architecture_round_trips_through_its_file_keys(architecture):
    document = _document(architecture)
    if architecture == "scheduled":
        document = _scheduled_keys(document)
    gains = gains_from_dict(document)
    again = gains_from_dict(yaml.safe_load(gains.to_yaml()))
    assert again.architecture == architecture
    inner = again.to_dict()["inner_loop"]
    expected = ("Kp_per_s", "Ki_per_s2") if architecture == "scheduled" else ("Kp_Nm_s_per_rad", "Ki_Nm_per_rad")
    assert expected[0] in inner and expected[1] in inner
    np.testing.assert_array_equal(again.Kp, gains.Kp)
    np.testing.assert_array_equal(again.Ki, gains.Ki)


@pytest.mark.parametrize(
    ("document", "field", "expected"),
    [
        (_document("feedforward"), "inner_loop.architecture", "one of 'pi', 'pi+gravity', 'scheduled'"),
        (_document("PI"), "inner_loop.architecture", "one of 'pi', 'pi+gravity', 'scheduled'"),
        (_document("scheduled"), "inner_loop.Kp_Nm_s_per_rad", "'Kp_per_s' for the scheduled architecture"),
        (_scheduled_keys(_document("pi+gravity")), "inner_loop.Kp_per_s", "'Kp_Nm_s_per_rad' for the pi+gravity"),
    ],
    ids=["unknown", "wrong-case", "scheduled-with-torque-gains", "pi+gravity-with-per-inertia-gains"],
)
def test_a_bad_architecture_is_refused_naming_the_field_the_value_and_what_is_valid(document, field, expected):
    with pytest.raises(SchemaError) as raised:
        gains_from_dict(document, "gains.yaml")
    message = str(raised.value)
    assert "\n" not in message
    assert message.startswith(f"gains.yaml: {field} = ") and expected in message


def test_a_model_based_architecture_in_velocity_mode_is_refused():
    document = load_gains("paper_case_b").to_dict()
    document["inner_loop"]["architecture"] = "pi+gravity"
    with pytest.raises(SchemaError, match=r"inner_loop.architecture = 'pi\+gravity'.*velocity mode"):
        gains_from_dict(document, "b.yaml")


@pytest.mark.parametrize("command", ["simulate", "control"])
def test_the_command_line_refuses_an_unknown_architecture_in_one_line(tmp_path, capsys, command):
    path = tmp_path / "gains.yaml"
    path.write_text(yaml.safe_dump(_document("feedforward")))
    argv = [command, "--gains", str(path), "--task", "paper_line", "--out", str(tmp_path / "out")]
    assert main(argv) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "Traceback" not in error, error
    assert "inner_loop.architecture = 'feedforward'" in error and "'pi', 'pi+gravity', 'scheduled'" in error
    assert not (tmp_path / "out").exists()


def test_run_and_tune_refuse_unknown_architectures_in_one_line(tmp_path, capsys):
    assert main(["run", "--architectures", "pi,feedforward", "--out", str(tmp_path / "run")]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "--architectures = 'pi,feedforward'" in error
    tune = ["tune", "--objective", "tracking", "--case", "B", "--architecture", "scheduled"]
    assert main([*tune, "--bounds", str(tmp_path / "bounds.json"), "--task", "paper_line"]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "--architecture = 'scheduled'" in error and "case B" in error
    assert not (tmp_path / "run").exists()


# --- the law the runtime controller runs ---------------------------------------------------------------------------


def test_the_laws_use_pinocchios_gravity_and_inertia_of_the_nominal_model(robot, heavy):
    rng = np.random.default_rng(3)
    nominal = ControllerModel(robot)
    data = robot.model.createData()
    Kp, Ki = np.linspace(20.0, 1.0, 7), np.linspace(300.0, 5.0, 7)
    for _ in range(5):
        q = rng.uniform(robot.lower_limit_rad, robot.upper_limit_rad)
        v_error, xi = rng.normal(size=7) * 0.1, rng.normal(size=7) * 0.01
        pi = Kp * v_error + Ki * xi
        gravity = pin.computeGeneralizedGravity(robot.model, data, q)
        diagonal = np.diag(pin.crba(robot.model, data, q))  # Pinocchio adds the rotor inertias (armature)
        np.testing.assert_allclose(inner_torque("pi", None, q, v_error, xi, Kp, Ki), pi, rtol=0, atol=0)
        np.testing.assert_allclose(inner_torque("pi+gravity", nominal, q, v_error, xi, Kp, Ki), gravity + pi,
                                   rtol=1e-12, atol=1e-12)  # fmt: skip
        np.testing.assert_allclose(inner_torque("scheduled", nominal, q, v_error, xi, Kp, Ki),
                                   gravity + diagonal * pi, rtol=1e-12, atol=1e-12)  # fmt: skip
        # the heavy arm's gravity differs: the law must not be using it
        assert np.abs(ControllerModel(heavy).gravity(q) - gravity).max() > 1.0
    with pytest.raises(ValueError, match="needs the controller's nominal model"):
        inner_torque("scheduled", None, np.zeros(7), np.zeros(7), np.zeros(7), Kp, Ki)


@pytest.mark.parametrize("architecture", ARCHITECTURES)
def test_the_runtime_controller_commands_its_architectures_torque_with_the_nominal_model(robot, heavy, architecture):
    gains = dataclasses.replace(load_gains(DATA / "gains_case_a_synthesized.yaml"), architecture=architecture)
    if architecture == "scheduled":
        gains = dataclasses.replace(gains, Kp=np.full(7, 40.0), Ki=np.full(7, 120.0))
    task = load_task("paper_line")
    # the plant is the heavy arm; the controller's model is the nominal one
    controller = TwoLoopController(heavy, gains, task, "A", model=robot)
    assert controller.architecture == architecture
    q = np.asarray(task.start_configuration_rad, float) + 0.05
    qdot = np.full(7, 0.01)
    _, step = controller.compute(0.0, q, qdot)
    nominal = ControllerModel(robot)
    Kp, Ki = gains.joint_gains(7)
    expected = inner_torque(architecture, nominal if architecture != "pi" else None, q, step.v_error, step.xi, Kp, Ki)
    np.testing.assert_allclose(step.torque, expected, rtol=1e-12, atol=1e-12)
    if architecture != "pi":
        assert controller.model is not None and controller.model.robot is robot
        wrong = inner_torque(architecture, ControllerModel(heavy), q, step.v_error, step.xi, Kp, Ki)
        assert np.abs(step.torque - wrong).max() > 1.0
    else:
        assert controller.model is None
    # velocity mode runs the drives' PI whatever the file says of torque mode
    assert TwoLoopController(heavy, load_gains("paper_case_b"), task, "B").architecture == "pi"


# --- the tracking synthesis tells its architectures apart ----------------------------------------------------------


def test_each_architecture_is_a_synthesis_of_its_own_with_its_key_label_name_and_set_label():
    seen = {}
    for architecture in ARCHITECTURES:
        options = TrackingOptions(case="A", architecture=architecture)
        seen[options.key] = (options.label, options.name, label_of(options.key))
    assert seen == {
        "A": ("case A", "tracking_case_a", "recommended_a"),
        "A:pi+gravity": ("case A, pi+gravity", "tracking_case_a_pi_gravity", "recommended_a_pi_gravity"),
        "A:scheduled": ("case A, scheduled", "tracking_case_a_scheduled", "recommended_a_scheduled"),
    }
    front = TrackingOptions(case="A", architecture="scheduled", margins=MarginRequirement(1.5, 20.0))
    assert front.key == "A:scheduled@1.5/20" and front.label == "case A, scheduled, GM 1.5 / PM 20°"
    assert label_of("B") == "recommended_b"
    with pytest.raises(Exception, match="architecture"):
        TrackingOptions(case="B", architecture="pi+gravity")
    with pytest.raises(Exception, match="architecture"):
        TrackingOptions(case="A", architecture="feedforward")


def test_the_report_says_not_covered_for_a_law_proposition1_does_not_speak_about():
    from pa10_tuning.report.decision import verdict_text

    results = {"certificates": {"recommended_a_scheduled": {"rigorous": {
        "certified": False, "assessable": False, "covered_by_proposition1": False,
        "not_covered": "the scheduled inner loop's gains vary with q"}}}}  # fmt: skip
    text = verdict_text(results, "certificates.recommended_a_scheduled.rigorous")
    assert text.startswith("not covered by Proposition 1") and "instability" in text
    assert "not assessable" not in text and "unstable" not in text


@pytest.fixture(scope="module")
def pa10_bounds(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bounds") / "pa10.json"
    arguments = ["--samples", "400", "--workers", "1", "--refine-starts", "1", "--out", str(out)]
    assert main(["bounds", "--robot", "pa10_7ce", *arguments]) == 0
    return out


class _Stop(Exception):
    """Raised by the stand-in of the front's synthesis once it has recorded what it was given."""


def test_tune_computes_the_margin_front_of_the_architecture_it_was_asked_for(pa10_bounds, tmp_path, monkeypatch):
    import types

    from pa10_tuning.tracking import synthesis

    seen = {}

    def cases(robot, bounds, task, options, *args, **kwargs):
        seen["cases"] = [o.architecture for o in options]
        return [types.SimpleNamespace(options=o) for o in options]

    def front(robot, bounds, task, options, requirements, *args, **kwargs):
        seen["front"] = options.architecture
        raise _Stop

    monkeypatch.setattr(synthesis, "synthesize_cases", cases)
    monkeypatch.setattr(synthesis, "margin_front", front)
    argv = ["tune", "--objective", "tracking", "--case", "A", "--architecture", "scheduled", "--bounds",
            str(pa10_bounds), "--task", "paper_line", "--margin-front", "1.5:20", "--workers", "1",
            "--out-dir", str(tmp_path / "gains")]  # fmt: skip
    with pytest.raises(_Stop):
        main(argv)
    assert seen == {"cases": ["scheduled"], "front": "scheduled"}


@pytest.mark.parametrize(
    ("extra", "option"),
    [
        (["--objective", "ultimate-bound", "--architecture", "pi+gravity"], "--architecture = 'pi+gravity'"),
        (["--objective", "tracking", "--architecture", "all", "--json", "x.json"], "--json = "),
    ],
    ids=["proposition1-synthesis", "all-with-one-json"],
)
def test_tune_refuses_an_architecture_it_would_drop(pa10_bounds, tmp_path, capsys, extra, option):
    argv = ["tune", "--case", "A", "--bounds", str(pa10_bounds), "--task", "paper_line",
            "--out-dir", str(tmp_path / "gains"), *extra]  # fmt: skip
    assert main(argv) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and option in error, error
    assert not (tmp_path / "gains").exists()
