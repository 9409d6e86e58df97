"""The ``grating_bridge`` alone at real rates (part of ``gear-twin bench --only rig``).

For each rate (10, 20, 50 kHz by default) and each output path — ``block``
(``rig/gratings/block`` only) and ``samples`` (one message per sample on ``rig/gratings``
only) — the stand-in DAQ (``gear_twin.examples.fake_daq`` with its sequence column, RPN 886
counts, its own process) streams for ``duration_s`` to a fresh bridge process over TCP on
loopback. Reported per case:

* ``sent`` (lines the DAQ wrote), ``parsed`` (the bridge's ``accepted``), ``published``
  (samples the bridge published), ``lost`` = sent − published, ``gaps``;
* ``received`` (block path): samples a reliable subscriber in this process got, checked in
  order by sequence number (``received_in_order``); ``received_best_effort`` (per-sample
  path): what a best-effort Python subscriber (its own executor thread) got, which shows
  the subscriber's limit, not the bridge's;
* ``cpu_us_per_line``: the bridge **process** CPU time (user + system, from
  ``/proc/<pid>/stat``) from the DAQ's first line until the last sample was published,
  per line; ``cores`` the same CPU time over the wall time of the stream;
* ``backlog_left_bytes``: what the bridge's last log line reports still queued in the
  kernel after its drain at stop (published counts come from that line too);
* ``daq_wall_s``: how long the DAQ took (longer than ``duration_s`` when the bridge could
  not keep up and TCP back-pressure slowed the DAQ down);

and ``samples_vs_block_cpu_ratio_<rate>`` the per-sample path's CPU per line over the
block path's, measured in the same run. The graph side (processes, listeners) is
:mod:`gear_twin.nodes.bench_bridge`.
"""
from __future__ import annotations

from gear_twin.nodes import run_bridge_cases

#: default rates (Hz) and output paths
RATES = (10000, 20000, 50000)
PATHS = ('block', 'samples')


def run(duration_s: float = 60.0, rates=RATES, paths=PATHS) -> dict:
    """The bridge figures (module docstring), keys ``bridge_<path>_<k>khz_<figure>``."""
    out: dict = {'bridge_duration_s': float(duration_s)}
    cases = [(int(r), p) for r in rates for p in paths]
    for rate, path, res in run_bridge_cases(cases, duration_s):
        for k, v in res.items():
            out[f'bridge_{path}_{rate // 1000}khz_{k}'] = v
    if set(paths) >= {'block', 'samples'}:
        for rate in rates:
            k = int(rate) // 1000
            out[f'bridge_samples_vs_block_cpu_ratio_{k}khz'] = \
                out[f'bridge_samples_{k}khz_cpu_us_per_line'] / \
                max(1e-9, out[f'bridge_block_{k}khz_cpu_us_per_line'])
    return out
