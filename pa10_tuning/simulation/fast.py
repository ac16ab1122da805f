"""The compiled tick engine: drives and rigid-body plant between two frames in one C call.

Why this mechanism (measured on the 2-core development machine, PA10-7CE, one 10 ms frame = 25 ticks):

* the reference engine (Python: the drives' numpy PI, ``pinocchio.aba`` per tick) costs about 1.3 ms per
  frame, most of it Python and numpy call overhead around a 1 µs C++ ABA;
* the same tick as a casadi expression (:mod:`.casadi_dynamics`, about 2500 operations with common
  subexpressions eliminated, 3100 with Coulomb friction), generated as C by casadi and compiled with the
  system's C compiler, costs about 1.5 µs per tick (2 µs with Coulomb friction); a 25-tick loop in one
  ``ctypes`` call costs about 40-70 µs per frame, 20 times less;
* calling casadi ``Function`` objects from Python instead (virtual machine or compiled, through casadi's own
  argument conversion) costs 0.3-1.5 ms per call, no better than the reference, so the loop over ticks is
  a small C function beside the generated code and is called through ``ctypes`` with preallocated buffers.

The generated tick reproduces the reference's arithmetic operation for operation (the drives' PI with
anti-windup, torque hold, current-loop lag, viscous and Coulomb friction, brakes, semi-implicit Euler), and
the ABA agrees with Pinocchio's to round-off, so trajectories agree with the reference engine to about
1e-12 relative over a 20 s run (tests check 1e-9). The code is compiled with ``-ffp-contract=off`` so that
no fused multiply-add changes the rounding.

The link inertias and armature are inputs of the compiled function, not constants: the campaign's perturbed
models reuse one library. Libraries are cached on disk by a hash of the kinematic structure, the generator's
source and the compiler (:mod:`.build`). Without a working C compiler (``$CC``, else ``cc``),
:func:`load_tick_library` returns None with the reason, and the simulator runs the reference engine with a
one-line notice. The compiled twin of the whole loop (:mod:`.compiled`) runs the same generated tick.
"""

from __future__ import annotations

import ctypes
import functools
import math
from dataclasses import dataclass
from pathlib import Path

import casadi as cs
import numpy as np
import pinocchio as pin

from ..emulator import DriveBank
from . import casadi_dynamics
from .build import build_library, library_key, work_sizes
from .casadi_dynamics import INERTIA_PARAMETERS_PER_LINK, UnsupportedModel, chain_structure, inertia_parameters
from .plant import RigidBodyPlant

_GENERATOR_VERSION = "2"


def tick_function(model: pin.Model, coulomb: bool) -> cs.Function:
    """One drive tick of the drives and the plant as a casadi function ``x_next = tick(x, u, p)``.

    ``x = [q, q̇, I, τ_applied]`` (4n): joint angles [rad], speeds [rad/s], the drives' PI integrators [N m]
    and current-loop outputs [N m]. ``u`` (5n) is :attr:`DriveBank.tick_inputs`. ``p`` is
    :func:`tick_parameters`. The arithmetic follows :meth:`DriveBank.step` and :meth:`RigidBodyPlant.step`.
    """
    n = model.nv
    x = cs.SX.sym("x", 4 * n)
    u = cs.SX.sym("u", 5 * n)
    p = cs.SX.sym("p", parameter_count(n))
    q, qdot, integrator, applied = x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n :]
    speed_target, torque_reference = u[:n], u[n : 2 * n]
    speed_axes, active, braked = u[2 * n : 3 * n], u[3 * n : 4 * n], u[4 * n :]
    kp, ki_dt, effort = p[:n], p[n : 2 * n], p[2 * n : 3 * n]
    lag_factor, has_lag, dt = p[3 * n], p[3 * n + 1], p[3 * n + 2]
    offset = 3 * n + 3
    viscous, coulomb_force = p[offset : offset + n], p[offset + n : offset + 2 * n]
    offset += 2 * n
    inertias = cs.reshape(p[offset : offset + INERTIA_PARAMETERS_PER_LINK * n], n, INERTIA_PARAMETERS_PER_LINK)
    armature = p[offset + INERTIA_PARAMETERS_PER_LINK * n :]

    # The drives (DriveBank.step): velocity PI with anti-windup, or the torque-mode reference; current lag.
    error = speed_target - qdot
    proportional = kp * error
    candidate = integrator + ki_dt * error
    upper = cs.fmax(integrator, effort - proportional)
    lower = cs.fmin(integrator, -effort - proportional)
    integrator_next = cs.fmin(cs.fmax(cs.fmin(cs.fmax(candidate, lower), upper), -effort), effort)
    output = cs.fmin(cs.fmax(proportional + integrator_next, -effort), effort)
    reference = cs.if_else(speed_axes, output, torque_reference)
    integrator_next = cs.if_else(speed_axes, integrator_next, 0.0)
    lagged = cs.if_else(has_lag, applied + lag_factor * (reference - applied), reference)
    applied_next = lagged * active

    # The plant (RigidBodyPlant.step): viscous friction, ABA, semi-implicit Euler, Coulomb impulse, brakes.
    torque = applied_next - viscous * qdot
    qddot = casadi_dynamics.articulated_body_accelerations(model, q, qdot, torque, inertias, armature)
    qdot_next = qdot + dt * qddot
    if coulomb:
        impulse = coulomb_force * dt / casadi_dynamics.joint_inertia_diagonal(model, q, inertias, armature)
        qdot_next = cs.if_else(cs.fabs(qdot_next) <= impulse, 0.0, qdot_next - cs.sign(qdot_next) * impulse)
    qdot_next = cs.if_else(braked, 0.0, qdot_next)
    q_next = q + dt * qdot_next
    name = "pa10_tick_coulomb" if coulomb else "pa10_tick"
    return cs.Function(name, [x, u, p], [cs.vertcat(q_next, qdot_next, integrator_next, applied_next)], {"cse": True})


def parameter_count(n: int) -> int:
    """Length of the parameter vector of :func:`tick_parameters` for n joints."""
    return 3 * n + 3 + 2 * n + INERTIA_PARAMETERS_PER_LINK * n + n


def tick_parameters(drives: DriveBank, plant: RigidBodyPlant, dt: float) -> np.ndarray:
    """The constant inputs of a run: drive gains, effort limits, lag, tick, friction, link inertias, armature."""
    settings = drives.settings
    lag = settings.current_lag_s
    lag_factor = 0.0 if lag is None else 1.0 - math.exp(-dt / lag)  # as DriveBank.step computes it
    return np.concatenate(
        [
            np.asarray(settings.velocity_kp_Nm_s_per_rad, float),
            np.asarray(settings.velocity_ki_Nm_per_rad, float) * dt,
            np.asarray(drives.scaling.effort_limit_Nm, float),
            [lag_factor, 0.0 if lag is None else 1.0, dt],
            plant.viscous,
            plant.coulomb,
            inertia_parameters(plant.model).T.reshape(-1),  # column-major, as casadi's reshape reads it
            np.asarray(plant.model.armature, float),
        ]
    )


_WRAPPER = r"""
/* The loop over ticks: one call per frame from Python (pa10_tuning.simulation.fast). The state lives in the
   caller's arrays (plant q, q dot; drives' integrators and applied torques), read before and written after. */
int pa10_run_ticks(int count, int coulomb, casadi_real* q, casadi_real* qdot, casadi_real* integrator,
                   casadi_real* applied, const casadi_real* u, const casadi_real* p, casadi_int* iw, casadi_real* w) {
  casadi_real x[4 * N_JOINTS], next[4 * N_JOINTS];
  const casadi_real* arg[3];
  casadi_real* res[1];
  int k, status;
  casadi_int i;
  for (i = 0; i < N_JOINTS; ++i) {
    x[i] = q[i]; x[N_JOINTS + i] = qdot[i]; x[2 * N_JOINTS + i] = integrator[i]; x[3 * N_JOINTS + i] = applied[i];
  }
  for (k = 0; k < count; ++k) {
    arg[0] = x; arg[1] = u; arg[2] = p; res[0] = next;
    status = coulomb ? pa10_tick_coulomb(arg, res, iw, w, 0) : pa10_tick(arg, res, iw, w, 0);
    if (status) return status;
    for (i = 0; i < 4 * N_JOINTS; ++i) x[i] = next[i];
  }
  for (i = 0; i < N_JOINTS; ++i) {
    q[i] = x[i]; qdot[i] = x[N_JOINTS + i]; integrator[i] = x[2 * N_JOINTS + i]; applied[i] = x[3 * N_JOINTS + i];
  }
  return 0;
}
"""


def generate_source(model: pin.Model) -> str:
    """The C source of the tick library: the two generated tick functions and the loop over ticks."""
    n = model.nv
    generator = cs.CodeGenerator("pa10_ticks.c", {"with_header": False})
    generator.add(tick_function(model, coulomb=False))
    generator.add(tick_function(model, coulomb=True))
    source: str = generator.dump()
    return source + f"\n#define N_JOINTS {n}\n" + _WRAPPER


def structure_key(model: pin.Model) -> str:
    """Hash of what the compiled code depends on: the kinematic structure, gravity, this generator."""
    here = Path(__file__).resolve().parent
    return library_key(
        [
            repr(chain_structure(model)),
            repr(tuple(np.asarray(model.gravity.vector).tolist())),
            _GENERATOR_VERSION,
            (here / "fast.py").read_text(),
            (here / "casadi_dynamics.py").read_text(),
        ]
    )


@dataclass(frozen=True)
class TickLibrary:
    """A loaded compiled tick library.

    Attributes:
        path: The shared library.
        n: Number of joints.
        work_int, work_real: Sizes of casadi's integer and real work arrays.
    """

    path: Path
    n: int
    work_int: int
    work_real: int
    function: ctypes._CFuncPtr  # type: ignore[name-defined]


@functools.lru_cache(maxsize=16)
def _load(key: str, n: int, library_path: str) -> TickLibrary:
    library = ctypes.CDLL(library_path)
    sizes = [work_sizes(library, name) for name in ("pa10_tick", "pa10_tick_coulomb")]
    function = library.pa10_run_ticks
    function.argtypes = [ctypes.c_int, ctypes.c_int] + [ctypes.c_void_p] * 8
    function.restype = ctypes.c_int
    return TickLibrary(Path(library_path), n, max(1, *(s[2] for s in sizes)), max(1, *(s[3] for s in sizes)), function)


def load_tick_library(model: pin.Model) -> tuple[TickLibrary | None, str]:
    """The compiled tick library for ``model``'s structure (compiled on first use, then cached).

    Returns:
        ``(library, "")``, or ``(None, reason)`` when it cannot be had: an unsupported joint, no C compiler,
        or a failed compilation. Never raises for these.
    """
    try:
        key = structure_key(model)
    except UnsupportedModel as exc:
        return None, f"the model is not supported by the compiled engine ({exc})"
    target, reason = build_library("pa10_ticks", key, lambda: generate_source(model))
    if target is None:
        return None, reason
    try:
        return _load(key, model.nv, str(target)), ""
    except OSError as exc:
        return None, f"the compiled library could not be loaded ({exc})"


class CompiledTicks:
    """:class:`~pa10_tuning.emulator.ticks.TickEngine` running the ticks in the compiled library.

    Works with a :class:`RigidBodyPlant` (its model, friction and state) and the cabinet's drives. The compiled
    loop reads the state from, and writes it back into, the plant's and the drives' own arrays, so they hold
    what the reference engine would have left there (in place, where the reference binds new arrays). The
    arrays' addresses are looked up only when the arrays change (``ndarray.ctypes`` costs microseconds).
    """

    name = "fast"

    def __init__(self, library: TickLibrary) -> None:
        self.library = library
        n = library.n
        self._u = np.zeros(5 * n)
        self._iw = np.zeros(library.work_int, dtype=np.int64)
        self._w = np.zeros(library.work_real)
        self._p = np.zeros(parameter_count(n))
        self._fixed = tuple(int(a.ctypes.data) for a in (self._u, self._p, self._iw, self._w))
        self._key: tuple[int, int, float] | None = None
        self._coulomb = 0
        self._state: tuple[np.ndarray, ...] = ()
        self._addresses: tuple[int, ...] = ()

    def _bind(self, arrays: tuple[np.ndarray, ...]) -> tuple[int, ...]:
        n = self.library.n
        for array in arrays:
            if array.dtype != np.float64 or array.shape != (n,) or not array.flags.c_contiguous:
                raise TypeError(f"the compiled engine needs float64 state vectors of {n}: {array.dtype} {array.shape}")
            if not array.flags.writeable:
                raise TypeError("the compiled engine writes the state in place: the state arrays must be writeable")
        self._state = arrays
        self._addresses = tuple(int(a.ctypes.data) for a in arrays)
        return self._addresses

    def run(self, drives: DriveBank, plant: RigidBodyPlant, ticks: int, dt: float) -> None:  # type: ignore[override]
        """Run ``ticks`` ticks of length ``dt`` [s] in one compiled call."""
        key = (id(drives), id(plant), dt)
        if key != self._key:
            self._p[:] = tick_parameters(drives, plant, dt)
            self._coulomb = int(plant.has_coulomb)
            self._key = key
        integrator, applied = drives.tick_state()
        arrays = (plant.q, plant.qdot, integrator, applied)
        state = self._state
        if len(state) != 4 or any(a is not b for a, b in zip(arrays, state, strict=True)):
            if not plant.q.flags.writeable or not plant.qdot.flags.writeable:
                plant.q, plant.qdot = np.array(plant.q, dtype=float), np.array(plant.qdot, dtype=float)
                arrays = (plant.q, plant.qdot, integrator, applied)
            self._bind(arrays)
        self._u[:] = drives.tick_inputs
        status = self.library.function(ticks, self._coulomb, *self._addresses, *self._fixed)
        if status:
            raise RuntimeError(f"compiled tick function returned {status}")
