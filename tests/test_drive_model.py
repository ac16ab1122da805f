"""The drives of an arm (pa10_tuning.drive_model): the PA10's defaults kept, the rule's gains checked independently."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from pa10_tuning.drive_model import (
    PROVENANCE_FIELDS,
    TRANSPORTS,
    ArmDrives,
    arm_drives,
    derive_drive_rule,
    loop_margins,
    velocity_loop,
)
from pa10_tuning.emulator.drives import DriveSettings
from pa10_tuning.emulator.protocol import Scaling
from pa10_tuning.errors import RobotModelError
from pa10_tuning.robot import Robot, load_robot

ARMS = ("ur5", "panda", "xarm7")


@pytest.fixture(scope="module")
def arms() -> dict[str, Robot]:
    return {name: load_robot(name) for name in ARMS}


def with_drives(robot: Robot, **drives: object) -> Robot:
    """``robot`` with another sidecar ``drives`` block (its files, name and hash unchanged)."""
    return dataclasses.replace(robot, drives=dict(drives))


# --- The PA10: today's behaviour, field by field ---------------------------------------------------------------


@pytest.mark.parametrize("name", ["pa10_7ce", "pa10_7ce_humans"])
def test_pa10_drives_are_the_emulator_defaults_field_by_field(name):
    drives = arm_drives(load_robot(name))
    default = DriveSettings()
    for item in dataclasses.fields(DriveSettings):
        assert getattr(drives.settings, item.name) == getattr(default, item.name), item.name
    assert drives.settings == default
    scaling = drives.scaling()
    assert scaling == Scaling()
    assert scaling.rated_motor_torque_Nm == Scaling().rated_motor_torque_Nm
    assert scaling.gear_ratio == Scaling().gear_ratio
    np.testing.assert_array_equal(drives.torque_limit_Nm, Scaling().effort_limit_Nm)
    np.testing.assert_array_equal(drives.speed_limit_rad_s, np.full(7, 32767 / 5000))  # the wire's int16 counts
    assert drives.transport == "arcnet-pa10" and drives.rule is None and not drives.assumed and drives.n_axes == 7
    assert drives.provenance == {
        "velocity_kp": "emulator default (PA10)",
        "velocity_ki": "emulator default (PA10)",
        "tick": "sidecar",  # velocity_loop_period_s, the alias, read as the tick
        "current_lag": "sidecar",  # current_loop_time_constant_s
        "torque_limit": "emulator default (PA10)",
        "speed_limit": "emulator default (PA10)",
        "transport": "sidecar",
    }
    assert "not MHI data" in drives.describe() and "assumed" not in drives.describe()


def test_a_pa10_without_a_transport_key_gets_arcnet_by_its_name(pa10):
    drives = arm_drives(with_drives(pa10))
    assert drives.transport == "arcnet-pa10" and drives.provenance["transport"] == "emulator default (PA10)"
    assert drives.settings == DriveSettings() and drives.scaling() == Scaling()
    assert drives.provenance["tick"] == drives.provenance["current_lag"] == "emulator default (PA10)"


def test_pa10_sidecar_gains_override_the_defaults(pa10):
    kp = [100.0, 100.0, 50.0, 50.0, 2.0, 2.0, 1.0]
    ki = [1000.0, 1000.0, 500.0, 500.0, 20.0, 20.0, 10.0]
    drives = arm_drives(
        with_drives(pa10, transport="arcnet-pa10", velocity_kp_Nm_s_per_rad=kp, velocity_ki_Nm_per_rad=ki)
    )
    assert drives.settings.velocity_kp_Nm_s_per_rad == tuple(kp) and drives.settings.velocity_ki_Nm_per_rad == tuple(ki)
    assert drives.provenance["velocity_kp"] == drives.provenance["velocity_ki"] == "sidecar"
    assert drives.scaling() == Scaling() and drives.rule is None


# --- Derived drives: margins checked independently of the code under test -----------------------------------------


def closed_loop_matrix(inertia: float, kp: float, ki: float, tick: float, lag: float | None, gain: float = 1.0):
    """The sampled velocity loop of docs/drives.md R3 as a state-space matrix, written out by hand.

    State ``[v_k, I_{k-1}, u_{k-1}, c_k]`` (speed, integrator, the command one tick old, lagged torque); the PI
    runs ``I_k = I_{k-1} + g K_i T e_k``, ``u_k = g K_p e_k + I_k`` with ``e_k = -v_k``; the lag and the joint
    are zero-order-held: ``c_{k+1} = a c_k + (1 - a) u_{k-1}``, ``v_{k+1} = v_k + T c_k / J``.
    """
    a = 0.0 if lag is None else math.exp(-tick / lag)
    g = gain
    return np.array(
        [
            [1.0, 0.0, 0.0, tick / inertia],
            [-g * ki * tick, 1.0, 0.0, 0.0],
            [-g * (kp + ki * tick), 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0 - a, a],
        ]
    )


def spectral_radius(matrix: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def phase_margin_deg(inertia: float, kp: float, ki: float, tick: float, lag: float | None) -> float:
    """Phase margin from the frequency response on a dense grid: at |L| = 1, PM = 2 asin(|1 + L| / 2)."""
    omega = np.geomspace(1e-2, math.pi / tick, 200_000)
    z = np.exp(1j * omega * tick)
    a = 0.0 if lag is None else math.exp(-tick / lag)
    loop = (kp + ki * tick * z / (z - 1)) * (tick / (inertia * (z - 1))) * ((1 - a) / (z - a)) / z
    magnitude = np.abs(loop)
    crossings = np.nonzero(np.diff(np.sign(magnitude - 1.0)))[0]
    assert crossings.size >= 1
    return float(min(np.degrees(2 * np.arcsin(min(1.0, abs(1 + loop[i]) / 2))) for i in crossings))


@pytest.mark.parametrize("name", ARMS)
def test_derived_gains_keep_the_sampled_loop_stable_with_margins(arms, name):
    drives = arm_drives(arms[name])
    rule = drives.rule
    assert rule is not None and drives.assumed and drives.n_axes == arms[name].n_joints
    s = drives.settings
    for i in range(drives.n_axes):
        kp, ki = s.velocity_kp_Nm_s_per_rad[i], s.velocity_ki_Nm_per_rad[i]
        j_min, j_max = rule.inertia_min_kg_m2[i], rule.inertia_max_kg_m2[i]
        for inertia in (j_min, j_max, 0.9 * j_min):
            assert spectral_radius(closed_loop_matrix(inertia, kp, ki, s.velocity_period_s, s.current_lag_s)) < 1
        # Gain margin >= 2: the loop gain doubled (L scales as K / J) still leaves every eigenvalue inside.
        for gain in (1.5, 2.0):
            assert spectral_radius(closed_loop_matrix(j_min, kp, ki, s.velocity_period_s, s.current_lag_s, gain)) < 1
        for inertia in (j_min, j_max):
            assert phase_margin_deg(inertia, kp, ki, s.velocity_period_s, s.current_lag_s) >= 45.0
        # The rule's own formulas (docs/drives.md R1, R2).
        assert kp == pytest.approx(rule.crossover_ratio[i] * j_min / s.velocity_period_s, rel=1e-12)
        assert ki == pytest.approx(min(20.0, kp / j_max / 5) * kp, rel=1e-12)
    assert np.all(rule.gain_margin_at_min >= 2) and np.all(rule.gain_margin_at_max >= 2)
    assert np.all(rule.phase_margin_deg_at_min >= 45) and np.all(rule.phase_margin_deg_at_max >= 45)
    assert np.all(rule.crossover_ratio == 0.15)  # no reduction was needed on the shipped arms
    tick = 0.0005 if name == "panda" else 0.0004  # the Panda's: a divisor of its 1 ms torque frames (sidecar)
    assert s.velocity_period_s == tick and s.current_lag_s == 0.0001


@pytest.mark.parametrize("name", ARMS)
def test_the_emulated_drives_settle_on_the_lightest_and_heaviest_joint(arms, name):
    # The emulator's own DriveBank (velocity mode, 0.1 rad/s commanded) on decoupled joints J q_dd = tau, 2 s.
    from pa10_tuning.emulator.drives import DriveBank
    from pa10_tuning.emulator.protocol import SERVO_ON

    drives = arm_drives(arms[name])
    n, tick = drives.n_axes, drives.settings.velocity_period_s
    for inertia in (drives.rule.inertia_min_kg_m2, drives.rule.inertia_max_kg_m2):
        bank = DriveBank(drives.settings, drives.scaling())
        bank.set_command(np.full(n, SERVO_ON), np.zeros(n, np.int64), np.full(n, 500, np.int64))  # 500 / 5000
        speed, peak = np.zeros(n), np.zeros(n)
        for _ in range(5000):
            speed = speed + tick / inertia * bank.step(speed, tick)
            peak = np.maximum(peak, speed)
        assert np.all(peak < 0.1 * 1.2) and np.allclose(speed, 0.1, rtol=0.05)


def test_phase_and_gain_margins_agree_with_the_hand_built_loop():
    # python-control's margins of velocity_loop against the dense frequency grid and the eigenvalues at gain GM.
    tick, lag, inertia, kp, ki = 0.0004, 0.0001, 0.05, 18.75, 375.0  # rho = 0.15, z = 20 rad/s
    margins = loop_margins(velocity_loop(inertia, kp, ki, tick, lag))
    assert margins.stable
    assert margins.phase_margin_deg == pytest.approx(phase_margin_deg(inertia, kp, ki, tick, lag), abs=0.05)
    below = spectral_radius(closed_loop_matrix(inertia, kp, ki, tick, lag, 0.99 * margins.gain_margin))
    above = spectral_radius(closed_loop_matrix(inertia, kp, ki, tick, lag, 1.01 * margins.gain_margin))
    assert below < 1 < above


@pytest.mark.parametrize("name", ARMS)
def test_derived_drives_take_the_urdf_limits_and_say_assumed(arms, name):
    robot = arms[name]
    drives = arm_drives(robot)
    assert drives.transport == "generic"
    np.testing.assert_array_equal(drives.torque_limit_Nm, robot.effort_limit_Nm)
    np.testing.assert_array_equal(drives.speed_limit_rad_s, robot.velocity_limit_rad_s)
    assert drives.settings.speed_limit_rad_s == tuple(robot.velocity_limit_rad_s.tolist())
    assert drives.provenance == {
        "velocity_kp": "assumed",
        "velocity_ki": "assumed",
        "tick": "sidecar" if name == "panda" else "assumed",
        "current_lag": "assumed",
        "torque_limit": "urdf",
        "speed_limit": "urdf",
        "transport": "sidecar",
    }
    scaling = drives.scaling()
    assert scaling.n_axes == robot.n_joints
    np.testing.assert_allclose(scaling.effort_limit_Nm, robot.effort_limit_Nm, rtol=1e-14)
    text = drives.describe()
    assert "assumed" in text and "docs/drives.md" in text and "\n" not in text
    document = json.loads(json.dumps(drives.as_dict()))
    assert document["velocity_kp_Nm_s_per_rad"] == list(drives.settings.velocity_kp_Nm_s_per_rad)
    assert document["rule"]["samples"] == 2000 and document["rule"]["seed"] == 0 and document["assumed"] is True
    assert not drives.torque_limit_Nm.flags.writeable and not drives.rule.inertia_min_kg_m2.flags.writeable


def test_inertia_range_matches_an_independent_crba_sweep(arms):
    # J_min, J_max are the extremes of diag M(q) over the same seeded draw (numpy's generator, pinocchio's CRBA).
    import pinocchio as pin

    robot = arms["panda"]
    rule = arm_drives(robot, samples=300, seed=4).rule
    assert rule is not None
    rng = np.random.default_rng(4)
    q = rng.uniform(robot.lower_limit_rad, robot.upper_limit_rad, size=(300, robot.n_joints))
    data = robot.model.createData()
    diagonal = np.array([np.diag(pin.crba(robot.model, data, qk)).copy() for qk in q])
    np.testing.assert_allclose(rule.inertia_min_kg_m2, diagonal.min(axis=0), rtol=1e-12)
    np.testing.assert_allclose(rule.inertia_max_kg_m2, diagonal.max(axis=0), rtol=1e-12)


def test_the_rule_reduces_rho_when_the_margins_are_missed(arms):
    # A 2 ms current lag (5 ticks) costs phase at the 0.15 crossover: rho comes down by factors 0.8 until it holds.
    robot = arms["ur5"]
    rule = derive_drive_rule(robot, current_lag_s=0.002, samples=200)
    assert np.all(rule.crossover_ratio < 0.15)
    steps = np.log(rule.crossover_ratio / 0.15) / np.log(0.8)
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    assert np.all(rule.phase_margin_deg_at_min >= 45) and np.all(rule.gain_margin_at_min >= 2)


def test_the_rule_gives_up_below_its_floor_with_one_line(arms):
    with pytest.raises(RobotModelError) as caught:
        arm_drives(with_drives(arms["ur5"], current_lag_s=1.0), samples=50)
    message = str(caught.value)
    assert "\n" not in message and "drives of joint shoulder_pan_joint" in message
    assert "expected gain margin >= 2 and phase margin >= 45 deg" in message


def test_results_are_cached_per_model(arms):
    robot = arms["xarm7"]
    assert arm_drives(robot) is arm_drives(load_robot("xarm7"))  # same files, same hash: computed once
    assert arm_drives(robot, seed=1) is not arm_drives(robot)
    # the drives are hardware: a copy of the arm with other inertias (a campaign's or the certificate's perturbed
    # arm: the files' hash kept) has the nominal arm's drives, not drives derived from its own inertias
    heavier = robot.model.copy()
    heavier.armature = np.full(robot.n_joints, 0.01)
    assert arm_drives(dataclasses.replace(robot, model=heavier)) is arm_drives(robot)


# --- Sidecar overrides --------------------------------------------------------------------------------------------


def test_sidecar_values_are_taken_and_marked_sidecar(arms):
    robot = arms["ur5"]
    kp, ki = [50.0, 60.0, 70.0, 8.0, 9.0, 1.0], [500.0, 600.0, 700.0, 80.0, 90.0, 10.0]
    torque, speed = [100.0, 100.0, 100.0, 20.0, 20.0, 20.0], [2.0, 2.0, 2.0, 3.0, 3.0, 3.0]
    drives = arm_drives(
        with_drives(
            robot,
            transport="generic",
            velocity_loop_period_s=0.001,  # the alias of tick_s
            current_lag_s=None,
            velocity_kp_Nm_s_per_rad=kp,
            velocity_ki_Nm_per_rad=ki,
            torque_limit_Nm=torque,
            speed_limit_rad_s=speed,
        )
    )
    assert drives.settings == DriveSettings(
        velocity_period_s=0.001,
        velocity_kp_Nm_s_per_rad=tuple(kp),
        velocity_ki_Nm_per_rad=tuple(ki),
        current_lag_s=None,
        speed_limit_rad_s=tuple(speed),
    )
    np.testing.assert_array_equal(drives.torque_limit_Nm, torque)
    np.testing.assert_array_equal(drives.speed_limit_rad_s, speed)
    assert set(drives.provenance.values()) == {"sidecar"} and set(drives.provenance) == set(PROVENANCE_FIELDS)
    assert drives.rule is None and not drives.assumed
    assert "the sidecar's" in drives.describe()


def test_sidecar_tick_and_lag_feed_the_rule(arms):
    drives = arm_drives(with_drives(arms["ur5"], tick_s=0.0002, current_loop_time_constant_s=0.00005), samples=200)
    assert drives.settings.velocity_period_s == 0.0002 and drives.settings.current_lag_s == 0.00005
    assert drives.provenance["tick"] == drives.provenance["current_lag"] == "sidecar"
    assert drives.rule is not None and drives.rule.tick_s == 0.0002
    np.testing.assert_allclose(
        drives.settings.velocity_kp_Nm_s_per_rad, drives.rule.crossover_ratio * drives.rule.inertia_min_kg_m2 / 0.0002
    )


def test_a_sidecar_file_with_a_drives_block_loads(tmp_path):
    sidecar = tmp_path / "robot.yaml"
    sidecar.write_text(
        "schema_version: 1\nname: my_ur5\nurdf: example-robot-data:robots/ur_description/urdf/ur5_robot.urdf\n"
        "tip_frame: tool0\ndrives:\n  transport: generic\n  torque_limit_Nm: [10, 10, 10, 5, 5, 5]\n",
        encoding="utf-8",
    )
    drives = arm_drives(load_robot(sidecar), samples=100)
    np.testing.assert_array_equal(drives.torque_limit_Nm, [10, 10, 10, 5, 5, 5])
    assert drives.provenance["torque_limit"] == "sidecar" and drives.provenance["speed_limit"] == "urdf"
    (tmp_path / "robot.yaml").write_text(sidecar.read_text().replace("[10, 10, 10, 5, 5, 5]", "[10, 10]"))
    with pytest.raises(RobotModelError) as caught:
        arm_drives(load_robot(sidecar), samples=100)
    assert str(caught.value) == (
        f"{sidecar.resolve()}: drives.torque_limit_Nm = [10, 10]: "
        "expected a list of 6 positive finite numbers, one per joint"
    )


# --- Bad values: one line naming the field, the value and what is valid ------------------------------------------

BAD = [
    (
        {"velocity_kp_Nm_s_per_rad": [1.0] * 5, "velocity_ki_Nm_per_rad": [1.0] * 6},
        r"drives\.velocity_kp_Nm_s_per_rad = \[1\.0, 1\.0, 1\.0, 1\.0, 1\.0\]: "
        r"expected a list of 6 non-negative finite numbers, one per joint$",
    ),
    (
        {"velocity_kp_Nm_s_per_rad": [1.0] * 6, "velocity_ki_Nm_per_rad": [1.0, -2.0, 1.0, 1.0, 1.0, 1.0]},
        r"drives\.velocity_ki_Nm_per_rad = \[1\.0, -2\.0, 1\.0, 1\.0, 1\.0, 1\.0\]: "
        r"expected a list of 6 non-negative finite numbers, one per joint$",
    ),
    (
        {"velocity_kp_Nm_s_per_rad": [1.0] * 6},
        r"drives\.velocity_ki_Nm_per_rad = None: expected a list of 6 gains given with velocity_kp_Nm_s_per_rad "
        r"\(or neither, to derive both\)$",
    ),
    ({"transport": "ethercat"}, r"drives\.transport = 'ethercat': expected one of arcnet-pa10, generic$"),
    (
        {"transport": "arcnet-pa10"},
        r"drives\.transport = 'arcnet-pa10': expected generic \(arcnet-pa10 carries exactly 7 axes; this arm has 6\)$",
    ),
    ({"tick_s": -0.001}, r"drives\.tick_s = -0\.001: expected a positive time \[s\]$"),
    ({"current_lag_s": "fast"}, r"drives\.current_lag_s = 'fast': expected a positive time \[s\] or null \(none\)$"),
    (
        {"tick_s": 0.0004, "velocity_loop_period_s": 0.0004},
        r"drives\.velocity_loop_period_s = 0\.0004: expected absent, since tick_s is given \(one of the two\)$",
    ),
    (
        {"torque_limit_Nm": [150, 150, 150, 28, 28, 0]},
        r"drives\.torque_limit_Nm = \[150, 150, 150, 28, 28, 0\]: "
        r"expected a list of 6 positive finite numbers, one per joint$",
    ),
    (
        {"speed_limit_rad_s": "fast"},
        r"drives\.speed_limit_rad_s = 'fast': expected a list of 6 positive finite numbers, one per joint$",
    ),
    (
        {"gains": 1},
        r"drives\.gains = 1: expected a known key of drives \(transport, tick_s, .*watchdog_public_doc_s, "
        r"torque_mode_period_s\)$",
    ),
]


@pytest.mark.parametrize(("block", "message"), BAD)
def test_bad_values_give_one_line_naming_field_value_and_valid(arms, block, message):
    robot = with_drives(arms["ur5"], **block)
    with pytest.raises(RobotModelError, match=message) as caught:
        arm_drives(robot, samples=20)
    text = str(caught.value)
    assert "\n" not in text and text.startswith(f"{robot.sidecar_path}: drives.")


def test_arm_drives_validates_itself():
    settings = DriveSettings()
    with pytest.raises(RobotModelError, match=r"^drives\.transport = 'can': expected one of arcnet-pa10, generic$"):
        ArmDrives(settings, np.ones(7), np.ones(7), "can", dict.fromkeys(PROVENANCE_FIELDS, "assumed"))
    with pytest.raises(RobotModelError, match=r"^drives\.torque_limit_Nm = \[1\.0, 1\.0\]: expected 7 positive"):
        ArmDrives(settings, np.ones(2), np.ones(7), "generic", dict.fromkeys(PROVENANCE_FIELDS, "assumed"))
    with pytest.raises(RobotModelError, match=r"^drives\.provenance = .*: expected a value among"):
        ArmDrives(settings, np.ones(7), np.ones(7), "generic", {"tick": "guess"})
    assert TRANSPORTS == ("arcnet-pa10", "generic")


# --- The torque-mode frame period ----------------------------------------------------------------------------------


def test_the_torque_mode_period_is_the_sidecars_and_a_whole_number_of_ticks(arms):
    assert arm_drives(arms["ur5"]).torque_mode_period_s == pytest.approx(0.002)  # the shipped sidecar's
    assert arm_drives(load_robot("pa10_7ce")).torque_mode_period_s is None  # the RMRC's: the chapter's 10 ms
    assert "torque frame every 2 ms" in arm_drives(arms["ur5"]).describe()
    with pytest.raises(RobotModelError, match=r"^drives\.torque_mode_period_s = 0\.0021: expected a whole number of "
                                              r"the drives' 0\.0004 s ticks$"):  # fmt: skip
        arm_drives(with_drives(arms["ur5"], transport="generic", torque_mode_period_s=0.0021))
