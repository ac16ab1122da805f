"""Stage 4: closed-loop simulation, frame by frame against the emulated servo cabinet.

* Cases A and B (chapter §6.3): the :class:`~pa10_tuning.runtime.TwoLoopController` at its period
  exchanges one encoded 'C' frame per period with a :class:`~pa10_tuning.emulator.Cabinet` through the
  lockstep link; the cabinet's drives (torque mode for A, their own velocity PI for B) run at the drive
  tick (400 µs) on a :class:`RigidBodyPlant`.
* Case C (RMRC inside the cabinet's motion-control board) is not modelled: the board's cycle, gains and
  filters are not public, and a guess would not be a credible model of it.
* ``ideal``: the continuous-time closed loop of Eq. (27) (RMRC (13) + PI (14)-(15), no sampling, no
  friction) integrated by scipy's Radau method, the system Proposition 1 speaks about; with a
  certificate, |z(t)| is checked against σ and, after the reaching time T, against the ultimate bound.

The plant (:mod:`.plant`) integrates Pinocchio's forward dynamics by semi-implicit Euler at the drive tick.
Between frames, the drives and the plant run in a tick engine (:mod:`.engines`): ``fast`` (compiled, the
default) or ``reference`` (the Python oracle); frames, the cabinet's state machine and the controller are the
same code with either.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from ..certificate import Certificate
from ..emulator import Cabinet, CabinetSettings, CabinetState, DriveSettings, LockstepLink
from ..errors import InputError
from ..fileio import jsonable, write_atomic, write_json_atomic
from ..gains import GainSet
from ..robot import Robot
from ..runtime import ControlStep, SessionLog, TwoLoopController, run_session
from ..task import Task
from .engines import check_engine, engine_label, make_engine
from .plant import RigidBodyPlant

SimulationCase = Literal["A", "B", "C", "ideal"]


@dataclass(frozen=True)
class SimulationOptions:
    """Choices of a simulation run.

    Attributes:
        case: ``A``, ``B``, ``C`` (refused: not modelled) or ``ideal`` (continuous time, Eq. (27)).
        duration_s: Simulated time [s]; default the task's duration.
        friction: Apply the robot file's friction (sampled cases only; ``ideal`` has none by design).
        viscous_Nm_s_per_rad, coulomb_Nm: Friction overrides per joint.
        initial_offset_rad: Joint offset of the start configuration from the task's q0 [rad], (n,).
        watchdog_s: Cabinet watchdog; default the emulator's (lets a 10 ms period run).
        log_every: Log every k-th controller period (sampled cases) or output step (ideal).
        ideal_output_s: Output step of the ideal mode [s].
        engine: Tick engine between frames: ``fast`` (compiled; falls back to ``reference`` with a notice when
            it cannot be built) or ``reference`` (the Python oracle).
    """

    case: SimulationCase = "B"
    duration_s: float | None = None
    friction: bool = True
    viscous_Nm_s_per_rad: tuple[float, ...] | None = None
    coulomb_Nm: tuple[float, ...] | None = None
    initial_offset_rad: tuple[float, ...] | None = None
    watchdog_s: float | None = None
    log_every: int = 1
    ideal_output_s: float = 0.01
    engine: str = "fast"

    def __post_init__(self) -> None:
        check_engine(self.engine)
        if self.case not in ("A", "B", "C", "ideal"):
            raise InputError("case", self.case, "one of A, B, C, ideal")
        if self.case == "C":
            raise InputError(
                "case", "C", "A, B or ideal: Case C (RMRC in the cabinet's motion-control board) is not modelled, "
                "because the board's cycle, gains and filters are not public"
            )  # fmt: skip
        if self.duration_s is not None and not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise InputError("duration_s", self.duration_s, "a positive duration [s]")
        if not isinstance(self.log_every, int) or self.log_every < 1:
            raise InputError("log_every", self.log_every, "a whole number >= 1")


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """A simulated run: the logs and a summary.

    Attributes:
        log: Arrays keyed by name: ``t`` (N,), ``x_error`` (N, m), ``xi`` (N, n), ``v_error`` (N, n),
            ``z_norm`` (N,), ``tau`` (N, n), ``q`` (N, n), ``qdot`` (N, n) [SI].
        summary: RMS errors (chapter Table 3), max |z| against σ, tail |z| against the ultimate bound,
            frame statistics, and how the run ended.
    """

    log: Mapping[str, np.ndarray]
    summary: Mapping[str, Any]

    @property
    def diverged(self) -> bool:
        return self.summary["ended"] != "completed"

    def save(self, out_dir: str | Path) -> list[Path]:
        """Write ``log.npz`` and ``summary.json`` atomically into ``out_dir``."""
        import io

        folder = Path(out_dir)
        buffer = io.BytesIO()
        arrays: dict[str, Any] = {k: np.asarray(v) for k, v in self.log.items()}
        np.savez_compressed(buffer, **arrays)
        return [
            write_atomic(folder / "log.npz", buffer.getvalue()),
            write_json_atomic(folder / "summary.json", jsonable(self.summary)),
        ]


def _rms(values: np.ndarray, times: np.ndarray, window_s: float) -> float:
    inside = times <= window_s + 1e-12
    if not np.any(inside):
        return math.nan
    return float(np.sqrt(np.mean(np.sum(values[inside] ** 2, axis=1))))


def summarise(
    log: Mapping[str, np.ndarray],
    robot: Robot,
    task: Task,
    case: str,
    ended: str,
    certificate: Certificate | None,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The run summary: RMS(p̃), RMS(φ̃) over the task duration (chapter Table 3) and the bound checks."""
    coordinates = robot.task_coordinates
    position = [i for i, c in enumerate(coordinates) if c in ("x", "y", "z")]
    angles = [i for i, c in enumerate(coordinates) if c in ("alpha", "beta", "gamma")]
    t, x_error, z_norm = log["t"], log["x_error"], log["z_norm"]
    rms_p = _rms(x_error[:, position], t, task.duration_s) if position else math.nan
    rms_phi = _rms(x_error[:, angles], t, task.duration_s) if angles else math.nan
    summary: dict[str, Any] = {
        "case": case,
        "ended": ended,
        "simulated_s": float(t[-1]) if t.size else 0.0,
        "rms_position_error_m": rms_p,
        "rms_position_error_mm": rms_p * 1e3,
        "rms_orientation_error_rad": rms_phi,
        "rms_orientation_error_deg": math.degrees(rms_phi) if math.isfinite(rms_phi) else math.nan,
        "rms_window_s": task.duration_s,
        "max_z_norm": float(np.max(z_norm)) if z_norm.size else math.nan,
        "max_abs_torque_Nm": np.max(np.abs(log["tau"]), axis=0).tolist() if log["tau"].size else None,
        "chapter_table_3": {"A": [4.379, 0.021], "B": [1.816, 0.015], "C": [6.065, 0.014], "note": (
            "RMS(p̃), RMS(φ̃) as printed (units not given; Table 1's trajectory was lost, so only orders of "
            "magnitude compare)")},
    }  # fmt: skip
    if certificate is not None:
        point = certificate.point
        summary["certificate"] = {
            "certified": certificate.certified,
            "verdict": certificate.verdict,
            "r0": certificate.task.r0,
            "initial_z_within_r0": bool(z_norm[0] <= certificate.task.r0 * (1 + 1e-9)) if z_norm.size else None,
        }
        if certificate.certified and point is not None:
            reaching = certificate.reaching or {}
            after = float(reaching.get("reaching_time_s", math.inf))
            tail = z_norm[t >= after] if math.isfinite(after) else np.array([])
            summary["certificate"].update(
                {
                    "sigma": point.sigma,
                    "max_z_within_sigma": bool(np.max(z_norm) <= point.sigma) if z_norm.size else None,
                    "ultimate_bound": certificate.ultimate_bound,
                    "reaching_time_s": after,
                    "tail_max_z": float(np.max(tail)) if tail.size else None,
                    "tail_within_ultimate_bound": (
                        bool(np.max(tail) <= reaching.get("factor", 1.0) * (certificate.ultimate_bound or math.inf))
                        if tail.size
                        else None
                    ),
                    "conditional_on": "q(t) in D_q; continuous time and no friction only for the ideal case",
                }
            )  # fmt: skip
    if extra:
        summary.update(extra)
    return summary


def simulate(
    robot: Robot,
    gains: GainSet,
    task: Task,
    options: SimulationOptions | None = None,
    certificate: Certificate | None = None,
) -> SimulationResult:
    """Run one case (A, B or ideal) on the task; divergence ends the run with a summary, not an exception."""
    options = options or SimulationOptions()
    if options.case == "ideal":
        return simulate_ideal(robot, gains, task, options, certificate)
    if robot.n_joints != 7:
        raise InputError(
            "robot", robot.name, "a 7-axis arm for the PA10 cabinet emulator (use case 'ideal' for others)"
        )
    duration = options.duration_s or task.duration_s
    q0 = task.start_configuration_rad + (np.array(options.initial_offset_rad) if options.initial_offset_rad else 0.0)
    viscous = None if options.viscous_Nm_s_per_rad is None else np.array(options.viscous_Nm_s_per_rad)
    coulomb = None if options.coulomb_Nm is None else np.array(options.coulomb_Nm)
    plant = RigidBodyPlant(robot, q0, options.friction, viscous, coulomb)
    settings = CabinetSettings(
        watchdog_s=options.watchdog_s or CabinetSettings().watchdog_s,
        joint_lower_rad=tuple(robot.lower_limit_rad), joint_upper_rad=tuple(robot.upper_limit_rad),
    )  # fmt: skip
    drive_settings = DriveSettings()
    engine = make_engine(options.engine, plant.model)
    cabinet = Cabinet(plant, settings, drive_settings, engine=engine)
    link = LockstepLink(cabinet)
    controller = TwoLoopController(robot, gains, task, options.case)  # type: ignore[arg-type]
    n, m = robot.n_joints, robot.task_dim
    period = controller.period_s  # the frame period: the PI's in torque mode, the RMRC's in velocity mode
    drive_ki = np.array(drive_settings.velocity_ki_Nm_per_rad)[:n]

    def between(_: int) -> bool:
        link.advance(period)
        return True

    def check(reply: Any, q: np.ndarray, qdot: np.ndarray) -> str | None:
        if cabinet.state is not CabinetState.CONTROL:
            return f"the cabinet left control mode (state {cabinet.state.name})"
        if not (np.all(np.isfinite(plant.q)) and np.all(np.isfinite(plant.qdot))):
            return "diverged: the state is not finite"
        outside = (plant.q < robot.lower_limit_rad) | (plant.q > robot.upper_limit_rad)
        if np.any(outside):
            return f"diverged: joint {int(np.argmax(outside)) + 1} beyond its limit"
        return None

    def integral(step: Any) -> np.ndarray:  # Case B: the drives' PI integral, ξ = I / K_i
        return (
            step.xi if options.case == "A" else cabinet.drives.integrator_Nm[:n] / np.where(drive_ki > 0, drive_ki, 1.0)
        )

    def applied(_: Any) -> np.ndarray:
        return cabinet.drives.applied_torque_Nm[:n]

    session = run_session(
        controller, link, duration, between, check=check, integral=integral, applied=applied,
        log_every=options.log_every, reply_length=settings.reply_length,
    )  # fmt: skip
    stats = cabinet.stats_snapshot()
    frames = {
        "frames_received": stats.frames_received,
        "replies_sent": stats.replies_sent,
        "rejected": dict(stats.rejected),
        "rejected_total": stats.rejected_total,
        "watchdog_trips": stats.watchdog_trips,
        "commands": dict(stats.commands),
    }
    log = session.arrays(n, m)
    extra = {"frames": frames, "controller_period_s": gains.controller_period_s, "frame_period_s": period,
             "drive_tick_s": drive_settings.velocity_period_s,
             "integrator": "semi-implicit Euler at the drive tick", "friction": options.friction,
             "engine": engine_label(engine)}  # fmt: skip
    return SimulationResult(log, summarise(log, robot, task, options.case, session.ended, certificate, extra))


def simulate_ideal(
    robot: Robot,
    gains: GainSet,
    task: Task,
    options: SimulationOptions | None = None,
    certificate: Certificate | None = None,
) -> SimulationResult:
    """Integrate the continuous-time closed loop of Eq. (27) with scipy's Radau (stiff) method.

    The disturbance of Eq. (25) is not modelled separately: the full dynamics (8) are integrated.

    RMRC (13) with the null-space term, PI (14)-(15) with the gain file's K_p, K_i (the emulator's
    drive PI when the file has none), no friction, no sampling: the system of Proposition 1.
    """
    options = options or SimulationOptions(case="ideal")
    n, m = robot.n_joints, robot.task_dim
    duration = options.duration_s or task.duration_s
    if gains.inner_gains_known:
        Kp, Ki = gains.joint_gains(n)
    else:
        drive = DriveSettings()
        Kp = np.array(drive.velocity_kp_Nm_s_per_rad)[:n]
        Ki = np.array(drive.velocity_ki_Nm_per_rad)[:n]
    law = TwoLoopController(robot, gains, task, "B")  # its RMRC law only; the PI is integrated here
    data = robot.model.createData()

    def errors(t: float, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        q, qdot, xi = state[:n], state[n : 2 * n], state[2 * n :]
        x_error, v_d = law.rmrc(t, q)
        return x_error, v_d, v_d - qdot, xi, Kp * (v_d - qdot) + Ki * xi  # Eqs. (13)-(15)

    def dynamics(t: float, state: np.ndarray) -> np.ndarray:
        q, qdot = state[:n], state[n : 2 * n]
        _, _, v_error, _, tau = errors(t, state)
        return np.concatenate([qdot, pin.aba(robot.model, data, q, qdot, tau), v_error])

    q0 = task.start_configuration_rad + (np.array(options.initial_offset_rad) if options.initial_offset_rad else 0.0)
    state0 = np.concatenate([q0, np.zeros(2 * n)])
    times = np.arange(0.0, duration + 1e-12, options.ideal_output_s)

    def left_limits(t: float, state: np.ndarray) -> float:
        q = state[:n]
        return float(np.min(np.minimum(q - robot.lower_limit_rad, robot.upper_limit_rad - q)))

    left_limits.terminal = True  # type: ignore[attr-defined]
    ended = "completed"
    try:
        solution = solve_ivp(
            dynamics, (0.0, duration), state0, method="Radau", t_eval=times, rtol=1e-7, atol=1e-9, events=left_limits
        )
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        empty = SessionLog().arrays(n, m)
        return SimulationResult(empty, summarise(empty, robot, task, "ideal", f"diverged: {exc}", certificate))
    if solution.status == 1:
        ended = f"diverged at t = {solution.t_events[0][0]:.3f} s: a joint reached its limit"
    elif solution.status != 0:
        ended = f"integrator stopped: {solution.message}"
    session = SessionLog()
    for k, t in enumerate(solution.t):
        if k % options.log_every == 0:
            state = solution.y[:, k]
            x_error, v_d, v_error, xi, tau = errors(float(t), state)
            step = ControlStep(float(t), state[:n], state[n : 2 * n], x_error, v_d, v_error, xi, tau)
            session.add(step, xi, tau)
    log = session.arrays(n, m)
    extra = {"integrator": "scipy Radau (rtol 1e-7, atol 1e-9)", "function_evaluations": int(solution.nfev),
             "friction": False, "sampling": "none (continuous time, Eq. (27))"}  # fmt: skip
    return SimulationResult(log, summarise(log, robot, task, "ideal", ended, certificate, extra))


def format_summary(result: SimulationResult) -> str:
    """Plain-text summary of a run."""
    s = result.summary
    lines = [
        f"Simulation case {s['case']}: {s['ended']} ({s['simulated_s']:.2f} s simulated)",
        f"  RMS(p̃) = {s['rms_position_error_mm']:.4g} mm, RMS(φ̃) = {s['rms_orientation_error_rad']:.4g} rad"
        f" ({s['rms_orientation_error_deg']:.4g} deg) over {s['rms_window_s']:g} s; chapter Table 3 (units not given):"
        f" {s['chapter_table_3'].get(s['case'], ['-', '-'])}",
        f"  max |z| = {s['max_z_norm']:.4g}",
    ]
    if "frames" in s:
        f = s["frames"]
        lines.append(
            f"  frames: {f['frames_received']} received, {f['replies_sent']} replies, {f['rejected_total']} rejected,"
            f" {f['watchdog_trips']} watchdog trips"
        )
    certificate = s.get("certificate")
    if certificate:
        lines.append(f"  certificate: {certificate['verdict']}")
        if "sigma" in certificate:
            lines.append(
                f"  max |z| {s['max_z_norm']:.4g} <= σ = {certificate['sigma']:.4g}:"
                f" {certificate['max_z_within_sigma']};"
                f" tail max |z| after T = {certificate['reaching_time_s']:.3g} s: {certificate['tail_max_z']}"
                f" (ultimate bound {certificate['ultimate_bound']:.4g})"
            )
    return "\n".join(lines)
