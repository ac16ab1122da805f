"""The arm's forward dynamics as a casadi expression, built from the Pinocchio model's own data.

Pinocchio from pip has no casadi or CppAD bindings, so its ABA cannot be traced into a casadi graph. This
module rebuilds the same algorithm from what the Pinocchio model holds: the joint placements, the joints'
motion subspaces, the parent tree, the gravity and the rotor inertias (armature), with the link inertias
(mass, centre of mass, rotational inertia about it) as **symbolic inputs**. One compiled function therefore
serves every perturbed model of a campaign (masses, centres of mass, payload) without recompiling; the
kinematic structure is baked in as constants.

Conventions are Pinocchio's: spatial motion ``(v, ω)`` and force ``(f, n)``, linear part first; ``liMi`` maps
joint i's frame to its parent's; a link inertia in its joint frame is ``[[m I, -m ĉ], [m ĉ, I_c - m ĉ ĉ]]``.

* :func:`articulated_body_accelerations`: Featherstone's articulated-body algorithm (Featherstone 2008,
  Table 7.1) for a fixed base with the armature on the articulated inertia's joint diagonal, the algorithm
  ``pinocchio.aba`` runs; a test compares the two to 1e-12.
* :func:`joint_inertia_diagonal`: the diagonal of M(q) (composite-rigid-body inertias plus armature), what
  ``pinocchio.crba`` gives on its diagonal; the plant's Coulomb-friction impulse needs it.

Supported joints: one-degree-of-freedom revolute or prismatic joints about or along any fixed axis (the
joints of serial industrial arms). Others raise :class:`UnsupportedModel`, and the simulator falls back to
the reference engine.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as cs
import numpy as np
import pinocchio as pin

from ..errors import ToolkitError

#: Inertial parameters per link: mass [kg], centre of mass (3) [m], inertia about it (xx, xy, yy, xz, yz, zz).
INERTIA_PARAMETERS_PER_LINK = 10


class UnsupportedModel(ToolkitError):
    """The model has a joint this module cannot express (not a 1-DoF revolute or prismatic joint)."""


@dataclass(frozen=True)
class JointStructure:
    """The constant kinematic data of one joint of the chain.

    Attributes:
        parent: Index of the parent joint (0 = the fixed base).
        kind: ``"revolute"`` or ``"prismatic"``.
        axis: Unit axis in the joint frame, (3,).
        rotation: Rotation of the joint placement (joint frame at q = 0 in the parent's frame), (3, 3).
        translation: Translation of the joint placement [m], (3,).
    """

    parent: int
    kind: str
    axis: tuple[float, float, float]
    rotation: tuple[tuple[float, ...], ...]
    translation: tuple[float, float, float]


def chain_structure(model: pin.Model) -> tuple[JointStructure, ...]:
    """The joints of ``model`` as :class:`JointStructure` records; :class:`UnsupportedModel` if one is not
    a 1-DoF revolute or prismatic joint (checked on the joint's own motion subspace and transform).
    """
    joints = []
    for i in range(1, model.njoints):
        joint = model.joints[i]
        name = model.names[i]
        if joint.nq != 1 or joint.nv != 1:
            raise UnsupportedModel(f"joint {name!r} ({joint.shortname()}) has nq = {joint.nq}, nv = {joint.nv}")
        data = joint.createData()
        configuration = np.zeros(model.nq)
        configuration[joint.idx_q] = 0.7
        joint.calc(data, configuration)
        subspace = np.asarray(data.S).reshape(6)
        linear, angular = subspace[:3], subspace[3:]
        if np.linalg.norm(linear) < 1e-12 and abs(np.linalg.norm(angular) - 1.0) < 1e-12:
            kind, axis = "revolute", angular
        elif np.linalg.norm(angular) < 1e-12 and abs(np.linalg.norm(linear) - 1.0) < 1e-12:
            kind, axis = "prismatic", linear
        else:
            raise UnsupportedModel(f"joint {name!r} ({joint.shortname()}) is neither revolute nor prismatic")
        expected = pin.exp6(pin.Motion(subspace * 0.7))
        if not np.allclose(expected.homogeneous, data.M.homogeneous, atol=1e-12):
            raise UnsupportedModel(f"joint {name!r} ({joint.shortname()}): transform is not exp(S q)")
        placement = model.jointPlacements[i]
        joints.append(
            JointStructure(
                parent=int(model.parents[i]),
                kind=kind,
                axis=tuple(float(a) for a in axis),  # type: ignore[arg-type]
                rotation=tuple(tuple(float(v) for v in row) for row in placement.rotation),
                translation=tuple(float(v) for v in placement.translation),  # type: ignore[arg-type]
            )
        )
    return tuple(joints)


def inertia_parameters(model: pin.Model) -> np.ndarray:
    """The link inertias of ``model`` as the symbolic inputs expect them, (n, 10): mass [kg], centre of
    mass in the joint frame (3) [m], inertia about it (xx, xy, yy, xz, yz, zz) [kg m^2].
    """
    rows = []
    for i in range(1, model.njoints):
        inertia = model.inertias[i]
        tensor = inertia.inertia
        rows.append(
            np.r_[
                inertia.mass,
                inertia.lever,
                tensor[0, 0],
                tensor[0, 1],
                tensor[1, 1],
                tensor[0, 2],
                tensor[1, 2],
                tensor[2, 2],
            ]
        )
    return np.array(rows, dtype=float)


def _skew(v: cs.SX) -> cs.SX:
    return cs.vertcat(cs.horzcat(0, -v[2], v[1]), cs.horzcat(v[2], 0, -v[0]), cs.horzcat(-v[1], v[0], 0))


@dataclass
class _Kinematics:
    """Per joint: liMi = (R, p), motion subspace S and spatial velocity v (frame i)."""

    rotation: list[Any]
    translation: list[Any]
    subspace: list[Any]
    velocity: list[Any]


def _joint_transform(joint: JointStructure, angle: cs.SX) -> tuple[Any, Any]:
    """liMi = placement * exp(S q): rotation (3, 3) and translation (3,)."""
    placement_rotation = cs.DM(np.array(joint.rotation))
    placement_translation = cs.DM(np.array(joint.translation))
    axis = np.array(joint.axis)
    if joint.kind == "revolute":
        skew = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        motion = cs.DM.eye(3) + cs.sin(angle) * cs.DM(skew) + (1 - cs.cos(angle)) * cs.DM(skew @ skew)  # Rodrigues
        return placement_rotation @ motion, placement_translation
    return placement_rotation, placement_translation + placement_rotation @ (cs.DM(axis) * angle)


def _subspace(joint: JointStructure) -> cs.DM:
    axis = cs.DM(np.array(joint.axis))
    zero = cs.DM.zeros(3)
    return cs.vertcat(zero, axis) if joint.kind == "revolute" else cs.vertcat(axis, zero)


def _forward_kinematics(chain: tuple[JointStructure, ...], q: cs.SX, qdot: cs.SX) -> _Kinematics:
    rotations: list[Any] = []
    translations: list[Any] = []
    subspaces: list[Any] = []
    velocities: list[Any] = []
    for k, joint in enumerate(chain):
        rotation, translation = _joint_transform(joint, q[k])
        subspace = _subspace(joint)
        joint_velocity = subspace * qdot[k]
        if joint.parent == 0:
            velocity = joint_velocity
        else:
            parent = velocities[joint.parent - 1]
            linear, angular = parent[:3], parent[3:]
            velocity = (
                cs.vertcat(rotation.T @ (linear - cs.cross(translation, angular)), rotation.T @ angular)
                + joint_velocity
            )  # v_i = liMi.actInv(v_parent) + S q̇
        rotations.append(rotation)
        translations.append(translation)
        subspaces.append(subspace)
        velocities.append(velocity)
    return _Kinematics(rotations, translations, subspaces, velocities)


def _spatial_inertia(parameters: cs.SX) -> cs.SX:
    """The 6x6 spatial inertia in the joint frame from (m, c, I_c) (Pinocchio's ``Inertia.matrix()``)."""
    mass, com, tensor = parameters[0], parameters[1:4], parameters[4:10]
    inertia_com = cs.vertcat(
        cs.horzcat(tensor[0], tensor[1], tensor[3]),
        cs.horzcat(tensor[1], tensor[2], tensor[4]),
        cs.horzcat(tensor[3], tensor[4], tensor[5]),
    )
    c_hat = _skew(com)
    return cs.vertcat(
        cs.horzcat(mass * cs.DM.eye(3), -mass * c_hat), cs.horzcat(mass * c_hat, inertia_com - mass * c_hat @ c_hat)
    )


def _inertia_to_parent(inertia: cs.SX, rotation: cs.SX, translation: cs.SX) -> cs.SX:
    """A spatial inertia expressed in joint i's frame, expressed in its parent's frame (liMi.act)."""
    inverse = cs.vertcat(
        cs.horzcat(rotation.T, -rotation.T @ _skew(translation)), cs.horzcat(cs.DM.zeros(3, 3), rotation.T)
    )  # liMi.actInv on motions
    return inverse.T @ inertia @ inverse


def articulated_body_accelerations(
    model: pin.Model, q: cs.SX, qdot: cs.SX, tau: cs.SX, inertias: cs.SX, armature: cs.SX
) -> cs.SX:
    """Joint accelerations q̈ = M(q)⁻¹ (τ - C(q, q̇) q̇ - g(q)) [rad/s^2], (n,), by the articulated-body algorithm.

    Args:
        model: Pinocchio model of a fixed-base chain (structure and gravity are taken as constants).
        q, qdot, tau: Joint positions [rad], velocities [rad/s], torques [N m], (n,) casadi SX.
        inertias: Link inertial parameters, (n, 10) SX (see :func:`inertia_parameters`).
        armature: Rotor inertias added on the joint diagonal [kg m^2], (n,) SX.
    """
    chain = chain_structure(model)
    kin = _forward_kinematics(chain, q, qdot)
    n = len(chain)
    articulated: list[Any] = []
    bias: list[Any] = []
    velocity_products: list[Any] = []
    for k in range(n):
        velocity = kin.velocity[k]
        linear, angular = velocity[:3], velocity[3:]
        joint_velocity = kin.subspace[k] * qdot[k]
        velocity_products.append(
            cs.vertcat(
                cs.cross(angular, joint_velocity[:3]) + cs.cross(linear, joint_velocity[3:]),
                cs.cross(angular, joint_velocity[3:]),
            )
        )  # c_i = v_i x (S q̇)
        inertia = _spatial_inertia(inertias[k, :].T)
        momentum = inertia @ velocity
        articulated.append(inertia)
        bias.append(
            cs.vertcat(
                cs.cross(angular, momentum[:3]), cs.cross(angular, momentum[3:]) + cs.cross(linear, momentum[:3])
            )
        )  # p_i = v_i x* (I_i v_i)
    projected: list[Any] = [None] * n
    pivots: list[Any] = [None] * n
    forces: list[Any] = [None] * n
    for k in range(n - 1, -1, -1):
        subspace = kin.subspace[k]
        projected[k] = articulated[k] @ subspace  # U = I^A S
        pivots[k] = subspace.T @ projected[k] + armature[k]  # D = S^T U + armature
        forces[k] = tau[k] - subspace.T @ bias[k]  # u = τ - S^T p^A
        parent = chain[k].parent
        if parent > 0:
            reduced = articulated[k] - projected[k] @ projected[k].T / pivots[k]
            carried = bias[k] + reduced @ velocity_products[k] + projected[k] * (forces[k] / pivots[k])
            rotation, translation = kin.rotation[k], kin.translation[k]
            articulated[parent - 1] = articulated[parent - 1] + _inertia_to_parent(reduced, rotation, translation)
            force = rotation @ carried[:3]
            bias[parent - 1] = bias[parent - 1] + cs.vertcat(
                force, cs.cross(translation, force) + rotation @ carried[3:]
            )
    gravity = model.gravity
    base_acceleration = -cs.vertcat(cs.DM(gravity.linear), cs.DM(gravity.angular))
    accelerations: list[Any] = [None] * n
    qddot = []
    for k in range(n):
        parent = chain[k].parent
        previous = base_acceleration if parent == 0 else accelerations[parent - 1]
        rotation, translation = kin.rotation[k], kin.translation[k]
        linear, angular = previous[:3], previous[3:]
        acceleration = (
            cs.vertcat(rotation.T @ (linear - cs.cross(translation, angular)), rotation.T @ angular)
            + velocity_products[k]
        )
        qddot_k = (forces[k] - projected[k].T @ acceleration) / pivots[k]
        accelerations[k] = acceleration + kin.subspace[k] * qddot_k
        qddot.append(qddot_k)
    return cs.vertcat(*qddot)


def joint_inertia_diagonal(model: pin.Model, q: cs.SX, inertias: cs.SX, armature: cs.SX) -> cs.SX:
    """The diagonal of M(q) [kg m^2], (n,): ``S_iᵀ I^c_i S_i + armature_i`` with composite inertias I^c."""
    chain = chain_structure(model)
    zero = cs.SX.zeros(len(chain))
    kin = _forward_kinematics(chain, q, zero)
    composite: list[Any] = [_spatial_inertia(inertias[k, :].T) for k in range(len(chain))]
    for k in range(len(chain) - 1, -1, -1):
        parent = chain[k].parent
        if parent > 0:
            composite[parent - 1] = composite[parent - 1] + _inertia_to_parent(
                composite[k], kin.rotation[k], kin.translation[k]
            )
    return cs.vertcat(*[kin.subspace[k].T @ composite[k] @ kin.subspace[k] + armature[k] for k in range(len(chain))])
