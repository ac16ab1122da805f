"""The closed loop per RMRC period at a frozen configuration, and its breaking points (docs/theory.md §15.2–§15.3).

**Case B** (velocity mode): the RMRC's speed command, computed from frame k's state, is latched at frame k + 1
and held: ``z = [x, u]``, ``x⁺ = Φ x + Γ u``, ``u⁺ = L δq`` with the linearised RMRC ``L = −J†K J + N ∂q̇0/∂q``
(Eq. (13) with the null-space term of Eq. (55) as at an equilibrium).

**Case A** (torque mode): per PI frame the torque computed from the state measured at frame k is latched at
frame k + 1: ``τ_{k+1} = K_p ṽ_k + K_i ξ_k``, ``ξ_{k+1} = ξ_k + T ṽ_k``, ``ṽ_k = v_k − q̇_k``, with
``v_k = L δq_k`` computed at the first frame of each RMRC period and held over its ``F`` frames
(``F = frames_per_rmrc``, the PI faster than the RMRC when F > 1): ``A = H^{F−1} U`` with U the frame that
updates v and H the frames that hold it. With the controller model's terms (docs/theory.md A3) every frame's
torque is ``τ_{k+1} = P δq_k + K_p' ṽ_k + K_i' ξ_k``: P the plant's :attr:`~.plant.FrozenPlant.position_feedback`
(Ŝ = ∂ĝ/∂q, plus the inertia schedule's term), K_p', K_i' its :meth:`~.plant.FrozenPlant.effective_gains`
(D̂(q*) ω, D̂(q*) ωα when scheduled); the model is evaluated at the measured q of frame k, as the runtime
controller does. A plant is closed only with a gain set of the architecture it was built for.

**Breaking points.** A breaking point has n channels (one per joint). Each is described by the closed loop A it
lives in, the column b_i where the channel's signal enters and the row c_i that computes it: opening channel i
leaves ``A_open = A − b_i c_i`` and the return ratio ``L_i(z) = −c_i (zI − A_open)⁻¹ b_i``; all n opened at
once give the MIMO return ratio ``L(z) = −C (zI − A_open)⁻¹ B``. They are:

* ``velocity command`` (both cases): the RMRC's output v at the RMRC period. In case A with F > 1 this is the
  lifted breaking point: the input held over the F frames of one RMRC period, through the PI loop lifted over
  them (``B = H^{F−1} G_v``, G_v the frame's input matrix for v).
* ``joint torque`` (case A): the PI's torque at the frame. With F > 1 the loop is periodic at the frame, so
  this point is taken with the RMRC's output held (the slower outer loop open), as case B's drive torque; the
  PI's integral and the position it stiffens then keep a mode on the unit circle whatever the gain (marginal).
* ``drive torque`` (case B): the drive's torque at the tick with the speed command held (the outer loop
  open); it depends on the drives and the arm only (:attr:`~.plant.FrozenPlant.drive_loop`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ...architecture import loop_architecture
from ...errors import InputError
from ...gains import GainSet
from .plant import FrozenPlant, readonly


@dataclass(frozen=True, eq=False)
class BreakingPoint:
    """One breaking point of a closed loop (module docstring).

    Attributes:
        name: ``velocity command``, ``joint torque`` or ``drive torque``.
        A: The closed loop it lives in, (N, N).
        B: Where the channels' signals enter, (N, n); C: what the loop computes for them, (n, N).
        period_s: The sampling period of that loop [s].
        marginal: The loop keeps modes on the unit circle whatever the channel's gain (the drive loop with the
            command held: the integrators and the positions they stiffen); they do not count as instability.
    """

    name: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    period_s: float
    marginal: bool = False

    @property
    def channels(self) -> int:
        return int(self.B.shape[1])

    def opened(self, channel: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A_open, b, c)`` with channel ``channel`` (0-based) opened and the others closed:
        ``A = A_open + b c`` and ``L(z) = −c (zI − A_open)⁻¹ b``."""
        b, c = self.B[:, channel].copy(), self.C[channel].copy()
        return self.A - np.outer(b, c), b, c


@dataclass(frozen=True, eq=False)
class FrozenLoop:
    """The loop at one frozen configuration: ``z_{k+1} = A z_k`` per RMRC period.

    Attributes:
        plant: The frozen plant it closes.
        A: Closed-loop matrix per RMRC period, (N, N).
        period_s: The RMRC period [s].
        blocks: Name → slice of the state vector (``q``, ``qdot``, ``integrator``/``xi``, ``torque``, ...).
        breaking_points: Name → :class:`BreakingPoint`.
        task_error: (m, N) map from the state to x̃ = −J δq.
        disturbance: Name → (N, k) input matrices of the prediction: ``acceleration`` (the task's reference
            acceleration, (N, m)) and ``torque`` (a torque disturbance held over a frame, (N, n)).
        null_space_gain_part: The linearised null-space term λ N ∂q̇0/∂q, (n, n).
        gain_part: −J†K J (K scaled), (n, n).
    """

    plant: FrozenPlant
    A: np.ndarray
    period_s: float
    blocks: dict[str, slice]
    breaking_points: dict[str, BreakingPoint]
    task_error: np.ndarray
    disturbance: dict[str, np.ndarray]
    null_space_gain_part: np.ndarray
    gain_part: np.ndarray

    @property
    def q(self) -> np.ndarray:
        return self.plant.q

    @property
    def jacobian(self) -> np.ndarray:
        return self.plant.jacobian


def close(plant: FrozenPlant, gains: GainSet, gain_scale: float = 1.0) -> FrozenLoop:
    """The closed loop of ``plant`` with ``gains``, K scaled by ``gain_scale`` (module docstring)."""
    return close_many([plant], gains, gain_scale)[0]


def close_many(plants: Sequence[FrozenPlant], gains: GainSet, gain_scale: float = 1.0) -> list[FrozenLoop]:
    """The closed loops of ``plants`` (one key, any number of configurations) with ``gains``, assembled for the
    whole stack at once (module docstring); each loop's arrays are read-only views of the stacks."""
    if not plants:
        return []
    key = plants[0].key
    if any(p.key is not key and p.key != key for p in plants):
        raise InputError("plants", next(p.key for p in plants if p.key != key), f"frozen plants built for {key}")
    architecture = loop_architecture(key.case, gains)
    if architecture != key.architecture:
        raise InputError(
            f"{gains.source or gains.name}: inner_loop.architecture", architecture,
            f"{key.architecture}, the architecture the frozen plants were built for (build plants for "
            f"{architecture}: PlantKey.of with this gain set)",
        )  # fmt: skip
    stack = _PlantStack.of(plants)
    gain_part = -gain_scale * (stack.pseudo_inverse @ gains.K @ stack.jacobian)  # −J†K J, Eq. (13)
    if gains.null_space_gain > 0:
        null_part = gains.null_space_gain * stack.null_space_direction
    else:
        null_part = np.zeros_like(stack.null_space_direction)
    if plants[0].key.case == "A":
        return _torque_modes(plants, stack, gains, gain_part, null_part)
    return _velocity_modes(plants, stack, gain_part, null_part)


def _velocity_mode(plant: FrozenPlant, gains: GainSet, gain_part: np.ndarray, null_part: np.ndarray) -> FrozenLoop:
    """Case B at one plant with the given RMRC parts ``−J†K J`` and ``λ N ∂q̇0/∂q``, (n, n)."""
    return _velocity_modes([plant], _PlantStack.of([plant]), gain_part[None], null_part[None])[0]


def _torque_mode(plant: FrozenPlant, gains: GainSet, gain_part: np.ndarray, null_part: np.ndarray) -> FrozenLoop:
    """Case A at one plant with the given RMRC parts ``−J†K J`` and ``λ N ∂q̇0/∂q``, (n, n)."""
    return _torque_modes([plant], _PlantStack.of([plant]), gains, gain_part[None], null_part[None])[0]


@dataclass(frozen=True, eq=False)
class _PlantStack:
    """The gain-independent arrays of several frozen plants, stacked along a first axis (K, ...)."""

    mass_matrix: np.ndarray
    jacobian: np.ndarray
    pseudo_inverse: np.ndarray
    null_space_direction: np.ndarray
    transition: np.ndarray
    frame_input: np.ndarray
    disturbance_input: np.ndarray
    ramp_input: np.ndarray | None
    position_feedback: np.ndarray
    inertia_schedule: np.ndarray | None

    @classmethod
    def of(cls, plants: Sequence[FrozenPlant]) -> _PlantStack:
        def stacked(name: str) -> np.ndarray:
            return np.array([getattr(p, name) for p in plants])

        ramps = [p.ramp_input for p in plants]
        schedules = [p.inertia_schedule for p in plants]
        return cls(
            stacked("mass_matrix"), stacked("jacobian"), stacked("pseudo_inverse"), stacked("null_space_direction"),
            stacked("transition"), stacked("frame_input"), stacked("disturbance_input"),
            None if any(r is None for r in ramps) else np.array(ramps), stacked("position_feedback"),
            None if any(d is None for d in schedules) else np.array(schedules),
        )  # fmt: skip


def _velocity_modes(
    plants: Sequence[FrozenPlant], stack: _PlantStack, gain_part: np.ndarray, null_part: np.ndarray
) -> list[FrozenLoop]:
    """Case B: z = [x, u] per RMRC period, x = [δq, δq̇, I, τ]."""
    count, m, n = stack.jacobian.shape
    L = gain_part + null_part
    size = 5 * n
    A = np.zeros((count, size, size))
    A[:, : 4 * n, : 4 * n] = stack.transition
    A[:, : 4 * n, 4 * n :] = stack.frame_input
    A[:, 4 * n :, :n] = L
    A = readonly(A)
    command = np.zeros((size, n))
    command[4 * n :] = np.eye(n)
    command = readonly(command)
    blocks = {"q": slice(0, n), "qdot": slice(n, 2 * n), "integrator": slice(2 * n, 3 * n),
              "torque": slice(3 * n, 4 * n), "command": slice(4 * n, 5 * n)}  # fmt: skip
    ramp = stack.ramp_input if stack.ramp_input is not None else np.zeros_like(stack.frame_input)
    acceleration = np.zeros((count, size, m))
    acceleration[:, : 4 * n] = stack.disturbance_input @ (stack.mass_matrix @ stack.pseudo_inverse)
    acceleration[:, : 4 * n] -= ramp @ stack.pseudo_inverse
    torque = np.zeros((count, size, n))
    torque[:, : 4 * n] = stack.disturbance_input
    task_error = np.zeros((count, m, size))
    task_error[:, :, :n] = -stack.jacobian
    acceleration, torque, task_error = readonly(acceleration), readonly(torque), readonly(task_error)
    null_part, gain_part = readonly(null_part), readonly(gain_part)
    loops = []
    for k, plant in enumerate(plants):
        A_k = A[k]  # one view: the loop and its breaking point share it (and so their eigen-decomposition)
        points = {"velocity command": BreakingPoint("velocity command", A_k, command, A_k[4 * n :],
                                                    plant.frame_period_s)}  # fmt: skip
        if plant.drive_loop is not None:
            points["drive torque"] = plant.drive_loop
        disturbance = {"acceleration": acceleration[k], "torque": torque[k]}
        loops.append(FrozenLoop(plant, A_k, plant.frame_period_s, blocks, points, task_error[k], disturbance,
                                null_part[k], gain_part[k]))  # fmt: skip
    return loops


def _torque_modes(
    plants: Sequence[FrozenPlant], stack: _PlantStack, gains: GainSet, gain_part: np.ndarray, null_part: np.ndarray
) -> list[FrozenLoop]:
    """Case A: z = [x, r, ξ] per RMRC period, x = [δq, δq̇, τ], and the held RMRC output v when the PI runs
    faster than the RMRC (F > 1 frames per RMRC period)."""
    if not gains.inner_gains_known:
        raise InputError("case", "A", "known PI gains for torque mode (the gain file has none): use case B")
    count, m, n = stack.jacobian.shape
    L = gain_part + null_part
    Kp_vector, Ki_vector = gains.joint_gains(n)
    if stack.inertia_schedule is not None:  # D̂(q*) ω and D̂(q*) ωα, docs/theory.md A2
        Kp_vector, Ki_vector = stack.inertia_schedule * Kp_vector, stack.inertia_schedule * Ki_vector
    Kp = Kp_vector[..., :, None] * np.eye(n)  # (n, n), or (K, n, n) when scheduled
    Ki = Ki_vector[..., :, None] * np.eye(n)
    feedback = stack.position_feedback  # P δq_k in the frame's torque, docs/theory.md A3
    T, frames = plants[0].frame_period_s, plants[0].frames_per_rmrc
    eye = np.eye(n)
    size = 6 * n if frames > 1 else 5 * n
    x, r, xi = slice(0, 3 * n), slice(3 * n, 4 * n), slice(4 * n, 5 * n)
    held = slice(5 * n, 6 * n) if frames > 1 else slice(5 * n, 5 * n)

    def frame(velocity: np.ndarray, dimension: int) -> np.ndarray:
        """One PI frame on the first ``dimension`` states, the speed reference v = ``velocity`` @ z, for the stack
        ((K, n, dimension) → (K, dimension, dimension))."""
        F = np.zeros((count, dimension, dimension))
        F[:, x, x] = stack.transition
        F[:, x, r] = stack.frame_input
        speed_error = velocity.copy()
        speed_error[:, :, n : 2 * n] -= eye  # ṽ = v − q̇
        F[:, r] = Kp @ speed_error
        F[:, r, :n] += feedback
        F[:, r, xi] += Ki
        F[:, xi] = T * speed_error
        F[:, xi, xi] += eye
        return F

    rmrc = np.zeros((count, n, size))
    rmrc[:, :, :n] = L
    update = frame(rmrc, size)
    if frames > 1:
        update[:, held] = rmrc
        holding = np.zeros((count, n, size))
        holding[:, :, held] = eye
        hold = frame(holding, size)
        hold[:, held] = holding
        lead = np.linalg.matrix_power(hold, frames - 1)
        A = lead @ update
    else:
        hold = lead = np.broadcast_to(np.eye(size), (count, size, size))
        A = update
    A = readonly(A)
    # the velocity command: v enters the frame that updates it (r through K_p, ξ through T, and the held copy)
    enters = np.zeros((count, size, n))
    enters[:, r] = Kp
    enters[:, xi] = T * eye
    if frames > 1:
        enters[:, held] = eye
    velocity_in = readonly(lead @ enters) if frames > 1 else readonly(enters)
    rmrc = readonly(rmrc)
    if frames == 1:
        torque_in = np.zeros((size, n))
        torque_in[r] = eye
        torque_in = readonly(torque_in)
        inner = None
    else:  # the PI loop at its frame with the RMRC's output held (zero as a deviation): the outer loop open
        inner = readonly(frame(np.zeros((count, n, 5 * n)), 5 * n))
        torque_in = np.zeros((5 * n, n))
        torque_in[r] = eye
        torque_in = readonly(torque_in)
    blocks = {"q": slice(0, n), "qdot": slice(n, 2 * n), "torque": slice(2 * n, 3 * n), "command": r, "xi": xi}
    if frames > 1:
        blocks["velocity"] = held
    torque_input = np.zeros((count, size, n))
    torque_input[:, x] = stack.disturbance_input
    per_period = torque_input.copy()
    if frames > 1:
        power = torque_input
        for _ in range(frames - 1):
            power = hold @ power
            per_period = per_period + power
    acceleration = readonly(per_period @ (stack.mass_matrix @ stack.pseudo_inverse))
    per_period = readonly(per_period)
    task_error = np.zeros((count, m, size))
    task_error[:, :, :n] = -stack.jacobian
    task_error = readonly(task_error)
    null_part, gain_part = readonly(null_part), readonly(gain_part)
    loops = []
    for k, plant in enumerate(plants):
        A_k = A[k]  # one view: the loop and its breaking points share it (and so their eigen-decomposition)
        velocity = BreakingPoint("velocity command", A_k, velocity_in[k], rmrc[k], frames * T)
        if inner is None:
            torque = BreakingPoint("joint torque", A_k, torque_in, A_k[r], T)
        else:  # ξ + δq is kept whatever the gain, as the drives' I + K_i δq
            torque = BreakingPoint("joint torque", inner[k], torque_in, inner[k, r], T, marginal=True)
        loops.append(FrozenLoop(plant, A_k, frames * T, blocks, {"joint torque": torque, "velocity command": velocity},
                                task_error[k], {"acceleration": acceleration[k], "torque": per_period[k]},
                                null_part[k], gain_part[k]))  # fmt: skip
    return loops
