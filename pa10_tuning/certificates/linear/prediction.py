"""The predicted peak error over the task from the frozen loops (docs/theory.md §15.4).

In coordinates that follow the reference the frozen loop is driven by the torque that following it needs and,
in velocity mode, by the held command's lag behind it. The bound after the first :data:`SETTLING_S` is the
frozen loop's start transient at q0 (the arm at rest with its integrators and torques at zero while gravity
needs g(q0)) plus the ℓ1 norms of its responses to the reference acceleration (|ẍ_d| ≤ B_a) and to the gravity
torque's rate along the path, times those bounds, the worst over the path configurations it is computed at.

With the controller model's terms (docs/theory.md A3) the torque the loop itself must supply along the path is
what the law's position feedback P does not: its rate is ``(G − P) J† ẋ_d`` (:attr:`~.plant.FrozenPlant.loop_stiffness`:
G for ``pi``, G − Ŝ for ``pi+gravity``), and at the start the PI's integral is short of the gravity residual
g − ĝ only (all of g for ``pi``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ...gains import GainSet
from ...robot import Robot
from ...task import Task
from .loop import FrozenLoop

#: The start transient excluded from the predicted peak, as from the simulated one it is compared with [s].
SETTLING_S = 0.5
#: Path configurations the tracking bound is computed at (evenly spaced over the path).
PREDICTION_CONFIGURATIONS = 20


def start_state(loop: FrozenLoop, robot: Robot, gains: GainSet) -> np.ndarray:
    """The state at the start of a run, as a deviation from the gravity-balanced equilibrium at ``loop.q``: the
    arm at rest on the start pose with its integrators (the drives' in velocity mode, the controller's ξ in
    torque mode) and its torques at zero while gravity needs g(q0) (the plant's, ``loop.plant``: ``robot`` is
    the arm it was built for). In torque mode the equilibrium's integral carries the gravity residual
    r = g − ĝ (all of g for ``pi``): K_i' ξ* = r with the effective K_i' (D̂(q0) ω α when scheduled),
    docs/theory.md A3."""
    plant = loop.plant
    gravity = plant.model_gravity + plant.gravity_residual  # g(q0) of the plant, whatever the architecture
    state = np.zeros(loop.A.shape[0])
    state[loop.blocks["torque"]] = -gravity
    if "integrator" in loop.blocks:  # velocity mode: the drives' PI output holds gravity through its integrator
        state[loop.blocks["integrator"]] = -gravity
    else:  # torque mode: the held command (zero before the first frame) and the PI integral ξ
        _, Ki = plant.effective_gains(gains)
        state[loop.blocks["command"]] = -gravity
        state[loop.blocks["xi"]] = -plant.gravity_residual / np.where(Ki > 0, Ki, np.inf)
    return state


def start_transient_peak(loop: FrozenLoop, state: np.ndarray, rows: Sequence[int], horizon: int = 3000) -> float:
    """The largest |C_rows A^k z0| for k T ≥ :data:`SETTLING_S` (the start transient after the settling time)."""
    if not rows:
        return math.nan
    C = loop.task_error[list(rows)]
    first = math.ceil(SETTLING_S / loop.period_s - 1e-9)
    z = np.linalg.matrix_power(loop.A, first) @ state
    peak = 0.0
    for _ in range(horizon):
        peak = max(peak, float(np.linalg.norm(C @ z)))
        z = loop.A @ z
    return peak


def peak_error_bounds(
    loops: Sequence[FrozenLoop], acceleration_bound: float, torque_rate_bound: float, position_rows: Sequence[int],
    angle_rows: Sequence[int], horizon: int = 3000,
) -> np.ndarray:  # fmt: skip
    """Peak |p̃| [m] and |φ̃| [rad] each frozen loop allows, (K, 2) (nan where the task has no such rows): the ℓ1
    norms of its responses to the reference acceleration (|ẍ_d| ≤ B_a) and to the gravity torque's rate
    (≤ ``torque_rate_bound`` [N m/s]).

    The torque-rate response is the step response of a torque disturbance (the rate integrates to it); sums run
    over ``horizon`` periods, with a modal bound of the tail; each term's norm is the Frobenius norm, an upper
    bound of the induced 2-norm. The loops are stepped together, fifty periods at a time.
    """
    A = np.array([loop.A for loop in loops])
    C = np.array([loop.task_error for loop in loops])
    period = loops[0].period_s
    groups = [list(position_rows), list(angle_rows)]
    totals = np.zeros((len(loops), 2))
    block = 50
    jump = np.linalg.matrix_power(A, block)
    for name, scale in (("acceleration", acceleration_bound), ("torque", torque_rate_bound * period)):
        inputs = np.array([loop.disturbance[name] for loop in loops])
        columns = inputs.shape[2]
        states = [inputs]
        for _ in range(block - 1):
            states.append(A @ states[-1])
        X = np.concatenate(states, axis=2)  # (K, N, block·k): A^i B for i < block
        pieces = []
        for _ in range(math.ceil(horizon / block)):
            pieces.append((C @ X).reshape(len(loops), C.shape[1], block, columns))
            X = jump @ X
        response = np.concatenate(pieces, axis=2)[:, :, :horizon]  # (K, m, horizon, k): C A^i B
        if name == "torque":
            response = np.cumsum(response, axis=2)  # the step response of the held torque
        sums = np.zeros((len(loops), 2))
        for g, rows in enumerate(groups):
            if rows:
                sums[:, g] = np.sqrt(np.sum(response[:, rows] ** 2, axis=(1, 3))).sum(axis=1)
        for k, loop in enumerate(loops):
            for g, rows in enumerate(groups):
                if rows:
                    sums[k, g] += _tail(loop.A, C[k][rows], inputs[k], horizon, step=(name == "torque"))
        totals += scale * sums
    for g, rows in enumerate(groups):
        if not rows:
            totals[:, g] = math.nan
    return totals


def _tail(A: np.ndarray, C: np.ndarray, B: np.ndarray, horizon: int, step: bool) -> float:
    """A bound on the ℓ1 tail beyond ``horizon`` from the modal form (triangle inequality)."""
    values, vectors = np.linalg.eig(A)
    try:
        left = C @ vectors
        right = np.linalg.solve(vectors, B)
    except np.linalg.LinAlgError:
        return math.inf
    radius = np.abs(values)
    if np.any(radius >= 1.0):
        return math.inf
    size = np.linalg.norm(left, axis=0) * np.linalg.norm(right, axis=1)  # ‖u vᵀ‖₂ = ‖u‖ ‖v‖ (rank one)
    tail = radius**horizon / (1.0 - radius)
    return float(np.sum(size * (tail / (1.0 - radius) if step else tail)))


def _model_terms_note(loop: FrozenLoop) -> str:
    """The method's clause for a law with model terms (module docstring); empty for ``pi``."""
    architecture = loop.plant.architecture
    if architecture == "pi":
        return ""
    return (f"; the {architecture} law's model terms in the loop: the rate is that of the torque the loop supplies "
            "beyond them, (G − P) J† ẋ_d, and the integral starts short of the residual g − ĝ only")  # fmt: skip


def predict(
    robot: Robot, gains: GainSet, task: Task, loops: Sequence[FrozenLoop], path_velocity: np.ndarray
) -> dict[str, Any]:
    """The predicted peak errors after the first :data:`SETTLING_S` of the task (module docstring); ``loops`` are
    the path configurations' loops, the first at q0, ``path_velocity`` the desired task velocity there."""
    coordinates = robot.task_coordinates
    position = [i for i, c in enumerate(coordinates) if c in ("x", "y", "z")]
    angles = [i for i, c in enumerate(coordinates) if c in ("alpha", "beta", "gamma")]
    # the rate of the torque the loop must supply: (G − P) J† ẋ_d, the stiffness the loop sees (module docstring)
    rates = [float(np.linalg.norm(loop.plant.loop_stiffness @ loop.plant.pseudo_inverse @ xdot))
             for loop, xdot in zip(loops, path_velocity, strict=True)]  # fmt: skip
    rate_bound = max(rates) if rates else 0.0
    picks = sorted(set(np.linspace(0, len(loops) - 1, min(PREDICTION_CONFIGURATIONS, len(loops))).round().astype(int)))
    peaks = peak_error_bounds([loops[i] for i in picks], task.acceleration_bound, rate_bound, position, angles)
    start = start_state(loops[0], robot, gains)
    start_p = start_transient_peak(loops[0], start, position)
    start_phi = start_transient_peak(loops[0], start, angles)
    tracking_p, tracking_phi = (
        (float(np.max(peaks[:, 0])), float(np.max(peaks[:, 1]))) if len(picks) else (math.nan,) * 2
    )
    return {
        "position_m": start_p + tracking_p if position else None,
        "orientation_rad": start_phi + tracking_phi if angles else None,
        "after_s": SETTLING_S,
        "start_transient": {"position_m": start_p, "orientation_rad": start_phi},
        "tracking": {"position_m": tracking_p, "orientation_rad": tracking_phi},
        "acceleration_bound": task.acceleration_bound,
        "gravity_torque_rate_bound_Nm_per_s": rate_bound,
        "configurations": len(picks),
        "method": (
            f"after the first {SETTLING_S:g} s: the frozen loop's start transient at q0 (integrators at zero against "
            "gravity) plus the ℓ1 norms of its responses to the reference acceleration and the gravity torque's rate "
            f"times their bounds along the task (the rate's bound over all {len(loops)} path configurations), the "
            f"worst over {len(picks)} path configurations evenly spaced from q0" + _model_terms_note(loops[0])
        ),
    }
