"""A design evaluated as measured: the LTCA and the Eq. 34 objective of a measured flank.

:class:`MeasuredFlankProvider` is a stiffness provider (the interface of
:class:`~gear_twin.core.optimize.objective.TvmsProvider`) whose flank gaps are those of a
measured :class:`~gear_twin.core.flank.topography.Topography` instead of the generated
flank of the candidate: the gap of every contact cell is the measured normal deviation
at its (roll, face), plus the lead term of the pair's misalignment (Eq. 1 of
:mod:`gear_twin.core.contact.misalignment`; the design's lead slope correction is not
added again — a measured flank carries the ground lead slope). The three-load fit
(Eqs. 21–23) and the dynamics are those of the design path, so

    evaluate(design, ctx_design)   vs   evaluate(design, ctx_measured)

differ by the measured deviations alone (:func:`evaluate_as_measured`). A measured chart
never replaces the design silently: both objectives are returned side by side.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gear_twin.core.contact.ltca import solve_many
from gear_twin.core.contact.misalignment import lead_gap
from gear_twin.core.contact.tvms import fit
from gear_twin.core.flank.topography import Topography
from gear_twin.core.optimize.objective import (
    Evaluation,
    EvaluationContext,
    TvmsProvider,
    evaluate_with_state,
)


class MeasuredFlankProvider(TvmsProvider):
    """TVMS of the pair with the flank gaps of ``topography`` (the candidate's (a, b) is
    ignored; its lead slope correction too: the measured flank carries it)."""

    name = "measured"

    def __init__(self, pair, topography: Topography) -> None:
        super().__init__(pair)
        self.topography = topography
        self._model = None

    def flank_gaps(self) -> np.ndarray:
        """Measured gaps (m) of the compliance's cells (padded layout, 0 outside)."""
        cells = self.pair.compliance.grid.padded()
        out = np.zeros(cells["roll"].shape)
        m = cells["mask"]
        out[m] = self.topography.normal_deviation(cells["roll"][m], cells["face"][m])
        return out

    def gaps(self, torque_Nm: float, misalignment) -> np.ndarray:
        """Flank gaps plus the misalignment's lead term at ``torque_Nm`` (m)."""
        base = self.flank_gaps()
        slope = misalignment.slope(torque_Nm, 0.0)
        if slope == 0.0:
            return base
        comp = self.pair.compliance
        return np.where(comp.mask, base + lead_gap(self.pair.geo, comp.face, slope), 0.0)

    def tvms_model(self, mod, misalignment=None, warm=None):
        mis = self.pair.misalignment if misalignment is None else misalignment
        torques = list(self.pair.cfg.ltca.fit_loads)
        g = np.stack([self.gaps(T, mis) for T in torques])
        return fit(solve_many(self.pair.compliance, g, torques),
                   self.pair.cfg.ltca.stiffness_definition)


@dataclass(frozen=True)
class AsMeasured:
    """The design's objective (m/s², Eq. 34) as designed and as measured, per condition
    too; ``extrapolated`` the share of the active flank outside the measured grid."""

    design: Evaluation
    measured: Evaluation
    extrapolated: float
    source: str

    @property
    def change(self) -> float:
        """Relative change of the objective, measured vs design."""
        return self.measured.objective / self.design.objective - 1.0


def evaluate_as_measured(mod, ctx: EvaluationContext, topography: Topography) -> AsMeasured:
    """Evaluate ``mod`` on ``ctx`` as designed and with the measured flank ``topography``
    (same pair, conditions, dynamics; nominal misalignment, never the robust mean)."""
    design = evaluate_with_state(mod, ctx)[0]
    measured_ctx = EvaluationContext(ctx.pair, ctx.model, ctx.conditions,
                                     MeasuredFlankProvider(ctx.pair, topography))
    measured = evaluate_with_state(mod, measured_ctx)[0]
    s_sap, s_tip = ctx.geo.path_of_contact
    half = 0.5 * ctx.geo.face_width[0]
    return AsMeasured(design, measured,
                      topography.extrapolated((s_sap, s_tip), (-half, half)),
                      topography.source)
