"""The runtime controller against the cabinet: the frame sequence, the watchdog, and UDP in real time."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from pa10_tuning.emulator import (
    BRAKE,
    Cabinet,
    CabinetSettings,
    CabinetState,
    ClearAlarm,
    LockstepLink,
    SimpleCommand,
    SimpleReply,
    UdpCabinetServer,
    UdpLink,
    command_packet,
    decode_command,
    decode_reply,
)
from pa10_tuning.gains import load_gains
from pa10_tuning.runtime import TwoLoopController, run_session
from pa10_tuning.simulation import RigidBodyPlant
from pa10_tuning.task import load_task


@pytest.fixture(scope="module")
def task():
    return load_task("paper_line")


def _cabinet(pa10, task, watchdog_s=None):
    settings = CabinetSettings(watchdog_s=watchdog_s) if watchdog_s else CabinetSettings()
    return Cabinet(RigidBodyPlant(pa10, task.start_configuration_rad), settings)


def test_s_c_e_sequence_is_acknowledged(pa10, task):
    cabinet = _cabinet(pa10, task)
    link = LockstepLink(cabinet)
    controller = TwoLoopController(pa10, load_gains("paper_case_b"), task, "B")
    start = link.exchange(controller.start_packet())
    assert isinstance(decode_reply(start.data), SimpleReply) and decode_reply(start.data).kind == "S"
    assert cabinet.state is CabinetState.CONTROL
    command = controller.hold_command()
    for _ in range(20):
        reply = controller.exchange(link, command)
        assert reply.seq == command.seq
        q, qdot = controller.state_from_reply(reply)
        np.testing.assert_allclose(q, task.start_configuration_rad, atol=1e-2)  # sags a little under gravity
        command, _ = controller.compute(0.0, q, qdot)
        link.advance(0.01)
    end = decode_reply(link.exchange(controller.end_packet()).data)
    assert end.kind == "E" and cabinet.state is CabinetState.STOP


def test_missing_c_frames_trip_the_watchdog_brakes_and_a_clears_it(pa10, task):
    cabinet = _cabinet(pa10, task)
    link = LockstepLink(cabinet)
    controller = TwoLoopController(pa10, load_gains("paper_case_b"), task, "B")

    def between(k: int) -> bool:
        link.advance(0.01 if k != 50 else 0.2)  # the controller stalls for 200 ms after period 50
        return True

    session = run_session(controller, link, 2.0, between)
    assert "cabinet alarm" in session.ended and session.periods == 51
    assert cabinet.stats_snapshot().watchdog_trips == 1
    assert cabinet.state is not CabinetState.CONTROL
    assert np.all(cabinet.drives.brakes_engaged)
    for axis in range(1, 8):
        link.exchange(command_packet(ClearAlarm(axis, axis)))
    assert cabinet.state is CabinetState.STOP
    link.exchange(controller.start_packet())
    assert cabinet.state is CabinetState.CONTROL


def test_udp_session_of_hundreds_of_frames_and_a_silent_client(pa10, task):
    gains = dataclasses.replace(load_gains("paper_case_b"), controller_period_s=0.002)
    cabinet = _cabinet(pa10, task, watchdog_s=0.05)
    with UdpCabinetServer(cabinet, port=0) as server:
        controller = TwoLoopController(pa10, gains, task, "B")
        start = time.perf_counter()

        def between(k: int) -> bool:
            delay = start + (k + 1) * gains.controller_period_s - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            return delay > 0

        with UdpLink(server.address, timeout_s=0.05) as link:
            session = run_session(controller, link, 0.6, between)
        assert session.ended == "completed" and session.periods == 301
        stats = server.stats_snapshot()
        assert stats.commands["C"] >= 301 and stats.commands["S"] == 1 and stats.commands["E"] == 1
        assert stats.watchdog_trips == 0

        silent = TwoLoopController(pa10, gains, task, "B")
        with UdpLink(server.address, timeout_s=0.05) as link:
            link.exchange(silent.start_packet())
            for _ in range(5):
                silent.exchange(link, silent.hold_command())
                time.sleep(0.002)
            time.sleep(0.15)  # goes silent for 3 x the watchdog limit
            reply = silent.exchange(link, silent.hold_command())
        assert server.stats_snapshot().watchdog_trips == 1
        assert any(axis.status & 0x4000 for axis in reply.axes)


def test_cli_control_runs_against_a_udp_cabinet(pa10, task, tmp_path, capsys):
    from pa10_tuning.cli import main

    with UdpCabinetServer(_cabinet(pa10, task, watchdog_s=0.5), port=0) as server:  # 0.5 s: a busy machine
        _, port = server.address
        out = tmp_path / "control"
        code = main(["control", "--gains", "paper_case_b", "--task", "paper_line", "--port", str(port),
                     "--duration-s", "0.3", "--out", str(out)])  # fmt: skip
        assert code == 0
        assert server.stats_snapshot().commands["C"] == 32  # the braked 'C' that reads the start pose, then 31
    printed = capsys.readouterr().out
    assert "31 periods at 0.01 s over UDP" in printed and (out / "summary.json").is_file()


def test_cli_emulate_refuses_a_port_in_use(capsys):
    from pa10_tuning.cli import main

    with UdpCabinetServer(Cabinet(_inertia()), port=0) as server:
        _, port = server.address
        assert main(["emulate", "--port", str(port), "--duration-s", "0.1"]) == 2
    assert f"address = ('127.0.0.1', {port}): expected a free local UDP address" in capsys.readouterr().err


def _inertia():
    from pa10_tuning.emulator import InertiaPlant

    return InertiaPlant([7.0, 7.0, 1.0, 1.0, 0.1, 0.05, 0.006])


def test_pi_at_a_faster_period_than_the_rmrc_exchanges_a_frame_per_pi_step(pa10, task):
    # Torque mode with the PI at 2 ms and the RMRC at 10 ms: one 'C' frame per PI step, v_d held for 5.
    gains = dataclasses.replace(load_gains("paper_case_a"), inner_period_s=0.002)
    cabinet = _cabinet(pa10, task)
    link = LockstepLink(cabinet)
    controller = TwoLoopController(pa10, gains, task, "A")
    assert controller.period_s == 0.002 and controller.frames_per_rmrc == 5

    def between(_: int) -> bool:
        link.advance(controller.period_s)
        return True

    session = run_session(controller, link, 0.1, between)
    assert session.periods == 51 and cabinet.stats_snapshot().commands["C"] == 51
    assert len(session.records["t"]) == 11  # logged at the RMRC periods
    np.testing.assert_allclose(session.records["t"], np.arange(11) * 0.01, atol=1e-12)


def test_pi_period_must_divide_the_rmrc_period(pa10, task):
    from pa10_tuning.errors import InputError

    gains = dataclasses.replace(load_gains("paper_case_a"), inner_period_s=0.003)
    with pytest.raises(InputError, match=r"inner_loop.period_s = 0.003: expected a divisor of controller.period_s"):
        TwoLoopController(pa10, gains, task, "A")


# --- Every reply is checked; the start pose is checked before any command (docs/arcnet.md §2.7, §2.10) ----------


def _lockstep_session(pa10, task, event=None, at=10, **session_kwargs):
    """A lockstep session of 0.3 s; ``event(cabinet)`` happens after period ``at``'s exchange."""
    cabinet = _cabinet(pa10, task)
    link = LockstepLink(cabinet)
    controller = TwoLoopController(pa10, load_gains("paper_case_b"), task, "B")

    def between(k: int) -> bool:
        if event is not None and k == at:
            event(cabinet)
        link.advance(controller.period_s)
        return True

    return cabinet, run_session(controller, link, 0.3, between, **session_kwargs)


def _end_from_elsewhere(cabinet):  # an 'E' the controller did not send (the lockstep link has no sessions)
    cabinet.handle(command_packet(SimpleCommand(0x55, "E")))


def _controller_stalls(cabinet):  # the watchdog trips
    cabinet.advance(0.2)


def _alarm_on_axis_5(cabinet):
    cabinet.raise_alarm(0x0F, axes=(4,))


@pytest.mark.parametrize(
    ("event", "reason"),
    [
        (_end_from_elsewhere, "servo power off on axis 1 (status 0x8000): the cabinet left control mode"),
        (_controller_stalls, "cabinet alarm on axis 1 (status 0xCFF0, code 0xFF = communication timeout"),
        (_alarm_on_axis_5, "cabinet alarm on axis 5 (status 0xC0F0, code 0x0F)"),
    ],
)
def test_session_stops_at_the_first_reply_that_reports_servos_off_or_an_alarm(pa10, task, event, reason):
    cabinet, session = _lockstep_session(pa10, task, event, at=10)
    assert session.ended.startswith("stopped at t = 0.110 s: ") and reason in session.ended
    assert session.periods == 11  # periods 0..10; period 11's reply reported it and got no command
    assert cabinet.stats_snapshot().commands["C"] == 12


@pytest.mark.parametrize("at", [0, 5])
def test_no_period_runs_on_an_alarmed_cabinet_even_the_first(pa10, task, at):
    # A cabinet in ALARM ignores 'S' and answers 'C' with the alarm: the first reply already stops the session.
    cabinet = _cabinet(pa10, task)
    cabinet.raise_alarm(0x0F, axes=(at % 7,))
    link = LockstepLink(cabinet)
    controller = TwoLoopController(pa10, load_gains("paper_case_b"), task, "B")
    session = run_session(controller, link, 0.3, lambda _: link.advance(controller.period_s) is None)
    assert session.started and session.periods == 0
    assert session.ended.startswith(f"stopped at t = 0.000 s: cabinet alarm on axis {at % 7 + 1}")


def test_clear_alarms_sends_a_for_every_axis_before_s(pa10, task):
    cabinet = _cabinet(pa10, task)
    cabinet.raise_alarm(0x0F, axes=(1, 6))  # e.g. left over from an earlier session
    link = LockstepLink(cabinet)
    controller = TwoLoopController(pa10, load_gains("paper_case_b"), task, "B")
    session = run_session(controller, link, 0.1, lambda _: link.advance(controller.period_s) is None, clear_alarms=True)
    assert session.ended == "completed" and session.periods == 11
    stats = cabinet.stats_snapshot()
    assert stats.commands["A"] == 7 and stats.ignored.get("axis_0", 0) == 0 and cabinet.state is CabinetState.STOP


class _RecordingLink:
    def __init__(self, link):
        self.link, self.sent = link, []

    def exchange(self, packet):
        self.sent.append(packet)
        return self.link.exchange(packet)


@pytest.mark.parametrize(("joint", "offset_rad"), [(0, 0.5), (3, -0.02), (6, 0.011)])
def test_start_pose_beyond_the_tolerance_is_refused_before_any_servo_command(pa10, task, joint, offset_rad):
    from pa10_tuning.runtime import StartPoseError

    q = task.start_configuration_rad.copy()
    q[joint] += offset_rad
    cabinet = Cabinet(RigidBodyPlant(pa10, q), CabinetSettings())
    link = _RecordingLink(LockstepLink(cabinet))
    controller = TwoLoopController(pa10, load_gains("paper_case_b"), task, "B")
    with pytest.raises(StartPoseError) as refused:
        run_session(controller, link, 0.3, lambda _: True, start_tolerance_rad=0.01)
    assert refused.value.value == pytest.approx(abs(offset_rad), abs=1e-5)  # one angle count is 7.7e-6 rad
    assert f"(joint {joint + 1} at " in str(refused.value) and "expected at most 0.01 rad" in str(refused.value)
    stats = cabinet.stats_snapshot()
    assert stats.commands == {"S": 1, "C": 1, "E": 1} and cabinet.state is CabinetState.STOP
    assert [c.data[1:2] for c in link.sent] == [b"S", b"C", b"E"]
    assert decode_command(link.sent[1].data).statuses.tolist() == [BRAKE] * 7  # brakes on, servo off: no motion
    np.testing.assert_allclose(cabinet.plant.positions(), q, atol=1e-12)  # nothing moved


def test_start_pose_within_the_tolerance_runs_and_is_recorded(pa10, task):
    q = task.start_configuration_rad.copy()
    q[2] += 0.004
    cabinet = Cabinet(RigidBodyPlant(pa10, q), CabinetSettings())
    link = LockstepLink(cabinet)
    controller = TwoLoopController(pa10, load_gains("paper_case_b"), task, "B")
    session = run_session(
        controller, link, 0.05, lambda _: link.advance(controller.period_s) is None, start_tolerance_rad=0.01
    )
    assert session.ended == "completed" and session.periods == 6
    assert session.start_deviation_rad == pytest.approx(0.004, abs=1e-5)  # one angle count is 7.7e-6 rad


def test_a_singular_configuration_ends_the_session_instead_of_raising(pa10, task):
    cabinet = Cabinet(RigidBodyPlant(pa10, np.zeros(7)), CabinetSettings())  # q = 0: the stretched arm
    link = LockstepLink(cabinet)
    controller = TwoLoopController(pa10, load_gains("paper_case_b"), task, "B")
    session = run_session(controller, link, 0.1, lambda _: link.advance(controller.period_s) is None)
    assert session.ended.startswith("stopped at t = 0.000 s: singular configuration") and session.periods == 0
    assert cabinet.state is CabinetState.STOP  # 'E' was sent


def test_home_configuration_is_inside_the_limits_and_regular(pa10, task):
    from pa10_tuning.model import ArmModel
    from pa10_tuning.runtime import home_configuration

    home = home_configuration(pa10)
    np.testing.assert_array_equal(home, task.start_configuration_rad)  # paper_line's q0, by definition
    assert np.all((pa10.lower_limit_rad < home) & (home < pa10.upper_limit_rad))
    assert np.linalg.svd(ArmModel(pa10).analytic_jacobian(home), compute_uv=False)[-1] > 0.1
    assert np.linalg.svd(ArmModel(pa10).analytic_jacobian(np.zeros(7)), compute_uv=False)[-1] < 1e-9


def test_the_generic_wire_runs_the_same_session_as_arcnet(pa10, task):
    """Both wires carry the same counts (docs/generic_cabinet.md §4): the sessions agree to the last bit."""
    from pa10_tuning.emulator import GenericCodec

    logs, stats = [], []
    for codec in (None, GenericCodec(7)):
        cabinet = Cabinet(RigidBodyPlant(pa10, task.start_configuration_rad), codec=codec)
        link = LockstepLink(cabinet)
        controller = TwoLoopController(pa10, load_gains("paper_case_b"), task, "B", codec=codec)

        def between(_: int, link: LockstepLink = link, period_s: float = controller.period_s) -> bool:
            link.advance(period_s)
            return True

        session = run_session(controller, link, 0.2, between, clear_alarms=True, start_tolerance_rad=0.01)
        assert session.ended == "completed" and session.periods == 21
        logs.append(session.arrays(7, 6))
        stats.append(cabinet.stats_snapshot())
    assert stats[1].commands == stats[0].commands and stats[1].refused_total == 0
    for key in ("q", "qdot", "x_error", "v_error"):
        np.testing.assert_array_equal(logs[1][key], logs[0][key])


def test_the_codec_must_fit_the_arm(pa10, task):
    from pa10_tuning.emulator import GenericCodec, Scaling
    from pa10_tuning.errors import InputError

    gains = load_gains("paper_case_b")
    with pytest.raises(InputError, match=r"codec = 'generic with 6 axes': expected a codec for the 7 joints"):
        TwoLoopController(pa10, gains, task, "B", codec=GenericCodec(6))
    with pytest.raises(InputError, match=r"scaling = '6 axes': expected 7 axes"):
        TwoLoopController(pa10, gains, task, "B", scaling=Scaling(rated_motor_torque_Nm=(1.0,) * 6))
    controller = TwoLoopController(pa10, gains, task, "B", codec=GenericCodec(7))
    assert [decode_command(p.data[:2]).kind for p in [controller.start_packet()]] == ["S"]
    assert len(controller.clear_alarm_packets()) == 7 and len(controller.hold_command().axes) == 7
