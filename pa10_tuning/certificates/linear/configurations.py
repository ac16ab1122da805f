"""The configurations the certificate samples: the bounds file's domain D_q and the task's RMRC path
(docs/theory.md §15.3), computed once per robot and task and shared by every gain set checked there."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from ...errors import InputError
from ...gains import GainSet
from ...model import ArmModel
from ...robot import Robot
from ...task import Task


def _readonly(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class ConfigurationSet:
    """The sampled configurations of one certificate: the domain's first, then the path's.

    Attributes:
        domain: Configurations drawn from D_q [rad], (D, n).
        path: Configurations along the task's kinematic RMRC path [rad], (P, n).
        path_velocity: The desired task velocity at the path configurations [SI per s], (P, m).
        seed: Seed of the domain sampling.
    """

    domain: np.ndarray
    path: np.ndarray
    path_velocity: np.ndarray
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("domain", "path", "path_velocity"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))

    @cached_property
    def all(self) -> np.ndarray:
        """Every configuration, the domain's first [rad], (D + P, n)."""
        return _readonly(np.vstack([self.domain, self.path]))

    @property
    def count(self) -> int:
        return len(self.domain) + len(self.path)

    @property
    def path_indices(self) -> range:
        """The indices of the path configurations in :attr:`all`."""
        return range(len(self.domain), self.count)

    def from_path(self, index: int) -> bool:
        return index >= len(self.domain)

    def describe(self) -> dict[str, Any]:
        return {"domain": len(self.domain), "task": len(self.path), "seed": self.seed}


def domain_configurations(robot: Robot, domain: Any, count: int, seed: int, arm: ArmModel | None = None) -> np.ndarray:
    """``count`` configurations drawn uniformly from the box of D_q and kept where σmin(J) ≥ s_min and
    |cos β| ≥ c_min (the bounds file's domain) [rad], (count, n)."""
    if count == 0:
        return np.zeros((0, robot.n_joints))
    from ...bounds import evaluate

    arm = arm or ArmModel(robot)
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
    robot: Robot, gains: GainSet, task: Task, count: int, arm: ArmModel | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``count`` configurations along the task's kinematic RMRC path (q̇ = v_d of Eq. (13) integrated from
    q0 at the RMRC period) [rad] and the desired task velocity there, ((count, n), (count, m))."""
    from ...runtime import TwoLoopController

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


def configuration_set(
    robot: Robot, gains: GainSet, task: Task, domain: Any, configurations: int, task_configurations: int, seed: int,
    arm: ArmModel | None = None,
) -> ConfigurationSet:  # fmt: skip
    """The domain samples and the path configurations of a certificate (the path integrated with ``gains``' K, λ
    and RMRC period; a synthesis passes one set of reference gains, so that every candidate is checked at the
    same configurations)."""
    arm = arm or ArmModel(robot)
    sampled = domain_configurations(robot, domain, configurations, seed, arm)
    path, velocity = task_path_configurations(robot, gains, task, task_configurations, arm)
    return ConfigurationSet(sampled, path, velocity, seed)
