"""The runtime controller against the cabinet: the frame sequence, the watchdog, and UDP in real time."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from pa10_tuning.emulator import (
    Cabinet,
    CabinetSettings,
    CabinetState,
    ClearAlarm,
    LockstepLink,
    SimpleReply,
    UdpCabinetServer,
    UdpLink,
    command_packet,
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

    with UdpCabinetServer(_cabinet(pa10, task), port=0) as server:
        _, port = server.address
        out = tmp_path / "control"
        code = main(["control", "--gains", "paper_case_b", "--task", "paper_line", "--port", str(port),
                     "--duration-s", "0.3", "--out", str(out)])  # fmt: skip
        assert code == 0
        assert server.stats_snapshot().commands["C"] == 31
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
