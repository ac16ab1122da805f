"""The model layer: M(q), C(q, q̇), g(q), the pose, the analytic Jacobian and its pseudo-inverse.

Rigid-body quantities come from Pinocchio. The operational coordinates are those of chapter section
4.2: ``x = [p; alpha, beta, gamma]`` with the position p [m] of the tip frame in the base frame and
its ZYX Euler angles [rad] (R = Rz(alpha) Ry(beta) Rx(gamma)). The analytic Jacobian is
``J_A = diag(I, T^-1) J_G`` (docs/theory.md erratum E14), where ``omega = T(phi) phi_dot``.

The array helpers below work on stacked arrays (leading batch axes), so that the bounds stage can
evaluate thousands of configurations with one call; :class:`ArmModel` wraps them for one
configuration.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .robot import Robot


def euler_zyx(rotation: np.ndarray) -> np.ndarray:
    """ZYX Euler angles ``[alpha, beta, gamma]`` [rad] of rotation matrices, chapter section 4.2.

    ``alpha = atan2(r21, r11)``, ``beta = atan2(-r31, sqrt(r11^2 + r21^2))`` (the chapter's
    ``atan2(-c, a / cos(alpha))`` on its branch cos(beta) >= 0), ``gamma = atan2(r32, r33)``.

    Args:
        rotation: (..., 3, 3) rotation matrices.

    Returns:
        (..., 3) angles; beta in [-pi/2, pi/2].
    """
    r11, r21, r31 = rotation[..., 0, 0], rotation[..., 1, 0], rotation[..., 2, 0]
    alpha = np.arctan2(r21, r11)
    beta = np.arctan2(-r31, np.hypot(r11, r21))
    gamma = np.arctan2(rotation[..., 2, 1], rotation[..., 2, 2])
    return np.stack([alpha, beta, gamma], axis=-1)


def euler_rate_matrix(phi: np.ndarray) -> np.ndarray:
    """The representation matrix ``T(phi)`` with ``omega = T phi_dot`` (chapter section 4.2).

    ``T = [[0, -s_a, c_a c_b], [0, c_a, s_a c_b], [1, 0, -s_b]]``; ``det T = -cos(beta)``.

    Args:
        phi: (..., 3) ZYX angles [rad].

    Returns:
        (..., 3, 3).
    """
    ca, sa = np.cos(phi[..., 0]), np.sin(phi[..., 0])
    cb, sb = np.cos(phi[..., 1]), np.sin(phi[..., 1])
    zero, one = np.zeros_like(ca), np.ones_like(ca)
    rows = [[zero, -sa, ca * cb], [zero, ca, sa * cb], [one, zero, -sb]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def euler_rate_matrix_inverse(phi: np.ndarray) -> np.ndarray:
    """``T(phi)^-1`` in closed form: ``phi_dot = T^-1 omega``; singular where cos(beta) = 0.

    Args:
        phi: (..., 3) ZYX angles [rad].

    Returns:
        (..., 3, 3).
    """
    ca, sa = np.cos(phi[..., 0]), np.sin(phi[..., 0])
    cb, sb = np.cos(phi[..., 1]), np.sin(phi[..., 1])
    zero, one = np.zeros_like(ca), np.ones_like(ca)
    rows = [[ca * sb / cb, sa * sb / cb, one], [-sa, ca, zero], [ca / cb, sa / cb, zero]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def _euler_rate_matrix_inverse_partials(phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``d(T^-1)/d alpha`` and ``d(T^-1)/d beta``, each (..., 3, 3); T^-1 does not depend on gamma."""
    ca, sa = np.cos(phi[..., 0]), np.sin(phi[..., 0])
    cb, sb = np.cos(phi[..., 1]), np.sin(phi[..., 1])
    zero = np.zeros_like(ca)
    tb, cb2 = sb / cb, cb * cb
    d_alpha = [[-sa * tb, ca * tb, zero], [-ca, -sa, zero], [-sa / cb, ca / cb, zero]]
    d_beta = [[ca / cb2, sa / cb2, zero], [zero, zero, zero], [ca * sb / cb2, sa * sb / cb2, zero]]
    stack = lambda rows: np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)  # noqa: E731
    return stack(d_alpha), stack(d_beta)


def analytic_jacobian(geometric: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Full 6-row analytic Jacobian ``J_A = diag(I, T^-1) J_G`` (docs/theory.md E14).

    Args:
        geometric: (..., 6, n) geometric Jacobian ``[v; omega]`` in the base frame orientation.
        phi: (..., 3) ZYX angles of the tip [rad].

    Returns:
        (..., 6, n): rows 0-2 in [m/rad], rows 3-5 in [rad/rad] for revolute joints.
    """
    angular = euler_rate_matrix_inverse(phi) @ geometric[..., 3:, :]
    return np.concatenate([geometric[..., :3, :], angular], axis=-2)


def analytic_jacobian_partials(
    geometric: np.ndarray, geometric_partials: np.ndarray, phi: np.ndarray, analytic: np.ndarray
) -> np.ndarray:
    """Partial derivatives ``dJ_A/dq_k`` of the full analytic Jacobian.

    ``dJ_A/dq_k = diag(0, dT^-1/dq_k) J_G + diag(I, T^-1) dJ_G/dq_k`` with
    ``dT^-1/dq_k = dT^-1/dalpha * J_A[3, k] + dT^-1/dbeta * J_A[4, k]``.

    Args:
        geometric: (..., 6, n) J_G.
        geometric_partials: (..., n, 6, n); entry k is dJ_G/dq_k.
        phi: (..., 3) ZYX angles [rad].
        analytic: (..., 6, n) J_A at the same configurations.

    Returns:
        (..., n, 6, n); entry k is dJ_A/dq_k.
    """
    t_inv = euler_rate_matrix_inverse(phi)
    d_alpha, d_beta = _euler_rate_matrix_inverse_partials(phi)
    alpha_k = analytic[..., 3, :][..., :, None, None]  # (..., n, 1, 1)
    beta_k = analytic[..., 4, :][..., :, None, None]
    d_t_inv = alpha_k * d_alpha[..., None, :, :] + beta_k * d_beta[..., None, :, :]  # (..., n, 3, 3)
    angular = d_t_inv @ geometric[..., None, 3:, :] + t_inv[..., None, :, :] @ geometric_partials[..., 3:, :]
    return np.concatenate([geometric_partials[..., :3, :], angular], axis=-2)


def pseudo_inverse(jacobian: np.ndarray) -> np.ndarray:
    """Right pseudo-inverse ``J^dagger = J^T (J J^T)^-1``, chapter Eq. (3); needs full row rank.

    Args:
        jacobian: (..., m, n) with m <= n.

    Returns:
        (..., n, m).
    """
    gram = jacobian @ np.swapaxes(jacobian, -1, -2)
    return np.swapaxes(np.linalg.solve(gram, jacobian), -1, -2)


def pseudo_inverse_partials(jacobian: np.ndarray, jacobian_partials: np.ndarray) -> np.ndarray:
    """Derivatives of ``J^dagger`` along given Jacobian derivatives, docs/theory.md (D12).

    ``d(J^dagger) = -J^dagger dJ J^dagger + (I - J^dagger J) dJ^T (J J^T)^-1``.

    Args:
        jacobian: (..., m, n).
        jacobian_partials: (..., k, m, n), k derivatives of J (partials dJ/dq_i, or one time
            derivative dJ/dt with k = 1).

    Returns:
        (..., k, n, m).
    """
    n = jacobian.shape[-1]
    pinv = pseudo_inverse(jacobian)
    gram_inv = np.linalg.inv(jacobian @ np.swapaxes(jacobian, -1, -2))
    null_projector = np.eye(n) - pinv @ jacobian
    pinv_k, null_k, gram_inv_k = pinv[..., None, :, :], null_projector[..., None, :, :], gram_inv[..., None, :, :]
    d_transposed = np.swapaxes(jacobian_partials, -1, -2)
    return -pinv_k @ jacobian_partials @ pinv_k + null_k @ d_transposed @ gram_inv_k


class ArmModel:
    """Dynamics and kinematics of a :class:`~pa10_tuning.robot.Robot` at single configurations.

    Holds one Pinocchio ``Data``: not safe to share between threads; make one per worker.
    Units: q [rad], q̇ [rad/s], torques [N m], positions [m].
    """

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.tip = robot.tip_frame_id
        self.rows = np.array(robot.task_rows)
        self._all_rows = tuple(robot.task_rows) == tuple(range(6))
        self.n = robot.n_joints
        self._unit = np.eye(self.n)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia M(q) [kg m^2] including rotor inertias, (n, n), chapter Eq. (8)."""
        mass = pin.crba(self.model, self.data, q)
        return np.triu(mass) + np.triu(mass, 1).T

    def coriolis_matrix(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Christoffel-consistent C(q, q̇) [N m s/rad], (n, n): Ṁ - 2C is skew (Property 1, Eq. (9))."""
        return pin.computeCoriolisMatrix(self.model, self.data, q, qdot).copy()

    def coriolis_tensor(self, q: np.ndarray) -> np.ndarray:
        """Christoffel symbols as a tensor ``c[i, j, k]`` with ``C(q, w) = sum_k c[:, :, k] w_k``, (n, n, n)."""
        return np.stack([self.coriolis_matrix(q, e) for e in self._unit], axis=-1)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque g(q) [N m], (n,), chapter Eq. (8)."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def tip_placement(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position [m] (3,) and rotation (3, 3) of the tip frame in the base frame."""
        pin.framesForwardKinematics(self.model, self.data, q)
        placement = self.data.oMf[self.tip]
        return placement.translation.copy(), placement.rotation.copy()

    def full_pose(self, q: np.ndarray) -> np.ndarray:
        """``[p; alpha, beta, gamma]`` [m, rad], (6,), chapter section 4.2."""
        position, rotation = self.tip_placement(q)
        return np.concatenate([position, euler_zyx(rotation)])

    def pose(self, q: np.ndarray) -> np.ndarray:
        """Task coordinates x = h(q), (m,): the robot's ``task_coordinates`` rows of :meth:`full_pose`."""
        return self.full_pose(q)[self.rows]

    def geometric_jacobian(self, q: np.ndarray) -> np.ndarray:
        """J_G(q) ``[v; omega]`` of the tip, base-frame orientation, (6, n)."""
        return pin.computeFrameJacobian(self.model, self.data, q, self.tip, pin.LOCAL_WORLD_ALIGNED).copy()

    def geometric_jacobian_partials(self, q: np.ndarray) -> np.ndarray:
        """``dJ_G/dq_k`` for k = 1..n as (n, 6, n), from Pinocchio's Jacobian time variation with q̇ = e_k."""
        partials = np.empty((self.n, 6, self.n))
        for k, e in enumerate(self._unit):
            pin.computeJointJacobiansTimeVariation(self.model, self.data, q, e)
            pin.updateFramePlacements(self.model, self.data)
            partials[k] = pin.getFrameJacobianTimeVariation(self.model, self.data, self.tip, pin.LOCAL_WORLD_ALIGNED)
        return partials

    def kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Full pose (6,), full analytic Jacobian (6, n) and its partials (n, 6, n) in one pass."""
        pose = self.full_pose(q)
        geometric = self.geometric_jacobian(q)
        analytic = analytic_jacobian(geometric, pose[3:])
        partials = analytic_jacobian_partials(geometric, self.geometric_jacobian_partials(q), pose[3:], analytic)
        return pose, analytic, partials

    def pose_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Task pose h(q) (m,) and task Jacobian (m, n) with one kinematics pass (the controller's hot path).

        The same formulas as :func:`euler_zyx` and :func:`analytic_jacobian` (docs/theory.md E14), written for
        one configuration with scalar arithmetic: the batched helpers' stacking costs more than the math.
        """
        geometric = pin.computeFrameJacobian(self.model, self.data, q, self.tip, pin.LOCAL_WORLD_ALIGNED)
        placement = pin.updateFramePlacement(self.model, self.data, self.tip)
        (r11, _, _), (r21, _, _), (r31, r32, r33) = placement.rotation.tolist()
        alpha = math.atan2(r21, r11)
        beta = math.atan2(-r31, math.hypot(r11, r21))
        gamma = math.atan2(r32, r33)
        x, y, z = placement.translation.tolist()
        pose = np.array([x, y, z, alpha, beta, gamma])
        ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
        t_inverse = np.array([[ca * sb / cb, sa * sb / cb, 1.0], [-sa, ca, 0.0], [ca / cb, sa / cb, 0.0]])
        analytic = np.empty_like(geometric)
        analytic[:3] = geometric[:3]
        analytic[3:] = t_inverse @ geometric[3:]
        if self._all_rows:
            return pose, analytic
        return pose[self.rows], analytic[self.rows]

    def analytic_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Task Jacobian J(q) = dh/dq, the task rows of J_A, (m, n), docs/theory.md E14."""
        geometric = self.geometric_jacobian(q)
        return analytic_jacobian(geometric, self.full_pose(q)[3:])[self.rows]

    def analytic_jacobian_partials(self, q: np.ndarray) -> np.ndarray:
        """``dJ/dq_k`` of the task Jacobian, (n, m, n)."""
        return self.kinematics(q)[2][:, self.rows, :]

    def pseudo_inverse(self, q: np.ndarray) -> np.ndarray:
        """J^dagger(q) of the task Jacobian, (n, m), chapter Eq. (3)."""
        return pseudo_inverse(self.analytic_jacobian(q))

    def jacobian_rate(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """J̇ = sum_k (dJ/dq_k) q̇_k of the task Jacobian, (m, n)."""
        return np.tensordot(qdot, self.analytic_jacobian_partials(q), axes=1)

    def pseudo_inverse_rate(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """d(J^dagger)/dt along q̇, (n, m), docs/theory.md (D12)."""
        _, analytic, partials = self.kinematics(q)
        jacobian = analytic[self.rows]
        rate = np.tensordot(qdot, partials[:, self.rows, :], axes=1)
        return pseudo_inverse_partials(jacobian, rate[None])[0]
