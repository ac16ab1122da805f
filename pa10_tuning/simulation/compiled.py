"""The compiled twin of the whole closed loop: one native call runs a whole simulation, frame by frame.

What the call covers is what :func:`~pa10_tuning.simulation.simulate` runs through Python with the other
engines, and in the same order (``twin.c`` names, for each step, the Python it reproduces):

* the session of :func:`pa10_tuning.runtime.run_session`: 'S', one 'C' per frame carrying the command computed
  from the previous reply (one frame of delay), every reply checked for alarms and by the simulator's checks
  (cabinet state, finite state, joint limits), 'E';
* the runtime controller (:class:`pa10_tuning.runtime.TwoLoopController`): the RMRC of Eq. (13) with the
  null-space term of Eq. (55) on the cycloid of Eq. (54), J† by a Cholesky solve of ``J Jᵀ``; in torque mode
  (Case A) the PI of Eqs. (14)-(15) with its forward-Euler integral, at the PI period, the RMRC held over the
  ``frames_per_rmrc`` frames of an RMRC period; in velocity mode (Case B) the speed command;
* the cabinet (docs/arcnet.md §2.2, §2.7, §2.11): S/C/E, the command latched per 'C' (brakes, servo, torque or
  velocity mode of each axis), the watchdog checked per drive tick and the alarm it raises (brakes on, servo
  off, integrators reset), the reply's status bits;
* the codec (docs/arcnet.md §2.5, §2.8): angles, speeds and torques rounded to the wire's counts (ties to
  even) and saturated to their fields, both ways;
* the drives and the plant: the generated tick of :mod:`.fast` (velocity PI with anti-windup or torque hold,
  current-loop lag, viscous and Coulomb friction, brakes, the articulated-body algorithm, semi-implicit Euler);
* the campaign's disturbances: period jitter, lost 'C' frames, speed noise, extra angle quantisation, start
  offsets, drawn by Python from the same streams as the Python path (:mod:`.schedule`), so that both run the
  same draws.

The logs are the same arrays as :class:`pa10_tuning.runtime.SessionLog`'s, and the summary is built by the
same :func:`~.summary.summarise`. Where the session ends early, the twin reports why and at which frame, and
Python words it with the Python path's own functions (:func:`~pa10_tuning.runtime.reply_alarm`, the codec's
:class:`~pa10_tuning.emulator.InvalidField`), so the summary's ``ended`` reads the same.

**Mechanism, and why** (measured on the 2-core development machine, Intel Xeon 2.6 GHz, gcc 12 ``-O2``, Case B on
the default task: 20 s = 2001 frames and 50 025 drive ticks; ``bench/bench_sim.py``, with the other engineer's
processes sharing the machine in most runs):

* C beside the code casadi generates. casadi generates the tick (drives and articulated-body plant, 2545
  operations after common subexpressions, :mod:`.casadi_dynamics`) and the kinematics h(q), J(q) (310
  operations, :mod:`.casadi_kinematics`); a hand-written loop (``twin.c``) runs the frames: the session, the
  cabinet's state machine, the codec's rounding, the controller with a 6x6 Cholesky solve. One ``ctypes``
  call per run. The Python that the fast engine runs per frame (codec, cabinet, controller, logging: about
  250 of its 290-380 µs frame) is gone.
* The ticks dominate: 0.9-1.7 µs each (the spread is the machine's load), 25 per frame. Writing the
  articulated-body algorithm by blocks (the symmetric inertias' upper triangles, Pinocchio's ``SE3actOn``
  formula, a reciprocal pivot) and taking the URDF's 2.2e-16 rotation entries as zeros took the generated tick
  from 4336 to 2545 operations, and from 2.4 to 1.5 µs in the same conditions. The frame's own C (RMRC with the
  Cholesky solve, codec, cabinet, logging) costs 2.2 µs (the twin run with no ticks between its frames).
* A whole run takes 55-95 ms: 346 simulated s per wall s in a run with no other process busy, against 8.5 for
  the reference engine and 34.9 for the fast engine in the same run (40.6 and 9.9 times); 210-380 across runs
  that mostly shared the machine (29-51 times the reference).
* Rejected: casadi ``mapaccum`` over frames (the frame is not a casadi expression: the state machine, the
  rounding to counts, early ends and lost frames are control flow, and a casadi ``Function`` call from Python
  costs 0.3-1.5 ms, :mod:`.fast`); numba (a new dependency and a JIT compiled again in every process, every
  Dask worker included, for a loop that C states as directly; the tick would still be casadi's); ``-O3`` and
  ``-march=native`` (no gain measured beyond the noise; a cached library must run on any machine that shares
  the cache).

The library holds the tick and kinematics of one kinematic structure (and tip frame and task rows); the link
inertias, friction, gains and task are inputs, so the campaign's perturbed arms reuse it. It is compiled on
first use and cached like the fast engine's (:mod:`.build`), with ``-ffp-contract=off`` so that no fused
multiply-add rounds differently from the reference. Without a working C compiler, :func:`load_twin_library`
returns the reason and the simulator falls back to the fast or the reference engine with a one-line notice.
"""

from __future__ import annotations

import ctypes
import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as cs
import numpy as np
import pinocchio as pin

from ..emulator import AxisReply, CabinetState, ControlReply, EmulatorError, Scaling, protocol
from ..robot import Robot
from ..runtime import TwoLoopController, reply_alarm
from .build import build_library, compiler, library_key, work_sizes
from .casadi_dynamics import UnsupportedModel, chain_structure
from .casadi_kinematics import kinematics_function
from .fast import parameter_count, tick_function
from .schedule import FrameSchedule

_HERE = Path(__file__).resolve().parent
_AXES = protocol.N_AXES
#: Why a twin's session ended (``END_*`` in twin.c).
END_CODES = ("COMPLETED", "ALARM", "NOT_CONTROL", "NOT_FINITE", "LIMIT", "SINGULAR", "REPLY_NOT_FINITE",
             "COMMAND_NOT_FINITE")  # fmt: skip
#: The columns of one received 'C' in a wire record, after the frame index: the command, then the reply.
WIRE_FIELDS = ("command_status", "command_torque_counts", "command_speed_counts", "reply_status", "angle_counts",
               "speed_counts", "torque_counts")  # fmt: skip
_WIRE_COLUMNS = 1 + len(WIRE_FIELDS) * _AXES + 1
#: The cabinet's states as twin.c numbers them (CABINET_STOP, CABINET_CONTROL, CABINET_ALARM).
_CABINET_STATES = ("stop", "control", "alarm")
#: The protocol's constants the C code uses, from :mod:`pa10_tuning.emulator.protocol` (one source of truth).
_PROTOCOL_CONSTANTS = ("BRAKE", "SERVO_ON", "TORQUE_MODE", "POSITIVE_LIMIT", "NEGATIVE_LIMIT", "UNCONTROLLABLE",
                       "POWER_OFF", "ALARM_CODE_MASK", "ALARM_CODE_SHIFT", "SERVO_COMM_TIMEOUT",
                       "MASTER_COMM_TIMEOUT", "TORQUE_COUNTS_AT_RATED")  # fmt: skip


class _Layout:
    """Named slots of a flat array shared with the C code: an offset per field, emitted as ``#define``s."""

    def __init__(self, prefix: str, fields: Sequence[tuple[str, int]]) -> None:
        self.prefix, self.offsets, offset = prefix, {}, 0
        for name, size in fields:
            self.offsets[name] = offset
            offset += size
        self.size = offset

    def __getitem__(self, name: str) -> int:
        return self.offsets[name]

    def defines(self) -> str:
        return "".join(f"#define {self.prefix}_{name} {offset}\n" for name, offset in self.offsets.items())


def _layouts(m: int) -> tuple[_Layout, _Layout, _Layout, _Layout]:
    scalars = lambda *names: [(name, 1) for name in names]  # noqa: E731
    integers = _Layout("IC", [
        *scalars("CASE_A", "FRAMES_PER_RMRC", "STEPS", "LOG_EVERY", "LOG_CAPACITY", "WATCHDOG_TICKS", "COULOMB",
                 "NULL_SPACE", "LOSSY", "QUANTISE", "NOISY", "HAS_LOWER", "HAS_UPPER", "COMMAND_STATUS"),
        ("ANGLE_ROWS", m),
    ])  # fmt: skip
    reals = _Layout("DC", [
        *scalars("PERIOD", "TASK_DURATION", "LOSS_PROBABILITY", "QUANTUM", "LAMBDA", "ANGLE_COUNTS_PER_RAD",
                 "ANGLE_PER_COUNT"),
        ("START_POSE", m), ("DISPLACEMENT", m), ("K", m * m), ("KP", _AXES), ("KI", _AXES), ("CENTER", _AXES),
        ("RANGE", _AXES), ("COUNTS_PER_NM", _AXES), ("NM_PER_COUNT", _AXES), ("LOWER", _AXES), ("UPPER", _AXES),
        ("KI_DIVISOR", _AXES),
    ])  # fmt: skip
    outputs = _Layout("OUT", [
        *scalars("END", "FRAME", "ROWS", "FRAMES_RECEIVED", "REPLIES", "C_RECEIVED", "TRIPS", "LOST", "PERIODS",
                 "WIRE_ROWS", "TICKS", "JOINT", "MASTER", "STATE"),
        ("STATUS", _AXES),
    ])  # fmt: skip
    info = _Layout("INFO", [("MEASURED_Q", _AXES), ("COMMAND", _AXES), ("STATE", 4 * _AXES)])
    return integers, reals, outputs, info


def _prelude(m: int) -> str:
    lines = [f"#define {name} {getattr(protocol, name)}\n" for name in _PROTOCOL_CONSTANTS]
    lines += [
        f"#define SPEED_COUNTS_PER_RAD_S {float(protocol.SPEED_COUNTS_PER_RAD_S)!r}\n",
        f"#define S16_MIN ({float(protocol.S16_MIN)!r})\n#define S16_MAX {float(protocol.S16_MAX)!r}\n",
        f"#define S32_MIN ({float(protocol.S32_MIN)!r})\n#define S32_MAX {float(protocol.S32_MAX)!r}\n",
        f"#define TASK_ROWS {m}\n#define WIRE_COLUMNS {_WIRE_COLUMNS}\n",
        "#ifndef M_PI\n#define M_PI 3.14159265358979323846\n#endif\n",
    ]
    lines += [f"#define END_{name} {code}\n" for code, name in enumerate(END_CODES)]
    return "".join(lines) + "".join(layout.defines() for layout in _layouts(m))


def generate_source(model: pin.Model, tip_frame_id: int, task_rows: tuple[int, ...]) -> str:
    """The C source of the twin: the generated tick and kinematics functions, the layout, then ``twin.c``."""
    generator = cs.CodeGenerator("pa10_twin.c", {"with_header": False})
    generator.add(tick_function(model, coulomb=False))
    generator.add(tick_function(model, coulomb=True))
    generator.add(kinematics_function(model, tip_frame_id, task_rows))
    source: str = generator.dump()
    return source + "\n" + _prelude(len(task_rows)) + _source("twin.c")


def twin_key(robot: Robot) -> str:
    """Hash of what the twin's code depends on: the kinematic structure, gravity, tip frame, task rows, sources.

    Memoised on a cheap fingerprint of the model (joint types, parents, placements, gravity, tip frame), which a
    campaign's perturbed copies share; a joint whose axis the fingerprint does not show (an unaligned one) is
    always looked at in full.

    Raises:
        UnsupportedModel: a joint the generated code cannot express.
    """
    model = robot.model
    names = tuple(joint.shortname() for joint in model.joints)
    frame = model.frames[robot.tip_frame_id]
    placements = np.array([p.homogeneous for p in model.jointPlacements]).tobytes()
    tip = (int(frame.parentJoint), np.asarray(frame.placement.homogeneous).tobytes())
    fingerprint = (names, tuple(model.parents), placements, np.asarray(model.gravity.vector).tobytes(), tip,
                   tuple(robot.task_rows), compiler())  # fmt: skip
    cacheable = set(names[1:]) <= _ALIGNED_JOINTS
    key = _KEYS.get(fingerprint) if cacheable else None
    if key is None:
        sources = [_source(name) for name in _SOURCES]
        key = library_key([repr(chain_structure(model)), repr(fingerprint[3:]), *sources])
        if cacheable:
            _KEYS[fingerprint] = key
    return key


#: Joint types whose axis their name says (the fingerprint of :func:`twin_key` identifies them fully).
_ALIGNED_JOINTS = frozenset(f"JointModel{kind}{axis}" for kind in ("R", "P") for axis in "XYZ")
_KEYS: dict[tuple[Any, ...], str] = {}
#: The files the twin's code is generated from.
_SOURCES = ("fast.py", "casadi_dynamics.py", "casadi_kinematics.py", "compiled.py", "twin.c")


@functools.lru_cache(maxsize=8)
def _source(name: str) -> str:
    return (_HERE / name).read_text()


@dataclass(frozen=True)
class TwinLibrary:
    """A loaded twin library.

    Attributes:
        path: The shared library.
        m: Number of task coordinates it was generated for.
        work_int, work_real: Sizes of casadi's integer and real work arrays (shared by its three functions).
    """

    path: Path
    m: int
    work_int: int
    work_real: int
    function: ctypes._CFuncPtr  # type: ignore[name-defined]


@functools.lru_cache(maxsize=16)
def _load(library_path: str, m: int) -> TwinLibrary:
    library = ctypes.CDLL(library_path)
    sizes = [work_sizes(library, name) for name in ("pa10_tick", "pa10_tick_coulomb", "pa10_kinematics")]
    function = library.pa10_twin_run
    function.argtypes = [ctypes.c_void_p] * 13
    function.restype = ctypes.c_int
    return TwinLibrary(Path(library_path), m, max(1, *(s[2] for s in sizes)), max(1, *(s[3] for s in sizes)), function)


def load_twin_library(robot: Robot) -> tuple[TwinLibrary | None, str]:
    """The twin library for ``robot``'s structure, tip frame and task rows (compiled on first use, then cached).

    Returns:
        ``(library, "")``, or ``(None, reason)``: a robot the cabinet cannot drive, an unsupported joint, no C
        compiler, a failed compilation. Never raises for these.
    """
    if robot.n_joints != _AXES:
        return None, f"the twin runs {_AXES}-axis arms (the PA10 cabinet); {robot.name} has {robot.n_joints}"
    try:
        key = twin_key(robot)
    except UnsupportedModel as exc:
        return None, f"the model is not supported by the compiled engine ({exc})"
    rows = tuple(robot.task_rows)
    path, reason = build_library("pa10_twin", key, lambda: generate_source(robot.model, robot.tip_frame_id, rows))
    if path is None:
        return None, reason
    try:
        return _load(str(path), len(rows)), ""
    except (OSError, AttributeError) as exc:
        return None, f"the compiled library could not be loaded ({exc})"


@dataclass(frozen=True, eq=False)
class TwinRun:
    """What one call of the twin returns.

    Attributes:
        log: The session's arrays, as :meth:`pa10_tuning.runtime.SessionLog.arrays` gives them.
        ended: How the session ended, worded as :func:`~pa10_tuning.runtime.run_session` words it.
        frames: The cabinet's frame counters, as ``simulate``'s summary reports them (``frames``).
        ticks: Drive ticks run.
        wire: With ``record_wire``, the counts of every 'C' that reached the cabinet and of its reply:
            ``frame`` (K,) and, per :data:`WIRE_FIELDS` and ``master_status``, (K, 7) and (K,) int64.
    """

    log: Mapping[str, np.ndarray]
    ended: str
    frames: Mapping[str, Any]
    ticks: int
    wire: Mapping[str, np.ndarray] | None


def _pointer(array: np.ndarray) -> int:
    return int(array.ctypes.data)


def run_twin(
    library: TwinLibrary,
    controller: TwoLoopController,
    plant: Any,
    tick_parameters: np.ndarray,
    *,
    duration_s: float,
    schedule: FrameSchedule,
    watchdog_ticks: int,
    log_every: int,
    angle_quantum_rad: float,
    lost_frame_probability: float,
    ki_divisor: np.ndarray,
    scaling: Scaling,
    record_wire: bool = False,
) -> TwinRun:
    """Run one session in the twin.

    Args:
        library: The twin library of the controller's robot.
        controller: The runtime controller of the run (its gains, task, case and periods are read, not run).
        plant: The run's :class:`~.plant.RigidBodyPlant` (start configuration, friction; left untouched).
        tick_parameters: :func:`.fast.tick_parameters` of the run's drives and plant.
        duration_s: Session length [s].
        schedule: Ticks after each frame and the random draws (:func:`.schedule.frame_schedule`).
        watchdog_ticks: Whole drive ticks allowed between two 'C' (the cabinet's).
        log_every: Log every k-th RMRC period.
        angle_quantum_rad: Extra quantisation of the measured angles [rad] (0: none).
        lost_frame_probability: Probability that a 'C' is lost (the draws are the schedule's).
        ki_divisor: The drives' K_i where positive, else 1, (7,): Case B logs ξ = I / K_i.
        scaling: The cabinet's count scaling.
        record_wire: Also return the counts on the wire (:attr:`TwinRun.wire`).
    """
    robot, task, gains = controller.robot, controller.task, controller.gains
    m = robot.task_dim
    if m != library.m:
        raise ValueError(f"the twin library was generated for {library.m} task rows, the robot has {m}")
    integers_layout, reals_layout, outputs_layout, info_layout = _layouts(m)
    period = controller.period_s
    steps = round(duration_s / period)
    every = log_every * controller.frames_per_rmrc
    capacity = steps // every + 1
    secondary = task.secondary
    null_space = secondary is not None and gains.null_space_gain > 0
    lower, upper = robot.lower_limit_rad, robot.upper_limit_rad
    counts_per_nm = np.asarray(protocol.TORQUE_COUNTS_AT_RATED / scaling.effort_limit_Nm, float)

    integers = np.zeros(integers_layout.size, dtype=np.int64)
    for name, value in (
        ("CASE_A", controller.case == "A"), ("FRAMES_PER_RMRC", controller.frames_per_rmrc), ("STEPS", steps),
        ("LOG_EVERY", every), ("LOG_CAPACITY", capacity), ("WATCHDOG_TICKS", watchdog_ticks),
        ("COULOMB", plant.has_coulomb), ("NULL_SPACE", null_space), ("LOSSY", lost_frame_probability > 0),
        ("QUANTISE", angle_quantum_rad > 0), ("NOISY", schedule.noise_draws.size > 0), ("HAS_LOWER", True),
        ("HAS_UPPER", True),
        ("COMMAND_STATUS", protocol.SERVO_ON | (protocol.TORQUE_MODE if controller.case == "A" else 0)),
    ):  # fmt: skip
        integers[integers_layout[name]] = int(value)
    angle_rows = np.zeros(m, dtype=np.int64)
    angle_rows[controller.angle_rows] = 1
    integers[integers_layout["ANGLE_ROWS"] : integers_layout["ANGLE_ROWS"] + m] = angle_rows

    reals = np.zeros(reals_layout.size)
    vectors: dict[str, Any] = {
        "PERIOD": period, "TASK_DURATION": task.duration_s, "LOSS_PROBABILITY": lost_frame_probability,
        "QUANTUM": angle_quantum_rad, "LAMBDA": gains.null_space_gain,
        "ANGLE_COUNTS_PER_RAD": protocol.ANGLE_COUNTS_PER_REV / (2.0 * math.pi),  # Scaling.angle_to_counts
        "ANGLE_PER_COUNT": 2.0 * math.pi / protocol.ANGLE_COUNTS_PER_REV,  # Scaling.counts_to_angle
        "START_POSE": controller.start_pose, "DISPLACEMENT": task.displacement_vector(robot.task_coordinates),
        "K": np.asarray(gains.K, float).reshape(-1), "KP": controller.Kp, "KI": controller.Ki,
        "CENTER": secondary.joint_center_rad if secondary is not None else np.zeros(_AXES),
        "RANGE": secondary.joint_range_rad if secondary is not None else np.ones(_AXES),
        "COUNTS_PER_NM": counts_per_nm, "NM_PER_COUNT": scaling.torque_per_count_Nm,
        "LOWER": lower, "UPPER": upper, "KI_DIVISOR": ki_divisor,
    }  # fmt: skip
    for name, value in vectors.items():
        values = np.atleast_1d(np.asarray(value, float))
        reals[reals_layout[name] : reals_layout[name] + values.size] = values

    parameters = np.ascontiguousarray(tick_parameters, dtype=float)
    if parameters.size != parameter_count(_AXES):
        raise ValueError(f"tick parameters: {parameters.size} values, expected {parameter_count(_AXES)}")
    ticks_after = np.ascontiguousarray(schedule.ticks_after, dtype=np.int64)
    loss = np.ascontiguousarray(schedule.loss_draws, dtype=float)
    noise = np.ascontiguousarray(schedule.noise_draws, dtype=float)
    if ticks_after.size < steps + 1 or (lost_frame_probability > 0 and loss.size < steps + 1):
        raise ValueError(f"the schedule covers {ticks_after.size} frames, the run has {steps + 1}")
    state = np.concatenate([plant.q, plant.qdot, np.zeros(2 * _AXES)]).astype(float)
    log = np.zeros(capacity * (2 + m + 5 * _AXES))
    out = np.zeros(outputs_layout.size, dtype=np.int64)
    info = np.zeros(info_layout.size)
    wire = np.zeros((steps + 1, _WIRE_COLUMNS), dtype=np.int64) if record_wire else None
    iw = np.zeros(library.work_int, dtype=np.int64)
    w = np.zeros(library.work_real)
    arrays = (integers, reals, parameters, ticks_after, loss, noise, state, log, out, info)
    status = library.function(
        *(_pointer(a) for a in arrays), None if wire is None else _pointer(wire), _pointer(iw), _pointer(w)
    )
    if status:
        raise RuntimeError(f"the twin's generated casadi function returned {status}")

    rows = int(out[outputs_layout["ROWS"]])
    blocks = {"t": 1, "x_error": m, "xi": _AXES, "v_error": _AXES, "z_norm": 1, "tau": _AXES, "q": _AXES,
              "qdot": _AXES}  # fmt: skip
    arrays_out: dict[str, np.ndarray] = {}
    offset = 0
    for name, width in blocks.items():
        block = log[offset : offset + capacity * width]
        arrays_out[name] = block[: rows * width].copy() if width == 1 else block.reshape(capacity, width)[:rows].copy()
        offset += capacity * width
    ended = _ended(out, info, outputs_layout, info_layout, period, scaling, controller.case)
    c_received = int(out[outputs_layout["C_RECEIVED"]])
    commands = {"S": 1, **({"C": c_received} if c_received else {}), "E": 1}
    frames = {
        "frames_received": int(out[outputs_layout["FRAMES_RECEIVED"]]),
        "replies_sent": int(out[outputs_layout["REPLIES"]]),
        "rejected": {},
        "rejected_total": 0,
        "watchdog_trips": int(out[outputs_layout["TRIPS"]]),
        "commands": commands,
        "lost": int(out[outputs_layout["LOST"]]),
    }
    return TwinRun(arrays_out, ended, frames, int(out[outputs_layout["TICKS"]]), _wire(wire, out, outputs_layout))


def _wire(wire: np.ndarray | None, out: np.ndarray, layout: _Layout) -> dict[str, np.ndarray] | None:
    if wire is None:
        return None
    table = wire[: int(out[layout["WIRE_ROWS"]])]
    record = {"frame": table[:, 0].copy()}
    for i, name in enumerate(WIRE_FIELDS):
        record[name] = table[:, 1 + i * _AXES : 1 + (i + 1) * _AXES].copy()
    record["master_status"] = table[:, -1].copy()
    return record


def _ended(
    out: np.ndarray, info: np.ndarray, outputs: _Layout, layout: _Layout, period: float, scaling: Scaling, case: str
) -> str:
    """``ended`` as :func:`pa10_tuning.runtime.run_session` words it, from the twin's end code."""
    end = END_CODES[int(out[outputs["END"]])]
    if end == "COMPLETED":
        return "completed"
    time_s = int(out[outputs["FRAME"]]) * period
    state = info[layout["STATE"] : layout["STATE"] + 4 * _AXES]
    if end == "ALARM":  # the reply's words, checked by the runtime's own function
        statuses = out[outputs["STATUS"] : outputs["STATUS"] + _AXES].tolist()
        axes = tuple(AxisReply(int(s), 0, 0, 0) for s in statuses)
        reason = reply_alarm(ControlReply(0, axes, int(out[outputs["MASTER"]])))
        return f"stopped at t = {time_s:.3f} s: {reason}"
    if end == "NOT_CONTROL":
        name = CabinetState(_CABINET_STATES[int(out[outputs["STATE"]])]).name
        return f"stopped at t = {time_s:.3f} s: the cabinet left control mode (state {name})"
    if end == "NOT_FINITE":
        return f"stopped at t = {time_s:.3f} s: diverged: the state is not finite"
    if end == "LIMIT":
        return f"stopped at t = {time_s:.3f} s: diverged: joint {int(out[outputs['JOINT']]) + 1} beyond its limit"
    if end == "SINGULAR":  # the words of TwoLoopController.rmrc's LinAlgError
        q = info[layout["MEASURED_Q"] : layout["MEASURED_Q"] + _AXES]
        reason = f"J Jᵀ is not positive definite at q = {np.round(q, 4).tolist()} (singular)"
        return f"stopped at t = {time_s:.3f} s: singular configuration, no RMRC reference: {reason}"
    if end == "REPLY_NOT_FINITE":  # the cabinet's reply raised InvalidField: the codec's own message
        try:
            scaling.angle_counts_list(state[:_AXES].tolist())
            scaling.speed_counts_list(state[_AXES : 2 * _AXES].tolist())
            scaling.joint_torque_counts_list(state[3 * _AXES :].tolist())
        except EmulatorError as exc:
            return f"link error at t = {time_s:.3f} s: {exc}"
        return f"link error at t = {time_s:.3f} s: the cabinet's reply could not be encoded"
    # COMMAND_NOT_FINITE: the reference raises the codec's InvalidField out of the session; so does the twin.
    command = info[layout["COMMAND"] : layout["COMMAND"] + _AXES].tolist()
    if case == "A":
        scaling.joint_torque_counts_list(command)
    else:
        scaling.speed_counts_list(command)
    raise RuntimeError(f"the twin found a command that is not finite, the codec did not: {command}")
