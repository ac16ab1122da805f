"""One quadratic Lyapunov function over the task path's frozen loops, cheapest route first (docs/theory.md §15.3).

Wanted: P ≻ 0 with ``A_iᵀ P A_i ⪯ ρ² P`` for every path configuration i, ρ < 1. A given P is **checked** at every
configuration through ``ρ_i(P) = σ̄(Lᵀ A_i L⁻ᵀ)`` (P = L Lᵀ), milliseconds for a hundred configurations. The routes,
in order:

1. the P's the caller already has (the nominal arm's, an earlier round's);
2. the solution of the discrete Lyapunov equation at the path configuration with the largest spectral radius;
3. the semidefinite program (cvxpy + Clarabel), only when the caller allows it (every other check of every arm
   passed): a feasibility problem on a few configurations (cutting planes add the worst violators of its
   solution), each solution checked at every configuration.

The states are scaled by a diagonal similarity (balancing the matrices' mean), which changes neither the radii
nor the existence of P. The program has no objective: the interior-point solver then returns a P inside the
feasible set rather than on its boundary, and such a P keeps decreasing at the configurations it did not see.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

#: The routes, as the certificate names them.
GIVEN, EQUATION, PROGRAM = (
    "a Lyapunov function found before",
    "the discrete Lyapunov equation",
    "the semidefinite program",
)

#: Clarabel's linear solver of the interior-point steps: faer's supernodal LDLᵀ. The program's KKT matrix couples
#: every entry of P with every LMI (dense blocks of 630 × 630 for a 35-state loop), which the default QDLDL
#: factorises as a sparse matrix; faer's supernodes take it as the dense blocks it has. Measured on the PA10's
#: Case B programs (bench/bench_verify.py): 3.0–3.3 s per arm instead of 4.3–4.5 s, the same verdicts.
KKT_SOLVER = "faer"


@dataclass(frozen=True, eq=False)
class LyapunovResult:
    """The outcome of the search.

    Attributes:
        found: One P decreases at every configuration checked, with ρ < 1.
        rho: The largest ρ_i(P) over them (inf when none was found).
        route: Which route gave it (:data:`GIVEN`, :data:`EQUATION`, :data:`PROGRAM`), or "" when none did.
        P: The Lyapunov matrix in the loop's own coordinates, (N, N), or None.
        checked: How many configurations the decrease was checked at.
        program_configurations: The configurations (indices in the checked set) in the final program, empty
            when no program was solved; tried: the routes tried, in order.
        searched: False when the search was not run (``note`` says why).
    """

    found: bool
    rho: float
    route: str
    P: np.ndarray | None
    checked: int
    program_configurations: tuple[int, ...] = ()
    tried: tuple[str, ...] = ()
    searched: bool = True
    note: str = ""

    def to_json(self, over: str) -> dict[str, Any]:
        return {
            "found": self.found, "rho": self.rho if self.found else None, "route": self.route or None,
            "over": over, "configurations_checked": self.checked,
            "configurations_in_program": list(self.program_configurations), "routes_tried": list(self.tried),
            "searched": self.searched, "note": self.note,
        }  # fmt: skip


@dataclass
class LyapunovHints:
    """Lyapunov matrices found before (most recent first), tried before any program: shared by the arms of one
    verification and the rounds of a synthesis. Keeps at most ``limit``."""

    matrices: list[np.ndarray] = field(default_factory=list)
    limit: int = 4

    def add(self, P: np.ndarray | None) -> None:
        if P is None:
            return
        self.matrices = [P] + [M for M in self.matrices if M.shape != P.shape or not np.array_equal(M, P)]
        del self.matrices[self.limit :]


def lyapunov_rates(matrices: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``ρ_i(P)``, the smallest ρ with ``A_iᵀ P A_i ⪯ ρ² P``, for a stack (K, N, N): σ̄(Lᵀ A_i L⁻ᵀ) with P = L Lᵀ
    (inf for all when P is not positive definite)."""
    try:
        L = np.linalg.cholesky(0.5 * (P + P.T))
    except np.linalg.LinAlgError:
        return np.full(len(matrices), math.inf)
    right = scipy.linalg.solve_triangular(L, np.eye(L.shape[0]), lower=True).T  # L⁻ᵀ
    return np.linalg.norm(L.T @ matrices @ right, ord=2, axis=(1, 2))  # type: ignore[no-any-return]


def _balance(matrices: np.ndarray) -> np.ndarray:
    """The diagonal scaling d of the states that balances the matrices' mean (A → D⁻¹ A D, D = diag(d))."""
    _, (scaling, _) = scipy.linalg.matrix_balance(np.mean(np.abs(matrices), axis=0), permute=False, separate=True)
    return np.asarray(scaling, dtype=float)


def equation_candidate(matrices: np.ndarray) -> np.ndarray | None:
    """The solution of ``(A/r)ᵀ P (A/r) − P + I = 0`` at the configuration with the largest spectral radius,
    r halfway between it and 1, in the balanced coordinates, mapped back (None if it cannot be solved)."""
    radii = np.max(np.abs(np.linalg.eigvals(matrices)), axis=1)
    worst = int(np.argmax(radii))
    if radii[worst] >= 1.0:
        return None
    d = _balance(matrices)
    scaled = matrices[worst] * d[None, :] / d[:, None]
    r = 0.5 * (1.0 + radii[worst])
    try:
        P = scipy.linalg.solve_discrete_lyapunov((scaled / r).T, np.eye(len(d)))
    except (np.linalg.LinAlgError, ValueError):
        return None
    P = P / d[:, None] / d[None, :]
    return 0.5 * (P + P.T)  # type: ignore[no-any-return]


def screen_lyapunov(matrices: np.ndarray, hints: Sequence[np.ndarray] = ()) -> LyapunovResult:
    """Routes 1 and 2: the given matrices, then the Lyapunov equation's, each checked at every configuration."""
    tried: list[str] = []
    size = matrices.shape[1]
    for route, candidates in ((GIVEN, [P for P in hints if P.shape == (size, size)]), (EQUATION, None)):
        if candidates is None:
            candidate = equation_candidate(matrices)
            candidates = [] if candidate is None else [candidate]
        for P in candidates:
            if route not in tried:
                tried.append(route)
            rates = lyapunov_rates(matrices, P)
            if rates.max() < 1.0:
                return LyapunovResult(True, float(rates.max()), route, P, len(matrices), (), tuple(tried))
    return LyapunovResult(False, math.inf, "", None, len(matrices), (), tuple(tried))


def solve_lyapunov(
    matrices: np.ndarray, initial: int = 2, rounds: int = 3, steps: int = 0, tried: Sequence[str] = ()
) -> LyapunovResult:
    """Route 3: the semidefinite program (cvxpy + Clarabel) on ``initial`` evenly spaced configurations, the worst
    violators of its solution added for up to ``rounds`` rounds (cutting planes); ``steps`` bisection steps move
    the target ρ (first 1 − (1 − max ρ(A_i))/20) towards max ρ(A_i), a lower bound of any ρ. Every solution is
    checked at every configuration."""
    import cvxpy as cp

    tried = (*tried, PROGRAM)
    radius = float(np.max(np.abs(np.linalg.eigvals(matrices))))
    if radius >= 1.0:
        return LyapunovResult(False, math.inf, "", None, len(matrices), (), tried)
    d = _balance(matrices)
    scaled = matrices * d[None, None, :] / d[None, :, None]
    size = matrices.shape[1]

    def solve(rho: float, picks: Sequence[int]) -> np.ndarray | None:
        P = cp.Variable((size, size), symmetric=True)
        constraints = [P >> np.eye(size)] + [rho**2 * P - scaled[i].T @ P @ scaled[i] >> 0 for i in picks]
        problem = cp.Problem(cp.Minimize(0), constraints)  # feasibility: an interior P (module docstring)
        try:
            problem.solve(solver=cp.CLARABEL, direct_solve_method=KKT_SOLVER)
        except cp.error.SolverError:
            return None
        if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or P.value is None:
            return None
        value = np.asarray(P.value) / d[:, None] / d[None, :]  # back to the loop's coordinates
        return 0.5 * (value + value.T)  # type: ignore[no-any-return]

    picks = sorted(
        set(np.linspace(0, len(matrices) - 1, min(max(1, initial), len(matrices))).round().astype(int).tolist())
    )
    target = 1.0 - (1.0 - radius) / 20.0
    best: tuple[float, np.ndarray, tuple[int, ...]] | None = None
    for _ in range(max(1, rounds)):
        P = solve(target, picks)
        if P is None:
            break
        rates = lyapunov_rates(matrices, P)
        if rates.max() < 1.0:
            best = (float(rates.max()), P, tuple(picks))
            break
        worst = [int(i) for i in np.argsort(-rates)[:3] if int(i) not in picks]
        if not worst:
            break
        picks = sorted(set(picks) | set(worst))
    if best is None:
        return LyapunovResult(False, math.inf, "", None, len(matrices), tuple(picks), tried)
    low, high = radius, target
    for _ in range(steps):
        middle = 0.5 * (low + high)
        tighter = solve(middle, picks)
        achieved = math.inf if tighter is None else float(lyapunov_rates(matrices, tighter).max())
        if achieved >= 1.0 or tighter is None:
            low = middle
        else:
            best, high = (achieved, tighter, tuple(picks)), middle
    return LyapunovResult(True, best[0], PROGRAM, best[1], len(matrices), best[2], tried)


def common_lyapunov(
    matrices: Sequence[np.ndarray], initial: int = 2, rounds: int = 3, steps: int = 0
) -> tuple[bool, float, np.ndarray | None]:
    """``(found, rho, P)`` of the semidefinite program alone (:func:`solve_lyapunov`) for a list of matrices."""
    result = solve_lyapunov(np.asarray(matrices, dtype=float), initial, rounds, steps)
    return result.found, result.rho, result.P
