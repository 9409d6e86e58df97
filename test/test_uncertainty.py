"""Tests of the uncertainty study (gear_twin.core.optimize.uncertainty) and
``gear-twin uncertainty``."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gear_twin.cli.main import main
from gear_twin.config.loader import config_with, load_config
from gear_twin.config.schema import UncertaintyConfig
from gear_twin.core.contact.compliance import ComplianceOptions
from gear_twin.core.dynamics.model import DynamicModel
from gear_twin.core.flank.modification import PhysicalModification as P
from gear_twin.core.optimize.objective import EvaluationContext, evaluate
from gear_twin.core.optimize.uncertainty import (PARAMETERS, PrintedTorsionModel, Variant,
                                                 nominal_value, study, variant_context,
                                                 variants)
from gear_twin.core.pair import GearPair
from gear_twin.errors import ConfigError

DESIGNS = {"ours_100": P(30e-6, 10e-6), "ours_400": P(50e-6, 60e-6),
           "ours_full": P(5e-6, 35e-6)}


@pytest.fixture(scope="module")
def coarse_ctx():
    cfg = load_config()
    return EvaluationContext.from_config(cfg, pair=GearPair(cfg).with_discretisation(16, 8))


def test_a_variant_at_the_nominal_value_changes_nothing(coarse_ctx):
    """Each variant path (new compliance, new dynamic model via config_with, printed
    torsion switch) at its nominal value gives the nominal objective to 1e-12 — so a
    variant changes its own parameter only."""
    base = evaluate(DESIGNS["ours_full"], coarse_ctx).objective
    for p in PARAMETERS:
        if not variants(coarse_ctx, (p,)):
            continue                # shaft_stiffness_factor: the lumped model has no shaft
        v = Variant(p, nominal_value(coarse_ctx, p), nominal_value(coarse_ctx, p))
        c = variant_context(coarse_ctx, v)
        assert evaluate(DESIGNS["ours_full"], c).objective == pytest.approx(base, rel=1e-12), p


def test_variants_change_what_they_name(coarse_ctx):
    """A compliance variant rebuilds the compliance with that option; a dynamics variant
    keeps the pair (its TVMS cache) and changes the model's parameter."""
    vs = {(v.parameter, v.value): v for v in variants(coarse_ctx)}
    assert len(vs) == 20        # 16 + bearing stiffness and masses x2 (no shaft: lumped)
    c = variant_context(coarse_ctx, vs[("solid_blank_hf", 3.0)])
    assert c.pair.compliance.options.solid_blank_hf == 3.0 and c.model is coarse_ctx.model
    for p, v in (("rim_coupling", 0.47), ("beam_compliance_factor", 0.6)):
        assert PARAMETERS[p][1] == "compliance"
        opts = variant_context(coarse_ctx, vs[(p, v)]).pair.compliance.options
        assert getattr(opts, p) == v and opts.solid_blank_hf == \
            coarse_ctx.pair.compliance.options.solid_blank_hf
    c = variant_context(coarse_ctx, vs[("tilt_factor", 4.0)])
    assert c.pair is coarse_ctx.pair
    assert np.allclose(c.model.reduced_support_stiffness[[3, 4, 8, 9]],
                       4.0 * coarse_ctx.model.reduced_support_stiffness[[3, 4, 8, 9]])
    c = variant_context(coarse_ctx, vs[("mesh_damping_ratio", 0.05)])
    assert c.model.xi == 0.05


def test_default_compliance_variants_bracket_the_calibration():
    """The embedded config's variants equal UncertaintyConfig's defaults; each compliance
    variant is a valid ComplianceOptions value, and λ/h, κ and the beam factor have one
    variant below and one above the calibrated default (h_f only above: its default 1.4
    is the lower edge of Sainsot's range)."""
    cfg = load_config()
    assert cfg.uncertainty == UncertaintyConfig()
    calibrated = ComplianceOptions()
    for p in ("solid_blank_hf", "coupling_length_factor", "rim_coupling",
              "beam_compliance_factor"):
        vals = getattr(cfg.uncertainty, p)
        for v in vals:
            ComplianceOptions(**{p: v})
        nominal = getattr(calibrated, p)
        assert max(vals) > nominal, p
        assert (min(vals) < nominal) == (p != "solid_blank_hf"), p


def test_printed_torsion_projection_closed_form():
    """Printed Eq. 13 (torsion R θ cos φ cos β): the torsion entries of g are cos φ times
    ours, the rest equal, and on a constant stiffness k the steady state is static with the
    mean force T1/(R1 cos β cos φ) and the approach F̄/k (1e-9: one linear solve)."""
    cfg = load_config()
    ours, printed = DynamicModel(cfg), PrintedTorsionModel(cfg)
    g0, g1 = ours.projection_vector(), printed.projection_vector()
    c = math.cos(ours.phi)
    assert np.allclose(g1[[5, 11]], c * g0[[5, 11]], rtol=1e-14)
    assert np.array_equal(np.delete(g1, [5, 11]), np.delete(g0, [5, 11]))
    k = np.full(48, 5e8)
    ss = printed.steady_state(k, 200.0, 5000.0)
    F = 200.0 / (ours.Rb[0] * math.cos(ours.beta) * c)
    assert ss.mean_force_N == pytest.approx(F, rel=1e-9)
    assert ss.mean_disp_m == pytest.approx(F / 5e8, rel=1e-9)
    assert ss.rms_accel_m_s2 < 1e-9 * F / 5e8


def test_study_on_a_coarse_grid(coarse_ctx):
    """Study of three fixed designs under all 20 variants (coarse grid): the band holds the
    nominal; each variant's claim is 'the recommended design has the lowest objective';
    k <= n; the tornado's low <= high; more mesh damping (ξ 0.15 vs 0.05) lowers the
    resonance-dominated X of every design (a physical direction, not a value)."""
    res = study(coarse_ctx, DESIGNS, progress=False)
    lo, hi = res.band_m_s2
    assert lo <= res.nominal.recommended_m_s2 <= hi and res.n_variants == 20
    for v in res.variants:
        assert v.claim_holds == (min(v.objectives_m_s2.values()) == v.recommended_m_s2)
        assert (v.margin > 0) == v.claim_holds
    assert 0 <= res.claim_holds_count <= res.n_variants
    for r in res.tornado():
        assert r["low_m_s2"] <= r["high_m_s2"]
    by = {(v.variant.parameter, v.variant.value): v for v in res.variants}
    for n in DESIGNS:
        assert by[("mesh_damping_ratio", 0.15)].objectives_m_s2[n] < \
            by[("mesh_damping_ratio", 0.05)].objectives_m_s2[n]
    d = json.loads(json.dumps(res.to_dict()))
    assert d["claim_holds"] == res.claim_holds_count and "band" in d["statement"]


def test_config_ranges_are_checked():
    """Bad ranges: one ConfigError naming the dotted key."""
    cfg = load_config()
    for over, key in (({"tilt_factor": [-1.0]}, "uncertainty.tilt_factor[0]"),
                      ({"mesh_damping_ratio": [float("nan")]}, "uncertainty.mesh_damping_ratio"),
                      ({"solid_blank_hf": [0.5]}, "uncertainty.solid_blank_hf[0]"),
                      ({"rim_coupling": [0.2, 0.6]}, "uncertainty.rim_coupling[1]"),
                      ({"beam_compliance_factor": [0.0]},
                       "uncertainty.beam_compliance_factor[0]"),
                      ({"beam_compliance_factor": "x"}, "uncertainty.beam_compliance_factor"),
                      ({"section": ["radial"]}, "uncertainty.section[0]"),
                      ({"torsion": ["printed"]}, "torsion")):
        with pytest.raises(ConfigError, match=key.replace("[", r"\[").replace("]", r"\]")):
            config_with(cfg, {"uncertainty": over})


def test_cli_uncertainty(tmp_path, capsys):
    """``uncertainty --schemes-json`` on the synthetic stiffness for one parameter: JSON
    with 2 variants and the tornado PNG; bad input is one line, exit 2."""
    rows = [{"name": n, "tip_relief_um": d.tip_relief * 1e6, "crown_um": d.crown * 1e6}
            for n, d in DESIGNS.items()]
    f = tmp_path / "schemes.json"
    f.write_text(json.dumps({"table3": rows}))
    png = tmp_path / "tornado.png"
    assert main(["uncertainty", "--schemes-json", str(f), "--stiffness", "synthetic",
                 "--parameters", "mesh_damping_ratio,tilt_factor", "--plot", str(png),
                 "--quiet", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["n_variants"] == 4 and png.stat().st_size > 1000
    for argv, word in ((["--parameters", "foo"], "--parameters"),
                       (["--schemes-json", str(tmp_path / "nope.json")], "--schemes-json"),
                       (["--schemes-json", str(f), "--recommended", "x"], "--recommended")):
        assert main(["uncertainty", "--stiffness", "synthetic", *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("gear-twin: error: " + word)
