"""The experiment plan of the twin: which operating points the ``optimizer`` node runs, in
which order, and the two tests it applies to the stream of mesh-period statuses.

An :class:`ExperimentPlan` is built from the config and the conductor's settings (mode,
loads, speeds, schemes and (a, b) modifications, mesh periods to collect, GA settings) and
gives the list of :class:`Step` s:

``sweep``
    (config schemes, then the (a, b) modifications) × loads × speeds, load-major inside a
    scheme (Section 3.2 / Table 4);
``lte``
    one step, ``lte_scheme`` at ``lte_torque_Nm`` / ``lte_speed_rpm``, collecting
    N = ⌈revolutions · z₂⌉ mesh periods (Section 3.1);
``optimize``
    the GA (:func:`gear_twin.core.optimize.ga.optimize`) over loads × speeds, then its
    optimum (with the GA's predicted RMS per condition) and the unmodified pair swept;
``idle``
    nothing.

A step collects whole mesh periods: the mesh period of the pinion (z₁ teeth) at n rpm is

    T_m = 60 / (n · z₁)  s,

the window starts at a period boundary t₀ and the dynamics are told to hold a quarter
period before its end, at t₀ + N·T_m − T_m/4 (the hold lands on the next boundary).

:class:`PeriodicStateTest` decides when the response after a change is periodic: at least
``min_periods`` mesh periods and ``window`` + 1 successive period RMS values X_k with

    max X − min X <= tol · max |X|.

:class:`Window` gathers the period statuses of the collected window.

Errors name the quantity (``loads contains -5.0: every value must be in [0.1, 2000] N m``);
the node and the command line map the quantity to their parameter / option names.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any
from collections.abc import Mapping, Sequence

from gear_twin.config.schema import Config, Scheme
from gear_twin.core.optimize.ga import optimize
from gear_twin.core.optimize.objective import EvaluationContext, make_conditions
from gear_twin.core.optimize.verification import Verifier
from gear_twin.errors import GearTwinError
from gear_twin.units import from_um, to_um

MODES = ('sweep', 'lte', 'optimize', 'idle')
#: pinion torques and speeds the conductor accepts (N m, rpm)
LOAD_RANGE_NM = (0.1, 2000.0)
SPEED_RANGE_RPM = (0.01, 8500.0)
#: relative tolerance of an operating point (torque, speed, hold time) reported back
REL_TOL = 1e-9
#: absolute tolerance of the (a, b) coefficients reported back
COEFF_TOL = 1e-12
#: a lead slope the dynamics status reports equals the step's within this (µm; printed with repr)
LEAD_TOL_UM = 1e-9
#: absolute tolerance (s) of a period start against the window start
TIME_TOL_S = 1e-9
#: the conductor holds the dynamics this fraction of a mesh period before the window end
HOLD_LEAD = 0.25
#: the GA optimum's name in the rows
GA_OPTIMUM = Scheme('ga_optimum', 'GA optimum', 0.0, 0.0)


# =========================================================================== checks
def check_mode(mode: str) -> str:
    """``mode`` if it is one of :data:`MODES`, else GearTwinError."""
    if mode not in MODES:
        raise GearTwinError(f"must be one of {', '.join(MODES)}", key="mode", value=mode)
    return mode


def check_values(quantity: str, values: Sequence[Any], lo: float, hi: float,
                 unit: str) -> tuple[float, ...]:
    """The values as floats if there is at least one and each is a finite number in
    [lo, hi]; else GearTwinError naming ``quantity``."""
    values = list(values)
    if not values:
        raise GearTwinError('must not be empty', key=quantity, value=[])
    for v in values:
        if not (isinstance(v, (int, float)) and not isinstance(v, bool)
                and math.isfinite(v) and lo <= v <= hi):
            raise GearTwinError(f'every value must be in [{lo:g}, {hi:g}] {unit}',
                                key=quantity, value=v, sep=' contains ', unit=unit)
    return tuple(float(v) for v in values)


def check_value(quantity: str, value: float, lo: float, hi: float, unit: str) -> float:
    """``value`` as a float if it is finite and in [lo, hi]; else GearTwinError."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi):
        raise GearTwinError(f'must be in [{lo:g}, {hi:g}] {unit}', key=quantity, value=value,
                            unit=unit)
    return float(value)


def modification_pairs(flat: Sequence[float]) -> list[tuple[float, float]]:
    """Flat ``[a1, b1, a2, b2, ...]`` as (a, b) pairs; GearTwinError for an odd length."""
    flat = list(flat)
    if len(flat) % 2:
        raise GearTwinError(f'give a, b pairs (even length), got {len(flat)} values',
                            key='modifications')
    return [(float(flat[i]), float(flat[i + 1])) for i in range(0, len(flat), 2)]


def check_settings(cfg: Config, settings: Mapping[str, Any]) -> None:
    """Check those plan settings present in ``settings`` (keys: the :class:`ExperimentPlan`
    fields ``mode``, ``loads_Nm``, ``speeds_rpm``, ``modifications`` (flat), ``schemes``,
    ``lte_scheme``); GearTwinError naming the quantity."""
    if 'mode' in settings:
        check_mode(settings['mode'])
    if 'loads_Nm' in settings:
        check_values('loads', settings['loads_Nm'], *LOAD_RANGE_NM, 'N m')
    if 'speeds_rpm' in settings:
        check_values('speeds', settings['speeds_rpm'], *SPEED_RANGE_RPM, 'rpm')
    if 'modifications' in settings:
        modification_pairs(settings['modifications'])
    for name in ('schemes', 'lte_scheme'):
        if name in settings:
            for s in (settings[name] if name == 'schemes' else [settings[name]]):
                try:
                    cfg.scheme(s)
                except GearTwinError as exc:        # ConfigError names the scheme
                    raise GearTwinError(str(exc), key=name) from None


def coefficient_scheme(a: float, b: float) -> Scheme:
    """A :class:`Scheme` for an (a, b) given without a name: named and labelled by its
    coefficients (``a=0.00745,b=0.00254``)."""
    label = f'a={a:.6g},b={b:.6g}'
    return Scheme(label, label, float(a), float(b))


def mesh_period_s(speed_rpm: float, pinion_teeth: int) -> float:
    """T_m = 60 / (n · z₁): the mesh period (s) at ``speed_rpm``."""
    return 60.0 / (speed_rpm * pinion_teeth)


# =========================================================================== steps
@dataclass(frozen=True)
class Step:
    """One operating point of an experiment.

    ``by_name``: the dynamics are set to the config scheme ``scheme.name`` (and report that
    name); otherwise to the coefficients ``scheme.a``, ``scheme.b`` (reported as
    ``custom``). ``predicted_rms_m_s2``: the reported optimum's RMS at this condition on
    the GA's grid, the twin's own (optimize mode), ``predicted_rms_error_m_s2`` its
    discretisation error.
    """

    scheme: Scheme
    by_name: bool
    torque_Nm: float
    speed_rpm: float
    collect_periods: int
    predicted_rms_m_s2: float = math.nan
    predicted_rms_error_m_s2: float = math.nan

    def describe(self) -> str:
        return f'{self.scheme.name}, {self.torque_Nm:g} N m, {self.speed_rpm:g} rpm'

    def hold_at_s(self, start_s: float, pinion_teeth: int) -> float:
        """When to hold the dynamics for a window of ``collect_periods`` from ``start_s``:
        t₀ + N·T_m − T_m/4."""
        t_mesh = mesh_period_s(self.speed_rpm, pinion_teeth)
        return start_s + self.collect_periods * t_mesh - HOLD_LEAD * t_mesh

    def matches(self, status: Mapping[str, str]) -> bool:
        """True if a dynamics period status reports this step's operating point."""
        try:
            if abs(float(status['torque_Nm']) - self.torque_Nm) > \
                    REL_TOL * max(1.0, self.torque_Nm):
                return False
            if abs(float(status['speed_rpm']) - self.speed_rpm) > \
                    REL_TOL * max(1.0, self.speed_rpm):
                return False
            if self.by_name:
                return status['scheme'] == self.scheme.name
            return status['scheme'] == 'custom' and \
                abs(float(status['modification_a']) - self.scheme.a) <= COEFF_TOL and \
                abs(float(status['modification_b']) - self.scheme.b) <= COEFF_TOL and \
                abs(float(status.get('modification_lead_slope_um', 0.0)) -
                    to_um(self.scheme.lead_slope)) <= LEAD_TOL_UM
        except (KeyError, ValueError):
            return False


def describe_status(status: Mapping[str, str]) -> str:
    """The operating point a dynamics status reports, for a disturbance message."""
    return (f"gear_dynamics changed to {status.get('scheme')} {status.get('torque_Nm')} N m "
            f"{status.get('speed_rpm')} rpm (op_id {status.get('op_id')})")


@dataclass(frozen=True)
class GaSettings:
    """Settings of the GA run of the optimize mode (see :func:`gear_twin.core.optimize.ga.optimize`)."""

    population: int
    generations: int
    seed: int
    backend: str = 'serial'
    workers: int | None = None        # None: all cores
    scheduler: str | None = None      # dask scheduler address


# =========================================================================== plan
@dataclass(frozen=True)
class ExperimentPlan:
    """What an experiment runs. Build it with :meth:`from_config` (config defaults,
    overridden by keyword); the constructor checks every value (GearTwinError naming the
    quantity: ``mode``, ``loads``, ``speeds``, ``modifications``, ``collect_periods``,
    ``schemes``, ``lte_scheme``, ``lte_torque``, ``lte_speed``, ``lte_revolutions``)."""

    cfg: Config = field(repr=False)
    mode: str
    loads_Nm: tuple[float, ...]
    speeds_rpm: tuple[float, ...]
    schemes: tuple[str, ...]                  # config scheme names of the sweep
    modifications: tuple[tuple[float, float], ...]   # extra (a, b) of the sweep
    collect_periods: int
    lte_scheme: str
    lte_torque_Nm: float
    lte_speed_rpm: float
    lte_revolutions: float
    ga: GaSettings

    def __post_init__(self) -> None:
        check_settings(self.cfg, {'mode': self.mode, 'schemes': self.schemes,
                                  'lte_scheme': self.lte_scheme})
        object.__setattr__(self, 'loads_Nm', check_values('loads', self.loads_Nm,
                                                          *LOAD_RANGE_NM, 'N m'))
        object.__setattr__(self, 'speeds_rpm', check_values('speeds', self.speeds_rpm,
                                                            *SPEED_RANGE_RPM, 'rpm'))
        if int(self.collect_periods) < 1:
            raise GearTwinError(f'collect_periods = {self.collect_periods}: must be >= 1')
        check_value('lte_torque', self.lte_torque_Nm, *LOAD_RANGE_NM, 'N m')
        check_value('lte_speed', self.lte_speed_rpm, *SPEED_RANGE_RPM, 'rpm')
        if not self.lte_revolutions > 0:
            raise GearTwinError(f'lte_revolutions = {self.lte_revolutions}: must be > 0')

    @classmethod
    def from_config(cls, cfg: Config, **settings: Any) -> ExperimentPlan:
        """The plan of the config (``schemes``: the config's and ``unmodified``; loads and
        speeds: ``cfg.operating``; the LTE experiment and GA settings of the config;
        10 mesh periods per step; one gear revolution for the LTE), with ``settings``
        (``modifications`` as (a, b) pairs or flat) replacing fields."""
        lte, ga = cfg.lte_experiment, cfg.optimizer
        values: dict[str, Any] = dict(
            mode='sweep', loads_Nm=tuple(cfg.operating.loads),
            speeds_rpm=tuple(cfg.operating.speeds_rpm),
            schemes=tuple(s.name for s in cfg.schemes) + ('unmodified',),
            modifications=(), collect_periods=10, lte_scheme=lte.scheme,
            lte_torque_Nm=float(lte.torque), lte_speed_rpm=float(lte.speed_rpm),
            lte_revolutions=1.0,
            ga=GaSettings(int(ga.population), int(ga.generations), int(ga.seed)))
        values.update(settings)
        mods = list(values['modifications'])
        if mods and not isinstance(mods[0], (tuple, list)):
            mods = modification_pairs(mods)
        values['modifications'] = tuple((float(a), float(b)) for a, b in mods)
        values['schemes'] = tuple(values['schemes'])
        values['collect_periods'] = int(values['collect_periods'])
        for name in ('lte_torque_Nm', 'lte_speed_rpm', 'lte_revolutions'):
            values[name] = float(values[name])
        return cls(cfg, **values)

    def run_ga(self) -> dict[str, Any]:
        """Run the GA over loads × speeds on the config's pair and verify its best
        candidates beyond its grid; the result as a dict
        (:meth:`gear_twin.core.optimize.ga.OptimizationResult.to_dict`: the verified
        optimum, its error, the GA's own best)."""
        conds = make_conditions(self.loads_Nm, self.speeds_rpm)
        ctx = EvaluationContext.from_config(self.cfg, conditions=conds)
        g = self.ga
        res = optimize(ctx, population=g.population, generations=g.generations,
                       seed=g.seed, progress=False, backend=g.backend, workers=g.workers,
                       scheduler=g.scheduler)
        return res.verified(Verifier.of(ctx)).to_dict()

    @property
    def pinion_teeth(self) -> int:
        return int(self.cfg.pair.teeth[0])

    def steps(self) -> list[Step]:
        """The steps of the sweep / LTE mode (none for idle; optimize: :meth:`ga_steps`)."""
        if self.mode == 'lte':
            periods = int(math.ceil(self.lte_revolutions * self.cfg.pair.teeth[1]))
            return [Step(self.cfg.scheme(self.lte_scheme), True, float(self.lte_torque_Nm),
                         float(self.lte_speed_rpm), periods)]
        if self.mode != 'sweep':
            return []
        schemes = [(self.cfg.scheme(n), True) for n in self.schemes] + \
            [(coefficient_scheme(a, b), False) for a, b in self.modifications]
        return [Step(s, by_name, tq, sp, int(self.collect_periods))
                for s, by_name in schemes for tq in self.loads_Nm for sp in self.speeds_rpm]

    def ga_steps(self, ga_result: Mapping[str, Any]) -> list[Step]:
        """The verification steps of a GA result (``OptimizationResult`` as a dict): its
        optimum with the predicted RMS per condition, then the unmodified pair, each over
        loads × speeds."""
        best = ga_result['best']
        keys = [(float(c['torque_Nm']), float(c['speed_rpm'])) for c in ga_result['conditions']]
        # the twin runs on the GA's grid: its prediction is the design's value there
        predicted = dict(zip(keys, ga_result.get('per_load_rms_ga_grid_m_s2')
                             or ga_result['per_load_rms_m_s2']))
        errors = dict(zip(keys, ga_result.get('per_load_rms_error_m_s2') or ()))
        optimum = Scheme(GA_OPTIMUM.name, GA_OPTIMUM.label, float(best['a']),
                         float(best['b']), from_um(float(best.get('lead_slope_um', 0.0))))
        steps = []
        for scheme, by_name in ((optimum, False), (self.cfg.scheme('unmodified'), True)):
            for tq in self.loads_Nm:
                for sp in self.speeds_rpm:
                    steps.append(Step(scheme, by_name, tq, sp, int(self.collect_periods),
                                      math.nan if by_name else
                                      predicted.get((tq, sp), math.nan),
                                      math.nan if by_name else
                                      errors.get((tq, sp), math.nan)))
        return steps


# =========================================================================== stream tests
class PeriodicStateTest:
    """Feeds on mesh-period statuses after a change (``periods``, ``rms_accel_m_s2``);
    :meth:`add` returns True once periodic (see the module), False once ``max_periods``
    have passed without, None while undecided. ``periods`` counts what was fed."""

    def __init__(self, min_periods: int, window: int, tol: float, max_periods: int) -> None:
        self.min_periods, self.window = int(min_periods), int(window)
        self.tol, self.max_periods = float(tol), int(max_periods)
        self.periods = 0
        self.rms: list[float] = []

    def add(self, status: Mapping[str, str]) -> bool | None:
        self.periods += int(status.get('periods', 1))
        self.rms.append(float(status['rms_accel_m_s2']))
        w = self.window
        if self.periods >= self.min_periods and len(self.rms) > w:
            last = self.rms[-(w + 1):]
            ref = max(abs(x) for x in last) or 1.0
            if max(last) - min(last) <= self.tol * ref:
                return True
        if self.periods >= self.max_periods:
            return False
        return None


class Window:
    """The period statuses of a collected window: those starting at or after
    ``start_s`` until ``periods`` mesh periods are in."""

    def __init__(self, start_s: float, periods: int) -> None:
        self.start_s, self.periods = float(start_s), int(periods)
        self.statuses: list[Mapping[str, str]] = []

    @property
    def complete(self) -> bool:
        return sum(int(v.get('periods', 1)) for v in self.statuses) >= self.periods

    def add(self, status: Mapping[str, str]) -> None:
        if float(status['period_start_s']) >= self.start_s - TIME_TOL_S:
            self.statuses.append(status)

    @property
    def end_s(self) -> float:
        return float(self.statuses[-1]['period_end_s'])


def ga_summary(ga_result: Mapping[str, Any]) -> tuple[str, list[tuple[str, Any]]]:
    """The message and key/values that announce a GA result (``OptimizationResult`` as a
    dict) before its verification."""
    best = ga_result['best']
    err = ga_result.get('objective_error_m_s2')
    message = (f'GA done: a={best["a"]:.6g} b={best["b"]:.6g} objective '
               f'{ga_result["objective_m_s2"]:.6g} m/s2'
               + ('' if err is None else f' +- {err:.2g} (verified beyond the GA grid)') +
               f' ({ga_result["evaluations"]} evaluations)')
    values = [('ga_a', best['a']), ('ga_b', best['b']),
              ('ga_tip_relief_um', best.get('tip_relief_um')),
              ('ga_crown_um', best.get('crown_um')),
              ('ga_objective_m_s2', ga_result['objective_m_s2']),
              ('ga_evaluations', ga_result['evaluations']),
              ('ga_elapsed_s', ga_result['elapsed_s'])]
    if err is not None:
        values += [('ga_objective_error_m_s2', err),
                   ('ga_grid_objective_m_s2', ga_result.get('ga_objective_m_s2'))]
    return message, values
