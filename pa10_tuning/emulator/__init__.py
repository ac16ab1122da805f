"""Emulator of the Mitsubishi PA10 servo-driver cabinet on its ARCNET link (docs/arcnet.md §5), and of the same
cabinet for an arm of any number of axes on a generic UDP wire (docs/generic_cabinet.md).

Self-contained: it imports only the standard library and numpy, and knows nothing about gain tuning, so a
runtime controller can use it alone.

* :mod:`.protocol`: packets, their byte forms (COM20020 page, Linux raw ``archdr``, compact), the S/C/E/T/A
  messages, status bits, alarm codes and the SI <-> counts :class:`Scaling`;
* :mod:`.generic`: the generic wire for n axes (:class:`GenericCodec`, refusals);
* :mod:`.codec`: the :class:`Codec` protocol both wires implement, :data:`ARCNET_PA10`, :func:`codec_for`;
* :mod:`.drives`: the n servo drives (velocity PI, torque mode, current lag, brakes, alarms);
* :mod:`.plant`: the :class:`Plant` protocol the cabinet drives, and :class:`InertiaPlant`;
* :mod:`.cabinet`: the cabinet's state machine, watchdog and replies;
* :mod:`.transport`: :class:`LockstepLink` (in-process, deterministic), :class:`UdpCabinetServer` and
  :class:`UdpLink` (real time over UDP);
* :mod:`.errors`: the exception tree.

A lockstep session::

    cabinet = Cabinet(InertiaPlant([7.0, 7.0, 1.0, 1.0, 0.1, 0.05, 0.006]))
    link = LockstepLink(cabinet)
    link.exchange(command_packet(SimpleCommand(0, "S")))
    for k in range(100):
        command = ControlCommand.from_arrays(k % 128, SERVO_ON, speed_counts=500)
        reply = decode_reply(link.exchange(command_packet(command)).data)
        link.advance(0.01)

The same for a 6-axis arm on the generic wire: ``Cabinet(plant, drive_settings=..., scaling=...,
codec=GenericCodec(6))``, whose messages go through ``link.codec.encode`` / ``decode_reply``.
"""

from .cabinet import (
    DEFAULT_WATCHDOG_S,
    PUBLIC_DRIVER_WATCHDOG_S,
    Cabinet,
    CabinetEvent,
    CabinetSettings,
    CabinetState,
    CabinetStats,
)
from .codec import ARCNET_PA10, TRANSPORTS, ArcnetCodec, Codec, codec_for
from .drives import DriveBank, DriveSettings
from .errors import (
    BadCount,
    EmulatorError,
    InvalidField,
    ProtocolError,
    RefusedFrame,
    SettingsError,
    TruncatedPage,
    UnknownType,
    WrongLength,
    WrongNode,
)
from .generic import GenericCodec, Refusal, RefusalCode
from .plant import InertiaPlant, Plant
from .protocol import (
    BRAKE,
    CABINET_NODE,
    CONTROLLER_NODE,
    MASTER_COMM_TIMEOUT,
    MAX_AXES,
    NEGATIVE_LIMIT,
    POSITIVE_LIMIT,
    POWER_OFF,
    SERVO_COMM_TIMEOUT,
    SERVO_ON,
    TORQUE_MODE,
    UNCONTROLLABLE,
    AxisCommand,
    AxisReply,
    ClearAlarm,
    ControlCommand,
    ControlReply,
    Packet,
    Scaling,
    SimpleCommand,
    SimpleReply,
    UnsupportedCommand,
    alarm_code,
    command_packet,
    decode_command,
    decode_compact,
    decode_page,
    decode_raw,
    decode_reply,
    encode,
    encode_compact,
    encode_page,
    encode_raw,
    reply_packet,
    with_alarm_code,
)
from .transport import Link, LockstepLink, UdpCabinetServer, UdpLink

__all__ = [
    "ARCNET_PA10",
    "BRAKE",
    "CABINET_NODE",
    "CONTROLLER_NODE",
    "DEFAULT_WATCHDOG_S",
    "MASTER_COMM_TIMEOUT",
    "MAX_AXES",
    "NEGATIVE_LIMIT",
    "POSITIVE_LIMIT",
    "POWER_OFF",
    "PUBLIC_DRIVER_WATCHDOG_S",
    "SERVO_COMM_TIMEOUT",
    "SERVO_ON",
    "TORQUE_MODE",
    "TRANSPORTS",
    "UNCONTROLLABLE",
    "ArcnetCodec",
    "AxisCommand",
    "AxisReply",
    "BadCount",
    "Cabinet",
    "CabinetEvent",
    "CabinetSettings",
    "CabinetState",
    "CabinetStats",
    "ClearAlarm",
    "Codec",
    "ControlCommand",
    "ControlReply",
    "DriveBank",
    "DriveSettings",
    "EmulatorError",
    "GenericCodec",
    "InertiaPlant",
    "InvalidField",
    "Link",
    "LockstepLink",
    "Packet",
    "Plant",
    "ProtocolError",
    "Refusal",
    "RefusalCode",
    "RefusedFrame",
    "Scaling",
    "SettingsError",
    "SimpleCommand",
    "SimpleReply",
    "TruncatedPage",
    "UdpCabinetServer",
    "UdpLink",
    "UnknownType",
    "UnsupportedCommand",
    "WrongLength",
    "WrongNode",
    "alarm_code",
    "codec_for",
    "command_packet",
    "decode_command",
    "decode_compact",
    "decode_page",
    "decode_raw",
    "decode_reply",
    "encode",
    "encode_compact",
    "encode_page",
    "encode_raw",
    "reply_packet",
    "with_alarm_code",
]
