"""The DAQ transport of ``grating_bridge`` over real loopback sockets (no ROS).

* TCP: a DAQ that disconnects and comes back is reconnected and counted; a partial line at
  a disconnect is dropped (never delivered); a silent stream and a slowloris (bytes without
  a newline) both count a stall; a 100 MB line without newline costs one ``overlong``
  count and no valid line; a callback that fails restarts the receiver (counted) and the
  stream goes on; the kernel backlog left at stop is reported.
* UDP: datagrams of several lines; only the configured source address is accepted (a
  sender on 127.0.0.2 is counted ``udp_foreign``), a second sender port while the first is
  alive is counted ``udp_other_source``; a flood into a stalled receiver: the lines
  delivered plus the kernel's ``SO_RXQ_OVFL`` count equal the datagrams sent, exactly
  (the kernel reports the count with the first datagram queued after the drops).
* A bad host or a UDP port in use is a one-line ConfigError at open().
"""
from __future__ import annotations

import socket
import threading
import time

import pytest

from gear_twin.errors import ConfigError
from gear_twin.io.daq_transport import DaqReceiver
from reliability_helpers import free_port, wait_until


def _lines(got: list[str]):
    return lambda data: got.extend(data.decode().splitlines())


def test_tcp_reconnects_drops_the_partial_line_and_counts_a_stall():
    port = free_port()
    server = socket.create_server(('127.0.0.1', port))
    got: list[str] = []
    rx = DaqReceiver(_lines(got), host='127.0.0.1', port=port, reconnect_s=0.05,
                     stall_timeout_s=0.3).start()
    try:
        conn, _ = server.accept()
        conn.sendall(b'0.1,1,2\n0.2,1,2\n0.3,1')      # the last line is cut by the drop
        assert wait_until(lambda: len(got) == 2)
        conn.close()
        conn, _ = server.accept()                      # the receiver came back
        time.sleep(0.5)                                # silent: one stall
        assert wait_until(lambda: rx.stats().stalled)
        conn.sendall(b'0.4,1,2\n')
        assert wait_until(lambda: len(got) == 3 and not rx.stats().stalled)
        s = rx.stats()
        assert (s.connects, s.disconnects, s.truncated_lines, s.stalls) == (2, 1, 1, 1)
        assert got == ['0.1,1,2', '0.2,1,2', '0.4,1,2']
        conn.close()
    finally:
        rx.stop()
        server.close()
    assert not rx._thread.is_alive()


def test_slowloris_is_a_stall_and_a_100_mb_line_costs_one_count():
    port = free_port()
    server = socket.create_server(('127.0.0.1', port))
    got: list[str] = []
    rx = DaqReceiver(_lines(got), port=port, stall_timeout_s=0.3).start()
    try:
        conn, _ = server.accept()
        conn.sendall(b'0.1,1,2\n')
        for _ in range(10):                  # one byte every 0.06 s, never a newline
            conn.sendall(b'9')
            time.sleep(0.06)
        assert wait_until(lambda: rx.stats().stalled, 2.0), rx.stats()
        block = b'x' * (1 << 20)
        for _ in range(100):
            conn.sendall(block)
        conn.sendall(b'tail of the long line\n0.2,1,2\n0.3,1,2\n')
        assert wait_until(lambda: len(got) == 3, 30.0), got[-3:]
        s = rx.stats()
        assert got == ['0.1,1,2', '0.2,1,2', '0.3,1,2']
        assert s.overlong_lines == 1 and s.stalls == 1 and not s.stalled
        conn.close()
    finally:
        rx.stop()
        server.close()


def test_a_failing_callback_restarts_the_receiver_and_the_backlog_is_reported():
    port = free_port()
    server = socket.create_server(('127.0.0.1', port))
    got: list[str] = []
    gate = threading.Event()
    calls = []

    def on_data(data: bytes) -> None:
        calls.append(len(data))
        if len(calls) == 1:
            raise RuntimeError('a bug in the consumer')
        got.extend(data.decode().splitlines())
        gate.wait(5.0)                 # a consumer that cannot keep up

    rx = DaqReceiver(on_data, port=port, reconnect_s=0.05, drain_s=0.2).start()
    try:
        conn, _ = server.accept()
        conn.sendall(b'0.1,1,2\n')
        assert wait_until(lambda: rx.stats().receiver_restarts == 1)
        conn.close()
        conn, _ = server.accept()      # reconnected after the restart
        conn.sendall(b'0.2,1,2\n')
        assert wait_until(lambda: got == ['0.2,1,2'])
        conn.setblocking(False)
        sent = 0
        try:
            for _ in range(400):
                sent += conn.send(b'0.3,1,2\n' * 8192)
        except BlockingIOError:
            pass
        assert sent > 0
        threading.Timer(0.3, gate.set).start()
        rx.stop()
        s = rx.stats()
        assert 'RuntimeError' in s.last_error or s.receiver_restarts == 1
        assert s.backlog_bytes > 0, s    # left in the kernel at stop: reported
        conn.close()
    finally:
        gate.set()
        rx.stop()
        server.close()


def test_tcp_refused_connection_is_counted_and_retried():
    port = free_port()
    rx = DaqReceiver(lambda data: None, port=port, reconnect_s=0.02).start()
    try:
        assert wait_until(lambda: rx.stats().connect_failures >= 3)
        assert not rx.stats().connected and 'connect' in rx.stats().last_error
    finally:
        rx.stop()


def test_udp_datagrams_of_several_lines_from_the_allowed_source_only():
    port = free_port()
    got: list[str] = []
    rx = DaqReceiver(_lines(got), transport='udp', port=port, stall_timeout_s=5.0).start()
    try:
        assert wait_until(lambda: rx.stats().connected)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s, \
                socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as foreign, \
                socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as second:
            foreign.bind(('127.0.0.2', 0))
            s.sendto(b'0.1,1,2\n0.2,1,2\n', ('127.0.0.1', port))
            s.sendto(b'0.3,1,2', ('127.0.0.1', port))
            foreign.sendto(b'1e9,0,0\n', ('127.0.0.1', port))
            second.sendto(b'2e9,0,0\n', ('127.0.0.1', port))
            assert wait_until(lambda: rx.stats().udp_other_source == 1)
            s.sendto(b'0.4,1,2\n', ('127.0.0.1', port))
            assert wait_until(lambda: len(got) == 4)
        st = rx.stats()
        assert got == ['0.1,1,2', '0.2,1,2', '0.3,1,2', '0.4,1,2']
        assert (st.udp_foreign, st.udp_other_source) == (1, 1)
    finally:
        rx.stop()


def test_udp_flood_drops_are_counted_exactly():
    port = free_port()
    got: list[str] = []
    gate = threading.Event()

    def on_data(data: bytes) -> None:
        gate.wait(10.0)
        got.extend(data.decode().splitlines())

    rx = DaqReceiver(on_data, transport='udp', port=port, stall_timeout_s=30.0).start()
    n = 20000
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(b'0,0,0\n', ('127.0.0.1', port))
            time.sleep(0.2)                          # the receiver now blocks in on_data
            for k in range(1, n):
                s.sendto(f'{k},0,0\n'.encode(), ('127.0.0.1', port))
            gate.set()
            # the kernel reports its drop count with the next datagram queued after them
            assert wait_until(lambda: rx.stats().seconds_since_data < 0.5, 20.0)
            time.sleep(0.3)
            s.sendto(b'last,0,0\n', ('127.0.0.1', port))
        n += 1
        assert wait_until(lambda: len(got) + rx.stats().udp_dropped == n, 20.0), \
            (len(got), rx.stats().udp_dropped)
        assert got[-1] == 'last,0,0'
        got.pop()
        assert rx.stats().udp_dropped > 0          # the flood did overflow the buffer
        assert [int(g.split(',')[0]) for g in got] == sorted(int(g.split(',')[0]) for g in got)
    finally:
        gate.set()
        rx.stop()


def test_bad_host_and_port_in_use_are_one_line_errors():
    with pytest.raises(ConfigError, match=r"host = 'no-such-host\.invalid': cannot resolve"):
        DaqReceiver(lambda d: None, host='no-such-host.invalid').open()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(('127.0.0.1', 0))
        port = busy.getsockname()[1]
        with pytest.raises(ConfigError, match=f'port = {port}: cannot bind udp'):
            DaqReceiver(lambda d: None, transport='udp', port=port).open()
    with pytest.raises(ConfigError, match='udp_source'):
        DaqReceiver(lambda d: None, transport='udp', port=free_port(),
                    udp_source='no-such-host.invalid').open()
    rx = DaqReceiver(lambda d: None, transport='udp', host='0.0.0.0', port=free_port()).open()
    assert rx.beyond_loopback
    rx.stop()


def test_bad_transport_settings_name_the_key():
    with pytest.raises(ConfigError, match='transport'):
        DaqReceiver(lambda data: None, transport='serial')
    with pytest.raises(ConfigError, match='port'):
        DaqReceiver(lambda data: None, port=70000)
