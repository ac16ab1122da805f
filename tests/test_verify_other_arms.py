"""``verify`` (the frozen-configuration certificate, docs/theory.md §15) on arms other than the PA10: the UR5
(n = m = 6, no null space), the Franka Panda and the xArm7 (n = 7, redundant).

The frozen loop is checked against an independent linearisation built here from Pinocchio directly (M(q) by the
CRBA, ∂g/∂q and J by central differences of the gravity and of the pose, the drives' PI and current-loop lag stepped
tick by tick on a ZOH discretisation of python-control), the verdicts against gain sets chosen from the arms'
inertias, and the UR5's certificate against its lack of a null space.
"""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from pa10_tuning.bounds import ConfigurationDomain
from pa10_tuning.certificates import linear
from pa10_tuning.certificates.per_axis import MarginRequirement, pi_ratio_interval
from pa10_tuning.emulator import DriveSettings
from pa10_tuning.errors import InputError
from pa10_tuning.gains import GainSet
from pa10_tuning.model import ArmModel
from pa10_tuning.robot import Robot, load_robot
from pa10_tuning.task import SecondaryTask, Task

#: Few configurations: the machinery, not the arm's whole domain.
QUICK = {"configurations": 30, "task_configurations": 10}
#: The start configurations of the tasks [rad]: inside each arm's D_q, away from its singularities (σmin(J) ≥ 0.1).
START = {
    "ur5": np.array([0.3, -1.2, 1.6, -1.9, -1.5, 0.4]),
    "panda": np.array([0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.8]),
    "xarm7": np.array([0.0, 0.3, 0.0, 1.0, 0.0, 0.7, 0.0]),
}


@pytest.fixture(scope="module", params=["ur5", "panda"])
def arm(request) -> Robot:
    return load_robot(request.param)


def inertia_range(robot: Robot, count: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """The smallest effective inertia 1/(M⁻¹)_jj (the inertia joint j meets with the other joints free, which the
    coupling makes much smaller than M_jj: 0.038 against 0.35 kg m² on the Panda's joint 1) and the largest M_jj
    [kg m²] over ``count`` configurations of the arm's D_q, (n,) each."""
    domain = ConfigurationDomain.for_robot(robot)
    q = linear.domain_configurations(robot, domain, count, seed=1)
    model = ArmModel(robot)
    masses = [model.mass_matrix(x) for x in q]
    effective = np.array([1.0 / np.diag(np.linalg.inv(m)) for m in masses])
    return effective.min(axis=0), np.array([np.diag(m) for m in masses]).max(axis=0)


def hand_drives(robot: Robot) -> DriveSettings:
    """Drives for an arm without known ones, after the PA10 emulator's rule of thumb (its DriveSettings docstring):
    the velocity PI crossing over at 40 rad/s at the joint's largest inertia (K_p = 40 max M_jj), capped where
    K_p T / J reaches 0.4 at the smallest effective inertia (the PI at the 400 µs tick meets its delay near 1), its
    zero at 5 rad/s (K_i = 5 K_p), the 400 µs tick and 100 µs current lag. On the Panda the emulator's own zero at
    20 rad/s leaves a velocity-command gain margin of 1.94 at one of 40 configurations; 5 rad/s gives 4.6."""
    smallest, largest = inertia_range(robot)
    kp = tuple(float(k) for k in np.minimum(40.0 * largest, 0.4 * smallest / 0.0004))
    return DriveSettings(velocity_kp_Nm_s_per_rad=kp, velocity_ki_Nm_per_rad=tuple(5.0 * k for k in kp))


def line_task(robot: Robot, secondary: bool = True) -> Task:
    """A 10 cm cycloid along the base y axis in 4 s from the arm's start configuration, with the joint-centring
    secondary task of Eq. (55) over the joint ranges of its robot file (or without it)."""
    ranges = np.minimum(robot.upper_limit_rad - robot.lower_limit_rad, 2 * math.pi)
    centring = SecondaryTask(ranges, 0.5 * (robot.upper_limit_rad + robot.lower_limit_rad)) if secondary else None
    return Task("short_line", robot.name, 4.0, START[robot.name], {"y": 0.1}, 0.01, centring)


def case_b(robot: Robot, K: float = 8.0, null_space_gain: float = 0.7) -> GainSet:
    """A velocity-mode set: K = ``K`` I [1/s] at a 10 ms RMRC, the drives' own PI."""
    m = robot.task_dim
    return GainSet("case_b", np.eye(m) * K, None, None, "drives", 0.0004, 0.01, null_space_gain)


def case_a(robot: Robot, stiffer: float = 1.0, K: float = 1.0, architecture: str = "pi") -> GainSet:
    """A torque-mode PI per joint at 10 ms (the chapter's law, ``pi``), its zero at 2 rad/s (K_i = 2 K_p), K = ``K``
    I [1/s], no secondary task gain (``architecture``: ``pi+gravity`` adds the nominal gravity): K_p (times
    ``stiffer``) the geometric middle of what the per-axis check allows over the joint's inertia range,
    √(lo max M_jj · hi min J_eff) with [lo, hi] the K_p/M interval of
    :func:`~pa10_tuning.certificates.per_axis.pi_ratio_interval` (gain margin 2.4, phase 40°)."""
    smallest, largest = inertia_range(robot)
    low, high = pi_ratio_interval(2.0, 0.01, 1, MarginRequirement(2.4, 40.0))
    Kp = stiffer * np.sqrt(low * largest * high * smallest)
    return GainSet("case_a", np.eye(robot.task_dim) * K, Kp, 2.0 * Kp, "controller", 0.01, 0.01, 0.0,
                   architecture=architecture)  # fmt: skip


def options(robot: Robot, case: str, **extra) -> linear.VerifyOptions:
    return linear.VerifyOptions(case=case, drive_settings=hand_drives(robot), **{**QUICK, **extra})


# --- the independent linearisation ---------------------------------------------------------------------------------


def _pose(robot: Robot, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """[p; ZYX Euler angles α, β, γ] of the tip frame, from Pinocchio's placement and scipy's Euler angles."""
    pin.framesForwardKinematics(robot.model, data, q)
    placement = data.oMf[robot.model.getFrameId(robot.tip_frame)]
    return np.concatenate([placement.translation, Rotation.from_matrix(placement.rotation).as_euler("ZYX")])


def _central(f, q: np.ndarray, h: float = 1e-6, angles: slice | None = None) -> np.ndarray:
    """∂f/∂q by central differences; the rows ``angles`` are angles, their differences wrapped onto (−π, π]."""
    columns = []
    for i in range(q.size):
        step = np.zeros(q.size)
        step[i] = h
        difference = f(q + step) - f(q - step)
        if angles is not None:
            difference[angles] = (difference[angles] + math.pi) % (2 * math.pi) - math.pi
        columns.append(difference / (2 * h))
    return np.array(columns).T


def independent_loop(robot: Robot, gains: GainSet, task: Task, q: np.ndarray, drives: DriveSettings, case: str):
    """The frozen loop per RMRC period at ``q``, built without the certificate's code: M by the CRBA, G = ∂g/∂q and
    J by central differences, J† by numpy, the plant discretised with a ZOH by python-control at the drive tick, the
    drives (case B) or the PI (case A) and the current-loop lag stepped tick by tick (the map is linear: its matrix
    is its action on the unit vectors). No friction (the arms have none)."""
    n = robot.n_joints
    data = robot.model.createData()
    M = pin.crba(robot.model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    G = _central(lambda x: pin.computeGeneralizedGravity(robot.model, data, x).copy(), q)
    J = _central(lambda x: _pose(robot, data, x), q, angles=slice(3, 6))
    J_pinv = np.linalg.pinv(J)
    L = -J_pinv @ gains.K @ J  # Eq. (13) at x_d = h(q*), ẋ_d = 0
    if task.secondary is not None and gains.null_space_gain > 0:
        L += gains.null_space_gain * (np.eye(n) - J_pinv @ J) @ np.diag(-2.0 / task.secondary.joint_range_rad**2)
    dt = drives.velocity_period_s
    continuous = control.ss(np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, G), np.zeros((n, n))]]),
                            np.vstack([np.zeros((n, n)), np.linalg.inv(M)]), np.eye(2 * n), 0)  # fmt: skip
    tick = continuous.sample(dt, method="zoh")
    Phi, Gamma = np.asarray(tick.A), np.asarray(tick.B)
    a = 1.0 - math.exp(-dt / drives.current_lag_s)

    if case == "B":  # z = [q, q̇, I, τ, u]
        kp, ki = np.array(drives.velocity_kp_Nm_s_per_rad), np.array(drives.velocity_ki_Nm_per_rad)
        ticks = round(gains.controller_period_s / dt)

        def step(z: np.ndarray) -> np.ndarray:
            p, integral, torque, u = z[: 2 * n], z[2 * n : 3 * n], z[3 * n : 4 * n], z[4 * n :]
            command = L @ p[:n]  # computed from this frame's δq, applied over the next one
            for _ in range(ticks):
                error = u - p[n:]
                integral = integral + ki * dt * error
                torque = (1 - a) * torque + a * (kp * error + integral)
                p = Phi @ p + Gamma @ torque
            return np.concatenate([p, integral, torque, command])

        size = 5 * n
    else:  # z = [q, q̇, τ, r, ξ], the PI at the RMRC period
        Kp, Ki = gains.joint_gains(n)
        T = gains.inner_period_s
        ticks = round(T / dt)

        def step(z: np.ndarray) -> np.ndarray:
            p, torque, reference, xi = z[: 2 * n], z[2 * n : 3 * n], z[3 * n : 4 * n], z[4 * n :]
            speed_error = L @ p[:n] - p[n:]
            new_reference, new_xi = Kp * speed_error + Ki * xi, xi + T * speed_error
            for _ in range(ticks):
                torque = (1 - a) * torque + a * reference
                p = Phi @ p + Gamma @ torque
            return np.concatenate([p, torque, new_reference, new_xi])

        size = 5 * n
    return np.array([step(e) for e in np.eye(size)]).T


def assert_same_eigenvalues(got: np.ndarray, expected: np.ndarray) -> None:
    """Every eigenvalue of ``got`` has one of ``expected`` within 1e-5 (relative above |λ| = 0.05, absolute below:
    the drives' fast modes are near-repeated, as tests/test_linear_certificate.py explains), and the spectral radii
    agree to 1e-6."""
    assert got.shape == expected.shape
    for value in got:
        nearest = expected[np.argmin(np.abs(expected - value))]
        assert abs(nearest - value) <= 1e-5 * max(abs(value), 0.05), (value, nearest)
    assert max(abs(got)) == pytest.approx(max(abs(expected)), rel=1e-6)


# --- the tests -----------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("case", ["A", "B"])
def test_frozen_loop_eigenvalues_match_an_independent_linearisation(arm, case):
    # At two configurations of the certificate (a domain sample and the start of the path): the certificate's own
    # spectral radius there and the frozen loop's eigenvalues against the linearisation built here.
    gains = case_a(arm) if case == "A" else case_b(arm)
    task = line_task(arm)
    opts = options(arm, case, lyapunov=False, predict=False, configurations=4, task_configurations=3)
    certificate = linear.verify(arm, gains, task, ConfigurationDomain.for_robot(arm), opts)
    for index in (1, len(certificate.configurations.domain)):
        q = certificate.configurations.all[index]
        expected = np.linalg.eigvals(independent_loop(arm, gains, task, q, opts.drive_settings, case))
        got = np.linalg.eigvals(linear.frozen_loop(arm, gains, task, q, opts).A)
        assert_same_eigenvalues(got, expected)
        assert certificate.radii[index] == pytest.approx(max(abs(expected)), rel=1e-6)


def test_plausible_velocity_mode_gains_are_certified_at_40_configurations(arm):
    # K = 8/s at 10 ms: K T = 0.08, far below the RMRC loop's limit; the drives' margins by construction.
    certificate = linear.verify(arm, case_b(arm), line_task(arm), ConfigurationDomain.for_robot(arm),
                                options(arm, "B", configurations=30, task_configurations=10))  # fmt: skip
    assert certificate.configurations.count == 40
    assert certificate.radii.shape == (40,)
    for margins in certificate.breaking_points.values():
        assert margins.gain_margin.shape == (40, arm.n_joints)
    assert certificate.certified, certificate.reasons
    assert certificate.statement.startswith("CERTIFIED")
    assert certificate.margins["gain_margin_min"] > 4 and certificate.margins["phase_margin_deg_min"] > 45
    document = certificate.to_json()
    assert {c["check"]: c["configurations"] for c in document["checked"]}["spectral radius"] == 40
    assert f"{arm.name} arm" in document["checked"][2]["note"] or arm.name in " ".join(document["does_not_cover"])


def test_the_chapters_torque_mode_pi_is_not_certified_on_the_ur5_and_panda_and_the_certificate_says_why(arm):
    # No set of this kind could be certified (K 1–3/s, K_p from the per-axis interval or capped at 15–30 J_eff/T,
    # zeros at 1–3 rad/s, with and without gravity compensation: tried while writing this test). The per-axis check
    # passes these gains (their inertia ratios, 9.5 on the UR5's joint 1, fit its interval, hi/lo = 35), but the
    # coupling it ignores does not: on the UR5 the joint-torque loop of joint 3 (coupled to joint 2 through M(q))
    # keeps a gain margin below 2 while every frozen loop is stable; on the Panda the effective inertia of joints 1
    # and 3 falls to 0.034–0.038 kg m² where they line up (82 and 44 times below their largest M_jj), which caps
    # their K_p under what K needs, and the frozen loops are unstable. What the certificate states is exactly this.
    domain, task = ConfigurationDomain.for_robot(arm), line_task(arm)
    opts = options(arm, "A", configurations=30, task_configurations=10, predict=False)
    chapters = linear.verify(arm, case_a(arm), task, domain, opts)  # the chapter's PI: gravity on its integral
    assert not chapters.certified and chapters.statement.startswith("NOT CERTIFIED")
    assert not chapters.stable and chapters.reasons[0].startswith("unstable at")
    compensated = linear.verify(arm, case_a(arm, architecture="pi+gravity"), task, domain, opts)
    assert not compensated.certified and compensated.statement.startswith("NOT CERTIFIED")
    if arm.name == "ur5":
        assert compensated.stable
        reason = compensated.reasons[0]
        assert "gain margin" in reason and "joint torque breaking point (joint 3" in reason
        assert "Not certified is not unstable: every sampled frozen loop is stable." in compensated.statement
    else:
        assert not compensated.stable and compensated.reasons[0].startswith("unstable at")


@pytest.mark.parametrize("case", ["A", "B"])
def test_clearly_unstable_gains_are_not_certified(arm, case):
    # Case B: K T = 2.5 with one frame of delay (the RMRC loop k T/((z − 1) z) is unstable above K T = 1); case A:
    # a PI 30 times stiffer than the per-axis interval's middle, K_p T / J_eff far above its limit at the 10 ms period.
    # The verdict is "not certified", the reason names the frozen loops unstable where they are.
    gains = case_a(arm, stiffer=30.0) if case == "A" else case_b(arm, K=250.0)
    certificate = linear.verify(arm, gains, line_task(arm), ConfigurationDomain.for_robot(arm),
                                options(arm, case, configurations=6, task_configurations=4))  # fmt: skip
    assert not certificate.certified
    assert certificate.spectral_radius["max"] > 1.0
    assert certificate.statement.startswith("NOT CERTIFIED")
    assert "unstable at" in certificate.reasons[0]


def test_ur5_has_no_null_space_term_nor_self_motion_wording():
    ur5 = load_robot("ur5")
    assert (ur5.n_joints, ur5.task_dim) == (6, 6)
    domain = ConfigurationDomain.for_robot(ur5)
    task = line_task(ur5)
    opts = options(ur5, "B", configurations=10, task_configurations=6)
    with_secondary = linear.verify(ur5, case_b(ur5, null_space_gain=0.7), task, domain, opts)
    configurations = with_secondary.configurations
    without = linear.verify(ur5, case_b(ur5, null_space_gain=0.0), line_task(ur5, secondary=False), domain, opts,
                            configurations=configurations)  # fmt: skip
    # the null-space term is exactly zero, so the loops, hence every number, are the same
    np.testing.assert_array_equal(with_secondary.radii, without.radii)
    for name, margins in with_secondary.breaking_points.items():
        np.testing.assert_array_equal(margins.gain_margin, without.breaking_points[name].gain_margin)
    assert with_secondary.certified == without.certified
    q = configurations.all[0]
    plant = linear.build_plants(ur5, q[None], linear.PlantKey.of(opts, case_b(ur5), task, robot=ur5))[0]
    assert plant.null_space_dimension == 0 and not plant.null_space_direction.any()
    assert not linear.frozen_loop(ur5, case_b(ur5), task, q, opts).null_space_gain_part.any()
    text = linear.format_linear_certificate(with_secondary)
    assert with_secondary.slowest_mode["kind"] == "task"
    assert with_secondary.slowest_mode["null_space_dimension"] == 0
    assert "self-motion mode, no secondary-task term" in text and "no null space (n = m = 6)" in text
    assert "self-motion," not in text and "task; no null space" in text


@pytest.mark.parametrize("arm", ["panda"], indirect=True)  # the redundant one of the two (the UR5 has n = m)
def test_a_redundant_arm_keeps_its_null_space(arm):
    assert arm.n_joints > arm.task_dim
    task = line_task(arm)
    opts = options(arm, "B")
    q = START[arm.name]
    loop = linear.frozen_loop(arm, case_b(arm), task, q, opts)
    assert loop.plant.null_space_dimension == 1 and np.abs(loop.null_space_gain_part).max() > 0
    assert "no null space" not in linear.format_linear_certificate(
        linear.verify(arm, case_b(arm), task, ConfigurationDomain.for_robot(arm),
                      options(arm, "B", configurations=4, task_configurations=3, lyapunov=False))
    )  # fmt: skip


def test_the_plants_use_the_arms_drives_and_are_keyed_by_them(arm):
    task = line_task(arm)
    own = options(arm, "B")
    softer = dataclasses.replace(own, drive_settings=dataclasses.replace(
        own.drive_settings, velocity_kp_Nm_s_per_rad=tuple(0.5 * k for k in own.drive_settings.velocity_kp_Nm_s_per_rad)
    ))  # fmt: skip
    key, other = (linear.PlantKey.of(o, case_b(arm), task, robot=arm) for o in (own, softer))
    assert key.drive == own.drive_settings and key != other
    cache = linear.PlantCache()
    q = START[arm.name][None]
    assert cache.plants(arm, q, key)[0] is not cache.plants(arm, q, other)[0] and len(cache) == 2
    # a PA10 drive set (seven gains) on a 6-axis arm is refused in velocity mode, and no drives at all on it
    if arm.n_joints != 7:
        with pytest.raises(InputError, match="6 gains, one per joint of ur5"):
            linear.PlantKey.of(linear.VerifyOptions(drive_settings=DriveSettings()), case_b(arm), task, robot=arm)


def test_an_arm_with_other_than_seven_axes_needs_its_drives():
    ur5 = load_robot("ur5")
    try:
        import pa10_tuning.drive_model  # noqa: F401
    except ModuleNotFoundError:
        with pytest.raises(InputError) as error:
            linear.VerifyOptions().drives_for(ur5)
        assert str(error.value) == (
            "drive_settings = None: expected the drives of the 6-axis arm ur5 (VerifyOptions.drive_settings): the "
            "emulator's defaults are the PA10's 7 drives"
        )
    else:
        assert len(linear.VerifyOptions().drives_for(ur5).velocity_kp_Nm_s_per_rad) == 6


def test_verify_arms_on_the_four_arms_of_a_run(arm):
    # The nominal arm, masses and inertias ×0.8 and ×1.2, a 2 kg payload at the flange (tracking.every_arm, as
    # `pa10-tune verify --arms all` and the run make them), the same configurations on each.
    from pa10_tuning.tracking import every_arm

    arms = every_arm(arm)
    assert len(arms) == 4
    verdicts = linear.verify_arms(arms, case_b(arm), line_task(arm), ConfigurationDomain.for_robot(arm),
                                  options(arm, "B", configurations=12, task_configurations=6))  # fmt: skip
    assert list(verdicts.certificates) == list(arms)
    counts = {c.configurations.count for c in verdicts.certificates.values()}
    assert counts == {18}
    for name, certificate in verdicts.certificates.items():
        assert certificate.arm == name and certificate.radii.max() < 1.0, (name, certificate.reasons)
    assert verdicts.to_json()["arms"].keys() == arms.keys()


def test_xarm7_verifies():
    xarm = load_robot("xarm7")
    opts = options(xarm, "B", configurations=6, task_configurations=4, lyapunov=False)
    certificate = linear.verify(xarm, case_b(xarm), line_task(xarm), ConfigurationDomain.for_robot(xarm), opts)
    assert certificate.configurations.count == 10 and certificate.radii.max() < 1.0
