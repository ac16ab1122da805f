"""The frozen-configuration sampled-data certificate (``pa10-tune verify``), docs/theory.md §15.

Proposition 1 speaks of the continuous-time nonlinear loop and, on the PA10, certifies only absurd gains.
This certificate is the one engineers use for the gains that run: the coupled, multi-input loop *as
implemented* — the controller at its period with its one-frame computation delay, the drives at their tick
with their PI (velocity mode) or torque hold (torque mode) and current-loop lag, the ZOH between them —
linearised at frozen configurations q* and discretised exactly.

**Plant** (at q*): ``M(q*) δq̈ = δτ − G(q*) δq − B δq̇`` with M from Pinocchio's CRBA (armature included),
G = ∂g/∂q (Pinocchio's gravity derivatives) and B the robot file's viscous friction. Per drive tick the
torque is held (ZOH) and the plant is discretised exactly (matrix exponential), or, for comparison with the
simulator, by its semi-implicit Euler.

**Case A** (torque mode): per frame (the PI's period) the torque computed from the state measured at frame
k is latched at frame k + 1 and held; the drives pass it through the current-loop lag. The PI is the
runtime controller's: ``τ_{k+1} = K_p ṽ_k + K_i ξ_k``, ``ξ_{k+1} = ξ_k + T ṽ_k``, ``ṽ_k = v_d − q̇_k``;
the RMRC (Eq. (13)) linearised: ``δv_d = L δq`` with ``L = −J†K J + N ∂q̇0/∂q`` (the null-space term of
Eq. (55) as at an equilibrium, see :func:`_null_space_part`), held over ``frames_per_rmrc`` frames.

**Case B** (velocity mode): the RMRC's speed command, computed from frame k's state, is latched at frame
k + 1 and held; the drives' PI (``e = u − q̇``, ``I += K_i dt e``, ``u_drive = K_p e + I``) and lag run at
the tick; the 25 ticks of a frame are lifted into one matrix per frame.

One matrix A(q*) per RMRC period describes the loop. The certificate checks, over sampled configurations
(of the bounds file's domain D_q, and along the task's RMRC path):

* the spectral radius ρ(A(q*)) at each (and the worst, where it is);
* loop-at-a-time gain margins (the gain interval of one broken channel, by bisection on the closed loop's
  spectral radius) and phase margins (from the frequency response) at the joint-torque and the
  joint-velocity-command breaking points (Case B: the velocity command at the frame; the drive torque at the
  tick, with the velocity command held, i.e. the slower outer loop open);
* a common quadratic Lyapunov function: P ≻ 0 with ``A_iᵀ P A_i ⪯ ρ² P`` (cvxpy + Clarabel) on a subset of
  configurations (the worst ones), the smallest ρ by bisection, then *verified* at every configuration;
* the uniform gain margin in K: the factor c on all of K at which some configuration loses stability;
* the slowest mode's decay time, and whether it moves the task (``task``) or only the null space of J
  (``self-motion``);
* a predicted bound on the peak position and orientation errors over the task: the ℓ1 norm of the frozen
  loop's response to the task's reference acceleration (bounded by B_a) and to the rate of the gravity
  torque along the path, times those bounds, the worst over the path's configurations.

What it does not cover: large errors and the velocity-dependent terms (Coriolis, ∂M/∂q) the linearisation
drops, configurations between the samples, saturation, Coulomb friction, the wire's count quantisation.
What it covers that Proposition 1 does not: sampling, the computation delay, the drives' dynamics, the
coupling through M(q) and J(q), the gravity stiffness.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import pinocchio as pin
import scipy.linalg

from ..emulator import DriveSettings
from ..errors import InputError
from ..gains import GainSet
from ..model import ArmModel, pseudo_inverse
from ..robot import Robot
from ..sampled_data import MarginRequirement
from ..task import Task

Case = Literal["A", "B"]
Integration = Literal["exact", "semi-implicit-euler"]


@dataclass(frozen=True)
class VerifyOptions:
    """Choices of the frozen-configuration certificate.

    Attributes:
        case: ``A`` (torque mode, PI in the controller) or ``B`` (velocity mode, PI in the drives).
        configurations: Configurations sampled over the bounds file's domain D_q.
        task_configurations: Configurations along the task's RMRC path.
        seed: Seed of the domain sampling.
        margins: Required gain margin (both ways) and phase margin at every breaking point.
        rho_max: Required largest spectral radius per RMRC period (default: below 1, stability only).
        integration: Plant per drive tick: ``exact`` (matrix exponential) or ``semi-implicit-euler`` (the
            simulator's integrator).
        friction: Include the robot file's viscous friction in the plant.
        drive_settings: The drives' PI and lag (default: the emulator's, those the simulator uses).
        lyapunov_configurations: Configurations the Lyapunov program starts with (evenly along the task path; the
            worst violators of its solution are added, and the result is verified at every path configuration).
        lyapunov_rounds, lyapunov_steps: Cutting-plane rounds and bisection steps of the Lyapunov program (each
            program takes seconds to tens of seconds: Clarabel's cost grows with the number of 5n x 5n cones).
        margin_configurations: Configurations at which margins are computed (the worst by ρ, then the task's).
        predict: Compute the predicted peak error along the task.
        lyapunov: Search the common quadratic Lyapunov function (without it nothing can be certified).
        lyapunov_after_failure: Search it also when another check already fails (its ρ is still reported); off,
            such a certificate says the program was skipped (the tracking synthesis screens candidates so).
    """

    case: Case = "B"
    configurations: int = 500
    task_configurations: int = 100
    seed: int = 0
    margins: MarginRequirement = field(default_factory=MarginRequirement)
    rho_max: float | None = None
    integration: Integration = "exact"
    friction: bool = True
    drive_settings: DriveSettings | None = None
    lyapunov_configurations: int = 3
    lyapunov_rounds: int = 3
    lyapunov_steps: int = 1
    margin_configurations: int = 20
    predict: bool = True
    lyapunov: bool = True
    lyapunov_after_failure: bool = True

    def __post_init__(self) -> None:
        if self.case not in ("A", "B"):
            raise InputError("case", self.case, "A (torque mode) or B (velocity mode)")
        for name in ("configurations", "task_configurations", "lyapunov_configurations", "margin_configurations",
                 "lyapunov_rounds", "lyapunov_steps"):  # fmt: skip
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise InputError(name, value, "a whole number >= 0")
        if self.configurations + self.task_configurations < 1:
            raise InputError("configurations", self.configurations, "at least one configuration in all")
        if self.rho_max is not None and not (0 < self.rho_max <= 1):
            raise InputError("rho_max", self.rho_max, "a spectral radius in (0, 1]")
        if self.integration not in ("exact", "semi-implicit-euler"):
            raise InputError("integration", self.integration, "exact or semi-implicit-euler")


@dataclass(frozen=True, eq=False)
class FrozenLoop:
    """The loop at one frozen configuration: ``z_{k+1} = A z_k`` per RMRC period.

    Attributes:
        q: The configuration [rad], (n,).
        A: Closed-loop matrix per RMRC period, (N, N).
        period_s: The RMRC period [s].
        blocks: Name → slice of the state vector (``q``, ``qdot``, ``integrator``/``xi``, ``torque``, ...).
        breaks: Name → (channel count, builder(channel) → (A_open, b, c)): opening channel i leaves
            ``A = A_open + b c`` and the return ratio ``L(z) = −c (zI − A_open)⁻¹ b``.
        break_periods_s: Name → the sampling period of that breaking point's loop [s].
        jacobian: Task Jacobian at q, (m, n).
        task_error: (m, N) map from the state to x̃ = −J δq.
        disturbance: Name → (N, k) input matrices of the prediction: ``acceleration`` (the task's reference
            acceleration, (N, m)) and ``torque`` (a torque disturbance held over a frame, (N, n)).
        null_space_gain_part: The linearised null-space term ∂(N q̇0)/∂q, (n, n).
        gain_part: −J†K J, (n, n).
    """

    q: np.ndarray
    A: np.ndarray
    period_s: float
    blocks: dict[str, slice]
    breaks: dict[str, tuple[int, Callable[[int], tuple[np.ndarray, np.ndarray, np.ndarray]]]]
    break_periods_s: dict[str, float]
    jacobian: np.ndarray
    task_error: np.ndarray
    disturbance: dict[str, np.ndarray]
    null_space_gain_part: np.ndarray
    gain_part: np.ndarray


# --- The linear model -----------------------------------------------------------------------------------------


def _plant_tick(
    M: np.ndarray, G: np.ndarray, B: np.ndarray, dt: float, integration: Integration
) -> tuple[np.ndarray, np.ndarray]:
    """One tick of ``M δq̈ = δτ − G δq − B δq̇`` with δτ held: ``p⁺ = Φ p + Γ δτ``, p = [δq, δq̇] (2n)."""
    n = M.shape[0]
    M_inv = np.linalg.inv(M)
    if integration == "exact":
        continuous = np.zeros((3 * n, 3 * n))
        continuous[:n, n : 2 * n] = np.eye(n)
        continuous[n : 2 * n, :n] = -M_inv @ G
        continuous[n : 2 * n, n : 2 * n] = -M_inv @ B
        continuous[n : 2 * n, 2 * n :] = M_inv
        exponential = scipy.linalg.expm(continuous * dt)
        return exponential[: 2 * n, : 2 * n], exponential[: 2 * n, 2 * n :]
    # semi-implicit Euler, as RigidBodyPlant.step: q̇⁺ = q̇ + dt M⁻¹(τ − G q − B q̇), q⁺ = q + dt q̇⁺
    velocity = np.hstack([-dt * M_inv @ G, np.eye(n) - dt * M_inv @ B])
    position = np.hstack([np.eye(n), np.zeros((n, n))]) + dt * velocity
    Phi = np.vstack([position, velocity])
    Gamma = np.vstack([dt * dt * M_inv, dt * M_inv])
    return Phi, Gamma


def _lift(A: np.ndarray, B: np.ndarray, ticks: int) -> tuple[np.ndarray, np.ndarray]:
    """``x_N = A^N x_0 + (Σ A^i) B u`` for u held over ``ticks`` ticks."""
    power = np.eye(A.shape[0])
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


def _null_space_part(robot: Robot, gains: GainSet, task: Task, pinv: np.ndarray, jacobian: np.ndarray) -> np.ndarray:
    """The null-space term of Eq. (13) with Eq. (55), linearised as at an equilibrium: ``N(q*) ∂q̇0/∂q`` with
    ``N = I − J†J`` and ``∂q̇0/∂q = −2λ diag(1/range²)`` (n, n).

    The other part, ``(∂N/∂q) q̇0(q*)``, exists only because q* is not where the secondary task is at rest: it
    is the drift of a moving operating point, dropped like the velocity-dependent terms. What remains is the
    self-motion's own dynamics: a decay at about 2λ/range² [1/s] in the null space of J.
    """
    n = robot.n_joints
    if task.secondary is None or gains.null_space_gain <= 0:
        return np.zeros((n, n))
    gradient = np.diag(-2.0 * gains.null_space_gain / task.secondary.joint_range_rad**2)
    return (np.eye(n) - pinv @ jacobian) @ gradient


def frozen_loop(
    robot: Robot,
    gains: GainSet,
    task: Task,
    q: np.ndarray,
    options: VerifyOptions,
    *,
    gain_scale: float = 1.0,
    arm: ArmModel | None = None,
) -> FrozenLoop:
    """The lifted closed loop at the frozen configuration ``q`` [rad] (see the module docstring).

    Args:
        gain_scale: Factor on all of K (for the uniform gain margin).
    """
    arm = arm or ArmModel(robot)
    model, data = robot.model, arm.data
    n = robot.n_joints
    q = np.asarray(q, dtype=float)
    M = arm.mass_matrix(q)
    G = np.asarray(pin.computeGeneralizedGravityDerivatives(model, data, q))
    B = np.diag(robot.viscous_friction_Nm_s_per_rad) if options.friction else np.zeros((n, n))
    jacobian = arm.analytic_jacobian(q)
    pinv = pseudo_inverse(jacobian)
    gain_part = -pinv @ gains.K @ jacobian
    null_part = _null_space_part(robot, gains, task, pinv, jacobian)
    L = gain_scale * gain_part + null_part
    drive = options.drive_settings or DriveSettings()
    dt = drive.velocity_period_s
    lag = 1.0 if drive.current_lag_s is None else 1.0 - math.exp(-dt / drive.current_lag_s)
    Phi_t, Gamma_t = _plant_tick(M, G, B, dt, options.integration)
    if options.case == "A":
        return _case_a(gains, q, n, L, M, pinv, jacobian, Phi_t, Gamma_t, dt, lag, gain_part, null_part)
    return _case_b(gains, q, n, L, M, pinv, jacobian, Phi_t, Gamma_t, dt, lag, drive, gain_part, null_part)


def _ticks(period_s: float, dt: float, what: str) -> int:
    ticks = round(period_s / dt)
    if ticks < 1 or abs(ticks * dt - period_s) > 1e-9 * max(1.0, period_s):
        raise InputError(what, period_s, f"a whole number of drive ticks of {dt:g} s")
    return ticks


def _case_b(
    gains: GainSet, q: np.ndarray, n: int, L: np.ndarray, M: np.ndarray, pinv: np.ndarray, jacobian: np.ndarray,
    Phi_t: np.ndarray, Gamma_t: np.ndarray, dt: float, lag: float, drive: DriveSettings,
    gain_part: np.ndarray, null_part: np.ndarray,
) -> FrozenLoop:  # fmt: skip
    """Velocity mode: x = [δq, δq̇, eye, τ] per tick with the speed command u held; z = [x, u] per frame."""
    kp = np.diag(np.asarray(drive.velocity_kp_Nm_s_per_rad, float)[:n])
    ki = np.diag(np.asarray(drive.velocity_ki_Nm_per_rad, float)[:n])
    period = gains.controller_period_s
    ticks = _ticks(period, dt, "controller.period_s")
    eye, zero = np.eye(n), np.zeros((n, n))
    # drive output before the lag: out = (K_p + K_i dt)(u − q̇) + I; the integrator I⁺ = I + K_i dt (u − q̇)
    gain = kp + ki * dt
    # tick map on x = [q, qd, integ, tau] with inputs u (speed command) and e_extra (added to u - qd)
    torque_row = np.hstack([zero, -lag * gain, lag * eye, (1 - lag) * eye])  # τ⁺ as a function of x
    torque_input = lag * gain  # ∂τ⁺/∂u
    plant_from_x = Gamma_t @ torque_row
    A_t = np.zeros((4 * n, 4 * n))
    A_t[: 2 * n, : 2 * n] = Phi_t
    A_t[: 2 * n] += plant_from_x
    A_t[2 * n : 3 * n] = np.hstack([zero, -ki * dt, eye, zero])
    A_t[3 * n :] = torque_row
    B_u = np.vstack([Gamma_t @ torque_input, ki * dt, torque_input])
    B_d = np.vstack([-Gamma_t, np.zeros((2 * n, n))])  # a torque disturbance on the plant
    Phi, Gamma = _lift(A_t, B_u, ticks)
    _, Gamma_d = _lift(A_t, B_d, ticks)
    # The speed command applied over frame k was computed at frame k − 1 (one frame of delay), with ẋ_d of
    # then: against the moving reference it lags by −J† a (T + j dt) at tick j, which adds like u.
    Gamma_h = Gamma * period + _ramp_lift(A_t, B_u, ticks, dt)
    size = 5 * n
    A = np.zeros((size, size))
    A[: 4 * n, : 4 * n] = Phi
    A[: 4 * n, 4 * n :] = Gamma
    A[4 * n :, :n] = L
    blocks = {"q": slice(0, n), "qdot": slice(n, 2 * n), "integrator": slice(2 * n, 3 * n),
              "torque": slice(3 * n, 4 * n), "command": slice(4 * n, 5 * n)}  # fmt: skip

    def velocity_break(i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        row = 4 * n + i
        A_open = A.copy()
        c = A[row].copy()
        A_open[row] = 0.0
        b = np.zeros(size)
        b[row] = 1.0
        return A_open, b, c

    def torque_break(i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # The drive loop at the tick, the speed command held (outer loop open): the plant's torque input of
        # joint i comes from w instead of the drive; y is what the drive computes (τ⁺_i).
        A_open = A_t.copy()
        A_open[: 2 * n] -= np.outer(Gamma_t[:, i], torque_row[i])
        b = np.zeros(4 * n)
        b[: 2 * n] = Gamma_t[:, i]
        return A_open, b, torque_row[i].copy()

    disturbance = {
        "acceleration": np.vstack([Gamma_d @ (M @ pinv) - Gamma_h @ pinv, np.zeros((n, jacobian.shape[0]))]),
        "torque": np.vstack([Gamma_d, np.zeros((n, n))]),
    }
    task_error = np.hstack([-jacobian, np.zeros((jacobian.shape[0], 4 * n))])
    return FrozenLoop(
        q, A, period, blocks, {"velocity command": (n, velocity_break), "drive torque": (n, torque_break)},
        {"velocity command": period, "drive torque": dt}, jacobian, task_error, disturbance, null_part, gain_part,
    )  # fmt: skip


def _case_a(
    gains: GainSet, q: np.ndarray, n: int, L: np.ndarray, M: np.ndarray, pinv: np.ndarray, jacobian: np.ndarray,
    Phi_t: np.ndarray, Gamma_t: np.ndarray, dt: float, lag: float, gain_part: np.ndarray, null_part: np.ndarray,
) -> FrozenLoop:  # fmt: skip
    """Torque mode: x = [δq, δq̇, τ] per tick with the torque reference r held; z = [x, r, ξ] per frame, and the
    held RMRC output v_held when the RMRC runs every few frames."""
    if not gains.inner_gains_known:
        raise InputError("case", "A", "known PI gains for torque mode (the gain file has none): use case B")
    Kp_vector, Ki_vector = gains.joint_gains(n)
    Kp, Ki = np.diag(Kp_vector), np.diag(Ki_vector)
    T = gains.inner_period_s
    ticks = _ticks(T, dt, "inner_loop.period_s")
    frames = max(1, round(gains.controller_period_s / T))
    eye = np.eye(n)
    A_t = np.zeros((3 * n, 3 * n))
    A_t[: 2 * n, : 2 * n] = Phi_t
    A_t[: 2 * n, 2 * n :] = Gamma_t * (1 - lag)
    A_t[2 * n :, 2 * n :] = (1 - lag) * eye
    B_r = np.vstack([Gamma_t * lag, lag * eye])
    B_d = np.vstack([-Gamma_t, np.zeros((n, n))])
    Phi, Gamma = _lift(A_t, B_r, ticks)
    _, Gamma_d = _lift(A_t, B_d, ticks)
    # x (3n), r, ξ and, when the RMRC is held over several frames, v_held (otherwise it feeds nothing)
    size = 6 * n if frames > 1 else 5 * n
    x, r, xi = slice(0, 3 * n), slice(3 * n, 4 * n), slice(4 * n, 5 * n)
    held = slice(5 * n, 6 * n) if frames > 1 else slice(5 * n, 5 * n)

    def frame(update: bool) -> np.ndarray:
        F = np.zeros((size, size))
        F[x, x] = Phi
        F[x, r] = Gamma
        velocity = np.zeros((n, size))  # v used by the PI: L q (update) or v_held
        if update:
            velocity[:, :n] = L
        else:
            velocity[:, held] = eye
        speed_error = velocity.copy()
        speed_error[:, n : 2 * n] -= eye  # ṽ = v − q̇
        F[r] = Kp @ speed_error
        F[r, xi] += Ki
        F[xi] = T * speed_error
        F[xi, xi] += eye
        if frames > 1:
            F[held] = velocity
        return F

    update = frame(True)
    hold = frame(False) if frames > 1 else np.eye(size)
    A = np.linalg.matrix_power(hold, frames - 1) @ update
    blocks = {"q": slice(0, n), "qdot": slice(n, 2 * n), "torque": slice(2 * n, 3 * n), "command": r, "xi": xi}
    if frames > 1:
        blocks["velocity"] = held

    def torque_break(i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        row = 3 * n + i
        A_open = A.copy()
        c = A[row].copy()
        A_open[row] = 0.0
        b = np.zeros(size)
        b[row] = 1.0
        return A_open, b, c

    def velocity_break(i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # The PI's speed reference v_i comes from w instead of the RMRC; y is what the RMRC computes (L q)_i.
        if frames != 1:
            raise InputError("frames_per_rmrc", frames, "1 for the velocity breaking point in torque mode")
        A_open = A.copy()
        column = np.zeros(size)
        column[r] = Kp[:, i]
        column[xi] = T * eye[:, i]
        A_open -= np.outer(column, np.concatenate([L[i], np.zeros(size - n)]))
        return A_open, column, np.concatenate([L[i], np.zeros(size - n)])

    torque_input = np.zeros((size, n))
    torque_input[x] = Gamma_d
    per_period = sum(np.linalg.matrix_power(hold, frames - 1 - f) @ torque_input for f in range(frames))
    disturbance = {"acceleration": per_period @ (M @ pinv), "torque": per_period}
    task_error = np.hstack([-jacobian, np.zeros((jacobian.shape[0], size - n))])
    return FrozenLoop(
        q, A, frames * T, blocks, {"joint torque": (n, torque_break), "velocity command": (n, velocity_break)},
        {"joint torque": T, "velocity command": T}, jacobian, task_error, disturbance, null_part, gain_part,
    )  # fmt: skip


# --- Checks ---------------------------------------------------------------------------------------------------


def spectral_radius(A: np.ndarray) -> float:
    """Largest eigenvalue magnitude."""
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def _closed(A_open: np.ndarray, b: np.ndarray, c: np.ndarray, gain: float) -> float:
    return spectral_radius(A_open + gain * np.outer(b, c))


def gain_interval(
    A_open: np.ndarray, b: np.ndarray, c: np.ndarray, limit: float = 1e3, marginal: bool = False
) -> tuple[float, float]:
    """The factors (lower < 1 < upper) on one broken channel's gain at which the loop loses stability
    (0 and inf when it does not within [1/limit, limit]); by bisection on the closed loop's spectral radius.

    Args:
        marginal: The loop has structural modes on the unit circle whatever the gain (the drive loop with the
            outer loop open: the integrator state and the position it stiffens): ρ up to 1 + 1e-9 is stable.
    """
    threshold = 1.0 + 1e-9 if marginal else 1.0

    def unstable(g: float) -> bool:
        return _closed(A_open, b, c, g) >= threshold

    def edge(stable_gain: float, unstable_gain: float) -> float:
        for _ in range(40):
            middle = math.sqrt(stable_gain * unstable_gain)
            if unstable(middle):
                unstable_gain = middle
            else:
                stable_gain = middle
            if unstable_gain / stable_gain < 1.001:
                break
        return math.sqrt(stable_gain * unstable_gain)

    if unstable(1.0):
        return 1.0, 1.0
    upper, g = math.inf, 1.0
    while g < limit:
        if unstable(g * 2):
            upper = edge(g, g * 2)
            break
        g *= 2
    lower, g = 0.0, 1.0
    while g > 1 / limit:
        if unstable(g / 2):
            lower = edge(g, g / 2)
            break
        g /= 2
    return lower, upper


def phase_margin_deg(
    A_open: np.ndarray, b: np.ndarray, c: np.ndarray, marginal: bool = False, step_deg: float = 5.0
) -> float:
    """The phase margin [deg] of one broken channel: the smallest phase shift φ of its loop gain,
    ``A_open + e^{jφ} b c``, that puts a closed-loop pole on or outside the unit circle (inf if none up to 180°).

    This is the classical margin at the gain crossover where there is one, and stays right for loops that are
    unstable when opened (gravity) or have several crossovers, where reading the frequency response is not.
    A coarse scan in ``step_deg`` finds the first unstable phase, a bisection refines it.
    """
    threshold = 1.0 + 1e-9 if marginal else 1.0
    feedback = np.outer(b, c).astype(complex)

    def unstable(phase_deg: float) -> bool:
        shift = complex(math.cos(math.radians(phase_deg)), math.sin(math.radians(phase_deg)))
        return float(np.max(np.abs(np.linalg.eigvals(A_open + shift * feedback)))) >= threshold

    if unstable(0.0):
        return 0.0
    stable_phase = 0.0
    phase = step_deg
    while phase <= 180.0 + 1e-9:
        if unstable(phase):
            low, high = stable_phase, phase
            for _ in range(12):
                middle = 0.5 * (low + high)
                if unstable(middle):
                    high = middle
                else:
                    low = middle
            return 0.5 * (low + high)
        stable_phase, phase = phase, phase + step_deg
    return math.inf


def uniform_gain_margin(
    robot: Robot, gains: GainSet, task: Task, q: np.ndarray, options: VerifyOptions, arm: ArmModel, limit: float = 50.0
) -> float:
    """The factor c > 1 on all of K at which the frozen loop at q loses stability (inf within ``limit``)."""

    def unstable(scale: float) -> bool:
        return spectral_radius(frozen_loop(robot, gains, task, q, options, gain_scale=scale, arm=arm).A) >= 1.0

    if unstable(1.0):
        return 1.0
    low, high = 1.0, 1.25
    while not unstable(high):
        low, high = high, high * 1.25
        if high > limit:
            return math.inf
    for _ in range(30):
        middle = 0.5 * (low + high)
        if unstable(middle):
            high = middle
        else:
            low = middle
        if high - low < 1e-3:
            break
    return 0.5 * (low + high)


def slowest_mode(loop: FrozenLoop) -> tuple[float, str]:
    """The slowest mode's |eigenvalue| and kind: ``self-motion`` when it moves the joints in the null space of
    J (|J δq| small against |J| |δq|), ``task`` otherwise."""
    values, vectors = np.linalg.eig(loop.A)
    index = int(np.argmax(np.abs(values)))
    joints = vectors[loop.blocks["q"], index]
    moving = np.linalg.norm(joints)
    if moving < 1e-12:
        return float(abs(values[index])), "task"
    ratio = np.linalg.norm(loop.jacobian @ joints) / (np.linalg.norm(loop.jacobian, 2) * moving)
    return float(abs(values[index])), "self-motion" if ratio < 0.05 else "task"


def common_lyapunov(
    matrices: Sequence[np.ndarray], initial: int = 8, rounds: int = 3, steps: int = 1
) -> tuple[bool, float, np.ndarray | None]:
    """One P ≻ 0 with ``A_iᵀ P A_i ⪯ ρ² P`` for every matrix, ρ < 1 (cvxpy + Clarabel).

    The program holds ``initial`` evenly spaced matrices; its P is then checked on all of them, the worst
    violators join the program, for up to ``rounds`` rounds (cutting planes): the result is verified on every
    matrix, not only on those the solver saw. ρ starts at 1 − (1 − ρ(A))/20 and ``steps`` bisection steps
    move it towards the largest spectral radius ρ(A), a lower bound of any ρ. The states are scaled by a
    diagonal similarity (balancing the matrices' mean), which changes neither the radii nor the existence of P.

    The program is a feasibility problem (no objective): the interior-point solver then returns a P inside the
    feasible set rather than on its boundary, and such a P keeps decreasing at the matrices it did not see. On
    the PA10's Case B path (50 matrices, 35 states, a self-motion mode at ρ ≈ 0.9989 whose direction turns
    along the path) a P found from 4 of them holds on all 50, where minimising trace(P) gave a boundary P that
    failed on the others and needed several more rounds: each Clarabel solve costs about 1.7 s per iteration
    per 4 cones of 35 x 35 on one core, so rounds are what the certificate's time is made of.

    Returns:
        ``(found, rho, P)``: found when one P gives ρ < 1 on every matrix; rho is the ρ it achieves there.
    """
    import cvxpy as cp

    radius = max(spectral_radius(A) for A in matrices)
    if radius >= 1.0:
        return False, math.inf, None
    _, (scaling, _) = scipy.linalg.matrix_balance(
        np.mean([np.abs(A) for A in matrices], axis=0), permute=False, separate=True
    )
    scaling = np.asarray(scaling, dtype=float)
    scaled = [A * scaling[None, :] / scaling[:, None] for A in matrices]
    size = scaled[0].shape[0]

    def solve(rho: float, picks: Sequence[int]) -> np.ndarray | None:
        P = cp.Variable((size, size), symmetric=True)
        constraints = [P >> np.eye(size)] + [rho**2 * P - scaled[i].T @ P @ scaled[i] >> 0 for i in picks]
        problem = cp.Problem(cp.Minimize(0), constraints)  # feasibility: an interior P, see the docstring
        try:
            problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return None
        if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or P.value is None:
            return None
        value = np.asarray(P.value) / scaling[:, None] / scaling[None, :]  # back to the original coordinates
        return 0.5 * (value + value.T)

    picks = sorted(set(np.linspace(0, len(matrices) - 1, min(initial, len(matrices))).round().astype(int).tolist()))
    target = 1.0 - (1.0 - radius) / 20.0
    best: tuple[float, np.ndarray] | None = None
    for _ in range(max(1, rounds)):
        P = solve(target, picks)
        if P is None:
            break
        rates = np.array([_lyapunov_rate(A, P) for A in matrices])
        if rates.max() < 1.0:
            best = (float(rates.max()), P)
            break
        worst = [int(i) for i in np.argsort(-rates)[:3] if int(i) not in picks]
        if not worst:
            break
        picks = sorted(set(picks) | set(worst))
    if best is None:
        return False, math.inf, None
    low, high = radius, target
    for _ in range(steps):
        middle = 0.5 * (low + high)
        tighter = solve(middle, picks)
        if tighter is None:
            low = middle
            continue
        achieved = max(_lyapunov_rate(A, tighter) for A in matrices)
        if achieved >= 1.0:
            low = middle
        else:
            best, high = (achieved, tighter), middle
    return True, best[0], best[1]


def _lyapunov_rate(A: np.ndarray, P: np.ndarray) -> float:
    """The smallest ρ with ``Aᵀ P A ⪯ ρ² P``: sqrt of the largest generalised eigenvalue."""
    values = scipy.linalg.eigh(A.T @ P @ A, P, eigvals_only=True)
    return float(math.sqrt(max(float(values[-1]), 0.0)))


def peak_error_bound(
    loop: FrozenLoop, acceleration_bound: float, torque_rate_bound: float, position_rows: Sequence[int],
    angle_rows: Sequence[int], horizon: int = 3000,
) -> tuple[float, float]:  # fmt: skip
    """Peak |p̃| [m] and |φ̃| [rad] the frozen loop allows: the ℓ1 norms of its responses to the reference
    acceleration (|ẍ_d| ≤ B_a) and to the gravity torque's rate (≤ ``torque_rate_bound`` [N m/s]).

    The torque-rate response is the step response of a torque disturbance (the rate integrates to it);
    sums run over ``horizon`` periods, with a modal bound of the tail; each term's norm is the Frobenius norm,
    an upper bound of the induced 2-norm.
    """
    A, C = loop.A, loop.task_error
    inputs = {"acceleration": loop.disturbance["acceleration"], "torque": loop.disturbance["torque"]}
    bounds = []
    for rows in (position_rows, angle_rows):
        if not rows:
            bounds.append(math.nan)
            continue
        C_rows = C[list(rows)]
        total = 0.0
        for name, scale in (("acceleration", acceleration_bound), ("torque", torque_rate_bound * loop.period_s)):
            state = inputs[name].copy()
            accumulated = np.zeros((len(rows), state.shape[1]))
            norm_sum = 0.0
            for _ in range(horizon):
                response = C_rows @ state
                if name == "torque":
                    accumulated += response
                    norm_sum += math.sqrt(float(np.sum(accumulated * accumulated)))  # Frobenius ≥ spectral
                else:
                    norm_sum += math.sqrt(float(np.sum(response * response)))
                state = A @ state
            norm_sum += _tail(A, C_rows, inputs[name], horizon, step=(name == "torque"))
            total += scale * norm_sum
        bounds.append(total)
    return bounds[0], bounds[1]


def _tail(A: np.ndarray, C: np.ndarray, B: np.ndarray, horizon: int, step: bool) -> float:
    """A bound on the ℓ1 tail beyond ``horizon`` from the modal form (triangle inequality)."""
    values, vectors = np.linalg.eig(A)
    try:
        left = C @ vectors
        right = np.linalg.solve(vectors, B)
    except np.linalg.LinAlgError:
        return math.inf
    total = 0.0
    for i, value in enumerate(values):
        size = np.linalg.norm(np.outer(left[:, i], right[i]), 2)
        radius = abs(value)
        if radius >= 1.0:
            return math.inf
        tail = radius**horizon / (1.0 - radius)
        total += size * (tail / (1.0 - radius) if step else tail)
    return float(total)


# --- Configurations -----------------------------------------------------------------------------------------


def domain_configurations(robot: Robot, domain: Any, count: int, seed: int, arm: ArmModel) -> np.ndarray:
    """``count`` configurations drawn uniformly from the box of D_q and kept where σmin(J) ≥ s_min and
    |cos β| ≥ c_min (the bounds file's domain), (count, n)."""
    if count == 0:
        return np.zeros((0, robot.n_joints))
    from ..bounds import evaluate

    rng = np.random.default_rng(np.random.SeedSequence([seed, 90210]))
    kept: list[np.ndarray] = []
    for _ in range(200):
        batch = domain.lower_rad + (domain.upper_rad - domain.lower_rad) * rng.random((4 * count, robot.n_joints))
        admissible = evaluate(arm, batch, domain).admissible
        kept.extend(batch[admissible])
        if len(kept) >= count:
            return np.array(kept[:count])
    raise InputError("configurations", count, "a domain D_q in which configurations can be sampled")


def task_path_configurations(
    robot: Robot, gains: GainSet, task: Task, count: int, arm: ArmModel
) -> tuple[np.ndarray, np.ndarray]:
    """``count`` configurations along the task's kinematic RMRC path (q̇ = v_d of Eq. (13) integrated from
    q0 at the RMRC period) and the desired task velocity there, ((count, n), (count, m))."""
    from ..runtime import TwoLoopController

    if count == 0:
        return np.zeros((0, robot.n_joints)), np.zeros((0, robot.task_dim))
    controller = TwoLoopController(robot, gains, task, "B")
    period = gains.controller_period_s
    steps = max(1, round(task.duration_s / period))
    q = task.start_configuration_rad.copy()
    path, velocities = [q.copy()], [np.zeros(robot.task_dim)]
    for k in range(steps):
        _, v_d = controller.rmrc(k * period, q)
        q = q + period * v_d
        path.append(q.copy())
        velocities.append(task.desired(min((k + 1) * period, task.duration_s), controller.start_pose,
                                       robot.task_coordinates)[1])  # fmt: skip
    picks = np.linspace(0, len(path) - 1, count).round().astype(int)
    return np.array(path)[picks], np.array(velocities)[picks]


# --- The certificate ------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class LinearCertificate:
    """The verdict of the frozen-configuration certificate and what it rests on (see :meth:`to_json`)."""

    certified: bool
    case: str
    rho_max_required: float | None
    spectral_radius: dict[str, Any]
    common_lyapunov: dict[str, Any]
    margins: dict[str, Any]
    slowest_mode: dict[str, Any]
    predicted_peak_error: dict[str, Any]
    configurations: dict[str, Any]
    reasons: tuple[str, ...]
    statement: str
    covers: tuple[str, ...]
    does_not_cover: tuple[str, ...]
    per_configuration: dict[str, list[Any]] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        from ..fileio import jsonable

        return jsonable(
            {
                "schema": "pa10_tuning.linear_certificate",
                "schema_version": 1,
                "certified": self.certified,
                "case": self.case,
                "rho_max_required": self.rho_max_required,
                "spectral_radius": self.spectral_radius,
                "common_lyapunov": self.common_lyapunov,
                "margins": self.margins,
                "slowest_mode": self.slowest_mode,
                "predicted_peak_error": self.predicted_peak_error,
                "configurations": self.configurations,
                "reasons": list(self.reasons),
                "statement": self.statement,
                "covers": list(self.covers),
                "does_not_cover": list(self.does_not_cover),
                "per_configuration": self.per_configuration,
            }
        )


COVERS = (
    "sampling: the controller at its period, the drives at their 400 µs tick, the ZOH between them",
    "the one-frame computation delay of the runtime controller",
    "the drives' dynamics: their velocity PI (velocity mode) or torque hold (torque mode) and current-loop lag",
    "the coupling of the joints through M(q) and J(q), which the per-axis check ignores",
    "the gravity stiffness ∂g/∂q and the robot file's viscous friction",
)
DOES_NOT_COVER = (
    "large errors: the loop is linearised at each frozen configuration; the velocity-dependent terms (Coriolis, "
    "∂M/∂q q̇) and the variation of M, J, g between configurations are dropped",
    "configurations between the samples (the domain's and the path's configurations are sampled, not all of D_q)",
    "margins away from their configurations: they are computed at the domain configurations with the largest "
    "spectral radius and evenly along the path (margin_configurations in all), not at every sampled one",
    "torque saturation, integrator wind-up, Coulomb friction and the wire's count quantisation",
    "the predicted peak error rests on the frozen-configuration approximation along the path",
)


def verify(
    robot: Robot,
    gains: GainSet,
    task: Task,
    domain: Any,
    options: VerifyOptions | None = None,
) -> LinearCertificate:
    """The frozen-configuration sampled-data certificate of a gain set (see the module docstring).

    Spectral radius at every sampled configuration (the domain's and the task path's); margins at the worst
    domain configurations and along the path; the common quadratic Lyapunov function over the configurations
    the task visits (its path), verified at all of them (over the whole of D_q none usually exists for a
    redundant arm: the self-motion's slow modes point in different directions across the domain); the uniform
    gain margin in K at the worst domain configurations and along the path.

    Args:
        domain: The configuration domain D_q (:class:`~pa10_tuning.bounds.ConfigurationDomain`, e.g. from a
            bounds file).
    """
    options = options or VerifyOptions()
    if options.case == "A" and not gains.inner_gains_known:
        raise InputError("case", "A", "known PI gains for torque mode (the gain file has none): use case B")
    arm = ArmModel(robot)
    sampled = domain_configurations(robot, domain, options.configurations, options.seed, arm)
    path, path_velocity = task_path_configurations(robot, gains, task, options.task_configurations, arm)
    configurations = np.vstack([sampled, path]) if path.size else sampled
    loops = [frozen_loop(robot, gains, task, q, options, arm=arm) for q in configurations]
    radii = np.array([spectral_radius(loop.A) for loop in loops])
    domain_count = len(sampled)
    worst = int(np.argmax(radii))
    on_path = radii[domain_count:]
    reasons: list[str] = []
    stable = bool(np.all(radii < 1.0))
    if not stable:
        reasons.append(
            f"unstable at {int(np.sum(radii >= 1.0))} of {radii.size} configurations (ρ up to {radii.max():.4g})"
        )
    elif options.rho_max is not None and radii.max() > options.rho_max:
        reasons.append(f"spectral radius {radii.max():.6g} above the required {options.rho_max:g}")

    domain_order = [int(i) for i in np.argsort(-radii[:domain_count])]
    path_indices = list(range(domain_count, len(configurations)))
    half = max(1, options.margin_configurations // 2)
    margin_picks = sorted(set(domain_order[:half]) | set(path_indices[:: max(1, len(path_indices) // half)]))
    if not options.margin_configurations:
        margin_picks = []
    margins = _margins(loops, margin_picks, options)
    if stable and margins["gain_margin_min"] is not None and margins["gain_margin_min"] < options.margins.gain_margin:
        reasons.append(f"gain margin {margins['gain_margin_min']:.3g} below {options.margins.gain_margin:g} "
                       f"at the {margins['at_breaking_point']} breaking point")  # fmt: skip
    if (
        stable
        and margins["phase_margin_deg_min"] is not None
        and (margins["phase_margin_deg_min"] < options.margins.phase_margin_deg)
    ):
        reasons.append(
            f"phase margin {margins['phase_margin_deg_min']:.3g}° below {options.margins.phase_margin_deg:g}° at the"
            f" {margins['phase_at_breaking_point']} breaking point"
        )
    along = [uniform_gain_margin(robot, gains, task, configurations[i], options, arm)
             for i in path_indices[:: max(1, len(path_indices) // 5)]]  # fmt: skip
    over_domain = [uniform_gain_margin(robot, gains, task, configurations[i], options, arm) for i in domain_order[:3]]
    margins["uniform_K_gain_margin_along_task"] = min(along) if along else None
    margins["uniform_K_gain_margin_domain_worst"] = min(over_domain) if over_domain else None
    margins["uniform_K_gain_margin"] = min(along + over_domain) if along or over_domain else None

    lyapunov_set = path_indices or list(range(len(configurations)))
    found, rho = False, math.inf
    if reasons and not options.lyapunov_after_failure:
        reasons.append("the common Lyapunov function was not searched (another check already fails)")
    elif stable and not options.lyapunov:
        reasons.append("the common Lyapunov function was not searched (lyapunov off)")
    elif stable:
        found, rho, _ = common_lyapunov(
            [loops[i].A for i in lyapunov_set], initial=options.lyapunov_configurations,
            rounds=options.lyapunov_rounds, steps=options.lyapunov_steps,
        )  # fmt: skip
        if not found:
            reasons.append("no common quadratic Lyapunov function with ρ < 1 over the task path's configurations")
    if found and options.rho_max is not None and rho > options.rho_max:
        reasons.append(f"the common Lyapunov function's ρ = {rho:.6g} is above the required {options.rho_max:g}")
    slowest_rho, kind = slowest_mode(loops[worst])
    period = loops[0].period_s
    decay = -period / math.log(slowest_rho) if 0 < slowest_rho < 1 else math.inf
    prediction: dict[str, Any] = {"position_m": None, "orientation_rad": None}
    if options.predict and stable and path.size:
        prediction = _prediction(robot, gains, task, loops[domain_count:], path, path_velocity, arm)
    certified = stable and found and not reasons
    statement = (
        f"{'CERTIFIED' if certified else 'NOT CERTIFIED'} (frozen-configuration sampled-data certificate, case "
        f"{options.case}): the loop as implemented, linearised at {len(configurations)} sampled configurations, "
        + ("is stable there with the required margins, and one quadratic Lyapunov function decreases at every "
           "configuration of the task's path." if certified else "fails: " + "; ".join(reasons) + "."
           + ("" if not stable else " Not certified is not unstable: every sampled frozen loop is stable."))
    )  # fmt: skip
    return LinearCertificate(
        certified=certified,
        case=options.case,
        rho_max_required=options.rho_max,
        spectral_radius={
            "max": float(radii.max()),
            "at_q": configurations[worst].tolist(),
            "along_task_max": float(on_path.max()) if on_path.size else None,
        },
        common_lyapunov={
            "found": found,
            "rho": rho,
            "over": f"the {len(lyapunov_set)} configurations of the task path",
            "configurations_in_program": min(len(lyapunov_set), max(1, options.lyapunov_configurations)),
        },
        margins=margins,
        slowest_mode={"rho": slowest_rho, "decay_time_s": decay, "kind": kind, "per": f"RMRC period ({period:g} s)"},
        predicted_peak_error=prediction,
        configurations={"domain": domain_count, "task": len(path), "seed": options.seed},
        reasons=tuple(reasons),
        statement=statement,
        covers=COVERS,
        does_not_cover=DOES_NOT_COVER,
        per_configuration={
            "spectral_radius": radii.tolist(),
            "from_task_path": [i >= domain_count for i in range(len(radii))],
        },
    )


def _margins(loops: Sequence[FrozenLoop], picks: Sequence[int], options: VerifyOptions) -> dict[str, Any]:
    """Loop-at-a-time gain and phase margins at every breaking point, the smallest over ``picks``."""
    result: dict[str, Any] = {"gain_margin_min": None, "phase_margin_deg_min": None, "at_q": None,
                              "at_breaking_point": None, "phase_at_breaking_point": None, "per_breaking_point": {},
                              "configurations": len(picks), "below_requirement": []}  # fmt: skip
    if not picks:
        return result
    gm_min, pm_min = math.inf, math.inf
    short: dict[int, dict[str, float]] = {}  # configuration index -> its smallest margins, where below the requirement
    for name in loops[0].breaks:
        point_gm, point_pm, gm_channel, pm_channel = math.inf, math.inf, 0, 0
        for index in picks:
            loop = loops[index]
            channels, build = loop.breaks[name]
            for i in range(channels):
                A_open, b, c = build(i)
                lower, upper = gain_interval(A_open, b, c, marginal=name == "drive torque")
                factor = min(upper, 1.0 / lower if lower > 0 else math.inf)
                pm = phase_margin_deg(A_open, b, c, marginal=name == "drive torque")
                if factor < gm_min:
                    gm_min, result["at_q"], result["at_breaking_point"] = factor, loop.q.tolist(), name
                if pm < pm_min:
                    pm_min, result["phase_at_breaking_point"] = pm, name
                if factor < point_gm:
                    point_gm, gm_channel = factor, i + 1
                if pm < point_pm:
                    point_pm, pm_channel = pm, i + 1
                if factor < options.margins.gain_margin or pm < options.margins.phase_margin_deg:
                    entry = short.setdefault(index, {"gain_margin": math.inf, "phase_margin_deg": math.inf})
                    entry["gain_margin"] = min(entry["gain_margin"], factor)
                    entry["phase_margin_deg"] = min(entry["phase_margin_deg"], pm)
        result["per_breaking_point"][name] = {
            "gain_margin_min": point_gm, "phase_margin_deg_min": point_pm,
            "gain_margin_channel": gm_channel, "phase_margin_channel": pm_channel,
        }  # fmt: skip
    result["gain_margin_min"] = gm_min
    result["phase_margin_deg_min"] = pm_min
    result["below_requirement"] = [{"q": loops[i].q.tolist()} | short[i] for i in sorted(short)]
    return result


#: The start transient excluded from the predicted peak, as from the simulated one it is compared with [s].
SETTLING_S = 0.5


def start_state(loop: FrozenLoop, robot: Robot, gains: GainSet, arm: ArmModel) -> np.ndarray:
    """The state at the start of a run, as a deviation from the gravity-balanced equilibrium at ``loop.q``: the
    arm at rest on the start pose with its integrators (the drives' in velocity mode, the controller's ξ in
    torque mode) and its torques at zero while gravity needs g(q0)."""
    gravity = np.asarray(pin.computeGeneralizedGravity(robot.model, arm.data, loop.q))
    state = np.zeros(loop.A.shape[0])
    state[loop.blocks["torque"]] = -gravity
    if "integrator" in loop.blocks:  # velocity mode: the drives' PI output holds gravity through its integrator
        state[loop.blocks["integrator"]] = -gravity
    else:  # torque mode: the held command and the PI integral ξ (K_i ξ = g at rest)
        _, Ki = gains.joint_gains(robot.n_joints)
        state[loop.blocks["command"]] = -gravity
        state[loop.blocks["xi"]] = -gravity / np.where(Ki > 0, Ki, np.inf)
    return state


def start_transient_peak(loop: FrozenLoop, state: np.ndarray, rows: Sequence[int], horizon: int = 3000) -> float:
    """The largest |C_rows A^k z0| for k T ≥ :data:`SETTLING_S` (the start transient after the settling time)."""
    if not rows:
        return math.nan
    C = loop.task_error[list(rows)]
    first = math.ceil(SETTLING_S / loop.period_s - 1e-9)
    z = np.linalg.matrix_power(loop.A, first) @ state
    peak = 0.0
    for _ in range(horizon):
        peak = max(peak, float(np.linalg.norm(C @ z)))
        z = loop.A @ z
    return peak


def _prediction(
    robot: Robot, gains: GainSet, task: Task, loops: Sequence[FrozenLoop], path: np.ndarray, velocity: np.ndarray,
    arm: ArmModel,
) -> dict[str, Any]:  # fmt: skip
    """The predicted peak errors after the first :data:`SETTLING_S` of the task: the start transient of the frozen
    loop at q0 (integrators at zero against gravity) plus the tracking bound, the worst over the path's
    configurations of the ℓ1 responses to the reference acceleration and the gravity torque's rate."""
    coordinates = robot.task_coordinates
    position = [i for i, c in enumerate(coordinates) if c in ("x", "y", "z")]
    angles = [i for i, c in enumerate(coordinates) if c in ("alpha", "beta", "gamma")]
    rates = []
    for q, xdot in zip(path, velocity, strict=True):
        G = np.asarray(pin.computeGeneralizedGravityDerivatives(robot.model, arm.data, q))
        rates.append(float(np.linalg.norm(G @ pseudo_inverse(arm.analytic_jacobian(q)) @ xdot)))
    rate_bound = max(rates) if rates else 0.0
    peaks_p, peaks_phi = [], []
    for loop in loops[:: max(1, len(loops) // 20)]:
        p, phi = peak_error_bound(loop, task.acceleration_bound, rate_bound, position, angles)
        peaks_p.append(p)
        peaks_phi.append(phi)
    start = start_state(loops[0], robot, gains, arm)
    start_p = start_transient_peak(loops[0], start, position)
    start_phi = start_transient_peak(loops[0], start, angles)
    tracking_p = max(peaks_p) if peaks_p else math.nan
    tracking_phi = max(peaks_phi) if peaks_phi else math.nan
    return {
        "position_m": start_p + tracking_p if position else None,
        "orientation_rad": start_phi + tracking_phi if angles else None,
        "after_s": SETTLING_S,
        "start_transient": {"position_m": start_p, "orientation_rad": start_phi},
        "tracking": {"position_m": tracking_p, "orientation_rad": tracking_phi},
        "acceleration_bound": task.acceleration_bound,
        "gravity_torque_rate_bound_Nm_per_s": rate_bound,
        "method": (
            "after the first 0.5 s: the frozen loop's start transient at q0 (integrators at zero against gravity) "
            "plus the ℓ1 norms of its responses to the reference acceleration and the gravity torque's rate times "
            "their bounds along the task, the worst over the path's configurations"
        ),
    }


def format_linear_certificate(certificate: LinearCertificate) -> str:
    """Plain-text report of the frozen-configuration certificate."""
    c = certificate
    sr, ly, mg, sm, pe = c.spectral_radius, c.common_lyapunov, c.margins, c.slowest_mode, c.predicted_peak_error
    lines = [
        c.statement,
        f"  spectral radius per RMRC period: max {sr['max']:.6g} (along the task {sr['along_task_max']}) over "
        f"{c.configurations['domain']} domain and {c.configurations['task']} task-path configurations",
        "  common quadratic Lyapunov function over "
        + (f"{ly['over']}: found, ρ = {ly['rho']:.6g}" if ly["found"] else f"{ly['over']}: not found"),
        f"  margins (loop at a time, {mg['configurations']} configurations): gain {_fmt(mg['gain_margin_min'])},"
        f" phase {_fmt(mg['phase_margin_deg_min'])}° (worst at the {mg['at_breaking_point']} breaking point);"
        f" uniform gain margin in K: {_fmt(mg['uniform_K_gain_margin'])}",
        f"  slowest mode: |λ| = {sm['rho']:.6g} per {sm['per']}, decay time {_fmt(sm['decay_time_s'])} s, {sm['kind']}",
    ]
    if pe.get("position_m") is not None:
        lines.append(
            f"  predicted peak error over the task: |p̃| ≤ {1e3 * pe['position_m']:.4g} mm, |φ̃| ≤ "
            f"{_fmt(pe['orientation_rad'])} rad (frozen-configuration approximation)"
        )
    lines.append("  covers: " + "; ".join(c.covers))
    lines.append("  does not cover: " + "; ".join(c.does_not_cover))
    return "\n".join(lines)


def _fmt(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, float) and not math.isfinite(value):
        return "∞"
    return f"{value:.4g}"
