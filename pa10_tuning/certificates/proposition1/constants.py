"""The inputs of Proposition 1: the model constants read from a bounds file, and the task constants.

:class:`ModelConstants` holds the bounds on the arm's model (after safety factors), read from
:class:`~pa10_tuning.bounds.ModelBounds`; :class:`TaskConstants` holds what the certificate needs of
the trajectory, the initial error and the secondary task, computed by :func:`task_constants`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...bounds import ModelBounds
from ...errors import InputError
from ...gains import GainSet
from ...model import ArmModel, pseudo_inverse
from ...robot import Robot
from ...task import Task


@dataclass(frozen=True)
class ModelConstants:
    """The model constants of docs/theory.md §1 (SI).

    Attributes:
        lambda_min_M, lambda_max_M: λm, λM [kg m^2].
        k_M, k_C: Eqs. (10), (11) [kg m^2].
        k_g: Eq. (12) [N m].
        k_J, k_Jp: Eqs. (5), (6).
        k_dJp: Eq. (7), variant A (valid for |q̇| <= V̄) [1/s].
        k_dJp_rate: k'_dJp of (7'), variant B [s].
        k_H: docs/theory.md (D13), needed by E1.
    """

    lambda_min_M: float
    lambda_max_M: float
    k_M: float
    k_C: float
    k_g: float
    k_J: float
    k_Jp: float
    k_dJp: float
    k_dJp_rate: float
    k_H: float = 0.0

    def __post_init__(self) -> None:
        # docs/theory.md §10, step 1.
        for name in ("lambda_min_M", "lambda_max_M", "k_M", "k_J", "k_Jp"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"constants.{name}", value, "a positive finite number")
        for name in ("k_C", "k_g", "k_dJp", "k_dJp_rate", "k_H"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"constants.{name}", value, "a finite number >= 0")
        if self.lambda_max_M < self.lambda_min_M:
            raise InputError("constants.lambda_max_M", self.lambda_max_M, f">= lambda_min_M = {self.lambda_min_M}")
        if self.k_M < self.lambda_max_M:
            raise InputError("constants.k_M", self.k_M, f">= lambda_max_M = {self.lambda_max_M} (docs/theory.md W11)")

    @classmethod
    def from_bounds(cls, bounds: ModelBounds) -> ModelConstants:
        """The values (after safety factors) of a bounds file."""
        return cls(**{name: bounds.value(name) for name in cls.__dataclass_fields__})


@dataclass(frozen=True)
class TaskConstants:
    """What the certificate needs of the task and the secondary task.

    Attributes:
        B_v, B_a: sup |ẋ_d| [SI/s], sup |ẍ_d| [SI/s^2] (docs/theory.md §6.5).
        r0: Bound on |z(t0)| (SI).
        c0, h0: E1 constants (docs/theory.md §6.5), zero without a null-space term.
        nominal_initial_error: The part of r0 that is |z(t0)| at rest on h(q0) (0 when not computed).
    """

    B_v: float
    B_a: float
    r0: float
    c0: float = 0.0
    h0: float = 0.0
    nominal_initial_error: float = 0.0

    def __post_init__(self) -> None:
        for name in ("B_v", "B_a", "r0", "c0", "h0", "nominal_initial_error"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"task.{name}", value, "a finite number >= 0")

    @property
    def has_null_space(self) -> bool:
        return self.c0 > 0 or self.h0 > 0


def nominal_initial_error(robot: Robot, task: Task, gains: GainSet) -> float:
    """|z(t0)| at rest on the start pose h(q0) (docs/theory.md §5.5).

    x̃(t0) = 0 and ξ(t0) = 0, but ṽ(t0) = v_d(t0) = J†(q0) ẋ_d(0) + (I - J†J) q̇0(q0): the cycloid starts at
    rest, the null-space term of Eq. (55) does not, so z(t0) is not zero when λ > 0.
    """
    arm = ArmModel(robot)
    q0 = task.start_configuration_rad
    jacobian = arm.analytic_jacobian(q0)
    pinv = pseudo_inverse(jacobian)
    _, xdot_d, _ = task.desired(0.0, arm.pose(q0), robot.task_coordinates)
    v_d = pinv @ xdot_d
    if task.secondary is not None and gains.null_space_gain > 0:
        v_d = v_d + (np.eye(q0.size) - pinv @ jacobian) @ task.secondary.null_space_velocity(q0, gains.null_space_gain)
    return float(np.linalg.norm(v_d))


def task_constants(task: Task, gains: GainSet, robot: Robot | None = None) -> TaskConstants:
    """B_v, B_a, r0 of the task; c0, h0 of E1 when the task has a secondary task and λ > 0.

    With the robot, r0 becomes the task's r0 plus :func:`nominal_initial_error` (the triangle
    inequality: the task's r0 bounds the deviation from the nominal start state).
    """
    c0 = h0 = 0.0
    if task.secondary is not None and gains.null_space_gain > 0:
        c0, h0 = task.secondary.e1_constants(gains.null_space_gain)
    nominal = 0.0 if robot is None else nominal_initial_error(robot, task, gains)
    return TaskConstants(
        task.velocity_bound, task.acceleration_bound, task.initial_error_bound + nominal, c0, h0, nominal
    )
