"""Transports: the deterministic lockstep link in every byte form, and the real-time UDP server and link.

The UDP tests run on 127.0.0.1 with a port picked by the system and last well under a second; they assert
what was exchanged (seq and type echoed, counters), never how fast.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from pa10_tuning.emulator import errors
from pa10_tuning.emulator.cabinet import Cabinet, CabinetSettings, CabinetState
from pa10_tuning.emulator.plant import InertiaPlant
from pa10_tuning.emulator.protocol import (
    POWER_OFF,
    SERVO_ON,
    ControlCommand,
    ControlReply,
    Packet,
    SimpleCommand,
    SimpleReply,
    command_packet,
    decode_reply,
    encode_compact,
)
from pa10_tuning.emulator.transport import Link, LockstepLink, UdpCabinetServer, UdpLink, is_loopback_host

REPOSITORY = Path(__file__).resolve().parents[1]
_MAX_REPLY = 256

INERTIA = (7.0, 7.0, 1.0, 1.0, 0.1, 0.05, 0.0058)


def make_cabinet(**settings_kwargs: object) -> Cabinet:
    return Cabinet(InertiaPlant(INERTIA), CabinetSettings(**settings_kwargs))  # type: ignore[arg-type]


def session(link: Link, n_control: int, advance=None) -> list[ControlReply | SimpleReply]:
    """S, ``n_control`` x C (0.1 rad/s on every axis), E; the decoded replies."""
    requests = [SimpleCommand(0x01, "S")]
    requests += [ControlCommand.from_arrays(0x02 + k, SERVO_ON, speed_counts=500) for k in range(n_control)]
    requests += [SimpleCommand(0x02 + n_control, "E")]
    replies = []
    for request in requests:
        packet = link.exchange(command_packet(request))
        assert packet is not None and (packet.sid, packet.did) == (0xFE, 0xFF)
        replies.append(decode_reply(packet.data))
        if advance is not None:
            advance(0.01)
    for request, reply in zip(requests, replies, strict=True):
        assert reply.seq == request.seq
        assert isinstance(reply, ControlReply) == isinstance(request, ControlCommand)
    return replies


@pytest.mark.parametrize("form", ["compact", "page", "raw"])
def test_lockstep_session_in_every_form(form: str) -> None:
    cabinet = make_cabinet()
    link = LockstepLink(cabinet, form)
    replies = session(link, 20, link.advance)
    assert replies[0] == SimpleReply(0x01, "S") and replies[-1] == SimpleReply(0x16, "E")
    last = replies[-2]
    assert isinstance(last, ControlReply) and np.all(last.speed_counts > 400)
    assert cabinet.state is CabinetState.STOP and link.time_s == pytest.approx(0.22, abs=1e-12)
    assert cabinet.stats.replies_sent == 22


def test_lockstep_is_deterministic() -> None:
    first, second = (LockstepLink(make_cabinet(), "page") for _ in range(2))
    assert session(first, 30, first.advance) == session(second, 30, second.advance)


def test_lockstep_dropped_packet_gives_none() -> None:
    link = LockstepLink(make_cabinet())
    assert link.exchange(Packet(0xFF, 0x42, b"\x00S")) is None
    assert link.cabinet.stats.rejected["wrong_node"] == 1
    with pytest.raises(errors.SettingsError, match=r"form = 'tcp'"):
        LockstepLink(make_cabinet(), "tcp")


def test_udp_session() -> None:
    # A generous watchdog: the test process may be descheduled; the watchdog is tested in lockstep.
    cabinet = make_cabinet(watchdog_s=1.0)
    with UdpCabinetServer(cabinet) as server, UdpLink(server.address, timeout_s=1.0) as link:
        host, port = server.address
        assert host == "127.0.0.1" and port != 0
        replies = session(link, 5)
        assert replies[0] == SimpleReply(0x01, "S") and replies[-1] == SimpleReply(0x07, "E")
        # A short real-time control run: one C every ~10 ms for about 0.2 s.
        assert link.exchange(command_packet(SimpleCommand(0x20, "S"))) is not None
        deadline = time.perf_counter() + 0.2
        seq = 0x21
        while time.perf_counter() < deadline:
            reply = link.exchange(command_packet(ControlCommand.from_arrays(seq, SERVO_ON, speed_counts=500)))
            assert reply is not None and reply.data[:2] == bytes([seq, ord("C")])
            seq = (seq + 1) % 0x80
            time.sleep(0.01)
        assert link.timeouts == 0
        assert server.stats_snapshot().frames_received == server.datagrams_received
    stats = cabinet.stats
    assert stats.rejected_total == 0 and stats.frames_received == stats.replies_sent
    assert cabinet.state is CabinetState.CONTROL and cabinet.tick > 0  # the clock followed the wall clock
    assert not server.running


def test_udp_dropped_packet_times_out_and_the_link_recovers() -> None:
    with UdpCabinetServer(make_cabinet()) as server, UdpLink(server.address, timeout_s=0.02) as link:
        assert link.exchange(Packet(0xFF, 0x01, b"\x05S")) is None  # wrong DID: dropped by the cabinet
        assert link.timeouts == 1
        link_ok = UdpLink(server.address, timeout_s=1.0)
        with link_ok:
            assert link_ok.exchange(command_packet(SimpleCommand(6, "S"))) == Packet(0xFE, 0xFF, b"\x06S")
        assert server.stats_snapshot().rejected["wrong_node"] == 1


def test_udp_reply_latency_and_stale_replies() -> None:
    cabinet = make_cabinet(reply_latency_s=0.03, watchdog_s=1.0)
    with UdpCabinetServer(cabinet) as server, UdpLink(server.address, timeout_s=0.005) as link:
        assert link.exchange(command_packet(SimpleCommand(1, "S"))) is None  # the reply comes after 30 ms
        time.sleep(0.06)
        # The late 'S' reply is discarded, not paired with the next request.
        assert link.exchange(command_packet(SimpleCommand(3, "E")), timeout_s=1.0) == Packet(0xFE, 0xFF, b"\x03E")
        assert link.stale_replies == 1 and link.timeouts == 1
    assert cabinet.stats.commands == {"S": 1, "E": 1} and cabinet.state is CabinetState.STOP


def test_serve_for_runs_in_the_calling_thread() -> None:
    cabinet = make_cabinet()
    server = UdpCabinetServer(cabinet)
    try:
        server.serve_for(0.02)
        assert cabinet.tick > 0 and not server.running
        server.start()
        with pytest.raises(errors.SettingsError, match=r"server = 'running in the background'"):
            server.serve_for(0.01)
    finally:
        server.close()
    with pytest.raises(errors.SettingsError, match=r"server = 'closed'"):
        server.start()


def test_link_settings_are_validated() -> None:
    with pytest.raises(errors.SettingsError, match=r"timeout_s = 0: expected a positive time"):
        UdpLink(("127.0.0.1", 9), timeout_s=0)


def control_frame(seq: int, status: int = SERVO_ON) -> bytes:
    return encode_compact(command_packet(ControlCommand.from_arrays(seq % 128, status, speed_counts=0)))


def test_udp_only_the_client_that_sent_s_commands_the_cabinet() -> None:
    cabinet = make_cabinet(watchdog_s=1.0)
    with (
        UdpCabinetServer(cabinet) as server,
        UdpLink(server.address, timeout_s=1.0) as owner,
        UdpLink(server.address, timeout_s=0.02) as other,
    ):
        assert owner.exchange(command_packet(SimpleCommand(1, "S"))) is not None
        reply = owner.exchange(command_packet(ControlCommand.from_arrays(2, SERVO_ON, speed_counts=500)))
        assert reply is not None
        # Another local socket can neither end the session nor command the arm nor start one of its own.
        for request in (SimpleCommand(3, "E"), ControlCommand.from_arrays(4, 0), SimpleCommand(5, "S")):
            assert other.exchange(command_packet(request)) is None
        reply = owner.exchange(command_packet(ControlCommand.from_arrays(6, SERVO_ON, speed_counts=500)))
        assert reply is not None and not any(axis.status & POWER_OFF for axis in decode_reply(reply.data).axes)
        assert server.stats_snapshot().rejected["other_session"] == 3
        assert owner.exchange(command_packet(SimpleCommand(7, "E"))) is not None
        # The session is over: the other client may start one.
        other_slow = UdpLink(server.address, timeout_s=1.0)
        with other_slow:
            assert other_slow.exchange(command_packet(SimpleCommand(8, "S"))) is not None
    assert cabinet.state is CabinetState.CONTROL and cabinet.stats.commands == {"S": 2, "C": 2, "E": 1}


_FLOOD = """
import socket, sys
address = ("127.0.0.1", int(sys.argv[1]))
frame = bytes.fromhex(sys.argv[2])
with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
    for _ in range(1000):
        s.sendto(frame, address)
    print("flooding", flush=True)
    while True:
        try:
            s.sendto(frame, address)
        except OSError:
            pass
"""


@pytest.mark.parametrize("how", ["deadline", "stop"])
def test_udp_server_stops_under_a_datagram_flood(how: str) -> None:
    # A second process sends datagrams as fast as it can, faster than the server handles them: the socket is
    # never empty. serve_for's deadline and stop() (what SIGINT and emulate --duration-s use) must still end it.
    server = UdpCabinetServer(make_cabinet())
    frames = {"wrong node": Packet(0xFF, 0x42, b"\x00S"), "E": command_packet(SimpleCommand(1, "E"))}
    flooders = [
        subprocess.Popen(
            [sys.executable, "-c", _FLOOD, str(server.address[1]), encode_compact(frame).hex()],
            stdout=subprocess.PIPE,
            text=True,
        )
        for frame in frames.values()
    ]
    serving: threading.Thread | None = None
    try:
        for flooder in flooders:
            assert flooder.stdout is not None and flooder.stdout.readline() == "flooding\n"
        if how == "deadline":
            serving = threading.Thread(target=server.serve_for, args=(0.2,), daemon=True)
        else:
            server.start()
            time.sleep(0.2)
            serving = threading.Thread(target=server.stop, daemon=True)
        serving.start()
        serving.join(timeout=5.0)  # a liveness bound, not a speed figure: before the fix it never ended
        stopped_while_flooded = not serving.is_alive() and all(f.poll() is None for f in flooders)
    finally:
        for flooder in flooders:
            flooder.kill()
            flooder.communicate()
        if serving is not None:
            serving.join()
        server.close()
    assert stopped_while_flooded and server.datagrams_received > 0


_PAUSED_SERVER = """
import json, sys
from pa10_tuning.emulator import Cabinet, CabinetSettings, InertiaPlant, UdpCabinetServer
cabinet = Cabinet(InertiaPlant([7.0, 7.0, 1.0, 1.0, 0.1, 0.05, 0.0058]), CabinetSettings(watchdog_s=float(sys.argv[1])))
handled = []  # (type letter, seq, cabinet time [s]) of every frame, in the order the cabinet handled them
handle_frame = cabinet.handle_frame
def recording(frame, form="compact", source=None):
    handled.append((chr(frame[3]), frame[2], cabinet.time_s))
    return handle_frame(frame, form, source)
cabinet.handle_frame = recording
server = UdpCabinetServer(cabinet)
server.start()
print(server.address[1], flush=True)
sys.stdin.readline()
server.stop()
stats = cabinet.stats_snapshot()
print(json.dumps({"trips": stats.watchdog_trips, "commands": dict(stats.commands), "state": cabinet.state.name,
                  "kernel_timestamps": server.kernel_timestamps, "handled": handled}), flush=True)
"""


@pytest.mark.skipif(not hasattr(signal, "SIGSTOP"), reason="needs SIGSTOP to pause the server's process")
def test_udp_watchdog_is_judged_on_arrival_times_when_the_server_stalls() -> None:
    # The controller keeps sending 'C' every 10 ms while the server's process is paused for 200 ms, 2.5 x the
    # watchdog: the datagrams queue up meanwhile, each stamped with its arrival. The server must not blame its
    # own stall on the controller (before the fix it advanced its clock to "now" before reading them: a trip),
    # and while it catches up it must apply each queued command at its arrival time, as a cabinet would have:
    # the cabinet's clock when it handled each 'C' follows the client's clock when it sent it (issue 19, §4).
    watchdog_s, pause_s = 0.08, 0.2
    server = subprocess.Popen(
        [sys.executable, "-c", _PAUSED_SERVER, str(watchdog_s)], cwd=REPOSITORY, env=_worktree_env(),
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert server.stdout is not None and server.stdin is not None
        address = ("127.0.0.1", int(server.stdout.readline()))
        sent = 0
        sent_at: dict[int, float] = {}  # seq -> client clock when sent [s]
        paused: list[int] = []  # the seqs sent while the server was stopped
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as client:
            started = time.perf_counter()
            client.sendto(encode_compact(command_packet(SimpleCommand(0, "S"))), address)

            def send_for(seconds: float) -> None:
                nonlocal sent
                until = time.perf_counter() + seconds
                while time.perf_counter() < until:
                    sent += 1
                    sent_at[sent] = time.perf_counter() - started
                    client.sendto(control_frame(sent), address)
                    time.sleep(0.01)

            send_for(0.2)
            os.kill(server.pid, signal.SIGSTOP)
            try:
                first = sent + 1
                send_for(pause_s)
                paused = list(range(first, sent + 1))
            finally:
                os.kill(server.pid, signal.SIGCONT)
            send_for(0.2)
            client.sendto(encode_compact(command_packet(SimpleCommand(1, "E"))), address)
            client.settimeout(5.0)
            while client.recv(_MAX_REPLY)[2:4] != b"\x01E":  # every queued datagram is handled once 'E' is
                pass
        server.stdin.write("\n")
        server.stdin.flush()
        result = json.loads(server.stdout.readline())
    finally:
        server.kill()
        server.wait()
    if not result["kernel_timestamps"]:
        pytest.skip("no kernel receive timestamps on this platform: the read time cannot see a stall")
    assert sent < 128  # seqs did not wrap: each names one frame
    assert result["commands"] == {"S": 1, "C": sent, "E": 1}
    assert result["trips"] == 0 and result["state"] == "STOP"
    handled = {seq: t for letter, seq, t in result["handled"] if letter == "C"}
    start = next(t for letter, _, t in result["handled"] if letter == "S")
    late = {seq: (handled[seq] - start) - sent_at[seq] for seq in sent_at}
    # Each 'C' reached the cabinet within a few ticks of when it was sent (the sender's own clock: it was sent on
    # time), those sent during the pause too; before the fix they all waited for the end of the pause (>= 100 ms).
    assert len(paused) >= 10
    assert max(abs(late[seq]) for seq in paused) < 0.01, {seq: late[seq] for seq in paused}
    assert max(abs(d) for d in late.values()) < 0.01


def test_udp_watchdog_trips_within_its_period_when_the_controller_stops_sending() -> None:
    # The other side of judging the controller on arrival times: a controller that really stops sending still trips
    # the watchdog, with no datagram to prompt the server, one watchdog period after its last 'C' (to the tick).
    from pa10_tuning.runtime import reply_alarm

    watchdog_s = 0.05
    cabinet = make_cabinet(watchdog_s=watchdog_s)
    handled: list[float] = []  # cabinet time [s] of every 'C' handled
    handle_frame = cabinet.handle_frame

    def recording(frame: bytes, form: str = "compact", source: object = None) -> bytes | None:
        if frame[3:4] == b"C":
            handled.append(cabinet.time_s)
        return handle_frame(frame, form, source)

    cabinet.handle_frame = recording  # type: ignore[method-assign]
    with UdpCabinetServer(cabinet) as server, UdpLink(server.address, timeout_s=1.0) as link:
        assert link.exchange(command_packet(SimpleCommand(0, "S"))) is not None
        for seq in range(1, 11):
            reply = link.exchange(command_packet(ControlCommand.from_arrays(seq, SERVO_ON, speed_counts=500)))
            assert reply is not None and reply_alarm(decode_reply(reply.data)) is None
            time.sleep(0.01)
        deadline = time.perf_counter() + 5.0  # a liveness bound: the trip comes from the serving loop alone
        while server.stats_snapshot().watchdog_trips == 0 and time.perf_counter() < deadline:
            time.sleep(0.005)
        stats = server.stats_snapshot()
        reply = link.exchange(command_packet(ControlCommand.from_arrays(11, SERVO_ON, speed_counts=500)))
    assert stats.watchdog_trips == 1 and stats.commands["C"] == 10
    tick = cabinet.drives.settings.velocity_period_s
    assert stats.watchdog_trip_times_s[0] - handled[9] == pytest.approx(watchdog_s, abs=2 * tick)
    assert reply is not None and "watchdog tripped" in (reply_alarm(decode_reply(reply.data)) or "")
    assert cabinet.state is CabinetState.ALARM


def _worktree_env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(REPOSITORY)}


def test_loopback_hosts() -> None:
    assert is_loopback_host("127.0.0.1") and is_loopback_host("127.0.0.2") and is_loopback_host("localhost")
    assert not is_loopback_host("0.0.0.0") and not is_loopback_host("192.0.2.1")
    with pytest.raises(errors.SettingsError, match=r"host = 'no such host\.invalid': expected an IPv4 address"):
        is_loopback_host("no such host.invalid")
