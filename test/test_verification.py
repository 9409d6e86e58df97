"""Tests of the verified answer (gear_twin.core.optimize.verification) and of the verdict
on designs and on the paper's claim (gear_twin.core.optimize.verdict).

The verdict logic is checked on hand-built designs whose numbers are chosen so that each
outcome follows from the definitions by hand (module docstring of verdict.py); the
re-ranking on a planted candidate that only the verification grid favours; the JSON of
``optimize`` on the real LTCA against an independently built fine-grid pair. No test pins
an objective value of the model (they move when the LTCA discretisation changes)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gear_twin.cli.commands.demo import _summary_table
from gear_twin.cli.commands.schemes import _table as schemes_table
from gear_twin.cli.main import main
from gear_twin.config.loader import config_with, load_config
from gear_twin.config.schema import VerificationConfig
from gear_twin.core.flank.modification import PhysicalModification
from gear_twin.core.optimize import schemes
from gear_twin.core.optimize.evaluator import Evaluator
from gear_twin.core.optimize.ga import optimize
from gear_twin.core.optimize.objective import (
    EvaluationContext,
    SyntheticProvider,
    evaluate,
)
from gear_twin.core.optimize.robust import RobustResult
from gear_twin.core.optimize.verdict import Design, claim_verdict, compare
from gear_twin.core.optimize.verification import (
    Verifier,
    objective_with_error,
    tie_tolerances_um,
    verify,
)
from gear_twin.core.pair import GearPair
from gear_twin.core.rig.experiment import ExperimentPlan, ga_summary
from gear_twin.errors import ConfigError, GearTwinError
from gear_twin.runtime.memory import MEMORY_LIMIT_VAR
from gear_twin.units import MM, to_um

#: a tie tolerance far below any distance between designs of these tests (µm)
FAR = {"tip_relief": 1.0, "crown": 1.0, "lead_slope": 1.0, "source": "test"}


class _Value:
    """A hand-built objective value (the attributes an ObjectiveValue has)."""

    def __init__(self, fine, error, fe=None, robust=None):
        self.fine, self.error, self.ga_grid, self.fe, self.robust = \
            fine, error, fine + error, fe, robust
        self.value = fine if fe is None else fe     # the verified value, as in ObjectiveValue
        self.model_error = None if fe is None else abs(fe - fine)


def _rob(mean, p90):
    return RobustResult(mean=mean, p90=p90, per_point=(mean,), points=())


def _design(name, tip, crown, value, error=0.5, robust=None, fe=None):
    return Design(name, (tip, crown, 0.0), _Value(value, error, fe), robust)


# =========================================================================== the verdict
def test_compare_combines_the_uncertainties_in_quadrature():
    """u = sqrt(u_disc² + u_model² + u_robust²): e = 0.3 and 0.4 give u_disc = 0.5; the FE
    moves the margin from 2.0 (slice) to 1.0 (FE): u_model = 1.0; the robust means move
    it from 2.0 to 3.2: u_robust = 1.2 — u = sqrt(0.25 + 1 + 1.44)."""
    a = Design("A", (10.0, 10.0, 0.0), _Value(30.0, 0.3, fe=31.0), _rob(40.0, 45.0))
    b = Design("B", (40.0, 60.0, 0.0), _Value(32.0, 0.4, fe=32.0), _rob(43.2, 47.0))
    c = compare(a, b, FAR)
    assert c.parts["discretisation"] == pytest.approx(0.5, abs=1e-12)
    assert c.parts["slice_vs_fe"] == pytest.approx(1.0, abs=1e-12)
    assert c.parts["robust_band"] == pytest.approx(1.2, abs=1e-12)
    assert c.uncertainty == pytest.approx(math.sqrt(0.25 + 1.0 + 1.44), abs=1e-12)
    assert c.margin == pytest.approx(1.0, abs=1e-12)     # the verified (FE) values: 32 - 31
    assert c.outcome == "tied"                          # 1.0 < 1.64
    assert compare(a, b, FAR).to_dict()["outcome"] == "tied"


@pytest.mark.parametrize("singles, verdict, against", [
    # every single-load optimum 2+ m/s² above, u = sqrt(2)·0.5 = 0.71: holds
    ([("s100", 60.0, 5.0, 33.0), ("s400", 30.0, 80.0, 32.0)], "holds", "s400"),
    # one single-load optimum 2 m/s² below the full-range one: fails
    ([("s100", 60.0, 5.0, 33.0), ("s400", 30.0, 80.0, 28.0)], "fails", "s400"),
    # one 0.5 m/s² above (< 0.71), none below: not resolved
    ([("s100", 60.0, 5.0, 33.0), ("s400", 30.0, 80.0, 30.5)], "not resolved", "s400"),
])
def test_claim_holds_fails_or_is_not_resolved(singles, verdict, against):
    full = _design("full", 20.0, 40.0, 30.0)
    v = claim_verdict(full, [_design(*s) for s in singles], FAR)
    assert v.verdict == verdict and v.against == against
    expected_margin = dict((s[0], s[3]) for s in singles)[against] - 30.0
    assert v.margin == pytest.approx(expected_margin, abs=1e-12)
    assert v.uncertainty == pytest.approx(math.hypot(0.5, 0.5), abs=1e-12)
    assert verdict in v.summary and against in v.summary
    d = v.to_dict()
    assert d["verdict"] == verdict and d["summary"] == v.summary
    assert len(d["comparisons"]) == 2


def test_designs_closer_than_the_iso1328_tolerance_are_tied():
    """A margin of 3 m/s² far beyond u = 0.71, but the amounts differ by 5 µm of tip
    relief and 8 µm of crown: within the grade-6 f_Hα / f_fβ of the pair (ISO 1328-1:2013,
    computed here from the pair's d, b, m_n) -> tied, the claim not resolved; 20 µm apart
    they are resolved."""
    cfg = load_config()
    ctx = EvaluationContext.from_config(cfg, provider=SyntheticProvider())
    tol = tie_tolerances_um(ctx)
    d, b, m = (ctx.geo.pitch_diameter[0] / MM, ctx.geo.face_width[0] / MM,
               ctx.geo.normal_module / MM)
    step = math.sqrt(2.0) ** (cfg.tolerance.iso1328_grade - 5)
    assert tol["tip_relief"] == pytest.approx((0.4 * m + 0.001 * d + 4.0) * step, rel=1e-12)
    assert tol["crown"] == pytest.approx((0.07 * math.sqrt(d) + 0.45 * math.sqrt(b) + 4.0)
                                         * step, rel=1e-12)
    assert tol["tip_relief"] > 5.0 and tol["crown"] > 8.0    # the premise of the case
    full = _design("full", 20.0, 40.0, 30.0)
    near = _design("s300", 25.0, 48.0, 33.0)
    c = compare(full, near, tol)
    assert c.within_tolerance and c.outcome == "tied" and "ISO 1328-1" in c.tie_reason
    v = claim_verdict(full, [near], tol)
    assert v.verdict == "not resolved" and "equivalent" in v.summary
    far = _design("s300", 45.0, 48.0, 33.0)
    assert claim_verdict(full, [far], tol).verdict == "holds"
    assert tie_tolerances_um(ctx, 2.0)["crown"] == 2.0     # the option replaces ISO 1328


def test_a_tie_is_broken_by_the_robust_mean_then_p90_then_the_smaller_modification():
    """Tied designs (margin 0.2 < u 0.71): the lower robust mean wins when the means
    differ by more than u_disc; equal means -> the lower p90; no robust result -> the
    smaller modification (|amounts|)."""
    a = _design("A", 30.0, 60.0, 30.0, robust=_rob(40.0, 50.0))
    b = _design("B", 10.0, 20.0, 30.2, robust=_rob(38.0, 55.0))
    c = compare(a, b, FAR)
    assert (c.outcome, c.preferred, c.tie_break) == ("tied", "B", "robust mean")
    b2 = _design("B", 10.0, 20.0, 30.2, robust=_rob(40.1, 55.0))    # |Δmean| 0.1 < 0.71
    c2 = compare(a, b2, FAR)
    assert (c2.preferred, c2.tie_break) == ("A", "robust p90")
    c3 = compare(_design("A", 30.0, 60.0, 30.0), _design("B", 10.0, 20.0, 30.2), FAR)
    assert c3.preferred == "B" and c3.tie_break.startswith("smaller modification")
    v = claim_verdict(a, [b], FAR)
    assert v.verdict == "not resolved" and "robust mean" in v.summary and \
        "B is preferred" in v.summary


# =========================================================================== re-ranking
class _PlantedProvider(SyntheticProvider):
    """The synthetic stiffness, with the ripple × ``factor[k]`` for the designs at
    ``planted[k]`` (tip, crown µm): a "fine grid" that disagrees with the GA's on them."""

    name = "planted"

    def __init__(self, planted, factors):
        super().__init__()
        self.planted, self.factors = planted, factors

    def curves(self, mod, torques, misalignment=None, warm=None, deviation=None):
        out = super().curves(mod, torques, misalignment, warm, deviation)
        tip, crown = self._tip_crown_um(mod)
        for (t, c), f in zip(self.planted, self.factors):
            if abs(tip - t) < 1e-6 and abs(crown - c) < 1e-6 and deviation is None:
                out = [c0.mean() + f * (c0 - c0.mean()) for c0 in out]
        return out


def test_a_candidate_better_on_the_verification_grid_wins():
    """The GA's runner-up made smoother (ripple × 0.3) and its best rougher (× 2) on the
    verification 'grid': the reported optimum is the runner-up, with both numbers; every
    candidate is re-evaluated (none lost, ranks a permutation)."""
    cfg = load_config()
    ctx = EvaluationContext.from_config(cfg, provider=SyntheticProvider())
    res = optimize(ctx, population=12, generations=4, seed=5, progress=False)
    cands = res.candidates
    assert len(cands) == min(cfg.verification.candidates, res.evaluations)
    assert cands[0].objective == res.best.objective
    assert all(x.objective <= y.objective for x, y in zip(cands, cands[1:]))
    um = [ctx.provider._tip_crown_um(ctx.modification(c.physical)) for c in cands[:2]]
    fine = EvaluationContext(ctx.pair, ctx.model, ctx.conditions,
                             _PlantedProvider(um[::-1], (0.3, 2.0)))
    ver = Verifier(ctx, fine, settings=VerificationConfig(tie_tolerance_um=1e-4))
    out = res.verified(ver)
    v = out.verification
    assert v.best.ga_rank == 1 and v.ga_best.ga_rank == 0 and v.best.rank == 0
    assert sorted(c.rank for c in v.candidates) == list(range(len(cands)))
    assert sorted(c.ga_rank for c in v.candidates) == list(range(len(cands)))
    assert v.best.value.value < v.best.value.ga_grid      # better on the fine grid
    assert v.best.value.error == pytest.approx(v.best.value.ga_grid - v.best.value.value,
                                               rel=1e-12)
    d = out.to_dict()
    assert d["best"]["tip_relief_um"] == pytest.approx(to_um(cands[1].physical.tip_relief))
    assert d["ga_best"]["tip_relief_um"] == pytest.approx(to_um(cands[0].physical.tip_relief))
    assert d["objective_m_s2"] == v.best.value.value
    assert d["ga_objective_m_s2"] == res.best.objective
    assert d["verification"]["ga_best_is_verified_best"] is False


def test_the_synthetic_verifier_has_no_grid_error(tmp_path):
    """The synthetic stiffness does not depend on a grid: error 0, value = GA value."""
    ctx = EvaluationContext.from_config(load_config(), provider=SyntheticProvider())
    v = objective_with_error(PhysicalModification(20e-6, 40e-6), Verifier.of(ctx))
    assert v.error == 0.0 and v.value == v.ga_grid and len(v.per_condition) == 7


# =========================================================================== the real LTCA
def test_optimize_json_carries_finite_errors_checked_on_an_independent_fine_pair(
        capsys, monkeypatch, tmp_path):
    """``optimize --json`` on the LTCA: the verified optimum's error and every candidate's
    are finite; the fine value equals Eq. 34 on a pair configured at the fine grid through
    the config (a second path to the same grid, 1e-9: the same arithmetic); without an FE
    cache (empty cache folder) the FE is reported missing, not silently used."""
    monkeypatch.setenv("GEAR_TWIN_CACHE", str(tmp_path))
    assert main(["optimize", "--pop", "4", "--generations", "1", "--workers", "1",
                 "--quiet", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert math.isfinite(d["objective_error_m_s2"]) and d["objective_error_m_s2"] >= 0
    assert len(d["per_load_rms_error_m_s2"]) == len(d["conditions"])
    assert all(math.isfinite(x) for x in d["per_load_rms_error_m_s2"])
    v = d["verification"]
    assert v["settings"]["fe"] is False and "missing" in v["settings"]["fe_status"]
    assert len(v["candidates"]) == d["evaluations"]
    for c in v["candidates"]:
        o = c["objective"]
        assert math.isfinite(o["error_m_s2"])
        assert o["error_m_s2"] == pytest.approx(abs(o["ga_grid_m_s2"] - o["fine_grid_m_s2"]),
                                                rel=1e-12, abs=1e-12)
    cfg = load_config()
    fg = v["settings"]["fine_grid"]
    fine_cfg = config_with(cfg, {"ltca": {"points_per_contact_line":
                                          fg["points_per_contact_line"],
                                          "positions_per_mesh_cycle":
                                          fg["positions_per_mesh_cycle"]}})
    fctx = EvaluationContext.from_config(fine_cfg, pair=GearPair(fine_cfg))
    b = d["best"]
    ref = evaluate(PhysicalModification(b["tip_relief_um"] * 1e-6, b["crown_um"] * 1e-6), fctx)
    assert d["objective_m_s2"] == pytest.approx(ref.objective, rel=1e-9)
    assert np.allclose(d["per_load_rms_m_s2"], ref.per_condition_rms, rtol=1e-9)


# =========================================================================== bad input
def test_a_tie_tolerance_at_or_below_zero_is_one_line_naming_it(capsys):
    for bad in ("0", "-1", "nan"):
        assert main(["optimize", "--stiffness", "synthetic", "--pop", "4",
                     "--generations", "1", "--tie-tolerance-um", bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("gear-twin: error: --tie-tolerance-um")
    for bad in (0, -2.0):
        with pytest.raises(ConfigError, match=r"^verification\.tie_tolerance_um = "):
            config_with(load_config(), {"verification": {"tie_tolerance_um": bad}})
    ctx = EvaluationContext.from_config(load_config(), provider=SyntheticProvider())
    with pytest.raises(GearTwinError, match="tie_tolerance_um"):
        tie_tolerances_um(ctx, 0.0)


# =========================================================================== one sentence
def test_schemes_and_the_demo_print_the_same_verdict_sentence():
    """The claim's one summary sentence (and its verdict) is what the schemes table and
    the demo's summary print."""
    cfg = load_config()
    ctx = EvaluationContext.from_config(cfg, provider=SyntheticProvider())
    with Evaluator(ctx, "serial") as ev:
        res = schemes.run(ctx, ev, population=6, generations=2, seed=2, progress=False)
    d = res.to_dict()
    claim = d["claim"]
    assert claim["verdict"] in ("holds", "fails", "not resolved")
    assert claim["summary"] in schemes_table(d)
    demo = {"ga": {"claim": claim}, "bags": {}, "skipped": {}, "timings_s": {}}
    t4 = {r["name"]: r for r in d["table4"]}
    assert f"verdict: {claim['verdict']}. {claim['summary']}" in \
        _summary_table(demo, t4, cfg, 1.0)
    for r in d["table4"]:
        assert r["average_error_m_s2"] is not None and len(r["rms_error_m_s2"]) == 7


def test_verify_needs_candidates():
    ctx = EvaluationContext.from_config(load_config(), provider=SyntheticProvider())
    with pytest.raises(GearTwinError, match="no candidates"):
        verify((), Verifier.of(ctx))


def test_a_planted_stiffness_is_a_real_change():
    """The planted provider of the re-ranking test changes the objective (else that test
    could not fail)."""
    ctx = EvaluationContext.from_config(load_config(), provider=SyntheticProvider())
    m = PhysicalModification(12e-6, 26e-6)
    tc = ctx.provider._tip_crown_um(ctx.modification(m))
    planted = EvaluationContext(ctx.pair, ctx.model, ctx.conditions,
                                _PlantedProvider([tc], (0.3,)))
    assert evaluate(m, planted).objective < 0.9 * evaluate(m, ctx).objective


def test_the_twin_announces_and_predicts_with_the_errors():
    """The optimizer node's GA result (a verified OptimizationResult dict): the announcement
    carries the error and the GA grid's value, each GA-optimum step its predicted RMS on
    the GA's grid (the twin's) and that RMS's error (copied exactly from the result)."""
    cfg = load_config()
    ctx = EvaluationContext.from_config(cfg, provider=SyntheticProvider())
    d = optimize(ctx, population=6, generations=2, seed=1, progress=False).verified(
        Verifier.of(ctx)).to_dict()
    message, values = ga_summary(d)
    vals = dict(values)
    assert "+-" in message and vals["ga_objective_error_m_s2"] == d["objective_error_m_s2"]
    assert vals["ga_grid_objective_m_s2"] == d["ga_objective_m_s2"]
    plan = ExperimentPlan.from_config(cfg, mode="optimize")
    steps = [s for s in plan.ga_steps(d) if not s.by_name]
    assert [s.predicted_rms_m_s2 for s in steps] == d["per_load_rms_ga_grid_m_s2"]
    assert [s.predicted_rms_error_m_s2 for s in steps] == d["per_load_rms_error_m_s2"]


def test_a_fine_grid_the_memory_estimate_refuses_is_one_line_naming_the_key(
        tmp_path, monkeypatch, capsys):
    """A verification grid beyond the memory limit stops ``optimize`` before the GA, in
    one line naming the config key (nothing falls back to a coarser grid)."""
    monkeypatch.setenv(MEMORY_LIMIT_VAR, "64")
    cfg = tmp_path / "fine.yaml"
    cfg.write_text("verification:\n  fine_points_per_contact_line: 2048\n")
    assert main(["optimize", "--config", str(cfg), "--pop", "4", "--generations", "1",
                 "--workers", "1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(
        "gear-twin: error: verification.fine_points_per_contact_line = 2048"), err
