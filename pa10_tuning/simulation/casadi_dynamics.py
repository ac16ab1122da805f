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
  ``pinocchio.crba`` gives on its diagonal; the plant's Coulomb-friction impulse needs it, and the ``scheduled``
  inner loop scales its PI by it (:mod:`pa10_tuning.architecture`);
* :func:`gravity_torques`: g(q), the recursive Newton-Euler algorithm at q̇ = q̈ = 0, what
  ``pinocchio.computeGeneralizedGravity`` gives; the ``pi+gravity`` and ``scheduled`` inner loops add the
  controller's nominal ĝ(q) to their PI (a test compares the two to 1e-10).

Supported joints: one-degree-of-freedom revolute or prismatic joints about or along any fixed axis (the
joints of serial industrial arms). Others raise :class:`UnsupportedModel`, and the simulator falls back to
the reference engine.
"""

from __future__ import annotations

import math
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


def _skew(v: Any) -> cs.SX:
    return cs.vertcat(cs.horzcat(0, -v[2], v[1]), cs.horzcat(v[2], 0, -v[0]), cs.horzcat(-v[1], v[0], 0))


#: Placement entries closer than this to 0 or ±1 are taken as exactly 0 or ±1 [-]. A URDF's rpy of ±π/2 leaves
#: entries such as 2.2e-16 where the rotation has a zero; rounding them changes every product by less than one
#: rounding of the product itself, and lets the generated code drop the multiplications by them (a quarter of
#: the tick's operations on the PA10).
_SNAP = 1e-15


def _snap(value: float) -> float:
    if abs(value) < _SNAP:
        return 0.0
    if abs(abs(value) - 1.0) < _SNAP:
        return math.copysign(1.0, value)
    return value


@dataclass
class _Kinematics:
    """Per joint: liMi = (R, p), motion subspace S and spatial velocity v (frame i)."""

    rotation: list[Any]
    translation: list[Any]
    subspace: list[Any]
    velocity: list[Any]


def _axis_rotation(axis: np.ndarray, angle: Any) -> cs.SX:
    """exp(S q) of a revolute joint: Pinocchio's matrix with cos and sin in place for a coordinate axis, the
    Rodrigues formula ``c I + s [a]x + (1 - c) a aᵀ`` (``toRotationMatrix``) for any other axis."""
    cosine, sine = cs.cos(angle), cs.sin(angle)
    for k in range(3):
        if np.array_equal(axis, np.eye(3)[k]):
            i, j = (k + 1) % 3, (k + 2) % 3
            rows: list[list[Any]] = [[0.0] * 3 for _ in range(3)]
            rows[k][k] = 1.0
            rows[i][i], rows[i][j], rows[j][i], rows[j][j] = cosine, -sine, sine, cosine
            return cs.vertcat(*[cs.horzcat(*row) for row in rows])
    skew = cs.DM(np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]))
    return cosine * cs.DM.eye(3) + sine * skew + (1 - cosine) * cs.DM(np.outer(axis, axis))


def joint_transform(joint: JointStructure, angle: Any) -> tuple[Any, Any]:
    """liMi = placement * exp(S q): rotation (3, 3) and translation (3,)."""
    placement_rotation = cs.DM(np.vectorize(_snap)(np.array(joint.rotation)))
    placement_translation = cs.DM(np.array(joint.translation))
    axis = np.array(joint.axis)
    if joint.kind == "revolute":
        return placement_rotation @ _axis_rotation(axis, angle), placement_translation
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
        rotation, translation = joint_transform(joint, q[k])
        subspace = _subspace(joint)
        joint_velocity = subspace * qdot[k]
        if joint.parent == 0:
            velocity = joint_velocity
        else:
            velocity = _motion_to_child(velocities[joint.parent - 1], rotation, translation) + joint_velocity
        rotations.append(rotation)
        translations.append(translation)
        subspaces.append(subspace)
        velocities.append(velocity)
    return _Kinematics(rotations, translations, subspaces, velocities)


def _motion_to_child(motion: Any, rotation: Any, translation: Any) -> cs.SX:
    """liMi.actInv on a spatial motion (v, ω) of the parent's frame."""
    linear, angular = motion[:3], motion[3:]
    return cs.vertcat(rotation.T @ (linear - cs.cross(translation, angular)), rotation.T @ angular)


def _symmetric(entry: Any) -> cs.SX:
    """The symmetric matrix whose upper triangle is ``entry(i, j)`` (i <= j), mirrored below: each distinct entry
    is computed once."""
    upper = {(i, j): entry(i, j) for i in range(6) for j in range(i, 6)}
    return cs.vertcat(*[cs.horzcat(*[upper[min(i, j), max(i, j)] for j in range(6)]) for i in range(6)])


def _spatial_inertia(parameters: Any) -> cs.SX:
    """The 6x6 spatial inertia in the joint frame from (m, c, I_c) (Pinocchio's ``Inertia.matrix()``):
    ``[[m I, -m ĉ], [m ĉ, I_c - m ĉ ĉ]]``."""
    mass, com, tensor = parameters[0], parameters[1:4], parameters[4:10]
    inertia_com = cs.vertcat(
        cs.horzcat(tensor[0], tensor[1], tensor[3]),
        cs.horzcat(tensor[1], tensor[2], tensor[4]),
        cs.horzcat(tensor[3], tensor[4], tensor[5]),
    )
    coupling = mass * _skew(com)  # m ĉ
    # ĉ ĉ = c cᵀ - |c|² I, symmetric: its upper triangle, mirrored.
    square = com[0] * com[0] + com[1] * com[1] + com[2] * com[2]
    rotational = [[inertia_com[i, j] - mass * (com[i] * com[j] - (square if i == j else 0.0)) for j in range(3)]
                  for i in range(3)]  # fmt: skip

    def entry(i: int, j: int) -> Any:
        if j < 3:
            return mass if i == j else 0.0
        if i < 3:
            return -coupling[i, j - 3]
        return rotational[min(i, j) - 3][max(i, j) - 3]

    return _symmetric(entry)


def _inertia_to_parent(inertia: Any, rotation: Any, translation: Any) -> cs.SX:
    """A symmetric spatial inertia of joint i's frame expressed in its parent's frame (liMi.act), by blocks.

    With ``I = [[A, B], [Bᵀ, D]]`` and R, t of liMi, the rotated blocks ``A_r = R A Rᵀ``, ``B_r = R B Rᵀ``,
    ``D_r = R D Rᵀ`` and ``P = [t]x``: ``[[A_r, B_r - A_r P], [P A_r + B_rᵀ, D_r + P B_r + (P B_r)ᵀ - P A_r P]]``
    (Pinocchio's ``SE3actOn`` of a 6x6 matrix). Only the upper triangles of the symmetric blocks are formed.
    """
    a_block, b_block, d_block = inertia[:3, :3], inertia[:3, 3:], inertia[3:, 3:]

    def rotate(block: Any, symmetric: bool) -> list[list[Any]]:
        left = rotation @ block
        out: list[list[Any]] = [[None] * 3 for _ in range(3)]
        for i in range(3):
            for j in range(i if symmetric else 0, 3):
                out[i][j] = left[i, 0] * rotation[j, 0] + left[i, 1] * rotation[j, 1] + left[i, 2] * rotation[j, 2]
                if symmetric:
                    out[j][i] = out[i][j]
        return out

    a_r, b_r, d_r = rotate(a_block, True), rotate(b_block, False), rotate(d_block, True)
    t = [translation[0], translation[1], translation[2]]

    def skew_times(matrix: list[list[Any]]) -> list[list[Any]]:  # P X, column by column: t x X[:, j]
        columns = [[matrix[0][j], matrix[1][j], matrix[2][j]] for j in range(3)]
        crossed = [[t[1] * c[2] - t[2] * c[1], t[2] * c[0] - t[0] * c[2], t[0] * c[1] - t[1] * c[0]] for c in columns]
        return [[crossed[j][i] for j in range(3)] for i in range(3)]

    pa = skew_times(a_r)
    lower = [[pa[i][j] + b_r[j][i] for j in range(3)] for i in range(3)]  # P A_r + B_rᵀ, the lower-left block
    pb = skew_times(b_r)
    skew = [[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]]

    def entry(i: int, j: int) -> Any:
        if i < 3 and j < 3:
            return a_r[i][j]
        if i < 3:
            return lower[j - 3][i]  # B' = (lower)ᵀ
        r, c = i - 3, j - 3  # P A_r P, entry (r, c) = sum_k (P A_r)_rk P_kc
        pap = pa[r][0] * skew[0][c] + pa[r][1] * skew[1][c] + pa[r][2] * skew[2][c]
        return d_r[r][c] + pb[r][c] + pb[c][r] - pap

    return _symmetric(entry)


def _inertia_times_motion(parameters: Any, velocity: Any) -> cs.SX:
    """The momentum I v of a link [N s, N m s] from (m, c, I_c): ``f = m (v - c x ω)``, ``n = I_c ω + c x f``
    (Pinocchio's ``Inertia * Motion``)."""
    mass, com, tensor = parameters[0], parameters[1:4], parameters[4:10]
    linear, angular = velocity[:3], velocity[3:]
    inertia_com = cs.vertcat(
        cs.horzcat(tensor[0], tensor[1], tensor[3]),
        cs.horzcat(tensor[1], tensor[2], tensor[4]),
        cs.horzcat(tensor[3], tensor[4], tensor[5]),
    )
    force = mass * (linear - cs.cross(com, angular))
    return cs.vertcat(force, inertia_com @ angular + cs.cross(com, force))


def articulated_body_accelerations(
    model: pin.Model, q: cs.SX, qdot: cs.SX, tau: cs.SX, inertias: cs.SX, armature: cs.SX
) -> cs.SX:
    """Joint accelerations q̈ = M(q)⁻¹ (τ - C(q, q̇) q̇ - g(q)) [rad/s^2], (n,), by the articulated-body algorithm.

    The steps of Pinocchio's ``aba``: per joint ``U = I^A S``, ``D⁻¹ = 1 / (Sᵀ U + armature)``, ``u = τ - Sᵀ p^A``;
    the parent receives ``I^A - U D⁻¹ Uᵀ`` and ``p^A + I^a c + U D⁻¹ u``; then ``q̈ = D⁻¹ u - (U D⁻¹)ᵀ a``.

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
        parameters = inertias[k, :].T
        momentum = _inertia_times_motion(parameters, velocity)
        articulated.append(_spatial_inertia(parameters))
        bias.append(
            cs.vertcat(
                cs.cross(angular, momentum[:3]), cs.cross(angular, momentum[3:]) + cs.cross(linear, momentum[:3])
            )
        )  # p_i = v_i x* (I_i v_i)
    projected: list[Any] = [None] * n
    pivots_inverse: list[Any] = [None] * n
    forces: list[Any] = [None] * n
    for k in range(n - 1, -1, -1):
        subspace = kin.subspace[k]
        projected[k] = articulated[k] @ subspace  # U = I^A S
        pivots_inverse[k] = 1.0 / (subspace.T @ projected[k] + armature[k])  # D⁻¹
        forces[k] = tau[k] - subspace.T @ bias[k]  # u = τ - Sᵀ p^A
        parent = chain[k].parent
        if parent > 0:
            scaled = projected[k] * pivots_inverse[k]  # U D⁻¹
            inertia = articulated[k]
            reduced = _symmetric(lambda i, j, a=inertia, s=scaled, u=projected[k]: a[i, j] - s[i] * u[j])
            carried = bias[k] + reduced @ velocity_products[k] + scaled * forces[k]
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
        acceleration = _motion_to_child(previous, kin.rotation[k], kin.translation[k]) + velocity_products[k]
        scaled = projected[k] * pivots_inverse[k]
        qddot_k = pivots_inverse[k] * forces[k] - scaled.T @ acceleration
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


def gravity_torques(model: pin.Model, q: cs.SX, inertias: cs.SX) -> cs.SX:
    """Gravity torques g(q) [N m], (n,), chapter Eq. (8): Newton-Euler at q̇ = q̈ = 0 (Featherstone 2008, Table 5.1).

    The base accelerates by -g (the gravity as a fictitious acceleration); per joint ``a_i = ⁱX_λ a_λ``
    and ``f_i = I_i a_i``; backwards ``τ_i = S_iᵀ f_i`` and the parent receives ``ˡX_i* f_i``. The armature
    does not enter (it multiplies q̈ = 0).

    Args:
        model: Pinocchio model of a fixed-base chain (structure and gravity are taken as constants).
        q: Joint positions [rad], (n,) casadi SX.
        inertias: Link inertial parameters, (n, 10) SX (see :func:`inertia_parameters`).
    """
    chain = chain_structure(model)
    n = len(chain)
    kin = _forward_kinematics(chain, q, cs.SX.zeros(n))
    gravity = model.gravity
    base_acceleration = -cs.vertcat(cs.DM(gravity.linear), cs.DM(gravity.angular))
    accelerations: list[Any] = []
    forces: list[Any] = []
    for k, joint in enumerate(chain):
        previous = base_acceleration if joint.parent == 0 else accelerations[joint.parent - 1]
        acceleration = _motion_to_child(previous, kin.rotation[k], kin.translation[k])
        accelerations.append(acceleration)
        forces.append(_inertia_times_motion(inertias[k, :].T, acceleration))
    torques: list[Any] = [None] * n
    for k in range(n - 1, -1, -1):
        torques[k] = kin.subspace[k].T @ forces[k]
        parent = chain[k].parent
        if parent > 0:
            rotation, translation = kin.rotation[k], kin.translation[k]
            force = rotation @ forces[k][:3]
            forces[parent - 1] = forces[parent - 1] + cs.vertcat(
                force, cs.cross(translation, force) + rotation @ forces[k][3:]
            )
    return cs.vertcat(*torques)
