"""The choices of the frozen-configuration certificate (``pa10-tune verify``), docs/theory.md §15."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

from ...emulator import DriveSettings
from ...errors import InputError
from ..per_axis import MarginRequirement

if TYPE_CHECKING:
    from ...robot import Robot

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
        margins: Required loop-at-a-time gain margin (both ways) and phase margin [deg] at every breaking point,
            at every sampled configuration.
        disk_margin: Required disk margin α (all channels of a breaking point perturbed together, docs/theory.md
            §15.3); None: reported, not required.
        rho_max: Required largest spectral radius per RMRC period (default: below 1, stability only).
        integration: Plant per drive tick: ``exact`` (matrix exponential) or ``semi-implicit-euler`` (the
            simulator's integrator).
        friction: Include the robot file's viscous friction in the plant.
        drive_settings: The drives' tick, PI and lag, n gains per PI term for an n-axis arm (default: the arm's own,
            :meth:`drives_for`).
        lyapunov: Search the common quadratic Lyapunov function (without it nothing can be certified).
        lyapunov_configurations: Path configurations the semidefinite program starts with (evenly spaced; the
            worst violators of its solution are added, and every solution is checked at every path configuration).
        lyapunov_rounds, lyapunov_steps: Cutting-plane rounds and bisection steps on ρ of that program.
        predict: Compute the predicted peak error along the task.
    """

    case: Case = "B"
    configurations: int = 500
    task_configurations: int = 100
    seed: int = 0
    margins: MarginRequirement = field(default_factory=MarginRequirement)
    disk_margin: float | None = None
    rho_max: float | None = None
    integration: Integration = "exact"
    friction: bool = True
    drive_settings: DriveSettings | None = None
    lyapunov: bool = True
    lyapunov_configurations: int = 2
    lyapunov_rounds: int = 3
    lyapunov_steps: int = 0
    predict: bool = True

    def __post_init__(self) -> None:
        if self.case not in ("A", "B"):
            raise InputError("case", self.case, "A (torque mode) or B (velocity mode)")
        for name in ("configurations", "task_configurations", "lyapunov_configurations", "lyapunov_rounds",
                     "lyapunov_steps"):  # fmt: skip
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise InputError(name, value, "a whole number >= 0")
        if self.configurations + self.task_configurations < 1:
            raise InputError("configurations", self.configurations, "at least one configuration in all")
        if self.rho_max is not None and not (0 < self.rho_max <= 1):
            raise InputError("rho_max", self.rho_max, "a spectral radius in (0, 1]")
        if self.disk_margin is not None and not (
            isinstance(self.disk_margin, int | float) and 0 < self.disk_margin < 2
        ):
            raise InputError("disk_margin", self.disk_margin, "a disk margin α in (0, 2)")
        if self.integration not in ("exact", "semi-implicit-euler"):
            raise InputError("integration", self.integration, "exact or semi-implicit-euler")

    def drives_for(self, robot: Robot) -> DriveSettings:
        """The drive settings the plants of ``robot`` use: :attr:`drive_settings`, else the arm's own
        (``pa10_tuning.drive_model.arm_drives(robot).settings``), else, for a 7-axis arm only, the emulator's
        defaults (the PA10's drives).

        In velocity mode (case B) the drives' PI is in the loop: it must have one gain per joint. In torque mode only
        the tick and the current-loop lag enter, and the gains are not read.

        Raises:
            InputError: in case B, settings whose gains are not one per joint.
            RobotModelError: the arm's sidecar drives block is invalid (no settings given).
        """
        n = robot.n_joints
        settings = self.drive_settings if self.drive_settings is not None else default_drives(robot)
        gains = len(settings.velocity_kp_Nm_s_per_rad)
        if self.case == "B" and (gains != n or len(settings.velocity_ki_Nm_per_rad) != n):
            raise InputError("drive_settings.velocity_kp_Nm_s_per_rad", list(settings.velocity_kp_Nm_s_per_rad),
                             f"{n} gains, one per joint of {robot.name}")  # fmt: skip
        return settings


def default_drives(robot: Robot) -> DriveSettings:
    """The drive settings of ``robot`` when none are given: its robot file's (docs/drives.md,
    :func:`pa10_tuning.drive_model.arm_drives`; the PA10's are the emulator's defaults)."""
    from ...drive_model import arm_drives

    return arm_drives(robot).settings
