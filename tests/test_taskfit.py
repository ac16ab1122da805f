"""Tasks and gains fit the robot they are used with, or the command refuses them (issue 11, items 1-3)."""

from __future__ import annotations

import dataclasses
import json

import pytest
import yaml
from conftest import panda_urdf

from pa10_tuning import pipeline
from pa10_tuning.cli import main
from pa10_tuning.errors import InputError
from pa10_tuning.gains import load_gains
from pa10_tuning.robot import load_robot
from pa10_tuning.task import load_task, task_from_dict
from pa10_tuning.taskfit import check_fits, make_task


def ur5_urdf() -> str:
    return str(panda_urdf().parents[2] / "ur_description" / "urdf" / "ur5_robot.urdf")


@pytest.fixture(scope="module")
def ur5():
    return load_robot(ur5_urdf())


@pytest.fixture(scope="module")
def ur5_task(ur5):
    document, fit = make_task(ur5)
    return document, fit


def _one_line_error(capsys) -> str:
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "Traceback" not in error
    return error


def test_the_chapters_task_fits_both_pa10_models_and_no_other_arm(pa10, ur5):
    task = load_task("paper_line")
    fit = check_fits(pa10, task, load_gains("paper_case_a"))
    assert fit.sigma_min >= 0.25 and fit.cos_beta_min > 0.99 and fit.joint_limit_share < 0.75  # its stated choice
    check_fits(load_robot("pa10_7ce_humans"), task)
    for robot in (ur5, load_robot(str(panda_urdf()), tip_frame="panda_hand_tcp")):
        with pytest.raises(InputError, match=f"a task written for robot '{robot.name}'"):
            check_fits(robot, task)


@pytest.mark.parametrize("command", ["simulate", "campaign"])
def test_commands_refuse_a_task_for_another_arm_before_any_work(command, tmp_path, capsys):
    out = tmp_path / "out"
    arguments = [command, "--gains", "paper_case_b", "--task", "paper_line", "--robot", str(panda_urdf()),
                 "--out", str(out)]  # fmt: skip
    if command == "campaign":
        arguments += ["--uncertainty", "pa10_default", "--runs", "2"]
    assert main(arguments) == 2
    assert "expected a task written for robot 'panda'" in _one_line_error(capsys)
    assert not out.exists()


def test_run_refuses_the_pa10_task_on_another_arm_before_the_bounds(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--robot", ur5_urdf(), "--task", "paper_line", "--out", str(out), "--runs", "0"]) == 2
    assert "robot 'ur5'" in _one_line_error(capsys)
    assert not out.exists()


def test_gains_written_for_another_robot_are_refused(ur5, ur5_task):
    document, _ = ur5_task
    task = task_from_dict(document)
    with pytest.raises(InputError, match="gains written for robot 'ur5'"):
        check_fits(ur5, task, load_gains("paper_case_b"))


def test_a_written_task_passes_every_check_and_is_reproducible(ur5, ur5_task):
    document, fit = ur5_task
    task = task_from_dict(document)
    assert task.fits == ("ur5",) and task.secondary is None  # 6 joints for 6 coordinates: no null space
    again = check_fits(ur5, task)
    assert again.sigma_min == pytest.approx(fit.sigma_min) and fit.sigma_min >= 0.1
    assert fit.cos_beta_min >= 0.5 and fit.joint_limit_share <= 1.0 and fit.largest_task_error < 1e-3
    assert make_task(ur5)[0] == document  # the same seed gives the same task
    redundant, _ = make_task(load_robot(str(panda_urdf()), tip_frame="panda_hand_tcp"))
    assert redundant["secondary_task"]["type"] == "joint_centring"  # 7 joints for 6 coordinates


def test_cli_task_writes_a_task_that_the_other_commands_accept(tmp_path, capsys):
    out = tmp_path / "ur5.yaml"
    assert main(["task", "--robot", ur5_urdf(), "--displacement", "x=0.1", "--duration-s", "8", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "σmin(J_A) >=" in printed and f"wrote {out}" in printed
    document = yaml.safe_load(out.read_text())
    assert document["trajectory"] == {"type": "cycloid", "duration_s": 8.0, "displacement": {"x": 0.1}}
    check_fits(load_robot(ur5_urdf()), load_task(out))


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--from-configuration", "0,0,0,0,0,0"], "σmin(J_A) ="),  # the stretched arm: singular
        (["--from-configuration", "0,-90,0,-90,0"], "start_configuration_deg = 5: expected 6 angles"),
        (["--from-configuration", "400,-90,90,-90,-90,0"], "start_configuration_deg[0] = 400.0"),
        (["--displacement", "q=0.1"], "displacement = 'q': expected a task coordinate of the robot"),
        (["--displacement", "y"], "expected coordinate=value"),
        (["--duration-s", "-1"], "duration-s = -1.0"),
    ],
)
def test_cli_task_bad_input_exits_2_without_a_file(arguments, message, tmp_path, capsys):
    out = tmp_path / "t.yaml"
    assert main(["task", "--robot", ur5_urdf(), "--out", str(out), *arguments]) == 2
    assert message in _one_line_error(capsys)
    assert not out.exists()


def test_a_task_whose_path_leaves_the_joint_limits_is_refused(pa10):
    task = load_task("paper_line")
    q0 = task.start_configuration_rad
    tight = dataclasses.replace(pa10, lower_limit_rad=q0 - 0.02, upper_limit_rad=q0 + 0.02)  # ±1.1 deg
    with pytest.raises(InputError, match="a path inside the joint limits"):
        check_fits(tight, task)
    outside = dataclasses.replace(pa10, lower_limit_rad=q0 + 0.01, upper_limit_rad=q0 + 0.02)
    with pytest.raises(InputError, match=r"start_configuration_deg\[0\]"):
        check_fits(outside, task)


def test_run_passes_the_tip_frame_and_writes_a_task_for_an_arm_without_one(tmp_path, monkeypatch):
    seen = {}

    class Stop(Exception):
        pass

    def stop(robot, *args, **kwargs):
        seen["robot"] = robot
        raise Stop

    monkeypatch.setattr(pipeline, "compute_model_bounds", stop)
    options = pipeline.PipelineOptions(robot=str(panda_urdf()), tip_frame="panda_hand_tcp", out_dir=tmp_path / "r",
                                       progress=False, campaign_runs=0)  # fmt: skip
    with pytest.raises(Stop):
        pipeline.run_pipeline(options)
    assert seen["robot"].tip_frame == "panda_hand_tcp" and seen["robot"].n_joints == 7
    task = load_task(tmp_path / "r" / "task.yaml")
    assert task.fits == ("panda",)
    check_fits(seen["robot"], task)


def test_certify_accepts_the_chapters_task_for_the_humans_model(tmp_path, capsys):
    bounds = tmp_path / "humans.json"
    arguments = ["bounds", "--robot", "pa10_7ce_humans", "--samples", "400", "--workers", "1", "--out", str(bounds)]
    assert main(arguments) == 0
    document = tmp_path / "c.json"
    code = main(["certify", "--bounds", str(bounds), "--gains", "paper_case_a", "--task", "paper_line",
                 "--json", str(document)])  # fmt: skip
    assert code in (0, 1)  # a verdict, not a refusal
    assert json.loads(document.read_text())["certified"] in (True, False)
