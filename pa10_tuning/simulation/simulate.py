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

In torque mode the inner loop is the gain set's architecture (:mod:`pa10_tuning.architecture`: ``pi``,
``pi+gravity``, ``scheduled``), whose ĝ(q) and diag(M̂(q)) are the controller's nominal model's (``model=``, by
default the plant itself): a campaign's perturbed arm is simulated with the nominal arm as that model. The
summary's ``inner_loop`` says which law ran, with which model.

The plant (:mod:`.plant`) integrates Pinocchio's forward dynamics by semi-implicit Euler at the drive tick.
Three engines run the sampled cases (:mod:`.engines`): ``compiled`` (the default: the whole session in one
native call, :mod:`.compiled`), ``fast`` (this module's Python session with the drives and the plant compiled
between frames, :mod:`.fast`) and ``reference`` (all Python, the oracle). Both Python engines run the same
session, controller, codec and cabinet as the live path; the compiled twin reproduces them and is checked
against them frame by frame (tests/test_compiled_engine.py).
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

from ..architecture import ControllerModel, inner_torque, uses_model
from ..certificate import Certificate
from ..certificates.linear.model_terms import controller_model_id
from ..drive_model import ArmDrives, arm_drives
from ..emulator import (
    Cabinet,
    CabinetSettings,
    CabinetState,
    ControlCommand,
    ControlReply,
    DriveBank,
    EmulatorError,
    LockstepLink,
    codec_for,
)
from ..errors import InputError, SchemaError
from ..fileio import jsonable, write_atomic, write_json_atomic
from ..gains import GainSet
from ..robot import Robot
from ..runtime import ControlStep, SessionLog, TwoLoopController, run_session
from ..task import Task, check_duration
from .compiled import WIRE_FIELDS, TwinLibrary, TwinRun, run_twin
from .engines import DEFAULT_ENGINE, check_engine, choose_engine, engine_label, make_engine
from .fast import tick_parameters
from .plant import RigidBodyPlant
from .schedule import JITTER_LIMIT_SHARE, frame_schedule, random_streams
from .summary import format_summary as _format_summary
from .summary import summarise

SimulationCase = Literal["A", "B", "C", "ideal"]
#: The files :meth:`SimulationResult.save` writes into its folder.
RUN_FILES = ("log.npz", "summary.json")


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
        engine: ``compiled`` (the whole loop in one native call; default), ``fast`` (compiled ticks between
            Python frames) or ``reference`` (the Python oracle); one that cannot be built falls back with a
            notice (:mod:`.engines`).
        angle_quantum_rad: Extra quantisation step of the measured joint angles [rad] (0: the wire's counts only).
        velocity_noise_rad_s: Standard deviation of white noise on the measured joint speeds [rad/s].
        period_jitter_s: Standard deviation of the instants the frames are sent at [s] (truncated at 0.45 of a
            period, so that frames keep their order).
        lost_frame_probability: Probability that a 'C' frame is lost on its way to the cabinet; the controller
            keeps its last command, and the cabinet's watchdog trips after too many in a row.
        noise_seed: Seed of the noise, jitter and losses above (the run is deterministic for a seed).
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
    engine: str = DEFAULT_ENGINE
    angle_quantum_rad: float = 0.0
    velocity_noise_rad_s: float = 0.0
    period_jitter_s: float = 0.0
    lost_frame_probability: float = 0.0
    noise_seed: int = 0

    def __post_init__(self) -> None:
        check_engine(self.engine)
        for name in ("angle_quantum_rad", "velocity_noise_rad_s", "period_jitter_s"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise InputError(name, value, "a finite number >= 0")
        probability = self.lost_frame_probability
        if not (isinstance(probability, int | float) and 0 <= probability < 1):
            raise InputError("lost_frame_probability", probability, "a probability in [0, 1)")
        for name in ("viscous_Nm_s_per_rad", "coulomb_Nm"):
            values = getattr(self, name)
            if values is not None and not all(math.isfinite(v) and v >= 0 for v in values):
                raise InputError(name, list(values), "finite friction coefficients >= 0, one per joint")
            if values is not None and self.case == "ideal":
                raise InputError(
                    name, list(values), "no friction with case 'ideal' (the continuous-time loop of Eq. (27) has none)"
                )
        if self.initial_offset_rad is not None and not all(math.isfinite(v) for v in self.initial_offset_rad):
            raise InputError("initial_offset_rad", list(self.initial_offset_rad), "finite angles [rad]")
        if self.case not in ("A", "B", "C", "ideal"):
            raise InputError("case", self.case, "one of A, B, C, ideal")
        if self.case == "C":
            raise InputError(
                "case", "C", "A, B or ideal: Case C (RMRC in the cabinet's motion-control board) is not modelled, "
                "because the board's cycle, gains and filters are not public"
            )  # fmt: skip
        if self.duration_s is not None:
            check_duration(self.duration_s, "duration_s")
        if not isinstance(self.log_every, int) or self.log_every < 1:
            raise InputError("log_every", self.log_every, "a whole number >= 1")


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """A simulated run: the logs and a summary.

    Attributes:
        log: Arrays keyed by name: ``t`` (N,), ``x_error`` (N, m), ``xi`` (N, n), ``v_error`` (N, n),
            ``z_norm`` (N,), ``tau`` (N, n), ``q`` (N, n), ``qdot`` (N, n) [SI].
        summary: RMS errors (chapter Table 3), max |z| against σ, tail |z| against the ultimate bound,
            frame statistics, how the run ended, and the engine that ran.
        wire: With ``simulate(..., record_wire=True)``: the counts of every 'C' that reached the cabinet and
            of its reply, ``frame`` (K,) and, per :data:`~.compiled.WIRE_FIELDS`, (K, 7), and ``master_status``
            (K,), int64; else None.
    """

    log: Mapping[str, np.ndarray]
    summary: Mapping[str, Any]
    wire: Mapping[str, np.ndarray] | None = None

    @property
    def diverged(self) -> bool:
        """The run did not reach its end (diverged, stopped by the cabinet, link error)."""
        return self.summary["ended"] != "completed"

    @property
    def failed(self) -> bool:
        """Not a healthy run: it did not complete, or it completed with a flag (saturation, limit cycle, ...)."""
        return not self.summary.get("success", False)

    def save(self, out_dir: str | Path) -> list[Path]:
        """Write ``log.npz`` and ``summary.json`` atomically into ``out_dir``."""
        import io

        folder = Path(out_dir)
        buffer = io.BytesIO()
        arrays: dict[str, Any] = {k: np.asarray(v) for k, v in self.log.items()}
        np.savez_compressed(buffer, **arrays)
        log, summary = RUN_FILES
        return [
            write_atomic(folder / log, buffer.getvalue()),
            write_json_atomic(folder / summary, jsonable(self.summary)),
        ]


def load_log(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a ``log.npz`` written by :meth:`SimulationResult.save`.

    Pickled objects are never loaded (a log holds numeric arrays only, and unpickling runs code).

    Raises:
        SchemaError: naming the file, when it holds pickled objects, is damaged or is not an npz archive.
    """
    import zipfile

    expected = "a log.npz of numeric arrays written by pa10-tune"
    try:
        data = np.load(path, allow_pickle=False)
    except ValueError as exc:  # a pickle, not an npz archive
        raise SchemaError("log", str(path), f"{expected} (this file is a pickle, which is never loaded)") from exc
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise SchemaError("log", str(path), f"{expected} ({type(exc).__name__}: {exc})") from exc
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise SchemaError("log", str(path), f"{expected} (this file is a single .npy array)")
    with data:
        try:
            return {key: data[key] for key in data.files}
        except ValueError as exc:  # an object array inside
            raise SchemaError(
                "log", str(path), f"{expected} (it holds pickled objects, which are never loaded)"
            ) from exc
        except (OSError, EOFError, KeyError, zipfile.BadZipFile) as exc:
            raise SchemaError("log", str(path), f"{expected} ({type(exc).__name__}: {exc})") from exc


class LossyLink:
    """A lockstep link that loses each 'C' frame on its way to the cabinet with a given probability.

    Args:
        link: The lockstep link.
        probability: Probability that one 'C' frame is lost [0, 1).
        rng: The random stream of the losses.
    """

    def __init__(self, link: LockstepLink, probability: float, rng: np.random.Generator) -> None:
        self.link, self.probability, self.rng, self.lost = link, probability, rng, 0

    def exchange(self, packet: Any) -> Any:
        if packet.data[1:2] == b"C" and self.rng.random() < self.probability:
            self.lost += 1
            return None
        return self.link.exchange(packet)

    def advance(self, duration_s: float) -> None:
        self.link.advance(duration_s)


def run_inputs(robot: Robot, gains: GainSet, task: Task) -> dict[str, Any]:
    """Provenance of a run: the robot files simulated, and the files of the gains and the task with the robot each
    names (resolved: a path in a gain or task file is relative to that file)."""
    return {
        "robot": {"name": robot.name, "files": [str(p) for p in robot.files], "model_hash": robot.model_hash},
        "gains": {"name": gains.name, "source": gains.source, "robot": gains.robot},
        "task": {"name": task.name, "source": task.source, "robot": task.robot},
    }


def inner_loop(architecture: str, model: ControllerModel | None, case: str, plant: Robot) -> dict[str, Any]:
    """What the summary says of the inner loop that ran: its law, where it ran, and the nominal model it used.

    ``{"architecture", "runs_in", "controller_model", "controller_model_hash", "controller_model_id",
    "controller_model_is_plant"}``: ``runs_in`` is ``"controller"`` (torque mode, Case A, and the ideal mode) or
    ``"drives"`` (velocity mode, Case B: the drives' PI, which has no model). The model's name, its files' hash,
    its id (:func:`~pa10_tuning.certificates.linear.model_terms.controller_model_id`, as the certificate names it:
    a perturbed arm keeps its files' hash, the id tells it from the nominal arm) and whether it is the plant
    (False on a campaign's perturbed arm run with its nominal model) are None when the law uses no model (``pi``).
    """
    identity = None if model is None else controller_model_id(model.robot)
    return {
        "architecture": architecture,
        "runs_in": "drives" if case == "B" else "controller",
        "controller_model": None if model is None else model.robot.name,
        "controller_model_hash": None if model is None else model.model_hash,
        "controller_model_id": identity,
        "controller_model_is_plant": None if identity is None else identity == controller_model_id(plant),
    }


def simulate(
    robot: Robot,
    gains: GainSet,
    task: Task,
    options: SimulationOptions | None = None,
    certificate: Certificate | None = None,
    *,
    model: Robot | None = None,
    record_wire: bool = False,
    drives: ArmDrives | None = None,
) -> SimulationResult:
    """Run one case (A, B or ideal) on the task; divergence ends the run with a summary, not an exception.

    The plant is ``robot``'s model (a campaign passes a perturbed copy). The controller takes its kinematics
    from ``robot`` too (a perturbation of masses, inertias and payload leaves them unchanged), and its nominal
    ĝ(q), diag(M̂(q)) from ``model`` when the gain set's torque-mode architecture uses them.

    Args:
        model: The controller's nominal model (default: ``robot``): the arm the gains were tuned for, when
            ``robot`` is a perturbed copy of it. Only the ``pi+gravity`` and ``scheduled`` architectures read it.
        record_wire: Also keep the counts of every 'C' that reached the cabinet and of its reply
            (:attr:`SimulationResult.wire`), whatever the engine (sampled cases only).
        drives: The arm's drives and cabinet (default: :func:`~pa10_tuning.drive_model.arm_drives` of ``model``,
            else of ``robot``: a perturbed copy keeps the nominal arm's drives, which are hardware).
    """
    options = options or SimulationOptions()
    drives = drives if drives is not None else arm_drives(model or robot)
    if drives.n_axes != robot.n_joints:
        raise InputError("drives", f"{drives.n_axes} axes", f"drives for the {robot.n_joints} joints of {robot.name}")
    if options.case == "ideal":
        return simulate_ideal(robot, gains, task, options, certificate, model=model, drives=drives)
    duration = options.duration_s or task.duration_s
    q0 = task.start_configuration_rad + (np.array(options.initial_offset_rad) if options.initial_offset_rad else 0.0)
    viscous = None if options.viscous_Nm_s_per_rad is None else np.array(options.viscous_Nm_s_per_rad)
    coulomb = None if options.coulomb_Nm is None else np.array(options.coulomb_Nm)
    plant = RigidBodyPlant(robot, q0, options.friction, viscous, coulomb)
    settings = CabinetSettings(
        watchdog_s=options.watchdog_s or CabinetSettings().watchdog_s,
        joint_lower_rad=tuple(robot.lower_limit_rad), joint_upper_rad=tuple(robot.upper_limit_rad),
    )  # fmt: skip
    drive_settings, scaling = drives.settings, drives.scaling()
    codec = codec_for(drives.transport, robot.n_joints)
    controller = TwoLoopController(
        robot,
        gains,
        task,
        options.case,  # type: ignore[arg-type]  # "ideal" returned above, "C" refused by SimulationOptions
        scaling=scaling,
        model=model,
        codec=codec,  # type: ignore[arg-type]
    )
    n = robot.n_joints
    period = controller.period_s  # the frame period: the PI's in torque mode, the RMRC's in velocity mode
    drive_ki = np.array(drive_settings.velocity_ki_Nm_per_rad)[:n]
    ki_divisor = np.where(drive_ki > 0, drive_ki, 1.0)
    choice = choose_engine(options.engine, robot, None if controller.model is None else controller.model.robot)
    if choice.twin is not None:
        run = _run_compiled(choice.twin, controller, plant, settings, drives, duration, options, ki_divisor,
                            record_wire)  # fmt: skip
        log, ended, frames, wire, engine_name = run.log, run.ended, run.frames, run.wire, "compiled"
    else:
        log, ended, frames, wire, engine_name = _run_python(
            choice.name, controller, plant, settings, drives, duration, options, ki_divisor, record_wire
        )
    extra = {
        "inputs": run_inputs(robot, gains, task),
        "frames": frames,
        "controller_period_s": gains.controller_period_s,
        "frame_period_s": period,
        "drive_tick_s": drive_settings.velocity_period_s,
        "drives": drives.as_dict(),
        "integrator": "semi-implicit Euler at the drive tick",
        "friction": {"viscous_Nm_s_per_rad": plant.viscous.tolist(), "coulomb_Nm": plant.coulomb.tolist()},
        "engine": engine_name,
        "inner_loop": inner_loop(controller.architecture, controller.model, options.case, robot),
        "disturbances": {
            "angle_quantum_rad": options.angle_quantum_rad,
            "velocity_noise_rad_s": options.velocity_noise_rad_s,
            "period_jitter_s": options.period_jitter_s,
            "lost_frame_probability": options.lost_frame_probability,
            "noise_seed": options.noise_seed,
            "start_offset_rad": list(options.initial_offset_rad) if options.initial_offset_rad else None,
        },
    }
    effort = scaling.effort_limit_Nm[:n]  # the cabinet's: its drives saturate there
    summary = summarise(
        log, robot, task, options.case, ended, certificate, extra, effort_limit_Nm=effort, frame_period_s=period
    )
    return SimulationResult(log, summary, wire)


def _run_compiled(
    twin: TwinLibrary,
    controller: TwoLoopController,
    plant: RigidBodyPlant,
    settings: CabinetSettings,
    drives: ArmDrives,
    duration: float,
    options: SimulationOptions,
    ki_divisor: np.ndarray,
    record_wire: bool,
) -> TwinRun:
    """The session in the compiled twin, with the draws of the Python path's streams (:mod:`.schedule`)."""
    drive_settings, scaling = drives.settings, drives.scaling()
    period, tick = controller.period_s, drive_settings.velocity_period_s
    schedule = frame_schedule(
        frames=round(duration / period) + 1, period_s=period, tick_s=tick, jitter_s=options.period_jitter_s,
        lost_frame_probability=options.lost_frame_probability, velocity_noise_rad_s=options.velocity_noise_rad_s,
        n=controller.robot.n_joints, noise_seed=options.noise_seed,
    )  # fmt: skip
    return run_twin(
        twin, controller, plant, tick_parameters(DriveBank(drive_settings, scaling), plant, tick), duration_s=duration,
        schedule=schedule, watchdog_ticks=math.floor(settings.watchdog_s / tick + 1e-9),  # as Cabinet counts them
        log_every=options.log_every, angle_quantum_rad=options.angle_quantum_rad,
        lost_frame_probability=options.lost_frame_probability, ki_divisor=ki_divisor, scaling=scaling,
        record_wire=record_wire, speed_limit_rad_s=drive_settings.speed_limit_rad_s,
    )  # fmt: skip


def _run_python(
    engine_name: str,
    controller: TwoLoopController,
    plant: RigidBodyPlant,
    settings: CabinetSettings,
    drives: ArmDrives,
    duration: float,
    options: SimulationOptions,
    ki_divisor: np.ndarray,
    record_wire: bool,
) -> tuple[dict[str, np.ndarray], str, dict[str, Any], dict[str, np.ndarray] | None, str]:
    """The session in Python: :func:`~pa10_tuning.runtime.run_session` against the emulated cabinet, the ticks in
    the ``fast`` or ``reference`` tick engine. Returns the log, how it ended, the frame counters, the wire record
    and the tick engine that ran."""
    robot = controller.robot
    n, m = robot.n_joints, robot.task_dim
    engine = make_engine(engine_name, plant.model)
    cabinet = Cabinet(plant, settings, drives.settings, scaling=drives.scaling(), engine=engine, codec=controller.codec)
    noise_rng, jitter_rng, loss_rng = random_streams(options.noise_seed)
    lockstep = LockstepLink(cabinet)
    recorder = WireRecorder(lockstep, settings.reply_length, controller.codec) if record_wire else None
    inner: Any = recorder if recorder is not None else lockstep
    lossy = options.lost_frame_probability > 0
    link: Any = LossyLink(inner, options.lost_frame_probability, loss_rng) if lossy else inner
    period = controller.period_s
    lower, upper = robot.lower_limit_rad.tolist(), robot.upper_limit_rad.tolist()
    jitter_limit = JITTER_LIMIT_SHARE * period
    offsets = [0.0]

    def between(k: int) -> bool:
        if recorder is not None:
            recorder.frame = k + 1
        if options.period_jitter_s > 0:  # the next frame leaves at (k + 1) T + e_{k+1}
            following = float(np.clip(jitter_rng.normal(0.0, options.period_jitter_s), -jitter_limit, jitter_limit))
            link.advance(period + following - offsets[0])
            offsets[0] = following
        else:
            link.advance(period)
        return True

    def check(reply: Any, q: np.ndarray, qdot: np.ndarray) -> str | None:
        if cabinet.state is not CabinetState.CONTROL:
            return f"the cabinet left control mode (state {cabinet.state.name})"
        position = plant.q.tolist()
        if not math.isfinite(sum(position) + float(plant.qdot.sum())):
            return "diverged: the state is not finite"
        for j, (value, low, high) in enumerate(zip(position, lower, upper, strict=True)):
            if not low <= value <= high:
                return f"diverged: joint {j + 1} beyond its limit"
        return None

    def integral(step: Any) -> np.ndarray:  # Case B: the drives' PI integral, ξ = I / K_i
        return step.xi if options.case == "A" else cabinet.drives.tick_state()[0][:n] / ki_divisor

    def applied(_: Any) -> np.ndarray:
        return cabinet.drives.tick_state()[1][:n].copy()

    measure = None
    if options.angle_quantum_rad > 0 or options.velocity_noise_rad_s > 0:
        quantum, noise = options.angle_quantum_rad, options.velocity_noise_rad_s

        def measure(q: np.ndarray, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            if quantum > 0:
                q = np.round(q / quantum) * quantum
            if noise > 0:
                qdot = qdot + noise_rng.normal(0.0, noise, qdot.shape)
            return q, qdot

    session = run_session(
        controller, link, duration, between, check=check, integral=integral, applied=applied,
        log_every=options.log_every, reply_length=settings.reply_length, measure=measure,
        tolerate_lost_replies=options.lost_frame_probability > 0,
    )  # fmt: skip
    stats = cabinet.stats_snapshot()
    frames = {
        "frames_received": stats.frames_received,
        "replies_sent": stats.replies_sent,
        "rejected": dict(stats.rejected),
        "rejected_total": stats.rejected_total,
        "watchdog_trips": stats.watchdog_trips,
        "commands": dict(stats.commands),
        "lost": getattr(link, "lost", 0),
    }
    wire = recorder.record() if recorder is not None else None
    return session.arrays(n, m), session.ended, frames, wire, engine_label(engine)


class WireRecorder:
    """A link that records the counts of every 'C' that reaches the cabinet and of its reply.

    The record is what :attr:`SimulationResult.wire` holds: ``frame`` (the session's frame index k) and, per
    :data:`~.compiled.WIRE_FIELDS`, the axes' counts and status words, and ``master_status``.

    Args:
        link: The lockstep link to the cabinet.
        reply_length: The 'C' reply's data length.
        codec: The wire the controller and the cabinet speak.
    """

    def __init__(self, link: LockstepLink, reply_length: int, codec: Any) -> None:
        self.link, self.reply_length, self.frame, self.rows = link, reply_length, 0, []  # type: ignore[var-annotated]
        self.codec, self.n = codec, codec.n_axes

    def exchange(self, packet: Any) -> Any:
        reply = self.link.exchange(packet)
        if reply is not None:
            try:
                command = self.codec.decode_command(packet.data)
                control = isinstance(command, ControlCommand)
                answer = self.codec.decode_reply(reply.data, self.reply_length) if control else None
            except EmulatorError:
                return reply
            if isinstance(command, ControlCommand) and isinstance(answer, ControlReply):
                self.rows.append([self.frame, *command.statuses, *command.torque_counts, *command.speed_counts,
                                  *answer.statuses, *answer.angle_counts, *answer.speed_counts,
                                  *answer.torque_counts, answer.master_status])  # fmt: skip
        return reply

    def advance(self, duration_s: float) -> None:
        self.link.advance(duration_s)

    def record(self) -> dict[str, np.ndarray]:
        """The record as arrays (int64)."""
        n = self.n
        table = np.array(self.rows, dtype=np.int64).reshape(len(self.rows), 1 + n * len(WIRE_FIELDS) + 1)
        record = {"frame": table[:, 0]}
        for i, name in enumerate(WIRE_FIELDS):
            record[name] = table[:, 1 + n * i : 1 + n * (i + 1)]
        record["master_status"] = table[:, -1]
        return record


def simulate_ideal(
    robot: Robot,
    gains: GainSet,
    task: Task,
    options: SimulationOptions | None = None,
    certificate: Certificate | None = None,
    *,
    model: Robot | None = None,
    drives: ArmDrives | None = None,
) -> SimulationResult:
    """Integrate the continuous-time closed loop of Eq. (27) with scipy's Radau (stiff) method.

    The disturbance of Eq. (25) is not modelled separately: the full dynamics (8) are integrated.

    RMRC (13) with the null-space term, PI (14)-(15) with the gain file's K_p, K_i (the emulator's
    drive PI when the file has none: ``drives``, default the arm's), no friction, no sampling: the system of
    Proposition 1. A gain set with
    another architecture runs its law (:func:`~pa10_tuning.architecture.inner_torque`) with ``model``'s nominal
    ĝ and diag(M̂) (default: ``robot``'s).
    """
    options = options or SimulationOptions(case="ideal")
    n, m = robot.n_joints, robot.task_dim
    duration = options.duration_s or task.duration_s
    architecture = gains.architecture if gains.inner_gains_known else "pi"
    if gains.inner_gains_known:
        Kp, Ki = gains.joint_gains(n)
    else:
        drive = (drives if drives is not None else arm_drives(model or robot)).settings
        Kp = np.array(drive.velocity_kp_Nm_s_per_rad)[:n]
        Ki = np.array(drive.velocity_ki_Nm_per_rad)[:n]
    law = TwoLoopController(robot, gains, task, "B")  # its RMRC law only; the PI is integrated here
    nominal = ControllerModel(model or robot) if uses_model(architecture) else None
    data = robot.model.createData()

    def errors(t: float, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        q, qdot, xi = state[:n], state[n : 2 * n], state[2 * n :]
        x_error, v_d = law.rmrc(t, q)
        v_error = v_d - qdot
        return x_error, v_d, v_error, xi, inner_torque(architecture, nominal, q, v_error, xi, Kp, Ki)  # Eqs. (13)-(15)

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
        ended = f"diverged: {exc}"
        inputs = {
            "inputs": run_inputs(robot, gains, task),
            "inner_loop": inner_loop(architecture, nominal, "ideal", robot),
        }
        return SimulationResult(empty, summarise(empty, robot, task, "ideal", ended, certificate, inputs))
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
    extra = {"inputs": run_inputs(robot, gains, task),
             "integrator": "scipy Radau (rtol 1e-7, atol 1e-9)", "function_evaluations": int(solution.nfev),
             "friction": None, "sampling": "none (continuous time, Eq. (27))",
             "inner_loop": inner_loop(architecture, nominal, "ideal", robot)}  # fmt: skip
    return SimulationResult(log, summarise(log, robot, task, "ideal", ended, certificate, extra))


def format_summary(result: SimulationResult) -> str:
    """Plain-text summary of a run."""
    return _format_summary(result.summary)
