"""Uncertainty of the answer: the recommendation under the parameters the paper does not publish.

The product's answer is a modification (our full-range optimum, ``ours_full``) and a
claim — "the full-range optimum has the lowest average" (Eq. 34 over the working loads)
among our optima (at 100, 300, 400 N·m and over the full range). Both rest on values the
paper does not give. Each *variant* changes ONE of them to a plausible value
(``cfg.uncertainty``; the rest at the config's value) and re-evaluates the FIXED designs
(found with the nominal parameters — the study asks how far the nominal answer moves,
not what each variant's optimum would be):

==========================  =============================================  ===========
parameter                   where                                          rebuilt
==========================  =============================================  ===========
``solid_blank_hf``          Sainsot foundation h_f of a solid blank        compliance
``coupling_length_factor``  face coupling λ / whole depth (Pasternak)      compliance
``rim_coupling``            κ of Eq. 5, foundation shared by adjacent      compliance
                            teeth
``beam_compliance_factor``  × the slice beam compliance of Eq. 2           compliance
``section``                 slice direction (normal plate / transverse)    compliance
``support_damping_ratio``   ζ of the supports, c = 2ζ sqrt(k m)            receptance
``tilt_factor``             × the tilt stiffnesses of the supports         receptance
``mesh_damping_ratio``      ξ of Eq. 17                                    receptance
``torsion_projection``      Eq. 13 torsion term: printed R θ cos φ cos β   receptance
                            (:class:`PrintedTorsionModel`) vs consistent R θ cos β
==========================  =============================================  ===========

The four compliance parameters h_f, λ/h, κ and the beam factor are calibrated to the FE
TVMS (least squares, :mod:`gear_twin.benchmarks.fe`: 1.4, 0.79, 0.26, 0.62 with standard
errors ±0.48, ±0.06, ±0.026, ±0.17; h_f and the beam factor trade against each other).
Their default variants (:class:`~gear_twin.config.schema.UncertaintyConfig`) are the
calibrated values ± about 1–2 standard errors of that fit, widened to the FE's own ≈4 %
uncertainty (h_f only upwards: 1.4 is the lower edge of Sainsot's range).

A compliance variant builds a new :class:`~gear_twin.core.pair.GearPair` on
:func:`~gear_twin.core.contact.compliance.build_compliance` with changed
:class:`~gear_twin.config.schema.ComplianceOptions` (new TVMS fits); a dynamics
variant keeps the nominal pair (its cached TVMS fits) and changes only the dynamic model.
Outputs (:class:`UncertaintyResult`): the recommended design's objective per variant, its
band [min, max] over the nominal and all variants, the tornado (per parameter: the lowest
and highest objective of its variants) and "the claim holds under k of n variants".

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.flank.modification import PhysicalModification as P
>>> from gear_twin.core.optimize.objective import EvaluationContext, SyntheticProvider
>>> ctx = EvaluationContext.from_config(load_config(), provider=SyntheticProvider())
>>> designs = {"ours_400": P(40e-6, 20e-6), "ours_full": P(20e-6, 10e-6)}
>>> res = study(ctx, designs, parameters=("mesh_damping_ratio",), progress=False)
>>> res.n_variants, res.band_m_s2[0] <= res.nominal.recommended_m_s2 <= res.band_m_s2[1]
(2, True)
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, replace
from collections.abc import Mapping, Sequence

from gear_twin.config.variation import with_section
from gear_twin.core.contact.compliance import build_compliance
from gear_twin.core.dynamics.model import DynamicModel
from gear_twin.core.dynamics.shafts_variants import SYSTEM_FACTORS, applies, scaled_config
from gear_twin.core.flank.modification import PhysicalModification
from gear_twin.core.optimize.objective import EvaluationContext, TvmsProvider, evaluate
from gear_twin.core.pair import GearPair
from gear_twin.errors import GearTwinError
# the varied parameters: name -> (label, kind); the recommended design (the product's
# answer) among the designs — defined in the leaf gear_twin.limits
from gear_twin.limits import RECOMMENDED_VARIANT as RECOMMENDED
from gear_twin.limits import UNCERTAINTY_PARAMETERS as PARAMETERS
from gear_twin.units import from_um, to_um



class PrintedTorsionModel(DynamicModel):
    """The 12-DOF model with Eq. 13's torsion term as printed, R_i θ_iz cos φ cos β (ours:
    R_i θ_iz cos β); the mean balance of Eq. 19 then reads F̄ = T1 / (R1 cos β cos φ)."""

    def projection_vector(self):
        g = super().projection_vector()
        c = math.cos(self.phi)
        g[5] *= c
        g[11] *= c
        return g

    def static_force(self, torque_Nm: float) -> float:
        return super().static_force(torque_Nm) / math.cos(self.phi)


@dataclass(frozen=True)
class Variant:
    """One parameter at one value (``value`` None: the nominal run)."""

    parameter: str
    value: float | str | None
    nominal: float | str | None

    @property
    def label(self) -> str:
        if self.value is None:
            return "nominal"
        name = PARAMETERS[self.parameter][0]
        v = f"{self.value:g}" if isinstance(self.value, float) else str(self.value)
        n = f"{self.nominal:g}" if isinstance(self.nominal, float) else str(self.nominal)
        return f"{name} = {v} (nominal {n})"


def nominal_value(ctx, parameter: str):
    """The value of ``parameter`` in the context's pair and model."""
    if PARAMETERS[parameter][1] == "compliance":
        return getattr(ctx.pair.compliance.options, parameter)
    return {"support_damping_ratio": ctx.cfg.supports.damping_ratio,
            "tilt_factor": 1.0, **dict.fromkeys(SYSTEM_FACTORS, 1.0),
            "mesh_damping_ratio": ctx.cfg.dynamics.mesh_damping_ratio,
            "torsion_projection": "printed" if isinstance(ctx.model, PrintedTorsionModel)
            else "consistent"}[parameter]


def variants(ctx, parameters: Sequence[str] | None = None) -> list[Variant]:
    """The variants of ``cfg.uncertainty`` for ``parameters`` (default: all), in order."""
    names = tuple(PARAMETERS) if parameters is None else tuple(parameters)
    for p in names:
        if p not in PARAMETERS:
            raise GearTwinError(f"parameters = {p!r}: unknown; known: {', '.join(PARAMETERS)}")
    out = []
    for p in names:
        if p in SYSTEM_FACTORS and not applies(p, ctx.cfg):
            continue                         # shaft stiffness: the lumped model has no shaft
        for v in getattr(ctx.cfg.uncertainty, p):
            out.append(Variant(p, v if isinstance(v, str) else float(v), nominal_value(ctx, p)))
    return out


def variant_context(ctx, variant: Variant) -> EvaluationContext:
    """The evaluation context of ``ctx`` with ``variant`` applied (module docstring)."""
    p, v = variant.parameter, variant.value
    if v is None:
        return ctx
    cfg, geo = ctx.cfg, ctx.geo
    if PARAMETERS[p][1] == "compliance":
        comp = ctx.pair.compliance
        opts = replace(comp.options, **{p: v})
        pair = GearPair(cfg, geo, build_compliance(geo, comp.grid.n_positions,
                                                   comp.grid.points_per_line, opts))
        provider = TvmsProvider(pair) if isinstance(ctx.provider, TvmsProvider) \
            else ctx.provider
        return EvaluationContext(pair, ctx.model, ctx.conditions, provider)
    if p == "torsion_projection":
        model = PrintedTorsionModel(cfg, geo) if v == "printed" else DynamicModel(cfg, geo)
    elif p in SYSTEM_FACTORS:
        m = ctx.model
        model = type(m)(scaled_config(cfg, m.m, m.Ip, m.Id, p, v), geo)
    else:
        section, change = {"support_damping_ratio": ("supports", {"damping_ratio": v}),
                           "mesh_damping_ratio": ("dynamics", {"mesh_damping_ratio": v}),
                           "tilt_factor": ("supports", {"tilt": tuple(
                               k * v for k in cfg.supports.tilt)})}[p]
        model = type(ctx.model)(with_section(cfg, section, **change), geo)
    return EvaluationContext(ctx.pair, model, ctx.conditions, ctx.provider)


@dataclass(frozen=True)
class VariantResult:
    """Eq. 34 objective (m/s²) of every design under one variant, the lowest, the claim."""

    variant: Variant
    objectives_m_s2: Mapping[str, float]
    recommended: str
    elapsed_s: float

    @property
    def recommended_m_s2(self) -> float:
        return self.objectives_m_s2[self.recommended]

    @property
    def lowest(self) -> str:
        return min(self.objectives_m_s2, key=self.objectives_m_s2.get)

    @property
    def claim_holds(self) -> bool:
        """The recommended (full-range) design has the lowest average."""
        return self.lowest == self.recommended

    @property
    def margin(self) -> float:
        """(best other − recommended) / recommended: > 0 when the claim holds."""
        others = [v for k, v in self.objectives_m_s2.items() if k != self.recommended]
        r = self.recommended_m_s2
        return (min(others) - r) / r if others and r > 0 else float("nan")

    def to_dict(self) -> dict:
        return {"parameter": self.variant.parameter, "value": self.variant.value,
                "nominal": self.variant.nominal, "label": self.variant.label,
                "objectives_m_s2": dict(self.objectives_m_s2),
                "recommended_m_s2": self.recommended_m_s2, "lowest": self.lowest,
                "claim_holds": self.claim_holds, "margin": self.margin,
                "elapsed_s": self.elapsed_s}


@dataclass(frozen=True)
class UncertaintyResult:
    """The study (module docstring); ``designs`` name -> (tip relief, crown) in µm."""

    designs: Mapping[str, tuple[float, float]]
    recommended: str
    nominal: VariantResult
    variants: tuple[VariantResult, ...]
    elapsed_s: float

    @property
    def n_variants(self) -> int:
        return len(self.variants)

    @property
    def claim_holds_count(self) -> int:
        return sum(v.claim_holds for v in self.variants)

    @property
    def band_m_s2(self) -> tuple[float, float]:
        """[min, max] of the recommended design's objective over nominal + variants."""
        vals = [self.nominal.recommended_m_s2] + [v.recommended_m_s2 for v in self.variants]
        return (min(vals), max(vals))

    def tornado(self) -> list[dict]:
        """Per parameter: lowest and highest objective of the recommended design over its
        variants and the values giving them, largest span first."""
        rows = {}
        for v in self.variants:
            p = v.variant.parameter
            r = rows.setdefault(p, {"parameter": p, "label": PARAMETERS[p][0],
                                    "nominal": v.variant.nominal, "low_m_s2": math.inf,
                                    "high_m_s2": -math.inf, "claim_holds": True})
            x = v.recommended_m_s2
            if x < r["low_m_s2"]:
                r["low_m_s2"], r["low_value"] = x, v.variant.value
            if x > r["high_m_s2"]:
                r["high_m_s2"], r["high_value"] = x, v.variant.value
            r["claim_holds"] = r["claim_holds"] and v.claim_holds
        nom = self.nominal.recommended_m_s2
        return sorted(rows.values(), key=lambda r: -(max(r["high_m_s2"], nom)
                                                      - min(r["low_m_s2"], nom)))

    def statement(self) -> str:
        """The recommendation with its band, one sentence."""
        t, c = self.designs[self.recommended]
        lo, hi = self.band_m_s2
        return (f"Recommended: {t:.1f} um tip relief, {c:.1f} um crown; objective "
                f"{self.nominal.recommended_m_s2:.3g} m/s^2 (band {lo:.3g}-{hi:.3g} m/s^2 over "
                f"{self.n_variants} variants of the unpublished parameters); the full-range "
                f"optimum has the lowest average under {self.claim_holds_count} of "
                f"{self.n_variants} variants (nominal: "
                f"{'holds' if self.nominal.claim_holds else 'fails'}).")

    def to_dict(self) -> dict:
        """The JSON form (``gear-twin uncertainty --json``)."""
        lo, hi = self.band_m_s2
        return {"recommended": self.recommended,
                "designs": {n: {"tip_relief_um": t, "crown_um": c}
                            for n, (t, c) in self.designs.items()},
                "nominal": self.nominal.to_dict(),
                "variants": [v.to_dict() for v in self.variants],
                "band_m_s2": [lo, hi], "claim_holds": self.claim_holds_count,
                "n_variants": self.n_variants, "tornado": self.tornado(),
                "statement": self.statement(), "elapsed_s": self.elapsed_s}


def designs_from_rows(rows: Sequence[Mapping]) -> dict[str, PhysicalModification]:
    """Designs from Table 3 rows (``table3`` of ``gear-twin schemes --json``: name,
    tip_relief_um, crown_um)."""
    out = {}
    for r in rows:
        try:
            out[str(r["name"])] = PhysicalModification(from_um(float(r["tip_relief_um"])),
                                                       from_um(float(r["crown_um"])))
        except (KeyError, TypeError, ValueError):
            raise GearTwinError("designs: each Table 3 row needs name, tip_relief_um and "
                                "crown_um") from None
    return out


def study(ctx, designs: Mapping[str, PhysicalModification], recommended: str = RECOMMENDED,
          parameters: Sequence[str] | None = None, progress: bool = True) -> UncertaintyResult:
    """The designs' Eq. 34 objective under the nominal parameters and every variant."""
    if recommended not in designs:
        raise GearTwinError(f"designs: the recommended design {recommended!r} is missing "
                            f"(given: {', '.join(designs) or 'none'})")
    t0 = time.perf_counter()
    todo = [Variant("nominal", None, None)] + variants(ctx, parameters)
    results = []
    for i, var in enumerate(todo):
        t1 = time.perf_counter()
        c = variant_context(ctx, var)
        obj = {n: evaluate(d, c).objective for n, d in designs.items()}
        results.append(VariantResult(var, obj, recommended, time.perf_counter() - t1))
        if progress:
            sys.stderr.write(f"uncertainty: [{i + 1}/{len(todo)}] {var.label}: "
                             f"{obj[recommended]:.4g} m/s^2, lowest {results[-1].lowest}\n")
            sys.stderr.flush()
    um = {n: (to_um(d.tip_relief), to_um(d.crown)) for n, d in designs.items()}
    return UncertaintyResult(um, recommended, results[0], tuple(results[1:]),
                             time.perf_counter() - t0)
