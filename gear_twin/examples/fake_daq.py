"""A stand-in rig DAQ: streams grating lines with a known loaded transmission error.

Serves (TCP; one client at a time, a new client gets the stream from t = 0) or sends (UDP)
``t_s,pinion,gear`` lines at ``--rate-hz`` in real time, for ``grating_bridge`` tests and
for trying the real-rig path without a rig. The pinion turns at ``--speed-rpm``; the gear
angle carries an injected loaded transmission error of ``--lte-ptp-arcsec`` peak to peak at
the mesh order (paper Eq. 36 read backwards):

    φ1(t) = ω t,    φ2(t) = φ1(t)/i12 + (δ_pp/2) · sin(z1 φ1(t))

so the estimator's per-mesh-cycle peak-to-peak must come out as δ_pp. Angles are sent in
``--unit`` (``rad`` or ``counts`` with ``--counts-per-rev``, counters wrapping once per
revolution as a real counter card does); ``--seq`` adds a sequence-number column
(``seq,time,pinion,gear``). ``--bad-every N`` inserts one malformed line
after every N samples (the bridge must count them and go on).

Run it (it needs only the standard library, any Python >= 3.10 does; the bridge it feeds
runs with the project's venv, ``make setup``)::

    .venv/bin/python -m gear_twin.examples.fake_daq --port 5555 --rate-hz 10000 --duration-s 30
"""
from __future__ import annotations

import argparse
import math
import socket
import sys
import time

from gear_twin.units import ARCSEC, REV, rpm_to_rad_s

#: lines sent per write: 10 ms of samples at 10 kHz (real time is kept per batch)
BATCH_S = 0.01


def sample_lines(k0: int, k1: int, args: argparse.Namespace) -> str:
    """The text of samples k0 .. k1-1 (see the module docstring for the angles)."""
    z1, z2 = args.teeth
    omega = rpm_to_rad_s(args.speed_rpm)
    half = 0.5 * args.lte_ptp_arcsec * ARCSEC
    seq = getattr(args, 'seq', False)
    out = []
    for k in range(k0, k1):
        if seq:
            out.append(f'{k},')
        t = k / args.rate_hz
        phi1 = omega * t
        phi2 = phi1 * z1 / z2 + half * math.sin(z1 * phi1)
        if args.unit == 'counts':
            n = args.counts_per_rev
            out.append(f'{t:.9f},{round(phi1 / REV * n) % n},{round(phi2 / REV * n) % n}\n')
        else:
            out.append(f'{t:.9f},{phi1:.12f},{phi2:.12f}\n')
        if args.bad_every and (k + 1) % args.bad_every == 0:
            out.append('garbage,line\n')
    return ''.join(out)


def stream(send, args: argparse.Namespace) -> int:
    """Send the whole run through ``send(bytes)`` in real time; samples sent."""
    total = int(round(args.duration_s * args.rate_hz))
    per_batch = max(1, int(round(BATCH_S * args.rate_hz)))
    start = time.monotonic()
    send(f'# units: time=s pinion={args.unit} gear={args.unit}\n'
         f'{"seq," if getattr(args, "seq", False) else ""}time,pinion,gear\n'.encode())
    k = 0
    while k < total:
        k1 = min(total, k + per_batch)
        send(sample_lines(k, k1, args).encode())
        k = k1
        lag = k / args.rate_hz - (time.monotonic() - start)
        if lag > 0:
            time.sleep(lag)
    return total


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='fake_daq', description=__doc__.splitlines()[0])
    ap.add_argument('--transport', choices=('tcp', 'udp'), default='tcp')
    ap.add_argument('--host', default='127.0.0.1')
    ap.add_argument('--port', type=int, default=5555)
    ap.add_argument('--rate-hz', type=float, default=10000.0)
    ap.add_argument('--duration-s', type=float, default=30.0)
    ap.add_argument('--speed-rpm', type=float, default=14.0)
    ap.add_argument('--teeth', type=int, nargs=2, default=(22, 59))
    ap.add_argument('--lte-ptp-arcsec', type=float, default=6.0)
    ap.add_argument('--unit', choices=('rad', 'counts'), default='rad')
    ap.add_argument('--counts-per-rev', type=int, default=90000 * 4096)
    ap.add_argument('--bad-every', type=int, default=0)
    ap.add_argument('--seq', action='store_true', help='send the DAQ sequence number as '
                    'the first column (seq,time,pinion,gear)')
    ap.add_argument('--clients', type=int, default=1, help='TCP: serve this many clients '
                    'one after the other, then exit')
    args = ap.parse_args(argv)
    if args.transport == 'udp':
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        n = stream(lambda b: sock.sendto(b, (args.host, args.port)), args)
        print(f'fake_daq: sent {n} samples over udp', file=sys.stderr)
        return 0
    server = socket.create_server((args.host, args.port))
    print(f'fake_daq: listening on {args.host}:{args.port}', file=sys.stderr, flush=True)
    for _ in range(args.clients):
        conn, _addr = server.accept()
        with conn:
            try:
                n = stream(conn.sendall, args)
            except OSError as exc:
                print(f'fake_daq: client gone: {exc}', file=sys.stderr)
                continue
        print(f'fake_daq: sent {n} samples over tcp', file=sys.stderr, flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
