"""The emulator's exception tree.

Every error names the offending field, the value it had and what would have been valid. Protocol errors
also carry a short machine name (``reason``) that the cabinet uses as the key of its rejection counters,
so that a rejected frame is counted under the same name the codec raised it with.

The tree is independent of the rest of ``pa10_tuning``: a runtime controller can import it alone.
"""

from __future__ import annotations

from typing import Any


class EmulatorError(Exception):
    """Base of every error the emulator raises on purpose."""


class ProtocolError(EmulatorError):
    """A byte image or a message does not follow the PA10 ARCNET protocol (docs/arcnet.md §1, §2).

    Attributes:
        reason: Short machine name of the failure (``"wrong_length"``, ``"long_packet"``, ...), used as a
            counter key by :class:`~pa10_tuning.emulator.cabinet.Cabinet`.
        field: Name of the offending field (``"page length"``, ``"type"``, ``"axes[2].status"``).
        value: The value it had.
        expected: What would have been valid, in words.
    """

    #: Reason used when the constructor is not given one.
    default_reason = "protocol_error"

    def __init__(self, field: str, value: Any, expected: str, *, reason: str | None = None) -> None:
        self.reason = reason if reason is not None else self.default_reason
        self.field = field
        self.value = value
        self.expected = expected
        super().__init__(f"{field} = {_short(value)}: expected {expected}")


class WrongLength(ProtocolError):
    """A frame or a data block has the wrong number of bytes (for its form or its type letter, §2.2)."""

    default_reason = "wrong_length"


class WrongNode(ProtocolError):
    """A packet is addressed to another node (the cabinet is 0xFE, §5.2)."""

    default_reason = "wrong_node"


class UnknownType(ProtocolError):
    """The data-type letter (data[1], §2.1) is not one the PA10 protocol defines (§2.2)."""

    default_reason = "unknown_type"


class TruncatedPage(ProtocolError):
    """A page image is shorter than 256 bytes, or a frame is shorter than its header (§1.1, §1.5)."""

    default_reason = "truncated"


class BadCount(ProtocolError):
    """The COUNT byte or the data length N is not a short packet's: 1 <= N <= 253 (§1.4).

    Reasons: ``"long_packet"`` (COUNT = 0, a long packet, which the PA10 does not use), ``"bad_count"``
    (COUNT 1 or 2, N = 255 or 254, impossible), ``"empty"`` (N = 0), ``"too_long"`` (N > 253).
    """

    default_reason = "bad_count"


class InvalidField(ProtocolError, ValueError):
    """A message field cannot be encoded: out of its wire range (u8, u16, s16, s32) or of the wrong kind."""

    default_reason = "invalid_field"


class RefusedFrame(ProtocolError):
    """A generic-wire datagram that carries the magic but whose header cannot be accepted (truncated, another
    format version, another axis count; docs/generic_cabinet.md §3): the cabinet answers it with a refusal.

    Attributes:
        reason: ``"truncated"``, ``"bad_version"`` or ``"wrong_axes"``.
        packet: What the header gave of the packet, for the refusal's address and echo: source and destination
            node (0xFF / 0xFE when the datagram ended before them) and the data bytes present of
            ``[seq][type letter]``.
    """

    default_reason = "refused"

    def __init__(self, field: str, value: Any, expected: str, *, reason: str, packet: Any) -> None:
        super().__init__(field, value, expected, reason=reason)
        self.packet = packet


class SettingsError(EmulatorError, ValueError):
    """A setting (of the cabinet, the drives, the scaling, a plant or a transport) is invalid.

    Attributes:
        field: Name of the setting.
        value: The value that was given.
        expected: What would have been valid, in words.
    """

    def __init__(self, field: str, value: Any, expected: str) -> None:
        self.field = field
        self.value = value
        self.expected = expected
        super().__init__(f"{field} = {_short(value)}: expected {expected}")


def _short(value: Any, limit: int = 120) -> str:
    """Render a value for an error message, shortened to one readable line."""
    text = " ".join(repr(value).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."
