"""Benchmarks of the bag writers and the CSV import (no ROS needed).

* **recorder path** — what the ``recorder`` node does per received ``/rig/gratings``
  message: ``BagWriter.write(topic, stamp, cdr_bytes)`` of a serialized
  ``sensor_msgs/JointState`` (two joints, position + velocity + effort), zstd
  chunks of 1 MiB, one ``flush()`` per 10 000 messages (the recorder flushes once a
  second). Measured side by side in one run for the two engines: the ``mcap`` library's
  ``Writer`` (``engine='mcap'``, what the recorder uses) and gear_twin's
  :class:`~gear_twin.io.bag.mcap_stream.McapStream` (``engine='lean'``); per engine the
  median over ``repeats`` of the µs per message and the messages per second, and their
  ratio. The goal of issue 11 is ≥ 50 000 recorded gratings per second.
* **bulk path** — ``BagWriter.write_many`` of the same messages (``engine='lean'``, what
  ``import-csv`` uses) in µs per message.
* **import-csv, 1 M rows** — a generated 1 000 000-row log (10 kHz, five columns, ~52 MB)
  read by :func:`gear_twin.io.csv_import.read_csv` and written by
  :func:`gear_twin.io.measured_bag.write_bag`: seconds for each and the total (the goal of
  issue 11 is ≤ 5 s), the CPU seconds the import took (its wall time on an idle machine:
  it is single-threaded), plus ``numpy.loadtxt`` of the same file as the reference reader.

Run: ``gear-twin bench --only bag_io`` (or ``python -m gear_twin.benchmarks.bag_io``).
Absolute times on the shared 2-core machine follow its load (reported as
``load_average``); the ratios of one run are the robust figures.
"""
from __future__ import annotations

import json
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from gear_twin.io import GRATINGS, GRATING_NAMES, TOPIC_TYPES, read_csv, write_bag
from gear_twin.io.bag import BagWriter, joint_state, serialize
from gear_twin.units import US

#: messages per recorder-path run, rows of the import benchmark
N_MESSAGES = 100_000
N_ROWS = 1_000_000


def _payload() -> bytes:
    return serialize(joint_state(0, GRATING_NAMES, position=(1.0, 2.0),
                                 velocity=(3.0, 4.0), effort=(5.0, 6.0)))


def recorder_path_us(folder: Path, engine: str, n: int = N_MESSAGES) -> float:
    """µs per message of ``BagWriter.write`` as the recorder calls it."""
    data = _payload()
    path = folder / f'rec-{engine}'
    shutil.rmtree(path, ignore_errors=True)
    w = BagWriter(path, engine=engine)
    w.add_topic(GRATINGS, TOPIC_TYPES[GRATINGS])
    write = w.write
    t0 = time.perf_counter()
    for i in range(n):
        write(GRATINGS, i * 100_000, data)
        if i % 10_000 == 9_999:
            w.flush()
    w.close()
    dt = time.perf_counter() - t0
    shutil.rmtree(path, ignore_errors=True)
    return dt / n / US


def bulk_path_us(folder: Path, n: int = N_MESSAGES) -> float:
    """µs per message of ``BagWriter.write_many`` (lean engine)."""
    datas = [_payload()] * n
    path = folder / 'bulk'
    shutil.rmtree(path, ignore_errors=True)
    w = BagWriter(path, engine='lean')
    w.add_topic(GRATINGS, TOPIC_TYPES[GRATINGS])
    t0 = time.perf_counter()
    w.write_many([GRATINGS], np.zeros(n, dtype=np.int64),
                 np.arange(n, dtype=np.int64) * 100_000, datas)
    w.close()
    dt = time.perf_counter() - t0
    shutil.rmtree(path, ignore_errors=True)
    return dt / n / US


def write_log_csv(path: Path, n: int = N_ROWS) -> None:
    """A grating log of ``n`` rows at 10 kHz (14 rpm, 22/59 teeth, a small mesh ripple)."""
    t = np.arange(n) * 1e-4
    pinion = np.degrees(t * 1.466) + 1e-3 * np.sin(t * 32.3)
    gear = pinion * 22 / 59
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write('# gear_twin grating log\n# units: time=s pinion=deg gear=deg '
                 'torque=N*m speed=rpm\n# teeth: 22 59\ntime,pinion,gear,torque,speed\n')
        np.savetxt(fh, np.column_stack([t, pinion, gear, 100 + 0.1 * np.sin(t), 14 + 0 * t]),
                   fmt=['%.6f', '%.8f', '%.8f', '%.2f', '%.4f'], delimiter=',')


def import_seconds(folder: Path, csv: Path) -> dict:
    """Seconds to read and to write the log (one run), the CPU seconds of both (user +
    system of this process: what the wall time is on an idle machine, the import being
    single-threaded), and numpy.loadtxt's read."""
    c0 = time.process_time()
    t0 = time.perf_counter()
    log = read_csv(csv)
    t1 = time.perf_counter()
    out = folder / 'imported'
    shutil.rmtree(out, ignore_errors=True)
    res = write_bag(log, out)
    t2 = time.perf_counter()
    cpu = time.process_time() - c0
    np.loadtxt(csv, delimiter=',', comments='#', skiprows=4)
    t3 = time.perf_counter()
    shutil.rmtree(out, ignore_errors=True)
    return {'read_s': t1 - t0, 'write_s': t2 - t1, 'total_s': t2 - t0, 'cpu_s': cpu,
            'loadtxt_s': t3 - t2, 'messages': sum(res['messages'].values())}


def run(repeats: int = 3) -> dict:
    """The figures of the module docstring (medians over ``repeats``)."""
    repeats = max(1, int(repeats))
    tmp = Path(tempfile.mkdtemp(prefix='gear_twin_bench_io_'))
    try:
        out: dict = {'load_average': os.getloadavg()[0], 'messages_per_run': N_MESSAGES,
                     'payload_bytes': len(_payload())}
        per = {'mcap': [], 'lean': []}
        bulk = []
        for _ in range(repeats):        # interleaved: both engines see the same load
            for engine in per:
                per[engine].append(recorder_path_us(tmp, engine))
            bulk.append(bulk_path_us(tmp))
        for engine, vals in per.items():
            us = statistics.median(vals)
            out[f'recorder_{engine}_us_per_msg'] = us
            out[f'recorder_{engine}_msgs_per_s'] = 1.0 / (us * US)
        out['recorder_mcap_over_lean'] = (out['recorder_mcap_us_per_msg'] /
                                          out['recorder_lean_us_per_msg'])
        out['bulk_lean_us_per_msg'] = statistics.median(bulk)
        csv = tmp / 'log_1M.csv'
        write_log_csv(csv)
        out['import_rows'] = N_ROWS
        out['import_csv_bytes'] = csv.stat().st_size
        runs = [import_seconds(tmp, csv) for _ in range(max(1, repeats // 3))]
        for key in ('read_s', 'write_s', 'total_s', 'cpu_s', 'loadtxt_s'):
            out[f'import_{key}'] = statistics.median(r[key] for r in runs)
        out['import_rows_per_s'] = N_ROWS / out['import_total_s']
        out['load_average_after'] = os.getloadavg()[0]
        return out
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == '__main__':  # pragma: no cover
    print(json.dumps(run(), indent=2))
