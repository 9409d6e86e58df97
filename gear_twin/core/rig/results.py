"""Result rows of a twin experiment: one :class:`StepRow` per step and the Table 4
analogue (:class:`ExperimentTable`, one :class:`SchemeRow` per scheme).

The RMS acceleration of a collected window is the RMS over its mesh periods: a status
covering n_k periods with period RMS X_k contributes n_k periods, so

    X = sqrt( Σ n_k X_k² / Σ n_k ),

and its relative difference to the core's harmonic-balance RMS X_HB is X / X_HB − 1. A
scheme's table entry is the list of its rows' X and their plain average (Table 4).

The ``to_dict`` methods give the JSON / diagnostic content the ``optimizer`` node
publishes (``optimizer: row``, ``optimizer: table``) and ``gear-twin rig --json`` prints.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any
from collections.abc import Mapping, Sequence

from gear_twin.core.rig.experiment import Step

#: keys of the estimator's summary that repeat the step's own operating point
_OPERATING_KEYS = ('torque_Nm', 'speed_rpm', 'scheme')


@dataclass(frozen=True)
class Measurement:
    """What the twin measured over a step's window (SI; arcseconds for the LTE)."""

    modification_a: float
    modification_b: float
    rms_accel_m_s2: float
    rms_accel_hb_m_s2: float
    rms_accel_hb_sampled_m_s2: float
    periods_collected: int
    window_start_s: float
    window_end_s: float
    settled: bool
    settle_periods: int
    lte_ptp_quasistatic_arcsec: float

    @property
    def rms_rel_diff(self) -> float:
        """X / X_HB − 1 (NaN without a harmonic-balance value)."""
        hb = self.rms_accel_hb_m_s2
        return self.rms_accel_m_s2 / hb - 1.0 if hb else math.nan

    @classmethod
    def from_window(cls, statuses: Sequence[Mapping[str, str]], *, settled: bool,
                    settle_periods: int) -> Measurement:
        """From the period statuses of the window (the last one gives the modification,
        the harmonic-balance values and the quasi-static LTE)."""
        n = [int(v.get('periods', 1)) for v in statuses]
        ms = [float(v['rms_accel_m_s2']) ** 2 for v in statuses]
        last = statuses[-1]
        return cls(
            modification_a=float(last['modification_a']),
            modification_b=float(last['modification_b']),
            rms_accel_m_s2=math.sqrt(sum(a * b for a, b in zip(n, ms)) / sum(n)),
            rms_accel_hb_m_s2=float(last['rms_accel_hb_m_s2']),
            rms_accel_hb_sampled_m_s2=float(last['rms_accel_hb_sampled_m_s2']),
            periods_collected=sum(n),
            window_start_s=float(statuses[0]['period_start_s']),
            window_end_s=float(last['period_end_s']),
            settled=bool(settled), settle_periods=int(settle_periods),
            lte_ptp_quasistatic_arcsec=float(last['lte_ptp_quasistatic_arcsec']))


def estimator_fields(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The LTE estimator's summary as row fields ``lte_<key>`` (numbers as floats)."""
    out: dict[str, Any] = {}
    for k, v in summary.items():
        if k in _OPERATING_KEYS:
            continue
        try:
            out[f'lte_{k}'] = float(v)
        except (TypeError, ValueError):
            out[f'lte_{k}'] = v
    return out


@dataclass(frozen=True)
class StepRow:
    """The result of step ``index``: a measurement, or the ``error`` that ended it."""

    index: int
    step: Step
    measurement: Measurement | None = None
    lte: Mapping[str, Any] = field(default_factory=dict)   # estimator_fields(...)
    retries: int = 0
    error: str = ''

    @property
    def ok(self) -> bool:
        return self.measurement is not None and not self.error

    def to_dict(self) -> dict[str, Any]:
        s = self.step
        out: dict[str, Any] = {'index': self.index, 'scheme': s.scheme.name,
                               'torque_Nm': s.torque_Nm, 'speed_rpm': s.speed_rpm}
        m = self.measurement
        if self.error or m is None:
            out['error'] = self.error
            return out
        out.update({
            'modification_a': m.modification_a, 'modification_b': m.modification_b,
            'rms_accel_m_s2': m.rms_accel_m_s2, 'rms_accel_hb_m_s2': m.rms_accel_hb_m_s2,
            'rms_rel_diff': m.rms_rel_diff,
            'rms_accel_hb_sampled_m_s2': m.rms_accel_hb_sampled_m_s2,
            'periods_collected': m.periods_collected,
            'window_start_s': m.window_start_s, 'window_end_s': m.window_end_s,
            'settled': m.settled, 'settle_periods': m.settle_periods,
            'lte_ptp_quasistatic_arcsec': m.lte_ptp_quasistatic_arcsec,
        })
        if not math.isnan(s.predicted_rms_m_s2):
            out['rms_accel_ga_m_s2'] = s.predicted_rms_m_s2
        if not math.isnan(s.predicted_rms_error_m_s2):
            out['rms_accel_ga_error_m_s2'] = s.predicted_rms_error_m_s2
        out.update(self.lte)
        out['retries'] = self.retries
        return out


@dataclass(frozen=True)
class SchemeRow:
    """One scheme of the Table 4 analogue: the RMS per measured operating point."""

    scheme: str
    loads_Nm: tuple[float, ...]
    speeds_rpm: tuple[float, ...]
    rms_m_s2: tuple[float, ...]

    @property
    def average_m_s2(self) -> float:
        return sum(self.rms_m_s2) / len(self.rms_m_s2)

    def to_dict(self) -> dict[str, Any]:
        return {'loads_Nm': list(self.loads_Nm), 'speeds_rpm': list(self.speeds_rpm),
                'rms_m_s2': list(self.rms_m_s2), 'average_m_s2': self.average_m_s2}


@dataclass(frozen=True)
class ExperimentTable:
    """The Table 4 analogue of an experiment: per scheme (in order of first appearance)
    the measured rows; ``rows`` / ``errors`` count every row; ``ga`` the GA's optimum."""

    schemes: tuple[SchemeRow, ...]
    rows: int
    errors: int
    ga: Mapping[str, Any] | None = None

    @classmethod
    def from_rows(cls, rows: Sequence[StepRow],
                  ga_result: Mapping[str, Any] | None = None) -> ExperimentTable:
        by: dict[str, list[StepRow]] = {}
        for r in rows:
            if r.ok:
                by.setdefault(r.step.scheme.name, []).append(r)
        schemes = tuple(SchemeRow(name, tuple(r.step.torque_Nm for r in rs),
                                  tuple(r.step.speed_rpm for r in rs),
                                  tuple(r.measurement.rms_accel_m_s2 for r in rs))
                        for name, rs in by.items())
        best = ga_result.get('best') if ga_result else None
        return cls(schemes, len(rows), sum(1 for r in rows if not r.ok), best)

    def to_dict(self) -> dict[str, Any]:
        """Per scheme name its :meth:`SchemeRow.to_dict` (the node's ``table``)."""
        return {s.scheme: s.to_dict() for s in self.schemes}

    def status_values(self) -> list[tuple[str, Any]]:
        """The key/values of the ``optimizer: table`` status."""
        vals: list[tuple[str, Any]] = [('rows', self.rows), ('errors', self.errors)]
        for s in self.schemes:
            vals.append((f'{s.scheme}_average_m_s2', s.average_m_s2))
            vals.append((f'{s.scheme}_rms_m_s2', json.dumps(list(s.rms_m_s2))))
        if self.ga is not None:
            vals.append(('ga', json.dumps(self.ga)))
        return vals
