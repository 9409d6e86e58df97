"""``optimizer``: conducts experiments on the twin — load sweeps, the LTE experiment, and
the GA with verification of its optimum.

For every step (scheme or (a, b) modification × load × speed) it

1. sets the modification on gear_dynamics (``~/set_parameters_atomically``: ``scheme``, or
   ``scheme: ''`` with ``modification_a`` / ``modification_b`` — the TVMS is rebuilt once),
   the load and speed on motor_torque (``torque_Nm``, ``speed_rpm``), and releases the
   dynamics (``paused: false``, ``hold_at_s: 0``);
2. waits for ``/rig/dynamics/status`` reporting that operating point, then for the
   periodic state: at least ``settle_periods`` mesh periods and ``settle_window`` + 1
   successive period RMS values within ``settle_tol`` (relative) of each other
   (``max_settle_periods`` ends the wait; the row then says ``settled: false``);
3. holds the dynamics at the next mesh-period boundary (``hold_at_s``; simulated time
   stops), lets the LTE estimator catch up (its ``/rig/flow`` reports), resets it (the
   next sample is its reference), and releases the dynamics for exactly
   ``collect_periods`` mesh periods (the LTE experiment: ``lte_revolutions`` gear
   revolutions), after which it holds again;
4. takes the RMS acceleration over those periods (the RMS of equal-length periods from
   the period statuses), asks the estimator for its summary (``~/summarize``: exactly the
   same window) and publishes the row on ``/optimizer/status`` (status ``optimizer: row``:
   scheme, a, b, load, speed, RMS of the twin, harmonic-balance RMS of the core and their
   relative difference, LTE peak-to-peak per mesh / per revolution, mesh-order
   amplitudes, rejected samples, window).

At the end it publishes ``optimizer: table`` (per scheme the RMS per load and the average,
the Table 4 analogue) and completes ``done``. ``mode``: ``sweep`` (``schemes`` and
``modifications`` (a, b pairs) × ``loads_Nm`` × ``speeds_rpm``), ``lte`` (Section 3.1:
``lte_scheme`` at ``lte_torque_Nm`` / ``lte_speed_rpm``), ``optimize`` (the GA of
:mod:`gear_twin.core.optimize.ga` over loads × speeds in a worker thread, then its optimum and the
unmodified pair swept on the twin; each row carries the GA's predicted RMS), ``idle``.
``~/start_sweep`` (std_srvs/Trigger) starts the configured mode; ``autostart`` at once.
"""
from __future__ import annotations

import json
import math
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Callable, Generator

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from gear_twin.config.loader import load_config
from gear_twin.core.optimize.ga import optimize
from gear_twin.core.optimize.objective import EvaluationContext, make_conditions
from gear_twin.io import topics as T
from gear_twin.nodes.diagnostics import diagnostic, values_dict
from gear_twin.nodes.params import (
    array_param,
    bool_param,
    check_array_range,
    check_choice,
    float_param,
    int_param,
    result,
    str_param,
    validate_startup,
)
from gear_twin.nodes.qos import from_stamp, status_qos, steady_clock
from gear_twin.nodes.spin import spin_main

ROW_NAME = 'optimizer: row'
TABLE_NAME = 'optimizer: table'
STATE_NAME = 'optimizer: state'
MODES = ('sweep', 'lte', 'optimize', 'idle')


@dataclass
class Step:
    """One operating point of an experiment."""

    scheme: str                 # a config scheme name, or a label for (a, b)
    a: float | None             # None: use the named scheme
    b: float | None
    torque: float
    speed: float
    collect: int                # mesh periods to collect
    predicted: float = math.nan  # GA's RMS for this condition (optimize mode)
    result: dict[str, Any] = field(default_factory=dict)


class _Call:
    """Wait for a service call (issued as soon as the service is ready)."""

    def __init__(self, client, request, what: str) -> None:
        self.client, self.request, self.what = client, request, what
        self.future: Future | None = None


class _Until:
    """Wait until ``poll()`` returns something other than None."""

    def __init__(self, poll: Callable[[], Any], what: str) -> None:
        self.poll, self.what = poll, what


class StepFailed(Exception):
    """A step cannot complete (the row records the reason)."""


class _Disturbed(Exception):
    """The operating point of the running step was changed by someone else."""


class Optimizer(Node):
    """Experiment conductor of the twin."""

    def __init__(self, **kwargs) -> None:
        super().__init__('optimizer', **kwargs)

        str_param(self, 'config_file', '', 'gear_twin config YAML (empty: embedded '
                    'default): schemes, working range, GA settings', read_only=True)
        cfg = load_config(self.get_parameter('config_file').value or None)
        self.cfg = cfg
        str_param(self, 'mode', 'sweep', 'what ~/start_sweep runs', choices=MODES)
        bool_param(self, 'autostart', False, 'start the mode as soon as the graph is up')
        array_param(self, 'schemes', [s.name for s in cfg.schemes] + ['unmodified'],
                      'string', 'config schemes of the sweep')
        array_param(self, 'modifications', [], 'double',
                      'extra modifications of the sweep as flat a, b pairs '
                      '[a1, b1, a2, b2, ...]')
        array_param(self, 'loads_Nm', list(cfg.operating.loads), 'double',
                      'pinion torques of the sweep (N m)', constraints='each in [0.1, 2000]')
        array_param(self, 'speeds_rpm', list(cfg.operating.speeds_rpm), 'double',
                      'pinion speeds of the sweep (rpm)', constraints='each in [0.01, 8500]')
        int_param(self, 'settle_periods', 20, 0, 1_000_000,
                    'least mesh periods after a change before the periodic test')
        int_param(self, 'settle_window', 3, 1, 1000,
                    'successive period RMS changes that must stay within settle_tol')
        float_param(self, 'settle_tol', 1e-4, 0.0, 1.0,
                      'relative agreement of successive period RMS values')
        int_param(self, 'max_settle_periods', 5000, 1, 100_000_000,
                    'most mesh periods to wait for the periodic state')
        int_param(self, 'collect_periods', 10, 1, 100_000_000,
                    'mesh periods over which the RMS is taken')
        str_param(self, 'lte_scheme', cfg.lte_experiment.scheme, 'LTE experiment scheme')
        float_param(self, 'lte_torque_Nm', cfg.lte_experiment.torque, 0.1, 2000.0,
                      'LTE experiment torque (N m)')
        float_param(self, 'lte_speed_rpm', cfg.lte_experiment.speed_rpm, 0.01, 8500.0,
                      'LTE experiment speed (rpm)')
        float_param(self, 'lte_revolutions', 1.0, 0.01, 1e6,
                      'gear revolutions of the LTE run')
        int_param(self, 'ga_population', cfg.optimizer.population, 2, 100_000,
                    'GA population')
        int_param(self, 'ga_generations', cfg.optimizer.generations, 1, 100_000,
                    'GA generations')
        int_param(self, 'ga_seed', cfg.optimizer.seed, 0, 2**31 - 1, 'GA seed')
        str_param(self, 'ga_backend', 'serial', 'GA evaluator back end',
                    choices=('serial', 'pool', 'dask'))
        int_param(self, 'ga_workers', 0, 0, 1024, 'pool workers (0: all cores)')
        str_param(self, 'ga_scheduler', '', 'dask scheduler address (ga_backend dask)')
        float_param(self, 'service_timeout_s', 60.0, 0.1, 3600.0,
                      'wall seconds to wait for a service or a node\'s progress')
        int_param(self, 'max_retries', 2, 0, 100,
                    'retries of a step whose operating point someone else changed')
        float_param(self, 'step_timeout_s', 600.0, 1.0, 1e6,
                      'wall seconds a step may take before it fails with a row error')
        bool_param(self, 'use_estimator', True,
                     'reset the LTE estimator per step and put its summary in the rows')
        str_param(self, 'dynamics_node', 'gear_dynamics', 'name of the dynamics node',
                    read_only=True)
        str_param(self, 'motor_node', 'motor_torque', 'name of the motor node',
                    read_only=True)
        str_param(self, 'estimator_node', 'lte_estimator', 'name of the estimator node',
                    read_only=True)
        self.running = False
        self.add_on_set_parameters_callback(self._validate)
        validate_startup(self, self._validate)

        dyn = self.get_parameter('dynamics_node').value
        mot = self.get_parameter('motor_node').value
        est = self.get_parameter('estimator_node').value
        self._est_name = est
        self.cli_dyn = self.create_client(SetParametersAtomically,
                                          f'/{dyn}/set_parameters_atomically')
        self.cli_motor = self.create_client(SetParametersAtomically,
                                            f'/{mot}/set_parameters_atomically')
        self.cli_reset = self.create_client(Trigger, f'/{est}/reset')
        self.cli_summary = self.create_client(Trigger, f'/{est}/summarize')
        self.pub = self.create_publisher(DiagnosticArray, T.OPTIMIZER_STATUS,
                                         status_qos())
        self.create_subscription(DiagnosticArray, T.DYNAMICS_STATUS, self._on_status,
                                 status_qos())
        self.create_subscription(Header, T.FLOW, self._on_flow, status_qos(100))
        self.create_service(Trigger, '~/start_sweep', self._on_start)
        self.published: Counter[str] = Counter()
        self.done = Future()
        self.rows: list[dict[str, Any]] = []
        self.table: dict[str, Any] = {}
        self.ga_result: dict[str, Any] | None = None
        self.error = ''
        self.running = False
        self.estimator_progress_ns = -1
        self._periods: list[dict[str, str]] = []
        self._states: list[dict[str, str]] = []
        self._proc: Generator | None = None
        self._wait: Any = None
        self._wait_since = 0.0
        self._ga_thread: threading.Thread | None = None
        self.timer = self.create_timer(0.002, self._tick, clock=steady_clock())
        if self.get_parameter('autostart').value:
            self.start(self.get_parameter('mode').value)

    # ------------------------------------------------------------------ parameters
    def _validate(self, params):
        p = {q.name: q.value for q in params}
        if 'mode' in p:
            r = check_choice('mode', p['mode'], MODES)
            if r:
                return result(r)
        for name, lo, hi, unit in (('loads_Nm', 0.1, 2000.0, 'N m'),
                                   ('speeds_rpm', 0.01, 8500.0, 'rpm')):
            if name in p:
                r = check_array_range(name, p[name], lo, hi, unit, nonempty=True)
                if r:
                    return result(r)
        if 'modifications' in p and len(p['modifications']) % 2:
            return result('parameter modifications: give a, b pairs (even length), got '
                            f'{len(p["modifications"])} values')
        for name in ('schemes', 'lte_scheme'):
            if name in p:
                for s in (p[name] if name == 'schemes' else [p[name]]):
                    try:
                        self.cfg.scheme(s)
                    except Exception as exc:  # ConfigError names the scheme
                        return result(f'parameter {name}: {exc}')
        if self.running and p.keys() & {'schemes', 'modifications', 'loads_Nm',
                                        'speeds_rpm', 'mode'}:
            return result('an experiment is running: its plan cannot change now')
        return result(None)

    def _p(self, name):
        return self.get_parameter(name).value

    # ------------------------------------------------------------------ plan
    def plan(self, mode: str) -> list[Step]:
        """The steps of ``mode`` from the parameters."""
        if mode == 'lte':
            z2 = self.cfg.pair.teeth[1]
            periods = int(math.ceil(self._p('lte_revolutions') * z2))
            return [Step(self._p('lte_scheme'), None, None, self._p('lte_torque_Nm'),
                         self._p('lte_speed_rpm'), periods)]
        steps = []
        collect = int(self._p('collect_periods'))
        mods: list[tuple[str, float | None, float | None]] = \
            [(s, None, None) for s in self._p('schemes')]
        flat = list(self._p('modifications') or [])
        for i in range(0, len(flat) - 1, 2):
            mods.append((f'a={flat[i]:.6g},b={flat[i + 1]:.6g}', flat[i], flat[i + 1]))
        for name, a, b in mods:
            for tq in self._p('loads_Nm'):
                for sp in self._p('speeds_rpm'):
                    steps.append(Step(name, a, b, float(tq), float(sp), collect))
        return steps

    def start(self, mode: str) -> str:
        """Start ``mode``; returns a message (empty string if refused)."""
        if self.running:
            return ''
        if mode == 'idle':
            return 'idle: nothing to run'
        self.rows, self.table, self.error, self.ga_result = [], {}, '', None
        self.done = Future()
        self.running = True
        self._proc = self._experiment(mode)
        self._wait = None
        self._advance(None)
        return f'{mode} started'

    def _on_start(self, request, response):
        del request
        msg = self.start(self._p('mode'))
        response.success = bool(msg) and msg != 'idle: nothing to run'
        response.message = msg or 'an experiment is already running'
        return response

    # ------------------------------------------------------------------ driver
    def _advance(self, value: Any, error: BaseException | None = None) -> None:
        """Resume the experiment procedure with ``value`` (or throw ``error`` into it)."""
        try:
            self._wait = self._proc.throw(error) if error is not None else \
                self._proc.send(value)
            self._wait_since = time.monotonic()
        except StopIteration:
            self._proc = None
            self._wait = None
        except Exception as exc:  # a bug or an unexpected answer: end the experiment
            self._proc = None
            self._wait = None
            self._fail(f'{type(exc).__name__}: {exc}')

    def _tick(self) -> None:
        # resume the procedure as often as its waits are already satisfied (a burst of
        # period statuses is consumed in one tick, not one per tick)
        for _ in range(100000):
            if not self._step_once():
                return

    def _step_once(self) -> bool:
        """Try to resume the procedure once; True if it advanced."""
        w = self._wait
        if self._proc is None or w is None:
            return False
        timeout = float(self._p('service_timeout_s'))
        late = time.monotonic() - self._wait_since > timeout
        if isinstance(w, _Call):
            if w.future is None:
                if w.client.service_is_ready():
                    w.future = w.client.call_async(w.request)
                elif late:
                    self._advance(None, StepFailed(f'{w.what}: service not available'))
                return False
            if w.future.done():
                self._advance(w.future.result())
                return True
            if late:
                self._advance(None, StepFailed(f'{w.what}: no answer in {timeout:g} s'))
            return False
        if isinstance(w, _Until):
            value = w.poll()
            if value is not None:
                self._advance(value)
                return True
            if late:
                self._advance(None, StepFailed(f'{w.what}: nothing in {timeout:g} s'))
            return False
        if isinstance(w, threading.Thread) and not w.is_alive():
            self._advance(None)
            return True
        return False

    # ------------------------------------------------------------------ inputs
    def _on_status(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == 'gear_dynamics: mesh period':
                self._periods.append(values_dict(st))
            elif st.name == 'gear_dynamics: state':
                self._states.append(values_dict(st))

    def _on_flow(self, msg: Header) -> None:
        if msg.frame_id == self._est_name:
            self.estimator_progress_ns = max(self.estimator_progress_ns,
                                             from_stamp(msg.stamp))

    def _pop_period(self):
        return self._periods.pop(0) if self._periods else None

    # ------------------------------------------------------------------ helpers
    def _set(self, client, what: str, **values) -> _Call:
        req = SetParametersAtomically.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        return _Call(client, req, what)

    def _checked(self, res, what: str) -> None:
        if not res.result.successful:
            raise StepFailed(f'{what} refused: {res.result.reason}')

    def _hold(self, at_s: float):
        """Hold gear_dynamics at the first period boundary >= at_s; returns the boundary."""
        self._states.clear()
        res = yield self._set(self.cli_dyn, 'hold gear_dynamics', hold_at_s=float(at_s))
        self._checked(res, 'hold')

        def held():
            while self._states:
                v = self._states.pop(0)
                if v.get('state') == 'held' and abs(float(v['hold_at_s']) - at_s) <= 1e-9 * max(1.0, at_s):
                    return float(v['sim_time_s'])
            return None
        boundary = yield _Until(held, 'gear_dynamics held')
        return boundary

    def _estimator_reached(self, t_s: float) -> _Until:
        ns = int(round(t_s * 1e9))
        return _Until(lambda: True if self.estimator_progress_ns >= ns else None,
                      f'LTE estimator at {t_s:.6f} s')

    # ------------------------------------------------------------------ procedures
    def _experiment(self, mode: str):
        if mode == 'optimize':
            self._ga_thread = threading.Thread(target=self._run_ga, daemon=True)
            self._ga_thread.start()
            self._state('GA started')
            yield self._ga_thread
            steps = self._ga_steps()
            if steps is None:
                return
        else:
            steps = self.plan(mode)
        for i, step in enumerate(steps):
            try:
                row = yield from self._run_step(i, step)
            except StepFailed as exc:
                row = self._base_row(i, step)
                row['error'] = str(exc)
            self._publish_row(row)
        self._finish()

    def _run_step(self, i: int, step: Step):
        """One step, retried when someone else changes its operating point."""
        t0 = time.monotonic()
        retries = int(self._p('max_retries'))
        for attempt in range(retries + 1):
            try:
                row = yield from self._attempt(i, step, t0)
                row['retries'] = attempt
                return row
            except _Disturbed as exc:
                self._state(f'step {i} ({step.scheme}, {step.torque:g} N m, '
                            f'{step.speed:g} rpm): {exc}; '
                            + ('retrying' if attempt < retries else 'giving up'),
                            [('index', i), ('attempt', attempt + 1)])
        raise StepFailed(f'the operating point was changed by someone else '
                         f'{retries + 1} times')

    def _status(self, t0: float):
        """The next period status (bounded by step_timeout_s for the whole step)."""
        limit = float(self._p('step_timeout_s'))
        if time.monotonic() - t0 > limit:
            raise StepFailed(f'step not finished within step_timeout_s = {limit:g} s')
        v = yield _Until(self._pop_period, 'gear_dynamics status')
        return v

    def _attempt(self, i: int, step: Step, t0: float):
        # 1. modification, load, speed; release
        if step.a is None:
            res = yield self._set(self.cli_dyn, 'set the scheme', scheme=step.scheme)
        else:
            res = yield self._set(self.cli_dyn, 'set the modification', scheme='',
                                  modification_a=float(step.a),
                                  modification_b=float(step.b))
        self._checked(res, 'modification')
        res = yield self._set(self.cli_motor, 'set the drive', torque_Nm=float(step.torque),
                              speed_rpm=float(step.speed))
        self._checked(res, 'drive')
        self._periods.clear()
        res = yield self._set(self.cli_dyn, 'release gear_dynamics', paused=False,
                              hold_at_s=0.0)
        self._checked(res, 'release')
        # 2. the operating point, then the periodic state; a new op_id of the same
        # operating point (a rebuild) restarts the wait, another one is a disturbance
        while True:
            v = yield from self._status(t0)
            if self._matches(step, v):
                break
        while True:
            op_id = v['op_id']
            rms: list[float] = []
            n = 0
            settled = False
            again = False
            while True:
                n += int(v.get('periods', 1))
                rms.append(float(v['rms_accel_m_s2']))
                w = int(self._p('settle_window'))
                if n >= int(self._p('settle_periods')) and len(rms) > w:
                    last = rms[-(w + 1):]
                    ref = max(abs(x) for x in last) or 1.0
                    if max(last) - min(last) <= float(self._p('settle_tol')) * ref:
                        settled = True
                        break
                if n >= int(self._p('max_settle_periods')):
                    break
                v = yield from self._status(t0)
                if v['op_id'] != op_id:
                    if not self._matches(step, v):
                        raise _Disturbed(self._describe(v))
                    again = True
                    break
            if not again:
                break
        # 3. hold at a period boundary, reset the estimator there, collect the window
        start = yield from self._hold(float(v['period_end_s']))
        use_est = bool(self._p('use_estimator'))
        if use_est:
            yield self._estimator_reached(start)
            res = yield _Call(self.cli_reset, Trigger.Request(), 'reset the LTE estimator')
            if not res.success:
                raise StepFailed(f'LTE estimator reset refused: {res.message}')
        t_mesh = 60.0 / (step.speed * self.cfg.pair.teeth[0])
        self._periods.clear()
        end_target = start + step.collect * t_mesh
        self._states.clear()
        res = yield self._set(self.cli_dyn, 'collect', hold_at_s=end_target - 0.25 * t_mesh)
        self._checked(res, 'collect')
        collected: list[dict[str, str]] = []
        while sum(int(x.get('periods', 1)) for x in collected) < step.collect:
            v = yield from self._status(t0)
            if v['op_id'] != op_id:
                raise _Disturbed(self._describe(v) + ' while collecting')
            if float(v['period_start_s']) >= start - 1e-9:
                collected.append(v)
        end = float(collected[-1]['period_end_s'])
        lte: dict[str, Any] = {}
        if use_est:
            yield self._estimator_reached(end)
            res = yield _Call(self.cli_summary, Trigger.Request(), 'LTE summary')
            try:
                lte = json.loads(res.message) if res.success else {}
            except ValueError:
                lte = {}
        step.result.update(settled=settled, settle_periods=n)
        return self._make_row(i, step, collected, lte)

    @staticmethod
    def _describe(v: dict[str, str]) -> str:
        return (f"gear_dynamics changed to {v.get('scheme')} {v.get('torque_Nm')} N m "
                f"{v.get('speed_rpm')} rpm (op_id {v.get('op_id')})")

    def _matches(self, step: Step, v: dict[str, str]) -> bool:
        try:
            if abs(float(v['torque_Nm']) - step.torque) > 1e-9 * max(1.0, step.torque):
                return False
            if abs(float(v['speed_rpm']) - step.speed) > 1e-9 * max(1.0, step.speed):
                return False
            if step.a is None:
                return v['scheme'] == step.scheme
            return v['scheme'] == 'custom' and \
                abs(float(v['modification_a']) - step.a) <= 1e-12 and \
                abs(float(v['modification_b']) - step.b) <= 1e-12
        except (KeyError, ValueError):
            return False

    # ------------------------------------------------------------------ GA
    def _run_ga(self) -> None:
        try:
            conds = make_conditions(self._p('loads_Nm'), self._p('speeds_rpm'))
            ctx = EvaluationContext.from_config(self.cfg, conditions=conds)
            res = optimize(ctx, population=self._p('ga_population'),
                           generations=self._p('ga_generations'), seed=self._p('ga_seed'),
                           progress=False, backend=self._p('ga_backend'),
                           workers=self._p('ga_workers') or None,
                           scheduler=self._p('ga_scheduler') or None)
            self.ga_result = res.to_dict()
        except Exception as exc:  # reported on the status topic, never kills the node
            self.ga_result = {'error': f'{type(exc).__name__}: {exc}'}

    def _ga_steps(self) -> list[Step] | None:
        res = self.ga_result or {'error': 'no result'}
        if 'error' in res:
            self._fail(f'GA failed: {res["error"]}')
            return None
        best = res['best']
        self._state(f'GA done: a={best["a"]:.6g} b={best["b"]:.6g} objective '
                    f'{res["objective_m_s2"]:.6g} m/s2 ({res["evaluations"]} evaluations)',
                    [('ga_a', best['a']), ('ga_b', best['b']),
                     ('ga_tip_relief_um', best.get('tip_relief_um')),
                     ('ga_crown_um', best.get('crown_um')),
                     ('ga_objective_m_s2', res['objective_m_s2']),
                     ('ga_evaluations', res['evaluations']),
                     ('ga_elapsed_s', res['elapsed_s'])])
        collect = int(self._p('collect_periods'))
        predicted = {(c['torque_Nm'], c['speed_rpm']): x for c, x in
                     zip(res['conditions'], res['per_load_rms_m_s2'])}
        steps = []
        for name, a, b in (('ga_optimum', best['a'], best['b']), ('unmodified', None, None)):
            for tq in self._p('loads_Nm'):
                for sp in self._p('speeds_rpm'):
                    key = (float(tq), float(sp))
                    steps.append(Step(name, a, b, key[0], key[1], collect,
                                      predicted.get(key, math.nan) if a is not None
                                      else math.nan))
        return steps

    # ------------------------------------------------------------------ output
    def _base_row(self, i: int, step: Step) -> dict[str, Any]:
        return {'index': i, 'scheme': step.scheme, 'torque_Nm': step.torque,
                'speed_rpm': step.speed}

    def _make_row(self, i: int, step: Step, col: list[dict[str, str]],
                  lte: dict[str, Any]) -> dict[str, Any]:
        row = self._base_row(i, step)
        n = [int(v.get('periods', 1)) for v in col]
        ms = [float(v['rms_accel_m_s2']) ** 2 for v in col]
        rms = math.sqrt(sum(a * b for a, b in zip(n, ms)) / sum(n))
        last = col[-1]
        hb = float(last['rms_accel_hb_m_s2'])
        row.update({
            'modification_a': float(last['modification_a']),
            'modification_b': float(last['modification_b']),
            'rms_accel_m_s2': rms, 'rms_accel_hb_m_s2': hb,
            'rms_rel_diff': rms / hb - 1.0 if hb else math.nan,
            'rms_accel_hb_sampled_m_s2': float(last['rms_accel_hb_sampled_m_s2']),
            'periods_collected': sum(n),
            'window_start_s': float(col[0]['period_start_s']),
            'window_end_s': float(last['period_end_s']),
            'settled': bool(step.result.get('settled')),
            'settle_periods': int(step.result.get('settle_periods', 0)),
            'lte_ptp_quasistatic_arcsec': float(last['lte_ptp_quasistatic_arcsec']),
        })
        if not math.isnan(step.predicted):
            row['rms_accel_ga_m_s2'] = step.predicted
        for k, v in lte.items():
            if k in ('torque_Nm', 'speed_rpm', 'scheme'):
                continue
            try:
                row[f'lte_{k}'] = float(v)
            except (TypeError, ValueError):
                row[f'lte_{k}'] = v
        return row

    def _publish_row(self, row: dict[str, Any]) -> None:
        self.rows.append(row)
        err = row.get('error', '')
        self._publish(ROW_NAME, list(row.items()), level=2 if err else 0, message=err)

    def _publish(self, name: str, vals, level: int = 0, message: str = '') -> None:
        stamp = self.get_clock().now().nanoseconds
        self.pub.publish(diagnostic(stamp, name, vals, level=level, message=message))
        self.published[T.OPTIMIZER_STATUS] += 1

    def _state(self, message: str, vals=()) -> None:
        self.get_logger().info(message)
        self._publish(STATE_NAME, list(vals), message=message)

    def _finish(self) -> None:
        by: dict[str, dict[str, Any]] = {}
        for r in self.rows:
            if 'rms_accel_m_s2' not in r:
                continue
            d = by.setdefault(r['scheme'], {'loads_Nm': [], 'speeds_rpm': [],
                                            'rms_m_s2': []})
            d['loads_Nm'].append(r['torque_Nm'])
            d['speeds_rpm'].append(r['speed_rpm'])
            d['rms_m_s2'].append(r['rms_accel_m_s2'])
        for d in by.values():
            d['average_m_s2'] = sum(d['rms_m_s2']) / len(d['rms_m_s2'])
        self.table = by
        vals: list[tuple[str, Any]] = [
            ('rows', len(self.rows)), ('errors', sum(1 for r in self.rows if 'error' in r))]
        for name, d in by.items():
            vals.append((f'{name}_average_m_s2', d['average_m_s2']))
            vals.append((f'{name}_rms_m_s2', json.dumps(d['rms_m_s2'])))
        if self.ga_result and 'best' in self.ga_result:
            vals.append(('ga', json.dumps(self.ga_result['best'])))
        self._publish(TABLE_NAME, vals)
        self.running = False
        self.get_logger().info(f'experiment done: {len(self.rows)} rows')
        if not self.done.done():
            self.done.set_result(True)

    def _fail(self, reason: str) -> None:
        self.error = reason
        self._publish(STATE_NAME, [('error', reason)], level=2, message=reason)
        self.get_logger().error(reason)
        self.running = False
        if not self.done.done():
            self.done.set_result(False)


def main(args=None) -> None:
    sys.exit(spin_main(Optimizer, args, prog='optimizer'))


if __name__ == '__main__':
    main()
