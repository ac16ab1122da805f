"""The controller's kinematics as a casadi expression: the task pose h(q) and the analytic Jacobian J(q).

The same quantities as :meth:`pa10_tuning.model.ArmModel.pose_and_jacobian` (chapter §4.2, docs/theory.md E14),
rebuilt from the Pinocchio model's constant kinematic data (:func:`.casadi_dynamics.chain_structure`) so that
the compiled twin (:mod:`.compiled`) runs the RMRC of Eq. (13) without calling Python:

* the placement of the tip frame ``oMf = oMi(parent joint) * frame placement``, composing the joints'
  ``liMi = placement * exp(S q)``;
* the geometric Jacobian of the tip in world-aligned axes (Pinocchio's ``LOCAL_WORLD_ALIGNED``): column j is
  ``[ω_j x (p_tip - p_j); ω_j]`` for a revolute joint j that supports the tip, ``[a_j; 0]`` for a prismatic
  one, zero for the others;
* the ZYX Euler angles ``α = atan2(r21, r11)``, ``β = atan2(-r31, hypot(r11, r21))``, ``γ = atan2(r32, r33)``
  and ``J_A = diag(I, T⁻¹) J_G`` with T⁻¹ in closed form (:func:`pa10_tuning.model.euler_rate_matrix_inverse`);
* the rows of the robot's task coordinates.

The operations follow ``ArmModel.pose_and_jacobian`` formula by formula; the order of the floating-point
operations inside Pinocchio's kinematics differs, so the two agree to round-off (a test checks 1e-12).
"""

from __future__ import annotations

from typing import Any

import casadi as cs
import numpy as np
import pinocchio as pin

from .casadi_dynamics import chain_structure, joint_transform


def pose_and_jacobian(model: pin.Model, tip_frame_id: int, task_rows: tuple[int, ...], q: cs.SX) -> tuple[cs.SX, cs.SX]:
    """Task pose x = h(q) [m, rad], (m,), and task Jacobian J = ∂h/∂q, (m, n), as casadi expressions of q [rad].

    Args:
        model: Pinocchio model of a fixed-base chain of 1-DoF joints (:func:`.casadi_dynamics.chain_structure`).
        tip_frame_id: The end-effector frame.
        task_rows: Rows of ``[x, y, z, α, β, γ]`` that are task coordinates.
        q: Joint angles, (n,) SX.
    """
    chain = chain_structure(model)
    n = len(chain)
    rotations: list[Any] = []
    positions: list[Any] = []
    for k, joint in enumerate(chain):
        rotation, translation = joint_transform(joint, q[k])
        if joint.parent == 0:
            rotations.append(rotation)
            positions.append(translation)
        else:
            parent_rotation, parent_position = rotations[joint.parent - 1], positions[joint.parent - 1]
            rotations.append(parent_rotation @ rotation)
            positions.append(parent_position + parent_rotation @ translation)
    frame = model.frames[tip_frame_id]
    parent = int(frame.parentJoint)
    placement = frame.placement
    tip_rotation = rotations[parent - 1] @ cs.DM(np.asarray(placement.rotation))
    tip_position = positions[parent - 1] + rotations[parent - 1] @ cs.DM(np.asarray(placement.translation))
    support = {int(j) for j in model.supports[parent]}
    columns = []
    for k, joint in enumerate(chain):
        if k + 1 not in support:
            columns.append(cs.SX.zeros(6))
            continue
        axis = rotations[k] @ cs.DM(np.array(joint.axis))
        if joint.kind == "revolute":
            columns.append(cs.vertcat(cs.cross(axis, tip_position - positions[k]), axis))
        else:
            columns.append(cs.vertcat(axis, cs.SX.zeros(3)))
    geometric = cs.horzcat(*columns) if n else cs.SX(6, 0)
    r11, r21, r31 = tip_rotation[0, 0], tip_rotation[1, 0], tip_rotation[2, 0]
    alpha = cs.atan2(r21, r11)
    beta = cs.atan2(-r31, cs.hypot(r11, r21))
    gamma = cs.atan2(tip_rotation[2, 1], tip_rotation[2, 2])
    ca, sa, cb, sb = cs.cos(alpha), cs.sin(alpha), cs.cos(beta), cs.sin(beta)
    t_inverse = cs.vertcat(
        cs.horzcat(ca * sb / cb, sa * sb / cb, 1.0), cs.horzcat(-sa, ca, 0.0), cs.horzcat(ca / cb, sa / cb, 0.0)
    )  # docs/theory.md E14
    pose = cs.vertcat(tip_position, alpha, beta, gamma)
    analytic = cs.vertcat(geometric[:3, :], t_inverse @ geometric[3:, :])
    rows = list(task_rows)
    return pose[rows], analytic[rows, :]


def kinematics_function(model: pin.Model, tip_frame_id: int, task_rows: tuple[int, ...]) -> cs.Function:
    """``(x, J) = pa10_kinematics(q)``: :func:`pose_and_jacobian` as a casadi function (J dense, column-major)."""
    q = cs.SX.sym("q", model.nv)
    pose, jacobian = pose_and_jacobian(model, tip_frame_id, task_rows, q)
    return cs.Function("pa10_kinematics", [q], [pose, cs.densify(jacobian)], {"cse": True})
