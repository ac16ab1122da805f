"""`pa10-tune emulate` and `pa10-tune control` as a user runs them: what they refuse, how they stop, exit codes.

The cabinets here are served on 127.0.0.1 with ports picked by the system, and with a generous watchdog where
the test is not about it (the machine may be busy); sessions last a few tenths of a second.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml

from pa10_tuning.cli import BROKEN_PIPE_EXIT, main
from pa10_tuning.emulator import (
    Cabinet,
    CabinetSettings,
    CabinetState,
    SimpleCommand,
    UdpCabinetServer,
    UdpLink,
    command_packet,
)
from pa10_tuning.robot import robot_params_dir
from pa10_tuning.simulation import RigidBodyPlant
from pa10_tuning.task import load_task

REPOSITORY = Path(__file__).resolve().parents[1]
CONTROL = ["control", "--gains", "paper_case_b"]


@pytest.fixture(scope="module")
def q0() -> np.ndarray:
    return load_task("paper_line").start_configuration_rad


def serve(pa10, q, watchdog_s: float = 0.5) -> UdpCabinetServer:
    cabinet = Cabinet(RigidBodyPlant(pa10, q), CabinetSettings(watchdog_s=watchdog_s))
    return UdpCabinetServer(cabinet, port=0)


def control(server: UdpCabinetServer, *options: str, task: str = "paper_line") -> int:
    return main([*CONTROL, "--task", task, "--port", str(server.address[1]), *options])


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def when(condition: Callable[[], bool], action: Callable[[], None]) -> threading.Thread:
    """Run ``action`` in a thread as soon as ``condition`` holds (polled every ms, for at most 10 s)."""

    def wait_then_act() -> None:
        deadline = time.perf_counter() + 10.0
        while not condition() and time.perf_counter() < deadline:
            time.sleep(0.001)
        action()

    thread = threading.Thread(target=wait_then_act, daemon=True)
    thread.start()
    return thread


def commands(server: UdpCabinetServer, letter: str) -> int:
    return server.stats_snapshot().commands.get(letter, 0)


# --- Item 5: the start pose ----------------------------------------------------------------------------------


def test_emulate_starts_at_home_and_control_runs_there(tmp_path):
    # The first scenario: `emulate` without --task, then `control`. It used to start at q = 0 (the
    # stretched, singular arm) and `control` died with LinAlgError. Also: SIGINT stops the emulator cleanly.
    emulator = subprocess.Popen(
        [sys.executable, "-m", "pa10_tuning.cli", "emulate", "--port", "0", "--engine", "reference",
         "--watchdog-s", "0.5", "--duration-s", "120"],
        cwd=REPOSITORY, env={**os.environ, "PYTHONPATH": str(REPOSITORY)},
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert emulator.stdout is not None
        banner = emulator.stdout.readline()
        assert banner.startswith("serving the emulated PA10 cabinet (pa10_7ce) on udp://127.0.0.1:"), banner
        port = banner.strip().rsplit(":", 1)[1]
        assert emulator.stdout.readline().strip() == (
            "arm at q = (-45, -45, 25, -90, -50, 85, -70) deg: the home configuration, q0 of paper_line"
        )
        out = tmp_path / "run"
        assert main([*CONTROL, "--task", "paper_line", "--port", port, "--duration-s", "0.2", "--out", str(out)]) == 0
        assert (out / "summary.json").is_file()
    finally:
        emulator.send_signal(signal.SIGINT)
        stdout, stderr = emulator.communicate(timeout=30)
    assert emulator.returncode == 0 and stderr == ""
    assert "stopped: " in stdout and "0 rejected, 0 watchdog trips" in stdout


def test_control_refuses_an_arm_far_from_q0_before_commanding_it(pa10, tmp_path, capsys):
    # The emulator's old default, q = 0: 'control' must measure, refuse with the distance and exit 2.
    with serve(pa10, np.zeros(7)) as server:
        out = tmp_path / "refused"
        assert control(server, "--duration-s", "0.2", "--out", str(out)) == 2
        stats = server.stats_snapshot()
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith("pa10-tune control: error: measured start configuration: max |q - q0| [rad] (joint 4 ")
    assert "= 1.570796: expected at most 0.01 rad" in line  # |0 - (-90 deg)| on joint 4
    assert stats.commands == {"S": 1, "C": 1, "E": 1} and server.cabinet.state is CabinetState.STOP
    assert not out.exists()


def test_a_second_control_after_the_task_moved_the_arm_is_refused(pa10, q0, tmp_path, capsys):
    # The second scenario: the first run leaves the arm at the end of the task; a second run against
    # the same emulator used to start with |z| about 90 r0 (a step) and exit 0.
    document = yaml.safe_load((robot_params_dir() / "tasks" / "paper_line.yaml").read_text())
    document["name"] = "short_line"
    document["trajectory"].update(duration_s=0.3, displacement={"y": 0.1, "alpha": 0.2})
    task_file = tmp_path / "short_line.yaml"
    task_file.write_text(yaml.safe_dump(document))
    with serve(pa10, q0) as server:
        assert control(server, "--duration-s", "0.4", task=str(task_file)) == 0
        capsys.readouterr()
        assert control(server, "--duration-s", "0.4", "--out", str(tmp_path / "second"), task=str(task_file)) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "measured start configuration" in line and "expected at most 0.01 rad" in line
    assert not (tmp_path / "second").exists()


# --- Item 6: leaving control mode, other sessions, alarms ----------------------------------------------------


def test_an_e_from_another_socket_is_rejected_and_the_run_completes(pa10, q0, capsys):
    with serve(pa10, q0) as server:
        other = UdpLink(server.address, timeout_s=0.05)
        answers = []
        thread = when(lambda: commands(server, "C") >= 10,
                      lambda: answers.append(other.exchange(command_packet(SimpleCommand(0x55, "E")))))  # fmt: skip
        try:
            assert control(server, "--duration-s", "0.3") == 0
        finally:
            thread.join()
            other.close()
        stats = server.stats_snapshot()
    assert answers == [None] and stats.rejected["other_session"] == 1 and stats.commands["E"] == 1
    assert "completed" in capsys.readouterr().out


@pytest.mark.parametrize(("axis", "code"), [(1, 0x0F), (6, 0x09)])
def test_an_alarm_mid_run_stops_control_with_exit_1_and_the_reason(pa10, q0, tmp_path, capsys, axis, code):
    with serve(pa10, q0) as server:

        def alarm() -> None:
            with server.locked() as cabinet:
                cabinet.raise_alarm(code, axes=(axis,))

        thread = when(lambda: commands(server, "C") >= 10, alarm)
        out = tmp_path / "stopped"
        assert control(server, "--duration-s", "1.0", "--out", str(out)) == 1
        thread.join()
    captured = capsys.readouterr()
    line = one_error_line(captured.err)
    assert line.startswith("pa10-tune control: stopped: stopped at t = ")
    assert f"cabinet alarm on axis {axis + 1} (status 0x{0xC000 | code << 4:04X}, code 0x{code:02X})" in line
    assert line.endswith("(--clear-alarms clears it)")
    assert "FAILED" in captured.out and (out / "summary.json").is_file()  # the log of a stopped run


def test_after_a_watchdog_trip_control_needs_clear_alarms(pa10, q0, capsys):
    with serve(pa10, q0, watchdog_s=0.1) as server:
        with UdpLink(server.address, timeout_s=1.0) as silent:  # sends 'S', then nothing: the watchdog trips
            assert silent.exchange(command_packet(SimpleCommand(1, "S"))) is not None
        deadline = time.perf_counter() + 10.0
        while server.stats_snapshot().watchdog_trips == 0 and time.perf_counter() < deadline:
            time.sleep(0.01)
        assert control(server, "--duration-s", "0.2") == 1
        captured = capsys.readouterr()
        line = one_error_line(captured.err)
        assert line.startswith("pa10-tune control: not run: stopped before the first command: cabinet alarm on axis 1")
        assert captured.out == ""  # no summary of a run that did not happen
        assert "the watchdog tripped" in line and line.endswith("(--clear-alarms clears it)")
        assert commands(server, "C") == 1  # only the braked 'C' that reads the start: nothing was commanded
        assert control(server, "--duration-s", "0.2", "--clear-alarms") == 0
        assert commands(server, "A") == 7 and server.stats_snapshot().watchdog_trips == 1


# --- Item 10: bad values, and nothing listening ---------------------------------------------------------------


def test_control_with_no_cabinet_listening_says_so(tmp_path, capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]  # free once closed
    out = tmp_path / "never"
    code = main([*CONTROL, "--task", "paper_line", "--port", str(port), "--duration-s", "0.2", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 1 and captured.out == "" and not out.exists()
    assert one_error_line(captured.err) == (
        f"pa10-tune control: not run: the cabinet did not answer 'S': nothing listens at udp://127.0.0.1:{port}"
        " (connection refused)"
    )


@pytest.mark.parametrize(
    ("command", "option", "value"),
    [
        *[("emulate", "--port", v) for v in ("-1", "65536", "99999999999999999999", "http")],
        *[("control", "--port", v) for v in ("0", "-1", "65536", "99999999999999999999")],
        *[(c, "--duration-s", v) for c in ("emulate", "control") for v in ("-1", "0", "nan", "inf", "-inf")],
        *[("control", "--start-tolerance-rad", v) for v in ("-0.1", "nan", "inf")],
    ],
)
def test_bad_ports_and_durations_are_refused_with_exit_2(capsys, command, option, value):
    arguments = [command, f"{option}={value}"] + (["--gains", "paper_case_b", "--task", "paper_line"] * (
        command == "control"))  # fmt: skip
    assert main(arguments) == 2
    captured = capsys.readouterr()
    line = one_error_line(captured.err)
    assert line.startswith(f"pa10-tune {command}: error: argument {option}: {value!r} is not a") and not captured.out


# --- Item 9: the address the emulator binds -------------------------------------------------------------------


def test_emulate_binds_a_remote_address_only_when_told_and_warns(capsys):
    assert main(["emulate", "--host", "0.0.0.0", "--port", "0", "--duration-s", "0.05"]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith("pa10-tune emulate: error: --host = '0.0.0.0': expected a loopback address")
    assert "add --allow-remote" in line
    arguments = ["emulate", "--host", "0.0.0.0", "--allow-remote", "--port", "0", "--duration-s", "0.05"]
    assert main([*arguments, "--engine", "reference"]) == 0
    captured = capsys.readouterr()
    assert one_error_line(captured.err).startswith(
        "pa10-tune emulate: warning: serving on 0.0.0.0, not loopback: any host that can reach this address can"
    )
    assert "on udp://0.0.0.0:" in captured.out


# --- A closed stdout (`pa10-tune ... | head`) -----------------------------------------------------------------


def test_a_closed_stdout_ends_a_command_quietly_with_exit_141():
    # The banner of `emulate` is flushed at once: the broken pipe shows inside the command.
    reader, writer = os.pipe()
    os.close(reader)  # the reader has gone before the first line: every write to the pipe fails
    try:
        finished = subprocess.run(
            [sys.executable, "-m", "pa10_tuning.cli", "emulate", "--port", "0", "--duration-s", "0.1",
             "--engine", "reference"],
            cwd=REPOSITORY, stdout=writer, stderr=subprocess.PIPE, text=True, timeout=120,
            env={**os.environ, "PYTHONPATH": str(REPOSITORY)},
        )  # fmt: skip
    finally:
        os.close(writer)
    assert finished.returncode == BROKEN_PIPE_EXIT == 141 and finished.stderr == ""


@pytest.mark.parametrize("buffering", [1, 8192], ids=["line-buffered", "block-buffered"])
def test_output_to_a_closed_stdout_ends_with_exit_141(pa10, q0, monkeypatch, capsys, buffering):
    # Line-buffered, the broken pipe shows in the command's first print; block-buffered (stdout to a pipe),
    # `control`'s summary stays in the buffer and the broken pipe shows when main flushes, not at exit.
    reader, writer = os.pipe()
    os.close(reader)
    with open(writer, "w", buffering=buffering, closefd=True) as stdout, serve(pa10, q0) as server:
        monkeypatch.setattr(sys, "stdout", stdout)
        assert control(server, "--duration-s", "0.1") == BROKEN_PIPE_EXIT
        stdout.write("after")  # stdout now goes to the null device: nothing raises any more
        stdout.flush()
        monkeypatch.undo()
    assert commands(server, "E") == 1 and capsys.readouterr().err == ""


def test_control_refuses_a_session_longer_than_an_hour(capsys):
    from pa10_tuning.cli import main

    assert main(["control", "--gains", "paper_case_b", "--task", "paper_line", "--duration-s", "7200"]) == 2
    error = capsys.readouterr().err
    assert "--duration-s = 7200" in error and error.count("\n") == 1


# --- Issue 19, section 4: the emulator's own stalls are not the controller's silence --------------------------


def _emulator(*options: str) -> tuple[subprocess.Popen[str], int]:
    """``pa10-tune emulate`` in its own process (so that it can be stopped), and its port."""
    emulator = subprocess.Popen(
        [sys.executable, "-m", "pa10_tuning.cli", "emulate", "--port", "0", "--duration-s", "120", *options],
        cwd=REPOSITORY, env={**os.environ, "PYTHONPATH": str(REPOSITORY)},
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert emulator.stdout is not None
    banner = emulator.stdout.readline()
    assert banner.startswith("serving the emulated PA10 cabinet"), banner
    emulator.stdout.readline()  # where the arm is
    return emulator, int(banner.strip().rsplit(":", 1)[1])


def _stopped(emulator: subprocess.Popen[str]) -> str:
    """SIGINT, then the emulator's last line: its frame and watchdog counts."""
    emulator.send_signal(signal.SIGINT)
    stdout, stderr = emulator.communicate(timeout=30)
    assert emulator.returncode == 0 and stderr == "", stderr
    return stdout.strip().splitlines()[-1]


@pytest.mark.skipif(not hasattr(signal, "SIGSTOP"), reason="needs SIGSTOP to stop the emulator's process")
def test_a_control_session_survives_the_emulator_stalling(pa10):
    # The scenario: the emulator's process is stopped for 105 ms while the controller sends 'C' every
    # 10 ms, on time, from its session's socket. Before the fix the watchdog tripped (it judged the queued frames
    # by when they were read) and every later reply came back alarmed. The controller here is the runtime's
    # session, as `control` runs it, with a reply timeout shorter than its period and lost replies tolerated, so
    # that it keeps sending on time while the replies are late; the watchdog (60 ms) is shorter than the stall.
    from pa10_tuning.gains import load_gains
    from pa10_tuning.runtime import TwoLoopController, run_session

    stall_s, watchdog_s = 0.105, 0.06

    def stalled_session():
        """One session through the stall: its outcome, the emulator's last line, the latest 'C' [s]."""
        emulator, port = _emulator("--watchdog-s", str(watchdog_s), "--task", "paper_line")
        stalled = threading.Event()
        lateness: list[float] = []  # how late each period's 'C' left [s]: the premise is that it leaves on time
        try:
            controller = TwoLoopController(pa10, load_gains("paper_case_b"), load_task("paper_line"), "B")
            period = controller.period_s
            started = time.perf_counter()

            def between(k: int) -> bool:
                if k == 30 and not stalled.is_set():  # 0.3 s into the session, once
                    os.kill(emulator.pid, signal.SIGSTOP)
                    threading.Timer(stall_s, lambda: (os.kill(emulator.pid, signal.SIGCONT), stalled.set())).start()
                delay = started + (k + 1) * period - time.perf_counter()
                lateness.append(max(0.0, -delay))
                if delay > 0:
                    time.sleep(delay)
                return delay > 0

            with UdpLink(("127.0.0.1", port), timeout_s=0.6 * period) as link:
                session = run_session(controller, link, 0.8, between, tolerate_lost_replies=True,
                                      start_tolerance_rad=0.01)  # fmt: skip
            assert stalled.wait(5.0)
        finally:
            os.kill(emulator.pid, signal.SIGCONT)
            last = _stopped(emulator)
        return session, last, max(lateness) + period

    # The premise is a controller on time: on a loaded machine that held the controller itself back longer than
    # the watchdog, the trip is earned, and the session is run again (at most three times in all).
    for _ in range(3):
        session, last, longest_gap_s = stalled_session()
        if longest_gap_s < watchdog_s:
            break
    assert session.ended == "completed", session.ended  # no reply after the stall was alarmed
    assert session.lost_replies >= 5  # the stall came in the middle of the session: its replies were late
    assert session.periods >= 60
    assert last.endswith(", 0 rejected, 0 watchdog trips"), last
