"""The cabinet for any number of axes on the generic wire (docs/generic_cabinet.md), and the ARCNET codec's limits.

Expected values: byte layouts from docs/generic_cabinet.md §2-§3; speeds and torques from the count scales of
docs/arcnet.md §2.5, §2.8 (5000 counts per rad/s, 4096 counts = rated motor torque x gear ratio); the torque-mode
speed from the closed form q̇ = τ t / J of a free inertia.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pa10_tuning.emulator import (
    ARCNET_PA10,
    BRAKE,
    CABINET_NODE,
    CONTROLLER_NODE,
    SERVO_COMM_TIMEOUT,
    SERVO_ON,
    TORQUE_MODE,
    UNCONTROLLABLE,
    AxisCommand,
    AxisReply,
    Cabinet,
    CabinetSettings,
    CabinetState,
    ClearAlarm,
    ControlCommand,
    ControlReply,
    DriveBank,
    DriveSettings,
    GenericCodec,
    InertiaPlant,
    LockstepLink,
    Packet,
    Refusal,
    RefusalCode,
    Scaling,
    SimpleCommand,
    SimpleReply,
    UdpCabinetServer,
    UdpLink,
    alarm_code,
    codec_for,
    encode,
    errors,
)
from pa10_tuning.emulator.generic import HEADER_SIZE, MAGIC, VERSION

#: A 6-axis arm (UR5-like sizes): inertias [kg m²], rated motor torques [N m], drive gains.
INERTIA_6 = (7.0, 7.0, 1.0, 0.1, 0.05, 0.006)
RATED_6 = (4.64, 4.64, 2.0, 0.29, 0.29, 0.29)
KP_6 = (240.0, 240.0, 60.0, 3.0, 3.0, 2.0)
DRIVES_6 = DriveSettings(velocity_kp_Nm_s_per_rad=KP_6, velocity_ki_Nm_per_rad=tuple(20 * k for k in KP_6))
SCALING_6 = Scaling(rated_motor_torque_Nm=RATED_6)
CODEC_6 = GenericCodec(6)

U16 = st.integers(0, 0xFFFF)
S16 = st.integers(-0x8000, 0x7FFF)
S32 = st.integers(-0x80000000, 0x7FFFFFFF)
SEQ = st.integers(0, 0xFF)


def cabinet_6(settings: CabinetSettings | None = None, drive_settings: DriveSettings = DRIVES_6) -> Cabinet:
    return Cabinet(InertiaPlant(INERTIA_6), settings, drive_settings, SCALING_6, codec=CODEC_6)


def packet(message, codec=CODEC_6) -> Packet:
    return Packet(CONTROLLER_NODE, CABINET_NODE, codec.encode(message))


def exchange(link, message):
    reply = link.exchange(packet(message, link.codec))
    return None if reply is None else link.codec.decode_reply(reply.data)


# --- Round trips -------------------------------------------------------------------------------------------------


@st.composite
def commands(draw, n: int) -> ControlCommand:
    axes = tuple(AxisCommand(draw(U16), draw(S16), draw(S16)) for _ in range(n))
    return ControlCommand(draw(SEQ), axes, draw(U16))


@st.composite
def replies(draw, n: int) -> ControlReply:
    axes = tuple(AxisReply(draw(U16), draw(S32), draw(S16), draw(S16)) for _ in range(n))
    return ControlReply(draw(SEQ), axes, draw(U16))


@pytest.mark.parametrize("n", [1, 6, 7, 12])
@settings(derandomize=True, database=None, max_examples=60, deadline=None)
@given(data=st.data())
def test_control_messages_round_trip_through_datagrams(n: int, data) -> None:
    codec = GenericCodec(n)
    command, reply = data.draw(commands(n)), data.draw(replies(n))
    datagram = codec.frame(packet(command, codec))
    assert datagram[:HEADER_SIZE] == MAGIC + bytes((VERSION, 0xFF, 0xFE, n, command.seq, ord("C")))
    assert len(datagram) == HEADER_SIZE + 6 * n + 2  # docs/generic_cabinet.md §2.2
    assert codec.decode_command(codec.unframe(datagram).data) == command
    back = codec.frame(Packet(CABINET_NODE, CONTROLLER_NODE, codec.encode(reply)))
    assert len(back) == HEADER_SIZE + 10 * n + 2  # §2.3
    assert codec.decode_reply(codec.unframe(back).data) == reply


@settings(derandomize=True, database=None, max_examples=100, deadline=None)
@given(seq=SEQ, axis=U16, code=st.integers(1, 255), letter=st.integers(0, 255), kind=st.sampled_from("SETA"))
def test_simple_messages_and_refusals_round_trip(seq: int, axis: int, code: int, letter: int, kind: str) -> None:
    for n in (1, 6, 12):
        codec = GenericCodec(n)
        command = ClearAlarm(seq, axis) if kind == "A" else SimpleCommand(seq, kind)
        assert codec.decode_command(codec.unframe(codec.frame(packet(command, codec))).data) == command
        for message in (SimpleReply(seq, kind), Refusal(seq, code, letter)):
            datagram = codec.frame(Packet(CABINET_NODE, CONTROLLER_NODE, codec.encode(message)))
            assert codec.decode_reply(codec.unframe(datagram).data) == message


def test_a_refusal_names_its_reason() -> None:
    assert Refusal(3, RefusalCode.WRONG_AXES, ord("C")).reason == "wrong_axes"
    assert Refusal(3, 200).reason == "code 200"
    assert CODEC_6.encode(Refusal(9, RefusalCode.UNKNOWN_TYPE, ord("Q"))) == b"\x09X\x05Q"  # §3


# --- The ARCNET codec stays the PA10's ---------------------------------------------------------------------------


def test_the_arcnet_codec_refuses_other_axis_counts_in_one_line() -> None:
    for n in (1, 6, 8):
        command = ControlCommand.from_arrays(0, SERVO_ON, n_axes=n)
        for encoder in (encode, ARCNET_PA10.encode):
            with pytest.raises(errors.InvalidField) as caught:
                encoder(command)
            text = str(caught.value)
            assert text.startswith(f"axes = '{n} blocks': expected 7 (the PA10 ARCNET layout")
            assert "\n" not in text and caught.value.field == "axes"
    assert len(ARCNET_PA10.encode(ControlCommand.from_arrays(0, SERVO_ON))) == 46  # docs/arcnet.md §2.3


def test_codec_for_picks_the_wire() -> None:
    assert codec_for("arcnet-pa10", 7) is ARCNET_PA10
    assert codec_for("arcnet-pa10", 6) is ARCNET_PA10  # a 6-joint arm in the 7 slots, as the PA10-6CE
    assert codec_for("generic", 6) == GenericCodec(6) and codec_for("generic", 6).n_axes == 6
    with pytest.raises(errors.SettingsError, match=r"n_axes = 8: expected 1..7 for transport arcnet-pa10"):
        codec_for("arcnet-pa10", 8)
    with pytest.raises(errors.SettingsError, match=r"transport = 'tcp': expected one of arcnet-pa10, generic"):
        codec_for("tcp", 6)
    with pytest.raises(errors.SettingsError, match=r"n_axes = 33: expected an integer in 1..32"):
        GenericCodec(33)


def test_cabinet_checks_every_axis_count() -> None:
    with pytest.raises(errors.SettingsError, match=r"plant.n_axes = 6: expected 7 axes \(the arcnet-pa10 codec's\)"):
        Cabinet(InertiaPlant(INERTIA_6), drive_settings=DRIVES_6, scaling=SCALING_6)
    with pytest.raises(errors.SettingsError, match=r"drive_settings = None: expected DriveSettings for 6 axes"):
        Cabinet(InertiaPlant(INERTIA_6), scaling=SCALING_6, codec=CODEC_6)
    with pytest.raises(errors.SettingsError, match=r"scaling.n_axes = 7: expected 6 axes"):
        Cabinet(InertiaPlant(INERTIA_6), drive_settings=DRIVES_6, scaling=Scaling(), codec=CODEC_6)
    with pytest.raises(errors.SettingsError, match=r"joint_upper_rad = \(1.0, 1.0\): expected None or 6 finite"):
        cabinet_6(CabinetSettings(joint_upper_rad=(1.0, 1.0)))
    with pytest.raises(errors.SettingsError, match=r"velocity_ki_Nm_per_rad = .*: expected 6 non-negative finite"):
        DriveSettings(velocity_kp_Nm_s_per_rad=KP_6)
    with pytest.raises(errors.SettingsError, match=r"speed_limit_rad_s = \(1.0,\): expected None or 6 positive"):
        DriveSettings(velocity_kp_Nm_s_per_rad=KP_6, velocity_ki_Nm_per_rad=KP_6, speed_limit_rad_s=(1.0,))
    with pytest.raises(errors.SettingsError, match=r"gear_ratio = \(50.0,\): expected 6 positive finite"):
        Scaling(rated_motor_torque_Nm=RATED_6, gear_ratio=(50.0,))
    assert Scaling(rated_motor_torque_Nm=RATED_6).gear_ratio == (50.0,) * 6 and SCALING_6.n_axes == 6
    assert Scaling().gear_ratio == (50.0,) * 7 and DriveSettings().n_axes == 7


def test_the_speed_limit_clips_the_velocity_target() -> None:
    limit = (0.5, 1.0, 2.0, 0.1, 0.2, 6.0)
    drives = DriveBank(DriveSettings(DRIVES_6.velocity_period_s, KP_6, KP_6, speed_limit_rad_s=limit), SCALING_6)
    assert drives.n_axes == 6
    drives.set_command(np.full(6, SERVO_ON), np.zeros(6, np.int64), np.array([5000, -10000, 5000, 0, -500, 30000]))
    # targets counts / 5000 [rad/s], clipped to ±limit
    np.testing.assert_array_equal(drives.tick_inputs[:6], [0.5, -1.0, 1.0, 0.0, -0.1, 6.0])


# --- A lockstep session of a 6-axis cabinet ----------------------------------------------------------------------


def test_lockstep_session_velocity_torque_watchdog_and_alarm_clearing() -> None:
    cabinet = cabinet_6()
    link = LockstepLink(cabinet)
    assert link.form == "datagram" and cabinet.n_axes == 6
    assert exchange(link, SimpleCommand(1, "S")) == SimpleReply(1, "S")
    assert cabinet.state is CabinetState.CONTROL
    for k in range(100):  # velocity mode, 500 counts = 0.1 rad/s, 1 s at 10 ms
        reply = exchange(link, ControlCommand.from_arrays(k % 128, SERVO_ON, speed_counts=500, n_axes=6))
        link.advance(0.01)
    assert isinstance(reply, ControlReply) and len(reply.axes) == 6
    np.testing.assert_allclose(reply.speed_counts, 500, atol=2)
    assert not np.any(reply.statuses & 0x8000)  # servo on

    # torque mode: 410 counts = 410 / 4096 x rated x 50 [N m]; a free inertia gains τ t / J
    start = exchange(link, ControlCommand.from_arrays(0, SERVO_ON | TORQUE_MODE, torque_counts=410, n_axes=6))
    for _ in range(10):
        link.advance(0.01)
        reply = exchange(link, ControlCommand.from_arrays(1, SERVO_ON | TORQUE_MODE, torque_counts=410, n_axes=6))
    np.testing.assert_array_equal(reply.torque_counts, 410)
    torque_Nm = 410 / 4096 * RATED_6[0] * 50
    gained = (reply.speed_counts[0] - start.speed_counts[0]) / 5000
    assert gained == pytest.approx(torque_Nm * 0.1 / INERTIA_6[0], rel=0.01)

    link.advance(0.1)  # silence > watchdog_s (30 ms): the watchdog trips
    assert cabinet.state is CabinetState.ALARM and cabinet.stats.watchdog_trips == 1
    reply = exchange(link, ControlCommand.from_arrays(2, SERVO_ON, n_axes=6))
    assert [alarm_code(s) for s in reply.statuses] == [SERVO_COMM_TIMEOUT] * 6
    assert reply.master_status & UNCONTROLLABLE and np.all(cabinet.drives.brakes_engaged)
    assert exchange(link, SimpleCommand(3, "S")) == SimpleReply(3, "S")
    assert cabinet.state is CabinetState.ALARM  # 'S' in ALARM: answered, ignored
    assert exchange(link, ClearAlarm(4, 7)) == SimpleReply(4, "A")  # no axis 7 on this arm
    assert cabinet.stats.ignored["axis_out_of_range"] == 1
    for axis in range(1, 7):
        assert cabinet.state is CabinetState.ALARM
        assert exchange(link, ClearAlarm(4 + axis, axis)) == SimpleReply(4 + axis, "A")
    assert cabinet.state is CabinetState.STOP
    assert exchange(link, SimpleCommand(20, "S")) == SimpleReply(20, "S")
    assert cabinet.state is CabinetState.CONTROL
    assert exchange(link, SimpleCommand(21, "E")) == SimpleReply(21, "E")
    assert cabinet.state is CabinetState.STOP and np.all(cabinet.drives.brakes_engaged)


def test_velocity_mode_stops_at_the_speed_limit() -> None:
    drive_settings = DriveSettings(
        velocity_kp_Nm_s_per_rad=KP_6,
        velocity_ki_Nm_per_rad=DRIVES_6.velocity_ki_Nm_per_rad,
        speed_limit_rad_s=(0.2,) * 6,
    )
    cabinet = cabinet_6(drive_settings=drive_settings)
    link = LockstepLink(cabinet)
    exchange(link, SimpleCommand(0, "S"))
    for k in range(100):
        reply = exchange(link, ControlCommand.from_arrays(k, SERVO_ON, speed_counts=5000, n_axes=6))  # 1 rad/s
        link.advance(0.01)
    np.testing.assert_allclose(reply.speed_counts, 1000, atol=2)  # 0.2 rad/s


# --- Refusals and drops ------------------------------------------------------------------------------------------


def _datagram(body: bytes, version: int = VERSION, n: int = 6, did: int = CABINET_NODE) -> bytes:
    return MAGIC + bytes((version, CONTROLLER_NODE, did, n)) + body


@pytest.mark.parametrize(
    ("datagram", "code", "seq", "letter", "reason"),
    [
        (_datagram(b"\x07S", version=2), RefusalCode.BAD_VERSION, 7, ord("S"), "bad_version"),
        (_datagram(b"\x07S", n=7), RefusalCode.WRONG_AXES, 7, ord("S"), "wrong_axes"),
        (_datagram(b"\x07Q"), RefusalCode.UNKNOWN_TYPE, 7, ord("Q"), "unknown_type"),
        (_datagram(b"\x07M"), RefusalCode.UNKNOWN_TYPE, 7, ord("M"), "unknown_type"),
        (_datagram(b"\x07S\x00"), RefusalCode.WRONG_LENGTH, 7, ord("S"), "wrong_length"),
        (_datagram(b"\x07C" + bytes(37)), RefusalCode.WRONG_LENGTH, 7, ord("C"), "wrong_length"),
        (_datagram(b"\x07A\x00"), RefusalCode.WRONG_LENGTH, 7, ord("A"), "wrong_length"),
        (_datagram(b"\x07S", did=0x00), RefusalCode.WRONG_NODE, 7, ord("S"), "broadcast"),
        (_datagram(b"\x07S", did=0x10), RefusalCode.WRONG_NODE, 7, ord("S"), "wrong_node"),
        (_datagram(b"\x07"), RefusalCode.TRUNCATED, 7, 0, "truncated"),
        (MAGIC + b"\x01", RefusalCode.TRUNCATED, 0, 0, "truncated"),
        (_datagram(b""), RefusalCode.TRUNCATED, 0, 0, "truncated"),
    ],
)
def test_datagrams_with_the_magic_that_cannot_run_are_refused(datagram, code, seq, letter, reason) -> None:
    cabinet = cabinet_6()
    answer = cabinet.handle_frame(datagram)
    assert answer is not None and answer[: HEADER_SIZE - 2] == MAGIC + bytes((VERSION, 0xFE, 0xFF, 6))
    assert CODEC_6.decode_reply(CODEC_6.unframe(answer).data) == Refusal(seq, code, letter)
    stats = cabinet.stats
    assert stats.refused == {reason: 1} and stats.replies_sent == 0 and stats.rejected_total == 0
    assert cabinet.state is CabinetState.STOP


@pytest.mark.parametrize("datagram", [b"", b"P", b"PA\x01\xff\xfe\x06\x00S", b"\xff\xfe\x00S", bytes(80)])
def test_datagrams_without_the_magic_are_dropped_and_counted(datagram: bytes) -> None:
    cabinet = cabinet_6()
    assert cabinet.handle_frame(datagram) is None
    assert cabinet.stats.rejected == {"no_magic": 1} and cabinet.stats.refused_total == 0


def test_a_packet_refused_by_the_cabinet_is_a_link_error_for_the_controller_side() -> None:
    link = LockstepLink(cabinet_6())
    reply = link.exchange(Packet(CONTROLLER_NODE, CABINET_NODE, b"\x05C\x00"))
    assert CODEC_6.matches(Packet(CONTROLLER_NODE, CABINET_NODE, b"\x05C\x00"), reply)
    assert CODEC_6.decode_reply(reply.data) == Refusal(5, RefusalCode.WRONG_LENGTH, ord("C"))


# --- Fuzz ----------------------------------------------------------------------------------------------------------

FUZZ_DATAGRAMS = 100_000


def _valid_frames(rng: np.random.Generator, count: int) -> list[bytes]:
    frames = []
    letters = rng.integers(0, 5, count)
    seqs = rng.integers(0, 256, count)
    for letter, seq in zip(letters.tolist(), seqs.tolist(), strict=True):
        if letter == 0:
            message = ControlCommand.from_arrays(
                seq, rng.integers(0, 8, 6), rng.integers(-5000, 5000, 6), rng.integers(-5000, 5000, 6)
            )
        elif letter == 4:
            message = ClearAlarm(seq, int(rng.integers(0, 8)))
        else:
            message = SimpleCommand(seq, "SET"[letter - 1])
        frames.append(CODEC_6.frame(packet(message)))
    return frames


def test_fuzzed_datagrams_never_raise_and_are_all_answered_refused_or_dropped() -> None:
    rng = np.random.default_rng(20260518)
    cabinet = cabinet_6()
    templates = _valid_frames(rng, 2000)
    kinds = rng.integers(0, 6, FUZZ_DATAGRAMS)  # 0 random bytes, 1 random with magic, 2 flips, 3 cut, 4 extend, 5 as is
    noise = rng.integers(0, 256, 64 * FUZZ_DATAGRAMS // 8, dtype=np.uint8).tobytes()
    picks = rng.integers(0, len(templates), FUZZ_DATAGRAMS).tolist()
    lengths = rng.integers(0, 64, FUZZ_DATAGRAMS).tolist()
    offsets = rng.integers(0, len(noise) - 64, FUZZ_DATAGRAMS).tolist()
    bits = rng.integers(0, 1 << 16, (FUZZ_DATAGRAMS, 3)).tolist()
    answered = refused = dropped = 0
    started = time.perf_counter()
    for i, kind in enumerate(kinds.tolist()):
        template, size, offset = templates[picks[i]], lengths[i], offsets[i]
        if kind == 0:
            datagram = noise[offset : offset + size]
        elif kind == 1:
            datagram = MAGIC + noise[offset : offset + size]
        elif kind == 2:
            flipped = bytearray(template)
            for b in bits[i][: 1 + size % 3]:
                flipped[(b >> 3) % len(flipped)] ^= 1 << (b & 7)
            datagram = bytes(flipped)
        elif kind == 3:
            datagram = template[: size % len(template)]
        elif kind == 4:
            datagram = template + noise[offset : offset + 1 + size]
        else:
            datagram = template
        answer = cabinet.handle_frame(datagram)
        if answer is None:
            dropped += 1
            assert datagram[:2] != MAGIC
            continue
        assert datagram[:2] == MAGIC
        reply = CODEC_6.decode_reply(CODEC_6.unframe(answer).data)
        if isinstance(reply, Refusal):
            refused += 1
            assert kind != 5, f"a valid datagram was refused: {datagram!r} -> {reply}"
        else:
            answered += 1
            assert isinstance(reply, ControlReply | SimpleReply) and reply.seq == datagram[6]
        if i % 100 == 0:
            cabinet.advance(0.001)
    elapsed = time.perf_counter() - started
    stats = cabinet.stats
    assert answered + refused + dropped == FUZZ_DATAGRAMS == stats.frames_received
    assert (stats.replies_sent, stats.refused_total, stats.rejected_total) == (answered, refused, dropped)
    assert set(stats.rejected) == {"no_magic"}
    assert min(answered, refused, dropped) > 5_000  # every outcome exercised
    print(f"fuzz: {FUZZ_DATAGRAMS} datagrams in {elapsed:.1f} s: {answered} answered, {refused} refused,"
          f" {dropped} dropped; refusals {dict(stats.refused)}")  # fmt: skip


# --- UDP ---------------------------------------------------------------------------------------------------------


def test_udp_session_of_a_6_axis_cabinet_on_loopback() -> None:
    cabinet = cabinet_6(CabinetSettings(watchdog_s=2.0))  # a loaded test machine must not trip it
    with UdpCabinetServer(cabinet) as server, UdpLink(server.address, timeout_s=1.0, codec=CODEC_6) as link:
        assert exchange(link, SimpleCommand(1, "S")) == SimpleReply(1, "S")
        for k in range(20):
            reply = exchange(link, ControlCommand.from_arrays(2 + k, SERVO_ON, speed_counts=250, n_axes=6))
            assert isinstance(reply, ControlReply) and reply.seq == 2 + k and len(reply.axes) == 6
            time.sleep(0.005)
        braked = exchange(link, ControlCommand(40, (AxisCommand(BRAKE),) * 6))
        assert isinstance(braked, ControlReply) and braked.seq == 40
        answer = link.exchange(Packet(CONTROLLER_NODE, CABINET_NODE, b"\x29Q"))  # an unknown letter
        assert CODEC_6.decode_reply(answer.data) == Refusal(0x29, RefusalCode.UNKNOWN_TYPE, ord("Q"))
        assert exchange(link, SimpleCommand(42, "E")) == SimpleReply(42, "E")
        stats = server.stats_snapshot()
    assert stats.commands["C"] == 21 and stats.refused == {"unknown_type": 1}
    assert cabinet.state is CabinetState.STOP and link.stale_replies == 0
