"""The controller model's terms of the torque-mode inner loop, linearised at frozen configurations
(docs/theory.md A3).

At a configuration q* with the arm at rest the equilibrium has ṽ = 0 and τ* = g(q*). With G = ∂g/∂q (the
plant), Ŝ = ∂ĝ/∂q (the controller's nominal model) and the gravity residual r = g(q*) − ĝ(q*), the first-order
part of each law of :mod:`pa10_tuning.architecture` is

* ``pi`` (A0): ``δτ = K_p δṽ + K_i δξ``; the plant's stiffness G stays in the loop, the integral carries r = g;
* ``pi+gravity`` (A1): ``δτ = Ŝ δq + K_p δṽ + K_i δξ``; the loop sees G − Ŝ;
* ``scheduled`` (A2): ``δτ = Ŝ δq + D̂(q*) (ω δṽ + ωα δξ) + diag(∂D̂_jj/∂q δq) ωα ξ*`` with
  ``D̂(q*) ωα ξ* = r``: the last term is ``diag(r_j / D̂_jj) ∂d̂/∂q δq`` (d̂ = diag(M̂)), zero on the nominal arm.

So every law is ``δτ = P δq + K_p' δṽ + K_i' δξ`` with the position feedback P = Ŝ (+ the schedule's term) and
effective gains K_p' = K_p, K_i' = K_i or, scheduled, D̂(q*) ω and D̂(q*) ωα; the loop's own stiffness is G − P.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ...architecture import scheduled, uses_model
from ...model import ArmModel
from ...robot import Robot


def controller_model_id(robot: Robot) -> str:
    """What identifies a controller model [text]: the robot files' hash and a digest of the inertial parameters
    Pinocchio holds (a perturbed arm keeps its files' hash, :meth:`~pa10_tuning.uncertainty.Perturbation.apply`,
    so the hash alone would not tell it from the nominal arm)."""
    digest = hashlib.sha256()
    model = robot.model
    for joint in range(1, model.njoints):
        inertia = model.inertias[joint]
        digest.update(np.array([inertia.mass, *inertia.lever, *np.ravel(inertia.inertia)], dtype=float).tobytes())
    digest.update(np.asarray(model.armature, dtype=float).tobytes())
    digest.update(np.asarray(model.gravity.linear, dtype=float).tobytes())
    return f"{robot.model_hash}+inertia:{digest.hexdigest()[:16]}"


@dataclass(frozen=True, eq=False)
class ModelTerms:
    """The controller model's terms at a stack of K configurations (module docstring); SI, arrays read-only.

    Attributes:
        model_gravity: ĝ(q*) [N m], (K, n) (zeros for ``pi``).
        gravity_residual: r = g(q*) − ĝ(q*) [N m], (K, n): what the PI's integral carries at rest (all of g for
            ``pi``).
        model_stiffness: Ŝ = ∂ĝ/∂q [N m/rad], (K, n, n) (zeros for ``pi``).
        inertia_schedule: D̂(q*) = diag(M̂(q*)) [kg m²], (K, n), for ``scheduled``; None otherwise.
        inertia_schedule_slope: ∂d̂_j/∂q_k [kg m²/rad], (K, n, n), for ``scheduled``; None otherwise.
        position_feedback: P [N m/rad], (K, n, n): what the law adds to the torque per δq (Ŝ, plus
            ``diag(r/d̂) ∂d̂/∂q`` when scheduled).
    """

    model_gravity: np.ndarray
    gravity_residual: np.ndarray
    model_stiffness: np.ndarray
    inertia_schedule: np.ndarray | None
    inertia_schedule_slope: np.ndarray | None
    position_feedback: np.ndarray


def inertia_diagonal_slope(arm: ArmModel, q: np.ndarray) -> np.ndarray:
    """∂M_jj/∂q_k [kg m²/rad], (n, n) at ``q`` [rad]: from Pinocchio's RNEA derivatives at rest with q̈ = e_j,
    ``∂(M e_j + g)/∂q``, less the gravity derivatives (the rotor inertia is constant and drops out)."""
    n = q.size
    zero = np.zeros(n)
    gravity = np.asarray(pin.computeGeneralizedGravityDerivatives(arm.model, arm.data, q)).copy()
    slope = np.zeros((n, n))
    for j in range(n):
        acceleration = np.zeros(n)
        acceleration[j] = 1.0
        d_tau_dq, _, _ = pin.computeRNEADerivatives(arm.model, arm.data, q, zero, acceleration)
        slope[j] = (np.asarray(d_tau_dq) - gravity)[j]
    return slope


def model_terms(architecture: str, plant: ArmModel, model: ArmModel, configurations: np.ndarray) -> ModelTerms:
    """The terms of ``architecture``'s law at ``configurations`` [rad] (K, n), the plant ``plant`` controlled with
    the nominal model ``model`` (module docstring)."""
    configurations = np.atleast_2d(np.asarray(configurations, dtype=float))
    count, n = configurations.shape
    gravity = np.array([plant.gravity(q) for q in configurations]).reshape(count, n)
    if not uses_model(architecture):
        zeros = np.zeros((count, n, n))
        return ModelTerms(_ro(np.zeros((count, n))), _ro(gravity), _ro(zeros), None, None, _ro(zeros.copy()))
    model_gravity = np.array([model.gravity(q) for q in configurations]).reshape(count, n)
    stiffness = np.array(
        [np.asarray(pin.computeGeneralizedGravityDerivatives(model.model, model.data, q)).copy()
         for q in configurations]
    ).reshape(count, n, n)  # fmt: skip
    residual = gravity - model_gravity
    feedback = stiffness.copy()
    schedule = slope = None
    if scheduled(architecture):
        schedule = np.array([np.diag(model.mass_matrix(q)) for q in configurations]).reshape(count, n)
        slope = np.array([inertia_diagonal_slope(model, q) for q in configurations]).reshape(count, n, n)
        feedback += (residual / schedule)[:, :, None] * slope  # diag(r/d̂) ∂d̂/∂q, docs/theory.md A3
    return ModelTerms(
        _ro(model_gravity), _ro(residual), _ro(stiffness), None if schedule is None else _ro(schedule),
        None if slope is None else _ro(slope), _ro(feedback),
    )  # fmt: skip


def _ro(array: np.ndarray) -> np.ndarray:
    array = np.ascontiguousarray(array)
    array.setflags(write=False)
    return array
