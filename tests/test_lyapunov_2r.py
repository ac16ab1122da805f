"""Numerical check of the Lyapunov argument of Proposition 1 on the planar 2R arm (Pinocchio model).

Along a simulated closed loop (27) (RMRC (13) + PI (14)-(15), continuous time), with the constants
the bounds stage computed for this arm:

* λ1 |z|^2 <= V <= λ2 |z|^2 (Eqs. (30)-(31), with the improved P1* of docs/theory.md (D2));
* |d| <= ς2 |z|^2 + ς1 |z| + ς0 (Eq. (26), variant B of docs/theory.md (D11));
* V̇ <= -λ3 |z|^2 - γ |s|^2 + |s| ρ(|z|) (docs/theory.md (D4)), V̇ by central differences in time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from pa10_tuning.bounds import SamplingOptions, compute_model_bounds
from pa10_tuning.certificate import AnalysisSettings, ModelConstants, Split, TaskConstants, analyse
from pa10_tuning.model import ArmModel
from pa10_tuning.robot import load_robot
from pa10_tuning.task import load_task

PLANAR = Path(__file__).parent / "data" / "planar_2r"
KP, KI, NOMINAL = 30.0, 15.0, 10.0  # actual gains [N m s/rad], [N m/rad]; analysis split k_p = 10
K = np.diag([2.0, 2.0])


@pytest.fixture(scope="module")
def closed_loop():
    robot = load_robot(PLANAR)
    arm = ArmModel(robot)
    task = load_task(PLANAR / "task.yaml")
    bounds = compute_model_bounds(robot, options=SamplingOptions(4000, seed=1, workers=1, progress=False))
    start_pose = arm.pose(task.start_configuration_rad)
    coordinates = robot.task_coordinates

    def reference(t: float, q: np.ndarray):
        x_d, xdot_d, xddot_d = task.desired(t, start_pose, coordinates)
        return x_d, xdot_d, xddot_d, x_d - arm.pose(q)

    def dynamics(t: float, state: np.ndarray) -> np.ndarray:
        q, qdot, xi = state[:2], state[2:4], state[4:]
        _, xdot_d, _, x_err = reference(t, q)
        v_d = arm.pseudo_inverse(q) @ (xdot_d + K @ x_err)  # Eq. (13), no null space (n = m)
        v_err = v_d - qdot
        tau = KP * v_err + KI * xi  # Eqs. (14)-(15)
        qddot = pin.aba(robot.model, arm.data, q, qdot, tau)
        return np.concatenate([qdot, qddot, v_err])

    q0 = task.start_configuration_rad + np.array([0.04, -0.05])  # an initial pose error
    state0 = np.concatenate([q0, np.zeros(4)])
    times = np.linspace(0.0, 5.0, 201)
    solution = solve_ivp(dynamics, (0.0, 5.0), state0, method="RK45", rtol=1e-9, atol=1e-11, dense_output=True)
    assert solution.success
    return robot, arm, bounds, reference, solution, times


def test_trajectory_stays_in_the_domain_of_the_bounds(closed_loop):
    _, arm, bounds, _, solution, times = closed_loop
    for t in times:
        q = solution.sol(t)[:2]
        assert np.all(q >= bounds.domain.lower_rad) and np.all(q <= bounds.domain.upper_rad)
        assert np.linalg.svd(arm.analytic_jacobian(q), compute_uv=False)[-1] >= bounds.domain.s_min


def test_lyapunov_function_and_disturbance_bounds_hold_along_the_loop(closed_loop):
    _, arm, bounds, reference, solution, times = closed_loop
    alpha = KI / KP
    split = Split.scalar(NOMINAL, alpha * NOMINAL, 2, gamma=KP - NOMINAL)
    constants = ModelConstants.from_bounds(bounds)
    task = load_task(PLANAR / "task.yaml")
    task_c = TaskConstants(task.velocity_bound, task.acceleration_bound, r0=0.0)
    analysis = analyse(constants, task_c, K, split, AnalysisSettings("improved", 4.0, "B", False))
    gamma = KP - NOMINAL

    def quantities(t: float):
        state = solution.sol(t)
        q, qdot, xi = state[:2], state[2:4], state[4:]
        _, xdot_d, xddot_d, x_err = reference(t, q)
        jacobian, pinv = arm.analytic_jacobian(q), arm.pseudo_inverse(q)
        v_d = pinv @ (xdot_d + K @ x_err)
        v_err = v_d - qdot
        x_err_dot = xdot_d - jacobian @ qdot
        v_d_dot = arm.pseudo_inverse_rate(q, qdot) @ (xdot_d + K @ x_err) + pinv @ (xddot_d + K @ x_err_dot)
        mass = arm.mass_matrix(q)
        s = v_err + alpha * xi
        z = np.concatenate([x_err, xi, v_err])
        lyapunov = 0.5 * x_err @ x_err + alpha * NOMINAL * xi @ xi + 0.5 * s @ mass @ s  # (29, D1)
        disturbance = (
            mass @ (v_d_dot + alpha * v_err) + arm.coriolis_matrix(q, qdot) @ (v_d + alpha * xi) + arm.gravity(q)
        )  # Eq. (25)
        return np.linalg.norm(z), lyapunov, np.linalg.norm(disturbance), np.linalg.norm(s)

    h = 1e-5
    ratios = []
    for t in times[1:-1]:
        norm_z, lyapunov, norm_d, norm_s = quantities(t)
        assert analysis.lambda1 * norm_z**2 <= lyapunov <= analysis.lambda2 * norm_z**2
        assert norm_d <= analysis.rho(norm_z)
        ratios.append(norm_d / analysis.rho(norm_z))
        v_dot = (quantities(t + h)[1] - quantities(t - h)[1]) / (2 * h)
        bound = -analysis.lambda3 * norm_z**2 - gamma * norm_s**2 + norm_s * analysis.rho(norm_z)
        assert v_dot <= bound + 1e-6 * abs(bound)
    assert max(ratios) < 1.0 and min(ratios) > 0.0
