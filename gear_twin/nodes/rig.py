"""The whole twin graph in one process: ``gear-twin rig`` and :func:`run_scenario`.

One rclpy context, the six nodes (recorder, lte_estimator, optimizer, motor_torque,
gear_dynamics; no bag_player) in one executor (:func:`gear_twin.nodes.spin.make_executor`,
the events executor by default), real DDS between them (Fast DDS, loopback discovery).
Why one process: start-up is paid once (about a second instead of six), the run is
deterministic for a seed, and the result (rows, counts) comes back as Python objects;
the same nodes run as separate processes with ``ros2 run`` (docs/ros-graph.md) and the
flow control works the same across processes.

Scenarios
---------
``lte-experiment``
    Section 3.1: ``cfg.lte_experiment`` (100 N·m, 14 rpm, scheme 1), the gratings on,
    ``lte_revolutions`` gear revolutions; the row carries the estimator's LTE summary and
    the core LTCA peak-to-peak (``ltca_ptp_arcsec``) for comparison.
``sweep``
    Section 3.2 / Table 4: ``schemes`` (default the config's four + unmodified) and
    ``modifications`` ((a, b) pairs) × ``loads`` × ``speeds_rpm`` (default
    ``cfg.operating``); per row the twin's RMS acceleration next to the core's
    harmonic-balance value.
``optimize``
    The GA (:func:`gear_twin.core.optimize.ga.optimize`) over the loads × speeds, then its optimum
    and the unmodified pair swept on the twin.

Everything is recorded (``out``, default ``bags/<scenario>-<date>-<time>``).

Example
-------
>>> from gear_twin.nodes.rig import run_scenario                      # doctest: +SKIP
>>> res = run_scenario('sweep', loads=[100, 300], schemes=['scheme4'])  # doctest: +SKIP
>>> [round(r['rms_accel_m_s2'], 3) for r in res.rows]                  # doctest: +SKIP
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter

from gear_twin.config.loader import load_config
from gear_twin.core.contact.ltca import solve
from gear_twin.core.contact.tvms import compliance_for, gaps_for
from gear_twin.core.flank.modification import Modification
from gear_twin.core.geometry import GearGeometry
from gear_twin.errors import GearTwinError
from gear_twin.io import topics as T
from gear_twin.nodes.gear_dynamics import GearDynamics
from gear_twin.nodes.lte_estimator import LteEstimatorNode
from gear_twin.nodes.motor_torque import MotorTorque
from gear_twin.nodes.optimizer import Optimizer
from gear_twin.nodes.recorder import Recorder
from gear_twin.nodes.spin import StopOnSignal, make_executor
from gear_twin.runtime.blas import BlasThreads
from gear_twin.runtime.resources import config_path
from gear_twin.runtime.rosenv import (
    DEFAULT_DISCOVERY_RANGE,
    DISCOVERY_RANGE_VAR,
    ensure_localhost_discovery,
)

SCENARIOS = ('lte-experiment', 'sweep', 'optimize')
MODE = {'lte-experiment': 'lte', 'sweep': 'sweep', 'optimize': 'optimize'}


def check_network_env() -> None:
    """Refuse (GearTwinError, one line) unless ROS_AUTOMATIC_DISCOVERY_RANGE is unset or
    LOCALHOST: the twin must never announce itself beyond this machine (DESIGN.md §8)."""

    value = os.environ.get(DISCOVERY_RANGE_VAR, '')
    if value and value != DEFAULT_DISCOVERY_RANGE:
        raise GearTwinError(f'{DISCOVERY_RANGE_VAR}={value}: the twin only runs with '
                            f'DDS discovery on this host (unset it or set it to '
                            f'{DEFAULT_DISCOVERY_RANGE})')


@dataclass
class ScenarioResult:
    """What a run produced. Counts are per topic; ``lost`` = published − recorded for
    the recorded topics (zero when nothing was lost)."""

    scenario: str
    bag: Path
    rows: list[dict[str, Any]]
    table: dict[str, Any]
    published: dict[str, int]
    recorded: dict[str, int]
    wall_s: float
    sim_s: float
    ok: bool
    error: str = ''
    ga: dict[str, Any] | None = None
    lte: dict[str, Any] | None = None
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def lost(self) -> dict[str, int]:
        return {t: self.published.get(t, 0) - n for t, n in self.recorded.items()
                if self.published.get(t, 0) != n}

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second of the experiment (start-up excluded)."""
        run = self.timings.get('run_s', self.wall_s)
        return self.sim_s / run if run > 0 else math.nan

    @property
    def recorded_per_s(self) -> float:
        """Messages recorded per wall second of the experiment."""
        run = self.timings.get('run_s', self.wall_s)
        return sum(self.recorded.values()) / run if run > 0 else math.nan

    @property
    def sustained_per_s(self) -> float:
        """Messages recorded per wall second while the twin ran, i.e. without the time
        gear_dynamics spent rebuilding TVMS / transition matrices at each change."""
        run = self.timings.get('run_s', self.wall_s) - self.timings.get('model_building_s', 0)
        return sum(self.recorded.values()) / run if run > 0 else math.nan

    def as_dict(self) -> dict[str, Any]:
        return {'scenario': self.scenario, 'bag': str(self.bag), 'ok': self.ok,
                'error': self.error, 'rows': self.rows, 'table': self.table,
                'lte': self.lte, 'ga': self.ga, 'published': self.published,
                'recorded': self.recorded, 'lost': self.lost, 'wall_s': self.wall_s,
                'sim_s': self.sim_s, 'real_time_factor': self.real_time_factor,
                'recorded_messages_per_s': self.recorded_per_s,
                'sustained_messages_per_s': self.sustained_per_s, 'timings': self.timings}


def scenario_parameters(scenario: str, cfg, *, loads: Sequence[float] | None = None,
                        speeds_rpm: Sequence[float] | None = None,
                        schemes: Sequence[str] | None = None,
                        modifications: Sequence[tuple[float, float]] | None = None,
                        steps_per_mesh: int | None = None,
                        collect_periods: int | None = None,
                        settle_periods: int | None = None,
                        lte_revolutions: float | None = None,
                        grating_error: bool = True, grating_noise: bool = True,
                        ga_population: int | None = None,
                        ga_generations: int | None = None,
                        ga_backend: str | None = None,
                        config_file: str | None = None) -> dict[str, dict[str, Any]]:
    """Per-node parameter overrides of a scenario (merged over config/twin_params.yaml)."""
    if scenario not in SCENARIOS:
        raise GearTwinError(f'scenario {scenario!r}: must be one of {", ".join(SCENARIOS)}')
    lte = cfg.lte_experiment
    loads = [float(x) for x in (loads if loads is not None else cfg.operating.loads)]
    speeds = [float(x) for x in (speeds_rpm if speeds_rpm is not None
                                 else cfg.operating.speeds_rpm)]
    if not loads or not speeds:
        raise GearTwinError('loads and speeds must not be empty')
    for v in loads:
        if not (0 < v <= 2000):
            raise GearTwinError(f'load {v:g} N m: must be in (0, 2000]')
    for v in speeds:
        if not (0 < v <= 8500):
            raise GearTwinError(f'speed {v:g} rpm: must be in (0, 8500]')
    names = list(schemes) if schemes is not None else \
        ([s.name for s in cfg.schemes] + ['unmodified'] if not modifications else [])
    for n in names:
        cfg.scheme(n)             # ConfigError names an unknown scheme
    flat: list[float] = []
    for pair in modifications or ():
        a, b = (float(x) for x in pair)
        flat += [a, b]
    common = {'config_file': config_file or ''}
    dyn: dict[str, Any] = dict(common, grating_error=bool(grating_error),
                               grating_noise=bool(grating_noise))
    if steps_per_mesh is not None:
        dyn['steps_per_mesh'] = int(steps_per_mesh)
    opt: dict[str, Any] = dict(common, mode=MODE[scenario], autostart=True)
    motor: dict[str, Any] = dict(common)
    if scenario == 'lte-experiment':
        dyn.update(scheme=lte.scheme)
        motor.update(torque_Nm=lte.torque, speed_rpm=lte.speed_rpm)
        opt.update(lte_scheme=lte.scheme, lte_torque_Nm=lte.torque,
                   lte_speed_rpm=lte.speed_rpm,
                   lte_revolutions=float(lte_revolutions or 1.0),
                   settle_periods=int(settle_periods if settle_periods is not None else 2),
                   settle_window=1, settle_tol=1e-3)
    else:
        if names:
            dyn.update(scheme=names[0])
        else:
            dyn.update(scheme='', modification_a=flat[0], modification_b=flat[1])
        motor.update(torque_Nm=loads[0], speed_rpm=speeds[0])
        opt.update(schemes=names, modifications=flat, loads_Nm=loads, speeds_rpm=speeds)
        if collect_periods is not None:
            opt['collect_periods'] = int(collect_periods)
        if settle_periods is not None:
            opt['settle_periods'] = int(settle_periods)
        if scenario == 'optimize':
            if ga_population is not None:
                opt['ga_population'] = int(ga_population)
            if ga_generations is not None:
                opt['ga_generations'] = int(ga_generations)
            if ga_backend is not None:
                opt['ga_backend'] = ga_backend
    est = dict(common)
    return {'gear_dynamics': dyn, 'motor_torque': motor, 'optimizer': opt,
            'lte_estimator': est, 'recorder': {}}


def _merge(base: dict[str, dict[str, Any]], extra: Mapping[str, Mapping[str, Any]] | None):
    out = {k: dict(v) for k, v in base.items()}
    for node, vals in (extra or {}).items():
        if node not in out:
            raise GearTwinError(f'params: unknown node {node!r}; nodes: {", ".join(out)}')
        out[node].update(vals)
    return out


def _ltca_reference(cfg, scheme: str, torque: float) -> dict[str, float]:
    """The core LTCA LTE of the scheme at the torque (what the estimator must match)."""

    geo = GearGeometry.from_config(cfg)
    s = cfg.scheme(scheme)
    comp = compliance_for(cfg, geo)
    res = solve(comp, gaps_for(cfg, geo, Modification(s.a, s.b), comp), float(torque))
    return {'ltca_ptp_arcsec': res.lte_ptp_arcsec, 'ltca_mean_arcsec': res.lte_mean_arcsec}


def run_scenario(scenario: str = 'sweep', *, out: str | Path | None = None,
                 config: str | Path | None = None, overwrite: bool = False,
                 params: Mapping[str, Mapping[str, Any]] | None = None,
                 params_file: str | Path | None = None, timeout_s: float = 900.0,
                 progress: Callable[[str], None] | None = None,
                 **scenario_kw: Any) -> ScenarioResult:
    """Run a scenario on the twin graph, record it, return the result.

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
    scenario_kw : see :func:`scenario_parameters` (loads, speeds_rpm, schemes,
        modifications, steps_per_mesh, collect_periods, settle_periods,
        lte_revolutions, grating_error, grating_noise, ga_population, ga_generations,
        ga_backend).

    Raises GearTwinError for a bad argument or a discovery range other than LOCALHOST.
    """
    check_network_env()

    t_start = time.monotonic()
    cfg = load_config(config)
    cfg_file = str(Path(config).resolve()) if config else ''
    overrides = _merge(scenario_parameters(scenario, cfg, config_file=cfg_file,
                                           **scenario_kw), params)
    if out is None:
        out = Path('bags') / time.strftime(f'{scenario}-%Y%m%d-%H%M%S')
    out = Path(out)
    overrides['recorder'].update(output=str(out), overwrite=bool(overwrite))
    pfile = Path(params_file) if params_file else config_path('twin_params.yaml')
    if not pfile.is_file():
        raise GearTwinError(f'parameter file {str(pfile)!r} not found')

    ensure_localhost_discovery()



    def plist(d: Mapping[str, Any]) -> list:
        return [_parameter(Parameter, k, v) for k, v in d.items()]

    ctx = Context()
    rclpy.init(args=['--ros-args', '--params-file', str(pfile)], context=ctx)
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
        done = opt.done
        while ctx.ok() and not done.done() and not stop.signal:
            left = deadline - time.monotonic()
            if left <= 0:
                error = f'timeout: the {scenario} scenario did not finish in {timeout_s:g} s'
                break
            executor.spin_until_future_complete(done, timeout_sec=min(1.0, left))
            if progress is not None:
                while seen < len(opt.rows):
                    progress(_row_line(opt.rows[seen]))
                    seen += 1
        if progress is not None:
            while seen < len(opt.rows):
                progress(_row_line(opt.rows[seen]))
                seen += 1
        timings['run_s'] = time.monotonic() - t_run
        if stop.signal:
            error = error or f'interrupted ({stop.signal})'
        elif not ctx.ok():
            error = error or 'interrupted'
        if opt.error:
            error = error or opt.error
        # stop the producers, then let the recorder catch up with every published message
        if ctx.ok():
            dyn.set_parameters([Parameter('paused', value=True)])
            t_drain = time.monotonic()
            while time.monotonic() - t_drain < 20.0:
                pub = _published(nodes)
                if all(rec.counts.get(t, 0) >= pub.get(t, 0) for t in rec.counts):
                    break
                executor.spin_once(timeout_sec=0.05)
            timings['drain_s'] = time.monotonic() - t_drain
        published = _published(nodes)
        sim_s = dyn.plant.time_s
        timings['model_building_s'] = dyn.wall_building
        extra: dict[str, Any] = {}
        if scenario == 'lte-experiment' and opt.rows and 'error' not in opt.rows[0]:
            extra = _ltca_reference(cfg, cfg.lte_experiment.scheme, cfg.lte_experiment.torque)
            opt.rows[0].update(extra)
        rec.custom_data.update({
            'gear_twin.scenario': scenario,
            'gear_twin.config.loader': cfg.source,
            'gear_twin.published_counts': json.dumps(published, sort_keys=True),
            'gear_twin.rows': json.dumps(opt.rows, default=str),
        })
        recorded = rec.close()
        return ScenarioResult(
            scenario=scenario, bag=rec.bag, rows=list(opt.rows), table=dict(opt.table),
            published={t: n for t, n in published.items() if n},
            recorded=dict(recorded), wall_s=time.monotonic() - t_start, sim_s=sim_s,
            ok=not error and not any('error' in r for r in opt.rows), error=error,
            ga=opt.ga_result, lte=opt.rows[0] if scenario == 'lte-experiment' and opt.rows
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
            except Exception:  # noqa: BLE001 - best effort at teardown
                pass
        rclpy.try_shutdown(context=ctx)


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


def _row_line(r: Mapping[str, Any]) -> str:
    head = f"{r.get('scheme', '?'):>12} {r.get('torque_Nm', math.nan):7.1f} N m " \
           f"{r.get('speed_rpm', math.nan):8.1f} rpm"
    if 'error' in r:
        return f'{head}  ERROR {r["error"]}'
    s = f"{head}  RMS {r['rms_accel_m_s2']:.5g} m/s2 (core {r['rms_accel_hb_m_s2']:.5g}, " \
        f"{100 * r['rms_rel_diff']:+.3f} %)"
    if 'lte_ptp_per_mesh_arcsec' in r:
        s += f"  LTE ptp/mesh {r['lte_ptp_per_mesh_arcsec']:.4g}\""
    return s


def rows_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """A readable table of the rows."""
    return '\n'.join(_row_line(r) for r in rows)


TOPICS = T.RECORDED_TOPICS
