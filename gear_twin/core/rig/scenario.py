"""The scenarios of the twin graph (``gear-twin rig``), without the graph itself.

A scenario is an experiment on the whole graph (:mod:`gear_twin.nodes.rig` runs it):

``lte-experiment``
    Section 3.1: ``cfg.lte_experiment`` (100 N·m, 14 rpm, scheme 1), the gratings on,
    ``lte_revolutions`` gear revolutions; the row carries the estimator's LTE summary and
    the core LTCA peak-to-peak (:func:`ltca_reference`) for comparison.
``sweep``
    Section 3.2 / Table 4: ``schemes`` and ``modifications`` × ``loads`` × ``speeds_rpm``;
    per row the twin's RMS acceleration next to the core's harmonic-balance value.
``optimize``
    The GA over the loads × speeds, then its optimum and the unmodified pair swept.
``run-up``
    Issue 14: gear_dynamics steps the drive-line plant (``plant: drive_line``), motor_torque
    ramps the PI's speed set-point 0 → ``speeds_rpm[0]`` (default
    ``drive_line.runup_speed_rpm``) in ``runup_duration_s`` at the brake torque
    i12 ``loads[0]``; the recorder keeps the ``/rig/runup`` blocks; ``gear-twin analyze``
    tracks the orders (:mod:`gear_twin.analysis.order_tracking`).

This module holds what defines and reports a scenario: the per-node parameter overrides
(:func:`scenario_parameters`), the outcome (:class:`ScenarioResult`, its ``to_dict`` is
``gear-twin rig --json``), the one-line row summaries and the network precondition
(:func:`check_network_env`). The real-time factor of a run is

    RTF = simulated seconds / wall seconds of the experiment (start-up excluded).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from collections.abc import Mapping, Sequence

from gear_twin.config.schema import Config
from gear_twin.core.pair import GearPair
from gear_twin.errors import GearTwinError
from gear_twin.limits import SCENARIOS
from gear_twin.runtime.rosenv import DEFAULT_DISCOVERY_RANGE, DISCOVERY_RANGE_VAR

# SCENARIOS, the rig's scenarios: defined in the leaf gear_twin.limits
#: the optimizer node's mode of each scenario
MODE = {'lte-experiment': 'lte', 'sweep': 'sweep', 'optimize': 'optimize', 'run-up': 'idle'}
#: pinion torques (N m) and speeds (rpm) a scenario accepts: (0, max]
MAX_LOAD_NM = 2000.0
MAX_SPEED_RPM = 8500.0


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

    def to_dict(self) -> dict[str, Any]:
        return {'scenario': self.scenario, 'bag': str(self.bag), 'ok': self.ok,
                'error': self.error, 'rows': self.rows, 'table': self.table,
                'lte': self.lte, 'ga': self.ga, 'published': self.published,
                'recorded': self.recorded, 'lost': self.lost, 'wall_s': self.wall_s,
                'sim_s': self.sim_s, 'real_time_factor': self.real_time_factor,
                'recorded_messages_per_s': self.recorded_per_s,
                'sustained_messages_per_s': self.sustained_per_s, 'timings': self.timings}


def scenario_parameters(scenario: str, cfg: Config, *, loads: Sequence[float] | None = None,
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
                        config_file: str | None = None,
                        runup_duration_s: float | None = None) -> dict[str, dict[str, Any]]:
    """Per-node parameter overrides of a scenario (merged over config/twin_params.yaml).

    Raises GearTwinError naming the quantity (``scenario``, ``load``, ``speed``, an unknown
    scheme)."""
    if scenario not in SCENARIOS:
        raise GearTwinError(f'scenario {scenario!r}: must be one of {", ".join(SCENARIOS)}')
    lte = cfg.lte_experiment
    loads_given, speeds_given = loads is not None, speeds_rpm is not None
    loads = [float(x) for x in (loads if loads is not None else cfg.operating.loads)]
    speeds = [float(x) for x in (speeds_rpm if speeds_rpm is not None
                                 else cfg.operating.speeds_rpm)]
    if not loads or not speeds:
        raise GearTwinError('loads and speeds must not be empty')
    for v in loads:
        if not (0 < v <= MAX_LOAD_NM):
            raise GearTwinError(f"must be in (0, {MAX_LOAD_NM:g}]", key="load", value=v,
                                shown=f"{v:g} N m", sep=' ')
    for v in speeds:
        if not (0 < v <= MAX_SPEED_RPM):
            raise GearTwinError(f"must be in (0, {MAX_SPEED_RPM:g}]", key="speed", value=v,
                                shown=f"{v:g} rpm", sep=' ')
    names = list(schemes) if schemes is not None else \
        ([s.name for s in cfg.schemes] + ['unmodified'] if not modifications else [])
    if scenario == 'run-up' and schemes is None and not modifications:
        names = ['scheme4']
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
    if scenario == 'run-up':
        _run_up_parameters(cfg, dyn, motor, opt, names, loads if loads_given else None,
                           speeds if speeds_given else None, runup_duration_s)
    return {'gear_dynamics': dyn, 'motor_torque': motor, 'optimizer': opt,
            'lte_estimator': est, 'recorder': {}}


def _run_up_parameters(cfg: Config, dyn: dict, motor: dict, opt: dict,
                       names: Sequence[str], loads, speeds, duration_s) -> None:
    """The run-up's overrides (module docstring): drive-line plant, ramped set-point
    (the recorder's topics and flow topic, ``/rig/runup``, are set by the graph)."""
    dl = cfg.drive_line
    torque = float(loads[0]) if loads else dl.runup_torque
    end = float(speeds[0]) if speeds else dl.runup_speed_rpm
    dur = float(duration_s) if duration_s is not None else dl.runup_duration_s
    if not (0 < dur <= 3600):
        raise GearTwinError(f'runup_duration_s = {dur!r}: must be in (0, 3600]')
    if names:
        dyn['scheme'] = names[0]
    dyn.update(plant='drive_line', torque_Nm=torque, duration_s=dur, flow_consumers=['recorder'],
               publish_truth=True)
    motor.update(torque_Nm=torque, speed_rpm=0.0, speed_ramp_rpm_per_s=end / dur,
                 program_torques_Nm=[torque], program_speeds_rpm=[end],
                 program_dwell_s=[1e6], publish_rate_hz=1000.0)
    opt.update(autostart=False)


def merge_overrides(base: Mapping[str, Mapping[str, Any]],
                    extra: Mapping[str, Mapping[str, Any]] | None) -> dict[str, dict[str, Any]]:
    """``base`` per-node overrides updated by ``extra`` (GearTwinError for an unknown node)."""
    out = {k: dict(v) for k, v in base.items()}
    for node, vals in (extra or {}).items():
        if node not in out:
            raise GearTwinError(f'params: unknown node {node!r}; nodes: {", ".join(out)}')
        out[node].update(vals)
    return out


def ltca_reference(cfg: Config, scheme: str, torque: float) -> dict[str, float]:
    """The core LTCA LTE (″) of the scheme at the torque (what the estimator must match)."""
    res = GearPair(cfg).ltca(cfg.scheme(scheme), [float(torque)])[0]
    return {'ltca_ptp_arcsec': res.lte_ptp_arcsec, 'ltca_mean_arcsec': res.lte_mean_arcsec}


def row_line(r: Mapping[str, Any]) -> str:
    """One readable line of a row (``optimizer: row`` content)."""
    head = f"{r.get('scheme', '?'):>12} {r.get('torque_Nm', math.nan):7.1f} N m " \
           f"{r.get('speed_rpm', r.get('final_speed_rpm', math.nan)):8.1f} rpm"
    if 'error' in r:
        return f'{head}  ERROR {r["error"]}'
    if r.get('scenario') == 'run-up':
        return f"{head}  run-up: {r['samples']} samples in {r['blocks']} blocks, " \
               f"{r['sim_time_s']:.4g} s, final speed {r['final_speed_rpm']:.1f} rpm"
    if 'rms_accel_m_s2' not in r:
        return head
    s = f"{head}  RMS {r['rms_accel_m_s2']:.5g} m/s2 (core {r['rms_accel_hb_m_s2']:.5g}, " \
        f"{100 * r['rms_rel_diff']:+.3f} %)"
    if 'lte_ptp_per_mesh_arcsec' in r:
        s += f"  LTE ptp/mesh {r['lte_ptp_per_mesh_arcsec']:.4g}\""
    return s


def rows_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """A readable table of the rows."""
    return '\n'.join(row_line(r) for r in rows)
