"""Frozen plants: everything the loop at a configuration holds that does not depend on the gains
(docs/theory.md §15.1–§15.2), built once per arm and configuration and shared by every gain set checked there.

**Plant** (at q*): ``M(q*) δq̈ = δτ − G(q*) δq − B δq̇`` with M from Pinocchio's CRBA (armature included),
G = ∂g/∂q (Pinocchio's gravity derivatives) and B the robot file's viscous friction. Per drive tick the
torque is held (ZOH) and the plant is discretised exactly (matrix exponential), or, for comparison with the
simulator, by its semi-implicit Euler.

**Case B** (velocity mode): the drives' PI (``e = u − q̇``, ``I += K_i dt e``, ``u_drive = K_p e + I``) and
current-loop lag at the tick, the speed command u held; the ticks of one RMRC period are lifted into
``x⁺ = Φ x + Γ u`` with x = [δq, δq̇, I, τ]. The drives' own loop (the command held) is a breaking point of its
own, the drive torque at the tick: it depends on the drives and the arm only.

**Case A** (torque mode): the torque reference r held over one PI period and passed through the current-loop
lag at each tick, lifted into ``x⁺ = Φ x + Γ r`` with x = [δq, δq̇, τ]. The inner loop's architecture (the gain
set's ``inner_loop.architecture``, docs/theory.md §16) adds the controller model's terms, linearised at q*
(:mod:`.model_terms`, docs/theory.md A3): the nominal model's gravity stiffness Ŝ = ∂ĝ/∂q, the inertia schedule
D̂(q*) and the gravity residual g − ĝ. The controller model is the nominal arm's, also on a perturbed arm: the
plants are keyed by the architecture and the model (:class:`PlantKey`), never shared between them.

:meth:`FrozenPlant.close` adds the gains (:mod:`.loop`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ...architecture import loop_architecture, uses_model
from ...emulator import DriveSettings
from ...errors import InputError
from ...gains import GainSet
from ...model import ArmModel, pseudo_inverse
from ...robot import Robot
from ...task import Task
from .model_terms import controller_model_id, model_terms
from .options import Case, Integration, VerifyOptions

if TYPE_CHECKING:
    from .loop import BreakingPoint, FrozenLoop


@dataclass(frozen=True)
class PlantKey:
    """What a frozen plant depends on besides the arm and the configuration (hashable: plants are cached by it).

    Attributes:
        case: ``A`` torque mode or ``B`` velocity mode.
        integration, friction: As :class:`~.options.VerifyOptions`.
        drive: The arm's drives: tick, PI (one gain per joint in velocity mode) and current-loop lag
            (:meth:`~.options.VerifyOptions.drives_for`).
        controller_period_s: The RMRC period [s].
        inner_period_s: The PI period in torque mode [s] (None in velocity mode: the drives' PI runs at the tick).
        joint_range_rad: The secondary task's joint ranges Δ_i [rad] (Eq. (55)), None without a secondary task.
        architecture: The torque-mode inner loop the plant is built for (``pi`` in velocity mode: the drives' PI
            has no model), docs/theory.md §16.
        controller_model: What identifies the controller's nominal model
            (:func:`~.model_terms.controller_model_id`) for an architecture with a model; None: each checked arm is
            its own controller model (or ``pi``, which has none).
    """

    case: Case
    integration: Integration
    friction: bool
    drive: DriveSettings
    controller_period_s: float
    inner_period_s: float | None
    joint_range_rad: tuple[float, ...] | None
    architecture: str = "pi"
    controller_model: str | None = None

    @classmethod
    def of(
        cls, options: VerifyOptions, gains: GainSet, task: Task, *, model: Robot | None = None,
        robot: Robot | None = None,
    ) -> PlantKey:  # fmt: skip
        """The key of the plants of ``robot`` that check ``gains`` on ``task``, the inner loop's model terms computed
        with the controller model ``model`` (None: each checked arm is its own; :func:`build_plants`).

        The drives are ``robot``'s (:meth:`~.options.VerifyOptions.drives_for`; ``model``'s when ``robot`` is not
        given): plants of arms with other drives have other keys. With neither, the given
        :attr:`~.options.VerifyOptions.drive_settings`, else the emulator's (the PA10's seven drives).
        """
        ranges = None if task.secondary is None else tuple(float(r) for r in task.secondary.joint_range_rad)
        architecture = loop_architecture(options.case, gains)
        identity = controller_model_id(model) if model is not None and uses_model(architecture) else None
        arm = robot if robot is not None else model
        drive = options.drives_for(arm) if arm is not None else (options.drive_settings or DriveSettings())
        return cls(
            options.case, options.integration, options.friction, drive, float(gains.controller_period_s),
            float(gains.inner_period_s) if options.case == "A" else None, ranges, architecture, identity,
        )  # fmt: skip


def readonly(array: np.ndarray) -> np.ndarray:
    """``array`` made contiguous (copied only if it is not) and read-only, for the frozen objects of the package."""
    array = np.ascontiguousarray(array)
    array.setflags(write=False)
    return array


def ticks_per(period_s: float, dt: float, what: str) -> int:
    """The whole number of drive ticks ``dt`` [s] in ``period_s`` [s] (else :class:`InputError` naming ``what``)."""
    ticks = round(period_s / dt)
    if ticks < 1 or abs(ticks * dt - period_s) > 1e-9 * max(1.0, period_s):
        raise InputError(what, period_s, f"a whole number of drive ticks of {dt:g} s")
    return ticks


@dataclass(frozen=True, eq=False)
class FrozenPlant:
    """The gain-independent part of the loop at one configuration (see the module docstring). Arrays read-only.

    Attributes:
        q: The configuration [rad], (n,).
        key: What the plant was built for.
        mass_matrix: M(q) [kg m²], (n, n).
        gravity_stiffness: G = ∂g/∂q [N m/rad], (n, n).
        jacobian: The analytic task Jacobian J [SI/rad], (m, n); pseudo_inverse: J†, (n, m).
        null_space_direction: ``N ∂q̇0/∂q`` per unit λ, ``(I − J†J) diag(−2/Δ_i²)`` [1/rad²·rad = 1/rad], (n, n)
            (zeros without a secondary task, and exactly zero on an arm without a null space, n = m); the
            null-space term of Eq. (13) with Eq. (55) is λ times it.
        frame_period_s: The period of one frame [s]: the RMRC period (case B) or the PI period (case A).
        frames_per_rmrc: PI frames per RMRC period (case A; 1 in case B).
        transition, frame_input: Φ and Γ of one frame, ``x⁺ = Φ x + Γ u`` (u the held speed command, case B,
            or torque reference, case A), (N_x, N_x) and (N_x, n).
        disturbance_input: The effect over one frame of a torque disturbance held on the plant, (N_x, n).
        ramp_input: Case B: the effect over a frame of the command's lag behind a moving reference (a ramp in
            the held input), (N_x, n); None in case A.
        drive_loop: Case B: the drives' own loop at the tick, the command held (the drive-torque breaking point,
            which does not depend on the gains); None in case A.
        model_gravity: ĝ(q*) [N m], (n,), the controller model's gravity (zeros for ``pi``).
        gravity_residual: g(q*) − ĝ(q*) [N m], (n,): what the PI's integral carries at rest (all of g for ``pi``).
        model_stiffness: Ŝ = ∂ĝ/∂q [N m/rad], (n, n) (zeros for ``pi``), docs/theory.md A3.
        inertia_schedule: D̂(q*) = diag(M̂(q*)) [kg m²], (n,), the scheduled PI's inertias; None otherwise.
        inertia_schedule_slope: ∂d̂_j/∂q_k [kg m²/rad], (n, n), scheduled; None otherwise.
        position_feedback: P [N m/rad], (n, n): the law's torque per δq (Ŝ, plus ``diag(r/d̂) ∂d̂/∂q`` scheduled).
    """

    q: np.ndarray
    key: PlantKey
    mass_matrix: np.ndarray
    gravity_stiffness: np.ndarray
    jacobian: np.ndarray
    pseudo_inverse: np.ndarray
    null_space_direction: np.ndarray
    frame_period_s: float
    frames_per_rmrc: int
    transition: np.ndarray
    frame_input: np.ndarray
    disturbance_input: np.ndarray
    ramp_input: np.ndarray | None
    drive_loop: BreakingPoint | None
    model_gravity: np.ndarray
    gravity_residual: np.ndarray
    model_stiffness: np.ndarray
    inertia_schedule: np.ndarray | None
    inertia_schedule_slope: np.ndarray | None
    position_feedback: np.ndarray

    @property
    def n_joints(self) -> int:
        return int(self.q.size)

    @property
    def null_space_dimension(self) -> int:
        """n − m: the dimension of the null space of J (0 when n = m: no self-motion, no null-space term)."""
        return max(0, self.n_joints - int(self.jacobian.shape[0]))

    @property
    def architecture(self) -> str:
        """The inner-loop architecture the plant is built for (:attr:`PlantKey.architecture`)."""
        return self.key.architecture

    @property
    def loop_stiffness(self) -> np.ndarray:
        """The stiffness the loop sees [N m/rad], (n, n): G − P (G for ``pi``, G − Ŝ for ``pi+gravity``),
        docs/theory.md A3."""
        return self.gravity_stiffness - self.position_feedback

    def effective_gains(self, gains: GainSet) -> tuple[np.ndarray, np.ndarray]:
        """The PI's gains at q* [N m s/rad], [N m/rad], (n,) each: the set's, or D̂(q*) ω and D̂(q*) ωα when
        scheduled (docs/theory.md A2)."""
        Kp, Ki = gains.joint_gains(self.n_joints)
        if self.inertia_schedule is None:
            return Kp, Ki
        return self.inertia_schedule * Kp, self.inertia_schedule * Ki

    def null_space_part(self, gains: GainSet) -> np.ndarray:
        """The null-space term of Eq. (13) with Eq. (55), linearised as at an equilibrium: ``λ N ∂q̇0/∂q``, (n, n).

        The other part, ``(∂N/∂q) q̇0(q*)``, exists only because q* is not where the secondary task is at rest:
        it is the drift of a moving operating point, dropped like the velocity-dependent terms
        (docs/theory.md §15.2). What remains is the self-motion's own decay, about 2λ/Δ² [1/s].
        """
        if gains.null_space_gain <= 0:
            return np.zeros_like(self.null_space_direction)
        return gains.null_space_gain * self.null_space_direction

    def gain_part(self, gains: GainSet) -> np.ndarray:
        """``−J† K J`` of the linearised RMRC, Eq. (13) at ``x_d = h(q*)`` [1/s], (n, n)."""
        return -self.pseudo_inverse @ gains.K @ self.jacobian

    def close(self, gains: GainSet, gain_scale: float = 1.0) -> FrozenLoop:
        """The closed loop per RMRC period with ``gains`` (K scaled by ``gain_scale``), :mod:`.loop`."""
        from .loop import close

        return close(self, gains, gain_scale)


#: Coefficients of the degree-13 Padé approximant of the exponential, and the 1-norm up to which it is accurate to
#: double precision without scaling (Higham, "The scaling and squaring method for the matrix exponential
#: revisited", SIAM J. Matrix Anal. Appl. 26 (2005), Table 2.3 and Eq. (2.4)).
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0, 129060195264000.0,
           10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0,
           1.0)  # fmt: skip
_THETA13 = 5.371920351148152


def stacked_expm(matrices: np.ndarray) -> np.ndarray:
    """The matrix exponential of each matrix of a stack (K, N, N): scaling and squaring with the degree-13 Padé
    approximant, the scaling chosen per matrix from its own 1-norm (a matrix's exponential does not depend on the
    others in the stack); the products and solves run on the whole stack at once, where ``scipy.linalg.expm``
    takes the matrices one at a time."""
    A = np.asarray(matrices, dtype=float)
    if A.shape[0] == 0:
        return A.copy()
    norms = np.abs(A).sum(axis=1).max(axis=1)
    with np.errstate(divide="ignore"):
        squarings = np.maximum(0, np.ceil(np.log2(np.maximum(norms, 1e-300) / _THETA13))).astype(int)
    A = A / (2.0**squarings)[:, None, None]
    b = _PADE13
    eye = np.broadcast_to(np.eye(A.shape[1]), A.shape)
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2 + b[1] * eye)
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * eye
    result = np.linalg.solve(V - U, V + U)
    for level in range(int(squarings.max())):
        rows = np.nonzero(squarings > level)[0]
        result[rows] = result[rows] @ result[rows]
    return result  # type: ignore[no-any-return]


def _plant_ticks(
    M: np.ndarray, G: np.ndarray, B: np.ndarray, dt: float, integration: Integration
) -> tuple[np.ndarray, np.ndarray]:
    """One tick of ``M δq̈ = δτ − G δq − B δq̇`` with δτ held, for stacks of configurations: ``p⁺ = Φ p + Γ δτ``,
    p = [δq, δq̇], ((K, 2n, 2n), (K, 2n, n)); exact (``expm``) or the simulator's semi-implicit Euler."""
    count, n = M.shape[0], M.shape[1]
    M_inv = np.linalg.inv(M)
    eye = np.broadcast_to(np.eye(n), (count, n, n))
    if integration == "exact":
        continuous = np.zeros((count, 3 * n, 3 * n))
        continuous[:, :n, n : 2 * n] = eye
        continuous[:, n : 2 * n, :n] = -M_inv @ G
        continuous[:, n : 2 * n, n : 2 * n] = -M_inv @ B
        continuous[:, n : 2 * n, 2 * n :] = M_inv
        exponential = stacked_expm(continuous * dt)
        return exponential[:, : 2 * n, : 2 * n], exponential[:, : 2 * n, 2 * n :]
    # semi-implicit Euler, as RigidBodyPlant.step: q̇⁺ = q̇ + dt M⁻¹(τ − G q − B q̇), q⁺ = q + dt q̇⁺
    velocity = np.concatenate([-dt * M_inv @ G, eye - dt * M_inv @ B], axis=2)
    position = np.concatenate([eye, np.zeros((count, n, n))], axis=2) + dt * velocity
    return np.concatenate([position, velocity], axis=1), np.concatenate([dt * dt * M_inv, dt * M_inv], axis=1)


def _lift(A: np.ndarray, B: np.ndarray, ticks: int) -> tuple[np.ndarray, np.ndarray]:
    """``x_N = A^N x_0 + (Σ A^i) B u`` for u held over ``ticks`` ticks (stacks of matrices)."""
    power = np.broadcast_to(np.eye(A.shape[-1]), A.shape).copy()
    total = np.zeros_like(B)
    for _ in range(ticks):
        total = A @ total + B
        power = A @ power
    return power, total


def _ramp_lift(A: np.ndarray, B: np.ndarray, ticks: int, dt: float) -> np.ndarray:
    """``Σ_j A^(N-1-j) B (j dt)``: the effect over a frame of an input growing as j dt at tick j."""
    total = np.zeros_like(B)
    for j in range(ticks):
        total = A @ total + B * (j * dt)
    return total


def null_space_dimension(robot: Robot) -> int:
    """The dimension of the null space of J, n − m (0 for a non-redundant arm, n = m: no self-motion, no secondary
    task term; J of full rank, as in D_q)."""
    return max(0, robot.n_joints - robot.task_dim)


def check_drives(key: PlantKey, robot: Robot) -> None:
    """That ``key``'s drives fit ``robot``: in velocity mode their PI has one gain per joint
    (:class:`~pa10_tuning.errors.InputError` otherwise; in torque mode only the tick and the lag enter), and the
    secondary task has one joint range per joint."""
    n = robot.n_joints
    drive = key.drive
    if key.case == "B" and (len(drive.velocity_kp_Nm_s_per_rad) != n or len(drive.velocity_ki_Nm_per_rad) != n):
        raise InputError("drive_settings.velocity_kp_Nm_s_per_rad", list(drive.velocity_kp_Nm_s_per_rad),
                         f"{n} gains, one per joint of {robot.name} (PlantKey.of(..., robot=) takes the arm's "
                         "drives)")  # fmt: skip
    if key.joint_range_rad is not None and len(key.joint_range_rad) != n:
        raise InputError("task.secondary.joint_range_rad", list(key.joint_range_rad),
                         f"{n} joint ranges, one per joint of {robot.name}")  # fmt: skip


def controller_model(robot: Robot, key: PlantKey, model: Robot | None) -> Robot:
    """The controller model the plants of ``robot`` with ``key`` are built with: ``model``, or ``robot`` itself;
    it must be the one the key names (:class:`~pa10_tuning.errors.InputError` otherwise)."""
    chosen = model if model is not None else robot
    if not uses_model(key.architecture):
        return chosen
    identity = controller_model_id(chosen)
    if key.controller_model is None:
        if identity != controller_model_id(robot):
            raise InputError("model", identity, "no other controller model than the checked arm: the plant key was "
                             "built for each arm to be its own (PlantKey.of(..., model=) names one)")  # fmt: skip
        return robot
    if identity != key.controller_model:
        raise InputError("model", identity, f"the controller model the plant key was built for, {key.controller_model}"
                         " (pass it as model=)")  # fmt: skip
    return chosen


def build_plants(
    robot: Robot, configurations: np.ndarray, key: PlantKey, arm: ArmModel | None = None, *,
    model: Robot | None = None, model_arm: ArmModel | None = None,
) -> list[FrozenPlant]:  # fmt: skip
    """The frozen plants of ``robot`` at ``configurations`` [rad] (K, n), computed together (one matrix
    exponential and one lift for the stack).

    Args:
        model: The controller's nominal model for the inner loop's model terms (default: ``robot`` itself); it
            must be the one ``key`` names. On a perturbed arm, pass the nominal arm.
        model_arm: Its :class:`~pa10_tuning.model.ArmModel` (default: a new one, or ``arm`` when it is ``robot``).
    """
    from .loop import BreakingPoint

    arm = arm or ArmModel(robot)
    controller = controller_model(robot, key, model)
    if model_arm is None:
        model_arm = arm if controller is robot else ArmModel(controller)
    configurations = np.atleast_2d(np.asarray(configurations, dtype=float))
    count, n = configurations.shape
    if n != robot.n_joints:
        raise InputError("configurations", list(configurations.shape), f"(K, {robot.n_joints}): one angle per joint "
                         f"of {robot.name}")  # fmt: skip
    check_drives(key, robot)
    if count == 0:
        return []
    terms = model_terms(key.architecture, arm, model_arm, configurations)
    masses, stiffness, jacobians, inverses = [], [], [], []
    for q in configurations:
        masses.append(arm.mass_matrix(q))
        stiffness.append(np.asarray(pin.computeGeneralizedGravityDerivatives(robot.model, arm.data, q)))
        jacobian = arm.analytic_jacobian(q)
        jacobians.append(jacobian)
        inverses.append(pseudo_inverse(jacobian))
    M, G, J, J_pinv = np.array(masses), np.array(stiffness), np.array(jacobians), np.array(inverses)
    friction = np.diag(robot.viscous_friction_Nm_s_per_rad) if key.friction else np.zeros((n, n))
    if key.joint_range_rad is None or null_space_dimension(robot) == 0:
        # no secondary task, or no null space (n = m: I − J†J = 0, the term of Eq. (13) is absent, not rounded)
        null_direction = np.zeros((count, n, n))
    else:
        null_direction = (np.eye(n) - J_pinv @ J) @ np.diag(-2.0 / np.asarray(key.joint_range_rad) ** 2)
    drive = key.drive
    dt = drive.velocity_period_s
    lag = 1.0 if drive.current_lag_s is None else 1.0 - math.exp(-dt / drive.current_lag_s)
    Phi_t, Gamma_t = _plant_ticks(M, G, np.broadcast_to(friction, (count, n, n)), dt, key.integration)
    eye, zero = np.eye(n), np.zeros((n, n))
    drive_loops: list[BreakingPoint | None] = [None] * count
    ramp: np.ndarray | None = None
    if key.case == "B":
        period = key.controller_period_s
        ticks = ticks_per(period, dt, "controller.period_s")
        kp = np.diag(np.asarray(drive.velocity_kp_Nm_s_per_rad, float))  # one per joint: check_drives
        ki = np.diag(np.asarray(drive.velocity_ki_Nm_per_rad, float))
        gain = kp + ki * dt  # drive output before the lag: (K_p + K_i dt)(u − q̇) + I, the integrator I⁺ = I + K_i dt e
        torque_row = np.hstack([zero, -lag * gain, lag * eye, (1 - lag) * eye])  # τ⁺ as a function of x
        torque_input = lag * gain  # ∂τ⁺/∂u
        A_t = np.zeros((count, 4 * n, 4 * n))
        A_t[:, : 2 * n, : 2 * n] = Phi_t
        A_t[:, : 2 * n] += Gamma_t @ torque_row
        A_t[:, 2 * n : 3 * n] = np.hstack([zero, -ki * dt, eye, zero])
        A_t[:, 3 * n :] = torque_row
        B_u = np.concatenate([Gamma_t @ torque_input, np.broadcast_to(np.vstack([ki * dt, torque_input]),
                                                                       (count, 2 * n, n))], axis=1)  # fmt: skip
        B_d = np.concatenate([-Gamma_t, np.zeros((count, 2 * n, n))], axis=1)  # a torque disturbance on the plant
        transition, frame_input = _lift(A_t, B_u, ticks)
        _, disturbance = _lift(A_t, B_d, ticks)
        # The command applied over frame k was computed at frame k − 1 (one frame of delay), with ẋ_d of then:
        # against the moving reference it lags by −J† a (T + j dt) at tick j, which adds like u.
        ramp = frame_input * period + _ramp_lift(A_t, B_u, ticks, dt)
        torque_in = np.concatenate([Gamma_t, np.zeros((count, 2 * n, n))], axis=1)
        A_t_ro, torque_in_ro = readonly(A_t), readonly(torque_in)
        row = readonly(np.broadcast_to(torque_row, (count, n, 4 * n)))
        drive_loops = [BreakingPoint("drive torque", A_t_ro[k], torque_in_ro[k], row[k], dt, marginal=True)
                       for k in range(count)]  # fmt: skip
        frame_period, frames = period, 1
    else:
        if key.inner_period_s is None:
            raise InputError("inner_loop.period_s", None, "the PI period of torque mode [s]")
        frame_period = key.inner_period_s
        ticks = ticks_per(frame_period, dt, "inner_loop.period_s")
        frames = max(1, round(key.controller_period_s / frame_period))
        A_t = np.zeros((count, 3 * n, 3 * n))
        A_t[:, : 2 * n, : 2 * n] = Phi_t
        A_t[:, : 2 * n, 2 * n :] = Gamma_t * (1 - lag)
        A_t[:, 2 * n :, 2 * n :] = (1 - lag) * eye
        B_r = np.concatenate([Gamma_t * lag, np.broadcast_to(lag * eye, (count, n, n))], axis=1)
        B_d = np.concatenate([-Gamma_t, np.zeros((count, n, n))], axis=1)
        transition, frame_input = _lift(A_t, B_r, ticks)
        _, disturbance = _lift(A_t, B_d, ticks)
    arrays = [readonly(a) for a in (configurations, M, G, J, J_pinv, null_direction, transition, frame_input,
                                     disturbance)]  # fmt: skip
    ramps = readonly(ramp) if ramp is not None else None
    plants = []
    for k in range(count):
        plants.append(FrozenPlant(
            arrays[0][k], key, arrays[1][k], arrays[2][k], arrays[3][k], arrays[4][k], arrays[5][k], frame_period,
            frames, arrays[6][k], arrays[7][k], arrays[8][k], None if ramps is None else ramps[k], drive_loops[k],
            terms.model_gravity[k], terms.gravity_residual[k], terms.model_stiffness[k],
            None if terms.inertia_schedule is None else terms.inertia_schedule[k],
            None if terms.inertia_schedule_slope is None else terms.inertia_schedule_slope[k],
            terms.position_feedback[k],
        ))  # fmt: skip
    return plants


class PlantCache:
    """Frozen plants built once and shared: across gain sets, constraint-generation rounds, arms and the report.

    Keyed by the arm (the :class:`~pa10_tuning.robot.Robot` object itself), the controller model (the object, as
    the arm), the :class:`PlantKey` (which names the architecture and the model) and the configuration's bytes.
    It also keeps, per plant, results that depend on the plant alone (the drive-torque margins, :meth:`fixed`), so
    that they are computed once per arm. The caller owns the cache: nothing is kept between calls that do not share
    one.
    """

    def __init__(self) -> None:
        self._plants: dict[tuple[Robot, Robot, PlantKey, bytes], FrozenPlant] = {}
        self._arms: dict[Robot, ArmModel] = {}
        self._fixed: dict[tuple[FrozenPlant, str], Any] = {}

    def arm(self, robot: Robot) -> ArmModel:
        """The arm model of ``robot`` (one per robot)."""
        if robot not in self._arms:
            self._arms[robot] = ArmModel(robot)
        return self._arms[robot]

    def plants(
        self, robot: Robot, configurations: np.ndarray | Sequence[np.ndarray], key: PlantKey, *,
        model: Robot | None = None,
    ) -> list[FrozenPlant]:  # fmt: skip
        """The plants at ``configurations`` [rad] (K, n), building the missing ones together; ``model``: the
        controller's nominal model (default: ``robot`` itself; it must be the one ``key`` names)."""
        configurations = np.atleast_2d(np.asarray(configurations, dtype=float))
        controller = controller_model(robot, key, model) if uses_model(key.architecture) else robot
        keys = [(robot, controller, key, np.ascontiguousarray(q).tobytes()) for q in configurations]
        missing: dict[tuple[Robot, Robot, PlantKey, bytes], int] = {}
        for i, k in enumerate(keys):
            if k not in self._plants and k not in missing:
                missing[k] = i
        if missing:
            built = build_plants(robot, configurations[list(missing.values())], key, self.arm(robot),
                                 model=controller, model_arm=self.arm(controller))  # fmt: skip
            for k, plant in zip(missing, built, strict=True):
                self._plants[k] = plant
        return [self._plants[k] for k in keys]

    def fixed(self, plant: FrozenPlant, what: str) -> Any:
        """A result kept for ``plant`` under ``what`` (None if none)."""
        return self._fixed.get((plant, what))

    def keep(self, plant: FrozenPlant, what: str, result: Any) -> None:
        """Keep a result that depends on ``plant`` alone."""
        self._fixed[(plant, what)] = result

    def __len__(self) -> int:
        return len(self._plants)


def frozen_loop(
    robot: Robot, gains: GainSet, task: Task, q: np.ndarray, options: VerifyOptions, *, gain_scale: float = 1.0,
    arm: ArmModel | None = None, model: Robot | None = None,
) -> FrozenLoop:  # fmt: skip
    """The lifted closed loop at the frozen configuration ``q`` [rad] with K scaled by ``gain_scale`` (one plant
    built and closed; to check many gain sets at the same configurations, keep the plants: :class:`PlantCache`);
    ``model``: the controller's nominal model (default: ``robot`` itself)."""
    key = PlantKey.of(options, gains, task, model=model, robot=robot)
    plant = build_plants(robot, np.asarray(q, dtype=float)[None, :], key, arm, model=model)[0]
    return plant.close(gains, gain_scale)
