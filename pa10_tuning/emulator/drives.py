"""The n servo drives inside the cabinet (seven on the PA10): velocity PI, torque mode, current lag, brakes, alarms.

Each drive runs at its own sampling period ``velocity_period_s`` (400 µs by default). Once per drive tick the
cabinet calls :meth:`DriveBank.compute_torque` with the measured joint velocities; the torque it returns is
held over the tick (zero-order hold) while the plant integrates.

Per axis, the latest 'C' status word (docs/arcnet.md §2.4) selects:

* brake bit 0x0001 set: the joint is held by its brake and the command is ignored (§5.7), torque 0;
* servo bit 0x0002 clear: servo power off, torque 0 (§5.7);
* torque bit 0x0004 set: torque mode: the commanded counts, clamped to ±4096, times the count scale (§2.5);
* otherwise velocity mode: the drive's digital velocity PI tracks the commanded speed (§2.5), clipped to the
  axis's speed limit when the settings give one.

An axis with an alarm code (§2.7) behaves as braked and servo off whatever the command says.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .errors import SettingsError
from .protocol import (
    ALARM_CODE_SHIFT,
    BRAKE,
    MAX_AXES,
    POWER_OFF,
    SERVO_ON,
    SPEED_COUNTS_PER_RAD_S,
    TORQUE_COUNTS_AT_RATED,
    TORQUE_MODE,
    U8_MAX,
    Scaling,
)

#: Velocity-PI proportional gains, this emulator's choice [N m s/rad].
DEFAULT_VELOCITY_KP_NM_S_PER_RAD = (240.0, 240.0, 60.0, 60.0, 3.0, 3.0, 2.0)
#: Velocity-PI integral gains, 20 x the proportional gains [N m/rad].
DEFAULT_VELOCITY_KI_NM_PER_RAD = tuple(20.0 * kp for kp in DEFAULT_VELOCITY_KP_NM_S_PER_RAD)


@dataclass(frozen=True)
class DriveSettings:
    """Settings of the n servo drives (n = the length of the gain tuples; the defaults are the PA10's seven).

    The gains of the PA10 drives' internal velocity loop are not public (nothing in docs/arcnet.md §0's
    sources gives them). The defaults are **this emulator's choice, not MHI data**: plausible values picked
    so that the sampled loop is stable and well damped over the PA10's joint inertias, about 0.0058 kg m²
    (axis 7) to about 7 kg m² (axis 1, arm stretched). With ``J`` the joint inertia, the loop crosses over
    near ``Kp / J``: about 34 rad/s for axis 1 at 7 kg m², about 350 rad/s for axis 7 at 0.0058 kg m². The
    PI sampled at T = 400 µs with a full one-sample computation delay on ``J q̈ = τ`` stays stable while
    ``Kp T / J`` is below about 1 (eigenvalues of the sampled loop), i.e. for J above 0.096 kg m² (axes 1-2),
    0.024 (axes 3-4), 0.0012 (axes 5-6) and 0.0008 kg m² (axis 7), below the inertias those joints see.
    The integral zero at ``Ki / Kp = 20`` rad/s lies below every crossover, so the phase margin stays large.

    Attributes:
        velocity_period_s: Sampling period T of the drives [s]; also the cabinet's simulation tick.
        velocity_kp_Nm_s_per_rad: Velocity-PI proportional gain per axis [N m s/rad], (n,), n in 1..32.
        velocity_ki_Nm_per_rad: Velocity-PI integral gain per axis [N m/rad], (n,).
        current_lag_s: Time constant of the first-order current-loop lag applied to the torque in both
            modes [s]; None applies the torque without lag.
        speed_limit_rad_s: Largest speed target of velocity mode per axis [rad/s], (n,), positive: the
            commanded speed is clipped to ±limit; None (the default) clips nothing beyond the wire's int16
            (±6.55 rad/s).
    """

    velocity_period_s: float = 0.0004
    velocity_kp_Nm_s_per_rad: tuple[float, ...] = DEFAULT_VELOCITY_KP_NM_S_PER_RAD
    velocity_ki_Nm_per_rad: tuple[float, ...] = DEFAULT_VELOCITY_KI_NM_PER_RAD
    current_lag_s: float | None = 0.0001
    speed_limit_rad_s: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not _positive_number(self.velocity_period_s):
            raise SettingsError("velocity_period_s", self.velocity_period_s, "a positive period [s]")
        object.__setattr__(self, "velocity_period_s", float(self.velocity_period_s))
        kp = _gain_tuple("velocity_kp_Nm_s_per_rad", self.velocity_kp_Nm_s_per_rad, None)
        object.__setattr__(self, "velocity_kp_Nm_s_per_rad", kp)
        object.__setattr__(
            self, "velocity_ki_Nm_per_rad", _gain_tuple("velocity_ki_Nm_per_rad", self.velocity_ki_Nm_per_rad, len(kp))
        )
        if self.speed_limit_rad_s is not None:
            object.__setattr__(self, "speed_limit_rad_s", _limit_tuple(self.speed_limit_rad_s, len(kp)))
        if self.current_lag_s is not None:
            if not _positive_number(self.current_lag_s):
                raise SettingsError("current_lag_s", self.current_lag_s, "a positive time constant [s] or None")
            object.__setattr__(self, "current_lag_s", float(self.current_lag_s))

    @property
    def n_axes(self) -> int:
        """Number of drives n."""
        return len(self.velocity_kp_Nm_s_per_rad)


class DriveBank:
    """The n drives, vectorised over the axes (numpy arrays of shape (n,)); n = ``settings.n_axes``.

    After construction every axis has brake on, servo off (status 0x0001) and no alarm.

    Args:
        settings: Drive settings (default: the PA10's seven drives).
        scaling: Count scaling with the same number of axes; its effort limit (4096 counts) saturates both modes.

    Raises:
        SettingsError: The scaling's axis count is not the settings'.
    """

    def __init__(self, settings: DriveSettings | None = None, scaling: Scaling | None = None) -> None:
        self._settings = settings if settings is not None else DriveSettings()
        self._scaling = scaling if scaling is not None else Scaling()
        n = self.n_axes = self._settings.n_axes
        if self._scaling.n_axes != n:
            raise SettingsError("scaling.n_axes", self._scaling.n_axes, f"{n} axes (the drive settings' count)")
        limit = self._settings.speed_limit_rad_s
        self._speed_limit: list[float] | None = None if limit is None else list(limit)
        self._effort = np.array(self._scaling.effort_limit_Nm)
        self._kp = np.array(self._settings.velocity_kp_Nm_s_per_rad)
        self._ki = np.array(self._settings.velocity_ki_Nm_per_rad)
        self._status = np.full(n, BRAKE, dtype=np.int64)
        self._torque_counts = np.zeros(n, dtype=np.int64)
        self._speed_counts = np.zeros(n, dtype=np.int64)
        self._alarm_codes = np.zeros(n, dtype=np.int64)
        self._integrator = np.zeros(n)
        self._applied = np.zeros(n)
        self._torque_scale = self._scaling.torque_per_count_Nm.tolist()
        self._masks: dict[tuple[bytes, bytes], tuple[Any, ...]] = {}
        self._refresh()

    def _refresh(self) -> None:
        """Derive the per-command quantities once per latched command or alarm change (the hot path is per tick).

        A few axes: plain Python numbers cost less here than a dozen numpy calls on 7 elements. What depends on
        the status words and alarms only (brakes, servo, mode) is kept per distinct combination: a controller
        sends the same status words frame after frame.
        """
        key = (self._status.tobytes(), self._alarm_codes.tobytes())
        masks = self._masks.get(key)
        if masks is None:
            masks = self._masks[key] = _status_masks(self._status.tolist(), self._alarm_codes.tolist())
        self._servo, self._brakes, self._speed_axes, self._active_mask, torque_axes, flags, self._reply_bits = masks
        limit = TORQUE_COUNTS_AT_RATED
        references = [
            min(max(torque, -limit), limit) * scale if on else 0.0
            for torque, scale, on in zip(self._torque_counts.tolist(), self._torque_scale, torque_axes, strict=True)
        ]
        targets = [speed / SPEED_COUNTS_PER_RAD_S for speed in self._speed_counts.tolist()]  # Scaling.counts_to_speed
        if self._speed_limit is not None:
            targets = [
                target if -limit <= target <= limit else (limit if target > 0 else -limit)
                for target, limit in zip(targets, self._speed_limit, strict=True)
            ]
        self._torque_reference = np.array(references)
        self._speed_target = np.array(targets)
        self._tick_inputs = _read_only(np.array(targets + references + flags))

    @property
    def settings(self) -> DriveSettings:
        """The drive settings."""
        return self._settings

    @property
    def scaling(self) -> Scaling:
        """The count scaling."""
        return self._scaling

    def set_command(self, statuses: ArrayLike, torque_counts: ArrayLike, speed_counts: ArrayLike) -> None:
        """Latch a 'C' command (§2.3): status words, torque [counts] and speed [counts], each (n,) integers.

        The command takes effect at the next :meth:`compute_torque`.
        """
        n = self.n_axes
        self._status = _integer_vector("statuses", statuses, n)
        self._torque_counts = _integer_vector("torque_counts", torque_counts, n)
        self._speed_counts = _integer_vector("speed_counts", speed_counts, n)
        self._refresh()

    @property
    def statuses(self) -> np.ndarray:
        """The latched status words, (n,) int64 (a copy)."""
        return self._status.copy()

    @property
    def alarm_codes(self) -> np.ndarray:
        """Per-axis alarm codes (§2.7; 0 = none), (n,) int64 (a copy)."""
        return self._alarm_codes.copy()

    @property
    def brakes_engaged(self) -> np.ndarray:
        """Axes held by their brake: brake bit set or alarm active, (n,) bool."""
        return ((self._status & BRAKE) != 0) | (self._alarm_codes != 0)

    @property
    def servo_on(self) -> np.ndarray:
        """Axes with servo power on: servo bit set and no alarm, (n,) bool."""
        return ((self._status & SERVO_ON) != 0) & (self._alarm_codes == 0)

    @property
    def torque_mode(self) -> np.ndarray:
        """Axes whose latched status selects torque mode (bit 0x0004), (n,) bool."""
        return (self._status & TORQUE_MODE) != 0

    @property
    def active(self) -> np.ndarray:
        """Axes that produce torque: servo on and brake released, (n,) bool."""
        return self.servo_on & ~self.brakes_engaged

    @property
    def applied_torque_Nm(self) -> np.ndarray:
        """Joint torque applied over the last drive tick [N m], (n,) (a copy)."""
        return self._applied.copy()

    @property
    def integrator_Nm(self) -> np.ndarray:
        """Velocity-PI integrator states ``Ki ∫ e dt`` [N m], (n,) (a copy)."""
        return self._integrator.copy()

    def set_alarm(self, code: int, axes: ArrayLike | None = None) -> None:
        """Put alarm ``code`` (1..255, §2.7) on the given axis indices (0..n-1; default all): brake on, servo off."""
        if isinstance(code, bool) or not isinstance(code, int | np.integer) or not 1 <= int(code) <= U8_MAX:
            raise SettingsError("code", code, "an alarm code 1..255 (§2.7)")
        self._alarm_codes[_axis_indices(axes, self.n_axes)] = int(code)
        self.reset_integrators()
        self._refresh()

    def clear_alarm(self, axis: int) -> None:
        """Clear the alarm code of axis index ``axis`` (0..n-1)."""
        self._alarm_codes[_axis_indices([axis], self.n_axes)] = 0
        self._refresh()

    def reset_integrators(self) -> None:
        """Zero the velocity-PI integrators of every axis."""
        self._integrator[:] = 0.0

    def compute_torque(self, velocities: ArrayLike, dt: float) -> np.ndarray:
        """One drive tick: the joint torques [N m], (n,), to hold over the next ``dt`` [s].

        Args:
            velocities: Measured joint velocities [rad/s], (n,), sampled at the start of the tick.
            dt: Tick length [s] (normally ``settings.velocity_period_s``).

        The reference torque is, per axis: 0 when inactive (brake on, servo off or alarm; the integrator is
        reset); ``clip(counts, ±4096) x scale`` in torque mode; in velocity mode the PI
        ``u = Kp e + I``, ``I += Ki e dt``, ``e = speed_cmd - velocity`` (speed_cmd clipped to the speed limit),
        saturated at the effort limit; the integrator is clamped so that it grows only until ``Kp e + I`` reaches the
        limit, and to ±effort limit (anti-windup). Active axes then pass through the current-loop lag
        ``τ += (1 - exp(-dt / T_c)) (τ_ref - τ)`` (exact for a held reference); inactive axes drop to 0 at once.
        """
        velocity = np.asarray(velocities, dtype=float)
        if velocity.shape != (self.n_axes,):
            raise SettingsError("velocities", velocity.tolist(), f"{self.n_axes} joint velocities [rad/s]")
        if not _positive_number(dt):
            raise SettingsError("dt", dt, "a positive tick length [s]")
        return self.step(velocity, float(dt)).copy()

    @property
    def reply_status_bits(self) -> list[int]:
        """Per axis, the bits of a 'C' reply's status word (§2.7) that the drives decide: the alarm code in bits
        4..11 and servo power off (0x8000). The internal list: read it, do not modify it."""
        return self._reply_bits

    @property
    def servo_axes(self) -> np.ndarray:
        """:attr:`servo_on` as cached for the current command (read-only array, no copy)."""
        return self._servo

    @property
    def braked_axes(self) -> np.ndarray:
        """:attr:`brakes_engaged` as cached for the current command (read-only array, no copy)."""
        return self._brakes

    @property
    def tick_inputs(self) -> np.ndarray:
        """What the latched command means to every tick, for engines that run ticks elsewhere (read-only).

        ``(5 x n,)`` floats: the speed target [rad/s] (clipped to the speed limit), the torque-mode reference [N m],
        then 1/0 flags: axis in velocity mode and active, axis active (servo on, brake off, no alarm), axis braked.
        """
        return self._tick_inputs

    def tick_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The drives' state carried from tick to tick: the PI integrators [N m] and the applied torques
        (current-loop output) [N m], both (n,), the internal arrays (read them, do not modify them).
        """
        return self._integrator, self._applied

    def set_tick_state(self, integrator: np.ndarray, applied: np.ndarray) -> None:
        """Replace the state of :meth:`tick_state` (an engine that ran ticks elsewhere hands it back)."""
        self._integrator = np.array(integrator, dtype=float)
        self._applied = np.array(applied, dtype=float)

    def step(self, velocity: np.ndarray, dt: float) -> np.ndarray:
        """:meth:`compute_torque` without the argument checks (the cabinet's per-tick hot path).

        Returns the internal array of applied torques [N m]: read it, do not keep or modify it.
        """
        effort = self._effort
        error = self._speed_target - velocity
        proportional = self._kp * error
        candidate = self._integrator + (self._ki * dt) * error
        # Anti-windup: the integrator may grow only until the output reaches the limit (never pushed back).
        upper = np.maximum(self._integrator, effort - proportional)
        lower = np.minimum(self._integrator, -effort - proportional)
        integrator = np.minimum(np.maximum(np.minimum(np.maximum(candidate, lower), upper), -effort), effort)
        output = np.minimum(np.maximum(proportional + integrator, -effort), effort)
        speed_axes = self._speed_axes
        reference = np.where(speed_axes, output, self._torque_reference)
        self._integrator = np.where(speed_axes, integrator, 0.0)
        lag = self._settings.current_lag_s
        if lag is None:
            applied = reference
        else:
            applied = self._applied + (1.0 - math.exp(-dt / lag)) * (reference - self._applied)
        self._applied = applied * self._active_mask
        return self._applied


def _status_masks(statuses: list[int], alarm_codes: list[int]) -> tuple[Any, ...]:
    """Per axis, from the status words (§2.4) and alarm codes: servo, brakes, velocity-mode, active (read-only
    arrays), torque-mode-and-active (list), and the three tick-input flag rows as one list of floats."""
    brakes, servos, speed_axes, actives, torque_axes = [], [], [], [], []
    for status, code in zip(statuses, alarm_codes, strict=True):
        alarm = code != 0
        brake = bool(status & BRAKE) or alarm
        servo = bool(status & SERVO_ON) and not alarm
        active = servo and not brake
        torque_mode = bool(status & TORQUE_MODE)
        brakes.append(brake)
        servos.append(servo)
        actives.append(active)
        speed_axes.append(active and not torque_mode)
        torque_axes.append(active and torque_mode)
    flags = [float(v) for v in speed_axes + actives + brakes]
    pairs = zip(alarm_codes, servos, strict=True)
    reply_bits = [(code << ALARM_CODE_SHIFT) | (0 if servo else POWER_OFF) for code, servo in pairs]
    return (
        _read_only(np.array(servos)),
        _read_only(np.array(brakes)),
        _read_only(np.array(speed_axes)),
        _read_only(np.array(actives, dtype=float)),
        torque_axes,
        flags,
        reply_bits,
    )


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def _positive_number(value: object) -> bool:
    return bool(isinstance(value, int | float | np.floating | np.integer) and math.isfinite(value) and value > 0)


def _gain_tuple(name: str, value: object, length: int | None) -> tuple[float, ...]:
    """``value`` as non-negative finite gains: ``length`` of them, or 1..MAX_AXES when None."""
    count = f"1..{MAX_AXES}" if length is None else f"{length}"
    try:
        gains = tuple(float(v) for v in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise SettingsError(name, value, f"{count} non-negative gains") from None
    right_length = 1 <= len(gains) <= MAX_AXES if length is None else len(gains) == length
    if not right_length or not all(math.isfinite(g) and g >= 0 for g in gains):
        raise SettingsError(name, value, f"{count} non-negative finite gains")
    return gains


def _limit_tuple(value: object, length: int) -> tuple[float, ...]:
    try:
        limits = tuple(float(v) for v in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise SettingsError("speed_limit_rad_s", value, f"None or {length} positive speeds [rad/s]") from None
    if len(limits) != length or not all(math.isfinite(v) and v > 0 for v in limits):
        raise SettingsError("speed_limit_rad_s", value, f"None or {length} positive finite speeds [rad/s]")
    return limits


def _integer_vector(name: str, value: ArrayLike, n: int) -> np.ndarray:
    if type(value) is np.ndarray and value.dtype == np.int64 and value.shape == (n,):
        return value.copy()
    array = np.asarray(value)
    if array.dtype == np.int64 and array.shape == (n,):
        return array if array is not value else array.copy()
    if array.shape != (n,) or not np.issubdtype(array.dtype, np.integer):
        raise SettingsError(name, array.tolist(), f"{n} integers")
    return array.astype(np.int64)


def _axis_indices(axes: ArrayLike | None, n: int) -> np.ndarray:
    if axes is None:
        return np.arange(n)
    indices = np.asarray(axes).reshape(-1)
    if not np.issubdtype(indices.dtype, np.integer) or np.any((indices < 0) | (indices >= n)):
        raise SettingsError("axes", indices.tolist(), f"axis indices 0..{n - 1}")
    return indices.astype(np.int64)
