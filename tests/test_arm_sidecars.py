"""The shipped UR5, Panda and xArm7 sidecars, the example-robot-data reference, and the uncertainty file for any arm."""

from __future__ import annotations

import fnmatch
import tomllib
from pathlib import Path

import numpy as np
import pytest

import pa10_tuning.robot as robot_module
from pa10_tuning.drive_model import arm_drives
from pa10_tuning.errors import RobotModelError, SchemaError
from pa10_tuning.robot import example_robot_data_dir, load_robot, robot_params_dir
from pa10_tuning.uncertainty import arm_moving_mass_kg, load_uncertainty, uncertainty_from_dict

ROOT = Path(__file__).resolve().parents[1]
ERD = "example-robot-data"

# name: (URDF in the example-robot-data data folder, tip frame, joints, locked joints)
ARMS = {
    "ur5": ("robots/ur_description/urdf/ur5_robot.urdf", "tool0", 6, ()),
    "panda": (
        "robots/panda_description/urdf/panda.urdf",
        "panda_hand_tcp",
        7,
        ("panda_finger_joint1", "panda_finger_joint2"),
    ),
    "xarm7": ("robots/xarm_description/urdf/xarm7.urdf", "link_eef", 7, ()),
}


@pytest.fixture(scope="module")
def arms():
    return {name: load_robot(name) for name in ARMS}


@pytest.mark.parametrize("name", list(ARMS))
def test_shipped_arm_loads_from_example_robot_data(arms, name):
    urdf, tip, n, locked = ARMS[name]
    robot = arms[name]
    root = example_robot_data_dir()
    assert root is not None and robot.urdf_path == (root / urdf).resolve()
    assert robot.sidecar_path == (robot_params_dir() / name / "robot.yaml").resolve()
    assert (robot.name, robot.tip_frame, robot.n_joints, robot.locked_joints) == (name, tip, n, locked)
    assert robot.task_coordinates == ("x", "y", "z", "alpha", "beta", "gamma")
    assert robot.drives["transport"] == "generic"  # gains derived by the rule, the torque frames' period stated
    assert set(robot.drives) <= {"transport", "torque_mode_period_s", "tick_s"}
    np.testing.assert_array_equal(robot.armature_kg_m2, np.full(n, 0.1))  # assumed (A1), as MuJoCo Menagerie's
    assert not robot.viscous_friction_Nm_s_per_rad.any() and not robot.coulomb_friction_Nm.any()
    assert ERD in robot.sources and "not checked here" in robot.sources
    assert list(robot.assumptions)[:3] == ["A1", "A2", "A3"]
    assert "0.1 kg m^2" in robot.assumptions["A1"] and "Menagerie" in robot.assumptions["A1"]
    assert "docs/drives.md" in robot.assumptions["A2"]
    assert robot.description


@pytest.mark.parametrize("name", list(ARMS))
def test_shipped_arm_drives_are_derived_with_margins_met(arms, name):
    drives = arm_drives(arms[name])
    assert drives.transport == "generic" and drives.assumed and drives.rule is not None
    assert np.all(drives.rule.gain_margin_at_min >= 2) and np.all(drives.rule.gain_margin_at_max >= 2)
    assert np.all(drives.rule.phase_margin_deg_at_min >= 45) and np.all(drives.rule.phase_margin_deg_at_max >= 45)
    assert "assumed" in drives.describe()


def test_shipped_robot_names_include_the_new_arms():
    with pytest.raises(RobotModelError) as caught:
        load_robot("no_such_arm")
    message = str(caught.value)
    for name in ("pa10_7ce", "pa10_7ce_humans", *ARMS):
        assert name in message


def test_new_robot_folders_are_package_data():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    patterns = config["tool"]["setuptools"]["package-data"]["pa10_tuning.robot_params"]
    for relative in [*(f"{name}/robot.yaml" for name in ARMS), "uncertainty/generic_default.yaml"]:
        assert (robot_params_dir() / relative).is_file()
        assert any(fnmatch.fnmatch(relative, pattern) for pattern in patterns), relative
    assert config["project"]["optional-dependencies"]["arms"] == ["example-robot-data>=6.0"]


# --- The example-robot-data reference ---------------------------------------------------------------------------


def _sidecar(folder: Path, urdf: str) -> Path:
    path = folder / "robot.yaml"
    path.write_text(f"schema_version: 1\nname: arm\nurdf: {urdf}\ntip_frame: tool0\n", encoding="utf-8")
    return path


def test_example_robot_data_reference_resolves_to_the_installed_file(tmp_path):
    import importlib.metadata

    path = _sidecar(tmp_path, f"{ERD}:robots/ur_description/urdf/ur5_robot.urdf")
    robot = load_robot(path)
    distribution = importlib.metadata.distribution(ERD)
    installed = next(f for f in distribution.files if str(f).endswith("ur_description/urdf/ur5_robot.urdf"))
    assert robot.urdf_path == Path(str(distribution.locate_file(installed))).resolve()
    assert robot.sidecar_path == path.resolve() and robot.n_joints == 6


def test_example_robot_data_reference_to_a_missing_file(tmp_path):
    path = _sidecar(tmp_path, f"{ERD}:robots/ur_description/urdf/ur6_robot.urdf")
    with pytest.raises(RobotModelError) as caught:
        load_robot(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: urdf = '{ERD}:robots/ur_description/urdf/ur6_robot.urdf': expected a file of ")
    assert "\n" not in message


def test_example_robot_data_not_installed(tmp_path, monkeypatch):
    monkeypatch.setattr(robot_module, "example_robot_data_dir", lambda: None)
    reference = f"{ERD}:robots/ur_description/urdf/ur5_robot.urdf"
    with pytest.raises(RobotModelError) as caught:
        load_robot(_sidecar(tmp_path, reference))
    assert str(caught.value) == (
        f"urdf = '{reference}': expected the example-robot-data package installed (pip install 'pa10-tuning[arms]')"
    )


# --- The uncertainty file for any arm ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def generic():
    return load_uncertainty("generic_default")


def test_generic_uncertainty_names_no_robot_and_reads_back(generic):
    assert generic.robot is None and generic.name == "generic_default"
    document = generic.to_json()
    assert document["payload"]["mass_fraction_of_arm"] == [0.0, 0.1] and "mass_kg" not in document["payload"]
    assert document["friction"] == {
        "viscous_fraction_of_effort_at_speed_limit": [0.0, 0.05],
        "coulomb_fraction_of_effort_limit": [0.0, 0.02],
    }
    assert {**uncertainty_from_dict(document).to_json(), "source": None} == {**document, "source": None}


@pytest.mark.parametrize("name", list(ARMS))
def test_generic_uncertainty_draws_perturbations_of_the_stated_size(arms, generic, name):
    robot = arms[name]
    n = robot.n_joints
    rng = np.random.default_rng(11)
    draws = [generic.sample(rng, robot) for _ in range(400)]
    mass = np.array([p.mass_scale for p in draws])
    com = np.array([p.com_offset_m for p in draws])
    inertia = np.array([p.inertia_scale for p in draws])
    payload = np.array([p.payload_mass_kg for p in draws])
    viscous = np.array([p.viscous_Nm_s_per_rad for p in draws])
    coulomb = np.array([p.coulomb_Nm for p in draws])
    assert mass.shape == (400, n) and com.shape == (400, n, 3)
    # Each value inside its range, and the range's ends approached (uniform draws, 400 of them).
    moving = sum(robot.model.inertias[j].mass for j in range(1, robot.model.njoints))  # the links' masses
    assert arm_moving_mass_kg(robot) == pytest.approx(moving, rel=1e-15)
    checks = (
        (mass, 0.9, 1.1),
        (com, -0.005, 0.005),
        (inertia, 0.5, 2.0),
        (payload, 0.0, 0.1 * moving),
        (viscous / (robot.effort_limit_Nm / robot.velocity_limit_rad_s), 0.0, 0.05),
        (coulomb / robot.effort_limit_Nm, 0.0, 0.02),
    )
    for values, low, high in checks:
        assert values.min() >= low - 1e-12 and values.max() <= high + 1e-12
        assert values.min() < low + 0.05 * (high - low) and values.max() > high - 0.05 * (high - low)
    start = np.array([p.start_offset_rad for p in draws])
    assert np.abs(start).max() <= 0.0087266 and max(p.velocity_noise_rad_s for p in draws) <= 0.0004


def test_generic_uncertainty_perturbs_the_arm_it_is_applied_to(arms, generic):
    robot = arms["xarm7"]
    p = generic.sample(np.random.default_rng(3), robot)
    perturbed = p.apply(robot)
    masses = [perturbed.model.inertias[j].mass for j in range(1, robot.model.njoints)]
    nominal = [robot.model.inertias[j].mass for j in range(1, robot.model.njoints)]
    tip_parent = robot.model.frames[robot.tip_frame_id].parentJoint
    expected = np.array(nominal) * p.mass_scale
    expected[tip_parent - 1] += p.payload_mass_kg
    np.testing.assert_allclose(masses, expected, rtol=1e-12)


def test_pa10_default_draws_exactly_the_same_sequence(pa10):
    # The PA10 file has no relative forms: its draws are the documented sequence of uniform calls, one by one.
    model = load_uncertainty("pa10_default")
    assert model.payload_mass_fraction is None and model.viscous_fraction is None and model.coulomb_fraction is None
    p = model.sample(np.random.default_rng(5), pa10)
    rng = np.random.default_rng(5)

    def bounds(ranges):
        array = np.broadcast_to(np.array(ranges, dtype=float).reshape(-1, 2), (7, 2))
        return array[:, 0], array[:, 1]

    mass = rng.uniform(*bounds(model.mass_scale))
    low, high = bounds(model.com_offset_m)
    com = rng.uniform(np.repeat(low[:, None], 3, axis=1), np.repeat(high[:, None], 3, axis=1))
    inertia = rng.uniform(*bounds(model.inertia_scale))
    payload = rng.uniform(*model.payload_mass_kg)
    np.testing.assert_array_equal(p.mass_scale, mass)
    np.testing.assert_array_equal(p.com_offset_m, com)
    np.testing.assert_array_equal(p.inertia_scale, inertia)
    assert p.payload_mass_kg == payload
    assert "mass_fraction_of_arm" not in model.to_json()["payload"]
    assert set(model.to_json()["friction"]) == {"viscous_Nm_s_per_rad", "coulomb_Nm"}


@pytest.mark.parametrize(
    ("section", "absolute", "relative"),
    [
        ("payload", "mass_kg: [0.0, 1.0]", "mass_fraction_of_arm: [0.0, 0.1]"),
        ("friction", "coulomb_Nm: [0.0, 1.0]", "coulomb_fraction_of_effort_limit: [0.0, 0.02]"),
        ("friction", "viscous_Nm_s_per_rad: 1.0", "viscous_fraction_of_effort_at_speed_limit: [0.0, 0.05]"),
    ],
)
def test_absolute_and_relative_forms_exclude_each_other(tmp_path, section, absolute, relative):
    path = tmp_path / "u.yaml"
    path.write_text(
        f"schema: pa10_tuning.uncertainty\nschema_version: 1\nname: u\n{section}:\n  {absolute}\n  {relative}\n",
        encoding="utf-8",
    )
    key = relative.split(":")[0]
    with pytest.raises(SchemaError, match=rf"^{path}: {section}\.{key} = .*: expected absent when {section}\."):
        load_uncertainty(path)
