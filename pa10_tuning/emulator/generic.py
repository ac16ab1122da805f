"""The generic cabinet wire: the PA10's messages for an arm of any number of axes, one UDP datagram each.

The byte layout is documented in docs/generic_cabinet.md (cited here as §N of that file); everything else is
shared with the PA10 cabinet: the message classes, the count scaling (docs/arcnet.md §2.5, §2.8), the drives
and the cabinet's state machine. Only the datagram differs from the ARCNET one:

* an 8-byte header ``["PT"][version][source][destination][n_axes][seq][type letter]`` (§2), big-endian;
* 'C' bodies of n axis blocks instead of seven (§2.2, §2.3);
* an explicit **refusal** (type letter 'X', §3) to every datagram that carries the magic but cannot be
  executed, where the PA10 cabinet drops silently; datagrams without the magic are dropped (and counted).

:class:`GenericCodec` is the codec (:class:`~.codec.Codec`) of this wire for one axis count.
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass

from .errors import InvalidField, ProtocolError, RefusedFrame, SettingsError, UnknownType, WrongLength
from .protocol import (
    BRAKE_RELEASE,
    CABINET_NODE,
    CLEAR_ALARM,
    CONTROL,
    CONTROLLER_NODE,
    END,
    MAX_AXES,
    START,
    U8_MAX,
    AxisCommand,
    AxisReply,
    ClearAlarm,
    Command,
    ControlCommand,
    ControlReply,
    Packet,
    Reply,
    SimpleCommand,
    SimpleReply,
    _set_integer,
    _trusted,
)

#: The two bytes every generic datagram starts with (§2).
MAGIC = b"PT"
#: The format version this module reads and writes (§2).
VERSION = 1
#: Size of the datagram header: magic, version, source, destination, n_axes, seq, type letter [bytes] (§2).
HEADER_SIZE = 8
#: The type letter of a refusal (cabinet to controller only, §3).
REFUSAL = "X"
#: The byte form of this wire (one datagram per packet); the only one.
DATAGRAM = "datagram"
#: Command letters of the generic wire (§2.1); the PA10's unpublished M, W, P, R are not part of it.
GENERIC_COMMAND_KINDS = (START, CONTROL, END, BRAKE_RELEASE, CLEAR_ALARM)

_HEAD = struct.Struct(">BB")
_U16 = struct.Struct(">H")
_REFUSAL_BODY = struct.Struct(">BB")
_SIMPLE_LENGTH = 2
_CLEAR_ALARM_LENGTH = 4
_REFUSAL_LENGTH = 4


class RefusalCode(enum.IntEnum):
    """Why the cabinet refused a datagram (§3): the u8 code of a refusal."""

    TRUNCATED = 1
    """The datagram ends inside the 8-byte header."""
    BAD_VERSION = 2
    """The header's format version is not this cabinet's."""
    WRONG_AXES = 3
    """The header's n_axes is not the cabinet's (the refusal's header carries the cabinet's)."""
    WRONG_NODE = 4
    """The destination node is not the cabinet (0xFE), broadcast included."""
    UNKNOWN_TYPE = 5
    """The type letter is not S, C, E, T or A."""
    WRONG_LENGTH = 6
    """The datagram's length is not the one its type letter and n_axes fix."""
    INVALID_FIELD = 7
    """A field holds a value the cabinet cannot take (any other refusal)."""


#: Refusal code of each :attr:`ProtocolError.reason` (anything else: INVALID_FIELD).
_CODE_OF_REASON = {
    "truncated": RefusalCode.TRUNCATED,
    "bad_version": RefusalCode.BAD_VERSION,
    "wrong_axes": RefusalCode.WRONG_AXES,
    "wrong_node": RefusalCode.WRONG_NODE,
    "broadcast": RefusalCode.WRONG_NODE,
    "unknown_type": RefusalCode.UNKNOWN_TYPE,
    "wrong_length": RefusalCode.WRONG_LENGTH,
}


def refusal_code(reason: str) -> RefusalCode:
    """The refusal code (§3) for a :attr:`~.errors.ProtocolError.reason`."""
    return _CODE_OF_REASON.get(reason, RefusalCode.INVALID_FIELD)


@dataclass(frozen=True)
class Refusal:
    """The cabinet's refusal of a datagram it could not execute (§3): ``[seq]['X'][code][letter]``.

    Attributes:
        seq: The refused datagram's sequence byte (0 when the datagram ended before it).
        code: Why (:class:`RefusalCode`, 1..255; codes above 7 are reserved).
        letter: The refused datagram's type byte (0 when the datagram ended before it).
    """

    seq: int
    code: int
    letter: int = 0

    def __post_init__(self) -> None:
        _set_integer(self, "seq", 0, U8_MAX)
        _set_integer(self, "code", 1, U8_MAX)
        _set_integer(self, "letter", 0, U8_MAX)

    @property
    def reason(self) -> str:
        """The code's name in words (``"wrong_axes"``), or ``"code 9"`` for a reserved code."""
        try:
            return RefusalCode(self.code).name.lower()
        except ValueError:
            return f"code {self.code}"


class GenericCodec:
    """The generic wire for ``n_axes`` axes (docs/generic_cabinet.md): one datagram per packet.

    Args:
        n_axes: Number of axes n (1..32) of every 'C' command and reply.

    Raises:
        SettingsError: ``n_axes`` is not an integer in 1..32.
    """

    name: str = "generic"
    forms: tuple[str, ...] = (DATAGRAM,)
    default_form: str = DATAGRAM

    def __init__(self, n_axes: int) -> None:
        if isinstance(n_axes, bool) or not isinstance(n_axes, int) or not 1 <= n_axes <= MAX_AXES:
            raise SettingsError("n_axes", n_axes, f"an integer in 1..{MAX_AXES}")
        self.n_axes = n_axes
        self._prefix = MAGIC + bytes((VERSION,))
        self._command_body = struct.Struct(">" + "Hhh" * n_axes + "H")
        self._reply_body = struct.Struct(">" + "Hihh" * n_axes + "H")
        #: Data lengths (seq and letter included) of a 'C' command and a 'C' reply (§2.2, §2.3).
        self.command_length = 2 + self._command_body.size
        self.reply_length = 2 + self._reply_body.size
        self._command_slices = [slice(3 * i, 3 * i + 3) for i in range(n_axes)]
        self._reply_slices = [slice(4 * i, 4 * i + 4) for i in range(n_axes)]

    def __repr__(self) -> str:
        return f"GenericCodec(n_axes={self.n_axes})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, GenericCodec) and other.n_axes == self.n_axes

    def __hash__(self) -> int:
        return hash(("generic", self.n_axes))

    # --- Messages (data blocks ``[seq][letter][body]``, §2.1) --------------------------------------------------

    def encode(self, message: Command | Reply | Refusal) -> bytes:
        """The data block of a message (§2.2, §2.3, §3).

        Raises:
            InvalidField: Not a message of this wire, a 'C' message with other than n axis blocks, or a field
                that does not fit the wire.
        """
        try:
            return self._encode(message)
        except struct.error as exc:
            raise InvalidField("message", message, f"fields within their wire ranges ({exc})") from exc

    def _encode(self, message: Command | Reply | Refusal) -> bytes:
        if isinstance(message, ControlCommand | ControlReply) and len(message.axes) != self.n_axes:
            raise InvalidField("axes", f"{len(message.axes)} blocks", f"{self.n_axes} (this generic codec's n_axes)")
        if isinstance(message, ControlCommand):
            fields = [v for a in message.axes for v in (a.status, a.torque_counts, a.speed_counts)]
            return _HEAD.pack(message.seq, ord(CONTROL)) + self._command_body.pack(*fields, message.general)
        if isinstance(message, ControlReply):
            fields = [v for a in message.axes for v in (a.status, a.angle_counts, a.speed_counts, a.torque_counts)]
            return _HEAD.pack(message.seq, ord(CONTROL)) + self._reply_body.pack(*fields, message.master_status)
        if isinstance(message, SimpleCommand | SimpleReply):
            return _HEAD.pack(message.seq, ord(message.kind))
        if isinstance(message, ClearAlarm):
            return _HEAD.pack(message.seq, ord(CLEAR_ALARM)) + _U16.pack(message.axis)
        if isinstance(message, Refusal):
            return _HEAD.pack(message.seq, ord(REFUSAL)) + _REFUSAL_BODY.pack(message.code, message.letter)
        raise InvalidField(
            "message", type(message).__name__, "a message of the generic wire (ControlCommand, SimpleReply, ...)"
        )

    def decode_command(self, data: bytes) -> Command:
        """The command in a data block (cabinet side, §2.2).

        Raises:
            WrongLength: Fewer than 2 bytes, or the wrong length for the letter ('C' 4 + 6n, 'A' 4, S/E/T 2).
            UnknownType: The letter is not S, C, E, T or A.
        """
        data = bytes(data)
        seq, kind = _head(data)
        if kind == CONTROL:
            _check_length(data, kind, self.command_length)
            values = self._command_body.unpack_from(data, 2)
            make = tuple.__new__  # the struct's field widths are the wire ranges: no range check needed
            axes = tuple([make(AxisCommand, values[s]) for s in self._command_slices])
            return _trusted(ControlCommand, seq=seq, axes=axes, general=values[-1])  # type: ignore[no-any-return]
        if kind in (START, END, BRAKE_RELEASE):
            _check_length(data, kind, _SIMPLE_LENGTH)
            return SimpleCommand(seq, kind)
        if kind == CLEAR_ALARM:
            _check_length(data, kind, _CLEAR_ALARM_LENGTH)
            return ClearAlarm(seq, _U16.unpack_from(data, 2)[0])
        raise UnknownType("type", _letter(data[1]), f"a command letter, one of {', '.join(GENERIC_COMMAND_KINDS)}")

    def decode_reply(self, data: bytes, reply_length: int | None = None) -> Reply | Refusal:
        """The reply in a data block (controller side, §2.3, §3); ``reply_length`` is ignored (the ARCNET wire's
        74/82/84 choice, §2.6 of docs/arcnet.md, does not exist here).

        Raises:
            WrongLength: Fewer than 2 bytes, or the wrong length for the letter ('C' 4 + 10n, 'X' 4, others 2).
            UnknownType: The letter is not C, S, E, T, A or X.
        """
        data = bytes(data)
        seq, kind = _head(data)
        if kind == CONTROL:
            _check_length(data, kind, self.reply_length)
            values = self._reply_body.unpack_from(data, 2)
            make = tuple.__new__
            axes = tuple([make(AxisReply, values[s]) for s in self._reply_slices])
            return _trusted(ControlReply, seq=seq, axes=axes, master_status=values[-1], length=74)  # type: ignore[no-any-return]
        if kind in (START, END, BRAKE_RELEASE, CLEAR_ALARM):
            _check_length(data, kind, _SIMPLE_LENGTH)
            return SimpleReply(seq, kind)
        if kind == REFUSAL:
            _check_length(data, kind, _REFUSAL_LENGTH)
            code, letter = _REFUSAL_BODY.unpack_from(data, 2)
            if code == 0:
                raise InvalidField("refusal code", 0, "1..255 (§3)")
            return Refusal(seq, code, letter)
        raise UnknownType("type", _letter(data[1]), "a reply letter, one of C, S, E, T, A, X")

    # --- Datagrams (§2) ----------------------------------------------------------------------------------------

    def check_form(self, form: str | None) -> str:
        """``"datagram"`` for None or ``"datagram"``, else :class:`SettingsError`."""
        if form is None or form == DATAGRAM:
            return DATAGRAM
        raise SettingsError("form", form, f"'{DATAGRAM}' (the generic wire's only form) or None")

    def frame(self, packet: Packet, form: str | None = None) -> bytes:
        """The datagram of a packet: the header, then the data block from its sequence byte on (§2).

        Raises:
            WrongLength: The data block has fewer than 2 bytes (no sequence byte and letter).
            SettingsError: ``form`` is not None or ``"datagram"``.
        """
        if form is not None:
            self.check_form(form)
        data = packet.data
        if len(data) < 2:
            raise WrongLength("data length", len(data), ">= 2 bytes (sequence byte and type letter, §2)")
        return self._prefix + bytes((packet.sid, packet.did, self.n_axes)) + data

    def unframe(self, frame: bytes, form: str | None = None) -> Packet:
        """The packet in a datagram (§2); its data block starts at the sequence byte.

        Raises:
            ProtocolError: No magic (reason ``"no_magic"``): not a datagram of this wire, to be dropped.
            RefusedFrame: The magic, but a truncated header, another version or another n_axes: to be refused.
            SettingsError: ``form`` is not None or ``"datagram"``.
        """
        if form is not None:
            self.check_form(form)
        frame = bytes(frame)
        if frame[:2] != MAGIC:
            raise ProtocolError("magic", frame[:2], f"{MAGIC!r} (a generic-wire datagram, §2)", reason="no_magic")
        size = len(frame)
        if size < HEADER_SIZE:
            sid = frame[3] if size > 3 else CONTROLLER_NODE
            did = frame[4] if size > 4 else CABINET_NODE
            raise RefusedFrame(
                "datagram length", size, f">= {HEADER_SIZE} bytes (the header, §2)", reason="truncated",
                packet=Packet(sid, did, frame[6:]),
            )  # fmt: skip
        packet = Packet(frame[3], frame[4], frame[6:])
        if frame[2] != VERSION:
            raise RefusedFrame("version", frame[2], f"{VERSION} (§2)", reason="bad_version", packet=packet)
        if frame[5] != self.n_axes:
            raise RefusedFrame(
                "n_axes", frame[5], f"{self.n_axes} (this cabinet's axes)", reason="wrong_axes", packet=packet
            )
        return packet

    def refusal(self, error: ProtocolError, packet: Packet) -> Packet:
        """The refusal (§3) of ``packet``, which could not be executed because of ``error``, to its source."""
        data = packet.data
        message = Refusal(data[0] if data else 0, refusal_code(error.reason), data[1] if len(data) > 1 else 0)
        return Packet(CABINET_NODE, packet.sid, self.encode(message))

    def matches(self, request: Packet, reply: Packet) -> bool:
        """True when ``reply`` answers ``request``: the same sequence byte, and its letter or a refusal."""
        answer, asked = reply.data[:2], request.data[:2]
        return answer == asked or (answer[:1] == asked[:1] and answer[1:2] == b"X")


def _head(data: bytes) -> tuple[int, str]:
    if len(data) < 2:
        raise WrongLength("data length", len(data), ">= 2 bytes (sequence byte and type letter, §2)")
    return data[0], chr(data[1])


def _check_length(data: bytes, kind: str, expected: int) -> None:
    if len(data) != expected:
        raise WrongLength(f"'{kind}' data length", len(data), f"{expected} bytes (docs/generic_cabinet.md §2)")


def _letter(byte: int) -> str | int:
    return chr(byte) if 0x20 <= byte < 0x7F else byte


__all__ = [
    "DATAGRAM",
    "GENERIC_COMMAND_KINDS",
    "HEADER_SIZE",
    "MAGIC",
    "REFUSAL",
    "VERSION",
    "GenericCodec",
    "Refusal",
    "RefusalCode",
    "refusal_code",
]
