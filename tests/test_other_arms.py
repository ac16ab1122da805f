"""The UR5 (6 axes), the Panda and the xArm7 (7 axes) through the simulation engines and the generic cabinet.

Every arm runs on its own drives (:func:`pa10_tuning.drive_model.arm_drives`: the rule's gains, its torque and
speed limits) behind the generic wire (docs/generic_cabinet.md), and the three engines must agree as they do for
the PA10 (tests/test_compiled_engine.py): the twin and the fast engine (the same generated ticks) give the same
counts at every frame; the reference (Pinocchio's ABA per tick) the same counts in velocity mode, and in torque mode
until round-off flips one count.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import assert_logs_close, assert_same_wire, same_frames

from pa10_tuning.drive_model import arm_drives
from pa10_tuning.gains import GainSet, load_gains
from pa10_tuning.robot import Robot, load_robot
from pa10_tuning.simulation import SimulationOptions, simulate
from pa10_tuning.task import Task, task_from_dict
from pa10_tuning.taskfit import make_task

ARMS = ("ur5", "panda", "xarm7")


@pytest.fixture(scope="module", params=ARMS)
def arm(request) -> Robot:
    return load_robot(request.param)


def arm_task(robot: Robot, duration_s: float | None = None) -> Task:
    """The task ``run`` writes for the arm (:func:`pa10_tuning.taskfit.make_task`)."""
    document, _ = make_task(robot)
    task = task_from_dict(document, source=f"<{robot.name} task>")
    return task if duration_s is None else dataclasses.replace(task, duration_s=duration_s)


def arm_gains(robot: Robot, case: str) -> GainSet:
    """A moderate set for the arm, as the tracking synthesis starts from: K = 2.84 1/s (case A) or 15/20 1/s (case
    B); in torque mode a 20 rad/s bandwidth and an integral ratio of 12 1/s on the geometric mean of each joint's
    sampled inertia range (the drives' rule samples it)."""
    m = robot.task_dim
    rows = [c in ("x", "y", "z") for c in robot.task_coordinates]
    if case == "B":
        K = np.diag([15.0 if r else 20.0 for r in rows])
        return dataclasses.replace(load_gains("paper_case_b"), name=f"{robot.name}_b", robot=robot.name, robots=(),
                                   K=K, null_space_gain=0.0, source="")  # fmt: skip
    rule = arm_drives(robot).rule
    assert rule is not None
    inertia = np.sqrt(rule.inertia_min_kg_m2 * rule.inertia_max_kg_m2)
    Kp = 20.0 * inertia
    return dataclasses.replace(load_gains("paper_case_a"), name=f"{robot.name}_a", robot=robot.name, robots=(),
                               K=2.84 * np.eye(m), Kp=Kp, Ki=12.0 * Kp, null_space_gain=0.0, source="")  # fmt: skip


def run(robot: Robot, gains: GainSet, task: Task, case: str, engine: str):
    result = simulate(robot, gains, task, SimulationOptions(case=case, engine=engine), record_wire=True)
    assert result.summary["engine"] == engine, "this machine has a C compiler: every engine must build here"
    return result


def test_every_arm_gets_its_own_drives_behind_the_generic_wire(arm):
    drives = arm_drives(arm)
    assert drives.transport == "generic" and drives.n_axes == arm.n_joints and drives.assumed
    np.testing.assert_array_equal(drives.torque_limit_Nm, arm.effort_limit_Nm)  # the URDF's, the sidecar gives none
    assert drives.scaling().effort_limit_Nm == pytest.approx(arm.effort_limit_Nm)
    pa10 = arm_drives(load_robot("pa10_7ce"))
    assert drives.settings.velocity_kp_Nm_s_per_rad != pa10.settings.velocity_kp_Nm_s_per_rad[: arm.n_joints]


@pytest.mark.parametrize("case", ["A", "B"])
def test_the_twin_gives_the_fast_engines_counts_at_every_frame(arm, case):
    task = arm_task(arm, duration_s=4.0)
    gains = arm_gains(arm, case)
    twin, fast = (run(arm, gains, task, case, engine) for engine in ("compiled", "fast"))
    assert twin.wire["angle_counts"].shape == (401, arm.n_joints)  # n axes on the wire, every frame
    assert twin.summary["ended"] == "completed", twin.summary["ended"]
    assert twin.summary["drives"]["transport"] == "generic"
    assert_same_wire(twin.wire, fast.wire)
    assert_logs_close(twin.log, fast.log)


def test_velocity_mode_gives_the_references_counts(arm):
    task = arm_task(arm, duration_s=4.0)
    gains = arm_gains(arm, "B")
    twin, reference = (run(arm, gains, task, "B", engine) for engine in ("compiled", "reference"))
    assert_same_wire(twin.wire, reference.wire)
    assert_logs_close(twin.log, reference.log)
    assert twin.summary["rms_position_error_mm"] == pytest.approx(reference.summary["rms_position_error_mm"], rel=1e-9)


def test_torque_mode_gives_the_references_counts_until_a_tick_flips_one(arm):
    task = arm_task(arm, duration_s=4.0)
    gains = arm_gains(arm, "A")
    twin, fast, reference = (run(arm, gains, task, "A", engine) for engine in ("compiled", "fast", "reference"))
    flip = same_frames(twin.wire, reference.wire)
    assert flip > 100  # 1 s at least before round-off flips a count
    assert flip == same_frames(fast.wire, reference.wire)  # where the fast engine's (the same ticks') flips it
    assert_logs_close(twin.log, reference.log, rows=flip)
    rms = [r.summary["rms_position_error_mm"] for r in (twin, reference)]
    assert abs(rms[0] - rms[1]) < 0.05 * rms[1]


def test_the_drives_clamp_the_speed_target_at_the_speed_limit():
    # A UR5 whose drives' speed limit is far below what the RMRC asks: every engine clamps the same target.
    robot = load_robot("ur5")
    task = arm_task(robot, duration_s=1.0)
    gains = dataclasses.replace(arm_gains(robot, "B"), K=60.0 * np.eye(robot.task_dim))
    slow = dataclasses.replace(arm_drives(robot), settings=dataclasses.replace(
        arm_drives(robot).settings, speed_limit_rad_s=(0.05,) * robot.n_joints))  # fmt: skip
    runs = {
        engine: simulate(robot, gains, task, SimulationOptions(case="B", engine=engine, duration_s=1.0,
                                                               initial_offset_rad=(0.05,) * robot.n_joints),
                         record_wire=True, drives=slow)
        for engine in ("compiled", "fast", "reference")
    }  # fmt: skip
    for engine in ("fast", "reference"):
        assert_same_wire(runs["compiled"].wire, runs[engine].wire)
    speeds = np.abs(runs["compiled"].wire["speed_counts"]) / 5000.0
    commanded = np.abs(runs["compiled"].wire["command_speed_counts"]) / 5000.0
    assert commanded.max() > 1.0  # the controller asks for far more than 0.05 rad/s ...
    assert np.percentile(speeds, 95) < 0.06  # ... the drives hold the joints near the clamp (the PI's overshoot,
    assert speeds.max() < 0.15  # gravity on the shoulder when the brakes open: transients above it)
    free = simulate(robot, gains, task, SimulationOptions(case="B", duration_s=1.0,
                                                          initial_offset_rad=(0.05,) * robot.n_joints),
                    record_wire=True)  # fmt: skip
    assert (np.abs(free.wire["speed_counts"]) / 5000.0).max() > 1.0  # without the clamp the joints run fast


@pytest.mark.parametrize("command", ["simulate", "verify", "certify"])
def test_the_chapters_sets_are_the_pa10s_and_refused_on_another_arm_in_one_line(tmp_path, capsys, command):
    import yaml

    from pa10_tuning.bounds import ConfigurationDomain, SamplingOptions, compute_model_bounds
    from pa10_tuning.cli import main

    robot = load_robot("ur5")
    document, _ = make_task(robot)
    task = tmp_path / "task.yaml"
    task.write_text(yaml.safe_dump(document, sort_keys=False))
    if command == "simulate":
        argv = ["simulate", "--robot", "ur5", "--gains", "paper_case_b", "--task", str(task)]
    else:
        bounds = compute_model_bounds(robot, ConfigurationDomain.for_robot(robot), SamplingOptions(300, 0, workers=1))
        path = bounds.save(tmp_path / "bounds.json")
        argv = [command, "--bounds", str(path), "--gains", "paper_case_a", "--task", str(task)]
    assert main(argv) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "robots = ['pa10_7ce', 'pa10_7ce_humans']" in error
    assert "'ur5'" in error
