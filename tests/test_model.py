"""The model layer against closed forms and finite differences (issue: foundation, §3)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pa10_tuning.model import ArmModel, euler_rate_matrix, euler_rate_matrix_inverse

D1, D3, D5, D7 = 0.317, 0.450, 0.480, 0.070  # chapter §4.2


def chapter_position(q: np.ndarray, d3: float = D3, d5: float = D5, d7: float = D7) -> np.ndarray:
    """The chapter's closed-form x, y, z (§4.2), plus the base height d1 it leaves out.

    The extracted text merged the d7 bracket of x and y into the d5 term; the three expressions are
    restored to the shape the printed z keeps.
    """
    c1, c2, c3, c4, c5, c6, _ = np.cos(q)
    s1, s2, s3, s4, s5, s6, _ = np.sin(q)
    ax = (c1 * c2 * c3 - s1 * s3) * c4 - c1 * s2 * s4
    bx = c1 * c2 * s3 + s1 * c3
    wx = -(c1 * c2 * c3 - s1 * s3) * s4 - c1 * s2 * c4
    ay = (s1 * c2 * c3 + c1 * s3) * c4 - s1 * s2 * s4
    by = s1 * c2 * s3 - c1 * c3
    wy = -(s1 * c2 * c3 + c1 * s3) * s4 - s1 * s2 * c4
    az = s2 * c3 * c4 + c2 * s4
    bz = s2 * s3
    wz = -s2 * c3 * s4 + c2 * c4
    x = (-(ax * c5 - bx * s5) * s6 + wx * c6) * d7 + wx * d5 - c1 * s2 * d3
    y = (-(ay * c5 - by * s5) * s6 + wy * c6) * d7 + wy * d5 - s1 * s2 * d3
    z = (-(az * c5 - bz * s5) * s6 + wz * c6) * d7 + wz * d5 + c2 * d3 + D1
    return np.array([x, y, z])


def dh_rotation(q: np.ndarray) -> np.ndarray:
    """Rotation of standard-DH frame 7 from the table of docs/model.md §1.1 (independent of the URDF)."""
    twists = [np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2, 0.0]
    rotation = np.eye(3)
    for theta, alpha in zip(q, twists, strict=True):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
        rotation = rotation @ np.array([[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [0, sa, ca]])
    return rotation


def random_configurations(robot, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return robot.lower_limit_rad + (robot.upper_limit_rad - robot.lower_limit_rad) * rng.random((count, robot.n_joints))


def test_position_matches_chapter_closed_form(pa10, pa10_arm):
    for q in random_configurations(pa10, 50, seed=1):
        np.testing.assert_allclose(pa10_arm.full_pose(q)[:3], chapter_position(q), atol=1e-12)


def test_chapter_fk_term_with_d5_d7_zero(pa10):
    # docs/model.md §5: at q = (0.3, 0.7, 0, ...) with d5 = d7 = 0, x = -0.27695 m.
    model = pin.Model(pa10.model)
    model.jointPlacements[5].translation = np.zeros(3)
    model.jointPlacements[7].translation = np.zeros(3)
    data = model.createData()
    q = np.array([0.3, 0.7, 0, 0, 0, 0, 0])
    pin.framesForwardKinematics(model, data, q)
    x = data.oMf[model.getFrameId("flange")].translation[0]
    assert x == pytest.approx(-0.27695, abs=5e-6)
    assert chapter_position(q, d5=0.0, d7=0.0)[0] == pytest.approx(x, abs=1e-12)


def test_orientation_matches_dh_table_and_zyx_angles(pa10, pa10_arm):
    for q in random_configurations(pa10, 30, seed=2):
        _, rotation = pa10_arm.tip_placement(q)
        np.testing.assert_allclose(rotation, dh_rotation(q), atol=1e-12)
        alpha, beta, gamma = pa10_arm.full_pose(q)[3:]
        rebuilt = pin.rpy.rpyToMatrix(gamma, beta, alpha)  # = Rz(alpha) Ry(beta) Rx(gamma)
        np.testing.assert_allclose(rebuilt, rotation, atol=1e-12)
        assert -np.pi / 2 <= beta <= np.pi / 2


def test_euler_rate_matrix_inverse_and_determinant():
    rng = np.random.default_rng(3)
    phi = rng.uniform(-1.4, 1.4, (200, 3))
    t, t_inv = euler_rate_matrix(phi), euler_rate_matrix_inverse(phi)
    np.testing.assert_allclose(t @ t_inv, np.broadcast_to(np.eye(3), t.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(t), -np.cos(phi[:, 1]), atol=1e-12)  # docs/theory.md E14


def test_euler_rate_matrix_maps_angle_rates_to_angular_velocity():
    # omega from R(phi(t)) by finite differences equals T(phi) phi_dot (chapter §4.2).
    phi, rate, h = np.array([0.4, -0.3, 1.1]), np.array([0.2, -0.5, 0.7]), 1e-6
    rotation = lambda p: pin.rpy.rpyToMatrix(p[2], p[1], p[0])  # noqa: E731
    derivative = (rotation(phi + h * rate) - rotation(phi - h * rate)) / (2 * h)
    omega = pin.unSkew(derivative @ rotation(phi).T)
    np.testing.assert_allclose(euler_rate_matrix(phi) @ rate, omega, atol=1e-8)


def _pose_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    difference = a - b
    difference[3:] = (difference[3:] + np.pi) % (2 * np.pi) - np.pi
    return difference


def test_analytic_jacobian_matches_finite_differences_of_pose(pa10, pa10_arm):
    h = 1e-6
    checked = 0
    for q in random_configurations(pa10, 40, seed=4):
        if abs(np.cos(pa10_arm.full_pose(q)[4])) < 0.2:
            continue
        numeric = np.column_stack(
            [
                _pose_difference(pa10_arm.full_pose(q + h * e), pa10_arm.full_pose(q - h * e)) / (2 * h)
                for e in np.eye(7)
            ]
        )
        np.testing.assert_allclose(pa10_arm.analytic_jacobian(q), numeric, atol=1e-7, rtol=1e-6)
        checked += 1
    assert checked >= 30


def test_analytic_jacobian_partials_match_finite_differences(pa10, pa10_arm):
    h = 1e-6
    for q in random_configurations(pa10, 10, seed=5):
        if abs(np.cos(pa10_arm.full_pose(q)[4])) < 0.2:
            continue
        partials = pa10_arm.analytic_jacobian_partials(q)
        for k, e in enumerate(np.eye(7)):
            numeric = (pa10_arm.analytic_jacobian(q + h * e) - pa10_arm.analytic_jacobian(q - h * e)) / (2 * h)
            np.testing.assert_allclose(partials[k], numeric, atol=1e-6, rtol=1e-6)


def test_mdot_minus_2c_is_skew_for_christoffel_c(pa10, pa10_arm):
    # Property 1, chapter Eq. (9), with Ṁ from central differences along q̇.
    rng = np.random.default_rng(6)
    h = 1e-6
    for q in random_configurations(pa10, 20, seed=6):
        qdot = rng.normal(size=7)
        mdot = (pa10_arm.mass_matrix(q + h * qdot) - pa10_arm.mass_matrix(q - h * qdot)) / (2 * h)
        coriolis = pa10_arm.coriolis_matrix(q, qdot)
        skew = mdot - 2 * coriolis
        np.testing.assert_allclose(skew + skew.T, 0, atol=1e-7)
        np.testing.assert_allclose(pa10_arm.coriolis_tensor(q) @ qdot, coriolis, atol=1e-12)


def test_coriolis_matrix_reproduces_rnea(pa10, pa10_arm):
    rng = np.random.default_rng(7)
    q, qdot = random_configurations(pa10, 1, seed=7)[0], rng.normal(size=7)
    tau = pin.rnea(pa10.model, pa10.model.createData(), q, qdot, np.zeros(7))
    np.testing.assert_allclose(pa10_arm.coriolis_matrix(q, qdot) @ qdot + pa10_arm.gravity(q), tau, atol=1e-10)


def test_pseudo_inverse_is_a_right_inverse(pa10, pa10_arm):
    for q in random_configurations(pa10, 10, seed=8):
        jacobian = pa10_arm.analytic_jacobian(q)
        np.testing.assert_allclose(jacobian @ pa10_arm.pseudo_inverse(q), np.eye(6), atol=1e-9)
        np.testing.assert_allclose(pa10_arm.pseudo_inverse(q), np.linalg.pinv(jacobian), atol=1e-8)


def test_pseudo_inverse_rate_matches_finite_differences_along_a_motion(pa10_arm):
    # docs/theory.md (D12) along q(t) = q0 + a sin(w t): d(J†)/dt against central differences in time.
    q0 = np.array([0.3, 0.6, -0.4, 1.2, 0.5, -0.7, 0.2])
    amplitude = np.array([0.4, 0.2, 0.5, -0.3, 0.6, 0.4, -0.5])
    omega, h = 1.3, 1e-6

    def q_of(t: float) -> np.ndarray:
        return q0 + amplitude * np.sin(omega * t)

    for t in np.linspace(0.0, 4.0, 9):
        qdot = amplitude * omega * np.cos(omega * t)
        numeric = (pa10_arm.pseudo_inverse(q_of(t + h)) - pa10_arm.pseudo_inverse(q_of(t - h))) / (2 * h)
        np.testing.assert_allclose(pa10_arm.pseudo_inverse_rate(q_of(t), qdot), numeric, atol=1e-6, rtol=1e-5)


def test_panda_jacobian_matches_finite_differences(panda):
    arm = ArmModel(panda)
    q, h = np.array([0.1, -0.4, 0.2, -2.1, 0.3, 1.6, 0.7]), 1e-6
    numeric = np.column_stack(
        [_pose_difference(arm.full_pose(q + h * e), arm.full_pose(q - h * e)) / (2 * h) for e in np.eye(7)]
    )
    np.testing.assert_allclose(arm.analytic_jacobian(q), numeric, atol=1e-7, rtol=1e-6)
