"""Does a task (and a gain set) fit a robot? And a cycloid task written for any arm (``pa10-tune task``).

A task file is written for one kinematic chain: its start configuration q0 has one angle per joint of that
arm, its displacements name the arm's task coordinates, and the RMRC path it implies must stay away from
singularities (σmin(J_A) ≥ s_min) and from the ZYX representation singularity (|cos β| ≥ c_min) inside
the joint limits: the domain conditions of docs/theory.md §7. :func:`check_fits` checks all of it before a
command does any work, and refuses a task or gains written for another robot (their ``robots`` key), with
one line naming what is wrong. :func:`make_task` writes a task that passes these checks for any arm.

The path checked is the *kinematic* RMRC path: ``q̇ = J†(ẋ_d + K x̃) + (I − J†J) q̇0(q)`` integrated
by forward Euler every 50 ms from q0, Eqs. (13), (54) and (55), with K = 10 1/s (K·Δt = 0.5: a smooth
path) and the gains' λ when gains are given, else λ = 2.5. It assumes perfect joint-velocity tracking,
so it is the path the arm follows when the inner loop is fast; the simulations and certificates then work
around it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import InputError
from .gains import GainSet
from .model import ArmModel
from .robot import Robot
from .task import TASK_SCHEMA, TASK_SCHEMA_VERSION, SecondaryTask, Task, cycloid, task_from_dict

#: Gains of the kinematic path when no gain set is given: K [1/s] and the null-space gain λ [1/s].
PATH_K_PER_S = 10.0
PATH_NULL_SPACE_GAIN = 2.5
#: Step of the kinematic path [s]: 400 steps over the 20 s default task, a tenth of a second per check.
PATH_STEP_S = 0.05
#: Default displacements of a generated task: 0.2 m along y, 15 deg about z (where the arm has them).
DEFAULT_DISPLACEMENT = {"y": 0.2, "alpha": math.radians(15.0)}
#: Candidate starts that must pass every check before the best of them is kept (tried by σmin(J_A) at q0).
SCREENED_CANDIDATES = 4


@dataclass(frozen=True)
class TaskFit:
    """What the kinematic RMRC path of a task on a robot reaches.

    Attributes:
        sigma_min: Smallest σmin(J_A) along the path [SI].
        sigma_min_at_s: Time of that smallest value [s].
        cos_beta_min: Smallest |cos β| along the path (None without Euler-angle task coordinates).
        joint_limit_share: Largest |q_i − centre_i| / half-range_i along the path (1 = at a limit).
        largest_task_error: Largest |x̃| along the path (m and rad mixed, SI).
    """

    sigma_min: float
    sigma_min_at_s: float
    cos_beta_min: float | None
    joint_limit_share: float
    largest_task_error: float

    def describe(self) -> str:
        """One line for the terminal and the task file's assumptions."""
        beta = "" if self.cos_beta_min is None else f", |cos β| >= {self.cos_beta_min:.3g}"
        return (
            f"along the kinematic RMRC path: σmin(J_A) >= {self.sigma_min:.3g} (at t = {self.sigma_min_at_s:.2f} s)"
            f"{beta}, joints within {100 * self.joint_limit_share:.0f} % of their half-ranges"
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "sigma_min": self.sigma_min,
            "sigma_min_at_s": self.sigma_min_at_s,
            "cos_beta_min": self.cos_beta_min,
            "joint_limit_share": self.joint_limit_share,
            "largest_task_error": self.largest_task_error,
        }


def _finite_limits(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Joint limits with unbounded (continuous) joints taken as ±π [rad]."""
    lower = np.where(np.isfinite(robot.lower_limit_rad) & (robot.lower_limit_rad > -1e9), robot.lower_limit_rad, -np.pi)
    upper = np.where(np.isfinite(robot.upper_limit_rad) & (robot.upper_limit_rad < 1e9), robot.upper_limit_rad, np.pi)
    return lower, upper


def kinematic_path(
    robot: Robot, task: Task, gains: GainSet | None = None, arm: ArmModel | None = None
) -> tuple[TaskFit, np.ndarray]:
    """The kinematic RMRC path of ``task`` on ``robot`` and what it reaches (module docstring).

    Returns:
        The :class:`TaskFit` and the path's configurations [rad], (steps + 1, n).
    """
    arm = arm or ArmModel(robot)
    m = robot.task_dim
    K = PATH_K_PER_S * np.eye(m)
    null_gain = gains.null_space_gain if gains is not None else PATH_NULL_SPACE_GAIN
    delta = task.displacement_vector(robot.task_coordinates)
    angle_rows = [i for i, c in enumerate(robot.task_coordinates) if c in ("alpha", "beta", "gamma")]
    lower, upper = _finite_limits(robot)
    centre, half = (upper + lower) / 2.0, np.maximum((upper - lower) / 2.0, 1e-12)
    q = np.array(task.start_configuration_rad, dtype=float)
    start_pose = arm.pose(q)
    steps = max(1, round(task.duration_s / PATH_STEP_S))
    sigma_min, sigma_at, cos_beta, share, error = math.inf, 0.0, math.inf, 0.0, 0.0
    path = [q.copy()]
    for k in range(steps + 1):
        t = k * PATH_STEP_S
        pose, jacobian = arm.pose_and_jacobian(q)
        u, singular, vt = np.linalg.svd(jacobian, full_matrices=False)
        if singular[-1] < sigma_min:
            sigma_min, sigma_at = float(singular[-1]), t
        if robot.uses_euler_angles:
            cos_beta = min(cos_beta, abs(math.cos(float(arm.full_pose(q)[4]))))
        share = max(share, float(np.max(np.abs(q - centre) / half)))
        if k == steps or singular[-1] <= 1e-9:
            break
        phi, phi_dot, _ = cycloid(t, task.duration_s)
        x_error = start_pose + delta * phi - pose
        x_error[angle_rows] = (x_error[angle_rows] + np.pi) % (2 * np.pi) - np.pi
        error = max(error, float(np.linalg.norm(x_error)))
        pinv = (vt.T / singular) @ u.T
        v = pinv @ (delta * phi_dot + K @ x_error)
        if task.secondary is not None and null_gain > 0 and robot.n_joints > m:
            q0dot = task.secondary.null_space_velocity(q, null_gain)
            v = v + q0dot - pinv @ (jacobian @ q0dot)
        q = q + PATH_STEP_S * v
        path.append(q.copy())
    fit = TaskFit(sigma_min, sigma_at, None if not robot.uses_euler_angles else cos_beta, share, error)
    return fit, np.array(path)


def check_names(robot: Robot, task: Task | None = None, gains: GainSet | None = None) -> None:
    """Refuse a task or gain set written for another robot (their ``robots``, else their ``robot``)."""
    hint = f"write one for it with 'pa10-tune task --robot {robot.spec}'"
    if task is not None and task.fits and robot.name not in task.fits:
        raise InputError(
            f"{task.source or task.name}: robots", list(task.fits), f"a task written for robot '{robot.name}': {hint}"
        )
    if gains is not None and gains.fits and robot.name not in gains.fits:
        raise InputError(
            f"{gains.source or gains.name}: robots",
            list(gains.fits),
            f"gains written for robot '{robot.name}' (or add it to the file's robots after checking them)",
        )


def check_fits(
    robot: Robot,
    task: Task,
    gains: GainSet | None = None,
    *,
    s_min: float = 0.1,
    c_min: float = 0.5,
    check_names_too: bool = True,
    arm: ArmModel | None = None,
) -> TaskFit:
    """Raise :class:`InputError` unless ``task`` (and ``gains``) fit ``robot``; return what the path reaches.

    Checks, in order: the files' robot names, the gains' dimensions, one start angle per joint, the start
    configuration inside the joint limits, the displaced coordinates among the robot's task coordinates,
    and along the kinematic RMRC path σmin(J_A) ≥ ``s_min``, |cos β| ≥ ``c_min`` and the joints inside
    their limits (docs/theory.md §7). ``arm`` reuses a model of ``robot`` across calls.
    """
    where = task.source or task.name
    if check_names_too:
        check_names(robot, task, gains)
    n = robot.n_joints
    if gains is not None:
        gains.check_dimensions(n, robot.task_dim)
    q0 = np.asarray(task.start_configuration_rad)
    if q0.shape != (n,):
        raise InputError(
            f"{where}: start_configuration_deg", q0.size, f"{n} angles, one per joint of robot '{robot.name}'"
        )
    if task.secondary is not None and task.secondary.joint_range_rad.shape != (n,):
        raise InputError(f"{where}: secondary_task.joint_range_deg", task.secondary.joint_range_rad.size, f"{n} ranges")
    outside = np.flatnonzero((q0 < robot.lower_limit_rad) | (q0 > robot.upper_limit_rad))
    if outside.size:
        j = int(outside[0])
        raise InputError(
            f"{where}: start_configuration_deg[{j}]",
            round(math.degrees(q0[j]), 3),
            f"an angle inside joint {robot.joint_names[j]}'s limits "
            f"[{math.degrees(robot.lower_limit_rad[j]):.1f}, {math.degrees(robot.upper_limit_rad[j]):.1f}] deg",
        )
    try:
        task.displacement_vector(robot.task_coordinates)
    except Exception as exc:  # SchemaError names the coordinate
        raise InputError(
            f"{where}: trajectory.displacement", sorted(task.displacement), f"{', '.join(robot.task_coordinates)}"
        ) from exc
    fit, _ = kinematic_path(robot, task, gains, arm)
    if fit.sigma_min < s_min:
        raise InputError(
            f"{where}: trajectory",
            f"σmin(J_A) = {fit.sigma_min:.3g} at t = {fit.sigma_min_at_s:.2f} s",
            f"a path with σmin(J_A) >= s_min = {s_min:g} on robot '{robot.name}' (near-singular otherwise)",
        )
    if fit.cos_beta_min is not None and fit.cos_beta_min < c_min:
        raise InputError(
            f"{where}: trajectory",
            f"|cos β| = {fit.cos_beta_min:.3g}",
            f"a path with |cos β| >= c_min = {c_min:g} (the ZYX angles are singular at |β| = 90 deg)",
        )
    if fit.joint_limit_share > 1.0:
        raise InputError(
            f"{where}: trajectory",
            f"a joint at {100 * fit.joint_limit_share:.0f} % of its half-range",
            "a path inside the joint limits",
        )
    return fit


def _start_candidates(robot: Robot, count: int, seed: int) -> np.ndarray:
    """The centre of the joint ranges, then seeded random configurations in their middle 60 %."""
    lower, upper = _finite_limits(robot)
    centre, half = (upper + lower) / 2.0, (upper - lower) / 2.0
    rng = np.random.default_rng(seed)
    random = centre + half * rng.uniform(-0.6, 0.6, size=(count, robot.n_joints))
    return np.vstack([centre, random])


def make_task(
    robot: Robot,
    *,
    start_configuration_rad: Sequence[float] | None = None,
    displacement: Mapping[str, float] | None = None,
    duration_s: float = 20.0,
    name: str | None = None,
    candidates: int = 200,
    seed: int = 0,
    s_min: float = 0.1,
    c_min: float = 0.5,
) -> tuple[dict[str, Any], TaskFit]:
    """A cycloid task file (schema ``pa10_tuning.task`` v1) for ``robot``, checked by :func:`check_fits`.

    Without a start configuration, the start is a candidate (the centre of the joint ranges and
    ``candidates`` seeded random configurations in the middle 60 % of the ranges): tried by
    decreasing σmin(J_A) at the start, the best of the first ``SCREENED_CANDIDATES`` whose kinematic paths
    pass every check: the one whose path keeps the largest σmin(J_A). A redundant arm gets the
    joint-centring secondary task of Eq. (55) over its limits.

    Returns:
        The task document (a mapping ready for YAML) and the fit of its path.
    """
    if not (math.isfinite(duration_s) and 0 < duration_s <= 3600):
        raise InputError("duration-s", duration_s, "a positive duration of at most 3600 s")
    coordinates = robot.task_coordinates
    if displacement is None:
        displacement = {c: v for c, v in DEFAULT_DISPLACEMENT.items() if c in coordinates}
        if not displacement:
            displacement = {coordinates[0]: 0.1 if coordinates[0] in ("x", "y", "z") else math.radians(15.0)}
    for coordinate, value in displacement.items():
        if coordinate not in coordinates:
            raise InputError("displacement", coordinate, f"a task coordinate of the robot: {', '.join(coordinates)}")
        if not math.isfinite(value):
            raise InputError(f"displacement.{coordinate}", value, "a finite number [m or rad]")
    lower, upper = _finite_limits(robot)
    redundant = robot.n_joints > robot.task_dim
    secondary_block = (
        {
            "type": "joint_centring",
            "joint_range_deg": np.rad2deg(upper - lower).round(6).tolist(),
            "joint_center_deg": np.rad2deg((upper + lower) / 2.0).round(6).tolist(),
        }
        if redundant
        else None
    )
    task_name = name or f"{robot.name}_cycloid"

    def document(q0: np.ndarray, how: str, fit: TaskFit | None) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "schema": TASK_SCHEMA,
            "schema_version": TASK_SCHEMA_VERSION,
            "name": task_name,
            "robot": robot.name,
            "robots": [robot.name],
            "description": (
                f"Cycloid of Eq. (54) on {', '.join(displacement)} from the pose at the start configuration; "
                "written by 'pa10-tune task'."
            ),
            "start_configuration_deg": np.rad2deg(q0).round(6).tolist(),
            "trajectory": {"type": "cycloid", "duration_s": float(duration_s), "displacement": dict(displacement)},
            "initial_error_bound": 0.01,
            "assumptions": [how] + ([f"{fit.describe()} (K = 10 1/s, λ = 2.5, Euler steps of 50 ms)."] if fit else []),
        }
        if secondary_block is not None:
            doc["secondary_task"] = secondary_block
        return doc

    if start_configuration_rad is not None:
        q0 = np.asarray(start_configuration_rad, dtype=float)
        draft = document(q0, "The start configuration was given by the user.", None)
        fit = check_fits(robot, task_from_dict(draft, source="--from-configuration"), s_min=s_min, c_min=c_min)
        return document(q0, "The start configuration was given by the user.", fit), fit
    arm = ArmModel(robot)
    pool = _start_candidates(robot, candidates, seed)
    start_sigma = [np.linalg.svd(arm.pose_and_jacobian(q)[1], compute_uv=False)[-1] for q in pool]
    best: tuple[float, np.ndarray, TaskFit] | None = None
    passed = 0
    for q0 in pool[np.argsort(start_sigma)[::-1]]:  # the whole path from the best starts first
        try:
            candidate = task_from_dict(document(q0, "", None), source="candidate")
            fit = check_fits(robot, candidate, s_min=s_min, c_min=c_min, arm=arm)
        except (InputError, np.linalg.LinAlgError):
            continue
        if best is None or fit.sigma_min > best[0]:
            best = (fit.sigma_min, q0, fit)
        passed += 1
        if passed == SCREENED_CANDIDATES:
            break
    if best is None:
        raise InputError(
            "robot",
            robot.name,
            f"an arm on which one of {candidates + 1} start configurations carries the displacement "
            f"{dict(displacement)} with σmin(J_A) >= {s_min:g}: give --from-configuration or a smaller --displacement",
        )
    how = (
        f"The start configuration is the best of {candidates + 1} candidates (the centre of the joint ranges and "
        f"random configurations in their middle 60 %, seed {seed}): tried by decreasing σmin(J_A) at the "
        f"start, the best of the first {SCREENED_CANDIDATES} that pass every check: the largest smallest "
        "σmin(J_A) along the path."
    )
    return document(best[1], how, best[2]), best[2]


__all__ = ["SecondaryTask", "TaskFit", "check_fits", "check_names", "kinematic_path", "make_task"]
