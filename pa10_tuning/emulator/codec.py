"""Codecs: how messages become bytes on one wire, so that the cabinet, a controller and a simulator need not know.

A :class:`Codec` turns a message into its data block and back (``encode``, ``decode_command``,
``decode_reply``), puts a :class:`~.protocol.Packet` into one frame of its wire and takes it out again
(``frame``, ``unframe``), and says what answers an input it cannot execute (``refusal``). Two exist:

* :data:`ARCNET_PA10` (:class:`ArcnetCodec`): the PA10 cabinet's ARCNET protocol, 7 axes, the byte forms
  compact (default), page and raw (docs/arcnet.md §1, §2); undecodable input is dropped, never answered;
* :class:`~.generic.GenericCodec` (n axes): the generic wire of docs/generic_cabinet.md; input that carries its
  magic but cannot be executed is answered with a refusal.

:func:`codec_for` picks one by transport name.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from . import protocol
from .errors import ProtocolError, SettingsError
from .generic import GenericCodec, Refusal
from .protocol import (
    FORMS,
    N_AXES,
    Command,
    Message,
    Packet,
    Reply,
    check_form,
    decode_compact,
    decode_form,
    encode_compact,
    encode_form,
)

#: Transport names accepted by :func:`codec_for`.
TRANSPORTS = ("arcnet-pa10", "generic")


@runtime_checkable
class Codec(Protocol):
    """One wire's byte layout.

    Attributes:
        name: The transport name (``"arcnet-pa10"``, ``"generic"``).
        n_axes: Axis blocks in every 'C' command and reply.
        forms: The byte forms of a frame this wire knows; ``default_form`` is used when None is given.
    """

    name: str
    n_axes: int
    forms: tuple[str, ...]
    default_form: str

    def encode(self, message: Message) -> bytes:
        """The data block ``[seq][letter][body]`` of a message."""
        ...

    def decode_command(self, data: bytes) -> Command:
        """The command in a data block (cabinet side)."""
        ...

    def decode_reply(self, data: bytes, reply_length: int = ...) -> Reply | Refusal:
        """The reply in a data block (controller side)."""
        ...

    def check_form(self, form: str | None) -> str:
        """The byte form ``form`` names (None: the default), else :class:`~.errors.SettingsError`."""
        ...

    def frame(self, packet: Packet, form: str | None = None) -> bytes:
        """The frame (UDP datagram, page image, ...) carrying ``packet``."""
        ...

    def unframe(self, frame: bytes, form: str | None = None) -> Packet:
        """The packet in a frame; :class:`~.errors.ProtocolError` when there is none (``RefusedFrame`` when the
        frame is to be answered with a refusal)."""
        ...

    def refusal(self, error: ProtocolError, packet: Packet) -> Packet | None:
        """The answer to ``packet``, which could not be executed because of ``error``; None: drop it."""
        ...

    def matches(self, request: Packet, reply: Packet) -> bool:
        """True when ``reply`` answers ``request`` (pairs replies with requests on a lossy link)."""
        ...


class ArcnetCodec:
    """The PA10's ARCNET protocol (docs/arcnet.md §1, §2): 7 axes, forms compact (default), page and raw.

    Stateless; use the instance :data:`ARCNET_PA10`.
    """

    name: str = "arcnet-pa10"
    n_axes: int = N_AXES
    forms: tuple[str, ...] = FORMS
    default_form: str = "compact"

    encode = staticmethod(protocol.encode)
    decode_command = staticmethod(protocol.decode_command)
    decode_reply = staticmethod(protocol.decode_reply)

    def __repr__(self) -> str:
        return "ARCNET_PA10"

    def check_form(self, form: str | None) -> str:
        """``form`` if it is one of compact, page, raw; ``"compact"`` for None."""
        return "compact" if form is None else check_form(form)

    def frame(self, packet: Packet, form: str | None = None) -> bytes:
        """:func:`~.protocol.encode_form` (compact by default)."""
        if form is None or form == "compact":
            return encode_compact(packet)
        return encode_form(packet, form)

    def unframe(self, frame: bytes, form: str | None = None) -> Packet:
        """:func:`~.protocol.decode_form` (compact by default)."""
        if form is None or form == "compact":
            return decode_compact(frame)
        return decode_form(frame, form)

    def refusal(self, error: ProtocolError, packet: Packet) -> None:
        """None: the PA10 cabinet drops what it cannot execute, and counts it (docs/arcnet.md §5.3)."""
        return None

    def matches(self, request: Packet, reply: Packet) -> bool:
        """The same sequence byte and type letter (docs/arcnet.md §2.10)."""
        return reply.data[:2] == request.data[:2]


#: The PA10 cabinet's ARCNET codec.
ARCNET_PA10 = ArcnetCodec()


def codec_for(transport: str, n_axes: int) -> ArcnetCodec | GenericCodec:
    """The codec of ``transport`` (``"arcnet-pa10"`` or ``"generic"``) for an arm of ``n_axes`` axes.

    An arm of fewer than 7 axes fits the ARCNET wire as the PA10-6CE does: in 7 slots, the last ones unused
    (docs/arcnet.md §2.12); the codec's ``n_axes`` stays 7.

    Raises:
        SettingsError: An unknown transport, or ``"arcnet-pa10"`` with more than 7 axes.
    """
    if transport == "arcnet-pa10":
        if isinstance(n_axes, bool) or not isinstance(n_axes, int) or not 1 <= n_axes <= N_AXES:
            raise SettingsError(
                "n_axes", n_axes, f"1..{N_AXES} for transport arcnet-pa10 (7 slots); 'generic' carries any count"
            )
        return ARCNET_PA10
    if transport == "generic":
        return GenericCodec(n_axes)
    raise SettingsError("transport", transport, f"one of {', '.join(TRANSPORTS)}")
