"""Tick engines: what runs the drives and the plant between two events of the cabinet.

Between two packets (and between a packet and a watchdog trip) nothing in the cabinet's state machine changes:
the drives hold their latched command and the plant integrates. A :class:`TickEngine` runs such a span of
whole drive ticks in one call. :class:`PythonTicks`, the default, is the reference: per tick, the drives'
:meth:`~.drives.DriveBank.step` on the plant's velocities, then the plant's ``step``. Another engine (the
simulator's compiled one) may run the same arithmetic elsewhere, provided it leaves the drives and the plant
in the state the reference would.
"""

from __future__ import annotations

from typing import Protocol

from .drives import DriveBank
from .plant import Plant


class TickEngine(Protocol):
    """Runs ``ticks`` whole drive ticks of length ``dt`` [s] with the drives' latched command."""

    name: str

    def run(self, drives: DriveBank, plant: Plant, ticks: int, dt: float) -> None:
        """Advance drives and plant by ``ticks`` (>= 1) ticks; no command or state change occurs meanwhile."""
        ...


class PythonTicks:
    """The reference engine: the drives' PI (or torque hold) and the plant's step, one tick at a time."""

    name = "reference"

    def run(self, drives: DriveBank, plant: Plant, ticks: int, dt: float) -> None:
        """Per tick: torque = drives.step(velocities, dt), held over the tick while the plant integrates."""
        for _ in range(ticks):
            torque = drives.step(plant.velocities(), dt)
            plant.step(torque, dt, drives.braked_axes)
