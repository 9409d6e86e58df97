"""A bounded check that an address is a Dask scheduler, before ``distributed`` connects.

``distributed.Client(address, timeout=...)`` bounds the TCP connect but not the wait for
the scheduler's first message: pointed at an HTTP server or a peer that accepts and never
speaks, it waited over 600 s. :func:`probe_scheduler` opens the connection itself with a
connect deadline (:data:`CONNECT_TIMEOUT_S`) and waits at most
:data:`HANDSHAKE_TIMEOUT_S` for the scheduler's handshake. A Dask scheduler writes its
handshake as soon as it accepts (``distributed.comm``'s TCP framing: a little-endian
uint64 total length L, then the uint64 frame count n, then n uint64 frame lengths and the
msgpack frames), so the first 16 bytes must read 16 <= L <= :data:`MAX_HANDSHAKE_BYTES`
and 1 <= n <= :data:`MAX_HANDSHAKE_FRAMES`. Anything else is refused with one line
naming the address and what was (not) received. ``tls://`` addresses get the connect
check only (the TLS client speaks first).

>>> probe_scheduler("tcp://127.0.0.1:1", connect_timeout_s=0.5)
Traceback (most recent call last):
...
gear_twin.errors.GearTwinError: scheduler = tcp://127.0.0.1:1: cannot connect (Connection refused)
"""
from __future__ import annotations

import socket
import struct
import time

from gear_twin.errors import GearTwinError, short_repr

#: seconds allowed for the TCP connection to the scheduler
CONNECT_TIMEOUT_S = 5.0
#: seconds allowed for the scheduler's first message once connected
HANDSHAKE_TIMEOUT_S = 5.0
#: bounds of a plausible handshake message (bytes, frames)
MAX_HANDSHAKE_BYTES = 1 << 20
MAX_HANDSHAKE_FRAMES = 64
_HEADER = 16


def split_address(address: str) -> tuple[str, str, int]:
    """(protocol, host, port) of ``tcp://HOST:PORT`` / ``tls://HOST:PORT``."""
    text = str(address)
    proto, sep, rest = text.partition("://")
    host, colon, port = rest.rpartition(":")
    host = host.strip("[]")
    if not sep or proto not in ("tcp", "tls") or not colon or not host or \
            not port.isdigit() or not 0 < int(port) < 65536:
        raise GearTwinError("give the address as tcp://HOST:PORT", key="scheduler", value=text)
    return proto, host, int(port)


def probe_scheduler(address: str, connect_timeout_s: float | None = None,
                    handshake_timeout_s: float | None = None) -> float:
    """Check that ``address`` answers like a Dask scheduler; return the seconds it took
    (time limits default to :data:`CONNECT_TIMEOUT_S` / :data:`HANDSHAKE_TIMEOUT_S`).

    Raises :class:`~gear_twin.errors.GearTwinError` (``scheduler = ADDR: ...``) if the
    connection is refused or times out, or if the peer sends nothing, too little or
    something that is not a ``distributed`` handshake within the time limits.
    """
    proto, host, port = split_address(address)
    if connect_timeout_s is None:
        connect_timeout_s = CONNECT_TIMEOUT_S
    if handshake_timeout_s is None:
        handshake_timeout_s = HANDSHAKE_TIMEOUT_S
    t0 = time.monotonic()
    try:
        sock = socket.create_connection((host, port), timeout=connect_timeout_s)
    except TimeoutError:
        raise GearTwinError(f"no connection within {connect_timeout_s:g} s", key="scheduler",
                            value=address, shown=f"{address}") from None
    except OSError as exc:
        raise GearTwinError(f"cannot connect ({exc.strerror or type(exc).__name__})",
                            key="scheduler", value=address, shown=f"{address}") from None
    try:
        if proto == "tls":
            return time.monotonic() - t0
        data = b""
        deadline = time.monotonic() + handshake_timeout_s
        while len(data) < _HEADER:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            sock.settimeout(left)
            try:
                chunk = sock.recv(_HEADER - len(data))
            except TimeoutError:
                break
            except OSError as exc:
                raise GearTwinError("connection failed during the handshake "
                                    f"({exc.strerror or type(exc).__name__})", key="scheduler",
                                    value=address, shown=f"{address}") from None
            if not chunk:
                raise GearTwinError("the peer closed the connection without a handshake (not a "
                                    "Dask scheduler?)", key="scheduler", value=address,
                                    shown=f"{address}")
            data += chunk
        if len(data) < _HEADER:
            got = "nothing" if not data else f"only {len(data)} bytes"
            raise GearTwinError(f"connected, but {got} within {handshake_timeout_s:g} s "
                                "instead of a Dask scheduler's handshake (an HTTP server or a "
                                "silent peer?)", key="scheduler", value=address,
                                shown=f"{address}")
        total, frames = struct.unpack("<QQ", data)
        if not (_HEADER <= total <= MAX_HANDSHAKE_BYTES and 1 <= frames <= MAX_HANDSHAKE_FRAMES):
            raise GearTwinError("the peer is not a Dask scheduler (it sent "
                                f"{short_repr(data)})", key="scheduler", value=address,
                                shown=f"{address}")
        return time.monotonic() - t0
    finally:
        sock.close()
