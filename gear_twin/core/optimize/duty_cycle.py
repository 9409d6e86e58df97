"""The duty cycle as the objective's working conditions, and X over the torque x speed plane.

A duty cycle (:mod:`gear_twin.core.duty`: speed trace -> vehicle -> histogram) gives kept
bins jk with mean pinion torque T̄_jk, mean pinion speed n̄_jk and drive-time weight w_jk
(Σ w = 1). They are fed, unchanged, to the existing objective (Eq. 34,
:func:`~gear_twin.core.optimize.objective.evaluate`) and GA
(:func:`~gear_twin.core.optimize.ga.optimize`):

    f_duty(mod) = Σ_jk w_jk X(mod; T̄_jk, n̄_jk)

One TVMS fit per candidate (three LTCA loads, Eq. 23) serves every torque of the map; the
receptance is computed once per distinct speed (the context's cache). The fit is an
interpolation between its three loads, so the duty-cycle context (:func:`duty_context`)
fits at loads spanning the map (``duty_cycle.fit_loads_Nm``, default the lowest and
highest condition torque T_lo, T_hi and sqrt(T_lo T_hi)) instead of the paper's
100/250/400 N·m: a WLTC map reaches down to ~10 N·m, where the 100-400 N·m fit of a
large tip relief extrapolates to a negative stiffness. The pair's compliance is shared.

:func:`duty_objective` gives the objective with its uncertainty from two independent
re-evaluations (module-level figures in docs/working-map.md):

* **TVMS fit**: the same map with the stiffness of a direct LTCA at every condition
  torque (:class:`DirectLtcaProvider`, secant K = F_n / Z, no fit): δ_fit = f − f_direct;
* **binning**: the map with half-width torque and speed bins against the default map,
  both through one fit spanning the finer map: δ_bin = f_fine − f_coarse;

and u = sqrt(δ_fit² + δ_bin²) (m/s²), reported with the two parts.

:func:`x_map` evaluates X of one design over a full torque x speed grid (equal weights,
the objective's code path) for the report's heat map; the duty-cycle weights are
overlaid there, not mixed into X.

>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.flank.modification import PhysicalModification
>>> cfg = load_config()
>>> dm = duty_cycle_map(cfg)
>>> dctx = duty_context(EvaluationContext.from_config(cfg), dm)
>>> [round(T, 1) for T in dctx.cfg.ltca.fit_loads]
[9.4, 32.5, 111.8]
>>> ev = evaluate(PhysicalModification(20e-6, 10e-6), dctx)
>>> len(ev.per_condition_rms) == len(dm.conditions), ev.objective > 0
(True, True)
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gear_twin.config.variation import with_section
from gear_twin.core.duty.histogram import DutyMap, duty_map
from gear_twin.core.duty.trace import load_trace
from gear_twin.core.duty.vehicle import LIMIT_REL_TOL, OperatingPoints, operating_points
from gear_twin.core.optimize.ga import optimize
from gear_twin.core.optimize.objective import (Condition, EvaluationContext, TvmsProvider,
                                               evaluate)
from gear_twin.core.pair import GearPair
from gear_twin.errors import ConfigError
from gear_twin.units import RPM

#: the automatic fit loads span at least this factor (T_hi / T_lo)
FIT_SPAN = 4.0


def duty_cycle_points(cfg, trace: str | None = None, base_dir=None) -> OperatingPoints:
    """Operating points of the config's vehicle on ``trace`` (default ``duty_cycle.trace``:
    a shipped trace name or a CSV path, relative to the config file's folder)."""
    if cfg.duty_cycle is None:
        raise ConfigError("duty_cycle: section missing (trace, torque_bin_Nm, ...)")
    if trace is None and base_dir is None and Path(cfg.source).is_file():
        base_dir = Path(cfg.source).parent
    return operating_points(cfg.vehicle, load_trace(trace or cfg.duty_cycle.trace, base_dir))


def duty_cycle_map(cfg, trace: str | None = None, torque_bin_Nm: float | None = None,
                   speed_bin_rpm: float | None = None, min_weight: float | None = None,
                   points: OperatingPoints | None = None) -> DutyMap:
    """The torque x speed map of the config's duty cycle (options override the config)."""
    dc = cfg.duty_cycle
    op = points if points is not None else duty_cycle_points(cfg, trace)
    return duty_map(op, dc.torque_bin_Nm if torque_bin_Nm is None else torque_bin_Nm,
                    dc.speed_bin_rpm if speed_bin_rpm is None else speed_bin_rpm,
                    dc.min_weight if min_weight is None else min_weight)


def duty_conditions(dmap: DutyMap) -> tuple[Condition, ...]:
    """The map's kept bins as working conditions of Eq. 34 (weights sum to 1)."""
    return tuple(Condition(T, n, w) for T, n, w in dmap.conditions)


def duty_fit_loads(dmap: DutyMap, given=None) -> tuple[float, float, float]:
    """The three loads (N·m) of the Eq. 23 fit for the map: ``given`` or (T_lo,
    sqrt(T_lo T_hi), T_hi) of its conditions (spread to a factor 4 if narrower)."""
    if given is not None:
        return tuple(float(v) for v in given)
    T = [c[0] for c in dmap.conditions]
    lo, hi = min(T), max(T)
    if hi < FIT_SPAN * lo:
        mid = math.sqrt(lo * hi)
        lo, hi = mid / math.sqrt(FIT_SPAN), mid * math.sqrt(FIT_SPAN)
    return lo, math.sqrt(lo * hi), hi


def duty_context(ctx, dmap: DutyMap, fit_loads=None):
    """``ctx`` on the map's conditions; with the LTCA provider, a pair (sharing the
    compliance) whose TVMS fit loads span the map (:func:`duty_fit_loads`, default
    ``cfg.duty_cycle.fit_loads_Nm``)."""
    conds = duty_conditions(dmap)
    if not isinstance(ctx.provider, TvmsProvider):
        return ctx.with_conditions(conds)
    given = fit_loads if fit_loads is not None else \
        (ctx.cfg.duty_cycle.fit_loads_Nm if ctx.cfg.duty_cycle is not None else None)
    loads = duty_fit_loads(dmap, given)
    cfg = with_section(ctx.cfg, "ltca", fit_loads=tuple(sorted(float(x) for x in loads)))
    pair = GearPair(cfg, ctx.geo, ctx.pair.compliance)
    return EvaluationContext(pair, ctx.model, conds, TvmsProvider(pair))


def evaluate_duty_cycle(dctx, mod):
    """Eq. 34 over the duty cycle: the existing objective on a :func:`duty_context`."""
    return evaluate(mod, dctx)


def optimize_duty_cycle(dctx, **ga):
    """The GA (:func:`~gear_twin.core.optimize.ga.optimize`, same keywords) on a
    :func:`duty_context`."""
    return optimize(dctx, **ga)


class DirectLtcaProvider:
    """Mesh stiffness from a direct LTCA at each torque (no three-load fit): the secant
    stiffness K = F_n / Z of :meth:`gear_twin.core.pair.GearPair.ltca` (the reference of
    the fit; ~40 ms per torque, so for checks, not for the GA)."""

    name = "ltca-direct"

    def __init__(self, pair: GearPair) -> None:
        if pair.cfg.ltca.stiffness_definition != "secant":
            raise ConfigError("ltca.stiffness_definition = "
                              f"{pair.cfg.ltca.stiffness_definition!r}: the direct LTCA "
                              f"reference gives the secant stiffness only")
        self.pair = pair

    def curves(self, mod, torques, misalignment=None, warm=None, deviation=None) -> list:
        return self.curves_and_state(mod, torques, misalignment, warm, deviation)[0]

    def curves_and_state(self, mod, torques, misalignment=None, warm=None, deviation=None):
        """(secant curves, the LTCA results: the next warm start), the provider protocol of
        :class:`~gear_twin.core.optimize.objective.TvmsProvider`; no tolerance deviations
        (the robust objective's points go through the fit)."""
        if deviation is not None and any(deviation):
            raise ConfigError("the direct LTCA reference takes no tolerance deviations: "
                              "use the three-load fit for the robust objective")
        res = self.pair.ltca(mod, [float(T) for T in torques], misalignment, warm)
        return [np.asarray(r.stiffness, dtype=float) for r in res], res

    def from_physical(self, cand):
        return self.pair.from_physical(cand)

    def to_physical(self, mod):
        return self.pair.to_physical(mod)


@dataclass(frozen=True)
class DutyObjective:
    """Eq. 34 over a duty map with its uncertainty (m/s²; see the module docstring)."""

    objective: float
    direct_ltca: float
    fit_error: float          # objective − direct_ltca
    binning_error: float      # half-width bins − default bins (same fit)
    per_condition_rms: tuple

    @property
    def uncertainty(self) -> float:
        return math.hypot(self.fit_error, self.binning_error)

    def to_dict(self) -> dict:
        return {"objective_m_s2": self.objective, "uncertainty_m_s2": self.uncertainty,
                "direct_ltca_m_s2": self.direct_ltca, "fit_error_m_s2": self.fit_error,
                "binning_error_m_s2": self.binning_error,
                "per_condition_rms_m_s2": list(self.per_condition_rms)}


def finer_map(cfg, dmap: DutyMap, points: OperatingPoints) -> DutyMap:
    """The map of ``points`` with half-width torque and speed bins (and a quarter of the
    weight threshold, so that it covers at least the same drive time)."""
    return duty_map(points, float(dmap.torque_edges_Nm[1]) / 2,
                    float(dmap.speed_edges_rpm[1]) / 2, dmap.min_weight / 4)


def duty_objective(dctx, mod, fine: DutyMap, fine_ctx=None) -> DutyObjective:
    """Eq. 34 on ``dctx`` (a :func:`duty_context`) and its uncertainty; ``fine`` is
    :func:`finer_map` of the same points, ``fine_ctx`` a :func:`duty_context` of it (made
    if not given; pass one to share its fits between designs)."""
    ev = evaluate(mod, dctx)
    ref_ctx = EvaluationContext(dctx.pair, dctx.model, dctx.conditions,
                                DirectLtcaProvider(dctx.pair))
    direct = evaluate(mod, ref_ctx).objective
    fctx = fine_ctx if fine_ctx is not None else duty_context(dctx, fine)
    f_fine = evaluate(mod, fctx).objective
    f_coarse = evaluate(mod, fctx.with_conditions(dctx.conditions)).objective
    return DutyObjective(ev.objective, direct, ev.objective - direct, f_fine - f_coarse,
                         ev.per_condition_rms)


@dataclass(frozen=True)
class XMap:
    """X (Eq. 35, m/s²) of one design at every torque x speed of a grid:
    ``rms[j, k]`` at ``torques_Nm[j]``, ``speeds_rpm[k]``."""

    torques_Nm: np.ndarray
    speeds_rpm: np.ndarray
    rms: np.ndarray
    modification: dict

    def to_dict(self) -> dict:
        return {"torques_Nm": self.torques_Nm, "speeds_rpm": self.speeds_rpm,
                "rms_accel_m_s2": self.rms, "modification": dict(self.modification)}


def envelope_grid(veh, torques: int = 16, speeds: int = 16):
    """(torques N·m, speeds rpm): bin centres of equidistant grids over the motor's
    torque and speed range."""
    T = veh.motor_max_torque * (np.arange(torques) + 0.5) / torques
    n = veh.motor_max_speed_rpm * (np.arange(speeds) + 0.5) / speeds
    return T, n


def map_grid(dmap: DutyMap, veh):
    """(torques N·m, speeds rpm) of the duty map's plane: its torque bin centres and the
    centres of bins of the same speed width up to the motor's top speed."""
    w = float(dmap.speed_edges_rpm[1] - dmap.speed_edges_rpm[0])
    n = (np.arange(max(1, int(math.ceil(veh.motor_max_speed_rpm / w)))) + 0.5) * w
    return dmap.torque_centres_Nm, n[n <= veh.motor_max_speed_rpm]


def x_map(ctx, mod, torques_Nm, speeds_rpm, vehicle=None) -> XMap:
    """X of ``mod`` at every (torque, speed) of the grid, through :func:`evaluate`;
    with ``vehicle``, points beyond the motor's power (T·ω > P_max) are NaN (not
    reachable, not evaluated)."""
    T = np.asarray(torques_Nm, dtype=float)
    n = np.asarray(speeds_rpm, dtype=float)
    reach = np.ones((T.size, n.size), dtype=bool)
    if vehicle is not None:
        reach = np.outer(T, n * RPM) <= vehicle.motor_max_power * (1 + LIMIT_REL_TOL)
    jj, kk = np.nonzero(reach)
    conds = tuple(Condition(float(T[j]), float(n[k]), 1.0 / jj.size) for j, k in zip(jj, kk))
    ev = evaluate(mod, ctx.with_conditions(conds))
    X = np.full((T.size, n.size), np.nan)
    X[jj, kk] = ev.per_condition_rms
    m = ctx.modification(mod)
    return XMap(T, n, X, {"a": float(m.a), "b": float(m.b)})
