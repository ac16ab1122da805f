"""Choosing the simulation engine: ``compiled`` (the default), ``fast`` or ``reference`` (the oracle).

* ``compiled``: the whole closed loop, frame by frame, in one native call per run (:mod:`.compiled`): the
  runtime controller, the cabinet, the codec, the drives and the plant;
* ``fast``: the Python session (runtime controller, codec, cabinet's state machine), with the drives and the
  plant between frames in one compiled call per frame (:mod:`.fast`);
* ``reference``: all of it in Python, Pinocchio's ABA per drive tick: the oracle the other two are checked
  against, and the code the live path (``emulate``, ``control``) runs.

:data:`DEFAULT_ENGINE` is the one default every stage uses (simulate, campaign, the syntheses through
``simulate``). An engine that cannot be had (no C compiler, an unsupported joint) falls back, ``compiled`` to
``fast`` to ``reference``, with a one-line notice on stderr; a run never fails for it, and its summary names
the engine that ran.
"""

from __future__ import annotations

import functools
import sys
from dataclasses import dataclass
from typing import Literal

import pinocchio as pin

from ..emulator.ticks import PythonTicks, TickEngine
from ..errors import InputError
from ..robot import Robot
from .compiled import TwinLibrary, load_twin_library
from .fast import CompiledTicks, load_tick_library

EngineName = Literal["compiled", "fast", "reference"]
ENGINES: tuple[EngineName, ...] = ("compiled", "fast", "reference")
#: The engine of every simulation unless told otherwise (``simulate``, ``campaign``, ``tune``).
DEFAULT_ENGINE: EngineName = "compiled"
#: The engines that run only the drives and the plant between frames (what a live cabinet, ``emulate``, runs).
TICK_ENGINES: tuple[EngineName, ...] = ("fast", "reference")


def check_engine(name: str) -> EngineName:
    """``name`` if it names an engine, else :class:`InputError`."""
    if name not in ENGINES:
        raise InputError(
            "engine", name, "compiled (the whole loop compiled, default), fast (compiled ticks) or reference (Python)"
        )
    return name  # type: ignore[return-value]


@functools.lru_cache(maxsize=8)
def _notice(engine: str, reason: str, fallback: str) -> None:
    print(f"notice: the {engine} engine is not available ({reason}); using the {fallback} engine", file=sys.stderr)


def make_engine(name: str, model: pin.Model) -> TickEngine:
    """A tick engine for ``model``'s structure: the compiled ticks for ``fast`` (and ``compiled``, whose ticks
    they are) when they can be had, else the Python ticks, with a notice."""
    if check_engine(name) == "reference":
        return PythonTicks()
    library, reason = load_tick_library(model)
    if library is None:
        _notice("fast", reason, "reference")
        return PythonTicks()
    return CompiledTicks(library)  # type: ignore[return-value]  # runs a RigidBodyPlant, not any Plant


@dataclass(frozen=True)
class EngineChoice:
    """The engine that will run a simulation.

    Attributes:
        name: ``compiled``, ``fast`` or ``reference``: the one that runs (after any fallback).
        twin: The twin library when ``name`` is ``compiled``.
    """

    name: EngineName
    twin: TwinLibrary | None = None


def choose_engine(name: str, robot: Robot, model: Robot | None = None) -> EngineChoice:
    """The engine to run for ``name``: ``compiled`` falls back to ``fast`` (or ``reference`` when the compiled
    ticks cannot be had either) with one notice line; ``fast`` and ``reference`` are taken as they are (the
    fast engine's own fallback happens in :func:`make_engine`).

    Args:
        name: The engine asked for.
        robot: The plant.
        model: The controller's nominal model when its law evaluates one (``pi+gravity``, ``scheduled``): the
            twin is generated for its structure too; None when the law needs none.
    """
    if check_engine(name) != "compiled":
        return EngineChoice(name)  # type: ignore[arg-type]
    twin, reason = load_twin_library(robot, model)
    if twin is not None:
        return EngineChoice("compiled", twin)
    fallback: EngineName = "fast" if load_tick_library(robot.model)[0] is not None else "reference"
    _notice("compiled", reason, fallback)
    return EngineChoice(fallback)


def engine_label(engine: TickEngine) -> str:
    """``fast`` or ``reference``: which tick engine actually ran."""
    return str(getattr(engine, "name", "reference"))
