"""Choosing the tick engine: ``fast`` (compiled, the default) or ``reference`` (Python, the oracle).

Both run the same drives and plant between the cabinet's frames; the codec, the cabinet's state machine and
the runtime controller are the same Python code with either. ``fast`` falls back to ``reference`` with a
one-line notice on stderr when it cannot be built (no C compiler, an unsupported joint), and never fails.
"""

from __future__ import annotations

import functools
import sys
from typing import Literal

import pinocchio as pin

from ..emulator.ticks import PythonTicks, TickEngine
from ..errors import InputError
from .fast import CompiledTicks, load_tick_library

EngineName = Literal["fast", "reference"]
ENGINES = ("fast", "reference")


def check_engine(name: str) -> EngineName:
    """``name`` if it names an engine, else :class:`InputError`."""
    if name not in ENGINES:
        raise InputError("engine", name, "fast (compiled, default) or reference (Python, the oracle)")
    return name  # type: ignore[return-value]


@functools.lru_cache(maxsize=8)
def _notice(reason: str) -> None:
    print(f"notice: the fast engine is not available ({reason}); using the reference engine", file=sys.stderr)


def make_engine(name: str, model: pin.Model) -> TickEngine:
    """A tick engine for ``model``'s structure: the compiled one for ``fast`` when it can be had."""
    if check_engine(name) == "reference":
        return PythonTicks()
    library, reason = load_tick_library(model)
    if library is None:
        _notice(reason)
        return PythonTicks()
    return CompiledTicks(library)  # type: ignore[return-value]  # runs a RigidBodyPlant, not any Plant


def engine_label(engine: TickEngine) -> str:
    """``fast`` or ``reference``: which engine actually ran."""
    return str(getattr(engine, "name", "reference"))
