"""The cabinet: state machine, watchdog, alarms, replies, drives and rejection of malformed input.

Expected values come from docs/arcnet.md §2.7 (status bits, alarm codes), §2.11 (watchdog), §5.7/§5.8 (mode
bits and states) and, for the drives, from closed forms: counts x (rated x gear / 4096) in torque mode and
``1 - exp(-k dt / T_c)`` for the current-lag step response.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pa10_tuning.emulator import errors
from pa10_tuning.emulator.cabinet import (
    DEFAULT_WATCHDOG_S,
    PUBLIC_DRIVER_WATCHDOG_S,
    Cabinet,
    CabinetSettings,
    CabinetState,
)
from pa10_tuning.emulator.drives import DriveBank, DriveSettings
from pa10_tuning.emulator.plant import InertiaPlant, Plant
from pa10_tuning.emulator.protocol import (
    BRAKE,
    MASTER_COMM_TIMEOUT,
    NEGATIVE_LIMIT,
    POSITIVE_LIMIT,
    POWER_OFF,
    SERVO_COMM_TIMEOUT,
    SERVO_ON,
    TORQUE_MODE,
    UNCONTROLLABLE,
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
    decode_reply,
    encode_compact,
    encode_page,
)

#: Joint inertias spanning the PA10's range, about 0.0058 to 7 kg m^2 [kg m^2].
INERTIA = (7.0, 7.0, 1.0, 1.0, 0.1, 0.05, 0.0058)
PERIOD_S = 0.01
TICK_S = 0.0004
SCALING = Scaling()
FIXED = settings(derandomize=True, database=None, max_examples=300, deadline=None)


def make_cabinet(**settings_kwargs: object) -> Cabinet:
    drive = settings_kwargs.pop("drive_settings", None)
    plant = settings_kwargs.pop("plant", None) or InertiaPlant(INERTIA)
    return Cabinet(plant, CabinetSettings(**settings_kwargs), drive)  # type: ignore[arg-type]


def send(cabinet: Cabinet, command: object, reply_length: int = 74) -> ControlReply | SimpleReply | None:
    reply = cabinet.handle(command_packet(command))  # type: ignore[arg-type]
    if reply is None:
        return None
    assert (reply.sid, reply.did) == (0xFE, 0xFF)
    return decode_reply(reply.data, reply_length)


def control(seq: int, status: int, torque: object = 0, speed: object = 0) -> ControlCommand:
    return ControlCommand.from_arrays(seq, status, torque, speed)


def run_control(cabinet: Cabinet, seconds: float, command: ControlCommand, period_s: float = PERIOD_S) -> ControlReply:
    reply = None
    for k in range(round(seconds / period_s)):
        reply = send(cabinet, ControlCommand(k % 128, command.axes, command.general))
        cabinet.advance(period_s)
    assert isinstance(reply, ControlReply)
    return reply


# --- State machine -------------------------------------------------------------------------------------------


def test_power_on_state_is_stop_with_brakes_on() -> None:
    cabinet = make_cabinet()
    assert cabinet.state is CabinetState.STOP
    assert cabinet.drives.brakes_engaged.all() and not cabinet.drives.servo_on.any()
    assert isinstance(cabinet.plant, Plant)


def test_start_control_end() -> None:
    cabinet = make_cabinet()
    assert send(cabinet, SimpleCommand(0x10, "S")) == SimpleReply(0x10, "S")
    assert cabinet.state is CabinetState.CONTROL
    for seq in range(0x11, 0x16):
        reply = send(cabinet, control(seq, SERVO_ON))
        assert isinstance(reply, ControlReply) and reply.seq == seq and reply.length == 74
        cabinet.advance(PERIOD_S)
    assert not cabinet.drives.brakes_engaged.any() and cabinet.drives.servo_on.all()
    assert send(cabinet, SimpleCommand(0x16, "E")) == SimpleReply(0x16, "E")
    assert cabinet.state is CabinetState.STOP
    assert cabinet.drives.brakes_engaged.all() and not cabinet.drives.servo_on.any()
    stats = cabinet.stats
    assert (stats.frames_received, stats.replies_sent, stats.state_changes) == (7, 7, 2)
    assert dict(stats.commands) == {"S": 1, "C": 5, "E": 1}


def test_brake_release_mode() -> None:
    cabinet = make_cabinet(plant=InertiaPlant(INERTIA, load_torque_Nm=1.0))
    assert send(cabinet, SimpleCommand(1, "T")) == SimpleReply(1, "T")
    assert cabinet.state is CabinetState.BRAKE_RELEASE
    assert not cabinet.drives.brakes_engaged.any() and not cabinet.drives.servo_on.any()
    cabinet.advance(0.1)
    assert np.all(cabinet.plant.velocities() > 0)  # brakes released, no servo: the load moves the arm
    assert send(cabinet, SimpleCommand(2, "S")) == SimpleReply(2, "S")  # answered, ignored
    assert cabinet.state is CabinetState.BRAKE_RELEASE
    assert send(cabinet, SimpleCommand(3, "E")) == SimpleReply(3, "E")
    assert cabinet.state is CabinetState.STOP and cabinet.drives.brakes_engaged.all()
    assert cabinet.stats.ignored["S_in_brake_release"] == 1


def test_stop_accepts_e_and_a_as_no_ops_and_answers_c_without_effect() -> None:
    cabinet = make_cabinet()
    assert send(cabinet, SimpleCommand(1, "E")) == SimpleReply(1, "E")
    assert send(cabinet, ClearAlarm(2, 3)) == SimpleReply(2, "A")
    reply = send(cabinet, control(3, SERVO_ON | TORQUE_MODE, torque=4096))
    assert isinstance(reply, ControlReply) and reply.seq == 3
    assert np.all(reply.statuses == POWER_OFF)
    cabinet.advance(0.05)
    assert cabinet.state is CabinetState.STOP and cabinet.stats.state_changes == 0
    np.testing.assert_array_equal(cabinet.plant.positions(), np.zeros(7))
    assert cabinet.stats.ignored["C_in_stop"] == 1


def test_unsupported_letters_are_echoed_and_logged() -> None:
    cabinet = make_cabinet()
    for seq, kind in enumerate("MWPR"):
        assert send(cabinet, UnsupportedCommand(seq, kind, b"\x01")) == SimpleReply(seq, kind)
    assert cabinet.stats.ignored["unsupported_M"] == 1
    assert any("unsupported 'R'" in event.text for event in cabinet.events)


def test_reply_goes_back_to_the_sender() -> None:
    cabinet = make_cabinet()
    reply = cabinet.handle(Packet(0x12, 0xFE, b"\x05S"))
    assert reply == Packet(0xFE, 0x12, b"\x05S")


# --- Watchdog and alarms -------------------------------------------------------------------------------------


def test_default_watchdog_lets_a_10_ms_period_run() -> None:
    assert DEFAULT_WATCHDOG_S == 0.030
    cabinet = make_cabinet()
    send(cabinet, SimpleCommand(0, "S"))
    reply = run_control(cabinet, 1.0, control(0, SERVO_ON))
    assert cabinet.state is CabinetState.CONTROL
    assert cabinet.stats.watchdog_trips == 0
    assert cabinet.tick == 2500 and cabinet.time_s == pytest.approx(1.0, abs=1e-12)
    assert not np.any(reply.statuses & UNCONTROLLABLE)
    # The last 'C' came at t = 0.99 s; the trip is the first tick with more than 75 ticks (30 ms) of silence.
    cabinet.advance(0.05)
    assert cabinet.stats.watchdog_trip_times_s == pytest.approx((0.99 + 76 * TICK_S,), abs=1e-12)


def test_public_driver_watchdog_trips_at_a_10_ms_period() -> None:
    assert PUBLIC_DRIVER_WATCHDOG_S == 0.006
    cabinet = make_cabinet(watchdog_s=PUBLIC_DRIVER_WATCHDOG_S)
    send(cabinet, SimpleCommand(0, "S"))
    send(cabinet, control(1, SERVO_ON, speed=500))
    cabinet.advance(PERIOD_S)
    assert cabinet.state is CabinetState.ALARM
    stats = cabinet.stats
    # 6 ms = 15 ticks allowed; the 16th tick of silence (6.4 ms) trips.
    assert stats.watchdog_trips == 1 and stats.watchdog_trip_times_s == pytest.approx((16 * TICK_S,), abs=1e-12)
    assert any(event.text.startswith("watchdog: no 'C' for 6.4 ms") for event in cabinet.events)
    assert cabinet.drives.brakes_engaged.all() and not cabinet.drives.servo_on.any()

    # §2.7/§2.11: servo code 0xFF on every axis, master code 0x05, 0x4000 set, servo power off.
    reply = send(cabinet, control(2, SERVO_ON, speed=500))
    assert isinstance(reply, ControlReply) and reply.seq == 2
    np.testing.assert_array_equal(reply.statuses, np.full(7, POWER_OFF | UNCONTROLLABLE | 0x0FF0))
    assert [alarm_code(s) for s in reply.statuses] == [SERVO_COMM_TIMEOUT] * 7
    assert reply.master_status == UNCONTROLLABLE | 0x0050 and alarm_code(reply.master_status) == MASTER_COMM_TIMEOUT
    np.testing.assert_array_equal(reply.torque_counts, np.zeros(7))

    # C is answered but ignored, S too, until every axis is cleared with 'A'.
    held = cabinet.plant.positions()
    cabinet.advance(0.05)
    np.testing.assert_array_equal(cabinet.plant.positions(), held)
    assert send(cabinet, SimpleCommand(3, "S")) == SimpleReply(3, "S")
    assert cabinet.state is CabinetState.ALARM
    for axis in range(1, 7):
        assert send(cabinet, ClearAlarm(10 + axis, axis)) == SimpleReply(10 + axis, "A")
        assert cabinet.state is CabinetState.ALARM
    reply = send(cabinet, control(4, SERVO_ON))
    assert isinstance(reply, ControlReply)
    assert [alarm_code(s) for s in reply.statuses] == [0] * 6 + [0xFF]
    assert send(cabinet, ClearAlarm(17, 7)) == SimpleReply(17, "A")
    assert cabinet.state is CabinetState.STOP and cabinet.master_code == 0
    assert cabinet.stats.ignored["C_in_alarm"] == 2 and cabinet.stats.ignored["S_in_alarm"] == 1

    # A fresh 'S' and 'C' work again.
    send(cabinet, SimpleCommand(18, "S"))
    reply = send(cabinet, control(19, SERVO_ON, speed=500))
    assert isinstance(reply, ControlReply)
    np.testing.assert_array_equal(reply.statuses, np.zeros(7))
    assert reply.master_status == 0
    cabinet.advance(0.004)
    assert cabinet.state is CabinetState.CONTROL and cabinet.drives.servo_on.all()


def test_watchdog_starts_at_s_even_without_c() -> None:
    cabinet = make_cabinet(watchdog_s=PUBLIC_DRIVER_WATCHDOG_S)
    send(cabinet, SimpleCommand(0, "S"))
    cabinet.advance(0.0064 - TICK_S)
    assert cabinet.state is CabinetState.CONTROL
    cabinet.advance(TICK_S)
    assert cabinet.state is CabinetState.ALARM


def test_injected_axis_alarm_and_axis_numbering() -> None:
    cabinet = make_cabinet()
    send(cabinet, SimpleCommand(0, "S"))
    cabinet.raise_alarm(0x0F, axes=(1,))  # over-velocity on axis 2 (§2.7: 0x00F0)
    assert cabinet.state is CabinetState.ALARM
    reply = send(cabinet, control(1, SERVO_ON))
    assert isinstance(reply, ControlReply)
    assert [alarm_code(s) for s in reply.statuses] == [0, 0x0F, 0, 0, 0, 0, 0]
    assert reply.master_status == UNCONTROLLABLE
    send(cabinet, ClearAlarm(2, 0))  # axis 0: accepted, no effect (axes are 1..7)
    send(cabinet, ClearAlarm(3, 9))
    assert cabinet.state is CabinetState.ALARM
    assert cabinet.stats.ignored["axis_0"] == 1 and cabinet.stats.ignored["axis_out_of_range"] == 1
    send(cabinet, ClearAlarm(4, 2))
    assert cabinet.state is CabinetState.STOP

    zero_based = make_cabinet(alarm_axis_base=0)
    zero_based.raise_alarm(0x0F, axes=(6,))
    send(zero_based, ClearAlarm(5, 6))
    assert zero_based.state is CabinetState.STOP


# --- Sessions: the source whose 'S' started CONTROL holds it (§5.8) ------------------------------------------

OWNER, OTHER = ("127.0.0.1", 40001), ("127.0.0.1", 40002)


def send_from(cabinet: Cabinet, source: object, command: object) -> ControlReply | SimpleReply | None:
    frame = cabinet.handle_frame(encode_compact(command_packet(command)), "compact", source)  # type: ignore[arg-type]
    return None if frame is None else decode_reply(frame[2:])


def _end_with_e(cabinet: Cabinet) -> None:
    assert send_from(cabinet, OWNER, SimpleCommand(9, "E")) == SimpleReply(9, "E")


def _end_with_watchdog(cabinet: Cabinet) -> None:
    cabinet.advance(2 * DEFAULT_WATCHDOG_S)


def _end_with_alarm(cabinet: Cabinet) -> None:
    cabinet.raise_alarm(0x0F, axes=(3,))


@pytest.mark.parametrize("end", [_end_with_e, _end_with_watchdog, _end_with_alarm])
def test_the_session_that_sent_s_holds_control_until_it_ends(end) -> None:
    cabinet = make_cabinet()
    assert send_from(cabinet, OWNER, SimpleCommand(1, "S")) == SimpleReply(1, "S")
    assert cabinet.owner == OWNER
    assert isinstance(send_from(cabinet, OWNER, control(2, SERVO_ON, speed=500)), ControlReply)
    # Every letter from any other source is dropped while the session lasts: nothing changes, nothing is answered.
    foreign = [SimpleCommand(3, "E"), control(4, BRAKE), SimpleCommand(5, "S"), ClearAlarm(6, 1), SimpleCommand(7, "T")]
    for command in foreign:
        assert send_from(cabinet, OTHER, command) is None
    assert send_from(cabinet, None, SimpleCommand(8, "E")) is None  # a source-less packet is another source too
    assert cabinet.state is CabinetState.CONTROL and cabinet.drives.servo_on.all()
    stats = cabinet.stats
    assert stats.rejected["other_session"] == len(foreign) + 1 and stats.commands == {"S": 1, "C": 1}
    assert stats.frames_received == len(foreign) + 3
    end(cabinet)
    assert cabinet.state is not CabinetState.CONTROL and cabinet.owner is None
    # Once it has ended, anyone may clear alarms and start a session of its own.
    for axis in range(1, 8):
        assert send_from(cabinet, OTHER, ClearAlarm(10 + axis, axis)) == SimpleReply(10 + axis, "A")
    assert send_from(cabinet, OTHER, SimpleCommand(20, "S")) == SimpleReply(20, "S")
    assert cabinet.state is CabinetState.CONTROL and cabinet.owner == OTHER
    assert send_from(cabinet, OWNER, control(21, SERVO_ON)) is None


def test_without_sources_no_session_is_held() -> None:
    # The lockstep link (the simulator) passes no source: one controller, nothing to refuse.
    cabinet = make_cabinet()
    assert send(cabinet, SimpleCommand(1, "S")) == SimpleReply(1, "S") and cabinet.owner is None
    assert isinstance(send_from(cabinet, OTHER, control(2, SERVO_ON)), ControlReply)
    assert send(cabinet, SimpleCommand(3, "E")) == SimpleReply(3, "E")
    assert cabinet.state is CabinetState.STOP and cabinet.stats.rejected_total == 0


# --- Replies -------------------------------------------------------------------------------------------------


def test_reply_reports_angle_speed_and_limits() -> None:
    position = np.array([0.5, -0.5, 1.0, -1.0, 3.0, -3.0, 0.0])
    plant = InertiaPlant(INERTIA, position_rad=position, velocity_rad_s=np.full(7, 0.3))
    cabinet = make_cabinet(plant=plant, joint_lower_rad=(-2.9,) * 7, joint_upper_rad=(2.9,) * 7)
    reply = send(cabinet, control(1, BRAKE))
    assert isinstance(reply, ControlReply)
    np.testing.assert_array_equal(reply.angle_counts, np.rint(position * 819200 / (2 * math.pi)))
    np.testing.assert_array_equal(reply.speed_counts, np.full(7, 1500))
    limit_bits = reply.statuses & (POSITIVE_LIMIT | NEGATIVE_LIMIT)
    np.testing.assert_array_equal(limit_bits, [0, 0, 0, 0, POSITIVE_LIMIT, NEGATIVE_LIMIT, 0])


def test_reply_length_84() -> None:
    cabinet = make_cabinet(reply_length=84)
    frame = cabinet.handle_frame(encode_compact(command_packet(control(1, BRAKE))))
    assert frame is not None and len(frame) == 2 + 84 and frame[-10:] == bytes(10)
    assert decode_reply(frame[2:], reply_length=84).seq == 1


def test_settings_are_validated() -> None:
    with pytest.raises(errors.SettingsError, match=r"watchdog_s = 0: expected a positive time \[s\]"):
        CabinetSettings(watchdog_s=0)
    with pytest.raises(errors.SettingsError, match=r"reply_length = 72"):
        CabinetSettings(reply_length=72)
    with pytest.raises(errors.SettingsError, match=r"joint_lower_rad = \(1.0,\): expected None or 7 finite"):
        Cabinet(InertiaPlant(INERTIA), CabinetSettings(joint_lower_rad=(1.0,)))  # limits of any length, checked here
    with pytest.raises(errors.SettingsError, match=r"alarm_axis_base = 2"):
        CabinetSettings(alarm_axis_base=2)
    with pytest.raises(errors.SettingsError, match=r"plant.n_axes = 6: expected 7 axes"):
        Cabinet(InertiaPlant(INERTIA[:6]))
    with pytest.raises(errors.SettingsError, match=r"current_lag_s = -1"):
        DriveSettings(current_lag_s=-1)
    with pytest.raises(errors.SettingsError, match=r"duration_s = -0.1"):
        make_cabinet().advance(-0.1)


def test_stats_and_events_are_read_only_copies() -> None:
    cabinet = make_cabinet()
    cabinet.handle(Packet(0xFF, 0x01, b"\x00S"))
    stats = cabinet.stats_snapshot()
    with pytest.raises(TypeError):
        stats.rejected["wrong_node"] = 5  # type: ignore[index]
    events = cabinet.events
    events.clear()
    assert len(cabinet.events) == 2
    cabinet.handle(Packet(0xFF, 0x01, b"\x00S"))
    assert stats.rejected["wrong_node"] == 1 and cabinet.stats.rejected["wrong_node"] == 2


def test_clock_counts_ticks_without_drift() -> None:
    cabinet = make_cabinet()
    for _ in range(1000):
        cabinet.advance(0.001)
    assert cabinet.tick == 2500
    for _ in range(3):
        cabinet.advance(0.0003)  # remainders shorter than a tick carry over
    assert cabinet.tick == 2502
    cabinet.advance_ticks(3)
    assert cabinet.tick == 2505


# --- Malformed input is counted, never raised ----------------------------------------------------------------


def _page_with_count(count: int) -> bytes:
    page = bytearray(encode_page(command_packet(SimpleCommand(0, "S"))))
    page[2] = count
    return bytes(page)


@pytest.mark.parametrize(
    ("frame", "form", "reason"),
    [
        (encode_compact(Packet(0xFF, 0x01, b"\x00S")), "compact", "wrong_node"),
        (encode_compact(Packet(0xFF, 0x00, b"\x00S")), "compact", "broadcast"),
        (b"\xff\xfe\x00S\x00", "compact", "wrong_length"),
        (b"\xff\xfe\x00C" + bytes(40), "compact", "wrong_length"),
        (b"\xff\xfe\x00Z", "compact", "unknown_type"),
        (b"\xff\xfe\x00", "compact", "wrong_length"),
        (b"\xff\xfe", "compact", "empty"),
        (b"\xff", "compact", "truncated"),
        (b"\xff\xfe" + bytes(254), "compact", "too_long"),
        (bytes(255), "page", "truncated"),
        (bytes(257), "page", "wrong_length"),
        (_page_with_count(0), "page", "long_packet"),
        (_page_with_count(1), "page", "bad_count"),
        (encode_page(Packet(0xFF, 0xFE, b"\x00A\x00")), "page", "wrong_length"),
        (b"\xff\xfe\xfe", "raw", "truncated"),
        (b"\xff\xfe\x00\x00\x00S", "raw", "long_packet"),
        (b"\xff\xfe\xfd\x00\x00S", "raw", "wrong_length"),
        ("not bytes", "compact", "not_bytes"),
    ],
)
def test_malformed_frames_are_counted_not_raised(frame: bytes, form: str, reason: str) -> None:
    cabinet = make_cabinet()
    assert cabinet.handle_frame(frame, form) is None
    stats = cabinet.stats
    assert dict(stats.rejected) == {reason: 1}
    assert stats.frames_received == 1 and stats.replies_sent == 0
    assert cabinet.events[-1].text.startswith(f"rejected ({reason})")
    assert cabinet.state is CabinetState.STOP


def test_malformed_packets_are_counted_not_raised() -> None:
    cabinet = make_cabinet()
    assert cabinet.handle(Packet(0xFF, 0xFE, b"")) is None
    assert cabinet.handle(Packet(0xFF, 0xFE, b"\x00C\x00")) is None
    assert cabinet.handle("S") is None  # type: ignore[arg-type]
    assert dict(cabinet.stats.rejected) == {"wrong_length": 2, "not_a_packet": 1}


def test_unknown_form_is_a_caller_error() -> None:
    with pytest.raises(errors.SettingsError, match=r"form = 'udp': expected one of compact, page, raw"):
        make_cabinet().handle_frame(b"\xff\xfe\x00S", "udp")


@FIXED
@given(st.binary(max_size=300), st.sampled_from(["compact", "page", "raw"]))
def test_arbitrary_bytes_never_raise(frame: bytes, form: str) -> None:
    cabinet = make_cabinet()
    reply = cabinet.handle_frame(frame, form)
    stats = cabinet.stats
    assert stats.frames_received == 1
    assert stats.replies_sent + stats.rejected_total == 1
    assert (reply is None) == (stats.replies_sent == 0)


# --- Drives --------------------------------------------------------------------------------------------------

TORQUE_COUNTS = np.array([100, -200, 300, -400, 500, -600, 4096])


def test_torque_mode_applies_the_quantised_torque() -> None:
    bank = DriveBank(DriveSettings(current_lag_s=None))
    bank.set_command(np.full(7, SERVO_ON | TORQUE_MODE), TORQUE_COUNTS, np.zeros(7, int))
    torque = bank.compute_torque(np.zeros(7), TICK_S)
    expected = TORQUE_COUNTS * np.array([4.64, 4.64, 2.0, 2.0, 0.29, 0.29, 0.29]) * 50 / 4096
    np.testing.assert_allclose(torque, expected, rtol=1e-15)
    # Beyond ±4096 counts the drive saturates at the effort limit (rated x gear).
    bank.set_command(np.full(7, SERVO_ON | TORQUE_MODE), np.full(7, -30000), np.zeros(7, int))
    np.testing.assert_allclose(bank.compute_torque(np.zeros(7), TICK_S), -SCALING.effort_limit_Nm, rtol=1e-15)


def test_torque_mode_through_the_cabinet_is_reported_in_counts() -> None:
    cabinet = make_cabinet(drive_settings=DriveSettings(current_lag_s=None))
    send(cabinet, SimpleCommand(0, "S"))
    send(cabinet, control(1, SERVO_ON | TORQUE_MODE, torque=TORQUE_COUNTS))
    cabinet.advance(TICK_S)
    reply = send(cabinet, control(2, SERVO_ON | TORQUE_MODE, torque=TORQUE_COUNTS))
    assert isinstance(reply, ControlReply)
    np.testing.assert_array_equal(reply.torque_counts, TORQUE_COUNTS)
    # One tick of J q̈ = τ from rest: q̇ = τ dt / J (semi-implicit Euler).
    expected_speed = SCALING.counts_to_joint_torque(TORQUE_COUNTS) * TICK_S / np.array(INERTIA)
    np.testing.assert_allclose(cabinet.plant.velocities(), expected_speed, rtol=1e-12)


def test_current_lag_step_response() -> None:
    lag_s = 0.001
    bank = DriveBank(DriveSettings(current_lag_s=lag_s))
    bank.set_command(np.full(7, SERVO_ON | TORQUE_MODE), TORQUE_COUNTS, np.zeros(7, int))
    target = SCALING.counts_to_joint_torque(TORQUE_COUNTS)
    for k in range(1, 11):
        torque = bank.compute_torque(np.zeros(7), TICK_S)
        np.testing.assert_allclose(torque, target * (1 - math.exp(-k * TICK_S / lag_s)), rtol=1e-12)
    # Default 0.1 ms lag: 98.2 % of the step after one 0.4 ms tick.
    default = DriveBank()
    default.set_command(np.full(7, SERVO_ON | TORQUE_MODE), TORQUE_COUNTS, np.zeros(7, int))
    np.testing.assert_allclose(default.compute_torque(np.zeros(7), TICK_S), target * (1 - math.exp(-4)), rtol=1e-12)


def test_servo_off_gives_zero_torque() -> None:
    bank = DriveBank(DriveSettings(current_lag_s=None))
    bank.set_command(np.full(7, TORQUE_MODE), TORQUE_COUNTS, np.zeros(7, int))
    np.testing.assert_array_equal(bank.compute_torque(np.zeros(7), TICK_S), np.zeros(7))
    bank.set_command(np.full(7, 0), np.zeros(7, int), np.full(7, 5000))  # speed mode, servo off
    np.testing.assert_array_equal(bank.compute_torque(np.zeros(7), TICK_S), np.zeros(7))
    cabinet = make_cabinet()
    send(cabinet, SimpleCommand(0, "S"))
    reply = send(cabinet, control(1, TORQUE_MODE, torque=TORQUE_COUNTS))
    assert isinstance(reply, ControlReply) and np.all(reply.statuses & POWER_OFF)


def test_brakes_hold_the_joints() -> None:
    plant = InertiaPlant(INERTIA, position_rad=np.full(7, 0.2), velocity_rad_s=np.full(7, 1.0))
    cabinet = make_cabinet(plant=plant)
    send(cabinet, SimpleCommand(0, "S"))
    reply = run_control(cabinet, 0.1, control(0, BRAKE | SERVO_ON | TORQUE_MODE, torque=TORQUE_COUNTS))
    np.testing.assert_array_equal(cabinet.plant.velocities(), np.zeros(7))
    np.testing.assert_array_equal(cabinet.plant.positions(), np.full(7, 0.2))
    np.testing.assert_array_equal(reply.torque_counts, np.zeros(7))
    assert not np.any(reply.statuses & POWER_OFF)  # servo on, held by the brake
    # Releasing the brake lets the same command move the joints.
    run_control(cabinet, 0.02, control(0, SERVO_ON | TORQUE_MODE, torque=TORQUE_COUNTS))
    assert np.all(np.sign(cabinet.plant.velocities()) == np.sign(TORQUE_COUNTS))


def test_velocity_mode_tracks_a_speed_command() -> None:
    # A constant load of 10 % of the effort limit: the integral action removes the steady-state error.
    plant = InertiaPlant(INERTIA, 0.01, load_torque_Nm=-0.1 * SCALING.effort_limit_Nm)
    cabinet = make_cabinet(plant=plant)
    send(cabinet, SimpleCommand(0, "S"))
    reply = run_control(cabinet, 0.5, control(0, SERVO_ON, speed=1500))  # 0.3 rad/s
    np.testing.assert_allclose(cabinet.plant.velocities(), np.full(7, 0.3), rtol=2e-3)
    assert np.all(np.abs(reply.speed_counts - 1500) <= 3)
    # The drive carries the load: its torque is close to +10 % of the effort limit (409.6 counts).
    assert np.all(np.abs(reply.torque_counts - 410) <= 5)


def test_velocity_pi_anti_windup() -> None:
    settings_ = DriveSettings(current_lag_s=None)
    bank = DriveBank(settings_)
    effort = SCALING.effort_limit_Nm
    bank.set_command(np.full(7, SERVO_ON), np.zeros(7, int), np.full(7, 5000))  # 1 rad/s, joint stuck at rest
    for _ in range(2500):
        torque = bank.compute_torque(np.zeros(7), TICK_S)
    np.testing.assert_allclose(torque, effort, rtol=1e-15)
    # The integrator stopped where Kp e + I reaches the limit (e = 1 rad/s), not at Ki e t = 20 Kp x 1 s;
    # on axes 1-2 Kp e = 240 N m alone exceeds the 232 N m limit, so it never integrated.
    kp = np.array(settings_.velocity_kp_Nm_s_per_rad)
    integrator = np.maximum(effort - kp * 1.0, 0.0)
    np.testing.assert_allclose(bank.integrator_Nm, integrator, rtol=1e-12)
    # Reversing the command leaves saturation at once: the output is Kp e + I with e = -1 rad/s.
    bank.set_command(np.full(7, SERVO_ON), np.zeros(7, int), np.full(7, -5000))
    torque = bank.compute_torque(np.zeros(7), TICK_S)
    expected = integrator - np.array(settings_.velocity_ki_Nm_per_rad) * TICK_S - kp
    np.testing.assert_allclose(torque, np.clip(expected, -effort, effort), rtol=1e-12)
    assert np.all(torque < effort)


def test_drive_alarm_forces_brake_and_servo_off() -> None:
    bank = DriveBank(DriveSettings(current_lag_s=None))
    bank.set_command(np.full(7, SERVO_ON | TORQUE_MODE), TORQUE_COUNTS, np.zeros(7, int))
    bank.set_alarm(0x0E, axes=[0, 6])
    np.testing.assert_array_equal(bank.brakes_engaged, [True, False, False, False, False, False, True])
    torque = bank.compute_torque(np.zeros(7), TICK_S)
    assert torque[0] == 0 and torque[6] == 0 and np.all(torque[1:6] != 0)
    bank.clear_alarm(0)
    np.testing.assert_array_equal(bank.alarm_codes, [0, 0, 0, 0, 0, 0, 0x0E])
    with pytest.raises(errors.SettingsError, match=r"code = 0: expected an alarm code 1..255"):
        bank.set_alarm(0)
