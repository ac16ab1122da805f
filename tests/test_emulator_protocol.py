"""The PA10 ARCNET codec: hand-written byte vectors, round trips, scaling, malformed input.

The byte vectors are written out from the byte maps of docs/arcnet.md §1.1 (page), §1.5 (raw), §2.3 ('C'
command) and §2.6 ('C' reply), independently of the encoder.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pa10_tuning.emulator import errors
from pa10_tuning.emulator.protocol import (
    BRAKE,
    CABINET_NODE,
    CONTROLLER_NODE,
    SERVO_ON,
    TORQUE_MODE,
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
    with_alarm_code,
)

FIXED = settings(derandomize=True, database=None, max_examples=200, deadline=None)

# --- Hand-written vectors -----------------------------------------------------------------------------------

#: A 'C' command with distinct per-axis values (status, torque, speed), general word 0x0008, seq 0x2A.
COMMAND_AXES = (
    (0x0006, 100, -1),
    (0x0002, 0, 5000),
    (0x0007, -4096, 0),
    (0x0003, 4096, -5000),
    (0x0005, 1, 32767),
    (0x0001, -32768, 258),
    (0x0004, 0x1234, -0x1234),
)
COMMAND = ControlCommand(0x2A, tuple(AxisCommand(*axis) for axis in COMMAND_AXES), general=0x0008)
#: Its data block, big-endian, 7 x {u16 status, s16 torque, s16 speed} then the general word (§2.3).
COMMAND_DATA = bytes.fromhex(
    "2A 430006 0064 FFFF0002 0000 13880007 F000 00000003 1000 EC780005 0001 7FFF0001 8000 01020004 1234 EDCC0008"
)

#: A 'C' reply (status, angle, speed, torque), master word 0x4050, seq 0x11.
REPLY_AXES = (
    (0x8000, 819200, -2, 4096),
    (0xCFF0, -1, 0, 0),
    (0x0001, 0x7FFFFFFF, 32767, -4096),
    (0x0002, -0x80000000, -32768, 1),
    (0x0000, 204800, 5000, -1),
    (0x0050, 0x01020304, 0x0506, 0x0708),
    (0x00F0, -204800, -5000, 0x0100),
)
REPLY = ControlReply(0x11, tuple(AxisReply(*axis) for axis in REPLY_AXES), master_status=0x4050)
#: Its 74-byte data block: 7 x {u16 status, s32 angle, s16 speed, s16 torque} then the master word (§2.6).
REPLY_DATA = bytes.fromhex(
    "11 43"
    "8000 000C8000 FFFE 1000"
    "CFF0 FFFFFFFF 0000 0000"
    "0001 7FFFFFFF 7FFF F000"
    "0002 80000000 8000 0001"
    "0000 00032000 1388 FFFF"
    "0050 01020304 0506 0708"
    "00F0 FFFCE000 EC78 0100"
    "4050"
)


def test_start_page_image() -> None:
    # §1.3: 'S' has N = 2, so COUNT = 254 and the data fill 254..255.
    page = encode_page(command_packet(SimpleCommand(0x05, "S")))
    assert page == bytes([0xFF, 0xFE, 254]) + bytes(251) + bytes([0x05, 0x53])
    assert len(page) == 256
    assert decode_page(page) == Packet(0xFF, 0xFE, b"\x05S")


def test_end_and_brake_release_data_blocks() -> None:
    assert encode(SimpleCommand(0x7F, "E")) == b"\x7fE"
    assert encode(SimpleCommand(0x00, "T")) == b"\x00T"
    assert encode(SimpleReply(0x72, "A")) == b"\x72A"


def test_control_command_bytes() -> None:
    data = encode(COMMAND)
    assert len(data) == 46
    assert data == COMMAND_DATA
    assert decode_command(COMMAND_DATA) == COMMAND


def test_control_command_page_image() -> None:
    # §1.3 worked example: N = 46, COUNT = 210 (0xD2), data at 210..255 (axis bases 212, 218, ..., 248).
    page = encode_page(command_packet(COMMAND))
    assert page[:3] == bytes([0xFF, 0xFE, 0xD2])
    assert page[3:210] == bytes(207)
    assert page[210:] == COMMAND_DATA
    assert page[210] == 0x2A and page[211] == ord("C")
    assert page[212:214] == b"\x00\x06"  # axis 1 status
    assert page[248:254] == bytes.fromhex("0004 1234 EDCC")  # axis 7
    assert page[254:256] == b"\x00\x08"  # general word


def test_control_command_from_arrays_matches_blocks() -> None:
    statuses, torques, speeds = (np.array(column) for column in zip(*COMMAND_AXES, strict=True))
    built = ControlCommand.from_arrays(0x2A, statuses, torques, speeds, general=8)
    assert built == COMMAND
    np.testing.assert_array_equal(built.statuses, statuses)
    np.testing.assert_array_equal(built.torque_counts, torques)
    np.testing.assert_array_equal(built.speed_counts, speeds)
    uniform = ControlCommand.from_arrays(1, SERVO_ON, speed_counts=500)
    assert all(axis == AxisCommand(SERVO_ON, 0, 500) for axis in uniform.axes)


def test_control_reply_bytes() -> None:
    assert len(REPLY_DATA) == 74
    assert encode(REPLY) == REPLY_DATA
    assert decode_reply(REPLY_DATA) == REPLY
    page = encode_page(Packet(CABINET_NODE, CONTROLLER_NODE, REPLY_DATA))
    assert page[:3] == bytes([0xFE, 0xFF, 182])  # §2.6: COUNT = 256 - 74
    assert page[182:] == REPLY_DATA


@pytest.mark.parametrize("length", [82, 84])
def test_long_reply_has_zero_tail(length: int) -> None:
    reply = ControlReply(REPLY.seq, REPLY.axes, REPLY.master_status, length=length)
    data = encode(reply)
    assert data == REPLY_DATA + bytes(length - 74)
    assert decode_reply(data, reply_length=length) == reply
    with pytest.raises(errors.WrongLength, match=rf"'C' data length = {length}: expected 74 bytes"):
        decode_reply(data)


def test_clear_alarm_axis_3_in_every_form() -> None:
    packet = command_packet(ClearAlarm(0x07, 3))
    assert packet.data == bytes.fromhex("07 41 0003")
    page = encode_page(packet)
    assert page[:3] == bytes([0xFF, 0xFE, 252]) and page[3:252] == bytes(249)
    assert page[252:] == bytes.fromhex("07 41 00 03")
    assert encode_compact(packet) == bytes.fromhex("FF FE 07 41 00 03")
    assert encode_raw(packet) == bytes.fromhex("FF FE FC 00 07 41 00 03")
    # The orca driver writes 0xB7 into offset[1] (§1.5); it is outside the short packet's data.
    assert encode_raw(packet, offset1=0xB7) == bytes.fromhex("FF FE FC B7 07 41 00 03")
    assert decode_raw(bytes.fromhex("FF FE FC B7 07 41 00 03")) == packet
    assert decode_command(packet.data) == ClearAlarm(0x07, 3)


def test_raw_and_compact_forms_of_a_control_command() -> None:
    packet = command_packet(COMMAND)
    assert encode_raw(packet) == bytes([0xFF, 0xFE, 0xD2, 0x00]) + COMMAND_DATA
    assert encode_compact(packet) == bytes([0xFF, 0xFE]) + COMMAND_DATA
    assert decode_raw(encode_raw(packet)) == packet
    assert decode_compact(encode_compact(packet)) == packet


def test_unsupported_letters_decode_with_their_payload() -> None:
    assert decode_command(b"\x03M\x01\x02") == UnsupportedCommand(3, "M", b"\x01\x02")
    assert encode(UnsupportedCommand(3, "W")) == b"\x03W"
    assert decode_reply(b"\x03R") == SimpleReply(3, "R")


def test_alarm_code_field() -> None:
    # §2.7: the alarm values are an 8-bit code in bits 4..11: 0x0FF0 -> 0xFF, 0x0050 -> 0x05.
    assert alarm_code(0x0FF0) == 0xFF
    assert alarm_code(0xCFF3) == 0xFF
    assert alarm_code(0x4050) == 0x05
    assert with_alarm_code(0x8001, 0xFF) == 0x8FF1
    assert with_alarm_code(0xCFF3, 0) == 0xC003
    with pytest.raises(errors.InvalidField, match=r"code = 256: expected an integer in 0..255"):
        with_alarm_code(0, 256)


# --- Round trips ---------------------------------------------------------------------------------------------

seqs = st.integers(0, 255)
u16 = st.integers(0, 0xFFFF)
s16 = st.integers(-0x8000, 0x7FFF)
s32 = st.integers(-0x80000000, 0x7FFFFFFF)
axis_commands = st.builds(AxisCommand, u16, s16, s16)
axis_replies = st.builds(AxisReply, u16, s32, s16, s16)
control_commands = st.builds(ControlCommand, seqs, st.tuples(*[axis_commands] * 7), u16)
control_replies = st.builds(ControlReply, seqs, st.tuples(*[axis_replies] * 7), u16, st.sampled_from([74, 82, 84]))
commands = st.one_of(
    control_commands,
    st.builds(SimpleCommand, seqs, st.sampled_from("SET")),
    st.builds(ClearAlarm, seqs, u16),
    st.builds(UnsupportedCommand, seqs, st.sampled_from("MWPR"), st.binary(max_size=251)),
)
replies = st.one_of(control_replies, st.builds(SimpleReply, seqs, st.sampled_from("SETAMWPR")))
packets = st.builds(Packet, st.integers(0, 255), st.integers(0, 255), st.binary(min_size=1, max_size=253))


@FIXED
@given(commands)
def test_commands_round_trip(command: object) -> None:
    assert decode_command(encode(command)) == command  # type: ignore[arg-type]


@FIXED
@given(replies)
def test_replies_round_trip(reply: ControlReply | SimpleReply) -> None:
    length = reply.length if isinstance(reply, ControlReply) else 74
    assert decode_reply(encode(reply), reply_length=length) == reply


@FIXED
@given(packets, st.integers(0, 255))
def test_byte_forms_round_trip(packet: Packet, offset1: int) -> None:
    page = encode_page(packet)
    assert len(page) == 256 and page[2] == 256 - len(packet.data) and page[-len(packet.data) :] == packet.data
    assert decode_page(page) == packet
    assert decode_raw(encode_raw(packet, offset1)) == packet
    assert decode_compact(encode_compact(packet)) == packet


@FIXED
@given(commands, st.sampled_from(["page", "raw", "compact"]))
def test_messages_round_trip_through_every_form(command: object, form: str) -> None:
    packet = command_packet(command)  # type: ignore[arg-type]
    encoder, decoder = {
        "page": (encode_page, decode_page),
        "raw": (encode_raw, decode_raw),
        "compact": (encode_compact, decode_compact),
    }[form]
    assert decode_command(decoder(encoder(packet)).data) == command


# --- Scaling -------------------------------------------------------------------------------------------------

SCALING = Scaling()
ANGLE_COUNT_RAD = 2 * math.pi / 819200
angles = st.lists(st.floats(-4.8, 4.8), min_size=7, max_size=7).map(np.array)


def test_scaling_reference_values() -> None:
    # §2.8: 819200 counts per revolution, 1 count = 7.6699e-6 rad; §2.5: 5000 counts per rad/s.
    assert SCALING.angle_to_counts(math.pi).item() == 409600
    assert SCALING.angle_to_counts(-math.pi / 2).item() == -204800
    assert SCALING.counts_to_angle(1).item() == pytest.approx(7.6699e-6, rel=1e-4)
    np.testing.assert_array_equal(SCALING.speed_to_counts([0.3, -1.0, 7.0, -7.0]), [1500, -5000, 32767, -32768])
    # §2.5: joint torque per count with gear 50: 0.0566 N m (axes 1-2, 4.64 N m rated), 0.0244, 0.00354.
    np.testing.assert_allclose(SCALING.effort_limit_Nm, [232, 232, 100, 100, 14.5, 14.5, 14.5], rtol=1e-15)
    np.testing.assert_allclose(SCALING.torque_per_count_Nm[[0, 2, 4]], [0.056640625, 0.0244140625, 0.0035400390625])
    torques = [232, -232, 50, -100, 7.25, 1e3, -1e3]
    np.testing.assert_array_equal(
        SCALING.joint_torque_to_counts(torques), [4096, -4096, 2048, -4096, 2048, 4096, -4096]
    )


@FIXED
@given(angles)
def test_angles_round_trip_within_one_count(angle: np.ndarray) -> None:
    back = SCALING.counts_to_angle(SCALING.angle_to_counts(angle))
    assert np.all(np.abs(back - angle) <= ANGLE_COUNT_RAD)


@FIXED
@given(st.lists(st.integers(-0x80000000, 0x7FFFFFFF), min_size=7, max_size=7))
def test_angle_counts_round_trip_exactly(counts: list[int]) -> None:
    np.testing.assert_array_equal(SCALING.angle_to_counts(SCALING.counts_to_angle(counts)), counts)


@FIXED
@given(st.lists(st.floats(-6.5, 6.5), min_size=7, max_size=7).map(np.array))
def test_speeds_round_trip_within_half_a_count(speed: np.ndarray) -> None:
    back = SCALING.counts_to_speed(SCALING.speed_to_counts(speed))
    assert np.all(np.abs(back - speed) <= 0.5 / 5000 + 1e-15)


@FIXED
@given(st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7).map(np.array))
def test_torques_round_trip_within_half_a_count(fraction: np.ndarray) -> None:
    torque = fraction * SCALING.effort_limit_Nm
    back = SCALING.counts_to_joint_torque(SCALING.joint_torque_to_counts(torque))
    assert np.all(np.abs(back - torque) <= 0.5 * SCALING.torque_per_count_Nm * (1 + 1e-12))


def test_torque_counts_saturate_and_round_to_nearest() -> None:
    per_count = SCALING.torque_per_count_Nm
    np.testing.assert_array_equal(SCALING.joint_torque_to_counts(2.4 * per_count), np.full(7, 2))
    np.testing.assert_array_equal(SCALING.joint_torque_to_counts(-2.6 * per_count), np.full(7, -3))
    np.testing.assert_array_equal(SCALING.joint_torque_to_counts(1.5 * SCALING.effort_limit_Nm), np.full(7, 4096))


def test_scaling_settings_are_validated() -> None:
    with pytest.raises(errors.SettingsError, match=r"gear_ratio = \(50.0, 0.0\): expected 7 positive finite"):
        Scaling(gear_ratio=(50.0, 0.0))
    with pytest.raises(errors.InvalidField, match=r"angle_rad = \[nan\]: expected finite numbers"):
        SCALING.angle_to_counts([math.nan])


# --- Malformed input -----------------------------------------------------------------------------------------


def _page(count: int, fill: int = 0x41) -> bytes:
    page = bytearray(256)
    page[0], page[1], page[2] = 0xFF, 0xFE, count
    page[max(count, 3) :] = bytes([fill]) * (256 - max(count, 3))
    return bytes(page)


@pytest.mark.parametrize(
    ("call", "error", "reason", "message"),
    [
        (lambda: decode_page(bytes(255)), errors.TruncatedPage, "truncated", "page length = 255: expected 256 bytes"),
        (lambda: decode_page(bytes(257)), errors.WrongLength, "wrong_length", "page length = 257: expected 256"),
        (lambda: decode_page(_page(0)), errors.BadCount, "long_packet", "COUNT = 0: expected 3..255 (0 marks a long"),
        (lambda: decode_page(_page(2)), errors.BadCount, "bad_count", "COUNT = 2: expected 3..255 (N = 256 - COUNT"),
        (lambda: decode_raw(b"\xff\xfe\xfe"), errors.TruncatedPage, "truncated", "raw frame length = 3: expected >="),
        (lambda: decode_raw(b"\xff\xfe\x00\x00"), errors.BadCount, "long_packet", "COUNT = 0"),
        (lambda: decode_raw(b"\xff\xfe\xfc\x00\x01S"), errors.WrongLength, "wrong_length", "raw data length = 2:"),
        (lambda: decode_compact(b"\xff"), errors.TruncatedPage, "truncated", "compact frame length = 1: expected"),
        (lambda: decode_compact(b"\xff\xfe"), errors.BadCount, "empty", "data length = 0: expected 1..253 bytes"),
        (lambda: decode_compact(bytes(256)), errors.BadCount, "too_long", "data length = 254: expected 1..253"),
        (lambda: encode_page(Packet(0xFF, 0xFE, b"")), errors.BadCount, "empty", "data length = 0"),
        (lambda: encode_page(Packet(0xFF, 0xFE, bytes(254))), errors.BadCount, "too_long", "data length = 254"),
        (lambda: encode_raw(Packet(0xFF, 0xFE, bytes(300))), errors.BadCount, "too_long", "data length = 300"),
        (lambda: encode_compact(Packet(0xFF, 0xFE, b"")), errors.BadCount, "empty", "data length = 0"),
        (lambda: decode_command(b""), errors.WrongLength, "wrong_length", "data length = 0: expected >= 2 bytes"),
        (lambda: decode_command(b"\x01"), errors.WrongLength, "wrong_length", "data length = 1: expected >= 2"),
        (lambda: decode_command(COMMAND_DATA[:-1]), errors.WrongLength, "wrong_length", "'C' data length = 45:"),
        (lambda: decode_command(b"\x00S\x00"), errors.WrongLength, "wrong_length", "'S' data length = 3: expected 2"),
        (lambda: decode_command(b"\x00A\x00"), errors.WrongLength, "wrong_length", "'A' data length = 3: expected 4"),
        (lambda: decode_command(b"\x00Z"), errors.UnknownType, "unknown_type", "type = 'Z': expected a command"),
        (lambda: decode_command(b"\x00\x00"), errors.UnknownType, "unknown_type", "type = 0: expected a command"),
        (lambda: decode_reply(b"\x00C"), errors.WrongLength, "wrong_length", "'C' data length = 2: expected 74"),
        (lambda: decode_reply(b"\x00Sxx"), errors.WrongLength, "wrong_length", "'S' data length = 4: expected 2"),
        (lambda: decode_reply(b"\x00z"), errors.UnknownType, "unknown_type", "type = 'z': expected a reply letter"),
    ],
)
def test_malformed_input_raises_typed_errors(call, error: type, reason: str, message: str) -> None:
    with pytest.raises(error) as caught:
        call()
    assert isinstance(caught.value, errors.ProtocolError)
    assert caught.value.reason == reason
    assert str(caught.value).startswith(message)


def test_protocol_error_carries_field_and_value() -> None:
    with pytest.raises(errors.WrongLength) as caught:
        decode_command(b"\x09C\x00")
    assert (caught.value.field, caught.value.value, caught.value.expected) == ("'C' data length", 3, "46 bytes (§2.3)")
    assert str(caught.value) == "'C' data length = 3: expected 46 bytes (§2.3)"


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: AxisCommand(0x10000), "status = 65536: expected an integer in 0..65535"),
        (lambda: AxisCommand(0, 32768), "torque_counts = 32768: expected an integer in -32768..32767"),
        (lambda: AxisCommand(0, 0, -32769), "speed_counts = -32769: expected an integer in -32768..32767"),
        (lambda: AxisCommand(1.5), "status = 1.5: expected an integer in 0..65535"),
        (lambda: AxisReply(0, 2**31), "angle_counts = 2147483648: expected an integer in -2147483648..2147483647"),
        (lambda: SimpleCommand(256, "S"), "seq = 256: expected an integer in 0..255"),
        (lambda: SimpleCommand(0, "C"), "kind = 'C': expected one of S, E, T"),
        (lambda: ClearAlarm(0, -1), "axis = -1: expected an integer in 0..65535"),
        (lambda: ControlCommand(0, (AxisCommand(0),) * 33), "axes = '33 blocks': expected 1..32 AxisCommand blocks"),
        (lambda: encode(ControlCommand(0, (AxisCommand(0),) * 6)), "axes = '6 blocks': expected 7 (the PA10 ARCNET"),
        (lambda: ControlCommand(0, (AxisReply(0, 0),) * 7), "axes[0] = AxisReply("),
        (
            lambda: ControlCommand.from_arrays(0, [BRAKE] * 6, n_axes=7),
            "statuses = [1, 1, 1, 1, 1, 1]: expected a scalar or 7",
        ),
        (
            lambda: ControlCommand.from_arrays(0, [BRAKE] * 6, [0] * 7),
            "torque_counts = [0, 0, 0, 0, 0, 0, 0]: expected a scalar or 6",
        ),
        (lambda: ControlCommand.from_arrays(0, 0.5), "status = 0.5: expected an integer"),
        (lambda: Packet(0x100, 0xFE, b""), "sid = 256: expected an integer in 0..255"),
        (lambda: encode("S"), "message = 'str': expected a PA10 message"),  # type: ignore[arg-type]
    ],
)
def test_fields_are_validated_on_construction_and_encode(build, message: str) -> None:
    with pytest.raises(errors.InvalidField) as caught:
        build()
    assert str(caught.value).startswith(message)
    assert caught.value.reason == "invalid_field"


def test_encode_rechecks_fields_altered_after_construction() -> None:
    axis = tuple.__new__(AxisCommand, (0x10000, 0, 0))  # bypasses the named tuple's validation
    with pytest.raises(errors.InvalidField, match=r"message = ControlCommand\(.*expected fields within their wire"):
        encode(ControlCommand(0, (axis,) * 7))


def test_reply_length_is_a_setting() -> None:
    with pytest.raises(errors.SettingsError, match=r"reply_length = 76: expected 74, 82 or 84 data bytes"):
        ControlReply(0, REPLY.axes, 0, length=76)
    with pytest.raises(errors.SettingsError, match=r"reply_length = 58"):
        decode_reply(REPLY_DATA, reply_length=58)


def test_status_bit_values() -> None:
    # §2.4, B's comments: 0x0005 brake on / servo off / torque; 0x0006 brake off / servo on / torque.
    assert BRAKE | TORQUE_MODE == 0x0005
    assert SERVO_ON | TORQUE_MODE == 0x0006


@FIXED
@given(st.lists(st.floats(min_value=-1e7, max_value=1e7, allow_nan=False), min_size=7, max_size=7))
def test_count_lists_equal_the_vectorised_conversions(values):
    # The per-frame hot paths convert lists of Python floats; they must give the array conversions' counts,
    # ties to even and saturation included.
    scaling = Scaling()
    assert scaling.angle_counts_list(values) == scaling.angle_to_counts(values).tolist()
    assert scaling.speed_counts_list(values) == scaling.speed_to_counts(values).tolist()
    assert scaling.joint_torque_counts_list(values) == scaling.joint_torque_to_counts(values).tolist()


def test_count_lists_round_ties_to_even_and_refuse_non_finite_values():
    scaling = Scaling()
    ties = [0.5 / 5000, 2.5 / 5000, -0.5 / 5000, 3.5 / 5000]  # exactly 0.5, 2.5, -0.5, 3.5 counts in binary
    assert [v * 5000 for v in ties] == [0.5, 2.5, -0.5, 3.5]
    assert scaling.speed_counts_list(ties) == [0, 2, 0, 4] == scaling.speed_to_counts(ties).tolist()
    for bad in (math.nan, math.inf):
        with pytest.raises(errors.InvalidField, match=r"speed_rad_s = \[.*\]: expected finite numbers"):
            scaling.speed_counts_list([0.0, bad])
        with pytest.raises(errors.InvalidField, match="torque_Nm"):
            scaling.joint_torque_counts_list([bad] * 7)
