"""Uncertainty files: the shipped PA10 ranges, sampling, perturbed Pinocchio models and every schema rule."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from pa10_tuning.errors import InputError, SchemaError
from pa10_tuning.robot import Robot, load_robot, robot_params_dir
from pa10_tuning.uncertainty import (
    UNCERTAINTY_SCHEMA,
    Perturbation,
    UncertaintyModel,
    UniformRange,
    load_uncertainty,
    uncertainty_from_dict,
)

PLANAR_2R = Path(__file__).parent / "data" / "planar_2r"
HEADER = f"schema: {UNCERTAINTY_SCHEMA}\nschema_version: 1\n"
# A generic configuration of the PA10 (no joint at zero or at a right angle) [rad].
Q_GENERIC = np.array([0.3, 0.7, -0.4, 1.1, 0.5, -0.8, 0.2])
Q_HORIZONTAL = np.array([0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def shipped() -> UncertaintyModel:
    return load_uncertainty("pa10_default")


@pytest.fixture(scope="module")
def planar() -> Robot:
    return load_robot(PLANAR_2R)


def _mass_matrix(robot: Robot, q: np.ndarray) -> np.ndarray:
    M = pin.crba(robot.model, robot.model.createData(), q)
    return np.triu(M) + np.triu(M, 1).T


def _gravity(robot: Robot, q: np.ndarray) -> np.ndarray:
    return pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q).copy()


def _from_yaml(text: str, source: str = "u.yaml") -> UncertaintyModel:
    return uncertainty_from_dict(yaml.safe_load(HEADER + text), source=source)


def _fixed(**values: float) -> UncertaintyModel:
    """A model whose named scalar fields are fixed values."""
    return UncertaintyModel(name="fixed", **{k: UniformRange(v, v) for k, v in values.items()})  # type: ignore[arg-type]


# --- the shipped file -------------------------------------------------------------------------------------------


def test_shipped_file_loads_by_name_and_path_and_fits_the_pa10(shipped, pa10):
    shipped.check_robot(pa10)
    assert shipped.name == "pa10_default" and shipped.robot == "pa10_7ce"
    path = robot_params_dir() / "uncertainty" / "pa10_default.yaml"
    assert shipped.source == path
    assert load_uncertainty(path).to_json() == shipped.to_json()
    for phrase in ("MBDyn", "DynamicData.maple", "RobotModel.h", "engineering judgement"):
        assert phrase in shipped.sources
    text = path.read_text(encoding="utf-8")
    assert text.count("FACT") >= 5 and text.count("JUDGEMENT") >= 6  # every section says which is which


def test_shipped_mass_and_inertia_ranges_cover_the_public_sets(shipped, pa10):
    # The two public 7-DOF sets (docs/model.md §2.1, §2.3): MHI in pa10_7ce, HuMAnS in pa10_7ce_humans;
    # the default tensors are the HuMAnS tensors times m_MHI/m_HuMAnS, so the HuMAnS tensors are the default
    # times the same ratio. OpenRAVE's link 5 (4.01 kg) and OpenHRP3's link 3 (3.52 kg) are the other values.
    humans = load_robot("pa10_7ce_humans")
    default_mass = np.array([inertia.mass for inertia in pa10.model.inertias[1:]])
    ratio = np.array([inertia.mass for inertia in humans.model.inertias[1:]]) / default_mass
    mass = np.array(shipped.mass_scale)
    inertia = np.array(shipped.inertia_scale)
    assert mass.shape == inertia.shape == (7, 2)
    assert np.all(mass[:, 0] <= np.minimum(ratio, 1.0)) and np.all(mass[:, 1] >= np.maximum(ratio, 1.0))
    assert np.all(inertia[:, 0] <= np.minimum(ratio, 0.5)) and np.all(inertia[:, 1] >= np.maximum(ratio, 2.0))
    assert mass[4, 1] * 3.45 >= 4.01  # OpenRAVE link 5
    assert mass[2, 1] * 3.51 >= 3.52  # OpenHRP3 link 3
    assert np.all(mass[:, 0] <= 0.9) and np.all(mass[:, 1] >= 1.1)  # at least +-10 % on every link


def test_shipped_box_reaches_the_humans_gravity_torques(shipped, pa10):
    # docs/model.md §2.5: with the arm horizontal the sets disagree on S2 (-79.7 against -94.3 N m), E1
    # and the sign of the W1 torque (+0.33 against -1.08 N m). g(q) is a sum of per-link terms, each bilinear
    # in that link's mass factor and centre-of-mass offset, so the box's extremes are sums of per-link corners.
    humans = _gravity(load_robot("pa10_7ce_humans"), Q_HORIZONTAL)
    lowest, highest = np.zeros(7), np.zeros(7)
    for link in range(1, 8):
        mass, offset = shipped.mass_scale[link - 1], shipped.com_offset_m[link - 1]
        terms = []
        for scale, *corner in itertools.product(mass, offset, offset, offset):
            model = pa10.model.copy()
            for other in range(1, 8):
                if other != link:
                    model.inertias[other] = pin.Inertia.Zero()
            inertia = model.inertias[link]
            model.inertias[link] = pin.Inertia(inertia.mass * scale, inertia.lever + corner, inertia.inertia)
            terms.append(pin.computeGeneralizedGravity(model, model.createData(), Q_HORIZONTAL))
        lowest += np.min(terms, axis=0)
        highest += np.max(terms, axis=0)
    np.testing.assert_allclose(humans[[1, 3, 5]], [-94.32, -28.21, -1.079], atol=0.01)
    for joint in (1, 3, 5):  # S2, E1, W1
        assert lowest[joint] < humans[joint] < highest[joint], joint


def test_shipped_friction_sensing_timing_and_start_ranges(shipped):
    # HuMAnS placeholder viscous friction (README, docs/model.md §3.5) is the upper end, zero the lower.
    np.testing.assert_array_equal(np.array(shipped.viscous_Nm_s_per_rad)[:, 1], [10, 10, 5, 5, 2, 2, 2])
    np.testing.assert_array_equal(np.array(shipped.viscous_Nm_s_per_rad)[:, 0], 0.0)
    coulomb = np.array(shipped.coulomb_Nm)
    assert np.all(coulomb[:, 0] == 0) and np.all(coulomb[:, 1] <= 0.025 * np.array([158, 158, 68, 68, 17, 17, 17]))
    assert shipped.payload_mass_kg == (0.0, 2.0)
    assert shipped.payload_com_m == ((-0.02, 0.02), (-0.02, 0.02), (0.0, 0.1))
    assert shipped.angle_quantum_rad == (0.0, 0.0)
    assert shipped.velocity_noise_rad_s == (0.0, 2 / 5000)  # 0 to 2 wire counts of 1/5000 rad/s
    assert shipped.period_jitter_s.high <= 0.05 * 0.01 and shipped.lost_frame_probability.high <= 1e-3
    assert shipped.start_offset_rad == ((-0.0087266, 0.0087266),)
    assert math.degrees(shipped.start_offset_rad[0].high) == pytest.approx(0.5, abs=1e-5)


def test_json_document_reads_back_the_same(shipped, tmp_path):
    document = shipped.to_json()
    text = json.dumps(document, allow_nan=False)
    path = tmp_path / "pa10.json"
    path.write_text(text, encoding="utf-8")
    again = load_uncertainty(path)
    assert again.source == path
    assert {**again.to_json(), "source": None} == {**document, "source": None}
    assert document["source"] == str(shipped.source)
    assert document["friction"]["coulomb_Nm"][6] == [0.0, 0.35]


# --- sampling ------------------------------------------------------------------------------------------------------


def test_missing_sections_mean_no_uncertainty(pa10, planar):
    empty = _from_yaml("name: none\n")
    assert empty.robot is None and empty.viscous_Nm_s_per_rad is None
    for robot in (pa10, planar):  # no robot key: any robot
        drawn = empty.sample(np.random.default_rng(3), robot).as_row()
        nominal = empty.nominal(robot).as_row()
        assert nominal.pop("noise_seed") == 0 and drawn.pop("noise_seed") != 0  # the seed is still drawn
        assert drawn == nominal


def test_nominal_uses_the_robot_files_friction(pa10):
    robot = dataclasses.replace(pa10, viscous_friction_Nm_s_per_rad=np.full(7, 0.5))
    empty = UncertaintyModel(name="none")
    np.testing.assert_array_equal(empty.nominal(robot).viscous_Nm_s_per_rad, 0.5)
    np.testing.assert_array_equal(empty.sample(np.random.default_rng(0), robot).viscous_Nm_s_per_rad, 0.5)
    np.testing.assert_array_equal(empty.nominal(robot).coulomb_Nm, 0.0)


@pytest.mark.parametrize("seed", [0, 1, 2, 12345])
def test_draws_stay_in_their_ranges_and_fixed_values_are_exact(shipped, pa10, seed):
    p = shipped.sample(np.random.default_rng(seed), pa10)
    for values, ranges in (
        (p.mass_scale, shipped.mass_scale),
        (p.inertia_scale, shipped.inertia_scale),
        (p.viscous_Nm_s_per_rad, shipped.viscous_Nm_s_per_rad),
        (p.coulomb_Nm, shipped.coulomb_Nm),
        (p.com_offset_m.T, [shipped.com_offset_m] * 3),
        (p.payload_com_m, shipped.payload_com_m),
    ):
        bounds = np.array(ranges)
        assert np.all(bounds[..., 0] <= values) and np.all(values <= bounds[..., 1])
    assert np.all(np.abs(p.start_offset_rad) <= 0.0087266)
    assert 0 <= p.payload_mass_kg <= 2 and 0 <= p.velocity_noise_rad_s <= 4e-4 and 0 <= p.period_jitter_s <= 5e-4
    assert 0 <= p.lost_frame_probability <= 1e-3
    assert p.angle_quantum_rad == 0.0  # a fixed value comes out exactly
    assert 0 <= p.noise_seed < 2**63
    assert not p.mass_scale.flags.writeable and not p.com_offset_m.flags.writeable


def test_same_generator_state_gives_the_same_perturbation(shipped, pa10):
    first = shipped.sample(np.random.default_rng(42), pa10)
    second = shipped.sample(np.random.default_rng(42), pa10)
    other = shipped.sample(np.random.default_rng(43), pa10)
    assert first.as_row() == second.as_row()
    assert first.as_row() != other.as_row()


def test_draw_count_does_not_depend_on_the_ranges(shipped, pa10):
    # A fixed number of calls in a fixed order: a model without any uncertainty leaves the Generator exactly
    # where the shipped model does, so one campaign's stream never shifts when a range is narrowed to a value.
    busy, idle = np.random.default_rng(7), np.random.default_rng(7)
    busy_seed = shipped.sample(busy, pa10).noise_seed
    idle_seed = UncertaintyModel(name="none").sample(idle, pa10).noise_seed
    assert busy_seed == idle_seed  # drawn last, from the same stream position
    assert busy.random() == idle.random()


@settings(max_examples=25, deadline=None, derandomize=True)
@given(st.integers(0, 2**64 - 1))
def test_row_round_trip_is_exact(seed):
    robot = load_robot("pa10_7ce")
    p = load_uncertainty("pa10_default").sample(np.random.default_rng(seed), robot)
    row = p.as_row()
    for again in (Perturbation.from_row(row, 7), Perturbation.from_row(json.loads(json.dumps(row)), 7)):
        assert again.as_row() == row
        for name in ("mass_scale", "com_offset_m", "inertia_scale", "payload_com_m", "start_offset_rad"):
            assert np.array_equal(getattr(again, name), getattr(p, name)), name
    text_row = {key: str(value) for key, value in row.items()}  # a CSV file gives text back
    assert Perturbation.from_row(text_row, 7).as_row() == row


def test_row_columns_are_named_per_joint_from_one(shipped, pa10):
    row = shipped.sample(np.random.default_rng(0), pa10).as_row()
    assert len(row) == 7 * 8 + 1 + 3 + 4 + 1  # per joint: mass, x, y, z, inertia, viscous, Coulomb, start
    assert list(row)[:8] == [*(f"mass_scale_{i}" for i in range(1, 8)), "com_offset_x_1"]
    for column in ("com_offset_z_7", "inertia_scale_7", "payload_com_z_m", "viscous_7", "coulomb_1"):
        assert column in row
    assert list(row)[-2:] == ["start_offset_7_rad", "noise_seed"] and isinstance(row["noise_seed"], int)


def test_bad_rows_are_input_errors(shipped, pa10):
    row = shipped.sample(np.random.default_rng(0), pa10).as_row()
    with pytest.raises(InputError, match=r"row\.coulomb_3 = None: expected a number \(the column is missing"):
        Perturbation.from_row({k: v for k, v in row.items() if k != "coulomb_3"}, 7)
    with pytest.raises(InputError, match=r"row\.noise_seed = 1\.5e\+18: expected an integer \(a float loses"):
        Perturbation.from_row({**row, "noise_seed": 1.5e18}, 7)
    with pytest.raises(InputError, match=r"row\.viscous_2 = 'fast': expected a number"):
        Perturbation.from_row({**row, "viscous_2": "fast"}, 7)
    with pytest.raises(InputError, match=r"perturbation\.mass_scale = \[1\.027.*, -1\.0, .*: expected factors > 0"):
        Perturbation.from_row({**row, "mass_scale_4": -1.0}, 7)
    with pytest.raises(InputError, match=r"perturbation\.lost_frame_probability = 1\.0: expected a number in \[0, 1\)"):
        Perturbation.from_row({**row, "lost_frame_probability": 1.0}, 7)
    with pytest.raises(InputError, match=r"row\.mass_scale_8 = None: expected a number"):
        Perturbation.from_row(row, 8)


def test_perturbation_checks_its_shapes(shipped, pa10, planar):
    p = shipped.nominal(pa10)
    with pytest.raises(InputError, match=r"perturbation\.com_offset_m = .*expected finite numbers, shape \(7, 3\)"):
        dataclasses.replace(p, com_offset_m=np.zeros((7, 2)))
    with pytest.raises(InputError, match=r"perturbation = '7 joints': expected a robot of 7 joints \('planar_2r' has"):
        p.apply(planar)


# --- the perturbed Pinocchio model -----------------------------------------------------------------------------------


def test_nominal_perturbation_changes_nothing_bit_for_bit(shipped, pa10):
    robot = shipped.nominal(pa10).apply(pa10)
    assert robot.model is not pa10.model
    for q in (Q_GENERIC, Q_HORIZONTAL, np.zeros(7)):
        assert np.array_equal(_mass_matrix(robot, q), _mass_matrix(pa10, q))
        assert np.array_equal(_gravity(robot, q), _gravity(pa10, q))
    assert robot.model_hash == pa10.model_hash and robot.tip_frame == pa10.tip_frame


@pytest.mark.parametrize("q", [Q_GENERIC, Q_HORIZONTAL, np.zeros(7)])
def test_scaling_mass_and_inertia_scales_the_link_part_of_the_mass_matrix(pa10, q):
    # Scaling mass and rotational inertia by s scales every spatial inertia by s, hence the link part of M(q);
    # the armature (rotor inertia, on the diagonal) is not scaled: M' = s M - (s - 1) diag(armature).
    scale = (UniformRange(1.2, 1.2),)
    model = UncertaintyModel(name="scaled", mass_scale=scale, inertia_scale=scale)
    robot = model.sample(np.random.default_rng(0), pa10).apply(pa10)
    expected = 1.2 * _mass_matrix(pa10, q) - 0.2 * np.diag(pa10.armature_kg_m2)
    np.testing.assert_allclose(_mass_matrix(robot, q), expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(_gravity(robot, q), 1.2 * _gravity(pa10, q), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(robot.model.armature, pa10.model.armature)


def test_apply_leaves_the_original_robot_untouched(shipped, pa10):
    before = [(inertia.mass, inertia.lever.copy(), inertia.inertia.copy()) for inertia in pa10.model.inertias]
    M, g = _mass_matrix(pa10, Q_GENERIC), _gravity(pa10, Q_GENERIC)
    p = shipped.sample(np.random.default_rng(5), pa10)
    robot = p.apply(pa10)
    assert not np.allclose(_mass_matrix(robot, Q_GENERIC), M)
    for (mass, lever, tensor), inertia in zip(before, pa10.model.inertias, strict=True):
        assert inertia.mass == mass and np.array_equal(inertia.lever, lever) and np.array_equal(inertia.inertia, tensor)
    assert np.array_equal(_mass_matrix(pa10, Q_GENERIC), M) and np.array_equal(_gravity(pa10, Q_GENERIC), g)
    np.testing.assert_array_equal(robot.model.armature, pa10.model.armature)
    np.testing.assert_array_equal(robot.viscous_friction_Nm_s_per_rad, p.viscous_Nm_s_per_rad)
    np.testing.assert_array_equal(pa10.viscous_friction_Nm_s_per_rad, 0.0)


def test_link_perturbation_matches_its_definition(shipped, pa10):
    p = shipped.sample(np.random.default_rng(9), pa10)
    robot = _without_payload(p).apply(pa10)
    for joint in range(1, 8):
        old, new = pa10.model.inertias[joint], robot.model.inertias[joint]
        assert new.mass == pytest.approx(old.mass * p.mass_scale[joint - 1], rel=1e-15)
        np.testing.assert_allclose(new.lever, old.lever + p.com_offset_m[joint - 1], rtol=0, atol=1e-15)
        np.testing.assert_allclose(new.inertia, old.inertia * p.inertia_scale[joint - 1], rtol=1e-14, atol=0)


def _without_payload(p: Perturbation) -> Perturbation:
    return dataclasses.replace(p, payload_mass_kg=0.0)


def test_payload_gravity_closed_form_with_the_arm_horizontal(pa10):
    # q2 = 90 deg: the arm lies along -x at the shoulder's height, the flange 0.45 + 0.48 + 0.07 = 1.0 m from
    # the S2 axis, 0.55 m from E1 and 0.07 m from W1. A point mass m at the flange adds -m g L at each.
    p = _fixed(payload_mass_kg=2.0).sample(np.random.default_rng(0), pa10)
    delta = _gravity(p.apply(pa10), Q_HORIZONTAL) - _gravity(pa10, Q_HORIZONTAL)
    np.testing.assert_allclose(delta, -2.0 * 9.81 * np.array([0, 1.0, 0, 0.55, 0, 0.07, 0]), rtol=0, atol=1e-12)


def test_payload_on_the_2r_arm_sits_at_the_tip_frame_placement(planar):
    # The 2R arm's tip frame is 0.8 m out along x of joint 2 (tests/data/planar_2r): at q = 0 a point mass m
    # 0.1 m further out along the tip frame's x adds -m g (1.9, 0.9) N m; the mass matrix gains m J^T J.
    p = UncertaintyModel(
        name="tool", payload_mass_kg=UniformRange(1.5, 1.5), payload_com_m=((0.1, 0.1), (0.0, 0.0), (0.0, 0.0))
    ).sample(np.random.default_rng(0), planar)
    robot = p.apply(planar)
    q = np.zeros(2)
    np.testing.assert_allclose(_gravity(robot, q) - _gravity(planar, q), -1.5 * 9.81 * np.array([1.9, 0.9]), atol=1e-12)
    np.testing.assert_allclose(
        _mass_matrix(robot, q) - _mass_matrix(planar, q),
        1.5 * np.array([[1.9**2, 1.9 * 0.9], [1.9 * 0.9, 0.9**2]]),
        atol=1e-12,
    )


def test_payload_gravity_is_the_point_mass_jacobian_transpose_torque(pa10):
    # Independent computations of the payload's torque at a generic q: -J_point^T m_p g, with J_point from
    # Pinocchio's frame Jacobian at the tip (v_point = v_tip + ω × R r), and a central difference of the
    # change in potential energy.
    com = np.array([0.015, -0.01, 0.08])
    p = UncertaintyModel(
        name="tool", payload_mass_kg=UniformRange(1.7, 1.7), payload_com_m=tuple((c, c) for c in com)
    ).sample(np.random.default_rng(0), pa10)  # type: ignore[arg-type]
    robot = p.apply(pa10)
    delta = _gravity(robot, Q_GENERIC) - _gravity(pa10, Q_GENERIC)

    data = pa10.model.createData()
    J = pin.computeFrameJacobian(pa10.model, data, Q_GENERIC, pa10.tip_frame_id, pin.LOCAL_WORLD_ALIGNED)
    arm = data.oMf[pa10.tip_frame_id].rotation @ com
    J_point = J[:3] - pin.skew(arm) @ J[3:]
    np.testing.assert_allclose(delta, -J_point.T @ (1.7 * pa10.model.gravity.linear), rtol=0, atol=1e-12)

    def extra_energy(q: np.ndarray) -> float:
        perturbed = pin.computePotentialEnergy(robot.model, robot.model.createData(), q)
        return perturbed - pin.computePotentialEnergy(pa10.model, pa10.model.createData(), q)

    step = 1e-6
    finite_difference = [
        (extra_energy(Q_GENERIC + step * e) - extra_energy(Q_GENERIC - step * e)) / (2 * step) for e in np.eye(7)
    ]
    np.testing.assert_allclose(delta, finite_difference, rtol=0, atol=1e-7)
    assert robot.model.inertias[7].mass == pytest.approx(0.24 + 1.7, rel=1e-15)


# --- validation ------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "field", "message"),
    [
        # two-element ranges, low <= high, finite numbers
        (
            "links: {mass_scale: [0.9, 1.0, 1.1]}",
            "links.mass_scale",
            r"= \[0\.9, 1\.0, 1\.1\]: expected a number .*range \[low, high\] of two numbers",
        ),
        ("links: {mass_scale: []}", "links.mass_scale", r"= \[\]: expected a number"),
        ("links: {mass_scale: [[1, 1], [1, 2, 3]]}", "links.mass_scale[1]", r"= \[1, 2, 3\]: expected a number"),
        (
            "links: {mass_scale: [1, 1, [1.2, 0.8], 1]}",
            "links.mass_scale[2]",
            r"= \[1\.2, 0\.8\]: expected a range \[low, high\] with low <= high \[1\]",
        ),
        (
            "links: {com_offset_m: [-.inf, 0.01]}",
            "links.com_offset_m",
            r"= \[-inf, 0\.01\]: expected finite numbers \[m\]",
        ),
        ("start: {offset_rad: [.nan, 0.0]}", "start.offset_rad", r"= \[nan, 0\.0\]: expected finite numbers \[rad\]"),
        ("payload: {mass_kg: heavy}", "payload.mass_kg", r"= 'heavy': expected a number"),
        ("sensing: {velocity_noise_rad_s: true}", "sensing.velocity_noise_rad_s", r"= True: expected a number"),
        # scales > 0
        ("links: {inertia_scale: [0.0, 1.2]}", "links.inertia_scale", r"= \[0\.0, 1\.2\]: expected scales > 0 \[1\]"),
        ("links: {mass_scale: [[0.9, 1.1], -1]}", "links.mass_scale[1]", r"= \[-1\.0, -1\.0\]: expected scales > 0"),
        # masses, friction, noise, quantum, jitter >= 0
        ("payload: {mass_kg: [-1.0, 2.0]}", "payload.mass_kg", r"= \[-1\.0, 2\.0\]: expected numbers >= 0 \[kg\]"),
        (
            "friction: {viscous_Nm_s_per_rad: [[0, 1], [0, 1], [-1, 5]]}",
            "friction.viscous_Nm_s_per_rad[2]",
            r"= \[-1\.0, 5\.0\]: expected numbers >= 0 \[N m s/rad\]",
        ),
        ("friction: {coulomb_Nm: -0.5}", "friction.coulomb_Nm", r"= \[-0\.5, -0\.5\]: expected numbers >= 0 \[N m\]"),
        (
            "sensing: {angle_quantum_rad: -1.0e-5}",
            "sensing.angle_quantum_rad",
            r"= \[-1e-05, -1e-05\]: expected numbers >= 0 \[rad\]",
        ),
        (
            "sensing: {velocity_noise_rad_s: [-0.001, 0]}",
            "sensing.velocity_noise_rad_s",
            r"= \[-0\.001, 0\.0\]: expected numbers >= 0 \[rad/s\]",
        ),
        (
            "timing: {period_jitter_s: [-1e-3, 1e-3]}",
            "timing.period_jitter_s",
            r"= \[-0\.001, 0\.001\]: expected numbers >= 0 \[s\]",
        ),
        # probability in [0, 1)
        (
            "timing: {lost_frame_probability: [0.0, 1.0]}",
            "timing.lost_frame_probability",
            r"= \[0\.0, 1\.0\]: expected probabilities in \[0, 1\)",
        ),
        (
            "timing: {lost_frame_probability: -0.1}",
            "timing.lost_frame_probability",
            r"= \[-0\.1, -0\.1\]: expected probabilities in \[0, 1\)",
        ),
        # payload position: one range or three
        (
            "payload: {com_offset_m: [[0, 0], [0, 0.1]]}",
            "payload.com_offset_m",
            r"= \[\[0, 0\], \[0, 0\.1\]\]: expected one range for all coordinates, or 3 ranges \(x, y, z\)",
        ),
        # unknown keys and malformed sections
        ("masses: [1, 2]", "masses", r"= \[1, 2\]: expected a known key \(unknown key; the schema's keys are schema, "),
        (
            "links: {mass_scal: [0.9, 1.1]}",
            "links.mass_scal",
            r"= \[0\.9, 1\.1\]"
            r": expected a known key \(unknown key; the keys of links are mass_scale, com_offset_m, inertia_scale\)",
        ),
        (
            "timing: {period_s: 0.01}",
            "timing.period_s",
            r"= 0\.01"
            r": expected a known key \(unknown key; the keys of timing are period_jitter_s, lost_frame_probability\)",
        ),
        ("links: [0.9, 1.1]", "links", r"= \[0\.9, 1\.1\]: expected a mapping with keys among mass_scale"),
        ("robot: 7", "robot", r"= 7: expected a robot name"),
    ],
)
def test_every_rule_names_the_field_the_value_and_what_is_valid(text, field, message):
    with pytest.raises(SchemaError, match=rf"^u\.yaml: {re.escape(field)} {message}") as caught:
        _from_yaml(text)
    assert caught.value.field == f"u.yaml: {field}"
    assert "\n" not in str(caught.value)


def test_numbers_pyyaml_reads_as_text_are_numbers(pa10):
    # YAML 1.1 reads 2e-4 (no decimal point) as a string; the file means a number.
    model = _from_yaml("sensing: {velocity_noise_rad_s: [0, 2e-4]}\ntiming: {period_jitter_s: 5e-4}\n")
    assert model.velocity_noise_rad_s == (0.0, 2e-4) and model.period_jitter_s == (5e-4, 5e-4)


def test_scalars_and_mixed_per_joint_lists(planar):
    model = _from_yaml(
        "links: {mass_scale: [1.0, [0.5, 1.5]], com_offset_m: 0.01}\npayload: {com_offset_m: [0.0, 0.0, 0.05]}\n"
    )
    assert model.mass_scale == ((1.0, 1.0), (0.5, 1.5)) and model.com_offset_m == ((0.01, 0.01),)
    assert model.payload_com_m == ((0.0, 0.0), (0.0, 0.0), (0.05, 0.05))
    p = model.sample(np.random.default_rng(1), planar)
    assert p.mass_scale[0] == 1.0 and 0.5 <= p.mass_scale[1] <= 1.5
    np.testing.assert_array_equal(p.com_offset_m, 0.01)
    np.testing.assert_array_equal(p.payload_com_m, [0.0, 0.0, 0.05])


def test_check_robot_refuses_a_wrong_joint_count_and_another_robot(shipped, pa10, planar):
    three = _from_yaml("links: {mass_scale: [[0.9, 1.1], [0.9, 1.1], [0.9, 1.1]]}\n")
    with pytest.raises(
        SchemaError,
        match=r"^u\.yaml: links\.mass_scale = \[\[0\.9, 1\.1\], .*\]: expected one range or 7 ranges, one per joint "
        r"\(robot 'pa10_7ce' has n = 7 joints\)$",
    ):
        three.check_robot(pa10)
    with pytest.raises(SchemaError, match=r"expected one range or 2 ranges, one per joint \(robot 'planar_2r' has n"):
        three.sample(np.random.default_rng(0), planar)
    with pytest.raises(
        SchemaError, match=r"pa10_default\.yaml: robot = 'pa10_7ce': expected 'planar_2r', the robot given \(or no"
    ):
        shipped.check_robot(planar)
    with pytest.raises(SchemaError, match=r"robot = 'pa10_7ce': expected 'planar_2r'"):
        shipped.nominal(planar)


def test_models_built_in_code_validate_themselves():
    with pytest.raises(SchemaError, match=r"^bad: links\.mass_scale\[1\] = \[2\.0, 1\.0\]: expected a range \[low, hi"):
        UncertaintyModel(name="bad", mass_scale=(UniformRange(1.0, 1.0), UniformRange(2.0, 1.0)))
    with pytest.raises(SchemaError, match=r"^bad: timing\.lost_frame_probability = \[0\.5, 1\.5\]: expected probab"):
        UncertaintyModel(name="bad", lost_frame_probability=UniformRange(0.5, 1.5))
    with pytest.raises(SchemaError, match=r"^bad: payload\.com_offset_m = .*expected three ranges, x, y, z"):
        UncertaintyModel(name="bad", payload_com_m=((0.0, 0.0),))  # type: ignore[arg-type]
    with pytest.raises(SchemaError, match=r"^bad: start\.offset_rad = \[\]: expected one range for every joint"):
        UncertaintyModel(name="bad", start_offset_rad=())


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (
            "schema: pa10_tuning.gains\nschema_version: 1\n",
            r"bad\.yaml: schema = 'pa10_tuning\.gains': expected 'pa10_tuning\.uncertainty'$",
        ),
        (f"schema: {UNCERTAINTY_SCHEMA}\nschema_version: 2\n", r"bad\.yaml: schema_version = 2: expected 1$"),
        (f"schema: {UNCERTAINTY_SCHEMA}\n", r"bad\.yaml: schema_version = None: expected 1$"),
        ("- just\n- a list\n", r"bad\.yaml = 'list': expected a mapping of uncertainty-file keys$"),
        ("", r"bad\.yaml = 'NoneType': expected a mapping"),
        (
            f"{HEADER}links: {{mass_scale: [0.9, 1.1]\n",
            r"^uncertainty = '.*bad\.yaml': expected valid YAML \(parse error at line 4\)$",
        ),
    ],
)
def test_file_errors_are_one_line(tmp_path, content, message):
    path = tmp_path / "bad.yaml"
    path.write_text(content, encoding="utf-8")
    with pytest.raises(SchemaError, match=message):
        load_uncertainty(path)


def test_missing_files_and_unknown_names(tmp_path):
    with pytest.raises(
        SchemaError,
        match=r"^uncertainty = 'no_such_model': expected an existing uncertainty file or a shipped name "
        r"\(generic_default, pa10_default",
    ):
        load_uncertainty("no_such_model")
    with pytest.raises(SchemaError, match=r"^uncertainty = '.*missing\.yaml': expected an existing uncertainty file"):
        load_uncertainty(tmp_path / "missing.yaml")
    broken = tmp_path / "broken.json"
    broken.write_text("{not json", encoding="utf-8")
    with pytest.raises(SchemaError, match=r"broken\.json': expected valid JSON \(parse error at line 1\)$"):
        load_uncertainty(broken)
