"""The arm's rigid-body mechanics for the emulated cabinet (the emulator's ``Plant`` protocol).

Pinocchio's forward dynamics (ABA) integrated by semi-implicit (symplectic) Euler at the drive tick:
``q̇ += dt q̈(q, q̇, τ)``, then ``q += dt q̇``; its energy error stays bounded on an undamped swing (a test
checks the drift). Friction per joint: viscous ``-b q̇`` and Coulomb ``F_c`` applied at velocity level (the
joint sticks when the friction impulse over a tick can stop it, using the diagonal of M), the usual
time-stepping treatment that does not chatter.

This is the reference the compiled engine (:mod:`.fast`) reproduces.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..robot import Robot


class RigidBodyPlant:
    """The arm's rigid-body mechanics for the cabinet.

    Args:
        robot: The arm (Pinocchio model with armature).
        q0: Initial joint angles [rad], (n,).
        friction: Use the robot file's viscous and Coulomb friction (default zero in the PA10 file).
        viscous_Nm_s_per_rad, coulomb_Nm: Override the robot file's friction, (n,).
    """

    def __init__(
        self,
        robot: Robot,
        q0: np.ndarray,
        friction: bool = True,
        viscous_Nm_s_per_rad: np.ndarray | None = None,
        coulomb_Nm: np.ndarray | None = None,
    ) -> None:
        self.model = robot.model
        self.data = robot.model.createData()
        self.n_axes = robot.n_joints
        self.q = np.array(q0, dtype=float)
        self.qdot = np.zeros(self.n_axes)
        zero = np.zeros(self.n_axes)
        self.viscous = np.asarray(
            viscous_Nm_s_per_rad
            if viscous_Nm_s_per_rad is not None
            else (robot.viscous_friction_Nm_s_per_rad if friction else zero),
            float,
        )
        self.coulomb = np.asarray(
            coulomb_Nm if coulomb_Nm is not None else (robot.coulomb_friction_Nm if friction else zero), float
        )
        self._has_coulomb = bool(np.any(self.coulomb > 0))
        self._has_viscous = bool(np.any(self.viscous > 0))

    @property
    def has_coulomb(self) -> bool:
        """Whether any joint has Coulomb friction (the step then needs diag M(q))."""
        return self._has_coulomb

    def positions(self) -> np.ndarray:
        return self.q

    def velocities(self) -> np.ndarray:
        return self.qdot

    def step(self, torque: np.ndarray, dt: float, braked: np.ndarray) -> None:
        """One semi-implicit Euler step of length dt [s] under the joint torques [N m]."""
        applied = torque - self.viscous * self.qdot if self._has_viscous else torque
        qddot = pin.aba(self.model, self.data, self.q, self.qdot, applied)
        qdot = self.qdot + dt * qddot
        if self._has_coulomb:
            inertia = np.diag(pin.crba(self.model, self.data, self.q))
            impulse = self.coulomb * dt / inertia
            qdot = np.where(np.abs(qdot) <= impulse, 0.0, qdot - np.sign(qdot) * impulse)
        if braked.any():
            qdot = np.where(braked, 0.0, qdot)
        self.qdot = qdot
        self.q = self.q + dt * qdot

    def energy(self) -> float:
        """Kinetic plus potential energy [J] (for the integrator test)."""
        kinetic = pin.computeKineticEnergy(self.model, self.data, self.q, self.qdot)
        potential = pin.computePotentialEnergy(self.model, self.data, self.q)
        return float(kinetic + potential)
