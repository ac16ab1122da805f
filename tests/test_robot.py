"""Robot loading: the shipped PA10 models, any other URDF, and bad robot files."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pa10_tuning.errors import RobotModelError
from pa10_tuning.model import ArmModel
from pa10_tuning.robot import load_robot, robot_params_dir


def test_pa10_default_model_matches_parameter_note(pa10):
    # docs/model.md §5: chapter limits, HuMAnS speed and effort limits, MHI armature.
    assert pa10.name == "pa10_7ce"
    assert pa10.n_joints == 7 and pa10.task_dim == 6
    np.testing.assert_allclose(np.rad2deg(pa10.upper_limit_rad), [180, 97, 180, 143, 270, 180, 270])
    np.testing.assert_allclose(pa10.lower_limit_rad, -pa10.upper_limit_rad)
    np.testing.assert_allclose(pa10.velocity_limit_rad_s, [0.995, 0.995, 1.99, 1.99, 6.2832, 6.2832, 6.2832])
    np.testing.assert_allclose(pa10.effort_limit_Nm, [158, 158, 68, 68, 17, 17, 17])
    np.testing.assert_allclose(pa10.model.armature, [0.75, 0.75, 0.2125, 0.2125, 0.00575, 0.00575, 0.00575])
    assert set(pa10.assumptions) == {f"A{i}" for i in range(1, 8)}
    assert pa10.model_hash.startswith("sha256:") and len(pa10.model_hash) == 7 + 64
    total_mass = sum(inertia.mass for inertia in pa10.model.inertias[1:])
    assert total_mass == pytest.approx(31.16, abs=1e-9)  # MHI links 2-7 plus OpenHRP3's link 1


def test_flange_at_zero_configuration(pa10_arm):
    # docs/model.md §5: at q = 0 the arm points straight up, flange at (0, 0, 1.317) m.
    np.testing.assert_allclose(pa10_arm.full_pose(np.zeros(7))[:3], [0, 0, 1.317], atol=1e-12)


@pytest.mark.parametrize(
    ("q", "expected"),
    [
        # docs/model.md §5, "With CE lengths": -79.69, -20.29 and +0.33 N m.
        ([0, np.pi / 2, 0, 0, 0, 0, 0], [0, -79.69, 0, -20.29, 0, 0.33, 0]),
        ([0, 0, 0, np.pi / 2, 0, 0, 0], [0, -20.29, 0, -20.29, 0, 0.33, 0]),
    ],
)
def test_gravity_vector_ce_lengths(pa10_arm, q, expected):
    np.testing.assert_allclose(pa10_arm.gravity(np.array(q)), expected, atol=0.006)


def test_gravity_vector_7c_lengths_reproduces_siconos_formula(pa10):
    # docs/model.md §5: a 7C-length model (0.315/0.45/0.50/0.08 m) with the MHI masses reproduces
    # siconos pa10-old/gravite.c: g = (0, -80.72, 0, -21.33, 0, 0.31, 0) N m at q2 = 90 deg.
    model = pin.Model(pa10.model)
    model.jointPlacements[1].translation = np.array([0, 0, 0.315])
    model.jointPlacements[3].translation = np.array([0, 0.45, 0])
    model.jointPlacements[5].translation = np.array([0, 0.50, 0])
    model.jointPlacements[7].translation = np.array([0, 0.08, 0])
    data = model.createData()
    g = pin.computeGeneralizedGravity(model, data, np.array([0, np.pi / 2, 0, 0, 0, 0, 0]))
    np.testing.assert_allclose(g, [0, -80.72, 0, -21.33, 0, 0.31, 0], atol=0.006)
    g = pin.computeGeneralizedGravity(model, data, np.array([0, 0, 0, np.pi / 2, 0, 0, 0]))
    np.testing.assert_allclose(g, [0, -21.33, 0, -21.33, 0, 0.31, 0], atol=0.006)


def test_humans_variant_differs_as_documented():
    humans = ArmModel(load_robot("pa10_7ce_humans"))
    total = sum(inertia.mass for inertia in humans.model.inertias[1:])
    assert total == pytest.approx(27.14, abs=1e-9)  # docs/model.md §2.3
    # §2.5: gravity torque at J2 with the arm horizontal is -94.3 N m, at J6 -1.08 N m (opposite sign).
    g = humans.gravity(np.array([0, np.pi / 2, 0, 0, 0, 0, 0]))
    assert g[1] == pytest.approx(-94.3, abs=0.1)
    assert g[5] == pytest.approx(-1.08, abs=0.01)


def test_panda_loads_with_fingers_locked(panda):
    # Any fixed-base serial URDF: the Panda's two finger joints do not move the TCP and are locked.
    assert panda.n_joints == 7
    assert panda.locked_joints == ("panda_finger_joint1", "panda_finger_joint2")
    assert panda.sidecar_path is None and panda.task_dim == 6
    arm = ArmModel(panda)
    q = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.8])
    mass = arm.mass_matrix(q)
    assert np.all(np.linalg.eigvalsh(mass) > 0)
    assert arm.analytic_jacobian(q).shape == (6, 7)


def test_robot_by_folder_urdf_and_sidecar_paths_agree(pa10):
    folder = robot_params_dir() / "pa10_7ce"
    for spec in (folder, folder / "robot.yaml", folder / "pa10_7ce.urdf"):
        robot = load_robot(spec)
        assert robot.model_hash == pa10.model_hash
        assert robot.sidecar_path == pa10.sidecar_path


@pytest.fixture()
def robot_copy(tmp_path: Path) -> Path:
    target = tmp_path / "arm"
    shutil.copytree(robot_params_dir() / "pa10_7ce", target)
    return target


def test_missing_robot_names_the_choices():
    with pytest.raises(RobotModelError, match=r"robot = 'no_such_arm': expected a shipped robot name \(pa10_7ce"):
        load_robot("no_such_arm")


def test_missing_urdf_file(tmp_path):
    with pytest.raises(RobotModelError, match="expected an existing URDF file"):
        load_robot(tmp_path / "missing.urdf")


def test_malformed_urdf(robot_copy):
    (robot_copy / "pa10_7ce.urdf").write_text("<robot name='broken'><link name='a'></robot")
    with pytest.raises(RobotModelError, match="expected a URDF that Pinocchio can parse"):
        load_robot(robot_copy)


def test_malformed_sidecar_yaml(robot_copy):
    (robot_copy / "robot.yaml").write_text("urdf: pa10_7ce.urdf\narmature_kg_m2: [0.75, 0.75\n")
    with pytest.raises(RobotModelError, match=r"expected valid YAML \(parse error at line"):
        load_robot(robot_copy)


def test_sidecar_with_wrong_sized_armature(robot_copy):
    text = (robot_copy / "robot.yaml").read_text()
    (robot_copy / "robot.yaml").write_text(text.replace("armature_kg_m2: [0.75, 0.75,", "armature_kg_m2: [0.75,"))
    with pytest.raises(RobotModelError, match=r"armature_kg_m2 = .*expected a list of 7 finite numbers"):
        load_robot(robot_copy)


def test_sidecar_with_unknown_tip_frame(robot_copy):
    text = (robot_copy / "robot.yaml").read_text()
    (robot_copy / "robot.yaml").write_text(text.replace("tip_frame: flange", "tip_frame: gripper"))
    with pytest.raises(RobotModelError, match=r"tip_frame = 'gripper': expected a frame of the URDF"):
        load_robot(robot_copy)
