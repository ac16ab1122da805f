"""The drives of an arm: what its emulated servo drives run, read from the sidecar or derived by a stated rule.

A robot sidecar's ``drives:`` block (all keys optional)::

    drives:
      transport: generic                 # or arcnet-pa10 (the PA10 cabinet's ARCNET wire and count scale)
      tick_s: 0.0004                     # drive tick T [s] (alias velocity_loop_period_s)
      current_lag_s: 0.0001              # current-loop time constant [s] (alias current_loop_time_constant_s)
      velocity_kp_Nm_s_per_rad: [...]    # velocity-PI gains, n each; both or neither (then derived)
      velocity_ki_Nm_per_rad: [...]
      torque_limit_Nm: [...]             # where the drives saturate, n (default: the URDF's effort limits)
      speed_limit_rad_s: [...]           # largest speed target, n (default: the URDF's velocity limits)
      watchdog_public_doc_s: 0.006       # informational (the PA10's), not used here

The PA10 (transport ``arcnet-pa10``) keeps the emulator's defaults: :class:`DriveSettings()
<pa10_tuning.emulator.drives.DriveSettings>` and :class:`Scaling() <pa10_tuning.emulator.protocol.Scaling>`. For
any other arm the gains the sidecar does not give are derived (docs/drives.md): the joint inertias
``J_i(q) = M_ii(q)`` sampled over the joint-limit box give ``J_min,i``, ``J_max,i``; ``K_p,i = rho J_min,i / T``
(R1), ``K_i,i = z_i K_p,i`` with ``z_i = min(20 rad/s, K_p,i / (5 J_max,i))`` (R2), and the sampled velocity loop
is checked to have a gain margin >= 2 and a phase margin >= 45 deg at every sampled inertia extreme (R3), ``rho``
reduced by 0.8 per axis until it does.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, NamedTuple

import control
import numpy as np
import pinocchio as pin

from .emulator.drives import DriveSettings
from .emulator.protocol import S16_MAX, SPEED_COUNTS_PER_RAD_S, Scaling
from .errors import RobotModelError
from .robot import Robot, load_robot

#: The wires an arm's drives can sit behind: the PA10 cabinet's ARCNET, or the generic codec.
TRANSPORTS = ("arcnet-pa10", "generic")
#: What a field's value rests on.
PROVENANCES = ("sidecar", "urdf", "assumed", "emulator default (PA10)")
#: The fields :attr:`ArmDrives.provenance` describes.
PROVENANCE_FIELDS = ("velocity_kp", "velocity_ki", "tick", "current_lag", "torque_limit", "speed_limit", "transport")

#: Stated default drive tick T [s] (the PA10's, chapter section 4.1) for arms whose sidecar gives none.
DEFAULT_TICK_S = 0.0004
#: Stated default current-loop time constant [s] (the PA10's, chapter section 4.1).
DEFAULT_CURRENT_LAG_S = 0.0001
#: Starting crossover ratio rho = K_p T / J_min (the PA10's axis 7 has 0.14), docs/drives.md (R1).
CROSSOVER_RATIO_START = 0.15
#: Factor applied to rho while an axis misses its margins, and the floor below which the rule gives up.
CROSSOVER_RATIO_STEP = 0.8
CROSSOVER_RATIO_FLOOR = 0.01
#: Upper bound of the integral zero K_i / K_p [rad/s] (the PA10's), and its fraction of the slowest crossover (R2).
INTEGRAL_ZERO_MAX_RAD_S = 20.0
INTEGRAL_ZERO_FRACTION = 0.2
#: Margins the derived gains must have at both inertia extremes (R3).
GAIN_MARGIN_MIN = 2.0
PHASE_MARGIN_MIN_DEG = 45.0
#: Inertias checked between the extremes (log-spaced; one: their geometric mean), a guard against a miss between.
_INTERIOR_CHECKS = 1
#: The ARCNET speed field saturates at int16 counts: the PA10 drives' speed limit [rad/s].
ARCNET_SPEED_LIMIT_RAD_S = S16_MAX / SPEED_COUNTS_PER_RAD_S

_ALIASES = {"tick_s": "velocity_loop_period_s", "current_lag_s": "current_loop_time_constant_s"}
_KEYS = (
    "transport",
    "tick_s",
    "velocity_loop_period_s",
    "current_lag_s",
    "current_loop_time_constant_s",
    "velocity_kp_Nm_s_per_rad",
    "velocity_ki_Nm_per_rad",
    "torque_limit_Nm",
    "speed_limit_rad_s",
    "watchdog_public_doc_s",
    "torque_mode_period_s",
)


def _readonly(values: Any) -> np.ndarray:
    array = np.array(values, dtype=float)
    array.setflags(write=False)
    return array


class LoopMargins(NamedTuple):
    """Stability margins of one sampled velocity loop, as :func:`control.stability_margins` returns them.

    Attributes:
        gain_margin: Factor on the loop gain that reaches instability [1] (inf: none).
        phase_margin_deg: Phase margin at the gain crossover [deg] (inf: no crossover).
        crossover_rad_s: Gain-crossover frequency [rad/s] (nan: none).
        stable: True when every closed-loop pole lies strictly inside the unit circle.
    """

    gain_margin: float
    phase_margin_deg: float
    crossover_rad_s: float
    stable: bool

    def meets(self, gain_margin: float = GAIN_MARGIN_MIN, phase_margin_deg: float = PHASE_MARGIN_MIN_DEG) -> bool:
        """True when the loop is stable with at least these margins."""
        return self.stable and self.gain_margin >= gain_margin and self.phase_margin_deg >= phase_margin_deg


def velocity_loop(
    inertia_kg_m2: float, kp_Nm_s_per_rad: float, ki_Nm_per_rad: float, tick_s: float, current_lag_s: float | None
) -> control.TransferFunction:
    """The sampled open velocity loop of one drive, ``L(z) = C(z) z^-1 G_c(z) P(z)`` (docs/drives.md, R3).

    ``P(z)``: the joint ``1 / (J s)`` with a zero-order hold at T; ``z^-1``: one tick of computation delay;
    ``G_c(z)``: the current lag ``1 / (T_c s + 1)`` with a zero-order hold at T (1 when None); ``C(z) = K_p +
    K_i T z / (z - 1)``: the PI as :meth:`~pa10_tuning.emulator.drives.DriveBank.step` runs it (``I += K_i e dt``,
    then ``u = K_p e + I``).

    Args:
        inertia_kg_m2: Joint inertia J [kg m^2].
        kp_Nm_s_per_rad, ki_Nm_per_rad: PI gains [N m s/rad], [N m/rad].
        tick_s: Drive tick T [s].
        current_lag_s: Current-loop time constant T_c [s], or None.
    """
    # The zero-order-hold equivalents in closed form: ZOH{1/(J s)} = T / (J (z - 1)) and
    # ZOH{1/(T_c s + 1)} = (1 - a) / (z - a) with a = exp(-T / T_c) (c2d(..., "zoh") gives the same, slower).
    a = 0.0 if current_lag_s is None else math.exp(-tick_s / current_lag_s)
    lag_gain = 1.0 if current_lag_s is None else 1.0 - a
    kp, ki, t = kp_Nm_s_per_rad, ki_Nm_per_rad, tick_s
    numerator = np.array([kp + ki * t, -kp]) * (t * lag_gain)  # C(z) (z - 1) = (K_p + K_i T) z - K_p
    denominator = np.polymul(np.polymul([inertia_kg_m2, 0.0], [1.0, -1.0]), [1.0, -1.0])  # J z (z - 1)^2
    if current_lag_s is not None:
        denominator = np.polymul(denominator, [1.0, -a])
    return control.tf(numerator, denominator, tick_s)


def loop_margins(loop: control.TransferFunction) -> LoopMargins:
    """Gain and phase margins, crossover and closed-loop stability of an open loop (unity negative feedback).

    The margins are python-control's polynomial method: on the shipped arms' loops it agrees with its
    frequency-response method within 0.03 % and runs some 30 times faster.
    """
    with warnings.catch_warnings():
        # python-control warns that the polynomial method may be inaccurate (see above).
        warnings.simplefilter("ignore", UserWarning)
        gm, pm, _, _, wgc, _ = control.stability_margins(loop, method="poly")
    poles = control.feedback(loop, 1).poles()
    stable = bool(np.all(np.abs(poles) < 1.0))
    nan = float("nan")
    return LoopMargins(
        gain_margin=float(gm) if gm is not None and not np.isnan(gm) else math.inf,
        phase_margin_deg=float(pm) if pm is not None and not np.isnan(pm) else math.inf,
        crossover_rad_s=float(wgc) if wgc is not None and not np.isnan(wgc) else nan,
        stable=stable,
    )


@dataclass(frozen=True, eq=False)
class DriveRule:
    """How the gains of an arm's drives were derived (docs/drives.md, R1-R3).

    Attributes:
        inertia_min_kg_m2, inertia_max_kg_m2: Sampled extremes of ``J_i(q) = M_ii(q)`` over D_q [kg m^2], (n,).
        crossover_ratio: rho per axis, ``K_p T / J_min`` after any reduction [1], (n,) (R1).
        crossover_ratio_start: The starting rho [1].
        integral_zero_rad_s: ``z_i = K_i / K_p`` [rad/s], (n,) (R2).
        velocity_kp_Nm_s_per_rad, velocity_ki_Nm_per_rad: The derived gains, (n,).
        gain_margin_at_min, phase_margin_deg_at_min, crossover_rad_s_at_min: Margins of the sampled loop at
            J_min per axis [1], [deg], [rad/s], (n,).
        gain_margin_at_max, phase_margin_deg_at_max, crossover_rad_s_at_max: The same at J_max.
        gain_margin_required, phase_margin_deg_required: What was required at both extremes.
        tick_s, current_lag_s: The T and T_c the loop was checked with [s].
        samples: Configurations sampled.
        seed: Seed of the uniform draw.
        domain: The configuration domain, in words.
    """

    inertia_min_kg_m2: np.ndarray
    inertia_max_kg_m2: np.ndarray
    crossover_ratio: np.ndarray
    integral_zero_rad_s: np.ndarray
    velocity_kp_Nm_s_per_rad: np.ndarray
    velocity_ki_Nm_per_rad: np.ndarray
    gain_margin_at_min: np.ndarray
    phase_margin_deg_at_min: np.ndarray
    crossover_rad_s_at_min: np.ndarray
    gain_margin_at_max: np.ndarray
    phase_margin_deg_at_max: np.ndarray
    crossover_rad_s_at_max: np.ndarray
    tick_s: float
    current_lag_s: float | None
    samples: int
    seed: int
    domain: str
    crossover_ratio_start: float = CROSSOVER_RATIO_START
    gain_margin_required: float = GAIN_MARGIN_MIN
    phase_margin_deg_required: float = PHASE_MARGIN_MIN_DEG

    def __post_init__(self) -> None:
        for name in _RULE_ARRAYS:
            object.__setattr__(self, name, _readonly(getattr(self, name)))

    @property
    def n_axes(self) -> int:
        """Number of axes n."""
        return int(self.inertia_min_kg_m2.size)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready mapping, units in the keys (inf margins as None)."""
        document: dict[str, Any] = {name: _json_list(getattr(self, name)) for name in _RULE_ARRAYS}
        document.update(
            crossover_ratio_start=self.crossover_ratio_start,
            gain_margin_required=self.gain_margin_required,
            phase_margin_deg_required=self.phase_margin_deg_required,
            tick_s=self.tick_s,
            current_lag_s=self.current_lag_s,
            samples=self.samples,
            seed=self.seed,
            domain=self.domain,
        )
        return document


_RULE_ARRAYS = (
    "inertia_min_kg_m2",
    "inertia_max_kg_m2",
    "crossover_ratio",
    "integral_zero_rad_s",
    "velocity_kp_Nm_s_per_rad",
    "velocity_ki_Nm_per_rad",
    "gain_margin_at_min",
    "phase_margin_deg_at_min",
    "crossover_rad_s_at_min",
    "gain_margin_at_max",
    "phase_margin_deg_at_max",
    "crossover_rad_s_at_max",
)


def _json_list(array: np.ndarray) -> list[float | None]:
    return [float(v) if math.isfinite(v) else None for v in array.tolist()]


@dataclass(frozen=True, eq=False)
class ArmDrives:
    """The n drives of an arm: their settings, limits and transport, and what each rests on.

    Attributes:
        settings: What the emulated drives run (tick, PI gains, current lag, speed limit), n axes.
        torque_limit_Nm: Where the drives saturate [N m], (n,), read-only (4096 counts of :meth:`scaling`).
        speed_limit_rad_s: Largest speed target [rad/s], (n,), read-only.
        transport: One of :data:`TRANSPORTS`.
        provenance: Per field of :data:`PROVENANCE_FIELDS`, one of :data:`PROVENANCES`.
        rule: The derivation, when the gains were derived; None when the sidecar (or the PA10 default) gives them.
        gear_ratio: Gear ratio per axis [1], (n,), the sidecar's (the PA10's 50; None: 1 on every axis):
            :meth:`scaling`'s rated motor torque is ``torque_limit / gear_ratio``.
        robot_name: The arm's name, for :meth:`describe`.
        torque_mode_period_s: The period of the controller's torque frames in torque mode (case A: the PI runs in
            the controller at it, the RMRC at its own period) [s], a whole number of ticks; None: the RMRC's period
            (the chapter's 10 ms on the PA10). From the sidecar's ``drives.torque_mode_period_s``.
    """

    settings: DriveSettings
    torque_limit_Nm: np.ndarray
    speed_limit_rad_s: np.ndarray
    transport: str
    provenance: Mapping[str, str]
    rule: DriveRule | None = None
    gear_ratio: np.ndarray | None = None
    robot_name: str = ""
    torque_mode_period_s: float | None = None

    def __post_init__(self) -> None:
        n = self.settings.n_axes
        for name in ("torque_limit_Nm", "speed_limit_rad_s", "gear_ratio"):
            value = getattr(self, name)
            array = np.ones(n) if value is None else np.array(value, dtype=float)
            if array.shape != (n,) or not np.all(np.isfinite(array)) or np.any(array <= 0):
                raise RobotModelError(f"drives.{name}", array.tolist(), f"{n} positive finite numbers, one per axis")
            object.__setattr__(self, name, _readonly(array))
        if self.transport not in TRANSPORTS:
            raise RobotModelError("drives.transport", self.transport, f"one of {', '.join(TRANSPORTS)}")
        period = self.torque_mode_period_s
        if period is not None:
            ticks = round(period / self.settings.velocity_period_s)
            if ticks < 1 or abs(ticks * self.settings.velocity_period_s - period) > 1e-9:
                tick = self.settings.velocity_period_s
                raise RobotModelError(
                    "drives.torque_mode_period_s", period, f"a whole number of the drives' {tick:g} s ticks"
                )
        if self.transport == "arcnet-pa10" and n != 7:
            raise RobotModelError("drives.transport", self.transport, f"generic (arcnet-pa10 carries 7 axes; n = {n})")
        provenance = dict(self.provenance)
        if set(provenance) != set(PROVENANCE_FIELDS) or any(v not in PROVENANCES for v in provenance.values()):
            raise RobotModelError(
                "drives.provenance", provenance, f"a value among {PROVENANCES} for each of {PROVENANCE_FIELDS}"
            )
        ordered = {name: provenance[name] for name in PROVENANCE_FIELDS}
        object.__setattr__(self, "provenance", MappingProxyType(ordered))

    @property
    def n_axes(self) -> int:
        """Number of axes n."""
        return self.settings.n_axes

    @property
    def assumed(self) -> bool:
        """True when a gain was derived by the rule rather than given."""
        return self.provenance["velocity_kp"] == "assumed" or self.provenance["velocity_ki"] == "assumed"

    def scaling(self) -> Scaling:
        """The count scaling of the drives: 4096 torque counts = :attr:`torque_limit_Nm`.

        The PA10 with the emulator's torque limit gets ``Scaling()`` itself (the ARCNET scale, rated motor torque
        x gear 50); any other arm ``Scaling(torque_limit / gear_ratio, gear_ratio)``.
        """
        cached = self.__dict__.get("_scaling")
        if cached is not None:  # built once per arm: simulate and its engines ask for it per run
            return cached
        if self.provenance["torque_limit"] == "emulator default (PA10)":
            scaling = Scaling()
        else:
            gear = (
                np.ones(self.n_axes) if self.gear_ratio is None else self.gear_ratio
            )  # None only before __post_init__
            rated = self.torque_limit_Nm / gear
            scaling = Scaling(rated_motor_torque_Nm=tuple(rated.tolist()), gear_ratio=tuple(gear.tolist()))
        object.__setattr__(self, "_scaling", scaling)
        return scaling

    def describe(self) -> str:
        """A paragraph for the report: the transport, tick, lag, gains and limits, what each rests on, and the rule."""
        s = self.settings
        p = self.provenance
        who = f"The drives of {self.robot_name}" if self.robot_name else "The drives"
        wire = (
            "behind the PA10 cabinet's ARCNET wire with its count scale"
            if self.transport == "arcnet-pa10"
            else "behind the generic wire"
        )
        lag = "no current-loop lag" if s.current_lag_s is None else f"a {s.current_lag_s * 1e6:g} µs current-loop lag"
        parts = [
            f"{who} ({self.n_axes} axes, transport {self.transport}, {_said(p['transport'])}) sit {wire}: "
            f"a velocity PI at a {s.velocity_period_s * 1e6:g} µs tick ({_said(p['tick'])}) with {lag} "
            f"({_said(p['current_lag'])}); "
            f"torque limits {_numbers(self.torque_limit_Nm)} N m ({_said(p['torque_limit'])}), speed limits "
            f"{_numbers(self.speed_limit_rad_s)} rad/s ({_said(p['speed_limit'])})."
        ]
        kp, ki = _numbers(s.velocity_kp_Nm_s_per_rad), _numbers(s.velocity_ki_Nm_per_rad)
        gains = f"K_p = {kp} N m s/rad and K_i = {ki} N m/rad"
        rule = self.rule
        if rule is not None:
            ratio = rule.crossover_ratio
            same = bool(np.all(ratio == ratio[0]))
            rho = f"rho = {ratio[0]:.3g} on every axis" if same else f"rho = {_numbers(ratio)} per axis"
            parts.append(
                f"The gains are assumed, derived by the rule of docs/drives.md: the joint inertias J_i(q) = M_ii(q), "
                f"sampled at {rule.samples} configurations of {rule.domain} (the URDF's position limits, seed "
                f"{rule.seed}), span J_min = {_numbers(rule.inertia_min_kg_m2)} to J_max = "
                f"{_numbers(rule.inertia_max_kg_m2)} kg m²; K_p = rho J_min / T with {rho}, K_i = z K_p with the "
                f"integral zero z = min(20 rad/s, K_p / (5 J_max)) = {_numbers(rule.integral_zero_rad_s)} rad/s, "
                f"giving {gains}. The sampled loop (zero-order-held joint, one tick of computation delay, the "
                f"current lag) then has gain margins of at least "
                f"{_lowest(rule.gain_margin_at_min, rule.gain_margin_at_max):.3g} and phase margins of at least "
                f"{_lowest(rule.phase_margin_deg_at_min, rule.phase_margin_deg_at_max):.1f}° at both inertia extremes "
                f"(required: {rule.gain_margin_required:g} and {rule.phase_margin_deg_required:g}°); they are not the "
                f"vendor's drive gains."
            )
        elif p["velocity_kp"] == "emulator default (PA10)":
            parts.append(
                f"The gains are the emulator's defaults for the PA10, {gains}: this emulator's choice, not MHI data "
                f"(the PA10 drives' gains are not public; docs/drives.md checks them against the rule)."
            )
        else:
            parts.append(f"The gains are the sidecar's, {gains}.")
        if self.torque_mode_period_s is not None:
            parts.append(
                f"In torque mode the controller sends a torque frame every {self.torque_mode_period_s * 1e3:g} ms "
                "(the sidecar's torque_mode_period_s): the torque-mode PI runs at that period, the RMRC at its own."
            )
        return " ".join(parts)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready mapping for gain and result files, units in the keys."""
        s = self.settings
        return {
            "transport": self.transport,
            "n_axes": self.n_axes,
            "tick_s": s.velocity_period_s,
            "current_lag_s": s.current_lag_s,
            "velocity_kp_Nm_s_per_rad": list(s.velocity_kp_Nm_s_per_rad),
            "velocity_ki_Nm_per_rad": list(s.velocity_ki_Nm_per_rad),
            "torque_limit_Nm": self.torque_limit_Nm.tolist(),
            "speed_limit_rad_s": self.speed_limit_rad_s.tolist(),
            "gear_ratio": None if self.gear_ratio is None else self.gear_ratio.tolist(),
            "provenance": dict(self.provenance),
            "assumed": self.assumed,
            "rule": None if self.rule is None else self.rule.as_dict(),
            "torque_mode_period_s": self.torque_mode_period_s,
        }


def _said(provenance: str) -> str:
    return {"sidecar": "from the sidecar", "urdf": "from the URDF"}.get(provenance, provenance)


def _numbers(values: Any) -> str:
    return "/".join(f"{v:.3g}" for v in np.asarray(values, dtype=float).tolist())


def _lowest(*arrays: np.ndarray) -> float:
    return float(np.min(np.concatenate(arrays)))


# --- Reading the sidecar's block ------------------------------------------------------------------------------


class _Block:
    """The sidecar's ``drives`` mapping with its field names for error messages."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.n = robot.n_joints
        self.where = f"{robot.sidecar_path}: drives" if robot.sidecar_path is not None else "drives"
        self.data = dict(robot.drives)
        for key, value in self.data.items():
            if key not in _KEYS:
                raise RobotModelError(self.field(str(key)), value, f"a known key of drives ({', '.join(_KEYS)})")
        for name, alias in _ALIASES.items():
            if name in self.data and alias in self.data:
                raise RobotModelError(
                    self.field(alias), self.data[alias], f"absent, since {name} is given (one of the two)"
                )

    def field(self, key: str) -> str:
        return f"{self.where}.{key}"

    def has(self, key: str) -> bool:
        alias = _ALIASES.get(key)
        return key in self.data or (alias is not None and alias in self.data)

    def _raw(self, key: str) -> tuple[str, Any]:
        alias = _ALIASES.get(key)
        if alias is not None and alias in self.data:
            return alias, self.data[alias]
        return key, self.data[key]

    def period(self, key: str, allow_none: bool = False) -> float | None:
        name, value = self._raw(key)
        if value is None and allow_none:
            return None
        if isinstance(value, bool) or not isinstance(value, int | float) or not (math.isfinite(value) and value > 0):
            valid = "a positive time [s]" + (" or null (none)" if allow_none else "")
            raise RobotModelError(self.field(name), value, valid)
        return float(value)

    def vector(self, key: str, positive: bool) -> np.ndarray:
        name, value = self._raw(key)
        kind = "positive" if positive else "non-negative"
        valid = f"a list of {self.n} {kind} finite numbers, one per joint"
        if not isinstance(value, list | tuple) or any(isinstance(v, bool) for v in value):
            raise RobotModelError(self.field(name), value, valid)
        try:
            array = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise RobotModelError(self.field(name), value, valid) from None
        bad = array <= 0 if positive else array < 0
        if array.shape != (self.n,) or not np.all(np.isfinite(array)) or np.any(bad):
            raise RobotModelError(self.field(name), value, valid)
        return array

    def transport(self) -> tuple[str, str]:
        if "transport" in self.data:
            value = self.data["transport"]
            if value not in TRANSPORTS:
                raise RobotModelError(self.field("transport"), value, f"one of {', '.join(TRANSPORTS)}")
            if value == "arcnet-pa10" and self.n != 7:
                raise RobotModelError(
                    self.field("transport"),
                    value,
                    f"generic (arcnet-pa10 carries exactly 7 axes; this arm has {self.n})",
                )
            return str(value), "sidecar"
        if self.robot.name.lower().startswith("pa10") and self.n == 7:
            return "arcnet-pa10", "emulator default (PA10)"
        return "generic", "assumed"


def _urdf_limit(robot: Robot, values: np.ndarray, key: str, what: str) -> np.ndarray:
    if values.shape != (robot.n_joints,) or not np.all(np.isfinite(values)) or np.any(values <= 0):
        where = f"{robot.sidecar_path}: drives" if robot.sidecar_path is not None else "drives"
        raise RobotModelError(
            f"{robot.urdf_path.name}: {what}",
            values.tolist(),
            f"positive finite limits in the URDF, or {where}.{key} in the sidecar",
        )
    return values


# --- The rule ---------------------------------------------------------------------------------------------------


def joint_inertia_range(robot: Robot, *, samples: int = 2000, seed: int = 0) -> tuple[np.ndarray, np.ndarray, str]:
    """Sampled extremes of the joint inertias ``J_i(q) = M_ii(q)`` over the joint-limit box (docs/drives.md, R0).

    ``M(q)`` is Pinocchio's CRBA on ``robot.model``, which includes the rotor inertias (``model.armature``).

    Args:
        robot: The arm.
        samples: Configurations drawn uniformly in ``[lower_limit_rad, upper_limit_rad]`` (infinite limits: ±pi).
        seed: Seed of the draw.

    Returns:
        ``(J_min, J_max, domain)``: (n,) [kg m^2] each, and the domain in words.
    """
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise RobotModelError("samples", samples, "a positive number of configurations")
    lower = np.where(np.isfinite(robot.lower_limit_rad), robot.lower_limit_rad, -math.pi)
    upper = np.where(np.isfinite(robot.upper_limit_rad), robot.upper_limit_rad, math.pi)
    rng = np.random.default_rng(seed)
    configurations = rng.uniform(lower, upper, size=(samples, robot.n_joints))
    model = robot.model
    data = model.createData()
    diagonals = np.empty_like(configurations)
    try:
        for k, q in enumerate(configurations):
            diagonals[k] = np.diag(pin.crba(model, data, q))
    except (RuntimeError, ValueError) as exc:
        raise RobotModelError("robot.model", robot.name, f"a model whose CRBA Pinocchio evaluates ({exc})") from exc
    domain = "the joint-limit box D_q"
    return diagonals.min(axis=0), diagonals.max(axis=0), domain


def derive_drive_rule(
    robot: Robot,
    *,
    tick_s: float = DEFAULT_TICK_S,
    current_lag_s: float | None = DEFAULT_CURRENT_LAG_S,
    samples: int = 2000,
    seed: int = 0,
) -> DriveRule:
    """Derive velocity-PI gains for every joint of ``robot`` by the rule of docs/drives.md (R1-R3).

    Per axis: ``K_p = rho J_min / T`` (R1) with rho from 0.15, ``K_i = z K_p`` with
    ``z = min(20 rad/s, K_p / (5 J_max))`` (R2); the sampled loop of :func:`velocity_loop` must be stable with
    gain margin >= 2 and phase margin >= 45 deg at J_min, J_max and their geometric mean (R3), else
    rho is multiplied by 0.8 and the axis tried again, down to rho = 0.01.

    Raises:
        RobotModelError: a joint has no inertia, or an axis misses the margins at the floor.
    """
    j_min, j_max, domain = joint_inertia_range(robot, samples=samples, seed=seed)
    n = robot.n_joints
    for i in range(n):
        if not (j_min[i] > 0 and math.isfinite(j_max[i])):
            raise RobotModelError(
                f"{robot.name}: joint {robot.joint_names[i]} inertia",
                float(j_min[i]),
                "a positive joint inertia M_ii(q) [kg m^2] (give armature_kg_m2 in the sidecar)",
            )
    columns: dict[str, list[float]] = {name: [] for name in _RULE_ARRAYS[2:]}
    for i in range(n):
        rho = CROSSOVER_RATIO_START
        while True:
            kp = rho * j_min[i] / tick_s  # R1
            zero = min(INTEGRAL_ZERO_MAX_RAD_S, INTEGRAL_ZERO_FRACTION * kp / j_max[i])  # R2
            ki = zero * kp
            inertias = np.geomspace(j_min[i], j_max[i], _INTERIOR_CHECKS + 2) if j_max[i] > j_min[i] else [j_min[i]]
            margins: list[LoopMargins] = []
            for inertia in inertias:  # R3, stopping at the first miss
                margins.append(loop_margins(velocity_loop(float(inertia), kp, ki, tick_s, current_lag_s)))
                if not margins[-1].meets():
                    break
            if len(margins) == len(inertias) and margins[-1].meets():
                break
            rho *= CROSSOVER_RATIO_STEP
            if rho < CROSSOVER_RATIO_FLOOR:
                worst = min(margins, key=lambda m: (m.stable, m.gain_margin / GAIN_MARGIN_MIN))
                raise RobotModelError(
                    f"{robot.name}: drives of joint {robot.joint_names[i]}",
                    f"GM {worst.gain_margin:.3g}, PM {worst.phase_margin_deg:.3g} deg",
                    f"gain margin >= {GAIN_MARGIN_MIN:g} and phase margin >= {PHASE_MARGIN_MIN_DEG:g} deg with "
                    f"K_p T / J_min >= {CROSSOVER_RATIO_FLOOR:g} (give velocity_kp_Nm_s_per_rad and "
                    "velocity_ki_Nm_per_rad in the sidecar's drives block)",
                )
        at_min, at_max = margins[0], margins[-1]
        for name, value in (
            ("crossover_ratio", rho),
            ("integral_zero_rad_s", zero),
            ("velocity_kp_Nm_s_per_rad", kp),
            ("velocity_ki_Nm_per_rad", ki),
            ("gain_margin_at_min", at_min.gain_margin),
            ("phase_margin_deg_at_min", at_min.phase_margin_deg),
            ("crossover_rad_s_at_min", at_min.crossover_rad_s),
            ("gain_margin_at_max", at_max.gain_margin),
            ("phase_margin_deg_at_max", at_max.phase_margin_deg),
            ("crossover_rad_s_at_max", at_max.crossover_rad_s),
        ):
            columns[name].append(float(value))
    arrays = {name: np.array(values) for name, values in columns.items()}
    return DriveRule(
        inertia_min_kg_m2=j_min,
        inertia_max_kg_m2=j_max,
        crossover_ratio=arrays["crossover_ratio"],
        integral_zero_rad_s=arrays["integral_zero_rad_s"],
        velocity_kp_Nm_s_per_rad=arrays["velocity_kp_Nm_s_per_rad"],
        velocity_ki_Nm_per_rad=arrays["velocity_ki_Nm_per_rad"],
        gain_margin_at_min=arrays["gain_margin_at_min"],
        phase_margin_deg_at_min=arrays["phase_margin_deg_at_min"],
        crossover_rad_s_at_min=arrays["crossover_rad_s_at_min"],
        gain_margin_at_max=arrays["gain_margin_at_max"],
        phase_margin_deg_at_max=arrays["phase_margin_deg_at_max"],
        crossover_rad_s_at_max=arrays["crossover_rad_s_at_max"],
        tick_s=float(tick_s),
        current_lag_s=None if current_lag_s is None else float(current_lag_s),
        samples=samples,
        seed=seed,
        domain=domain,
    )


# --- The drives of an arm -----------------------------------------------------------------------------------------

_CACHE: dict[tuple[str, str, int, int, str, str], ArmDrives] = {}
_CACHE_SIZE = 32


def _nominal(robot: Robot) -> Robot:
    """The arm as its files describe it: a perturbed copy (other masses, inertias, a payload) keeps the files' hash
    and is given the drives of its nominal arm, which are hardware: they do not change with what the arm carries."""
    try:
        nominal = load_robot(robot.spec, tip_frame=robot.tip_frame)
    except RobotModelError:
        return robot
    if nominal.model_hash != robot.model_hash:
        return robot
    return dataclasses.replace(nominal, drives=robot.drives, name=robot.name)  # a drives block given in code: kept


def arm_drives(robot: Robot, *, samples: int = 2000, seed: int = 0) -> ArmDrives:
    """The drives of ``robot``: its sidecar's ``drives`` block, the PA10's defaults, or the rule of docs/drives.md.

    The drives are those of the arm its files describe (:func:`_nominal`): a perturbed copy of the arm, as a
    campaign or the certificate's perturbed arms make, has the same drives. Cached per files' hash, tip frame,
    ``samples`` and ``seed``.

    Args:
        robot: The arm.
        samples: Configurations sampled for the inertia range when gains are derived.
        seed: Seed of that draw.

    Raises:
        RobotModelError: a value of the block is invalid (the message names the field, the value and what is
            valid), or the rule cannot meet its margins.
    """
    key = (
        robot.model_hash,
        robot.tip_frame,
        samples,
        seed,
        repr(sorted((str(k), repr(v)) for k, v in robot.drives.items())),
        robot.name,
    )
    cached = _CACHE.get(key)
    if cached is None:
        cached = _build(_nominal(robot), samples=samples, seed=seed)
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = cached
    return cached


def _build(robot: Robot, *, samples: int, seed: int) -> ArmDrives:
    block = _Block(robot)
    transport, transport_from = block.transport()
    pa10 = transport == "arcnet-pa10"
    default = DriveSettings() if pa10 else None
    unstated = "emulator default (PA10)" if pa10 else "assumed"
    provenance = {"transport": transport_from}

    if block.has("tick_s"):
        tick = block.period("tick_s")
        provenance["tick"] = "sidecar"
    else:
        tick = default.velocity_period_s if default is not None else DEFAULT_TICK_S
        provenance["tick"] = unstated
    assert tick is not None
    if block.has("current_lag_s"):
        lag = block.period("current_lag_s", allow_none=True)
        provenance["current_lag"] = "sidecar"
    else:
        lag = default.current_lag_s if default is not None else DEFAULT_CURRENT_LAG_S
        provenance["current_lag"] = unstated

    given = [k for k in ("velocity_kp_Nm_s_per_rad", "velocity_ki_Nm_per_rad") if k in block.data]
    rule: DriveRule | None = None
    if len(given) == 1:
        other = ({"velocity_kp_Nm_s_per_rad", "velocity_ki_Nm_per_rad"} - set(given)).pop()
        raise RobotModelError(
            block.field(other), None, f"a list of {block.n} gains given with {given[0]} (or neither, to derive both)"
        )
    if given:
        kp = block.vector("velocity_kp_Nm_s_per_rad", positive=False)
        ki = block.vector("velocity_ki_Nm_per_rad", positive=False)
        provenance["velocity_kp"] = provenance["velocity_ki"] = "sidecar"
    elif default is not None:
        kp = np.array(default.velocity_kp_Nm_s_per_rad)
        ki = np.array(default.velocity_ki_Nm_per_rad)
        provenance["velocity_kp"] = provenance["velocity_ki"] = "emulator default (PA10)"
    else:
        rule = derive_drive_rule(robot, tick_s=tick, current_lag_s=lag, samples=samples, seed=seed)
        kp, ki = np.array(rule.velocity_kp_Nm_s_per_rad), np.array(rule.velocity_ki_Nm_per_rad)
        provenance["velocity_kp"] = provenance["velocity_ki"] = "assumed"

    if block.has("torque_limit_Nm"):
        torque = block.vector("torque_limit_Nm", positive=True)
        provenance["torque_limit"] = "sidecar"
    elif pa10:
        torque = np.array(Scaling().effort_limit_Nm)
        provenance["torque_limit"] = "emulator default (PA10)"
    else:
        torque = _urdf_limit(robot, np.array(robot.effort_limit_Nm), "torque_limit_Nm", "effort limits")
        provenance["torque_limit"] = "urdf"

    speed_setting: tuple[float, ...] | None
    if block.has("speed_limit_rad_s"):
        speed = block.vector("speed_limit_rad_s", positive=True)
        speed_setting = tuple(speed.tolist())
        provenance["speed_limit"] = "sidecar"
    elif pa10:
        speed = np.full(block.n, ARCNET_SPEED_LIMIT_RAD_S)  # the wire's int16 speed counts, DriveSettings' None
        speed_setting = None
        provenance["speed_limit"] = "emulator default (PA10)"
    else:
        speed = _urdf_limit(robot, np.array(robot.velocity_limit_rad_s), "speed_limit_rad_s", "velocity limits")
        speed_setting = tuple(speed.tolist())
        provenance["speed_limit"] = "urdf"

    settings = DriveSettings(
        velocity_period_s=tick,
        velocity_kp_Nm_s_per_rad=tuple(kp.tolist()),
        velocity_ki_Nm_per_rad=tuple(ki.tolist()),
        current_lag_s=lag,
        speed_limit_rad_s=speed_setting,
    )
    gear = robot.gear_ratio if robot.gear_ratio is not None else (Scaling().gear_ratio if pa10 else np.ones(block.n))
    return ArmDrives(
        settings=settings,
        torque_limit_Nm=torque,
        speed_limit_rad_s=speed,
        transport=transport,
        provenance=provenance,
        rule=rule,
        gear_ratio=np.array(gear, dtype=float),
        robot_name=robot.name,
        torque_mode_period_s=block.period("torque_mode_period_s") if block.has("torque_mode_period_s") else None,
    )


__all__ = [
    "TRANSPORTS",
    "ArmDrives",
    "DriveRule",
    "LoopMargins",
    "arm_drives",
    "derive_drive_rule",
    "joint_inertia_range",
    "loop_margins",
    "velocity_loop",
]
