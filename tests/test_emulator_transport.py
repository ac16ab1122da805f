"""Transports: the deterministic lockstep link in every byte form, and the real-time UDP server and link.

The UDP tests run on 127.0.0.1 with a port picked by the system and last well under a second; they assert
what was exchanged (seq and type echoed, counters), never how fast.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from pa10_tuning.emulator import errors
from pa10_tuning.emulator.cabinet import Cabinet, CabinetSettings, CabinetState
from pa10_tuning.emulator.plant import InertiaPlant
from pa10_tuning.emulator.protocol import (
    SERVO_ON,
    ControlCommand,
    ControlReply,
    Packet,
    SimpleCommand,
    SimpleReply,
    command_packet,
    decode_reply,
)
from pa10_tuning.emulator.transport import Link, LockstepLink, UdpCabinetServer, UdpLink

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
