"""Inner-loop architectures of torque mode: the chapter's PI, and the two an engineer adds with a model.

The gain file's ``inner_loop.architecture`` (docs/theory.md §16) names the law the controller runs every frame
from the joint-velocity error ṽ = v_d - q̇ and its integral ξ (ξ̇ = ṽ, Eq. (15)):

* ``pi``, the chapter's (Eq. (14), docs/theory.md A0): ``τ = K_p ṽ + K_i ξ``; the integral carries gravity.
* ``pi+gravity`` (A1): ``τ = ĝ(q) + K_p ṽ + K_i ξ``; ĝ is gravity of the controller's nominal model, through
  Pinocchio, so the integral carries only what the model gets wrong (g - ĝ, A3).
* ``scheduled`` (A2): ``τ = ĝ(q) + diag(M̂(q)) (ω ṽ + ω α ξ)``; the PI's gains scale with the joint's own
  nominal inertia, so each joint's bandwidth ω [rad/s] and integral ratio α [1/s] hold over D_q instead of varying
  with the 8.5x inertia range of the PA10's joint 1. The gain file holds ``Kp_per_s`` = ω and ``Ki_per_s2`` = ω α
  (gains per unit inertia) in place of ``Kp_Nm_s_per_rad`` and ``Ki_Nm_per_rad``.

The nominal model is the controller's knowledge: on a perturbed arm (a campaign's draw, the ×1.2 arm with a
payload) it is still the nominal arm's, and the plant's gravity is cancelled only as far as the two agree.
Velocity mode (case B) closes the inner loop in the drives, whose PI has no model: the architectures apply to
torque mode only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:  # the schema's names load without Pinocchio (the command line's help)
    from .gains import GainSet
    from .robot import Robot

Architecture = Literal["pi", "pi+gravity", "scheduled"]
#: The architectures in the order the report lists them: the chapter's first.
ARCHITECTURES: tuple[Architecture, ...] = ("pi", "pi+gravity", "scheduled")
DEFAULT_ARCHITECTURE: Architecture = "pi"
#: What each law is, in one line (for files, reports and refusals).
DESCRIPTIONS: dict[str, str] = {
    "pi": "the chapter's PI, tau = Kp v~ + Ki xi (Eq. (14))",
    "pi+gravity": "PI plus the nominal model's gravity, tau = g^(q) + Kp v~ + Ki xi",
    "scheduled": "gravity plus a PI scheduled on the nominal joint inertia, tau = g^(q) + diag(M^(q)) (w v~ + w a xi)",
}
#: The file keys of the inner-loop gains per architecture: (K_p's, K_i's) and their units.
GAIN_KEYS: dict[str, tuple[tuple[str, str], tuple[str, str]]] = {
    "pi": (("Kp_Nm_s_per_rad", "N m s/rad"), ("Ki_Nm_per_rad", "N m/rad")),
    "pi+gravity": (("Kp_Nm_s_per_rad", "N m s/rad"), ("Ki_Nm_per_rad", "N m/rad")),
    "scheduled": (("Kp_per_s", "1/s"), ("Ki_per_s2", "1/s^2")),
}


def check_architecture(value: object) -> Architecture:
    """``value`` as an :data:`Architecture`; raise :class:`ValueError` naming the valid ones otherwise."""
    if value not in ARCHITECTURES:
        raise ValueError(f"{value!r} is not one of {', '.join(ARCHITECTURES)}")
    return value  # type: ignore[return-value]


def loop_architecture(case: str, gains: GainSet) -> str:
    """The inner-loop architecture a gain set runs in ``case``: its own in torque mode (A), ``pi`` in velocity mode
    (B: the drives' PI, which has no model)."""
    return gains.architecture if case == "A" else "pi"


def uses_model(architecture: str) -> bool:
    """True when the law evaluates the controller's nominal model (gravity, and inertia when scheduled)."""
    return architecture != "pi"


def scheduled(architecture: str) -> bool:
    """True when the PI's gains are per unit of the nominal joint inertia diag(M̂(q))."""
    return architecture == "scheduled"


class ControllerModel:
    """The controller's nominal model: ĝ(q) and diag(M̂(q)) through Pinocchio (docs/theory.md A1, A2).

    Holds one Pinocchio ``Data`` (:class:`~pa10_tuning.model.ArmModel`): one per controller, not shared
    between threads.

    Args:
        robot: The nominal arm the controller believes in (not the perturbed plant).
    """

    def __init__(self, robot: Robot) -> None:
        from .model import ArmModel

        self.robot = robot
        self.arm = ArmModel(robot)

    @property
    def model_hash(self) -> str:
        """The nominal model's hash (as in the bounds and gain files)."""
        return self.robot.model_hash

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """ĝ(q) [N m], (n,): the nominal model's gravity torque."""
        return self.arm.gravity(q)

    def inertia_diagonal(self, q: np.ndarray) -> np.ndarray:
        """diag(M̂(q)) [kg m²], (n,): each joint's nominal inertia, rotor inertia included."""
        return np.diag(self.arm.mass_matrix(q)).copy()


def inner_torque(
    architecture: str,
    model: ControllerModel | None,
    q: np.ndarray,
    v_error: np.ndarray,
    xi: np.ndarray,
    Kp: np.ndarray,
    Ki: np.ndarray,
) -> np.ndarray:
    """The torque command τ [N m], (n,), of one frame of the inner loop (docs/theory.md A0-A2, Eq. (14)).

    Args:
        architecture: One of :data:`ARCHITECTURES`.
        model: The controller's nominal model; needed unless ``architecture`` is ``pi``.
        q: Measured joint angles [rad], (n,), where ĝ and diag(M̂) are evaluated.
        v_error: ṽ = v_d - q̇ [rad/s], (n,).
        xi: ξ, the integral of ṽ [rad], (n,).
        Kp, Ki: The file's inner gains, (n,): [N m s/rad] and [N m/rad], or for ``scheduled`` ω [1/s] and
            ω α [1/s²] per unit inertia.
    """
    pi = Kp * v_error + Ki * xi
    if architecture == "pi":
        return pi
    if model is None:
        raise ValueError(f"the {architecture} inner loop needs the controller's nominal model")
    if architecture == "scheduled":
        return model.gravity(q) + model.inertia_diagonal(q) * pi
    return model.gravity(q) + pi
