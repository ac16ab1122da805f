"""The mechanics the cabinet drives: the :class:`Plant` protocol and a decoupled-inertia implementation.

The cabinet reads the joint state for its replies (docs/arcnet.md §2.6) and, once per drive tick, hands the
drives' torques to :meth:`Plant.step`. Any object with this interface will do: the project's rigid-body
plant (Pinocchio) implements it elsewhere; :class:`InertiaPlant` is the small one for tests and demos.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from .errors import SettingsError


@runtime_checkable
class Plant(Protocol):
    """Joint-space mechanics advanced by the cabinet.

    Attributes:
        n_axes: Number of joints n; the cabinet's drives, scaling and codec have as many axes.
    """

    n_axes: int

    def positions(self) -> np.ndarray:
        """Joint angles [rad], (n_axes,)."""
        ...

    def velocities(self) -> np.ndarray:
        """Joint velocities [rad/s], (n_axes,)."""
        ...

    def step(self, torque: np.ndarray, dt: float, braked: np.ndarray) -> None:
        """Advance the mechanics by ``dt`` [s] under the joint torques ``torque`` [N m], (n_axes,).

        Joints where ``braked`` (bool, (n_axes,)) is true are held at rest by their brakes.
        """
        ...


class InertiaPlant:
    """Decoupled joints: ``J q̈ = τ + τ_load - b q̇``, integrated by semi-implicit Euler.

    Per step of length dt: ``q̇ ← (q̇ + dt (τ + τ_load) / J) / (1 + dt b / J)`` (the damping taken implicitly,
    so any ``b >= 0`` is stable), then ``q ← q + dt q̇``. A braked joint gets ``q̇ = 0`` and keeps its angle.

    Args:
        inertia_kg_m2: Joint inertias J [kg m²], (n,), positive.
        viscous_Nm_s_per_rad: Viscous friction b [N m s/rad], scalar or (n,), non-negative.
        load_torque_Nm: Constant external joint torque τ_load [N m] (for example a gravity-like load), scalar
            or (n,).
        position_rad: Initial angles [rad], (n,); default zero.
        velocity_rad_s: Initial velocities [rad/s], (n,); default zero.
    """

    def __init__(
        self,
        inertia_kg_m2: ArrayLike,
        viscous_Nm_s_per_rad: ArrayLike = 0.0,
        *,
        load_torque_Nm: ArrayLike = 0.0,
        position_rad: ArrayLike | None = None,
        velocity_rad_s: ArrayLike | None = None,
    ) -> None:
        inertia = np.array(inertia_kg_m2, dtype=float)
        if inertia.ndim != 1 or inertia.size == 0 or not np.all(np.isfinite(inertia) & (inertia > 0)):
            raise SettingsError("inertia_kg_m2", inertia.tolist(), "a vector of positive inertias [kg m^2]")
        self.n_axes: int = int(inertia.size)
        self._inertia = inertia
        self._viscous = self._vector("viscous_Nm_s_per_rad", viscous_Nm_s_per_rad, non_negative=True)
        self._load = self._vector("load_torque_Nm", load_torque_Nm)
        self._q = self._vector("position_rad", 0.0 if position_rad is None else position_rad)
        self._v = self._vector("velocity_rad_s", 0.0 if velocity_rad_s is None else velocity_rad_s)

    @property
    def inertia_kg_m2(self) -> np.ndarray:
        """Joint inertias [kg m²], (n,) (a copy)."""
        return self._inertia.copy()

    def positions(self) -> np.ndarray:
        """Joint angles [rad], (n,) (a copy)."""
        return self._q.copy()

    def velocities(self) -> np.ndarray:
        """Joint velocities [rad/s], (n,) (a copy)."""
        return self._v.copy()

    def step(self, torque: np.ndarray, dt: float, braked: np.ndarray) -> None:
        """Advance by ``dt`` [s] under joint torques [N m], (n,); braked joints are held at rest."""
        tau = np.asarray(torque, dtype=float)
        held = np.asarray(braked, dtype=bool)
        if tau.shape != (self.n_axes,) or held.shape != (self.n_axes,):
            raise SettingsError("torque/braked", (tau.shape, held.shape), f"two vectors of {self.n_axes}")
        if not (isinstance(dt, int | float | np.floating) and math.isfinite(dt) and dt > 0):
            raise SettingsError("dt", dt, "a positive step [s]")
        velocity = (self._v + dt * (tau + self._load) / self._inertia) / (1.0 + dt * self._viscous / self._inertia)
        velocity[held] = 0.0
        self._v = velocity
        self._q = self._q + dt * velocity

    def _vector(self, name: str, value: ArrayLike, *, non_negative: bool = False) -> np.ndarray:
        array = np.array(value, dtype=float)
        if array.ndim == 0:
            array = np.full(self.n_axes, float(array))
        if array.shape != (self.n_axes,) or not np.all(np.isfinite(array)) or (non_negative and np.any(array < 0)):
            kind = "non-negative finite" if non_negative else "finite"
            raise SettingsError(name, array.tolist(), f"a scalar or {self.n_axes} {kind} numbers")
        return array
