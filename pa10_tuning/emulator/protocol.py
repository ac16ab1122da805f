"""The PA10 ARCNET protocol: packets, their three byte forms, the messages and the unit scaling.

Three layers, each a pure function of its input:

1. **Byte forms of one packet** (:class:`Packet` = SID, DID and the N data bytes):

   * the 256-byte COM20020 page image, ``[SID][DID][COUNT = 256 - N] ... data at COUNT..255``
     (docs/arcnet.md §1.1, §1.3): :func:`encode_page`, :func:`decode_page`;
   * the Linux raw ``archdr`` image, ``[source][dest][offset[0] = 256 - N][offset[1]] + data`` (§1.5):
     :func:`encode_raw`, :func:`decode_raw`;
   * the compact datagram used on UDP, ``[SID][DID] + data``: :func:`encode_compact`, :func:`decode_compact`.

   Only short packets exist on the PA10 link: 1 <= N <= 253 (§1.4, §5.1).

2. **Messages** (the data block ``[seq][type letter][payload]``, §2.1): frozen, self-validating dataclasses;
   :func:`encode` turns one into its data block, :func:`decode_command` (cabinet side) and
   :func:`decode_reply` (controller side) turn a data block back into a message. All multi-byte fields are
   big-endian (§2.3).

3. **Scaling** between SI units and counts (§2.5, §2.8): :class:`Scaling`.

Every failure raises a typed :class:`~pa10_tuning.emulator.errors.ProtocolError` naming the field, its
value and what was expected.
"""

from __future__ import annotations

import functools
import math
import operator
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .errors import BadCount, InvalidField, SettingsError, TruncatedPage, UnknownType, WrongLength

# --- Nodes and sizes (§1.1, §1.4, §5.2) -------------------------------------------------------------------

#: Node id of the control PC (the cabinet replies to it).
CONTROLLER_NODE = 0xFF
#: Node id of the PA10 servo-driver cabinet.
CABINET_NODE = 0xFE
#: ARCNET broadcast destination; the cabinet ignores broadcasts (§5.2).
BROADCAST_NODE = 0x00
#: Number of servo axes in every ARCNET 'C' command and reply; a 6CE keeps 7 slots (§2.12).
N_AXES = 7
#: Most axis blocks a message may carry (the generic wire, docs/generic_cabinet.md; ARCNET takes exactly 7).
MAX_AXES = 32

#: Size of one COM20020 page [bytes] (§1.1).
PAGE_SIZE = 256
#: Size of the Linux ``arc_hardware`` header [bytes] (§1.5).
RAW_HEADER_SIZE = 4
#: Size of the compact datagram header (SID, DID) [bytes].
COMPACT_HEADER_SIZE = 2
#: Largest data block of a short packet [bytes] (§1.4: COUNT >= 3).
MAX_SHORT_DATA = 253

# --- Type letters (§2.2) ----------------------------------------------------------------------------------

START = "S"
CONTROL = "C"
END = "E"
BRAKE_RELEASE = "T"
CLEAR_ALARM = "A"
#: Letters whose payload is not public (§2.2): the cabinet echoes them with N = 2 and logs them (§2.12).
UNSUPPORTED_KINDS = ("M", "W", "P", "R")
SIMPLE_COMMAND_KINDS = (START, END, BRAKE_RELEASE)
SIMPLE_REPLY_KINDS = (START, END, BRAKE_RELEASE, CLEAR_ALARM, *UNSUPPORTED_KINDS)
COMMAND_KINDS = (START, CONTROL, END, BRAKE_RELEASE, CLEAR_ALARM, *UNSUPPORTED_KINDS)

#: Data length N of a 'C' command: seq, type, 7 x 6 axis bytes, 2 general bytes (§2.3).
COMMAND_LENGTH = 46
#: Data length N of an 'A' command: seq, type, u16 axis (§2.2).
CLEAR_ALARM_LENGTH = 4
#: Data length N of 'S', 'E', 'T' and of every non-'C' reply (§2.10).
SIMPLE_LENGTH = 2
#: Data lengths N a 'C' reply may have: 74 (book, orca driver) or 82/84 (the QNX driver's struct), §2.6.
REPLY_LENGTHS = (74, 82, 84)
DEFAULT_REPLY_LENGTH = 74
#: Bytes of a 'C' reply that carry data; the rest of an 82/84-byte reply is zero (§2.6).
REPLY_DATA_LENGTH = 74

# --- Status bits and alarm codes (§2.4, §2.7) ---------------------------------------------------------------

#: Command status bit 0: brake engaged (1 = on).
BRAKE = 0x0001
#: Command status bit 1: servo power on.
SERVO_ON = 0x0002
#: Command status bit 2: 1 = torque command, 0 = speed command.
TORQUE_MODE = 0x0004

#: Reply status: positive angle limit reached.
POSITIVE_LIMIT = 0x0001
#: Reply status: negative angle limit reached.
NEGATIVE_LIMIT = 0x0002
#: Reply status (servo and master word): uncontrollable.
UNCONTROLLABLE = 0x4000
#: Reply status: servo power off.
POWER_OFF = 0x8000

#: The 8-bit alarm code field, bits 4..11 of a reply status word (§2.7).
ALARM_CODE_MASK = 0x0FF0
ALARM_CODE_SHIFT = 4
#: Servo alarm code "communication timeout" (word value 0x0FF0, §2.7).
SERVO_COMM_TIMEOUT = 0xFF
#: Master alarm code "communication with upper controller timed out" (word value 0x0050, §2.7).
MASTER_COMM_TIMEOUT = 0x05

U8_MAX = 0xFF
U16_MAX = 0xFFFF
S16_MIN, S16_MAX = -0x8000, 0x7FFF
S32_MIN, S32_MAX = -0x80000000, 0x7FFFFFFF

_HEAD = struct.Struct(">BB")
_COMMAND_BODY = struct.Struct(">" + "Hhh" * 7 + "H")  # the 7 axis blocks and the general word (§2.3)
_REPLY_BODY = struct.Struct(">" + "Hihh" * 7 + "H")  # the 7 axis blocks and the master word (§2.6)
_U16 = struct.Struct(">H")
_COMMAND_AXES_OFFSET = 2
_REPLY_AXES_OFFSET = 2


def alarm_code(word: int) -> int:
    """The 8-bit alarm code in bits 4..11 of a reply status word (§2.7): ``(word >> 4) & 0xFF``."""
    return (_integer("word", word, 0, U16_MAX) & ALARM_CODE_MASK) >> ALARM_CODE_SHIFT


def with_alarm_code(word: int, code: int) -> int:
    """``word`` with its alarm-code field (bits 4..11) replaced by ``code`` (0..255, §2.7); other bits kept."""
    word = _integer("word", word, 0, U16_MAX)
    code = _integer("code", code, 0, U8_MAX)
    return (word & ~ALARM_CODE_MASK & U16_MAX) | (code << ALARM_CODE_SHIFT)


# --- Packets and their byte forms (§1) ------------------------------------------------------------------------


@dataclass(frozen=True)
class Packet:
    """One ARCNET short packet at the application level (§1.1, §5.1).

    Attributes:
        sid: Source node id (0..255): 0xFF the controller, 0xFE the cabinet.
        did: Destination node id (0..255; 0 is broadcast).
        data: The N data bytes: sequence byte, type letter, payload (§2.1). Its length is checked by the
            byte-form encoders (1 <= N <= 253), not here, so that malformed packets can be represented.
    """

    sid: int
    did: int
    data: bytes

    def __post_init__(self) -> None:
        sid, did = self.sid, self.did
        if type(sid) is int and type(did) is int and 0 <= sid <= U8_MAX and 0 <= did <= U8_MAX:
            if type(self.data) is bytes:
                return  # the common case: nothing to convert
        object.__setattr__(self, "sid", _integer("sid", self.sid, 0, U8_MAX))
        object.__setattr__(self, "did", _integer("did", self.did, 0, U8_MAX))
        if not isinstance(self.data, bytes | bytearray | memoryview):
            raise InvalidField("data", self.data, "bytes")
        object.__setattr__(self, "data", bytes(self.data))


def encode_page(packet: Packet) -> bytes:
    """The 256-byte COM20020 page image of a short packet (§1.1, §1.3).

    ``page[0] = SID``, ``page[1] = DID``, ``page[2] = COUNT = 256 - N``, bytes 3..COUNT-1 zero, and the data
    at COUNT..255, so that the last data byte is at address 255.

    Raises:
        BadCount: N = 0 (``"empty"``) or N > 253 (``"too_long"``).
    """
    n = _check_data_length(len(packet.data))
    page = bytearray(PAGE_SIZE)
    page[0], page[1], page[2] = packet.sid, packet.did, PAGE_SIZE - n
    page[PAGE_SIZE - n :] = packet.data
    return bytes(page)


def decode_page(page: bytes) -> Packet:
    """The packet held in a 256-byte COM20020 page image (§1.1, §1.2).

    Raises:
        TruncatedPage: The image is shorter than 256 bytes.
        WrongLength: The image is longer than 256 bytes.
        BadCount: COUNT = 0 (``"long_packet"``: a long packet, not used by the PA10) or COUNT = 1, 2
            (``"bad_count"``: N = 255, 254 are impossible, §1.4).
    """
    page = bytes(page)
    if len(page) < PAGE_SIZE:
        raise TruncatedPage("page length", len(page), f"{PAGE_SIZE} bytes (one COM20020 page, §1.1)")
    if len(page) > PAGE_SIZE:
        raise WrongLength("page length", len(page), f"{PAGE_SIZE} bytes (one COM20020 page, §1.1)")
    count = _check_count(page[2])
    return Packet(page[0], page[1], page[count:])


def encode_raw(packet: Packet, offset1: int = 0) -> bytes:
    """The Linux raw-mode ``archdr`` image: ``[source][dest][256 - N][offset1] + data`` (§1.5).

    Args:
        packet: The packet.
        offset1: Value of ``offset[1]`` (buffer byte 3, outside the data area of a short packet, so it never
            reaches the wire; the orca driver writes 0xB7 there, §1.5). 0..255.

    Raises:
        BadCount: N = 0 or N > 253.
    """
    n = _check_data_length(len(packet.data))
    offset1 = _integer("offset1", offset1, 0, U8_MAX)
    return bytes((packet.sid, packet.did, PAGE_SIZE - n, offset1)) + packet.data


def decode_raw(frame: bytes) -> Packet:
    """The packet held in a Linux raw-mode ``archdr`` image (§1.5); ``offset[1]`` is ignored.

    Raises:
        TruncatedPage: The frame is shorter than the 4-byte hard header.
        BadCount: ``offset[0]`` (COUNT) is 0 (long packet) or 1, 2.
        WrongLength: The number of data bytes after the header is not ``256 - COUNT``.
    """
    frame = bytes(frame)
    if len(frame) < RAW_HEADER_SIZE:
        raise TruncatedPage("raw frame length", len(frame), f">= {RAW_HEADER_SIZE} bytes (the archdr header, §1.5)")
    count = _check_count(frame[2])
    n = PAGE_SIZE - count
    if len(frame) - RAW_HEADER_SIZE != n:
        raise WrongLength("raw data length", len(frame) - RAW_HEADER_SIZE, f"{n} bytes (256 - COUNT, COUNT = {count})")
    return Packet(frame[0], frame[1], frame[RAW_HEADER_SIZE:])


def encode_compact(packet: Packet) -> bytes:
    """The compact datagram ``[SID][DID] + data`` used on UDP.

    Raises:
        BadCount: N = 0 or N > 253 (the short-packet limits hold on every transport, §1.4).
    """
    _check_data_length(len(packet.data))
    return bytes((packet.sid, packet.did)) + packet.data


def decode_compact(frame: bytes) -> Packet:
    """The packet held in a compact datagram ``[SID][DID] + data``.

    Raises:
        TruncatedPage: The datagram is shorter than its 2-byte header.
        BadCount: No data byte (``"empty"``) or more than 253 (``"too_long"``).
    """
    frame = bytes(frame)
    if len(frame) < COMPACT_HEADER_SIZE:
        raise TruncatedPage("compact frame length", len(frame), f">= {COMPACT_HEADER_SIZE} bytes (SID, DID)")
    _check_data_length(len(frame) - COMPACT_HEADER_SIZE)
    return Packet(frame[0], frame[1], frame[COMPACT_HEADER_SIZE:])


#: The byte forms by name, as accepted by :meth:`Cabinet.handle_frame` and :class:`LockstepLink`.
FORMS = ("compact", "page", "raw")


def encode_form(packet: Packet, form: str) -> bytes:
    """:func:`encode_compact`, :func:`encode_page` or :func:`encode_raw` chosen by ``form`` (see :data:`FORMS`).

    Raises:
        SettingsError: ``form`` is not one of :data:`FORMS`.
    """
    if form == "compact":
        return encode_compact(packet)
    if form == "page":
        return encode_page(packet)
    if form == "raw":
        return encode_raw(packet)
    raise SettingsError("form", form, f"one of {', '.join(FORMS)}")


def decode_form(frame: bytes, form: str) -> Packet:
    """:func:`decode_compact`, :func:`decode_page` or :func:`decode_raw` chosen by ``form``.

    Raises:
        SettingsError: ``form`` is not one of :data:`FORMS`.
    """
    if form == "compact":
        return decode_compact(frame)
    if form == "page":
        return decode_page(frame)
    if form == "raw":
        return decode_raw(frame)
    raise SettingsError("form", form, f"one of {', '.join(FORMS)}")


def check_form(form: str) -> str:
    """``form`` if it names a byte form (:data:`FORMS`), else :class:`SettingsError`."""
    if form not in FORMS:
        raise SettingsError("form", form, f"one of {', '.join(FORMS)}")
    return form


# --- Messages (§2) ----------------------------------------------------------------------------------------------


class _AxisCommandFields(NamedTuple):
    status: int
    torque_counts: int = 0
    speed_counts: int = 0


class AxisCommand(_AxisCommandFields):
    """One axis block of a 'C' command (§2.3): big-endian u16 status, s16 torque, s16 speed.

    An immutable named tuple (one per axis and frame: cheaper to build than a dataclass), validated on construction.

    Attributes:
        status: Command status bits (§2.4): :data:`BRAKE`, :data:`SERVO_ON`, :data:`TORQUE_MODE`. 0..0xFFFF.
        torque_counts: Torque command [counts], 4096 = rated motor torque (§2.5). int16.
        speed_counts: Speed command [counts], 5000 counts per rad/s (§2.5). int16.
    """

    __slots__ = ()

    def __new__(cls, status: int, torque_counts: int = 0, speed_counts: int = 0) -> AxisCommand:
        if not (
            type(status) is int
            and type(torque_counts) is int
            and type(speed_counts) is int
            and 0 <= status <= U16_MAX
            and S16_MIN <= torque_counts <= S16_MAX
            and S16_MIN <= speed_counts <= S16_MAX
        ):
            status = _integer("status", status, 0, U16_MAX)
            torque_counts = _integer("torque_counts", torque_counts, S16_MIN, S16_MAX)
            speed_counts = _integer("speed_counts", speed_counts, S16_MIN, S16_MAX)
        return tuple.__new__(cls, (status, torque_counts, speed_counts))


@dataclass(frozen=True)
class ControlCommand:
    """The 'C' command: n axis blocks and the general word (§2.3). On the ARCNET wire n = 7 and N = 46 (§5.4): seq,
    'C', 7 axis blocks at data[2 + 6i], general word at data[44]; the generic wire carries any n
    (docs/generic_cabinet.md).

    Attributes:
        seq: Sequence byte (0..255), echoed by the cabinet (§2.1).
        axes: The n :class:`AxisCommand` blocks (1..32; 7 on the ARCNET wire), axis 1 first.
        general: The general word (0..0xFFFF): digital outputs for one driver, comm-CPU flags for another
            (§2.3); the cabinet stores it and logs changes.
    """

    seq: int
    axes: tuple[AxisCommand, ...]
    general: int = 0

    def __post_init__(self) -> None:
        _set_integer(self, "seq", 0, U8_MAX)
        _set_axes(self, AxisCommand)
        _set_integer(self, "general", 0, U16_MAX)

    @classmethod
    def from_arrays(
        cls,
        seq: int,
        statuses: ArrayLike,
        torque_counts: ArrayLike = 0,
        speed_counts: ArrayLike = 0,
        general: int = 0,
        *,
        n_axes: int | None = None,
    ) -> ControlCommand:
        """Build from per-axis integer arrays (n,) or scalars broadcast to all n axes.

        Args:
            n_axes: The number of axes n (1..32); default: the length of the array arguments (they must agree),
                or 7 (the PA10) when every argument is a scalar.
        """
        n = n_axes
        if n is None:
            for name, value in (
                ("statuses", statuses),
                ("torque_counts", torque_counts),
                ("speed_counts", speed_counts),
            ):
                length = _column_length(name, value)
                if length is not None:
                    n = length
                    break
            else:
                n = N_AXES
        elif isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_AXES:
            raise InvalidField("n_axes", n, f"an integer in 1..{MAX_AXES}")
        columns = [
            _integer_column("statuses", statuses, n),
            _integer_column("torque_counts", torque_counts, n),
            _integer_column("speed_counts", speed_counts, n),
        ]
        axes = tuple(AxisCommand(s, t, v) for s, t, v in zip(*columns, strict=True))
        return cls(seq, axes, general)

    @property
    def statuses(self) -> np.ndarray:
        """Status words, (n,) int64."""
        return np.array([axis.status for axis in self.axes], dtype=np.int64)

    @property
    def torque_counts(self) -> np.ndarray:
        """Torque commands [counts], (n,) int64."""
        return np.array([axis.torque_counts for axis in self.axes], dtype=np.int64)

    @property
    def speed_counts(self) -> np.ndarray:
        """Speed commands [counts], (n,) int64."""
        return np.array([axis.speed_counts for axis in self.axes], dtype=np.int64)


class _AxisReplyFields(NamedTuple):
    status: int
    angle_counts: int
    speed_counts: int = 0
    torque_counts: int = 0


class AxisReply(_AxisReplyFields):
    """One axis block of a 'C' reply (§2.6): big-endian u16 status, s32 angle, s16 speed, s16 torque.

    An immutable named tuple, validated on construction.

    Attributes:
        status: Reply status (§2.7): limit bits, alarm code in bits 4..11, 0x4000, 0x8000. 0..0xFFFF.
        angle_counts: Joint angle [counts], 819200 per revolution, 0 = 0 rad (§2.8). int32.
        speed_counts: Joint speed [counts], 5000 per rad/s (§2.8). int16.
        torque_counts: Torque [counts], 4096 = rated motor torque (§2.8). int16.
    """

    __slots__ = ()

    def __new__(cls, status: int, angle_counts: int, speed_counts: int = 0, torque_counts: int = 0) -> AxisReply:
        if not (
            type(status) is int
            and type(angle_counts) is int
            and type(speed_counts) is int
            and type(torque_counts) is int
            and 0 <= status <= U16_MAX
            and S32_MIN <= angle_counts <= S32_MAX
            and S16_MIN <= speed_counts <= S16_MAX
            and S16_MIN <= torque_counts <= S16_MAX
        ):
            status = _integer("status", status, 0, U16_MAX)
            angle_counts = _integer("angle_counts", angle_counts, S32_MIN, S32_MAX)
            speed_counts = _integer("speed_counts", speed_counts, S16_MIN, S16_MAX)
            torque_counts = _integer("torque_counts", torque_counts, S16_MIN, S16_MAX)
        return tuple.__new__(cls, (status, angle_counts, speed_counts, torque_counts))


@dataclass(frozen=True)
class ControlReply:
    """The cabinet's answer to 'C' (§2.6): n axis blocks and the master word. On the ARCNET wire n = 7 (§5.5): seq,
    'C', 7 axis blocks at data[2 + 10i], master word at data[72]; the generic wire carries any n.

    Attributes:
        seq: The echoed sequence byte (0..255).
        axes: The n :class:`AxisReply` blocks (1..32; 7 on the ARCNET wire), axis 1 first.
        master_status: Master / comm-CPU status word (§2.7): bits plus an alarm code in bits 4..11.
        length: ARCNET data length N: 74 (default), or 82 / 84 with the extra bytes zero (§2.6); the generic
            wire has one reply length and ignores this field.
    """

    seq: int
    axes: tuple[AxisReply, ...]
    master_status: int = 0
    length: int = DEFAULT_REPLY_LENGTH

    def __post_init__(self) -> None:
        _set_integer(self, "seq", 0, U8_MAX)
        _set_axes(self, AxisReply)
        _set_integer(self, "master_status", 0, U16_MAX)
        object.__setattr__(self, "length", check_reply_length(self.length))

    @property
    def statuses(self) -> np.ndarray:
        """Status words, (n,) int64."""
        return np.array([axis.status for axis in self.axes], dtype=np.int64)

    @property
    def angle_counts(self) -> np.ndarray:
        """Joint angles [counts], (n,) int64."""
        return np.array([axis.angle_counts for axis in self.axes], dtype=np.int64)

    @property
    def speed_counts(self) -> np.ndarray:
        """Joint speeds [counts], (n,) int64."""
        return np.array([axis.speed_counts for axis in self.axes], dtype=np.int64)

    @property
    def torque_counts(self) -> np.ndarray:
        """Torques [counts], (n,) int64."""
        return np.array([axis.torque_counts for axis in self.axes], dtype=np.int64)


@dataclass(frozen=True)
class SimpleCommand:
    """'S' (start control), 'E' (end control, brakes on) or 'T' (brake release): N = 2, no payload (§2.2)."""

    seq: int
    kind: str

    def __post_init__(self) -> None:
        _set_integer(self, "seq", 0, U8_MAX)
        _check_kind(self.kind, SIMPLE_COMMAND_KINDS)


@dataclass(frozen=True)
class ClearAlarm:
    """'A': clear the servo alarm of one axis, N = 4, big-endian u16 axis number (§2.2).

    Attributes:
        seq: Sequence byte (0..255).
        axis: Axis number as sent (0..0xFFFF); the cabinet interprets it (1..7 by default, §2.2).
    """

    seq: int
    axis: int

    def __post_init__(self) -> None:
        _set_integer(self, "seq", 0, U8_MAX)
        _set_integer(self, "axis", 0, U16_MAX)


@dataclass(frozen=True)
class UnsupportedCommand:
    """'M', 'W', 'P' or 'R': letters whose payload is not public (§2.2); the payload is kept verbatim.

    Attributes:
        seq: Sequence byte (0..255).
        kind: The letter.
        payload: The bytes after the type letter (0..251 bytes).
    """

    seq: int
    kind: str
    payload: bytes = b""

    def __post_init__(self) -> None:
        _set_integer(self, "seq", 0, U8_MAX)
        _check_kind(self.kind, UNSUPPORTED_KINDS)
        if not isinstance(self.payload, bytes | bytearray | memoryview):
            raise InvalidField("payload", self.payload, "bytes")
        object.__setattr__(self, "payload", bytes(self.payload))
        if len(self.payload) > MAX_SHORT_DATA - 2:
            raise InvalidField("payload length", len(self.payload), f"<= {MAX_SHORT_DATA - 2} bytes")


@dataclass(frozen=True)
class SimpleReply:
    """The cabinet's N = 2 echo ``[seq][type]`` to S, E, T, A and the unsupported letters M, W, P, R (§2.10)."""

    seq: int
    kind: str

    def __post_init__(self) -> None:
        _set_integer(self, "seq", 0, U8_MAX)
        _check_kind(self.kind, SIMPLE_REPLY_KINDS)


Command = ControlCommand | SimpleCommand | ClearAlarm | UnsupportedCommand
Reply = ControlReply | SimpleReply
Message = Command | Reply


def encode(message: Message) -> bytes:
    """The ARCNET data block of a message: ``[seq][type letter][payload]``, big-endian (§2.1, §2.3, §2.6).

    The message's fields were validated when it was built; a field that still does not fit its wire range
    (an object altered after construction) raises :class:`InvalidField` too.

    Raises:
        InvalidField: ``message`` is not one of the message classes, a field does not fit the wire, or a 'C'
            message does not have exactly 7 axis blocks.
    """
    try:
        return _encode(message)
    except struct.error as exc:
        raise InvalidField("message", message, f"fields within their wire ranges ({exc})") from exc


def _encode(message: Message) -> bytes:
    if isinstance(message, ControlCommand | ControlReply) and len(message.axes) != N_AXES:
        raise InvalidField(
            "axes",
            f"{len(message.axes)} blocks",
            f"{N_AXES} (the PA10 ARCNET layout, §2.3, §2.6; other arms: the generic codec)",
        )
    if isinstance(message, ControlCommand):
        fields = [v for a in message.axes for v in (a.status, a.torque_counts, a.speed_counts)]
        return _HEAD.pack(message.seq, ord(CONTROL)) + _COMMAND_BODY.pack(*fields, message.general)
    if isinstance(message, ControlReply):
        fields = [v for a in message.axes for v in (a.status, a.angle_counts, a.speed_counts, a.torque_counts)]
        head = _HEAD.pack(message.seq, ord(CONTROL)) + _REPLY_BODY.pack(*fields, message.master_status)
        return head + bytes(message.length - REPLY_DATA_LENGTH)
    if isinstance(message, SimpleCommand | SimpleReply):
        return _HEAD.pack(message.seq, ord(message.kind))
    if isinstance(message, ClearAlarm):
        return _HEAD.pack(message.seq, ord(CLEAR_ALARM)) + _U16.pack(message.axis)
    if isinstance(message, UnsupportedCommand):
        return _HEAD.pack(message.seq, ord(message.kind)) + message.payload
    raise InvalidField("message", type(message).__name__, "a PA10 message (ControlCommand, SimpleReply, ...)")


def decode_command(data: bytes) -> Command:
    """The command a controller sent, from its data block (cabinet side, §2.2, §2.3).

    Raises:
        WrongLength: Fewer than 2 bytes, or the wrong length for the type letter ('C' 46, 'A' 4, S/E/T 2).
        UnknownType: The type letter is not one of S, C, E, T, A, M, W, P, R.
    """
    data = bytes(data)
    seq, kind = _head(data)
    if kind == CONTROL:
        _check_length(data, kind, COMMAND_LENGTH, "§2.3")
        values = _COMMAND_BODY.unpack_from(data, _COMMAND_AXES_OFFSET)
        # The struct's field widths are the wire ranges: decoded values need no range check.
        make = tuple.__new__
        axes = (
            make(AxisCommand, values[0:3]),
            make(AxisCommand, values[3:6]),
            make(AxisCommand, values[6:9]),
            make(AxisCommand, values[9:12]),
            make(AxisCommand, values[12:15]),
            make(AxisCommand, values[15:18]),
            make(AxisCommand, values[18:21]),
        )
        return _trusted(ControlCommand, seq=seq, axes=axes, general=values[21])
    if kind in SIMPLE_COMMAND_KINDS:
        _check_length(data, kind, SIMPLE_LENGTH, "§2.2")
        return SimpleCommand(seq, kind)
    if kind == CLEAR_ALARM:
        _check_length(data, kind, CLEAR_ALARM_LENGTH, "§2.2")
        (axis,) = _U16.unpack_from(data, 2)
        return ClearAlarm(seq, axis)
    if kind in UNSUPPORTED_KINDS:
        return UnsupportedCommand(seq, kind, data[2:])
    raise UnknownType("type", _letter(data[1]), f"a command letter, one of {', '.join(COMMAND_KINDS)} (§2.2)")


def decode_reply(data: bytes, reply_length: int = DEFAULT_REPLY_LENGTH) -> Reply:
    """The reply a cabinet sent, from its data block (controller side, §2.6, §2.10).

    Args:
        data: The data block.
        reply_length: The data length N expected of a 'C' reply: 74, 82 or 84 (§2.6).

    Raises:
        WrongLength: Fewer than 2 bytes, a 'C' reply not ``reply_length`` long, another reply not 2 long.
        UnknownType: The type letter is not one the cabinet answers with.
        SettingsError: ``reply_length`` is not 74, 82 or 84.
    """
    reply_length = check_reply_length(reply_length)
    data = bytes(data)
    seq, kind = _head(data)
    if kind == CONTROL:
        _check_length(data, kind, reply_length, "§2.6")
        values = _REPLY_BODY.unpack_from(data, _REPLY_AXES_OFFSET)
        make = tuple.__new__  # decoded values are within the wire ranges by construction
        axes = (
            make(AxisReply, values[0:4]),
            make(AxisReply, values[4:8]),
            make(AxisReply, values[8:12]),
            make(AxisReply, values[12:16]),
            make(AxisReply, values[16:20]),
            make(AxisReply, values[20:24]),
            make(AxisReply, values[24:28]),
        )
        return _trusted(ControlReply, seq=seq, axes=axes, master_status=values[28], length=reply_length)
    if kind in SIMPLE_REPLY_KINDS:
        _check_length(data, kind, SIMPLE_LENGTH, "§2.10")
        return SimpleReply(seq, kind)
    raise UnknownType("type", _letter(data[1]), f"a reply letter, one of C, {', '.join(SIMPLE_REPLY_KINDS)} (§2.10)")


def command_packet(message: Command, sid: int = CONTROLLER_NODE, did: int = CABINET_NODE) -> Packet:
    """The packet carrying a command from the controller to the cabinet."""
    return Packet(sid, did, encode(message))


def reply_packet(message: Reply, did: int = CONTROLLER_NODE) -> Packet:
    """The packet carrying a reply from the cabinet (0xFE) to ``did``."""
    return Packet(CABINET_NODE, did, encode(message))


def check_reply_length(length: int) -> int:
    """``length`` if it is a valid 'C' reply length (74, 82, 84; §2.6), else :class:`SettingsError`."""
    if type(length) is int and length in REPLY_LENGTHS:
        return length
    if isinstance(length, bool) or not isinstance(length, int | np.integer) or int(length) not in REPLY_LENGTHS:
        raise SettingsError("reply_length", length, "74, 82 or 84 data bytes (§2.6)")
    return int(length)


# --- Scaling (§2.5, §2.8) ---------------------------------------------------------------------------------------

#: Angle counts per joint revolution (§2.8; 16384-count resolver behind a 50:1 gear).
ANGLE_COUNTS_PER_REV = 819200
#: Speed counts per rad/s, command and reply (§2.5, §2.8).
SPEED_COUNTS_PER_RAD_S = 5000
#: Torque counts at 100 % of the rated motor torque (§2.5).
TORQUE_COUNTS_AT_RATED = 4096


#: Rated motor torques of the PA10-7CE's axes [N m] (orca driver's ``maxRatedMotorTorque``, §2.5).
PA10_RATED_MOTOR_TORQUE_NM = (4.64, 4.64, 2.0, 2.0, 0.29, 0.29, 0.29)
#: Gear ratio of every axis when none is given [-] (the QNX driver's 50, §2.5).
DEFAULT_GEAR_RATIO = 50.0


@dataclass(frozen=True)
class Scaling:
    """Conversions between SI joint quantities and protocol counts (§2.5, §2.8, §5.6), for n axes.

    The count scales are the PA10's for every arm and both wires (docs/generic_cabinet.md §4): 819200 angle
    counts per revolution, 5000 speed counts per rad/s (int16), ±4096 torque counts = the effort limit. Only the
    effort limit (rated motor torque x gear ratio) is per axis.

    All conversions are vectorised: torque conversions broadcast over a last axis of length n; angle and speed
    conversions accept any shape. SI to counts rounds to nearest (ties to even, :func:`numpy.rint`) and
    saturates to the field's range.

    Attributes:
        rated_motor_torque_Nm: Rated motor torque per axis [N m], (n,), the torque at 4096 counts (orca driver's
            ``maxRatedMotorTorque``, §2.5); its length is the number of axes n (1..32). Default: the PA10-7CE.
        gear_ratio: Gear ratio per axis [-], (n,): joint torque = motor torque x gear ratio; None (the default)
            means 50 on every axis (the QNX driver's figure).
    """

    rated_motor_torque_Nm: tuple[float, ...] = PA10_RATED_MOTOR_TORQUE_NM
    gear_ratio: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        rated = _positive_tuple("rated_motor_torque_Nm", self.rated_motor_torque_Nm, None)
        object.__setattr__(self, "rated_motor_torque_Nm", rated)
        gear = (DEFAULT_GEAR_RATIO,) * len(rated) if self.gear_ratio is None else self.gear_ratio
        object.__setattr__(self, "gear_ratio", _positive_tuple("gear_ratio", gear, len(rated)))

    @property
    def n_axes(self) -> int:
        """Number of axes n."""
        return len(self.rated_motor_torque_Nm)

    @functools.cached_property
    def effort_limit_Nm(self) -> np.ndarray:
        """Joint torque at 4096 counts [N m], (n,): rated motor torque x gear ratio (read-only)."""
        return _read_only(np.multiply(self.rated_motor_torque_Nm, self.gear_ratio or ()))  # a tuple by now

    @functools.cached_property
    def torque_per_count_Nm(self) -> np.ndarray:
        """Joint torque of one count [N m], (n,): effort limit / 4096 (read-only)."""
        return _read_only(self.effort_limit_Nm / TORQUE_COUNTS_AT_RATED)

    @functools.cached_property
    def _counts_per_joint_torque(self) -> np.ndarray:
        return _read_only(TORQUE_COUNTS_AT_RATED / self.effort_limit_Nm)

    def angle_to_counts(self, angle_rad: ArrayLike) -> np.ndarray:
        """Joint angle [rad] to counts (int64, saturated to int32), 819200 per revolution, 0 counts = 0 rad."""
        return _to_counts("angle_rad", angle_rad, _ANGLE_COUNTS_PER_RAD, S32_MIN, S32_MAX)

    def counts_to_angle(self, counts: ArrayLike) -> np.ndarray:
        """Angle counts to joint angle [rad]: ``counts x 2π / 819200``."""
        return np.asarray(counts, dtype=float) * (2.0 * math.pi / ANGLE_COUNTS_PER_REV)

    def speed_to_counts(self, speed_rad_s: ArrayLike) -> np.ndarray:
        """Joint speed [rad/s] to counts (int64, saturated to int16 = ±6.55 rad/s), 5000 per rad/s."""
        return _to_counts("speed_rad_s", speed_rad_s, SPEED_COUNTS_PER_RAD_S, S16_MIN, S16_MAX)

    def counts_to_speed(self, counts: ArrayLike) -> np.ndarray:
        """Speed counts to joint speed [rad/s]: ``counts / 5000``."""
        return np.asarray(counts, dtype=float) / SPEED_COUNTS_PER_RAD_S

    def joint_torque_to_counts(self, torque_Nm: ArrayLike) -> np.ndarray:
        """Joint torque [N m], (..., n), to counts (int64) clamped to ±4096 (the effort limit, §2.5)."""
        limit = TORQUE_COUNTS_AT_RATED
        return _to_counts("torque_Nm", torque_Nm, self._counts_per_joint_torque, -limit, limit)

    # The same conversions on lists of Python floats, for the per-frame hot paths (a few numbers cost less in
    # plain Python than in numpy); equal to the array versions, ties to even included (a test checks).

    def angle_counts_list(self, angle_rad: Sequence[float]) -> list[int]:
        """:meth:`angle_to_counts` of a list [rad]; :class:`InvalidField` on a non-finite value."""
        return _count_list("angle_rad", angle_rad, _ANGLE_COUNTS_PER_RAD, S32_MIN, S32_MAX)

    def speed_counts_list(self, speed_rad_s: Sequence[float]) -> list[int]:
        """:meth:`speed_to_counts` of a list [rad/s]; :class:`InvalidField` on a non-finite value."""
        return _count_list("speed_rad_s", speed_rad_s, SPEED_COUNTS_PER_RAD_S, S16_MIN, S16_MAX)

    def joint_torque_counts_list(self, torque_Nm: Sequence[float]) -> list[int]:
        """:meth:`joint_torque_to_counts` of a list of n torques [N m]; :class:`InvalidField` on a non-finite value."""
        limit = TORQUE_COUNTS_AT_RATED
        scales = self._counts_per_joint_torque_list
        try:
            counts = [round(v * k) for v, k in zip(torque_Nm, scales, strict=True)]
        except (ValueError, OverflowError):
            raise InvalidField("torque_Nm", list(torque_Nm), "finite numbers") from None
        return [c if -limit <= c <= limit else (-limit if c < 0 else limit) for c in counts]

    @functools.cached_property
    def _counts_per_joint_torque_list(self) -> list[float]:
        return self._counts_per_joint_torque.tolist()  # type: ignore[no-any-return]

    def counts_to_joint_torque(self, counts: ArrayLike) -> np.ndarray:
        """Torque counts, (..., n), to joint torque [N m]: ``counts / 4096 x rated x gear`` (not clamped)."""
        return np.asarray(counts, dtype=float) * self.torque_per_count_Nm


# --- Helpers ----------------------------------------------------------------------------------------------------


def _integer(name: str, value: Any, low: int, high: int) -> int:
    """``value`` as a Python int in [low, high], else :class:`InvalidField` naming ``name``."""
    if type(value) is int and low <= value <= high:  # the common case, without the conversions below
        return value
    try:
        number = operator.index(value)
    except TypeError:
        raise InvalidField(name, value, f"an integer in {low}..{high}") from None
    if not low <= number <= high:
        raise InvalidField(name, number, f"an integer in {low}..{high}")
    return number


def _set_integer(obj: Any, name: str, low: int, high: int) -> None:
    object.__setattr__(obj, name, _integer(name, getattr(obj, name), low, high))


def _set_axes(obj: Any, cls: type) -> None:
    axes = obj.axes
    if type(axes) is tuple and 1 <= len(axes) <= MAX_AXES:
        for axis in axes:
            if type(axis) is not cls:
                break
        else:
            return  # the common case: a tuple of exactly this class
    if isinstance(axes, str | bytes) or not isinstance(axes, Sequence):
        raise InvalidField("axes", axes, f"a sequence of 1..{MAX_AXES} {cls.__name__}")
    axes = tuple(axes)
    if not 1 <= len(axes) <= MAX_AXES:
        raise InvalidField("axes", f"{len(axes)} blocks", f"1..{MAX_AXES} {cls.__name__} blocks (§2.3, §2.6)")
    for i, axis in enumerate(axes):
        if not isinstance(axis, cls):
            raise InvalidField(f"axes[{i}]", axis, f"an {cls.__name__}")
    object.__setattr__(obj, "axes", axes)


def _column_length(name: str, value: ArrayLike) -> int | None:
    """The number of axes a per-axis column gives (None for a scalar)."""
    if type(value) is int:
        return None
    if type(value) is list or type(value) is tuple:
        return len(value)
    array = np.asarray(value)
    if array.ndim == 0:
        return None
    if array.ndim > 1:
        raise InvalidField(name, array.tolist(), "a scalar or one integer per axis")
    return int(array.shape[0])


def _integer_column(name: str, value: ArrayLike, n: int) -> list[Any]:
    if type(value) is np.ndarray and value.shape == (n,):
        return value.tolist()  # type: ignore[no-any-return]
    if type(value) is int:
        return [value] * n
    if type(value) is list and len(value) == n:
        return value
    array = np.asarray(value)
    if array.ndim > 1 or (array.ndim == 1 and array.shape[0] != n):
        raise InvalidField(name, array.tolist(), f"a scalar or {n} integers")
    return np.broadcast_to(array, (n,)).tolist()


def _trusted(cls: type, **fields: Any) -> Any:
    """An instance of a frozen message dataclass from fields known to be valid (decoded from the wire), without
    the validation of ``__post_init__``: the decoders' hot path."""
    message: Any = object.__new__(cls)
    for name, value in fields.items():
        object.__setattr__(message, name, value)
    return message


def _check_kind(kind: Any, allowed: tuple[str, ...]) -> None:
    if kind not in allowed:
        raise InvalidField("kind", kind, f"one of {', '.join(allowed)}")


def _check_data_length(n: int) -> int:
    if n == 0:
        raise BadCount("data length", 0, "1..253 bytes (a short packet, §1.4)", reason="empty")
    if n > MAX_SHORT_DATA:
        raise BadCount("data length", n, "1..253 bytes (a short packet, §1.4)", reason="too_long")
    return n


def _check_count(count: int) -> int:
    if count == 0:
        raise BadCount(
            "COUNT", 0, "3..255 (0 marks a long packet, which the PA10 does not use, §1.2)", reason="long_packet"
        )
    if count < PAGE_SIZE - MAX_SHORT_DATA:
        raise BadCount("COUNT", count, "3..255 (N = 256 - COUNT must be 1..253, §1.4)", reason="bad_count")
    return count


def _head(data: bytes) -> tuple[int, str]:
    if len(data) < 2:
        raise WrongLength("data length", len(data), ">= 2 bytes (sequence byte and type letter, §2.1)")
    return data[0], chr(data[1])


def _check_length(data: bytes, kind: str, expected: int, section: str) -> None:
    if len(data) != expected:
        raise WrongLength(f"'{kind}' data length", len(data), f"{expected} bytes ({section})")


def _letter(byte: int) -> str | int:
    """A type byte for an error message: the character when printable ASCII, else the number."""
    return chr(byte) if 0x20 <= byte < 0x7F else byte


_ANGLE_COUNTS_PER_RAD = ANGLE_COUNTS_PER_REV / (2.0 * math.pi)


def _count_list(name: str, values: Sequence[float], scale: float, low: int, high: int) -> list[int]:
    """``clip(rint(v x scale), low, high)`` on Python numbers (``round`` ties to even, as ``numpy.rint``)."""
    try:
        counts = [round(v * scale) for v in values]
    except (ValueError, OverflowError):
        raise InvalidField(name, list(values), "finite numbers") from None
    return [c if low <= c <= high else (low if c < low else high) for c in counts]


def _to_counts(name: str, value: ArrayLike, scale: Any, low: int, high: int) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if not np.isfinite(array).all():
        raise InvalidField(name, array.tolist(), "finite numbers")
    return np.minimum(np.maximum(np.rint(array * scale), float(low)), float(high)).astype(np.int64)


def _positive_tuple(name: str, value: Any, length: int | None) -> tuple[float, ...]:
    """``value`` as a tuple of positive finite floats: ``length`` of them, or 1..MAX_AXES when None."""
    count = f"1..{MAX_AXES}" if length is None else f"{length}"
    try:
        numbers = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise SettingsError(name, value, f"{count} positive numbers") from None
    right_length = 1 <= len(numbers) <= MAX_AXES if length is None else len(numbers) == length
    if not right_length or not all(math.isfinite(v) and v > 0 for v in numbers):
        raise SettingsError(name, value, f"{count} positive finite numbers")
    return numbers


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array
