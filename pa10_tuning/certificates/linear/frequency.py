"""The sensitivity of a breaking point on the unit circle, at many configurations at once (docs/theory.md §15.3).

With all n channels of a breaking point opened, the MIMO return ratio is ``L(z) = −C (zI − A_open)⁻¹ B`` with
``A_open = A − BC``. The opened loop is defective (the command delay and the integrators leave Jordan blocks:
its eigenvector matrix has condition ~1e18), so no modal formula of L is used. Its inverse is: by the
matrix-inversion lemma the sensitivity is

    S(z) = (I + L(z))⁻¹ = I + C (zI − A)⁻¹ B,

a transfer function of the *closed* loop A, which is stable and diagonalisable with a well-conditioned
eigenvector matrix at every configuration checked (the condition is computed and bounded; a configuration
above the bound uses the complex Schur form of A instead). Its modal form
``S(z) = I + Σ_k R_k / (z − λ_k)`` is evaluated at any frequency by one matrix product, with its exact
derivative, which serves every loop-at-a-time return ratio (``L_i = 1/S_ii − 1``, :mod:`.margins`) and the
disk margin (σ̄ of S − I/2).

Modes on the unit circle that no gain of the breaking point moves (the drive loop with the command held) have
no residue in S; they are dropped, and their residues checked to be negligible.

**Cost.** The eigen-decomposition and V⁻¹ (LAPACK, once per loop) are about half of the work and are computed
as they always were: the modal sums carry the round-off of V⁻¹ amplified by the condition of V (up to a few
1e-9 relative in the crossover frequencies against direct solves of ``(zI − A) x = b``), so another route to
V⁻¹, as exact, would move the margins by that much. The rest is elementwise: one channel's ``S_ii`` at one
frequency per row, again and again during the crossover refinement, is evaluated by :class:`ChannelSums` on
rows gathered once, buffers allocated once and sums taken as products with a vector of ones.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import scipy.linalg

from .loop import BreakingPoint

#: Eigenvector-matrix condition above which a configuration's response uses the Schur form.
CONDITION_LIMIT = 1e10
#: Distance from the unit circle [-] within which a mode of a marginal breaking point is structural.
STRUCTURAL_TOLERANCE = 1e-9
#: The smallest frequency of the grid [rad per sample].
LOWEST_FREQUENCY = 1e-6
#: Rows of :class:`ChannelSums` evaluated at once: their terms stay in a core's cache between the passes.
BLOCK_ROWS = 512


@dataclass(frozen=True, eq=False)
class Sensitivity:
    """``S(z) = I + C (zI − A)⁻¹ B`` of one breaking point at K configurations, in modal form.

    Attributes:
        poles: Eigenvalues λ_k of A, (K, N) (structural modes set to 0 with zero residue).
        left: C V, (K, n, N); right: V⁻¹ B, (K, N, n) (V the eigenvectors).
        condition: The condition number of V per configuration in the 1-norm (:attr:`LoopEigen.condition`), (K,).
        structural_residue: The largest residue of the dropped structural modes per configuration, (K,).
        schur: Configurations (indices) evaluated through the complex Schur form instead, with their forms.
        eigenvalues: All eigenvalues of A (the structural ones included), (K, N).
    """

    poles: np.ndarray
    left: np.ndarray
    right: np.ndarray
    condition: np.ndarray
    structural_residue: np.ndarray
    schur: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]
    eigenvalues: np.ndarray

    @property
    def count(self) -> int:
        return int(self.poles.shape[0])

    @cached_property
    def full_residues(self) -> np.ndarray:
        """The residue matrices R_k of S, flattened, (K, N, n²)."""
        K, N, n = self.right.shape
        return np.einsum("kin,knj->knij", self.left, self.right).reshape(K, N, n * n)

    @cached_property
    def diagonal_residues(self) -> np.ndarray:
        """The residues of the diagonal of S, ``R_k,ii``, (K, N, n)."""
        return self.left.transpose(0, 2, 1) * self.right  # type: ignore[no-any-return]

    @cached_property
    def _channel_residues(self) -> np.ndarray:
        """:attr:`diagonal_residues` per channel, contiguous along the modes, (K, n, N)."""
        return np.ascontiguousarray(self.diagonal_residues.transpose(0, 2, 1))

    def diagonal(self, omega: np.ndarray, resolvent: np.ndarray | None = None) -> np.ndarray:
        """``S_ii(e^{jω})`` for ω [rad per sample] of shape (K, F): (K, F, n). ``resolvent``: ``1/(e^{jω} − λ_k)``,
        (K, F, N), when already computed for these poles and frequencies."""
        if resolvent is None:
            resolvent = resolvent_of(self.poles, omega)
        values = resolvent @ self.diagonal_residues
        values += 1.0
        if self.schur:
            z = np.exp(1j * omega)
            for k, form in self.schur.items():
                values[k] = np.diagonal(_schur_response(form, z[k]), axis1=1, axis2=2)
        return values

    def full(self, omega: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """``S(e^{jω})`` for ω [rad per sample] of shape (R, F) at the configurations ``rows`` (default all):
        (R, F, n, n)."""
        rows = np.arange(self.count) if rows is None else np.asarray(rows)
        z = np.exp(1j * omega)
        n = self.right.shape[2]
        weights = 1.0 / (z[:, :, None] - self.poles[rows, None, :])  # (R, F, N)
        residues = (
            self.full_residues
            if rows.size == self.count and np.array_equal(rows, np.arange(self.count))
            else self.full_residues[rows]
        )
        if z.shape[1] == 1:  # one frequency per configuration: a batched product of vectors
            product = np.einsum("kn,knm->km", weights[:, 0, :], residues)[:, None, :]
        else:
            product = weights @ residues
        values = np.eye(n) + product.reshape(rows.size, z.shape[1], n, n)
        for position, k in enumerate(rows):
            if int(k) in self.schur:
                values[position] = _schur_response(self.schur[int(k)], z[position])
        return values

    def channel_residues(self, rows: np.ndarray, channels: np.ndarray) -> np.ndarray:
        """The residues of ``S_ii`` of configuration ``rows[r]``, channel ``channels[r]``, (R, N)."""
        return self._channel_residues[rows, channels]  # type: ignore[no-any-return]

    def channel(
        self, rows: np.ndarray, channels: np.ndarray, omega: np.ndarray, residues: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``S_ii(e^{jω})`` and ``dS_ii/dω`` of configuration ``rows[r]``, channel ``channels[r]`` at ``omega[r]``
        (``residues``: :meth:`channel_residues` of the same rows and channels, when already computed)."""
        value, derivative, _ = self.channel_terms(rows, channels, omega, residues)
        return value, derivative

    def channel_terms(
        self, rows: np.ndarray, channels: np.ndarray, omega: np.ndarray, residues: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`channel`, and the sum of the magnitudes of the terms that make up S_ii, ``1 + Σ|R_k/(z − λ_k)|``
        (the scale of S_ii's round-off: a value below about 1e-16 of it is zero to machine precision)."""
        residue = self.channel_residues(rows, channels) if residues is None else residues
        value, derivative, magnitude = modal_terms(self.poles[rows], residue, omega)
        self.schur_terms(rows, channels, omega, value, derivative, magnitude)
        return value, derivative, magnitude

    def schur_terms(
        self, rows: np.ndarray, channels: np.ndarray, omega: np.ndarray, value: np.ndarray,
        derivative: np.ndarray | None = None, magnitude: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        """Overwrite, in place, the terms of :meth:`channel_terms` (value, derivative, magnitude; the last two may
        be omitted) at the rows whose configuration is evaluated through its Schur form (their modal residues are
        zero)."""
        for k, form in self.schur.items():
            for r in np.nonzero(rows == k)[0]:
                z = np.exp(1j * omega[r : r + 1])
                first, second = _schur_response(form, z, derivative=True)
                value[r] = first[0, channels[r], channels[r]]
                if derivative is not None:
                    derivative[r] = 1j * z[0] * second[0, channels[r], channels[r]]
                if magnitude is not None:
                    magnitude[r] = 1.0 + abs(value[r])

    def significant_poles(self, count: int) -> np.ndarray:
        """The ``count`` poles nearest the unit circle per configuration (those the grid refines around), (K, count)."""
        order = np.argsort(np.abs(1.0 - np.abs(self.poles)), axis=1)[:, :count]
        return np.take_along_axis(self.poles, order, axis=1)


@dataclass(frozen=True, eq=False)
class LoopEigen:
    """The eigen-decomposition of a stack of closed loops ``A = V diag(λ) V⁻¹``, (K, N, N), computed once and
    shared by the breaking points that live in those loops (with its inverse and its condition number).

    Attributes:
        values: λ, (K, N); vectors: V, (K, N, N).
    """

    values: np.ndarray
    vectors: np.ndarray
    _memo: dict[str, Any] = field(default_factory=dict, repr=False)

    def shared(self, name: str, compute: Callable[[], Any]) -> Any:
        """A result that depends on the decomposition alone (a frequency grid, the resolvent on it), computed once
        for every breaking point that asks for it under ``name``."""
        if name not in self._memo:
            self._memo[name] = compute()
        return self._memo[name]

    @classmethod
    def of(cls, matrices: np.ndarray) -> LoopEigen:
        values, vectors = np.linalg.eig(matrices)
        return cls(values, vectors)

    @cached_property
    def _inverse(self) -> tuple[np.ndarray, np.ndarray]:
        try:
            inverse = np.linalg.inv(self.vectors)
            condition = np.abs(self.vectors).sum(axis=1).max(axis=1) * np.abs(inverse).sum(axis=1).max(axis=1)
        except np.linalg.LinAlgError:
            inverse = np.zeros_like(self.vectors)
            condition = np.full(self.values.shape[0], np.inf)
        return inverse, condition

    @property
    def inverse(self) -> np.ndarray:
        """V⁻¹, (K, N, N) (zeros where V is singular)."""
        return self._inverse[0]

    @property
    def condition(self) -> np.ndarray:
        """The condition number of V in the 1-norm (the largest column sum of magnitudes), ``‖V‖₁ ‖V⁻¹‖₁``, (K,)
        (inf where V is singular)."""
        return self._inverse[1]

    @property
    def spectral_radius(self) -> np.ndarray:
        """max |λ| per loop, (K,)."""
        return np.max(np.abs(self.values), axis=1)  # type: ignore[no-any-return]


def sensitivity(
    points: Sequence[BreakingPoint], eigen: LoopEigen | tuple[np.ndarray, np.ndarray] | None = None
) -> Sensitivity:
    """The modal form of S at every configuration (``points``: one breaking point per configuration, the same
    name and size), the structural modes of marginal breaking points dropped. ``eigen``: the eigen-decomposition of
    the points' A, when already computed (breaking points of one loop share it)."""
    B = _stack([p.B for p in points]).astype(complex)
    C = _stack([p.C for p in points])
    if eigen is None:
        eigen = LoopEigen.of(np.array([p.A for p in points]))
    elif not isinstance(eigen, LoopEigen):
        eigen = LoopEigen(*eigen)
    poles, vectors = eigen.values, eigen.vectors
    schur: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    inverse, condition = eigen.inverse, eigen.condition
    right = inverse @ B
    left = C @ vectors
    structural = np.zeros(poles.shape, dtype=bool)
    if points[0].marginal:
        structural = np.abs(np.abs(poles) - 1.0) < STRUCTURAL_TOLERANCE
    structural_residue = np.zeros(len(points))
    if structural.any():
        residue = np.abs(left.transpose(0, 2, 1)[:, :, :, None] * right[:, :, None, :])  # (K, N, n, n)
        structural_residue = np.where(structural[:, :, None, None], residue, 0.0).max(axis=(1, 2, 3))
    eigenvalues = poles
    if structural.any():
        poles = np.where(structural, 0.0, poles)
        left = np.where(structural[:, None, :], 0.0, left)
        right = np.where(structural[:, :, None], 0.0, right)
    for k in np.nonzero(~np.isfinite(condition) | (condition > CONDITION_LIMIT))[0]:
        T, Q = scipy.linalg.schur(points[int(k)].A.astype(complex), output="complex")
        schur[int(k)] = (T, Q.conj().T @ B[k], C[k] @ Q)
        left[k], right[k] = 0.0, 0.0
    return Sensitivity(poles, left, right, condition, structural_residue, schur, eigenvalues)


def resolvent_of(poles: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """``1/(e^{jω} − λ_k)`` for poles (K, N) and frequencies (K, F) [rad per sample]: (K, F, N)."""
    resolvent = np.subtract(np.exp(1j * omega)[:, :, None], poles[:, None, :])
    return np.reciprocal(resolvent, out=resolvent)


def modal_terms(
    poles: np.ndarray, residues: np.ndarray, omega: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One channel's ``S_ii(e^{jω}) = 1 + Σ_k r_k/(e^{jω} − λ_k)`` per row, from the row's poles λ_k and residues
    r_k, (R, N) each, at ω [rad per sample], (R,), with ``dS_ii/dω = −j e^{jω} Σ_k r_k/(e^{jω} − λ_k)²`` and the
    magnitude ``1 + Σ_k |r_k/(e^{jω} − λ_k)|`` (:meth:`Sensitivity.channel_terms`, :class:`ChannelSums`)."""
    return ChannelSums(poles, residues).terms(omega)


class ChannelSums:
    """:func:`modal_terms` of a set of rows evaluated again and again (the crossover refinement's steps), on
    buffers allocated once (a fresh array of this size costs a page fault per 4 kB at every call, as much as the
    arithmetic), :data:`BLOCK_ROWS` rows at a time (their terms stay in cache between the passes over them). The
    sums over k are products with a vector of ones (one pass of the BLAS over the terms).

    Attributes:
        poles, residues: The rows' λ_k and r_k, (R, N) each, contiguous; :meth:`keep` drops rows.
    """

    def __init__(self, poles: np.ndarray, residues: np.ndarray) -> None:
        self.poles = np.ascontiguousarray(poles, dtype=complex)
        self.residues = np.ascontiguousarray(residues, dtype=complex)
        R, N = self.poles.shape
        block = min(R, BLOCK_ROWS)
        self._inverse, self._weighted = np.empty((block, N), dtype=complex), np.empty((block, N), dtype=complex)
        self._magnitude = np.empty((block, N))
        self._buffers: list[tuple[np.ndarray, np.ndarray]] = []  # where keep() compacts to, in turn
        self._turn = 0
        self._ones, self._real_ones = np.ones(N, dtype=complex), np.ones(N)

    def keep(self, rows: np.ndarray) -> None:
        """Keep the rows (indices, increasing) and drop the others. The arrays given are never written: the rows
        go to two buffers of their own, in turn."""
        if not self._buffers:
            self._buffers = [(np.empty_like(self.poles), np.empty_like(self.residues)) for _ in range(2)]
        poles, residues = self._buffers[self._turn]
        self._turn = 1 - self._turn
        self.poles = np.take(self.poles, rows, axis=0, out=poles[: rows.size], mode="clip")
        self.residues = np.take(self.residues, rows, axis=0, out=residues[: rows.size], mode="clip")

    def _weights(self, omega: np.ndarray, start: int, stop: int) -> tuple[np.ndarray, np.ndarray]:
        """``1/(e^{jω} − λ_k)`` and ``r_k/(e^{jω} − λ_k)`` of rows start..stop, (stop − start, N) each (views of
        the buffers)."""
        count = stop - start
        inverse = np.subtract(omega[start:stop, None], self.poles[start:stop], out=self._inverse[:count])
        np.reciprocal(inverse, out=inverse)
        return inverse, np.multiply(self.residues[start:stop], inverse, out=self._weighted[:count])

    def value(self, omega: np.ndarray) -> np.ndarray:
        """S_ii at ω [rad per sample], one per row, (R,)."""
        z = np.exp(1j * omega)
        value = np.empty(omega.size, dtype=complex)
        for start in range(0, omega.size, BLOCK_ROWS):
            stop = min(omega.size, start + BLOCK_ROWS)
            np.matmul(self._weights(z, start, stop)[1], self._ones, out=value[start:stop])
        value += 1.0
        return value

    def terms(self, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """S_ii, dS_ii/dω and the magnitude of the terms at ω [rad per sample], one per row, (R,) each."""
        z = np.exp(1j * omega)
        value, derivative = np.empty(omega.size, dtype=complex), np.empty(omega.size, dtype=complex)
        magnitude = np.empty(omega.size)
        for start in range(0, omega.size, BLOCK_ROWS):
            stop = min(omega.size, start + BLOCK_ROWS)
            inverse, weighted = self._weights(z, start, stop)
            np.matmul(weighted, self._ones, out=value[start:stop])
            np.matmul(np.abs(weighted, out=self._magnitude[: stop - start]), self._real_ones, out=magnitude[start:stop])
            weighted *= inverse
            np.matmul(weighted, self._ones, out=derivative[start:stop])
        value += 1.0
        magnitude += 1.0
        derivative *= -1j * z
        return value, derivative, magnitude


def _stack(arrays: Sequence[np.ndarray]) -> np.ndarray:
    """The arrays stacked (K, ...), without copying when they are all the same array (a breaking point's constant
    input matrix)."""
    first = arrays[0]
    if all(a is first for a in arrays):
        return np.broadcast_to(first, (len(arrays), *first.shape))
    return np.array(arrays)


def _schur_response(
    form: tuple[np.ndarray, np.ndarray, np.ndarray], z: np.ndarray, derivative: bool = False
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """``I + C (zI − A)⁻¹ B`` (and ``−C (zI − A)⁻² B``) from the complex Schur form ``A = Q T Qᴴ``: a
    back-substitution vectorised over the frequencies, (F, n, n)."""
    T, right, left = form  # T upper triangular (N, N), right = Qᴴ B (N, n), left = C Q (n, N)
    N, n = right.shape

    def solve(rhs: np.ndarray) -> np.ndarray:  # (zI − T) X = rhs, rhs (F, N, n)
        X = np.zeros_like(rhs)
        for k in range(N - 1, -1, -1):
            accumulated = rhs[:, k, :] + np.einsum("j,fjm->fm", T[k, k + 1 :], X[:, k + 1 :, :])
            X[:, k, :] = accumulated / (z - T[k, k])[:, None]
        return X

    first = solve(np.broadcast_to(right, (z.size, N, n)).astype(complex))
    value = np.eye(n) + left @ first
    if not derivative:
        return value
    return value, -(left @ solve(first))


def frequency_grid(
    poles: np.ndarray, base: int = 160, widths: Sequence[float] = (-4, -2, -1, -0.5, 0, 0.5, 1, 2, 4)
) -> np.ndarray:
    """Frequencies [rad per sample] per configuration, (K, F), sorted: a logarithmic base grid from
    :data:`LOWEST_FREQUENCY` to π, and around each given pole (the lightly damped ones) points at its angle
    ± multiples of its distance from the unit circle, where the response changes fastest."""
    count = poles.shape[0]
    grid = np.broadcast_to(np.logspace(math.log10(LOWEST_FREQUENCY), math.log10(math.pi), base), (count, base))
    angle = np.abs(np.angle(poles))
    distance = np.maximum(np.abs(1.0 - np.abs(poles)), 1e-7)
    around = (angle[:, :, None] + distance[:, :, None] * np.asarray(widths, dtype=float)).reshape(count, -1)
    omega = np.concatenate([grid, np.clip(around, LOWEST_FREQUENCY, math.pi)], axis=1)
    return np.sort(omega, axis=1)
