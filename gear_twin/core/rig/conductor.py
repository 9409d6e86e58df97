"""The procedure of one experiment step, without ROS: a generator of requests.

:func:`run_step` conducts one :class:`~gear_twin.core.rig.experiment.Step` on the twin. It
yields requests (the dataclasses below) and is sent their answers; the ``optimizer`` node
answers them over ROS (service calls, the ``/rig/dynamics/status`` stream, the estimator's
``/rig/flow`` progress), a unit test answers them from a scripted plant. The procedure:

1. set the modification (by name, or by (a, b)) on the dynamics and the load and speed on
   the motor, then release the dynamics (``paused: false``, ``hold_at_s: 0``);
2. wait for a period status reporting that operating point, then for the periodic state
   (:class:`~gear_twin.core.rig.experiment.PeriodicStateTest`); a new ``op_id`` of the
   same operating point (a rebuild) restarts the test, another operating point is a
   disturbance: the step is announced and tried again, at most ``max_retries`` times;
3. hold at the next period boundary t₀, let the estimator reach t₀ and reset it, set the
   hold for the window (t₀ + N·T_m − T_m/4) and collect N mesh periods
   (:class:`~gear_twin.core.rig.experiment.Window`);
4. let the estimator reach the window end, ask for its summary, and return the
   :class:`~gear_twin.core.rig.results.StepRow`.

A step not finished within ``step_timeout_s`` (wall time, checked at every period status)
and a refused request end it with :class:`StepFailed`; its message becomes the row's error.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from typing import Any
from collections.abc import Callable, Generator, Mapping

from gear_twin.core.rig.experiment import PeriodicStateTest, Step, Window, describe_status
from gear_twin.core.rig.results import Measurement, StepRow, estimator_fields
from gear_twin.units import to_um

DYNAMICS, MOTOR = 'dynamics', 'motor'


class StepFailed(Exception):
    """A step cannot complete (the row records the reason)."""


class Disturbed(Exception):
    """The operating point of the running step was changed by someone else."""


# --------------------------------------------------------------------------- requests
@dataclass(frozen=True)
class SetParameters:
    """Set ``values`` on ``target`` (DYNAMICS or MOTOR) at once; refused: StepFailed
    ``<refusal> refused: <reason>``. ``fresh``: the statuses received before are stale
    (discard them). Answer: None."""

    target: str
    what: str
    refusal: str
    values: Mapping[str, Any] = field(default_factory=dict)
    fresh: bool = False


@dataclass(frozen=True)
class NextPeriod:
    """Answer: the next ``gear_dynamics: mesh period`` status (key -> string)."""


@dataclass(frozen=True)
class HeldAt:
    """Answer: the simulated time (s) at which the dynamics report being held for the
    hold time ``at_s``."""

    at_s: float


@dataclass(frozen=True)
class EstimatorAt:
    """Answer (any) once the LTE estimator has processed the samples up to ``t_s``."""

    t_s: float


@dataclass(frozen=True)
class ResetEstimator:
    """Answer: (success, message) of the estimator's reset."""


@dataclass(frozen=True)
class SummarizeEstimator:
    """Answer: the estimator's summary JSON text, or None if it refused."""


@dataclass(frozen=True)
class Announce:
    """Tell the user (the node's state status). Answer: None."""

    message: str
    values: tuple = ()


@dataclass(frozen=True)
class ConductSettings:
    """How a step is conducted (the node's parameters of the same names)."""

    settle_periods: int = 20
    settle_window: int = 3
    settle_tol: float = 1e-4
    max_settle_periods: int = 5000
    max_retries: int = 2
    step_timeout_s: float = 600.0
    use_estimator: bool = True


StepProcedure = Generator[Any, Any, StepRow]


def run_step(index: int, step: Step, pinion_teeth: int,
             settings: Callable[[], ConductSettings],
             clock: Callable[[], float] = time.monotonic) -> StepProcedure:
    """Conduct ``step`` (see the module); returns its row. ``settings()`` is read where a
    setting is used (a change applies from then on); ``clock``: wall seconds."""
    t0 = clock()
    retries = int(settings().max_retries)
    for attempt in range(retries + 1):
        try:
            measured, lte = yield from _attempt(step, pinion_teeth, settings, clock, t0)
            return StepRow(index, step, measured, lte, retries=attempt)
        except Disturbed as exc:
            yield Announce(f'step {index} ({step.describe()}): {exc}; '
                           + ('retrying' if attempt < retries else 'giving up'),
                           (('index', index), ('attempt', attempt + 1)))
    raise StepFailed(f'the operating point was changed by someone else {retries + 1} times')


def _next_period(settings, clock, t0: float):
    """The next period status (bounded by step_timeout_s for the whole step)."""
    limit = float(settings().step_timeout_s)
    if clock() - t0 > limit:
        raise StepFailed(f'step not finished within step_timeout_s = {limit:g} s')
    return (yield NextPeriod())


def _attempt(step: Step, teeth: int, settings, clock, t0: float):
    # 1. modification, load, speed; release
    if step.by_name:
        yield SetParameters(DYNAMICS, 'set the scheme', 'modification',
                            {'scheme': step.scheme.name})
    else:
        yield SetParameters(DYNAMICS, 'set the modification', 'modification',
                            {'scheme': '', 'modification_a': float(step.scheme.a),
                             'modification_b': float(step.scheme.b),
                             'modification_lead_slope_um': to_um(step.scheme.lead_slope)})
    yield SetParameters(MOTOR, 'set the drive', 'drive',
                        {'torque_Nm': float(step.torque_Nm), 'speed_rpm': float(step.speed_rpm)})
    yield SetParameters(DYNAMICS, 'release gear_dynamics', 'release',
                        {'paused': False, 'hold_at_s': 0.0}, fresh=True)
    # 2. the operating point, then the periodic state; a new op_id of the same operating
    # point (a rebuild) restarts the test, another operating point is a disturbance
    while True:
        v = yield from _next_period(settings, clock, t0)
        if step.matches(v):
            break
    while True:
        op_id = v['op_id']
        s = settings()
        test = PeriodicStateTest(s.settle_periods, s.settle_window, s.settle_tol,
                                 s.max_settle_periods)
        again = False
        while (settled := test.add(v)) is None:
            v = yield from _next_period(settings, clock, t0)
            if v['op_id'] != op_id:
                if not step.matches(v):
                    raise Disturbed(describe_status(v))
                again = True
                break
        if not again:
            break
    # 3. hold at a period boundary, reset the estimator there, collect the window
    at_s = float(v['period_end_s'])
    yield SetParameters(DYNAMICS, 'hold gear_dynamics', 'hold', {'hold_at_s': at_s},
                        fresh=True)
    start = yield HeldAt(at_s)
    use_est = bool(settings().use_estimator)
    if use_est:
        yield EstimatorAt(start)
        ok, message = yield ResetEstimator()
        if not ok:
            raise StepFailed(f'LTE estimator reset refused: {message}')
    yield SetParameters(DYNAMICS, 'collect', 'collect',
                        {'hold_at_s': step.hold_at_s(start, teeth)}, fresh=True)
    window = Window(start, step.collect_periods)
    while not window.complete:
        v = yield from _next_period(settings, clock, t0)
        if v['op_id'] != op_id:
            raise Disturbed(describe_status(v) + ' while collecting')
        window.add(v)
    # 4. the estimator's summary of the same window
    lte: dict[str, Any] = {}
    if use_est:
        yield EstimatorAt(window.end_s)
        text = yield SummarizeEstimator()
        try:
            lte = json.loads(text) if text is not None else {}
        except ValueError:
            lte = {}
    measured = Measurement.from_window(window.statuses, settled=bool(settled),
                                       settle_periods=test.periods)
    return measured, estimator_fields(lte)
