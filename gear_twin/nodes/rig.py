"""The whole twin graph in one process: ``gear-twin rig`` and :func:`run_scenario`.

One rclpy context, the six nodes (recorder, lte_estimator, optimizer, motor_torque,
gear_dynamics; no bag_player) in one executor (:func:`gear_twin.nodes.spin.make_executor`,
the events executor by default), real DDS between them (Fast DDS, loopback discovery).
Why one process: start-up is paid once (about a second instead of six), the run is
deterministic for a seed, and the result (rows, counts) comes back as Python objects;
the same nodes run as separate processes with ``ros2 run`` (docs/ros-graph.md) and the
flow control works the same across processes.

The scenarios (``lte-experiment``, ``sweep``, ``optimize``), their per-node parameters
and the result are defined in :mod:`gear_twin.core.rig.scenario`; this module starts the
graph, runs it until the optimizer is done, drains the recorder and fills the result.

Everything is recorded (``out``, default ``bags/<scenario>-<date>-<time>``).

Isolation: each run claims its own ROS domain (:func:`gear_twin.runtime.domain.claim_domain`:
``ROS_DOMAIN_ID`` or 0, the next free one if another run holds it), so two runs on one
host never record each other; the domain and a run id are written to the bag's metadata
(``gear_twin.ros_domain_id``, ``gear_twin.run_id``), and the recorder flags any sample
topic that still had more than one publisher (``gear_twin.mixed_sources``).

Stopping: a steady 50 ms timer completes a stop future when the experiment is done, the
``timeout_s`` has passed or SIGINT / SIGTERM arrived, and the executor spins until that
future, so a stop takes effect within a fraction of a second whatever the executor
(events or single-threaded) and however busy the graph is; after a signal or a timeout
the recorder gets at most :data:`STOP_DRAIN_S` to catch up before the bag is closed.

Example
-------
>>> from gear_twin.nodes.rig import run_scenario                      # doctest: +SKIP
>>> res = run_scenario('sweep', loads=[100, 300], schemes=['scheme4'])  # doctest: +SKIP
>>> [round(r['rms_accel_m_s2'], 3) for r in res.rows]                  # doctest: +SKIP
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any
from collections.abc import Callable, Mapping

import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.task import Future

from gear_twin.config import load_config
from gear_twin.core import checked
from gear_twin.core.contact import kernel_threads
from gear_twin.core.rig import (ScenarioResult, check_network_env, ltca_reference, merge_overrides,
                                row_line, scenario_parameters)
from gear_twin.errors import GearTwinError
from gear_twin.io import RECORDED_TOPICS, RUNUP
from gear_twin.nodes.gear_dynamics import GearDynamics
from gear_twin.nodes.lte_estimator import LteEstimatorNode
from gear_twin.nodes.motor_torque import MotorTorque
from gear_twin.nodes.optimizer import Optimizer
from gear_twin.nodes.recorder import Recorder
from gear_twin.nodes.qos import steady_clock
from gear_twin.nodes.spin import StopOnSignal, init_quietly, make_executor
from gear_twin.runtime.blas import BlasThreads
from gear_twin.runtime.domain import DOMAIN_VAR, claim_domain, parse_domain_id
from gear_twin.runtime.resources import config_path
from gear_twin.runtime.rosenv import ensure_localhost_discovery


class StdoutToStderr:
    """While the graph runs, file descriptor 1 points at stderr: DDS (Fast DDS) prints
    its errors on stdout, which would corrupt ``--json`` output; restored afterwards."""

    def __enter__(self) -> StdoutToStderr:
        sys.stdout.flush()
        self._saved = os.dup(1)
        os.dup2(2, 1)
        return self

    def __exit__(self, *exc: Any) -> None:
        sys.stdout.flush()
        os.dup2(self._saved, 1)
        os.close(self._saved)


def _run_scenario(scenario: str = 'sweep', *, out: str | Path | None = None,
                 config: str | Path | None = None, overwrite: bool = False,
                 params: Mapping[str, Mapping[str, Any]] | None = None,
                 params_file: str | Path | None = None, timeout_s: float = 900.0,
                 progress: Callable[[str], None] | None = None,
                 **scenario_kw: Any) -> ScenarioResult:
    """Run a scenario on the twin graph, record it, return the result (the graph's
    stdout goes to stderr meanwhile: :class:`StdoutToStderr`).

    Parameters
    ----------
    scenario : ``'lte-experiment'``, ``'sweep'`` or ``'optimize'``.
    out : bag directory (default ``bags/<scenario>-<date>-<time>``).
    config : gear_twin config YAML for every node (default: the embedded one).
    params : extra per-node parameter overrides, e.g.
        ``{'gear_dynamics': {'grating_seed': 7}}``.
    params_file : ROS 2 parameter file (default ``config/twin_params.yaml``).
    timeout_s : wall-clock bound of the experiment.
    progress : called with a one-line message per finished row.
    scenario_kw : see :func:`gear_twin.core.rig.scenario.scenario_parameters` (loads,
        speeds_rpm, schemes, modifications, steps_per_mesh, collect_periods,
        settle_periods, lte_revolutions, grating_error, grating_noise, ga_population,
        ga_generations, ga_backend).

    Raises GearTwinError for a bad argument (``timeout_s`` must be a finite number > 0),
    a discovery range other than LOCALHOST, a bad ``ROS_DOMAIN_ID``, or when ROS cannot
    start (an invalid parameter file, an unwritable ``ROS_LOG_DIR``).
    """
    check_network_env()
    if not (isinstance(timeout_s, (int, float)) and 0 < float(timeout_s) < float('inf')):
        raise GearTwinError(f'timeout = {timeout_s!r}: must be a finite number of seconds > 0')
    preferred = parse_domain_id(os.environ.get(DOMAIN_VAR))

    t_start = time.monotonic()
    cfg = checked(load_config(config))
    cfg_file = str(Path(config).resolve()) if config else ''
    overrides = merge_overrides(scenario_parameters(scenario, cfg, config_file=cfg_file,
                                                    **scenario_kw), params)
    if out is None:
        out = Path('bags') / time.strftime(f'{scenario}-%Y%m%d-%H%M%S')
    out = Path(out)
    overrides['recorder'].update(output=str(out), overwrite=bool(overwrite))
    if scenario == 'run-up':       # the drive-line blocks, flow-controlled; lz4: float
        # samples hardly compress, and zstd cost a tenth of the run's wall time
        overrides['recorder'].update(topics=list(RECORDED_TOPICS) + [RUNUP],
                                     flow_topics=[RUNUP], compression='lz4')
    pfile = Path(params_file) if params_file else config_path('twin_params.yaml')
    if not pfile.is_file():
        raise GearTwinError(f'parameter file {str(pfile)!r} not found')

    ensure_localhost_discovery()
    kernel_threads.one_thread_by_default()      # the graph's nodes share the cores

    def plist(d: Mapping[str, Any]) -> list:
        return [_parameter(Parameter, k, v) for k, v in d.items()]

    claim = claim_domain(preferred)
    ctx = Context()
    failure = init_quietly(lambda: rclpy.init(
        args=['--ros-args', '--params-file', str(pfile)], context=ctx,
        domain_id=claim.domain_id))
    if failure:
        claim.release()
        raise GearTwinError(f'cannot start ROS: {failure}')
    if progress is not None:
        progress(f'ROS domain {claim.domain_id}' + (
            f' (domain {claim.preferred} is held by another gear-twin rig run)'
            if claim.moved else ''))
    run_id = f'{os.getpid()}-{time.strftime("%Y%m%dT%H%M%S")}'
    stop = StopOnSignal()
    blas = BlasThreads()          # one OpenBLAS thread while the twin runs (see there)
    nodes: dict[str, Any] = {}
    executor = None
    error = ''
    timings: dict[str, float] = {}
    try:
        order = (('recorder', Recorder), ('lte_estimator', LteEstimatorNode),
                 ('optimizer', Optimizer), ('motor_torque', MotorTorque),
                 ('gear_dynamics', GearDynamics))
        for name, cls in order:
            try:
                nodes[name] = cls(context=ctx, parameter_overrides=plist(overrides[name]))
            except Exception as exc:  # rclpy raises for out-of-range parameter values
                if isinstance(exc, GearTwinError):
                    raise
                raise GearTwinError(f'{name}: {exc}') from None
        rec, opt, dyn = nodes['recorder'], nodes['optimizer'], nodes['gear_dynamics']
        executor = make_executor(ctx)
        for n in nodes.values():
            executor.add_node(n)
        timings['startup_s'] = time.monotonic() - t_start
        t_run = time.monotonic()
        deadline = t_run + float(timeout_s)
        seen = 0
        done = dyn.drive_line.done if dyn.drive_line is not None else opt.done
        stopper = Future()
        reason: list[str] = []

        def report_rows() -> None:
            nonlocal seen
            if progress is not None:
                rows = opt.rows
                while seen < len(rows):
                    progress(row_line(rows[seen]))
                    seen += 1

        def watch() -> None:
            if stopper.done():
                return
            if rec.fatal_error:          # the disk refused a write (full): stop now
                reason.append(rec.fatal_error)
                stopper.set_result(True)
                return
            if not done.done() and not stop.signal and time.monotonic() < deadline:
                return
            if not done.done() and not stop.signal:
                reason.append(f'timeout: the {scenario} scenario did not finish in '
                              f'{timeout_s:g} s')
            stopper.set_result(True)

        watcher = rec.create_timer(STOP_POLL_S, watch, clock=steady_clock())
        row_timer = rec.create_timer(0.5, report_rows, clock=steady_clock())
        while ctx.ok() and not stopper.done():
            executor.spin_until_future_complete(stopper, timeout_sec=STOP_POLL_S * 4)
            watch()
        rec.destroy_timer(watcher)
        rec.destroy_timer(row_timer)
        report_rows()
        error = reason[0] if reason else ''
        timings['run_s'] = time.monotonic() - t_run
        if stop.signal:
            error = error or f'interrupted ({stop.signal})'
        elif not ctx.ok():
            error = error or 'interrupted'
        if opt.error:
            error = error or opt.error
        # stop the producers, then let the recorder catch up with every published message
        if ctx.ok() and not rec.fatal_error:
            dyn.set_parameters([Parameter('paused', value=True)])
            t_drain = time.monotonic()
            limit = DRAIN_S if done.done() else STOP_DRAIN_S
            while time.monotonic() - t_drain < limit:
                pub = _published(nodes)
                if all(rec.counts.get(t, 0) >= pub.get(t, 0) for t in rec.counts):
                    break
                executor.spin_once(timeout_sec=0.05)
            timings['drain_s'] = time.monotonic() - t_drain
        published = _published(nodes)
        sim_s = dyn.drive_line.plant.time_s if dyn.drive_line is not None else dyn.plant.time_s
        timings['model_building_s'] = dyn.wall_building
        rows = [dyn.drive_line.summary()] if dyn.drive_line is not None else opt.rows
        if scenario == 'lte-experiment' and rows and 'error' not in rows[0]:
            rows[0].update(ltca_reference(cfg, cfg.lte_experiment.scheme,
                                          cfg.lte_experiment.torque))
        rec.custom_data.update({
            'gear_twin.scenario': scenario,
            'gear_twin.config.loader': cfg.source,
            'gear_twin.published_counts': json.dumps(published, sort_keys=True),
            'gear_twin.rows': json.dumps(rows, default=str),
            'gear_twin.ros_domain_id': str(claim.domain_id),
            'gear_twin.run_id': run_id,
        })
        recorded = rec.close()
        return ScenarioResult(
            scenario=scenario, bag=rec.bag, rows=rows, table=dict(opt.table),
            published={t: n for t, n in published.items() if n},
            recorded=dict(recorded), wall_s=time.monotonic() - t_start, sim_s=sim_s,
            ok=not error and not any('error' in r for r in rows), error=error,
            ga=opt.ga_result, lte=rows[0] if scenario == 'lte-experiment' and rows
            else None, timings=timings)
    finally:
        stop.restore()
        blas.restore()
        rec_node = nodes.get('recorder')
        if rec_node is not None:
            rec_node.close()
        if executor is not None:
            executor.shutdown()
        for n in nodes.values():
            try:
                n.destroy_node()
            except Exception:
                pass
        rclpy.try_shutdown(context=ctx)
        claim.release()


def run_scenario(*args: Any, **kwargs: Any) -> ScenarioResult:
    """:func:`_run_scenario` (same arguments) with the graph's stdout on stderr."""
    with StdoutToStderr():
        return _run_scenario(*args, **kwargs)


#: wall seconds between checks of the stop conditions (done, timeout, signal)
STOP_POLL_S = 0.05
#: wall seconds the recorder may take to catch up after a finished experiment
DRAIN_S = 20.0
#: ... and after a signal or a timeout (a stop must take effect within 2 s)
STOP_DRAIN_S = 1.0

#: array parameters of the nodes holding numbers (an empty list needs its type spelled out)
_DOUBLE_ARRAYS = {'modifications', 'loads_Nm', 'speeds_rpm', 'program_torques_Nm',
                  'program_speeds_rpm', 'program_dwell_s'}


def _parameter(Parameter, name: str, value: Any):
    """An rclpy Parameter; empty lists get the array type the node declares."""
    if isinstance(value, (list, tuple)):
        value = list(value)
        if not value:
            kind = Parameter.Type.DOUBLE_ARRAY if name in _DOUBLE_ARRAYS else \
                Parameter.Type.STRING_ARRAY
            return Parameter(name, kind, value)
        if name in _DOUBLE_ARRAYS and all(isinstance(v, (int, float)) and
                                          not isinstance(v, bool) for v in value):
            value = [float(v) for v in value]
    return Parameter(name, value=value)


def _published(nodes: Mapping[str, Any]) -> dict[str, int]:
    out: dict[str, int] = {}
    for n in nodes.values():
        for t, c in getattr(n, 'published', {}).items():
            out[t] = out.get(t, 0) + int(c)
    return out
