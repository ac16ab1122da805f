"""Proposition 1's bounds on ‖z‖ read in the task's terms: the errors they allow, against the workspace.

The state is z = [x̃ᵀ ξᵀ ṽᵀ]ᵀ (docs/theory.md §2), so a bound ‖z‖ <= r allows a position error
‖p̃‖ <= r [m], an orientation error ‖φ̃‖ <= r [rad] and a joint-velocity error ‖ṽ‖ <= r [rad/s] at once
(SI mixed in one norm, docs/theory.md W9). A certificate whose bound allows more than any error the arm
can physically have is true but says nothing: it is reported as **vacuous**.

Criterion (docs/theory.md §5.3): the ultimate bound κη̄ is vacuous when the position error it allows is
at least the diameter of the workspace, 2 R, with R the reach of the arm (an upper bound on the distance
from the first joint's origin to the tip: every reachable tip position lies in a ball of radius R, so no
two are further than 2 R apart); for tasks without position coordinates, when the orientation error it
allows is at least π rad. The uniform bound σ is judged by the same rule and reported alongside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...robot import Robot

POSITION_COORDINATES = ("x", "y", "z")
ORIENTATION_COORDINATES = ("alpha", "beta", "gamma")


def workspace_reach(robot: Robot) -> float:
    """R [m]: the sum of the distances between successive joint origins on the tip's chain after the first
    joint, plus the tip frame's offset; an upper bound on ‖tip - first joint's origin‖ over every q."""
    model = robot.model
    frame = model.frames[robot.tip_frame_id]
    chain = [int(j) for j in model.supports[frame.parentJoint]][1:]  # joint 0 is the universe
    offsets = [float(np.linalg.norm(model.jointPlacements[j].translation)) for j in chain[1:]]
    return float(sum(offsets) + np.linalg.norm(frame.placement.translation))


@dataclass(frozen=True)
class TaskTerms:
    """The uniform bound σ and the ultimate bound κη̄ as errors of the task (docs/theory.md §5.3, W9).

    Attributes:
        sigma: σ of Eq. (52): ‖p̃(t)‖ <= σ [m] and ‖φ̃(t)‖ <= σ [rad] for all t.
        ultimate_bound: κη̄ of Eq. (53): the same after the reaching time T.
        reaching_time_s: T of (D7) [s]; 0 when the initial-error bound r0 is already inside κη̄'.
        reach_m: R [m] (:func:`workspace_reach`); None when the robot is not known.
        has_position, has_orientation: Whether the task has position / orientation coordinates.
    """

    sigma: float
    ultimate_bound: float
    reaching_time_s: float
    reach_m: float | None
    has_position: bool
    has_orientation: bool

    @classmethod
    def of(
        cls,
        sigma: float,
        ultimate_bound: float,
        reaching_time_s: float,
        robot: Robot | None,
        coordinates: tuple[str, ...],
    ) -> TaskTerms:
        """The two bounds of a certificate [SI], its reaching time [s], the arm (None: reach unknown) and the
        task's coordinates (``x``, ``y``, ``z``, ``alpha``, ``beta``, ``gamma``)."""
        return cls(
            float(sigma),
            float(ultimate_bound),
            float(reaching_time_s),
            None if robot is None else workspace_reach(robot),
            any(c in POSITION_COORDINATES for c in coordinates),
            any(c in ORIENTATION_COORDINATES for c in coordinates),
        )

    @property
    def workspace_diameter_m(self) -> float | None:
        """2 R [m]: no two reachable tip positions are further apart."""
        return None if self.reach_m is None else 2.0 * self.reach_m

    def allows_everything(self, bound: float) -> bool | None:
        """Whether ‖z‖ <= bound excludes no physically possible error (the module's criterion); None when
        it cannot be judged (position task, robot unknown)."""
        if self.has_position:
            diameter = self.workspace_diameter_m
            return None if diameter is None else bound >= diameter
        return bound >= math.pi if self.has_orientation else None

    @property
    def vacuous(self) -> bool:
        """The ultimate bound κη̄ allows every possible error: the certificate holds but says nothing."""
        return bool(self.allows_everything(self.ultimate_bound))

    @property
    def sigma_vacuous(self) -> bool:
        """The uniform bound σ allows every possible error (transients are not bounded in any useful way)."""
        return bool(self.allows_everything(self.sigma))

    def allowed_text(self, bound: float) -> str:
        parts = []
        if self.has_position:
            parts.append(f"position errors up to {bound:.3g} m")
        if self.has_orientation:
            parts.append(f"orientation errors up to {bound:.3g} rad ({math.degrees(bound):.3g}°)")
        return " and ".join(parts) or f"errors up to {bound:.3g}"

    def workspace_text(self) -> str:
        if self.has_position:
            if self.reach_m is None:
                return "the workspace size is not known (no robot model)"
            diameter = 2.0 * self.reach_m
            return f"a workspace about {diameter:.3g} m across (twice the arm's reach of {self.reach_m:.3g} m)"
        return "orientations that differ by at most π rad"

    def describe(self) -> str:
        """One sentence: what the two bounds allow, against the workspace."""
        after = "from the start (T = 0: the initial errors already lie inside it)" if self.reaching_time_s <= 0 else (
            f"after T <= {self.reaching_time_s:.3g} s"
        )  # fmt: skip
        text = (
            f"the ultimate bound κη̄ = {self.ultimate_bound:.3g} allows {self.allowed_text(self.ultimate_bound)} "
            f"{after}, and the uniform bound σ = {self.sigma:.3g} allows {self.allowed_text(self.sigma)} at any "
            f"time, against {self.workspace_text()}"
        )
        return text

    def to_json(self) -> dict[str, Any]:
        return {
            "statement": "‖z‖ <= r allows ‖p̃‖ <= r [m] and ‖φ̃‖ <= r [rad] (docs/theory.md §5.3, W9)",
            "criterion": (
                "vacuous when the allowed position error is at least the workspace diameter 2 R (R: the arm's reach "
                "from its first joint), or, without position coordinates, the allowed orientation error at least π rad"
            ),
            "position_error_allowed_m": {"uniform": self.sigma, "ultimate": self.ultimate_bound}
            if self.has_position
            else None,
            "orientation_error_allowed_rad": {"uniform": self.sigma, "ultimate": self.ultimate_bound}
            if self.has_orientation
            else None,
            "reaching_time_s": self.reaching_time_s,
            "reach_m": self.reach_m,
            "workspace_diameter_m": self.workspace_diameter_m,
            "vacuous": self.vacuous,
            "sigma_vacuous": self.sigma_vacuous,
            "judged": self.allows_everything(self.ultimate_bound) is not None,
        }
