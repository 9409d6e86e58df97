"""GearPair: one gear pair's config, geometry and the caches built from them.

Everything downstream of the config needs the same three things: the :class:`Config`,
the derived :class:`~gear_twin.core.geometry.GearGeometry` and the tooth compliance
(:func:`~gear_twin.core.contact.compliance.build_compliance`, the expensive part, or with
``ltca.compliance: fe`` :func:`~gear_twin.core.contact.fe.build.fe_compliance`) at the
config's discretisation (``ltca.positions_per_mesh_cycle`` × ``ltca.points_per_contact_line``;
:meth:`GearPair.with_discretisation` gives the same pair at another). A :class:`GearPair`
owns them and caches what is computed from them per modification:

* the unloaded-TCA gaps of a modification (:func:`gear_twin.core.flank.tca.gap_field`),
* LTCA results per (modification, torque) (:func:`gear_twin.core.contact.ltca.solve_many`),
* the three-load TVMS fit per (modification, stiffness definition)
  (:func:`gear_twin.core.contact.tvms.fit`, Eqs. 21-23),

each also per misalignment (:class:`~gear_twin.core.contact.misalignment.Misalignment`; the
pair's nominal one, ``pair.misalignment``, comes from ``cfg.misalignment``): the gaps of a
modification with lead slope correction C_β at torque T are the generated flank's
deviations plus the lead term of Eq. 1 of :mod:`gear_twin.core.contact.misalignment`
with the slope f(T) = f_ma + f_Hβ + C_β + s_sh T. Only the gaps change with the
misalignment: the compliance is the same (one build per geometry and grid).

    Z_k(P) = c1_k + c2_k P + c3_k P^(2/3),   K_k(P) = P / Z_k(P)   (secant, Eq. 21).

It is the one such cache of the product: the optimizer's stiffness provider
(:class:`TvmsProvider`, defined here beside the pair it wraps), the report,
the ``gear_dynamics`` plant and the CLI commands all hold a ``GearPair``. It pickles with
its built compliance and without the per-modification caches (process-pool and Dask
workers receive one copy each). The compliance builder keeps its own memo keyed by the
geometry (so two pairs of one geometry share one build); the modification-dependent
caches exist only here.
"""
from __future__ import annotations

from collections import OrderedDict
from typing import Any
from collections.abc import Sequence

import numpy as np

from gear_twin.config.schema import Config
from gear_twin.core.admissible import check
from gear_twin.core.contact.compliance import ToothCompliance, build_compliance, options_of
from gear_twin.core.contact.fe.build import fe_compliance
from gear_twin.core.contact.ltca import LtcaResult, results_of, solve_fit_loads, solve_many
from gear_twin.core.contact.misalignment import (
    Misalignment,
    lead_gap,
    misalignment_from_config,
)
from gear_twin.core.contact.tvms import TvmsModel, fit
from gear_twin.core.flank.modification import Modification, PhysicalModification
from gear_twin.core.flank.physical import from_physical, to_physical
from gear_twin.core.flank.tca import gap_field
from gear_twin.core.geometry import GearGeometry
from gear_twin.errors import GearTwinError, short_repr
from gear_twin.runtime.progress import progress

#: modifications whose gaps / LTCA results / TVMS fits are kept (least recently used go)
CACHE_SIZE = 32
#: :meth:`GearPair.tvms` fits Eq. 23 on :func:`~gear_twin.core.contact.ltca.solve_fit_loads`
#: (the same solve without the LtcaResults; :meth:`GearPair.ltca` builds them later from
#: the loads it keeps, :func:`~gear_twin.core.contact.ltca.results_of`, without solving
#: again) unless the pair holds the LTCA results of the fit loads already; False: through
#: :meth:`GearPair.ltca` (the reference, bit-identical: test_ltca_threads.py)
LEAN_FIT = True
#: design (tip relief, crown; m) and step (m) of :meth:`GearPair.amount_sensitivity`
SENS_TIP, SENS_CROWN, SENS_STEP = 10e-6, 30e-6, 5e-6


def _key(mod: Modification) -> tuple[float, float, float]:
    return (float(mod.a), float(mod.b), float(mod.lead_slope))


class _Lru(OrderedDict):
    """A small least-recently-used dict (``CACHE_SIZE`` entries)."""

    def get_or(self, key, make):
        if key in self:
            self.move_to_end(key)
            return self[key]
        value = self[key] = make()
        while len(self) > CACHE_SIZE:
            self.popitem(last=False)
        return value


class GearPair:
    """A gear pair: ``cfg``, ``geo`` and the compliance / gap / LTCA / TVMS caches.

    ``compliance`` may be given (an already built one, e.g. at another discretisation);
    by default it is built on first use at the config's discretisation.
    """

    def __init__(self, cfg: Config, geo: GearGeometry | None = None,
                 compliance: ToothCompliance | None = None,
                 misalignment: Misalignment | None = None) -> None:
        self.cfg = cfg
        checked_geo = check(self.cfg)   # refuses a pair the models cannot compute
        self.geo = geo if geo is not None else checked_geo
        self._compliance = compliance
        #: the nominal misalignment (default: ``cfg.misalignment``)
        self.misalignment = misalignment if misalignment is not None else \
            misalignment_from_config(self.cfg, self.geo)
        self._clear()

    def _clear(self) -> None:
        #: three-load fits this pair has computed (cache misses of :meth:`tvms`)
        self.tvms_fits = 0
        self._gaps: _Lru = _Lru()
        self._ltca: _Lru = _Lru()
        self._solved: _Lru = _Lru()      # load solutions of the lean fits (LEAN_FIT)
        self._tvms: _Lru = _Lru()
        self._sens = None

    # ------------------------------------------------------------------ compliance
    @property
    def compliance(self) -> ToothCompliance:
        """The tooth compliance (m/N) at the config's discretisation (built once)."""
        if self._compliance is None:
            self._compliance = self._build_compliance(self.cfg.ltca.positions_per_mesh_cycle,
                                                      self.cfg.ltca.points_per_contact_line)
        return self._compliance

    def _build_compliance(self, n_positions: int, points_per_line: int) -> ToothCompliance:
        """The compliance ``ltca.compliance`` chooses: ``slice`` (analytic) or ``fe``
        (FE influence coefficients, built once per geometry and cached on disk); the
        slice model with the config's ``slice_compliance`` parameters."""
        if self.cfg.fe.compliance == "fe":
            return fe_compliance(self.geo, n_positions, points_per_line, self.cfg.fe,
                                 progress=progress)
        return build_compliance(self.geo, n_positions, points_per_line,
                                options_of(self.cfg.slice_compliance))

    def with_discretisation(self, n_positions: int | None = None,
                            points_per_line: int | None = None) -> GearPair:
        """The same pair with its compliance at ``n_positions`` mesh positions per mesh
        cycle and ``points_per_line`` cells per contact line (None: the config's
        ``ltca.positions_per_mesh_cycle`` / ``ltca.points_per_contact_line``); the new
        pair has its own (empty) per-modification caches."""
        comp = self._build_compliance(n_positions or self.cfg.ltca.positions_per_mesh_cycle,
                                      points_per_line or self.cfg.ltca.points_per_contact_line)
        return GearPair(self.cfg, self.geo, comp, self.misalignment)

    # ------------------------------------------------------------------ modifications
    def modification(self, candidate: Any) -> Modification:
        """A :class:`Modification` from a Modification, a :class:`PhysicalModification`
        (tip relief and crown, m), anything with ``a`` and ``b`` (a config scheme) or an
        ``(a, b)`` pair."""
        if isinstance(candidate, Modification):
            return candidate
        if isinstance(candidate, PhysicalModification):
            return self.from_physical(candidate)
        if hasattr(candidate, "a") and hasattr(candidate, "b"):
            return Modification(float(candidate.a), float(candidate.b))
        try:
            a, b = candidate
            return Modification(float(a), float(b))
        except (TypeError, ValueError):
            raise GearTwinError(f"modification = {short_repr(candidate)}: must be a "
                                f"Modification, a PhysicalModification, a scheme or (a, b)"
                                ) from None

    def to_physical(self, mod: Modification) -> PhysicalModification:
        """Tip relief, root relief and crown (m) of ``mod`` measured on the pinion flank."""
        return to_physical(mod, self.geo, self.cfg.modification)

    def from_physical(self, physical: PhysicalModification) -> Modification:
        """The (a, b) that give ``physical.tip_relief`` and ``physical.crown`` (m), with
        the lead slope correction ``physical.lead_slope``."""
        m = from_physical(physical.tip_relief, physical.crown, self.geo,
                          self.cfg.modification)
        lead = float(physical.lead_slope)
        return m if lead == 0.0 else Modification(m.a, m.b, lead)

    # ------------------------------------------------------------------ cached analyses
    def _mis(self, misalignment: Misalignment | None) -> Misalignment:
        return self.misalignment if misalignment is None else misalignment

    def flank_gaps(self, mod: Modification) -> np.ndarray:
        """Gaps (m) of the generated flank of ``mod`` (a, b) alone: no lead term."""
        mod = self.modification(mod)
        return self._gaps.get_or((float(mod.a), float(mod.b)), lambda: gap_field(
            self.geo, mod, self.cfg.modification).padded(self.compliance.grid))

    def gaps(self, mod: Modification, torque_Nm: float = 0.0,
             misalignment: Misalignment | None = None) -> np.ndarray:
        """Initial normal gaps (m) of the compliance's contact cells for ``mod`` under
        ``misalignment`` (default: the pair's) at the pinion torque ``torque_Nm`` (N·m;
        it matters only for the shafts' tilt)."""
        mod = self.modification(mod)
        mis = self._mis(misalignment)
        base = self.flank_gaps(mod)
        slope = mis.slope(torque_Nm, mod.lead_slope)
        if slope == 0.0:
            return base
        comp = self.compliance
        return np.where(comp.mask, base + lead_gap(self.geo, comp.face, slope), 0.0)

    def ltca(self, mod: Modification, torques_Nm: Sequence[float],
             misalignment: Misalignment | None = None, warm=None) -> list[LtcaResult]:
        """LTCA results of ``mod`` at ``torques_Nm`` (N·m) under ``misalignment``
        (default: the pair's), cached per torque. ``warm``: LTCA results at the same
        torques of a neighbouring case (another misalignment / tolerance point) whose
        loads start the contact solver (:func:`~gear_twin.core.contact.ltca.solve_many`)."""
        mod = self.modification(mod)
        mis = self._mis(misalignment)
        per_torque = self._ltca.get_or(_key(mod) + mis.key(), dict)
        todo = [float(T) for T in torques_Nm if float(T) not in per_torque]
        held = self._solved.get(_key(mod) + mis.key()) or {}
        if todo and all(T in held for T in todo):      # a lean fit solved them: no solve
            g, _ = self._solve_inputs(mod, todo, mis, None)
            for T, r in zip(todo, results_of(self.compliance, g, [held[T] for T in todo])):
                per_torque[T] = r
        elif todo:
            g, start = self._solve_inputs(mod, todo, mis, warm)
            for T, r in zip(todo, solve_many(self.compliance, g, todo, start=start)):
                per_torque[T] = r
        return [per_torque[float(T)] for T in torques_Nm]

    def _solve_inputs(self, mod: Modification, torques: list[float], mis: Misalignment,
                      warm):
        """(gaps, start) of a contact solve of ``mod`` at ``torques``: one gap field, or
        one per torque under a load-dependent misalignment; the loads of ``warm`` (LTCA
        results or load solutions at the same torques) as the start, else None."""
        if mis.load_dependent:
            g = np.stack([self.gaps(mod, T, mis) for T in torques])
        else:
            g = self.gaps(mod, 0.0, mis)
        start = None
        if warm is not None:
            by_T = {r.torque_Nm: r for r in warm}
            if all(T in by_T for T in torques):
                start = np.stack([by_T[T].loads for T in torques])
        return g, start

    def amount_sensitivity(self) -> tuple[np.ndarray, np.ndarray]:
        """(∂g/∂t, ∂g/∂c): the change of the flank gaps (m per m) per unit tip relief t
        and crown c, central differences of ±SENS_STEP at (SENS_TIP, SENS_CROWN) — the
        gaps are linear in the amounts to 0.3 % of a 10 µm change (test_robust.py)."""
        if self._sens is None:
            h = SENS_STEP

            def g(t, c):
                return self.flank_gaps(self.from_physical(PhysicalModification(t, c)))

            self._sens = ((g(SENS_TIP + h, SENS_CROWN) - g(SENS_TIP - h, SENS_CROWN)) / (2 * h),
                          (g(SENS_TIP, SENS_CROWN + h) - g(SENS_TIP, SENS_CROWN - h)) / (2 * h))
        return self._sens

    def deviated_gaps(self, mod: Modification, deviation: tuple[float, float],
                      misalignment: Misalignment | None = None) -> np.ndarray:
        """The gaps (m) at the fit loads of ``mod`` whose tip relief and crown deviate by
        ``deviation`` = (δt, δc) (m): moved by δt ∂g/∂t + δc ∂g/∂c
        (:meth:`amount_sensitivity`) instead of a new flank; one field (n, m) for all fit
        loads, or one per fit load (L, n, m) under a load-dependent misalignment (the
        shafts' tilt)."""
        mod = self.modification(mod)
        dt, dc = (float(v) for v in deviation)
        Gt, Gc = self.amount_sensitivity()
        g, _ = self._solve_inputs(mod, [float(T) for T in self.cfg.ltca.fit_loads],
                                  self._mis(misalignment), None)
        return g + dt * Gt + dc * Gc

    def tvms_deviated(self, mod: Modification, deviation: tuple[float, float],
                      misalignment: Misalignment | None = None, warm=None) -> TvmsModel:
        """TVMS model (not cached) of ``mod`` at the gaps of :meth:`deviated_gaps`: a
        manufacturing-tolerance point of the robust objective without a new flank
        (``warm``: see :meth:`ltca`)."""
        torques = list(self.cfg.ltca.fit_loads)
        g = self.deviated_gaps(mod, deviation, misalignment)
        start = None
        if warm is not None and [r.torque_Nm for r in warm] == torques:
            start = np.stack([r.loads for r in warm])
        self.tvms_fits += 1
        return fit(solve_many(self.compliance, g, torques, start=start),
                   self.cfg.ltca.stiffness_definition)

    def tvms(self, mod: Modification, definition: str | None = None,
             misalignment: Misalignment | None = None, warm=None) -> TvmsModel:
        """TVMS model of ``mod`` under ``misalignment`` (default: the pair's): the
        three-load fit (Eqs. 21-23) at ``ltca.fit_loads`` (``warm``: see :meth:`ltca`)."""
        mod = self.modification(mod)
        mis = self._mis(misalignment)
        definition = definition or self.cfg.ltca.stiffness_definition

        def fit_now() -> TvmsModel:
            self.tvms_fits += 1
            loads = [float(T) for T in self.cfg.ltca.fit_loads]
            cached = self._ltca.get(_key(mod) + mis.key()) or {}
            if LEAN_FIT and not all(T in cached for T in loads):
                # the fit reads the approaches only: no LtcaResult (not cached either)
                g, start = self._solve_inputs(mod, loads, mis, warm)
                solved = solve_fit_loads(self.compliance, g, loads, start=start)
                self._solved.get_or(_key(mod) + mis.key(), dict).update(
                    zip(loads, solved))   # what ltca() builds its results from
                return fit(solved, definition)
            return fit(self.ltca(mod, loads, mis, warm), definition)

        return self._tvms.get_or(_key(mod) + mis.key() + (definition,), fit_now)

    def stiffness_provider(self) -> TvmsProvider:
        """The mesh stiffness provider of this pair (:class:`TvmsProvider`: its LTCA TVMS),
        for callers that must not import the optimizer (the run-up)."""
        return TvmsProvider(self)

    # ------------------------------------------------------------------ pickling
    def __getstate__(self) -> dict:
        return {"cfg": self.cfg, "geo": self.geo, "_compliance": self.compliance,
                "misalignment": self.misalignment}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._clear()


class TvmsProvider:
    """Mesh stiffness from LTCA: the three-load fit (Eqs. 21-23) of
    :meth:`gear_twin.core.pair.GearPair.tvms` on the pair's cached compliance.

    ``curves(mod, torques)`` → list of (n_positions,) arrays (N/m, normal direction); with
    ``ltca.stiffness_definition: tangent`` arrays of the tangent K_t that carry the
    excitation e of the consistent form F = K_t (y − e)
    (:class:`~gear_twin.core.dynamics.stiffness.TangentCurve`,
    :meth:`~gear_twin.core.contact.tvms.TvmsModel.mesh_stiffness`).
    """

    name = "ltca"

    def __init__(self, pair: GearPair) -> None:
        self.pair = pair

    def tvms_model(self, mod, misalignment=None, warm=None):
        return self.pair.tvms(mod, misalignment=misalignment, warm=warm)

    def curves(self, mod, torques, misalignment=None, warm=None, deviation=None) -> list:
        return self.curves_and_state(mod, torques, misalignment, warm, deviation)[0]

    def curves_and_state(self, mod, torques, misalignment=None, warm=None, deviation=None):
        """(curves, LTCA results at the fit loads: the next warm start). ``deviation``
        (δt, δc) m: tip relief / crown deviations (:meth:`GearPair.tvms_deviated`)."""
        if deviation is not None and any(deviation):
            model = self.pair.tvms_deviated(mod, deviation, misalignment, warm)
        else:
            model = self.tvms_model(mod, misalignment, warm)
        return self.curves_of(model, torques), model.fit_results

    @staticmethod
    def curves_of(model, torques) -> list:
        """The mesh stiffness curves of a fitted TVMS ``model`` at ``torques`` (N m): the
        secant k (N/m) or, with ``tangent``, the tangent K_t carrying its excitation e."""
        if model.definition == "tangent":     # F = K_t (y − e): the curve carries e
            return [model.mesh_stiffness(float(T)) for T in torques]
        return [np.asarray(model.stiffness(float(T)), dtype=float) for T in torques]

    def from_physical(self, cand: PhysicalModification) -> Modification:
        return self.pair.from_physical(cand)

    def to_physical(self, mod) -> PhysicalModification:
        return self.pair.to_physical(mod)
