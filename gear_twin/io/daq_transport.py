"""Line transport from a rig's DAQ: a TCP client that reconnects, or a UDP listener.

:class:`DaqReceiver` runs in its own thread and hands buffers of **complete lines** (bytes,
each line ending in a newline, as many as one read gave: up to 1 MiB) to a callback. TCP:
the DAQ is the server (``host:port``); the receiver connects, reads, and after a
disconnect or a refused connection tries again every ``reconnect_s`` (counted in
``connects`` / ``disconnects`` / ``connect_failures``). UDP: the receiver binds
``host:port`` and takes each datagram as one or more lines, reading every datagram already
queued in one go; it accepts datagrams only from ``udp_source`` (an address, default
loopback ``127.0.0.1``, or ``any``) and, of those, only from the first sender's port while
that sender is alive (``udp_foreign`` / ``udp_other_source`` count the others; a sender
silent for ``stall_timeout_s`` may be replaced: ``udp_source_changes``). Datagrams the
kernel dropped because the socket buffer was full are counted in ``udp_dropped``
(``SO_RXQ_OVFL``).

:meth:`DaqReceiver.open` resolves the host and binds (UDP) in the caller's thread, so a bad
host or a port in use is a one-line :class:`~gear_twin.errors.ConfigError`;
``beyond_loopback`` says whether the socket is reachable from other machines (the node
warns). A stream that delivers no complete line for ``stall_timeout_s`` counts one
``stall`` (``stalled`` stays true until a line comes): a DAQ that trickles bytes without
newlines (a slowloris) or sends nothing is stalled. Every blocking call has a 0.1 s
timeout, so :meth:`DaqReceiver.stop` takes effect within about that.

Bounded memory: a partial line is kept until its newline arrives, at most
``max_line_bytes``; a longer line is discarded up to its newline and counted in
``overlong_lines`` (a 100 MB line costs one count, never 100 MB). A partial line pending
when a TCP connection drops is counted in ``truncated_lines`` and discarded. At stop the
TCP reader first reads what the kernel already holds (for up to ``drain_s``); what is
still queued then is reported in ``backlog_bytes`` (it is also updated after every read).
If the thread fails anyway (a bug, a callback error), it is restarted and counted in
``receiver_restarts``.
"""
from __future__ import annotations

import array
import fcntl
import ipaddress
import socket
import termios
import threading
import time
from dataclasses import asdict, dataclass
from typing import Any
from collections.abc import Callable

from gear_twin.errors import ConfigError

#: blocking-call timeout of the receiver thread (s): how fast stop() and stalls are seen
POLL_S = 0.1
TRANSPORTS = ('tcp', 'udp')
#: bytes read per call (TCP) / most bytes gathered from queued datagrams (UDP)
READ_BYTES = 1 << 20
#: Linux socket option reporting the datagrams dropped for a full receive buffer
SO_RXQ_OVFL = getattr(socket, 'SO_RXQ_OVFL', 40)


@dataclass
class LinkStats:
    """The link's state and counters (for diagnostics)."""

    transport: str = 'tcp'
    endpoint: str = ''
    connected: bool = False
    connects: int = 0
    disconnects: int = 0
    connect_failures: int = 0
    stalls: int = 0
    stalled: bool = False
    bytes: int = 0
    lines: int = 0
    truncated_lines: int = 0
    overlong_lines: int = 0
    backlog_bytes: int = 0
    udp_dropped: int = 0
    udp_foreign: int = 0
    udp_other_source: int = 0
    udp_source_changes: int = 0
    receiver_restarts: int = 0
    seconds_since_data: float = float('inf')
    last_error: str = ''

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _queued(sock: socket.socket) -> int:
    """Bytes waiting in the socket's receive queue (FIONREAD)."""
    buf = array.array('i', [0])
    try:
        fcntl.ioctl(sock.fileno(), termios.FIONREAD, buf)
    except OSError:
        return 0
    return int(buf[0])


class DaqReceiver:
    """Reads lines from a DAQ in a background thread (see the module docstring)."""

    def __init__(self, on_data: Callable[[bytes], None], *, transport: str = 'tcp',
                 host: str = '127.0.0.1', port: int = 5555, reconnect_s: float = 0.5,
                 stall_timeout_s: float = 1.0, max_line_bytes: int = 4096,
                 udp_source: str = '127.0.0.1', drain_s: float = 1.0,
                 on_reconnect: Callable[[], None] | None = None,
                 on_idle: Callable[[], None] | None = None) -> None:
        if transport not in TRANSPORTS:
            raise ConfigError(f"transport = {transport!r}: must be one of "
                              f"{', '.join(TRANSPORTS)}")
        if not 0 < int(port) < 65536:
            raise ConfigError(f"port = {port!r}: must be 1..65535")
        self._on_data = on_data
        self._on_reconnect = on_reconnect
        self._on_idle = on_idle
        self._transport = transport
        self._host = host
        self._addr = (host, int(port))
        self._reconnect_s = float(reconnect_s)
        self._stall_s = float(stall_timeout_s)
        self._max_line = int(max_line_bytes)
        self._drain_s = float(drain_s)
        self._source = udp_source.strip()
        self._source_ip = ''
        self._sock: socket.socket | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._last_rx = time.monotonic()
        self._discarding = False
        self.beyond_loopback = False
        self._opened = False
        self._stop_at = 0.0
        self._stats = LinkStats(transport=transport, endpoint=f'{host}:{int(port)}')
        self._thread = threading.Thread(target=self._run, name='daq-receiver', daemon=True)

    # ------------------------------------------------------------------ control
    def open(self) -> DaqReceiver:
        """Resolve the host (and the UDP source) and bind the UDP socket, here and now;
        a failure is a one-line ConfigError naming the parameter."""
        kind = socket.SOCK_STREAM if self._transport == 'tcp' else socket.SOCK_DGRAM
        try:
            info = socket.getaddrinfo(self._host, self._addr[1], socket.AF_INET, kind)
        except (OSError, UnicodeError) as exc:
            raise ConfigError(f'host = {self._host!r}: cannot resolve it '
                              f'({getattr(exc, "strerror", None) or exc})') from None
        self._opened = True
        ip = info[0][4][0]
        self._addr = (ip, self._addr[1])
        addr = ipaddress.ip_address(ip)
        self.beyond_loopback = not addr.is_loopback
        if self._transport == 'udp':
            if self._source.lower() != 'any':
                try:
                    self._source_ip = socket.getaddrinfo(self._source, None,
                                                         socket.AF_INET)[0][4][0]
                except (OSError, UnicodeError) as exc:
                    raise ConfigError(f'udp_source = {self._source!r}: cannot resolve it '
                                      f'({getattr(exc, "strerror", None) or exc})') from None
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
                try:
                    sock.setsockopt(socket.SOL_SOCKET, SO_RXQ_OVFL, 1)
                except OSError:
                    pass                      # not Linux: sequence numbers still count loss
                sock.bind(self._addr)
            except OSError as exc:
                sock.close()
                raise ConfigError(f'port = {self._addr[1]}: cannot bind udp '
                                  f'{self._host}:{self._addr[1]}: '
                                  f'{exc.strerror or exc}') from None
            sock.settimeout(POLL_S)
            self._sock = sock
        return self

    def start(self) -> DaqReceiver:
        if not self._opened:
            self.open()
        self._thread.start()
        return self

    def stop(self, timeout: float = 3.0) -> None:
        """Stop within about POLL_S (TCP: after reading, for up to ``drain_s``, what the
        kernel already holds)."""
        self._stop_at = time.monotonic()
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout)
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def stats(self) -> LinkStats:
        """A snapshot of the counters."""
        with self._lock:
            snap = LinkStats(**asdict(self._stats))
        snap.seconds_since_data = time.monotonic() - self._last_rx
        return snap

    # ------------------------------------------------------------------ thread
    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                if self._transport == 'tcp':
                    self._run_tcp()
                else:
                    self._run_udp()
                return
            except Exception as exc:
                with self._lock:
                    self._stats.receiver_restarts += 1
                    self._stats.last_error = f'receiver restarted: {type(exc).__name__}: {exc}'
                    self._stats.connected = self._transport == 'udp'
                self._pause(self._reconnect_s)

    def _run_tcp(self) -> None:
        first = self._stats.connects == 0
        while not self._stop.is_set():
            try:
                sock = socket.create_connection(self._addr, timeout=max(POLL_S, 1.0))
            except OSError as exc:
                self._note_error(f'connect {self._stats.endpoint}: {exc}', failure=True)
                self._pause(self._reconnect_s)
                continue
            with self._lock:
                self._stats.connected = True
                self._stats.connects += 1
            if not first and self._on_reconnect is not None:
                self._on_reconnect()
            first = False
            self._last_rx = time.monotonic()
            self._discarding = False
            sock.settimeout(POLL_S)
            pending = b''
            try:
                pending = self._read_tcp(sock)
            except OSError as exc:
                self._note_error(f'read {self._stats.endpoint}: {exc}')
            finally:
                backlog = _queued(sock)
                sock.close()
            with self._lock:
                self._stats.connected = False
                self._stats.backlog_bytes = backlog
                if pending:
                    self._stats.truncated_lines += 1
                if not self._stop.is_set():
                    self._stats.disconnects += 1
            if not self._stop.is_set():
                self._pause(self._reconnect_s)

    def _read_tcp(self, sock: socket.socket) -> bytes:
        """Read until the DAQ closes or stop(); then drain what the kernel holds."""
        pending = b''
        while True:
            if self._stop.is_set() and (_queued(sock) == 0 or
                                        time.monotonic() > self._stop_at + self._drain_s):
                return pending
            try:
                chunk = sock.recv(READ_BYTES)
            except TimeoutError:
                self._idle()
                continue
            if not chunk:
                return pending       # the DAQ closed the connection
            pending = self._deliver(pending, chunk)
            with self._lock:
                self._stats.backlog_bytes = _queued(sock)

    def _run_udp(self) -> None:
        sock = self._sock
        with self._lock:
            self._stats.connected = True
            self._stats.connects += 1
        sender = None
        sender_rx = 0.0
        space = socket.CMSG_SPACE(4)
        while not self._stop.is_set():
            try:
                data, anc, flags, addr = sock.recvmsg(65536, space)
            except TimeoutError:
                self._idle()
                continue
            parts: list[bytes] = []
            total = 0
            while True:
                self._note_overflow(anc)
                now = time.monotonic()
                if self._source_ip and addr[0] != self._source_ip:
                    with self._lock:
                        self._stats.udp_foreign += 1
                elif sender not in (None, addr) and now - sender_rx < self._stall_s:
                    with self._lock:
                        self._stats.udp_other_source += 1
                else:
                    if sender is not None and addr != sender:
                        with self._lock:
                            self._stats.udp_source_changes += 1
                        if self._on_reconnect is not None:
                            self._on_reconnect()
                    sender, sender_rx = addr, now
                    if flags & socket.MSG_TRUNC:
                        with self._lock:
                            self._stats.overlong_lines += 1
                    elif data:
                        parts.append(data if data.endswith(b'\n') else data + b'\n')
                        total += len(data)
                if total >= READ_BYTES:
                    break
                try:
                    data, anc, flags, addr = sock.recvmsg(65536, space, socket.MSG_DONTWAIT)
                except (TimeoutError, BlockingIOError):
                    break
            if parts:
                self._deliver(b'', b''.join(parts))
            else:
                self._idle()

    def _note_overflow(self, anc) -> None:
        for level, kind, payload in anc:
            if level == socket.SOL_SOCKET and kind == SO_RXQ_OVFL and len(payload) >= 4:
                with self._lock:
                    self._stats.udp_dropped = int.from_bytes(payload[:4], 'little')

    def _deliver(self, pending: bytes, chunk: bytes) -> bytes:
        """Hand the complete lines of ``pending + chunk`` on; return the incomplete tail
        (bounded: an overlong line is discarded up to its newline)."""
        n_new = len(chunk)
        if self._discarding:
            nl = chunk.find(b'\n')
            if nl < 0:
                chunk = b''
            else:
                chunk = chunk[nl + 1:]
                self._discarding = False
        buf = pending + chunk if pending else chunk
        cut = buf.rfind(b'\n') + 1
        lines, tail = buf[:cut], buf[cut:]
        if len(tail) > self._max_line:
            with self._lock:
                self._stats.overlong_lines += 1
            tail = b''
            self._discarding = True
        n_lines = lines.count(b'\n')
        with self._lock:
            self._stats.bytes += n_new
            self._stats.lines += n_lines
            if n_lines:
                self._stats.stalled = False
        if n_lines:
            self._last_rx = time.monotonic()
            self._on_data(lines)
        else:
            self._idle()           # bytes without a newline: a trickle is still a stall
        return tail

    def _pause(self, seconds: float) -> None:
        """Wait (stop ends it), with the idle callback every POLL_S (a pending block is
        still sent while the DAQ is away)."""
        end = time.monotonic() + seconds
        while not self._stop.is_set() and time.monotonic() < end:
            self._stop.wait(min(POLL_S, max(0.0, end - time.monotonic())))
            if self._on_idle is not None:
                self._on_idle()

    def _idle(self) -> None:
        if self._on_idle is not None:
            self._on_idle()
        if time.monotonic() - self._last_rx < self._stall_s:
            return
        with self._lock:
            if not self._stats.stalled:
                self._stats.stalled = True
                self._stats.stalls += 1

    def _note_error(self, text: str, *, failure: bool = False) -> None:
        with self._lock:
            self._stats.last_error = text
            if failure:
                self._stats.connect_failures += 1
