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
4. takes the RMS acceleration over those periods, asks the estimator for its summary
   (``~/summarize``: exactly the same window) and publishes the row on
   ``/optimizer/status`` (status ``optimizer: row``, :class:`~gear_twin.core.rig.results.StepRow`).

At the end it publishes ``optimizer: table`` (the Table 4 analogue,
:class:`~gear_twin.core.rig.results.ExperimentTable`) and completes ``done``. The plan of
each ``mode`` (sweep, lte, optimize — the GA in a worker thread, then its optimum verified —
or idle) is :class:`~gear_twin.core.rig.experiment.ExperimentPlan`, the procedure of a
step :func:`~gear_twin.core.rig.conductor.run_step`; this node answers its requests over
ROS, from a timer (:mod:`gear_twin.nodes.procedure`). ``~/start_sweep`` (std_srvs/Trigger)
starts the configured mode; ``autostart`` at once. With ``exit_when_done`` the process
ends when the experiment is done (after its status messages are acknowledged), with
status 0 if every row was measured, 1 otherwise: the launch file's exit handler then
stops the rest of the graph.
"""
from __future__ import annotations

import sys
import threading
import time
from collections import Counter
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from gear_twin.config import load_config
from gear_twin.core import checked
from gear_twin.core.rig import (DYNAMICS, REL_TOL, Announce, ConductSettings, EstimatorAt,
                                ExperimentPlan, ExperimentTable, GaSettings, HeldAt, NextPeriod,
                                ResetEstimator, SetParameters, Step, StepFailed, StepRow,
                                SummarizeEstimator, check_settings, ga_summary, run_step)
from gear_twin.errors import GearTwinError
from gear_twin.io import topics as T
from gear_twin.nodes.diagnostics import (ERROR, OK, DiagnosticsPublisher, diagnostic,
                                         values_dict)
from gear_twin.nodes.names import node_kwargs, service_name
from gear_twin.nodes.optimizer_params import CONFIG_FILE, PARAMETER_OF_QUANTITY, PARAMETERS
from gear_twin.nodes.params import (check_choices, declare, parameter_error, request,
                                    result, validate_startup)
from gear_twin.nodes.qos import from_stamp, status_qos, steady_clock
from gear_twin.nodes.procedure import Call, Procedure, Until
from gear_twin.nodes.spin import spin_main

ROW_NAME = 'optimizer: row'
#: longest wait at exit for a recorder to match the status topic (s, wall)
RECORDER_MATCH_S = 5.0
TABLE_NAME = 'optimizer: table'
STATE_NAME = 'optimizer: state'


def parameter_message(exc: GearTwinError) -> str:
    """A core error's message naming this node's parameter for its key
    (``loads contains 0.0: ...`` -> ``loads_Nm contains 0.0: ...``)."""
    return str(parameter_error(exc, PARAMETER_OF_QUANTITY, kind=''))


class Optimizer(Node):
    """Experiment conductor of the twin."""

    def __init__(self, **kwargs) -> None:
        super().__init__('optimizer', **node_kwargs(kwargs))

        declare(self, [CONFIG_FILE])
        cfg = checked(load_config(self.get_parameter('config_file').value or None))
        self.cfg = cfg
        declare(self, PARAMETERS[1:], ExperimentPlan.from_config(cfg))   # the defaults
        self.running = False
        self.add_on_set_parameters_callback(self._validate)
        validate_startup(self, self._validate)

        dyn, mot, est = (self._p(n) for n in ('dynamics_node', 'motor_node', 'estimator_node'))
        self._est_name = est
        # relative names: resolved in this node's namespace (two rigs share a domain)
        self.cli_dyn = self.create_client(SetParametersAtomically,
                                          service_name(dyn, 'set_parameters_atomically'))
        self.cli_motor = self.create_client(SetParametersAtomically,
                                            service_name(mot, 'set_parameters_atomically'))
        self.cli_reset = self.create_client(Trigger, service_name(est, 'reset'))
        self.cli_summary = self.create_client(Trigger, service_name(est, 'summarize'))
        self.pub = self.create_publisher(DiagnosticArray, T.relative(T.OPTIMIZER_STATUS), status_qos())
        self.create_subscription(DiagnosticArray, T.relative(T.DYNAMICS_STATUS), self._on_status,
                                 status_qos())
        self.create_subscription(Header, T.relative(T.FLOW), self._on_flow, status_qos(100))
        self.create_service(Trigger, '~/start_sweep', self._on_start)
        self.published: Counter[str] = Counter()
        self.done = Future()
        self.results: list[StepRow] = []
        self.table: dict[str, Any] = {}
        self.ga_result: dict[str, Any] | None = None
        self.error = ''
        self.running = False
        self.estimator_progress_ns = -1
        self._periods: list[dict[str, str]] = []
        self._states: list[dict[str, str]] = []
        self._procedure: Procedure | None = None
        self._ga_thread: threading.Thread | None = None
        self.timer = self.create_timer(0.002, self._tick, clock=steady_clock())
        self.diagnostics = DiagnosticsPublisher(self)
        if self.get_parameter('autostart').value:
            self.start(self.get_parameter('mode').value)

    def diagnostic_status(self):
        """/diagnostics: running or not, rows so far, the error if any."""
        vals = [('running', self.running), ('rows', len(self.results)),
                ('done', self.done.done())]
        if self.error:
            return 'experiment', ERROR, self.error, vals
        return 'experiment', OK, 'running' if self.running else 'idle', vals

    # ------------------------------------------------------------------ parameters
    def _validate(self, params):
        p = {q.name: q.value for q in params}
        reason = check_choices(PARAMETERS, p)
        if reason:
            return result(reason)
        try:
            check_settings(self.cfg, p)
        except GearTwinError as exc:
            return result(f'parameter {parameter_message(exc)}')
        if self.running and p.keys() & {'schemes', 'modifications', 'loads_Nm',
                                        'speeds_rpm', 'mode'}:
            return result('an experiment is running: its plan cannot change now')
        return result(None)

    def _p(self, name):
        return self.get_parameter(name).value

    # ------------------------------------------------------------------ plan
    def plan(self, mode: str) -> ExperimentPlan:
        """The experiment plan of ``mode`` from the parameters."""
        return ExperimentPlan.from_config(
            self.cfg, mode=mode, **request(PARAMETERS, 'plan', self._p),
            ga=GaSettings(**request(PARAMETERS, 'ga', self._p)))

    @property
    def rows(self) -> list[dict[str, Any]]:
        """The rows published so far (``optimizer: row`` content)."""
        return [r.to_dict() for r in self.results]

    def start(self, mode: str) -> str:
        """Start ``mode``; returns a message (empty string if refused)."""
        if self.running:
            return ''
        if mode == 'idle':
            return 'idle: nothing to run'
        self.results, self.table, self.error, self.ga_result = [], {}, '', None
        self.done = Future()
        self.running = True
        self._procedure = Procedure(self._experiment(mode), self._fail,
                                    lambda: self._p('service_timeout_s'))
        return f'{mode} started'

    def _tick(self) -> None:
        if self._procedure is not None:
            self._procedure.tick()

    def _on_start(self, request, response):
        del request
        msg = self.start(self._p('mode'))
        response.success = bool(msg) and msg != 'idle: nothing to run'
        response.message = msg or 'an experiment is already running'
        return response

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

    # ------------------------------------------------------------------ procedures
    def _experiment(self, mode: str):
        plan = self.plan(mode)
        if mode == 'optimize':
            self._ga_thread = threading.Thread(target=self._run_ga, args=(plan,),
                                               daemon=True)
            self._ga_thread.start()
            self._state('GA started')
            yield self._ga_thread
            steps = self._ga_steps(plan)
            if steps is None:
                return
        else:
            steps = plan.steps()
        for i, step in enumerate(steps):
            try:
                row = yield from self._serve(run_step(i, step, plan.pinion_teeth,
                                                      self._settings))
            except StepFailed as exc:
                row = StepRow(i, step, error=str(exc))
            self._publish_row(row)
        self._finish()

    def _settings(self) -> ConductSettings:
        return ConductSettings(**request(PARAMETERS, 'conduct', self._p))

    def _serve(self, procedure):
        """Run a core procedure: answer each of its requests (over ROS), hand failures
        (StepFailed of a timeout or a refusal) back to it; returns its result."""
        answer, error = None, None
        while True:
            try:
                request = procedure.throw(error) if error is not None else \
                    procedure.send(answer)
            except StopIteration as stop:
                return stop.value
            answer, error = None, None
            try:
                answer = yield from self._answer(request)
            except StepFailed as exc:
                error = exc

    def _answer(self, r):
        """The answer to one request of :mod:`gear_twin.core.rig.conductor`."""
        if isinstance(r, SetParameters):
            if r.fresh:                     # what came before the request is stale
                self._periods.clear()
                self._states.clear()
            client = self.cli_dyn if r.target == DYNAMICS else self.cli_motor
            yield Call.set_parameters(client, r.what, r.refusal, **r.values)
            return None
        if isinstance(r, NextPeriod):
            return (yield Until(self._pop_period, 'gear_dynamics status'))
        if isinstance(r, HeldAt):
            def held():
                while self._states:
                    v = self._states.pop(0)
                    if v.get('state') == 'held' and \
                            abs(float(v['hold_at_s']) - r.at_s) <= REL_TOL * max(1.0, r.at_s):
                        return float(v['sim_time_s'])
                return None
            return (yield Until(held, 'gear_dynamics held'))
        if isinstance(r, EstimatorAt):
            ns = int(round(r.t_s * 1e9))
            yield Until(lambda: True if self.estimator_progress_ns >= ns else None,
                        f'LTE estimator at {r.t_s:.6f} s')
            return None
        if isinstance(r, ResetEstimator):
            res = yield Call(self.cli_reset, Trigger.Request(), 'reset the LTE estimator')
            return res.success, res.message
        if isinstance(r, SummarizeEstimator):
            res = yield Call(self.cli_summary, Trigger.Request(), 'LTE summary')
            return res.message if res.success else None
        if isinstance(r, Announce):
            self._state(r.message, list(r.values))
            return None
        raise TypeError(f'unknown request {r!r}')

    # ------------------------------------------------------------------ GA
    def _run_ga(self, plan: ExperimentPlan) -> None:
        try:
            self.ga_result = plan.run_ga()
        except GearTwinError as exc:  # names a quantity: say it as the parameter
            self.ga_result = {'error': f'{type(exc).__name__}: {parameter_message(exc)}'}
        except Exception as exc:  # reported on the status topic, never kills the node
            self.ga_result = {'error': f'{type(exc).__name__}: {exc}'}

    def _ga_steps(self, plan: ExperimentPlan) -> list[Step] | None:
        res = self.ga_result or {'error': 'no result'}
        if 'error' in res:
            self._fail(f'GA failed: {res["error"]}')
            return None
        self._state(*ga_summary(res))
        return plan.ga_steps(res)

    # ------------------------------------------------------------------ output
    def _publish_row(self, row: StepRow) -> None:
        self.results.append(row)
        self._publish(ROW_NAME, list(row.to_dict().items()), level=0 if row.ok else 2,
                      message=row.error)

    def _publish(self, name: str, vals, level: int = 0, message: str = '') -> None:
        stamp = self.get_clock().now().nanoseconds
        self.pub.publish(diagnostic(stamp, name, vals, level=level, message=message))
        self.published[T.OPTIMIZER_STATUS] += 1

    def _state(self, message: str, vals=()) -> None:
        self.get_logger().info(message)
        self._publish(STATE_NAME, list(vals), message=message)

    def _finish(self) -> None:
        table = ExperimentTable.from_rows(self.results, self.ga_result)
        self.table = table.to_dict()
        self._publish(TABLE_NAME, table.status_values())
        self.running = False
        self.get_logger().info(f'experiment done: {len(self.results)} rows')
        if not self.done.done():
            self.done.set_result(True)

    @property
    def exit_now(self) -> bool:
        """spin_main ends when this is true: experiment done and exit_when_done."""
        return self.done.done() and bool(self._p('exit_when_done'))

    @property
    def exit_status(self) -> int:
        """0 when the experiment finished with every row measured, 1 otherwise."""
        ok = self.done.done() and self.done.result() and not self.error and \
            not any(getattr(r, 'error', '') for r in self.results)
        return 0 if ok else 1

    def drain(self, executor, timeout_s: float = 3.0) -> bool:
        """Before exiting: the status messages (rows, table) acknowledged — and first, at
        most :data:`RECORDER_MATCH_S`, a recorder matched on the status topic: a recorder
        of a loaded graph may not be discovered yet when a short experiment ends, and
        acknowledging to nobody would lose its rows (they are transient-local: a recorder
        that matches before this process ends still gets them)."""
        end = time.monotonic() + RECORDER_MATCH_S
        while time.monotonic() < end and not self._recorder_matched():
            executor.spin_once(timeout_sec=0.05)
        return self.pub.wait_for_all_acked(Duration(seconds=timeout_s))

    def _recorder_matched(self) -> bool:
        return any(i.node_name == 'recorder'
                   for i in self.get_subscriptions_info_by_topic(self.pub.topic_name))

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
