"""Stage 4: closed-loop simulation, frame by frame against the emulated servo cabinet.

* :mod:`.simulate`: Cases A and B against the cabinet, the continuous-time ideal mode, run summaries;
* :mod:`.plant`: the Pinocchio rigid-body plant (the reference mechanics);
* :mod:`.engines`: the three engines, ``compiled`` (the default), ``fast`` and ``reference`` (the oracle);
* :mod:`.compiled` (with ``twin.c``): the compiled twin of the whole loop, one native call per run;
* :mod:`.fast`: the compiled tick engine, drives and plant between Python frames;
* :mod:`.casadi_dynamics`, :mod:`.casadi_kinematics`: the casadi expressions the C code is generated from;
* :mod:`.schedule`: a run's random streams and, drawn ahead, its frame schedule;
* :mod:`.build`: compiling and caching the C libraries;
* :mod:`.summary`: what a run's summary says, and what makes it a failure.
"""

from .engines import DEFAULT_ENGINE, ENGINES, EngineName, check_engine, choose_engine, make_engine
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
    "DEFAULT_ENGINE",
    "ENGINES",
    "RUN_FILES",
    "EngineName",
    "RigidBodyPlant",
    "SimulationCase",
    "SimulationOptions",
    "SimulationResult",
    "check_engine",
    "choose_engine",
    "format_summary",
    "load_log",
    "make_engine",
    "simulate",
    "simulate_ideal",
    "summarise",
]
