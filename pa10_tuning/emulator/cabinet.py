"""The PA10 servo-driver cabinet: the state machine, the watchdog, the replies (docs/arcnet.md §2, §5).

A :class:`Cabinet` owns a simulation clock, n drives (:class:`~.drives.DriveBank`; seven on the PA10), a plant
(:class:`~.plant.Plant`) of n axes and the codec of its wire (:mod:`.codec`: the PA10's ARCNET, or the generic
wire of docs/generic_cabinet.md). Two calls move it:

* :meth:`Cabinet.handle` (or :meth:`Cabinet.handle_frame` for byte images) processes one packet at the
  current time and returns the reply, or None when the packet is dropped;
* :meth:`Cabinet.advance` runs whole drive ticks: drives, plant, watchdog.

States (§2.2, §2.11, §5.8)::

    STOP ──S──▶ CONTROL ──E──▶ STOP            (watchdog in CONTROL: no 'C' for > watchdog_s ──▶ ALARM)
    STOP ──T──▶ BRAKE_RELEASE ──E──▶ STOP
    ALARM ──'A' for every alarmed axis──▶ STOP (then 'S' again)

Packets that do not fit (wrong DID, undecodable) are dropped, counted by reason and logged, or, on a wire whose
codec answers them (the generic wire), answered with a refusal and counted as refused; the cabinet never raises
on input. Commands that are valid but mean nothing in the current state (an 'S' in ALARM, a 'C' in
STOP) are answered and counted as ignored. A transport that knows where a packet came from passes it as
``source``: the source whose 'S' started CONTROL then holds the cabinet, and packets from any other source are
dropped (``other_session``) until 'E', a watchdog trip or another alarm ends CONTROL (§5.8).
"""

from __future__ import annotations

import enum
import math
from collections import Counter, deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np

from .codec import ARCNET_PA10, Codec
from .drives import DriveBank, DriveSettings
from .errors import ProtocolError, RefusedFrame, SettingsError, WrongNode
from .plant import Plant
from .protocol import (
    ALARM_CODE_SHIFT,
    BRAKE,
    BRAKE_RELEASE,
    BROADCAST_NODE,
    CABINET_NODE,
    CLEAR_ALARM,
    CONTROL,
    END,
    MASTER_COMM_TIMEOUT,
    NEGATIVE_LIMIT,
    POSITIVE_LIMIT,
    SERVO_COMM_TIMEOUT,
    START,
    U8_MAX,
    UNCONTROLLABLE,
    AxisReply,
    ClearAlarm,
    Command,
    ControlCommand,
    ControlReply,
    Packet,
    Reply,
    Scaling,
    SimpleCommand,
    SimpleReply,
    UnsupportedCommand,
    check_reply_length,
)
from .ticks import PythonTicks, TickEngine

#: The watchdog of the orca-robotics driver documentation: three 2 ms command cycles (§2.11).
PUBLIC_DRIVER_WATCHDOG_S = 0.006
#: This emulator's default watchdog [s]: lets a 10 ms controller period run with margin (§2.11, §3.3).
DEFAULT_WATCHDOG_S = 0.030
_NS_PER_S = 1_000_000_000


class CabinetState(enum.Enum):
    """Operating state of the cabinet (§2.2, §5.8)."""

    STOP = "stop"
    """Power-on adjustment/stop mode: brakes on, servo off; accepts S, T, A, and E as a no-op."""
    CONTROL = "control"
    """Control mode after 'S': a 'C' is expected every cycle, under the watchdog."""
    BRAKE_RELEASE = "brake_release"
    """Brake-release mode after 'T': brakes off, servo off; 'E' returns to STOP."""
    ALARM = "alarm"
    """After a watchdog trip or another alarm: brakes on, servo off; 'A' per axis, then 'S'."""


class CabinetEvent(NamedTuple):
    """One log line: when [s, cabinet clock] and what."""

    time_s: float
    text: str


@dataclass(frozen=True)
class CabinetSettings:
    """Settings of the cabinet.

    Attributes:
        watchdog_s: Longest time between two 'C' commands in CONTROL [s] before the communication-timeout
            alarm (§2.11). The default 0.030 s lets a 10 ms controller period run with margin; the figure of
            the orca driver's documentation is :data:`PUBLIC_DRIVER_WATCHDOG_S` (6 ms), which trips at 10 ms.
            The check runs once per drive tick, so a trip is detected up to one tick late.
        reply_length: Data length N of the 'C' reply: 74, 82 or 84 (§2.6).
        reply_latency_s: Delay from reception of a command to its reply [s] (§2.12); stored here and applied
            by the real-time server (:class:`~.transport.UdpCabinetServer`), not by the lockstep link.
        joint_lower_rad, joint_upper_rad: Joint limits [rad], (n,), for the reply limit bits 0x0002 / 0x0001
            (§2.7); None leaves the bit clear. The cabinet checks that n is its axis count.
        alarm_axis_base: Number of the first axis in 'A' packets: 1 (axes 1..n, the orca production driver;
            an axis 0 is then accepted and logged with no effect) or 0 (axes 0..n-1, its test program), §2.2.
        event_log_limit: Most recent events kept in :attr:`Cabinet.events`.
    """

    watchdog_s: float = DEFAULT_WATCHDOG_S
    reply_length: int = 74
    reply_latency_s: float = 0.0
    joint_lower_rad: tuple[float, ...] | None = None
    joint_upper_rad: tuple[float, ...] | None = None
    alarm_axis_base: int = 1
    event_log_limit: int = 10_000

    def __post_init__(self) -> None:
        if not _finite_number(self.watchdog_s) or self.watchdog_s <= 0:
            raise SettingsError("watchdog_s", self.watchdog_s, "a positive time [s]")
        object.__setattr__(self, "watchdog_s", float(self.watchdog_s))
        object.__setattr__(self, "reply_length", check_reply_length(self.reply_length))
        if not _finite_number(self.reply_latency_s) or self.reply_latency_s < 0:
            raise SettingsError("reply_latency_s", self.reply_latency_s, "a time >= 0 [s]")
        object.__setattr__(self, "reply_latency_s", float(self.reply_latency_s))
        for name in ("joint_lower_rad", "joint_upper_rad"):
            object.__setattr__(self, name, _limit_tuple(name, getattr(self, name)))
        lower, upper = self.joint_lower_rad, self.joint_upper_rad
        if lower is not None and upper is not None and len(lower) != len(upper):
            raise SettingsError("joint limits", (lower, upper), "joint_lower_rad and joint_upper_rad of one length")
        if lower is not None and upper is not None and not all(lo < up for lo, up in zip(lower, upper, strict=True)):
            raise SettingsError("joint limits", (lower, upper), "joint_lower_rad < joint_upper_rad on every axis")
        if self.alarm_axis_base not in (0, 1) or isinstance(self.alarm_axis_base, bool):
            raise SettingsError("alarm_axis_base", self.alarm_axis_base, "0 (axes 0..n-1) or 1 (axes 1..n)")
        if (
            isinstance(self.event_log_limit, bool)
            or not isinstance(self.event_log_limit, int)
            or self.event_log_limit < 1
        ):
            raise SettingsError("event_log_limit", self.event_log_limit, "a positive integer")


@dataclass(frozen=True)
class CabinetStats:
    """A snapshot of the cabinet's counters.

    Attributes:
        frames_received: Packets and frames handed to :meth:`Cabinet.handle` / :meth:`Cabinet.handle_frame`.
        replies_sent: Replies returned.
        commands: Decoded commands addressed to the cabinet, by type letter.
        refused: Input answered with a refusal instead of being executed, by reason (the same names as
            ``rejected``; only on a wire whose codec refuses, the generic one, docs/generic_cabinet.md §3).
        rejected: Dropped input by reason (the :attr:`ProtocolError.reason` names: ``"wrong_node"``,
            ``"broadcast"``, ``"wrong_length"``, ``"unknown_type"``, ``"truncated"``, ``"long_packet"``, ...;
            ``"other_session"`` for packets from another source while a session holds CONTROL, §5.8).
        ignored: Valid commands answered without effect, by reason (``"C_in_alarm"``, ``"S_in_control"``,
            ``"unsupported_M"``, ``"axis_out_of_range"``, ...).
        watchdog_trips: Communication-timeout alarms.
        watchdog_trip_times_s: Cabinet time of each trip [s].
        state_changes: State transitions since power-on.
    """

    frames_received: int
    replies_sent: int
    commands: Mapping[str, int]
    rejected: Mapping[str, int]
    ignored: Mapping[str, int]
    watchdog_trips: int
    watchdog_trip_times_s: tuple[float, ...]
    state_changes: int
    refused: Mapping[str, int] = field(default_factory=lambda: MappingProxyType({}))

    @property
    def rejected_total(self) -> int:
        """All dropped input."""
        return sum(self.rejected.values())

    @property
    def refused_total(self) -> int:
        """All refused input: ``frames_received = replies_sent + refused_total + rejected_total``."""
        return sum(self.refused.values())


class Cabinet:
    """The emulated servo-driver cabinet (node 0xFE) of n axes, n = ``plant.n_axes``.

    Args:
        plant: The mechanics.
        settings: Cabinet settings (joint limits, if any, of n axes).
        drive_settings: Drive settings of n axes; ``velocity_period_s`` is the simulation tick. Default: the
            PA10's (n = 7 only).
        scaling: Unit scaling for commands and replies, of n axes. Default: the PA10's (n = 7 only).
        engine: What runs the drives and the plant between events (:class:`~.ticks.PythonTicks` by default).
        codec: The wire (:mod:`.codec`) with n axes: :data:`~.codec.ARCNET_PA10` (default; n = 7) or a
            :class:`~.generic.GenericCodec`.

    Raises:
        SettingsError: The plant, drive settings, scaling, codec or joint limits disagree on n.

    Not thread-safe: one thread at a time (the UDP server serialises its access).
    """

    def __init__(
        self,
        plant: Plant,
        settings: CabinetSettings | None = None,
        drive_settings: DriveSettings | None = None,
        scaling: Scaling | None = None,
        engine: TickEngine | None = None,
        codec: Codec | None = None,
    ) -> None:
        self._codec: Codec = codec if codec is not None else ARCNET_PA10
        n = getattr(plant, "n_axes", None)
        if n != self._codec.n_axes:
            raise SettingsError("plant.n_axes", n, f"{self._codec.n_axes} axes (the {self._codec.name} codec's)")
        self._n: int = self._codec.n_axes
        self._plant = plant
        self._settings = settings if settings is not None else CabinetSettings()
        self._scaling = _with_axes("scaling", scaling, self._n, Scaling)
        drive_settings = _with_axes("drive_settings", drive_settings, self._n, DriveSettings)
        self._drives = DriveBank(drive_settings, self._scaling)
        self._engine: TickEngine = engine if engine is not None else PythonTicks()
        period = self._drives.settings.velocity_period_s
        self._period_s = period
        self._period_ns = round(period * _NS_PER_S)
        if self._period_ns < 1:
            raise SettingsError("velocity_period_s", period, "a period of at least 1 ns")
        # Whole ticks allowed between two 'C'; the tolerance absorbs binary rounding of watchdog_s / period.
        self._watchdog_ticks = math.floor(self._settings.watchdog_s / period + 1e-9)
        self._lower_list = self._settings.joint_lower_rad
        self._upper_list = self._settings.joint_upper_rad
        for name, limits in (("joint_lower_rad", self._lower_list), ("joint_upper_rad", self._upper_list)):
            if limits is not None and len(limits) != self._n:
                raise SettingsError(name, limits, f"None or {self._n} finite angles [rad] (one per axis)")
        self._encode = self._codec.encode
        self._decode_command = self._codec.decode_command

        self._tick = 0
        self._requested_ns = 0
        self._state = CabinetState.STOP
        self._last_command_tick = 0
        self._master_code = 0
        self._general = 0
        self._ignored_c_logged = False
        self._owner: object = None
        self._frames = 0
        self._replies = 0
        self._commands: Counter[str] = Counter()
        self._rejected: Counter[str] = Counter()
        self._refused: Counter[str] = Counter()
        self._ignored: Counter[str] = Counter()
        self._trip_times: list[float] = []
        self._state_changes = 0
        self._events: deque[CabinetEvent] = deque(maxlen=self._settings.event_log_limit)
        self._hold()
        self._log("power on: STOP (brakes on, servo off)")

    # --- Read-only views ----------------------------------------------------------------------------------------

    @property
    def settings(self) -> CabinetSettings:
        """The cabinet settings."""
        return self._settings

    @property
    def scaling(self) -> Scaling:
        """The unit scaling."""
        return self._scaling

    @property
    def codec(self) -> Codec:
        """The codec of the cabinet's wire."""
        return self._codec

    @property
    def n_axes(self) -> int:
        """Number of axes n."""
        return self._n

    @property
    def plant(self) -> Plant:
        """The plant the cabinet drives."""
        return self._plant

    @property
    def engine(self) -> TickEngine:
        """The tick engine."""
        return self._engine

    @property
    def drives(self) -> DriveBank:
        """The drives (for inspection: brakes, servo, applied torque, alarm codes)."""
        return self._drives

    @property
    def state(self) -> CabinetState:
        """The current state."""
        return self._state

    @property
    def tick(self) -> int:
        """Drive ticks run since power-on."""
        return self._tick

    @property
    def time_s(self) -> float:
        """Cabinet clock [s]: ``tick x velocity_period_s`` (counted in ticks, so it does not drift)."""
        return self._tick * self._period_s

    @property
    def master_code(self) -> int:
        """Master alarm code (§2.7; 0 = none)."""
        return self._master_code

    @property
    def general_word(self) -> int:
        """General word of the last accepted 'C' (§2.3)."""
        return self._general

    @property
    def owner(self) -> object:
        """The source (a transport address) whose 'S' started the current CONTROL session, or None (§5.8)."""
        return self._owner

    @property
    def events(self) -> list[CabinetEvent]:
        """The most recent log lines, oldest first (a copy)."""
        return list(self._events)

    @property
    def stats(self) -> CabinetStats:
        """The counters now; same as :meth:`stats_snapshot`."""
        return self.stats_snapshot()

    def stats_snapshot(self) -> CabinetStats:
        """A frozen copy of the counters."""
        return CabinetStats(
            frames_received=self._frames,
            replies_sent=self._replies,
            commands=MappingProxyType(dict(self._commands)),
            rejected=MappingProxyType(dict(self._rejected)),
            ignored=MappingProxyType(dict(self._ignored)),
            watchdog_trips=len(self._trip_times),
            watchdog_trip_times_s=tuple(self._trip_times),
            state_changes=self._state_changes,
            refused=MappingProxyType(dict(self._refused)),
        )

    # --- Input ----------------------------------------------------------------------------------------------------

    def handle(self, packet: Packet, source: object = None) -> Packet | None:
        """Process one packet at the current time; the reply (0xFE to ``packet.sid``) or None when dropped.

        Packets whose DID is not 0xFE are dropped (§5.2); undecodable data blocks are dropped. Both are counted
        in ``stats.rejected`` by reason and logged; on a wire whose codec refuses them (the generic one), the
        reply is the codec's refusal instead, counted in ``stats.refused``. Never raises on input (an error of the plant
        itself, when it reports its state for a reply, propagates).

        Args:
            packet: The packet.
            source: Where it came from (the UDP server passes the sender's address), or None when the
                transport has no notion of it (the lockstep link). An 'S' from a source makes that source the
                session's owner: while the cabinet is in CONTROL, packets from any other source are dropped and
                counted as ``other_session`` (§5.8). None never owns a session and is never refused.
        """
        self._frames += 1
        if self._owner is not None and source != self._owner:
            self._reject_other_session(source)
            return None
        return self._dispatch(packet, source)

    def handle_frame(self, frame: bytes, form: str | None = None, source: object = None) -> bytes | None:
        """Process one frame of the cabinet's wire; the reply frame in the same form (a refusal on the generic
        wire), or None when dropped. ``source`` as in :meth:`handle`.

        Args:
            frame: The bytes.
            form: The byte form, one of the codec's ``forms``: ``"compact"``, ``"page"`` or ``"raw"`` on ARCNET
                (see :mod:`.protocol`), ``"datagram"`` on the generic wire; None: the codec's default
                (compact, datagram).
            source: Where the frame came from.

        Never raises on input; only an unknown ``form`` name (a caller's error) raises :class:`SettingsError`.
        """
        codec = self._codec
        form = codec.check_form(form)
        self._frames += 1
        if self._owner is not None and source != self._owner:
            self._reject_other_session(source)
            return None
        if not isinstance(frame, bytes | bytearray | memoryview):
            self._reject("not_bytes", f"frame of type {type(frame).__name__} dropped")
            return None
        try:
            packet = codec.unframe(frame, form)
        except RefusedFrame as error:
            reply = self._refuse(error, error.packet, form)
        except ProtocolError as error:
            self._reject(error.reason, f"{form} frame dropped: {error}")
            return None
        else:
            reply = self._dispatch(packet, source)
        return None if reply is None else codec.frame(reply, form)

    def raise_alarm(self, servo_code: int, axes: tuple[int, ...] | None = None, master_code: int = 0) -> None:
        """Inject an alarm (§2.7): ``servo_code`` (1..255) on the axis indices ``axes`` (0..n-1; default all) and
        ``master_code`` (0..255) in the master word. The cabinet goes to ALARM: brakes on, servo off.
        """
        if isinstance(master_code, bool) or not isinstance(master_code, int) or not 0 <= master_code <= U8_MAX:
            raise SettingsError("master_code", master_code, "an alarm code 0..255 (§2.7)")
        self._drives.set_alarm(servo_code, axes)
        if master_code:
            self._master_code = master_code
        self._hold()
        which = "all axes" if axes is None else "axes " + ", ".join(str(i + 1) for i in axes)
        self._log(f"alarm: servo code 0x{servo_code:02X} on {which}, master code 0x{self._master_code:02X}")
        self._enter(CabinetState.ALARM, "alarm")

    # --- Time -----------------------------------------------------------------------------------------------------

    def advance(self, duration_s: float) -> None:
        """Run the drive ticks that fall within the next ``duration_s`` [s] (rounded to whole ns).

        Requested time accumulates exactly in integer nanoseconds; each tick runs the drives, the plant and the
        watchdog. A remainder shorter than a tick carries over to the next call.
        """
        if not _finite_number(duration_s) or duration_s < 0:
            raise SettingsError("duration_s", duration_s, "a time >= 0 [s]")
        self._requested_ns += round(duration_s * _NS_PER_S)
        due = self._requested_ns // self._period_ns
        if due > self._tick:
            self._run_ticks(due - self._tick)

    def advance_ticks(self, count: int) -> None:
        """Run ``count`` (>= 0) drive ticks."""
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise SettingsError("count", count, "a number of ticks >= 0")
        self._requested_ns = max(self._requested_ns, self._tick * self._period_ns) + count * self._period_ns
        if count:
            self._run_ticks(count)

    def _run_ticks(self, count: int) -> None:
        """``count`` ticks, handed to the engine in spans that end where the watchdog would trip.

        The watchdog is checked after every tick: in CONTROL it trips at the first tick more than
        ``watchdog_ticks`` after the last 'C'. A span never runs past that tick, so a trip happens at the
        same tick as with one engine call per tick.
        """
        while count > 0:
            span = count
            if self._state is CabinetState.CONTROL:
                span = max(1, min(span, self._last_command_tick + self._watchdog_ticks + 1 - self._tick))
            self._engine.run(self._drives, self._plant, span, self._period_s)
            self._tick += span
            count -= span
            if self._state is CabinetState.CONTROL and self._tick - self._last_command_tick > self._watchdog_ticks:
                self._trip_watchdog()

    def _trip_watchdog(self) -> None:
        silence_s = (self._tick - self._last_command_tick) * self._period_s
        self._trip_times.append(self.time_s)
        self._log(
            f"watchdog: no 'C' for {silence_s * 1e3:.1f} ms > watchdog_s = {self._settings.watchdog_s * 1e3:.1f} ms"
        )
        self.raise_alarm(SERVO_COMM_TIMEOUT, None, MASTER_COMM_TIMEOUT)

    # --- Commands ---------------------------------------------------------------------------------------------------

    def _dispatch(self, packet: Packet, source: object) -> Packet | None:
        if not isinstance(packet, Packet):
            self._reject("not_a_packet", f"input of type {type(packet).__name__} dropped")
            return None
        try:
            if packet.did != CABINET_NODE:
                reason = "broadcast" if packet.did == BROADCAST_NODE else "wrong_node"
                raise WrongNode("did", packet.did, "0xFE (the cabinet, §5.2)", reason=reason)
            command = self._decode_command(packet.data)
        except ProtocolError as error:
            return self._refuse(error, packet, None)
        self._commands[_kind(command)] += 1
        reply = self._execute(command, source)
        self._replies += 1
        return Packet(CABINET_NODE, packet.sid, self._encode(reply))

    def _refuse(self, error: ProtocolError, packet: Packet, form: str | None) -> Packet | None:
        """The codec's refusal of a packet it cannot execute (counted as refused), or None: dropped (counted)."""
        refusal = self._codec.refusal(error, packet)
        if refusal is None:
            what = f"{form} frame" if form is not None else f"packet from 0x{packet.sid:02X}"
            self._reject(error.reason, f"{what} dropped: {error}")
            return None
        self._refused[error.reason] += 1
        self._log(f"refused ({error.reason}): datagram from 0x{packet.sid:02X}: {error}")
        return refusal

    def _execute(self, command: Command, source: object) -> Reply:
        if isinstance(command, ControlCommand):
            self._on_control(command)
            return self._control_reply(command.seq)
        if isinstance(command, SimpleCommand):
            self._on_simple(command.kind, source)
        elif isinstance(command, ClearAlarm):
            self._on_clear_alarm(command.axis)
        elif isinstance(command, UnsupportedCommand):
            self._ignore(f"unsupported_{command.kind}", f"unsupported '{command.kind}' command answered with an echo")
        return SimpleReply(command.seq, _kind(command))

    def _on_control(self, command: ControlCommand) -> None:
        if self._state is not CabinetState.CONTROL:
            reason = f"C_in_{self._state.value}"
            if not self._ignored_c_logged:
                self._ignored_c_logged = True
                self._ignore(reason, f"'C' in {self._state.name} answered but ignored (further ones only counted)")
            else:
                self._ignored[reason] += 1
            return
        axes = command.axes
        self._drives.set_command(
            [a.status for a in axes], [a.torque_counts for a in axes], [a.speed_counts for a in axes]
        )
        self._last_command_tick = self._tick
        if command.general != self._general:
            self._log(f"general word 0x{self._general:04X} -> 0x{command.general:04X}")
            self._general = command.general

    def _on_simple(self, kind: str, source: object) -> None:
        state = self._state
        if kind == START and state is CabinetState.STOP:
            self._hold()
            self._last_command_tick = self._tick
            self._enter(CabinetState.CONTROL, "'S'" if source is None else f"'S' from {source!r}, which holds it")
            self._owner = source
        elif kind == END and state in (CabinetState.CONTROL, CabinetState.BRAKE_RELEASE):
            self._hold()
            self._enter(CabinetState.STOP, "'E'")
        elif kind == END and state is CabinetState.STOP:
            pass  # 'E' in STOP is a no-op (§5.8).
        elif kind == BRAKE_RELEASE and state is CabinetState.STOP:
            zeros = np.zeros(self._n, dtype=np.int64)
            self._drives.set_command(zeros, zeros, zeros)
            self._enter(CabinetState.BRAKE_RELEASE, "'T'")
        else:
            self._ignore(f"{kind}_in_{state.value}", f"'{kind}' in {state.name} answered but ignored")

    def _on_clear_alarm(self, number: int) -> None:
        base = self._settings.alarm_axis_base
        index = number - base
        n = self._n
        if not 0 <= index < n:
            if base == 1 and number == 0:
                self._ignore("axis_0", f"'A' for axis 0 accepted with no effect (axes are 1..{n}; a 0-based client?)")
            else:
                self._ignore("axis_out_of_range", f"'A' for axis {number} ignored (axes are {base}..{base + n - 1})")
            return
        code = int(self._drives.alarm_codes[index])
        self._drives.clear_alarm(index)
        if code:
            self._log(f"'A': alarm 0x{code:02X} of axis {index + 1} cleared")
        if self._state is CabinetState.ALARM and not np.any(self._drives.alarm_codes):
            self._master_code = 0
            self._enter(CabinetState.STOP, "all alarms cleared")

    def _control_reply(self, seq: int) -> ControlReply:
        """The 'C' reply from the plant's state and the drives' (§2.6, §2.7), per axis in plain Python numbers
        (a few axes: cheaper than numpy here)."""
        positions = self._plant.positions()
        q = positions.tolist() if isinstance(positions, np.ndarray) else [float(v) for v in positions]
        velocities = self._plant.velocities()
        v = velocities.tolist() if isinstance(velocities, np.ndarray) else [float(x) for x in velocities]
        _, applied = self._drives.tick_state()
        angles = self._scaling.angle_counts_list(q)
        speeds = self._scaling.speed_counts_list(v)
        torques = self._scaling.joint_torque_counts_list(applied.tolist())
        uncontrollable = UNCONTROLLABLE if self._state is CabinetState.ALARM else 0
        status = [bits | uncontrollable for bits in self._drives.reply_status_bits]
        lower, upper = self._lower_list, self._upper_list
        for i in range(self._n):
            if lower is not None and q[i] <= lower[i]:
                status[i] |= NEGATIVE_LIMIT
            if upper is not None and q[i] >= upper[i]:
                status[i] |= POSITIVE_LIMIT
        axes = tuple(map(AxisReply, status, angles, speeds, torques))
        master = (self._master_code << ALARM_CODE_SHIFT) | uncontrollable
        return ControlReply(seq, axes, master, self._settings.reply_length)

    # --- Bookkeeping ------------------------------------------------------------------------------------------------

    def _hold(self) -> None:
        """Brakes on, servo off on every axis (status 0x0001), integrators reset."""
        n = self._n
        self._drives.set_command(np.full(n, BRAKE, dtype=np.int64), np.zeros(n, np.int64), np.zeros(n, np.int64))
        self._drives.reset_integrators()

    def _enter(self, state: CabinetState, why: str) -> None:
        if state is self._state:
            return
        self._log(f"{self._state.name} -> {state.name} ({why})")
        self._owner = None  # a session holds CONTROL only: 'E', a watchdog trip or an alarm ends it (§5.8)
        self._state = state
        self._state_changes += 1
        self._ignored_c_logged = False

    def _reject_other_session(self, source: object) -> None:
        self._reject(
            "other_session",
            f"packet from {source!r} dropped: {self._owner!r} holds CONTROL (until its 'E' or a watchdog trip)",
        )

    def _reject(self, reason: str, text: str) -> None:
        self._rejected[reason] += 1
        self._log(f"rejected ({reason}): {text}")

    def _ignore(self, reason: str, text: str) -> None:
        self._ignored[reason] += 1
        self._log(text)

    def _log(self, text: str) -> None:
        self._events.append(CabinetEvent(self.time_s, text))


def _kind(command: Command) -> str:
    if isinstance(command, ControlCommand):
        return CONTROL
    if isinstance(command, ClearAlarm):
        return CLEAR_ALARM
    return command.kind


def _finite_number(value: object) -> bool:
    return (
        isinstance(value, int | float | np.integer | np.floating)
        and not isinstance(value, bool)
        and math.isfinite(value)
    )


def _limit_tuple(name: str, value: object) -> tuple[float, ...] | None:
    if value is None:
        return None
    try:
        limits = tuple(float(v) for v in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise SettingsError(name, value, "None or finite angles [rad], one per axis") from None
    if not limits or not all(math.isfinite(v) for v in limits):
        raise SettingsError(name, value, "None or finite angles [rad], one per axis")
    return limits


def _with_axes(name: str, value: Any, n: int, default: Any) -> Any:
    """``value`` (a :class:`Scaling` or :class:`DriveSettings`) if it has ``n`` axes; the PA10 default for None
    when n = 7; else :class:`SettingsError`."""
    if value is None:
        value = default()
        if value.n_axes != n:
            raise SettingsError(name, None, f"{default.__name__} for {n} axes (the default is the PA10's 7)")
        return value
    if getattr(value, "n_axes", None) != n:
        raise SettingsError(f"{name}.n_axes", getattr(value, "n_axes", None), f"{n} axes (plant.n_axes)")
    return value
