"""The runtime controller: RMRC of Eq. (13) and, in torque mode, the joint-velocity PI of Eqs. (14)-(15).

It talks to a servo cabinet only through the frames of one wire (:mod:`pa10_tuning.emulator`; the codec:
the PA10's ARCNET by default, or the generic wire of docs/generic_cabinet.md for an arm of any axis count), one
'C' exchange per controller period, over any :class:`~pa10_tuning.emulator.Link`: the in-process lockstep link
of the simulator, or UDP to ``pa10-tune emulate`` (or to a real cabinet bridge).

Per period k, with the state q_k, q̇_k decoded from the cabinet's reply:

* x̃_k = x_d(t_k) - h(q_k) (angle errors wrapped to (-π, π]);
* v_d = J†(ẋ_d + K x̃) + (I - J†J) q̇0(q), q̇0 of Eq. (55) with gain λ (Eq. (13));
* torque mode (Case A): ṽ = v_d - q̇, τ_k = K_p ṽ_k + K_i ξ_k (Eq. (14)), then ξ_{k+1} = ξ_k + T ṽ_k
  (Eq. (15), forward Euler), sent as torque counts with the torque-mode bit; the gain set's architecture may add
  the nominal model's gravity ĝ(q_k) and schedule the PI on diag(M̂(q_k)) (:func:`~.architecture.inner_torque`,
  docs/theory.md §16);
* velocity mode (Case B): v_d is sent as speed counts; the drives' own PI closes the inner loop.

The command computed from the reply of period k is sent at period k + 1: one period of computation
delay, as the sampled-data check assumes.

A session (:func:`run_session`, docs/arcnet.md §2.10): optionally 'A' for every axis, then 'S'; optionally a
'C' with brakes on and servo off that only reads where the arm is, refused (:class:`StartPoseError`) when it
is not at the task's q0; then one 'C' per period, every reply checked for alarms, an uncontrollable arm and
servos switched off (docs/arcnet.md §2.7); finally 'E'.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from scipy.linalg import lapack

from .architecture import ControllerModel, inner_torque, loop_architecture, uses_model
from .emulator import (
    ARCNET_PA10,
    BRAKE,
    CABINET_NODE,
    CONTROLLER_NODE,
    POWER_OFF,
    SERVO_COMM_TIMEOUT,
    SERVO_ON,
    TORQUE_MODE,
    UNCONTROLLABLE,
    ClearAlarm,
    Codec,
    ControlCommand,
    ControlReply,
    EmulatorError,
    Link,
    Packet,
    Refusal,
    Scaling,
    SimpleCommand,
)
from .emulator.protocol import ALARM_CODE_MASK, alarm_code
from .errors import InputError, ToolkitError
from .gains import GainSet
from .model import ArmModel
from .robot import Robot
from .task import Task, cycloid

Case = Literal["A", "B"]
_ALARM_BITS = ALARM_CODE_MASK | UNCONTROLLABLE
_STOP_BITS = _ALARM_BITS | POWER_OFF
#: The shipped task whose start configuration is the arm's home configuration (:func:`home_configuration`).
HOME_TASK = "paper_line"
_cholesky_solve = lapack.dposv  # (J Jᵀ) y = r by Cholesky: a direct LAPACK call, no numpy.linalg wrapper


class LinkError(ToolkitError):
    """The cabinet did not answer, or answered with something other than the expected reply."""


class LostReply(LinkError):
    """No reply came to a 'C' command (lost on the way there or back, or the cabinet dropped it)."""


class StartPoseError(InputError):
    """The arm is not at the task's start configuration q0: the first command would be a step (docs/arcnet.md §2.10)."""


def home_configuration(robot: Robot, s_min: float = 0.1) -> np.ndarray:
    """The arm's home configuration [rad], (n,): where ``pa10-tune emulate`` starts the arm without a task.

    It is the start configuration q0 of the shipped task :data:`HOME_TASK` (paper_line:
    (-45, -45, 25, -90, -50, 85, -70) deg), the toolkit's choice (MHI's own home pose is not public): inside
    the joint limits and away from singularities, so that the RMRC of Eq. (13) is defined there, unlike q = 0,
    the stretched arm, where J loses rank.

    Args:
        robot: The arm.
        s_min: Smallest admissible σ_min(J) at home (the bounds' default).

    Raises:
        InputError: That configuration does not fit this robot (other joint count, outside its limits, or
            σ_min(J) < ``s_min``): give the start configuration explicitly (a task).
    """
    from .task import load_task

    q = load_task(HOME_TASK).start_configuration_rad.copy()
    where = f"the home configuration (q0 of {HOME_TASK}) of robot {robot.name}"
    if q.shape != (robot.n_joints,) or not np.all((robot.lower_limit_rad <= q) & (q <= robot.upper_limit_rad)):
        raise InputError("--task", None, f"a task whose q0 to start at: {where} is not within its joint limits")
    sigma_min = float(np.linalg.svd(ArmModel(robot).analytic_jacobian(q), compute_uv=False)[-1])
    if sigma_min < s_min:
        raise InputError(
            "--task", None, f"a task whose q0 to start at: {where} is singular (σ_min(J) = {sigma_min:.3g})"
        )
    return q


def wrap_angles(error: np.ndarray, angle_rows: np.ndarray) -> np.ndarray:
    """Wrap the Euler-angle rows of a task error to [-π, π) (in place on a copy)."""
    wrapped = error.copy()
    if angle_rows.size:
        wrapped[angle_rows] = (wrapped[angle_rows] + math.pi) % (2 * math.pi) - math.pi
    return wrapped


@dataclass(frozen=True)
class ControlStep:
    """What the controller computed at one period (for logs)."""

    time_s: float
    q: np.ndarray
    qdot: np.ndarray
    x_error: np.ndarray
    v_desired: np.ndarray
    v_error: np.ndarray
    xi: np.ndarray
    torque: np.ndarray | None


class TwoLoopController:
    """RMRC + joint-velocity PI (torque mode) or RMRC alone (velocity mode), in counts on the wire.

    Args:
        robot: The arm (kinematics for h, J, J†).
        gains: The gain set; Case A needs known K_p, K_i.
        task: The task: cycloid of Eq. (54) from h(q0), secondary task of Eq. (55).
        case: ``A`` (torque mode, PI here) or ``B`` (velocity mode, PI in the drives).
        scaling: Count scaling of the cabinet, one axis per axis slot of the codec (default: the PA10's, 7).
        model: The controller's nominal model for the ``pi+gravity`` and ``scheduled`` architectures (default:
            ``robot`` itself); a simulation of a perturbed arm passes the nominal arm here.
        codec: The cabinet's wire (default :data:`~pa10_tuning.emulator.ARCNET_PA10`). ARCNET has 7 axis slots:
            an arm of fewer joints leaves the last ones unused (as the PA10-6CE does, docs/arcnet.md §2.12);
            a :class:`~pa10_tuning.emulator.GenericCodec` must have exactly the arm's joint count.

    Raises:
        InputError: The case, the gains, the codec's or the scaling's axis count do not fit.
    """

    def __init__(
        self, robot: Robot, gains: GainSet, task: Task, case: Case, scaling: Scaling | None = None,
        model: Robot | None = None, codec: Codec | None = None,
    ) -> None:  # fmt: skip
        self.codec: Codec = codec if codec is not None else ARCNET_PA10
        n, slots = robot.n_joints, self.codec.n_axes
        if n > slots or (n != slots and self.codec is not ARCNET_PA10):
            raise InputError(
                "codec", f"{self.codec.name} with {slots} axes",
                f"a codec for the {n} joints of {robot.name} (the generic codec: exactly {n} axes)",
            )  # fmt: skip
        if case not in ("A", "B"):
            raise InputError("case", case, "'A' (torque mode) or 'B' (velocity mode)")
        if case == "A" and not gains.inner_gains_known:
            raise InputError("case", case, "known PI gains for torque mode (the gain file has none): use case B")
        self.robot, self.gains, self.task, self.case = robot, gains, task, case
        self.arm = ArmModel(robot)
        self.scaling = scaling or Scaling()
        if self.scaling.n_axes != slots:
            raise InputError("scaling", f"{self.scaling.n_axes} axes", f"{slots} axes (the codec's axis slots)")
        #: Axis blocks per 'C' command: the codec's (7 on ARCNET, the last ones unused for a smaller arm).
        self.axis_slots = slots
        self._encode = self.codec.encode
        self.rmrc_period_s = gains.controller_period_s
        if case == "A":  # the PI runs here at its own period, a divisor of the RMRC period: one frame per PI step
            ratio = gains.controller_period_s / gains.inner_period_s
            if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
                raise InputError(
                    "inner_loop.period_s", gains.inner_period_s,
                    f"a divisor of controller.period_s = {gains.controller_period_s:g} s"
                    " when the PI runs in the controller",
                )  # fmt: skip
            self.period_s, self.frames_per_rmrc = gains.inner_period_s, max(1, round(ratio))
        else:
            self.period_s, self.frames_per_rmrc = gains.controller_period_s, 1
        self._frame = 0
        self._held: tuple[np.ndarray, np.ndarray] | None = None
        self.start_pose = self.arm.pose(task.start_configuration_rad)
        self.angle_rows = np.array(
            [i for i, c in enumerate(robot.task_coordinates) if c in ("alpha", "beta", "gamma")], dtype=int
        )
        gains_pair: tuple[np.ndarray, np.ndarray] = (
            gains.joint_gains(n) if gains.inner_gains_known else (np.zeros(n), np.zeros(n))
        )
        self.Kp, self.Ki = gains_pair
        self.architecture = loop_architecture(case, gains)
        self.model: ControllerModel | None = ControllerModel(model or robot) if uses_model(self.architecture) else None
        self.xi = np.zeros(n)
        self.sequence = 0
        self._displacement = task.displacement_vector(robot.task_coordinates)
        self._identity = np.eye(n)
        self._statuses = [SERVO_ON | (TORQUE_MODE if case == "A" else 0)] * slots

    def _next_sequence(self) -> int:
        self.sequence = (self.sequence + 1) % 0x80
        return self.sequence

    def packet(self, message: ControlCommand | SimpleCommand | ClearAlarm) -> Packet:
        """The packet carrying ``message`` from the controller (0xFF) to the cabinet (0xFE), in the codec's wire."""
        return Packet(CONTROLLER_NODE, CABINET_NODE, self._encode(message))

    def start_packet(self) -> Packet:
        """The 'S' packet that starts control mode."""
        return self.packet(SimpleCommand(self._next_sequence(), "S"))

    def end_packet(self) -> Packet:
        """The 'E' packet that ends control mode (brakes on)."""
        return self.packet(SimpleCommand(self._next_sequence(), "E"))

    def clear_alarm_packets(self) -> list[Packet]:
        """One 'A' per axis slot, 1..n (the production driver's numbering, docs/arcnet.md §2.2; 1..7 on ARCNET)."""
        return [self.packet(ClearAlarm(self._next_sequence(), axis)) for axis in range(1, self.axis_slots + 1)]

    def brake_command(self) -> ControlCommand:
        """Brakes on, servo off, zero command: a 'C' that moves nothing and reads the state (docs/arcnet.md §2.10)."""
        return ControlCommand.from_arrays(self._next_sequence(), np.full(self.axis_slots, BRAKE, dtype=np.int64))

    def hold_command(self) -> ControlCommand:
        """Servo on, brakes released, zero command: the first 'C' before a reply is known."""
        status = SERVO_ON | (TORQUE_MODE if self.case == "A" else 0)
        return ControlCommand.from_arrays(self._next_sequence(), np.full(self.axis_slots, status, dtype=np.int64))

    def state_from_reply(self, reply: ControlReply) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles [rad] and speeds [rad/s] decoded from a 'C' reply's counts (docs/arcnet.md §2.8)."""
        n = self.robot.n_joints
        axes = reply.axes[:n]
        angles = self.scaling.counts_to_angle(np.array([a.angle_counts for a in axes], dtype=float))
        speeds = self.scaling.counts_to_speed(np.array([a.speed_counts for a in axes], dtype=float))
        return angles, speeds

    def rmrc(self, time_s: float, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Task error x̃ (m,) and the RMRC joint-velocity reference v_d (n,) of Eq. (13) at time t [s].

        ``v_d = J†(ẋ_d + K x̃) + (I - J†J) q̇0(q)`` with J† = Jᵀ(J Jᵀ)⁻¹ (Eq. (3)), the cycloid of Eq. (54)
        and q̇0 of Eq. (55), evaluated as ``Jᵀ y + q̇0`` with ``(J Jᵀ) y = ẋ_d + K x̃ - J q̇0`` (the same
        vector; one Cholesky solve instead of forming J†).

        Raises:
            numpy.linalg.LinAlgError: J Jᵀ is not positive definite (a singular configuration).
        """
        phi, phi_dot, _ = cycloid(float(time_s), self.task.duration_s)  # Eq. (54), as Task.desired
        x_d = self.start_pose + self._displacement * phi
        pose, jacobian = self.arm.pose_and_jacobian(q)
        x_error = wrap_angles(x_d - pose, self.angle_rows)
        rhs = self._displacement * phi_dot + self.gains.K @ x_error
        q0dot = None
        if self.task.secondary is not None and self.gains.null_space_gain > 0:
            q0dot = self.task.secondary.null_space_velocity(q, self.gains.null_space_gain)
            rhs = rhs - jacobian @ q0dot
        _, y, info = _cholesky_solve(jacobian @ jacobian.T, rhs)
        if info != 0:
            raise np.linalg.LinAlgError(f"J Jᵀ is not positive definite at q = {np.round(q, 4).tolist()} (singular)")
        v_desired = jacobian.T @ y
        return x_error, v_desired if q0dot is None else v_desired + q0dot

    def compute(self, time_s: float, q: np.ndarray, qdot: np.ndarray) -> tuple[ControlCommand, ControlStep]:
        """The command for the next frame from the state measured at ``time_s`` (Eqs. (13)-(15), (54), (55)).

        The RMRC reference is recomputed every ``frames_per_rmrc`` frames (every RMRC period) and held
        in between; the PI (torque mode) runs at every frame.
        """
        if self._held is None or self._frame % self.frames_per_rmrc == 0:
            self._held = self.rmrc(time_s, q)
        self._frame += 1
        x_error, v_desired = self._held
        v_error = v_desired - qdot
        n = q.size
        spare = self.axis_slots - n
        unused = [0] * spare  # axis slots beyond the arm's joints (ARCNET for an arm of fewer than 7)
        if self.case == "A":
            torque = inner_torque(self.architecture, self.model, q, v_error, self.xi, self.Kp, self.Ki)
            xi = self.xi.copy()
            self.xi = self.xi + self.period_s * v_error
            counts = self.scaling.joint_torque_counts_list(torque.tolist() + [0.0] * spare)[:n] + unused
            command = ControlCommand.from_arrays(self._next_sequence(), self._statuses, torque_counts=counts)
        else:
            torque, xi = None, self.xi.copy()
            counts = self.scaling.speed_counts_list(v_desired.tolist()) + unused
            command = ControlCommand.from_arrays(self._next_sequence(), self._statuses, speed_counts=counts)
        return command, ControlStep(time_s, q, qdot, x_error, v_desired, v_error, xi, torque)

    def exchange(self, link: Link, command: ControlCommand, reply_length: int = 74) -> ControlReply:
        """Send one 'C' command and decode the cabinet's reply; raise :class:`LinkError` if there is none, or a
        refusal (the generic wire, docs/generic_cabinet.md §3)."""
        packet = link.exchange(Packet(CONTROLLER_NODE, CABINET_NODE, self._encode(command)))
        if packet is None:
            raise LostReply(f"no reply to 'C' (seq {command.seq}) from the cabinet")
        reply = self.codec.decode_reply(packet.data, reply_length)
        if isinstance(reply, Refusal):
            raise LinkError(f"the cabinet refused 'C' seq {command.seq}: {reply.reason} (code {reply.code})")
        if not isinstance(reply, ControlReply) or reply.seq != command.seq:
            raise LinkError(
                f"unexpected reply {type(reply).__name__} (seq {getattr(reply, 'seq', '?')}) to 'C' seq {command.seq}"
            )
        return reply


def reply_alarm(reply: ControlReply, servo_expected: bool = True) -> str | None:
    """A reason to stop when the reply reports an alarm code, an uncontrollable arm, or (``servo_expected``) an
    axis whose servo power is off: the cabinet left control mode ('E', a stop) (docs/arcnet.md §2.7)."""
    mask = _STOP_BITS if servo_expected else _ALARM_BITS
    if not (reply.master_status & UNCONTROLLABLE) and not any(a.status & mask for a in reply.axes):
        return None  # the common case, checked in one pass
    for j, axis in enumerate(reply.axes):  # an axis with an alarm code first: it names the cause
        code = alarm_code(axis.status)
        if code:
            meaning = " = communication timeout: the watchdog tripped" if code == SERVO_COMM_TIMEOUT else ""
            return f"cabinet alarm on axis {j + 1} (status 0x{axis.status:04X}, code 0x{code:02X}{meaning})"
    for j, axis in enumerate(reply.axes):
        if axis.status & UNCONTROLLABLE:
            return f"cabinet alarm: axis {j + 1} uncontrollable (status 0x{axis.status:04X})"
    if reply.master_status & UNCONTROLLABLE:
        return f"cabinet reports the arm uncontrollable (master status 0x{reply.master_status:04X})"
    if servo_expected:
        for j, axis in enumerate(reply.axes):
            if axis.status & POWER_OFF:
                return (
                    f"servo power off on axis {j + 1} (status 0x{axis.status:04X}): the cabinet left control mode"
                    " (an 'E' or a stop)"
                )
    return None


@dataclass
class SessionLog:
    """Per-period records of a control session (lists, stacked by :meth:`arrays`).

    Attributes:
        ended: ``"completed"``, or why the session ended early.
        started: The cabinet answered 'S' (False: the session never ran).
        periods: Periods whose reply was accepted and answered with a command.
        start_deviation_rad: Largest |q - q0| measured before the first command, when checked [rad].
    """

    records: dict[str, list[Any]] = field(
        default_factory=lambda: {k: [] for k in ("t", "x_error", "xi", "v_error", "z_norm", "tau", "q", "qdot")}
    )
    ended: str = "completed"
    started: bool = False
    periods: int = 0
    overruns: int = 0
    lost_replies: int = 0
    start_deviation_rad: float | None = None

    def add(self, step: ControlStep, xi: np.ndarray, torque: np.ndarray) -> None:
        z_norm = math.sqrt(float(step.x_error @ step.x_error) + float(xi @ xi) + float(step.v_error @ step.v_error))
        for key, value in (("t", step.time_s), ("x_error", step.x_error), ("xi", xi), ("v_error", step.v_error),
                           ("z_norm", z_norm), ("tau", torque), ("q", step.q), ("qdot", step.qdot)):  # fmt: skip
            self.records[key].append(value)

    def arrays(self, n: int, m: int) -> dict[str, np.ndarray]:
        shapes = {"t": (0,), "z_norm": (0,), "x_error": (0, m)}
        return {k: np.array(v) if v else np.zeros(shapes.get(k, (0, n))) for k, v in self.records.items()}


def run_session(
    controller: TwoLoopController,
    link: Link,
    duration_s: float,
    between: Callable[[int], bool],
    *,
    check: Callable[[ControlReply, np.ndarray, np.ndarray], str | None] | None = None,
    integral: Callable[[ControlStep], np.ndarray] | None = None,
    applied: Callable[[ControlStep], np.ndarray] | None = None,
    log_every: int = 1,
    reply_length: int = 74,
    measure: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
    tolerate_lost_replies: bool = False,
    clear_alarms: bool = False,
    start_tolerance_rad: float | None = None,
) -> SessionLog:
    """Run [A per axis slot,] S, [a braked 'C' to read the start,] one 'C' per period for ``duration_s``, then E
    (docs/arcnet.md §2.10).

    Every 'C' reply is checked (:func:`reply_alarm`): an alarm code, an uncontrollable arm or an axis whose servo
    is off ends the session before another command is sent. Never raises on a failing link, an alarm or a
    singular configuration: :attr:`SessionLog.ended` says why the session ended.

    Args:
        controller: The controller.
        link: Lockstep or UDP link to the cabinet.
        duration_s: Session length [s].
        between: Called after period k's exchange to let time pass (advance the lockstep cabinet, or
            sleep until the next period); returns False when the period was overrun.
        check: Extra stop condition on (reply, q, q̇); :func:`reply_alarm` is always checked.
        integral: The PI integral state ξ for the log (default: the controller's own).
        applied: The applied joint torque for the log (default: the controller's command).
        log_every: Log every k-th RMRC period.
        reply_length: Expected 'C' reply length (74, 82 or 84).
        measure: Turns the decoded (q, q̇) into what the controller sees (sensor models of a campaign).
        tolerate_lost_replies: When a 'C' gets no reply, count it, keep the last command for the next period
            and go on (the cabinet's watchdog decides when too many are lost); otherwise stop with a link error.
        clear_alarms: Send 'A' for every axis before 'S', which clears latched alarms (a watchdog trip of an
            earlier session) and returns an alarmed cabinet to STOP (docs/arcnet.md §5.8).
        start_tolerance_rad: When given, after 'S' send one 'C' with brakes on and servo off, read the measured
            configuration q and refuse to start unless max_j |q_j - q0_j| <= this tolerance [rad].

    Raises:
        StartPoseError: The measured start configuration is beyond ``start_tolerance_rad`` from the task's q0
            ('E' has been sent; no command that moves the arm was).
    """
    log = SessionLog()
    n = controller.robot.n_joints
    period = controller.period_s
    log_every = log_every * controller.frames_per_rmrc  # log at RMRC periods, where x̃ is fresh
    if clear_alarms:
        for axis, packet in enumerate(controller.clear_alarm_packets(), start=1):
            try:
                answered = link.exchange(packet) is not None
            except EmulatorError as exc:
                log.ended = f"link error on 'A' for axis {axis}: {exc}"
                return log
            if not answered:
                log.ended = f"the cabinet did not answer 'A' for axis {axis}"
                return log
    try:
        if link.exchange(controller.start_packet()) is None:
            log.ended = "the cabinet did not answer 'S'"
            return log
    except EmulatorError as exc:
        log.ended = f"link error on 'S': {exc}"
        return log
    log.started = True
    if start_tolerance_rad is not None:
        refusal = _check_start(controller, link, reply_length, start_tolerance_rad, log)
        if refusal is not None or log.ended != "completed":
            _end_session(controller, link)
            if refusal is not None:
                raise refusal
            return log
    command = controller.hold_command()
    steps = round(duration_s / period)
    for k in range(steps + 1):
        time_s = k * period
        try:
            reply = controller.exchange(link, command, reply_length)
        except LostReply as exc:
            if not tolerate_lost_replies:
                log.ended = f"link error at t = {time_s:.3f} s: {exc}"
                break
            log.lost_replies += 1
            if not between(k):
                log.overruns += 1
            continue
        except (LinkError, EmulatorError) as exc:
            log.ended = f"link error at t = {time_s:.3f} s: {exc}"
            break
        q, qdot = controller.state_from_reply(reply)
        if measure is not None:
            q, qdot = measure(q, qdot)
        reason = reply_alarm(reply)
        if reason is None and check is not None:
            reason = check(reply, q, qdot)
        if reason is not None:
            log.ended = f"stopped at t = {time_s:.3f} s: {reason}"
            break
        try:
            command, step = controller.compute(time_s, q, qdot)
        except np.linalg.LinAlgError as exc:
            log.ended = f"stopped at t = {time_s:.3f} s: singular configuration, no RMRC reference: {exc}"
            break
        log.periods += 1
        if k % log_every == 0:
            torque = applied(step) if applied is not None else (step.torque if step.torque is not None else np.zeros(n))
            log.add(step, integral(step) if integral is not None else step.xi, torque)
        if not between(k):
            log.overruns += 1
    _end_session(controller, link)
    return log


def _end_session(controller: TwoLoopController, link: Link) -> None:
    """Send 'E' (brakes on); a failing link changes nothing of how the session ended."""
    try:
        link.exchange(controller.end_packet())
    except EmulatorError:
        pass


def _check_start(
    controller: TwoLoopController, link: Link, reply_length: int, tolerance_rad: float, log: SessionLog
) -> StartPoseError | None:
    """Read the arm's configuration with a braked 'C' and compare it with the task's q0 (docs/arcnet.md §2.10).

    Returns the refusal when the arm is too far; sets ``log.ended`` when the reply is missing or reports an
    alarm (a cabinet that ignored 'S').
    """
    try:
        reply = controller.exchange(link, controller.brake_command(), reply_length)
    except (LinkError, EmulatorError) as exc:
        log.ended = f"link error before the first command: {exc}"
        return None
    reason = reply_alarm(reply, servo_expected=False)
    if reason is not None:
        log.ended = f"stopped before the first command: {reason}"
        return None
    q, _ = controller.state_from_reply(reply)
    q0 = controller.task.start_configuration_rad
    deviation = np.abs(q - q0)
    joint = int(np.argmax(deviation))
    log.start_deviation_rad = float(deviation[joint])
    if log.start_deviation_rad <= tolerance_rad:
        return None
    return StartPoseError(
        f"measured start configuration: max |q - q0| [rad] (joint {joint + 1} at {math.degrees(q[joint]):.2f} deg,"
        f" q0 {math.degrees(q0[joint]):.2f} deg)",
        round(log.start_deviation_rad, 6),
        f"at most {tolerance_rad:g} rad: the first command would be a step; move the arm to the task's q0 first",
    )
