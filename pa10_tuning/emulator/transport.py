"""Transports between a controller and a :class:`~.cabinet.Cabinet`: in-process lockstep, and UDP in real time.

Both sides see one interface, :class:`Link`: ``exchange(packet) -> reply or None``, one request and at most one
reply, as on the real link (docs/arcnet.md §2.10).

Both work with either wire: they take the codec (:mod:`.codec`) from the cabinet (the UDP client is given it).

* :class:`LockstepLink`: deterministic and in-process. The packet is framed by the cabinet's codec (ARCNET:
  compact, page or raw form, §1; generic: the datagram), handed to :meth:`Cabinet.handle_frame`, and the
  reply unframed. Simulated time moves only with
  :meth:`LockstepLink.advance`: a simulation calls ``exchange`` once per controller period and
  ``advance(period)`` between exchanges.
* :class:`UdpCabinetServer` and :class:`UdpLink`: the cabinet served over UDP (ARCNET: compact datagrams
  ``[SID][DID] + data``; generic: docs/generic_cabinet.md §2), paced by the wall clock, for controllers that run as
  separate programs. The server binds the loopback interface unless told otherwise (:func:`is_loopback_host`): anyone
  who can send it a datagram can command the arm.
"""

from __future__ import annotations

import contextlib
import heapq
import ipaddress
import itertools
import math
import select
import socket
import struct
import sys
import threading
import time
from collections.abc import Callable, Iterator
from types import TracebackType
from typing import Protocol

from .cabinet import Cabinet, CabinetStats
from .codec import ARCNET_PA10, Codec
from .errors import SettingsError
from .protocol import Packet

Address = tuple[str, int]
_MAX_DATAGRAM = 65535
#: Datagrams handled in one pass before the server loop looks at its stop flag, its deadline and the replies
#: due again: a flood of datagrams cannot keep it from stopping (it also checks the flag before every datagram).
_DRAIN_BATCH = 64
#: SO_TIMESTAMPNS (kernel receive time of each datagram, struct timespec in CLOCK_REALTIME): 35 on Linux's
#: generic socket ABI; Python's socket module does not name it before 3.13 on every build.
_SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35 if sys.platform.startswith("linux") else None)
_TIMESPEC_FORMATS = {16: "qq", 8: "ii"}  # 64-bit and 32-bit struct timespec


def is_loopback_host(host: str) -> bool:
    """True when ``host`` (an IPv4 address or a name) resolves to the loopback network 127.0.0.0/8.

    Raises:
        SettingsError: The name does not resolve to an IPv4 address.
    """
    try:
        address = socket.gethostbyname(host)
    except (OSError, UnicodeError) as exc:
        raise SettingsError("host", host, f"an IPv4 address or a resolvable host name ({exc})") from exc
    return ipaddress.ip_address(address).is_loopback


class Link(Protocol):
    """A controller's view of the cabinet: one request, at most one reply."""

    def exchange(self, packet: Packet) -> Packet | None:
        """Send ``packet``; the cabinet's reply, or None when none came (dropped packet or timeout)."""
        ...


class LockstepLink:
    """In-process, deterministic link to a cabinet through one of its codec's byte forms.

    Args:
        cabinet: The cabinet.
        form: Byte form used on the way: on ARCNET ``"compact"`` (the default), ``"page"`` or ``"raw"`` (§1); on
            the generic wire ``"datagram"`` (the default and only one). None: the codec's default.
    """

    def __init__(self, cabinet: Cabinet, form: str | None = None) -> None:
        self._cabinet = cabinet
        self._codec = cabinet.codec
        self._form = self._codec.check_form(form)

    @property
    def cabinet(self) -> Cabinet:
        """The cabinet at the other end."""
        return self._cabinet

    @property
    def form(self) -> str:
        """The byte form in use."""
        return self._form

    @property
    def codec(self) -> Codec:
        """The cabinet's codec."""
        return self._codec

    @property
    def time_s(self) -> float:
        """The cabinet clock [s]."""
        return self._cabinet.time_s

    def exchange(self, packet: Packet) -> Packet | None:
        """Frame ``packet``, let the cabinet handle it at its current time, unframe the reply (None if dropped).

        Raises:
            ProtocolError: ``packet`` cannot be put in the byte form (for example no data byte).
        """
        codec, form = self._codec, self._form
        reply = self._cabinet.handle_frame(codec.frame(packet, form), form)
        return None if reply is None else codec.unframe(reply, form)

    def advance(self, duration_s: float) -> None:
        """Advance the cabinet's simulated time by ``duration_s`` [s] (:meth:`Cabinet.advance`)."""
        self._cabinet.advance(duration_s)


#: Largest number of drive ticks the server advances the cabinet by between two checks of its stop flag.
_CATCH_UP_TICKS = 250


class UdpCabinetServer:
    """Serves a cabinet over UDP, paced by the wall clock.

    While serving, a loop (a background thread after :meth:`start`, or the caller's thread in
    :meth:`serve_for`) receives datagrams of the cabinet's wire (ARCNET compact datagrams, or generic ones),
    advances the cabinet in whole drive ticks to the time each one *arrived* (the kernel's receive timestamp where the
    platform gives one, :attr:`kernel_timestamps`; else the time it was read), lets the cabinet handle it there, and
    sends the reply to the address it came from after ``cabinet.settings.reply_latency_s``. The cabinet's clock advances
    to "now" only once the socket has been found empty, so a stall of the server itself (a paused or late-scheduled
    process) does not look like a silent controller to the watchdog: the 'C' datagrams queued meanwhile are judged on
    their arrival times (docs/arcnet.md §2.11, §6.4). Each datagram is handled with its sender's address as ``source``,
    so the client whose 'S' started CONTROL holds the cabinet until its 'E' or a watchdog trip (§5.8).

    The cabinet must not be used by anyone else while it is served; read its counters through
    :meth:`stats_snapshot`, or directly after :meth:`stop`.

    Args:
        cabinet: The cabinet.
        host: Local IPv4 address to bind (loopback by default).
        port: UDP port; 0 picks a free one (see :attr:`address`).
        poll_interval_s: Longest wait for a datagram before the loop advances the cabinet [s].

    Raises:
        SettingsError: The address cannot be bound, or ``poll_interval_s`` is not positive.
    """

    def __init__(
        self, cabinet: Cabinet, host: str = "127.0.0.1", port: int = 0, *, poll_interval_s: float = 0.002
    ) -> None:
        if not (isinstance(poll_interval_s, int | float) and math.isfinite(poll_interval_s) and poll_interval_s > 0):
            raise SettingsError("poll_interval_s", poll_interval_s, "a positive time [s]")
        self._cabinet = cabinet
        self._poll_interval_s = float(poll_interval_s)
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._socket.bind((host, port))
        except OSError as exc:
            self._socket.close()
            raise SettingsError("address", (host, port), f"a free local UDP address ({exc.strerror})") from exc
        self._socket.setblocking(False)
        self._timestamps = _enable_timestamps(self._socket)
        self._lock = threading.Lock()
        self._stop_requested = threading.Event()
        self._thread: threading.Thread | None = None
        self._closed = False
        self._pending: list[tuple[float, int, bytes, Address]] = []
        self._order = itertools.count()
        self._datagrams = 0
        self._send_errors = 0
        self._receive_errors = 0

    @property
    def address(self) -> Address:
        """The bound (host, port), with the actual port when 0 was asked for."""
        host, port = self._socket.getsockname()[:2]
        return str(host), int(port)

    @property
    def cabinet(self) -> Cabinet:
        """The served cabinet."""
        return self._cabinet

    @property
    def running(self) -> bool:
        """True while the background thread serves."""
        return self._thread is not None and self._thread.is_alive()

    @property
    def datagrams_received(self) -> int:
        """Datagrams read from the socket."""
        return self._datagrams

    @property
    def send_errors(self) -> int:
        """Replies the socket refused to send."""
        return self._send_errors

    @property
    def receive_errors(self) -> int:
        """Errors the socket reported instead of a datagram."""
        return self._receive_errors

    @property
    def kernel_timestamps(self) -> bool:
        """True when datagrams carry the kernel's receive time (SO_TIMESTAMPNS); else their read time is used."""
        return self._timestamps

    @contextlib.contextmanager
    def locked(self) -> Iterator[Cabinet]:
        """The cabinet, held from the serving loop for the duration of a ``with`` block (to inject an alarm, for
        example); keep the block short: the loop waits meanwhile."""
        with self._lock:
            yield self._cabinet

    def stats_snapshot(self) -> CabinetStats:
        """The cabinet's counters, read safely while serving."""
        with self._lock:
            return self._cabinet.stats_snapshot()

    def start(self) -> None:
        """Serve in a background thread until :meth:`stop` (no effect if already serving)."""
        self._check_open()
        if self.running:
            return
        self._stop_requested.clear()
        self._thread = threading.Thread(target=self._serve, args=(None,), name="pa10-cabinet-udp", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the background thread (replies already computed are sent first)."""
        thread = self._thread
        if thread is not None:
            self._stop_requested.set()
            thread.join()
            self._thread = None

    def close(self) -> None:
        """Stop and release the socket."""
        self.stop()
        if not self._closed:
            self._closed = True
            self._socket.close()

    def serve_for(self, seconds: float) -> None:
        """Serve in the calling thread for ``seconds`` [s] of wall-clock time, then return."""
        self._check_open()
        if self.running:
            raise SettingsError("server", "running in the background", "a stopped server for serve_for()")
        if not (isinstance(seconds, int | float) and math.isfinite(seconds) and seconds >= 0):
            raise SettingsError("seconds", seconds, "a time >= 0 [s]")
        self._stop_requested.clear()
        self._serve(time.perf_counter() + seconds)

    def __enter__(self) -> UdpCabinetServer:
        self.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, traceback: TracebackType | None
    ) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise SettingsError("server", "closed", "an open server")

    def _serve(self, deadline: float | None) -> None:
        period_s = self._cabinet.drives.settings.velocity_period_s
        origin_s = time.perf_counter()
        with self._lock:
            origin_tick = self._cabinet.tick

        def catch_up(until: float) -> None:
            # in chunks of at most _CATCH_UP_TICKS, so that a stop request is honoured within one chunk even
            # when the engine runs slower than real time (a loaded machine, the reference engine)
            with self._lock:
                due = math.floor((until - origin_s) / period_s) - (self._cabinet.tick - origin_tick)
            while due > 0 and not self._stop_requested.is_set():
                step = min(due, _CATCH_UP_TICKS)
                with self._lock:
                    self._cabinet.advance_ticks(step)
                due -= step

        while not self._stop_requested.is_set():
            now = time.perf_counter()
            if deadline is not None and now >= deadline:
                break
            self._send_due(now)
            timeout = self._poll_interval_s
            if self._pending:
                timeout = min(timeout, self._pending[0][0] - now)
            if deadline is not None:
                timeout = min(timeout, deadline - now)
            select.select([self._socket], [], [], max(timeout, 0.0))
            self._drain(catch_up, deadline)
        self._send_due(math.inf)

    def _drain(self, catch_up: Callable[[float], None], deadline: float | None) -> None:
        """Handle up to :data:`_DRAIN_BATCH` queued datagrams, each at its arrival time; when the socket is found
        empty, advance the cabinet to the time just before that finding (no unread datagram arrived earlier)."""
        latency_s = self._cabinet.settings.reply_latency_s
        for _ in range(_DRAIN_BATCH):
            checked = time.perf_counter()
            if self._stop_requested.is_set() or (deadline is not None and checked >= deadline):
                return
            try:
                frame, sender, arrival = self._receive()
            except (BlockingIOError, InterruptedError):
                catch_up(checked)
                return
            except OSError:
                self._receive_errors += 1  # a pending socket error, consumed by the read: go on with the queue
                continue
            self._datagrams += 1
            catch_up(arrival)
            with self._lock:
                reply = self._cabinet.handle_frame(frame, None, sender)
            if reply is None:
                continue
            if latency_s > 0:
                heapq.heappush(self._pending, (arrival + latency_s, next(self._order), reply, sender))
            else:
                self._send(reply, sender)

    def _receive(self) -> tuple[bytes, Address, float]:
        """One datagram, its sender and its arrival time [s, perf_counter]: the kernel's receive timestamp
        when available, else now."""
        if not self._timestamps:
            frame, sender = self._socket.recvfrom(_MAX_DATAGRAM)
            return frame, sender, time.perf_counter()
        frame, ancillary, _, sender = self._socket.recvmsg(_MAX_DATAGRAM, socket.CMSG_SPACE(16))
        read_s, wall_s = time.perf_counter(), time.time()
        for level, kind, data in ancillary:
            form = _TIMESPEC_FORMATS.get(len(data))
            if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS and form is not None:
                seconds, nanoseconds = struct.unpack(form, data)
                age_s = wall_s - (seconds + nanoseconds * 1e-9)
                return frame, sender, read_s - max(0.0, age_s)  # a wall clock stepped back gives age 0
        return frame, sender, read_s

    def _send_due(self, now: float) -> None:
        while self._pending and self._pending[0][0] <= now:
            _, _, reply, sender = heapq.heappop(self._pending)
            self._send(reply, sender)

    def _send(self, reply: bytes, sender: Address) -> None:
        try:
            self._socket.sendto(reply, sender)
        except OSError:
            self._send_errors += 1


def _enable_timestamps(sock: socket.socket) -> bool:
    """Ask for the kernel's receive timestamp on every datagram (SO_TIMESTAMPNS); False where unsupported."""
    if _SO_TIMESTAMPNS is None or not hasattr(sock, "recvmsg"):
        return False
    try:
        sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
    except OSError:
        return False
    return True


class UdpLink:
    """The controller's end of :class:`UdpCabinetServer`: one datagram out, at most one back.

    Args:
        address: The server's (host, port).
        timeout_s: How long :meth:`exchange` waits for the reply [s].
        codec: The server's wire: :data:`~.codec.ARCNET_PA10` (default, compact datagrams) or a
            :class:`~.generic.GenericCodec` of the cabinet's axis count.

    Replies pair with requests by the codec's :meth:`~.codec.Codec.matches`: the echoed sequence byte and type
    letter (§2.10; on the generic wire a refusal of that sequence byte also answers). A reply that arrives after
    its exchange timed out, or that does not answer the request, is discarded (counted in
    :attr:`stale_replies`). An exchange the host refused (ICMP port unreachable: nothing listens at the address)
    counts as a timeout and in :attr:`refusals`.
    """

    def __init__(self, address: Address, timeout_s: float = 0.05, codec: Codec = ARCNET_PA10) -> None:
        self._codec = codec
        if not (isinstance(timeout_s, int | float) and math.isfinite(timeout_s) and timeout_s > 0):
            raise SettingsError("timeout_s", timeout_s, "a positive time [s]")
        self._timeout_s = float(timeout_s)
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._socket.connect(tuple(address))
        except OSError as exc:
            self._socket.close()
            raise SettingsError("address", address, f"a reachable (host, port) ({exc.strerror})") from exc
        self._socket.setblocking(False)
        self._stale = 0
        self._timeouts = 0
        self._refusals = 0

    @property
    def timeout_s(self) -> float:
        """Reply timeout [s]."""
        return self._timeout_s

    @property
    def codec(self) -> Codec:
        """The wire's codec."""
        return self._codec

    @property
    def stale_replies(self) -> int:
        """Late replies discarded before an exchange."""
        return self._stale

    @property
    def timeouts(self) -> int:
        """Exchanges that got no reply."""
        return self._timeouts

    @property
    def refusals(self) -> int:
        """Exchanges refused by the host: nothing listened at the address (also counted in :attr:`timeouts`)."""
        return self._refusals

    def exchange(self, packet: Packet, timeout_s: float | None = None) -> Packet | None:
        """Send ``packet`` as one datagram of the codec's wire; the unframed reply, or None after the timeout.

        Args:
            packet: The request.
            timeout_s: Wait for this exchange [s]; default :attr:`timeout_s`.

        Raises:
            ProtocolError: ``packet`` cannot be encoded, or the reply datagram is malformed.
        """
        wait_s = self._timeout_s if timeout_s is None else timeout_s
        if not (isinstance(wait_s, int | float) and math.isfinite(wait_s) and wait_s > 0):
            raise SettingsError("timeout_s", wait_s, "a positive time [s]")
        frame = self._codec.frame(packet)
        self._discard_stale()
        try:
            self._socket.send(frame)
        except ConnectionRefusedError:
            return self._refused()
        deadline = time.perf_counter() + wait_s
        while True:
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                return self._timed_out()
            readable, _, _ = select.select([self._socket], [], [], remaining)
            if not readable:
                continue
            try:
                frame = self._socket.recv(_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                continue
            except ConnectionRefusedError:
                return self._refused()
            reply = self._codec.unframe(frame)
            if not self._codec.matches(packet, reply):
                self._stale += 1  # A late answer to an earlier request: its seq or type differs (§2.10).
                continue
            return reply

    def close(self) -> None:
        """Release the socket."""
        self._socket.close()

    def __enter__(self) -> UdpLink:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, traceback: TracebackType | None
    ) -> None:
        self.close()

    def _discard_stale(self) -> None:
        while True:
            try:
                self._socket.recv(_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                return
            self._stale += 1

    def _timed_out(self) -> Packet | None:
        self._timeouts += 1
        return None

    def _refused(self) -> Packet | None:
        self._refusals += 1
        return self._timed_out()
