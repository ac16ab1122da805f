"""Task files: the desired trajectory (cycloid, chapter Eq. (54)), the secondary task (Eq. (55)) and r0.

A task says what the arm must do: move some task coordinates along cycloids from the pose of a start
configuration, keep the joints near their centres with the null-space term of Eq. (55), starting
with an initial error ``|z(t0)| <= r0``. From it come B_v and B_a (docs/theory.md §6.5) and, with the
null-space gain λ of the gain file, the E1 constants c0 and h0.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .errors import InputError, SchemaError
from .fileio import yaml_number
from .names import check_name
from .robot import TASK_COORDINATES, read_robot_reference

TASK_SCHEMA = "pa10_tuning.task"
TASK_SCHEMA_VERSION = 1
#: Longest task (and simulated time) accepted [s]: one hour. A task is one motion of the arm (the chapter's
#: line takes 20 s); an hour of it is 360 000 controller periods of 10 ms, whose log (about 40 numbers per
#: period) already takes over 100 MB, and a 0.3 m cycloid over an hour moves at 0.2 mm/s at most.
DURATION_MAX_S = 3600.0


def cycloid(t: np.ndarray | float, duration_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normalised cycloid of chapter Eq. (54) and its derivatives.

    ``phi(t) = t/T - sin(2 pi t/T) / (2 pi)`` for 0 <= t <= T, held at 0 before and 1 after.

    Returns:
        ``(phi, phi_dot [1/s], phi_ddot [1/s^2])``, shaped like ``t`` (floats for a float ``t``).
    """
    if isinstance(t, float | int):  # one instant (the controller's hot path): the same formulas on floats
        instant = min(max(float(t), 0.0), duration_s)
        within = 0.0 <= t <= duration_s
        turn = 2 * math.pi * instant / duration_s
        return (
            instant / duration_s - math.sin(turn) / (2 * math.pi),
            (1 - math.cos(turn)) / duration_s if within else 0.0,
            2 * math.pi * math.sin(turn) / duration_s**2 if within else 0.0,
        )  # type: ignore[return-value]
    time = np.clip(np.asarray(t, dtype=float), 0.0, duration_s)
    inside = (np.asarray(t) >= 0) & (np.asarray(t) <= duration_s)
    angle = 2 * math.pi * time / duration_s
    phi = time / duration_s - np.sin(angle) / (2 * math.pi)
    phi_dot = np.where(inside, (1 - np.cos(angle)) / duration_s, 0.0)
    phi_ddot = np.where(inside, 2 * math.pi * np.sin(angle) / duration_s**2, 0.0)
    return phi, phi_dot, phi_ddot


@dataclass(frozen=True, eq=False)
class SecondaryTask:
    """Joint-centring secondary task, chapter Eq. (55): ``q̇0_i = -λ 2 (q_i - q̄_i) / range_i^2``.

    Attributes:
        joint_range_rad: ``q_i,max - q_i,min`` [rad], (n,).
        joint_center_rad: ``q̄_i`` [rad], (n,).
    """

    joint_range_rad: np.ndarray
    joint_center_rad: np.ndarray

    def null_space_velocity(self, q: np.ndarray, gain: float) -> np.ndarray:
        """``q̇0(q)`` [rad/s], the negative gradient of H(q) of Eq. (55) times λ = ``gain``."""
        return -gain * 2.0 * (q - self.joint_center_rad) / self.joint_range_rad**2

    def e1_constants(self, gain: float) -> tuple[float, float]:
        """E1 constants ``(c0, h0)`` of docs/theory.md §6.5 for λ = ``gain``, with q inside its limits.

        ``c0 = λ (sum_i range_i^-2)^(1/2)`` [rad/s] bounds |q̇0|; ``h0 = 2 λ / min_i range_i^2`` [1/s]
        bounds |dq̇0/dq|.
        """
        c0 = gain * float(np.sqrt(np.sum(self.joint_range_rad**-2.0)))
        h0 = 2.0 * gain / float(np.min(self.joint_range_rad) ** 2)
        return c0, h0


@dataclass(frozen=True, eq=False)
class Task:
    """A task file's content.

    Attributes:
        name: Task name.
        robot: The robot the task is written for: a shipped robot's name, or the absolute path of its files (a
            path in the task file is relative to that file; see :func:`~pa10_tuning.robot.resolve_robot_reference`).
        robots: Names of the robot models the task fits (the same kinematic chain; default ``(robot,)`` for a
            robot named by its name).
        duration_s: T of Eq. (54) [s]; also the RMS window of the chapter's Table 3.
        start_configuration_rad: q0 [rad], (n,); the trajectory starts at the pose h(q0).
        displacement: ``s_f - s_i`` per moving task coordinate [m or rad]; the others stay constant.
        initial_error_bound: r0 >= |z(t0)| (SI, mixed m, rad, rad/s; docs/theory.md §5.5).
        secondary: The secondary task, or None.
        assumptions: Stated choices (for example, values chosen because Table 1 was lost).
    """

    name: str
    robot: str
    duration_s: float
    start_configuration_rad: np.ndarray
    displacement: Mapping[str, float]
    initial_error_bound: float
    secondary: SecondaryTask | None = None
    description: str = ""
    assumptions: tuple[str, ...] = field(default=())
    source: str = ""
    robots: tuple[str, ...] = field(default=())

    @property
    def fits(self) -> tuple[str, ...]:
        """Names of the robots this task is written for (``robots``, else the robot's own name)."""
        return self.robots or ((self.robot,) if is_robot_name(self.robot) else ())  # a path names no model

    def displacement_vector(self, task_coordinates: tuple[str, ...]) -> np.ndarray:
        """Δ = s_f - s_i in the order of ``task_coordinates``, (m,)."""
        unknown = set(self.displacement) - set(task_coordinates)
        if unknown:
            raise SchemaError(
                f"{self.source or 'task'}: trajectory.displacement",
                sorted(unknown),
                f"task coordinates of the robot ({', '.join(task_coordinates)})",
            )
        return np.array([self.displacement.get(c, 0.0) for c in task_coordinates])

    @property
    def velocity_bound(self) -> float:
        """B_v = sup |ẋ_d| = 2 |Δ| / T, docs/theory.md §6.5."""
        return 2.0 * self._norm / self.duration_s

    @property
    def acceleration_bound(self) -> float:
        """B_a = sup |ẍ_d| = 2 π |Δ| / T^2, docs/theory.md §6.5."""
        return 2.0 * math.pi * self._norm / self.duration_s**2

    @property
    def _norm(self) -> float:
        return float(np.linalg.norm(list(self.displacement.values())))

    def desired(self, t: float, start_pose: np.ndarray, task_coordinates: tuple[str, ...]) -> tuple[np.ndarray, ...]:
        """``x_d, ẋ_d, ẍ_d`` at time t [s] from the start pose (m,), Eq. (54)."""
        delta = self.displacement_vector(task_coordinates)
        phi, phi_dot, phi_ddot = cycloid(t, self.duration_s)
        return start_pose + delta * phi, delta * phi_dot, delta * phi_ddot

    def describe(self) -> dict[str, Any]:
        """JSON-ready summary for result files (``robot`` as resolved: a path in the task file made absolute)."""
        return {
            "name": self.name,
            "robot": self.robot,
            "robots": list(self.fits),
            "source": self.source,
            "duration_s": self.duration_s,
            "displacement": dict(self.displacement),
            "B_v": self.velocity_bound,
            "B_a": self.acceleration_bound,
            "r0": self.initial_error_bound,
            "secondary_task": self.secondary is not None,
            "assumptions": list(self.assumptions),
        }


def duration_rule() -> str:
    """What a valid duration is, for error messages (see :data:`DURATION_MAX_S`)."""
    return (
        f"a positive duration <= {DURATION_MAX_S:g} s (one hour: a task is one motion of the arm, and the"
        " simulation logs every controller period)"
    )


def check_duration(value: object, field: str) -> float:
    """``value`` [s] if it is a positive, finite duration of at most :data:`DURATION_MAX_S`; else InputError."""
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or not math.isfinite(value)
        or not 0 < value <= DURATION_MAX_S
    ):
        raise InputError(field, value, duration_rule())
    return float(value)


def _number(
    data: Mapping[str, Any], key: str, where: str, *, positive: bool = False, minimum: float | None = None
) -> float:
    if key not in data:
        raise SchemaError(f"{where}.{key}", None, "a number (the key is missing)")
    value = yaml_number(data[key])
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SchemaError(f"{where}.{key}", value, "a finite number")
    if positive and value <= 0:
        raise SchemaError(f"{where}.{key}", value, "a positive number")
    if minimum is not None and value < minimum:
        raise SchemaError(f"{where}.{key}", value, f"a number >= {minimum:g}")
    return float(value)


def _angles_deg(value: Any, where: str) -> np.ndarray:
    try:
        array = np.deg2rad(np.array(value, dtype=float).reshape(-1))
    except (TypeError, ValueError) as exc:
        raise SchemaError(where, value, "a list of angles [deg]") from exc
    if array.size == 0 or not np.all(np.isfinite(array)):
        raise SchemaError(where, value, "a non-empty list of finite angles [deg]")
    return array


def task_from_dict(data: Mapping[str, Any], source: str = "task") -> Task:
    """Build a :class:`Task` from the YAML mapping of a task file (schema ``pa10_tuning.task`` v1)."""
    if not isinstance(data, Mapping):
        raise SchemaError(source, type(data).__name__, "a YAML mapping")
    if data.get("schema") != TASK_SCHEMA:
        raise SchemaError(f"{source}: schema", data.get("schema"), f"'{TASK_SCHEMA}'")
    if data.get("schema_version") != TASK_SCHEMA_VERSION:
        raise SchemaError(f"{source}: schema_version", data.get("schema_version"), str(TASK_SCHEMA_VERSION))
    where = f"{source}: "
    trajectory = data.get("trajectory")
    if not isinstance(trajectory, Mapping) or trajectory.get("type") != "cycloid":
        raise SchemaError(
            f"{where}trajectory.type",
            None if not isinstance(trajectory, Mapping) else trajectory.get("type"),
            "'cycloid' (chapter Eq. (54))",
        )
    duration = _number(trajectory, "duration_s", f"{where}trajectory", positive=True)
    if duration > DURATION_MAX_S:
        raise SchemaError(f"{where}trajectory.duration_s", duration, duration_rule())
    displacement = trajectory.get("displacement")
    if not isinstance(displacement, Mapping) or not displacement:
        raise SchemaError(
            f"{where}trajectory.displacement", displacement, "a mapping from task coordinate to s_f - s_i"
        )
    moves: dict[str, float] = {}
    for coordinate in displacement:
        if coordinate not in TASK_COORDINATES:
            raise SchemaError(f"{where}trajectory.displacement", coordinate, f"one of {', '.join(TASK_COORDINATES)}")
        moves[coordinate] = _number(displacement, coordinate, f"{where}trajectory.displacement")
    start = _angles_deg(data.get("start_configuration_deg"), f"{where}start_configuration_deg")
    r0 = _number(data, "initial_error_bound", where.rstrip(": ") or "task", minimum=0.0)
    secondary = None
    if data.get("secondary_task") is not None:
        block = data["secondary_task"]
        if not isinstance(block, Mapping) or block.get("type") != "joint_centring":
            raise SchemaError(
                f"{where}secondary_task.type", block, "'joint_centring' (chapter Eq. (55)) or no secondary_task"
            )
        ranges = _angles_deg(block.get("joint_range_deg"), f"{where}secondary_task.joint_range_deg")
        centres = _angles_deg(
            block.get("joint_center_deg", [0.0] * ranges.size), f"{where}secondary_task.joint_center_deg"
        )
        if np.any(ranges <= 0) or ranges.shape != centres.shape or ranges.shape != start.shape:
            raise SchemaError(
                f"{where}secondary_task.joint_range_deg",
                np.rad2deg(ranges).tolist(),
                f"{start.size} positive ranges, one per joint (as many as start_configuration_deg)",
            )
        secondary = SecondaryTask(ranges, centres)
    assumptions = data.get("assumptions") or []
    if not isinstance(assumptions, list):
        raise SchemaError(f"{where}assumptions", assumptions, "a list of sentences")
    robots = robot_names(data.get("robots"), f"{where}robots")
    return Task(
        name=check_name(str(data["name"]) if "name" in data else Path(source).stem, f"{where}name"),
        robot=read_robot_reference(data.get("robot"), f"{where}robot", source),
        duration_s=duration,
        start_configuration_rad=start,
        displacement=moves,
        initial_error_bound=r0,
        secondary=secondary,
        description=str(data.get("description", "")),
        assumptions=tuple(str(a).strip() for a in assumptions),
        source=source,
        robots=robots,
    )


def is_robot_name(text: str) -> bool:
    """True for a plain robot name (``pa10_7ce``), False for a path (``.``, ``../arm/robot.yaml``) or nothing."""
    return bool(re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_-]*", text or ""))


def robot_names(value: Any, where: str) -> tuple[str, ...]:
    """The ``robots`` list of a task or gain file: plain robot names (letters, digits, ``_``, ``-``, ``.``)."""
    if value is None:
        return ()
    if not isinstance(value, list) or not value:
        raise SchemaError(where, value, "a non-empty list of robot names (for example [pa10_7ce])")
    for name in value:
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", name):
            raise SchemaError(where, name, "a plain robot name: letters, digits, '_', '-' or '.'")
    return tuple(value)


def load_task(path: str | Path) -> Task:
    """Read a task YAML file; raise :class:`SchemaError` naming the offending key."""
    file = Path(path)
    if not file.is_file():
        shipped = _shipped("tasks", str(path))
        if shipped is None:
            raise SchemaError("task", str(path), "an existing task YAML file or a shipped task name (paper_line)")
        file = shipped
    try:
        data = yaml.safe_load(file.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise SchemaError("task", str(path), f"a readable YAML file ({type(exc).__name__})") from exc
    return task_from_dict(data, source=str(file))


def _shipped(kind: str, name: str) -> Path | None:
    from .robot import robot_params_dir

    candidate = robot_params_dir() / kind / f"{name}.yaml"
    return candidate if "/" not in name and candidate.is_file() else None
