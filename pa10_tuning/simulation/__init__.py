"""Stage 4: closed-loop simulation, frame by frame against the emulated servo cabinet.

* :mod:`.simulate`: Cases A and B against the cabinet, the continuous-time ideal mode, run summaries;
* :mod:`.plant`: the Pinocchio rigid-body plant (the reference mechanics);
* :mod:`.engines`: the tick engines between frames, ``fast`` (compiled) and ``reference`` (Python);
* :mod:`.fast`, :mod:`.casadi_dynamics`: the compiled engine and the casadi dynamics it is generated from.
"""

from .engines import ENGINES, EngineName, check_engine, make_engine
from .plant import RigidBodyPlant
from .simulate import (
    RUN_FILES,
    SimulationCase,
    SimulationOptions,
    SimulationResult,
    format_summary,
    load_log,
    simulate,
    simulate_ideal,
    summarise,
)

__all__ = [
    "ENGINES",
    "RUN_FILES",
    "EngineName",
    "RigidBodyPlant",
    "SimulationCase",
    "SimulationOptions",
    "SimulationResult",
    "check_engine",
    "format_summary",
    "load_log",
    "make_engine",
    "simulate",
    "simulate_ideal",
    "summarise",
]
