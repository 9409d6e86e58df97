"""Tests of the GA (gear_twin.core.optimize.ga), the Table 3/4 machinery (gear_twin.core.optimize.schemes) and
the command-line front ends of dynamics / optimize / schemes."""
from __future__ import annotations

import json

import pytest

from gear_twin.cli.main import main
from gear_twin.config.loader import load_config
from gear_twin.core.optimize.evaluator import Evaluator
from gear_twin.core.optimize.objective import Condition, EvaluationContext, SyntheticProvider
from gear_twin.core.optimize.ga import optimize
from gear_twin.core.optimize import schemes


@pytest.fixture(scope="module")
def ctx():
    return EvaluationContext.from_config(load_config(), provider=SyntheticProvider())


def test_ga_deterministic_for_a_seed(ctx):
    """Same seed → the same best, history and evaluation count (exact), serial and on
    the process pool; another seed explores differently (the test can fail)."""
    a = optimize(ctx, population=10, generations=4, seed=7, progress=False)
    b = optimize(ctx, population=10, generations=4, seed=7, progress=False)
    assert (a.best.a, a.best.b, a.objective, a.history) == (b.best.a, b.best.b, b.objective,
                                                            b.history)
    with Evaluator(ctx, "pool", workers=2) as ev:
        p = optimize(ctx, evaluator=ev, population=10, generations=4, seed=7, progress=False)
    assert (p.best.a, p.best.b, p.objective, p.history) == (a.best.a, a.best.b, a.objective,
                                                            a.history)
    c = optimize(ctx, population=10, generations=4, seed=8, progress=False)
    assert c.history != a.history
    assert a.evaluations <= 40 and a.best.physical is not None


def test_ga_finds_the_synthetic_single_load_optimum(ctx):
    """The synthetic provider's ripple vanishes at tip relief 20 (T/250)^0.8 um with no
    crown; a 20 x 12 GA at one load lands within 1.5 um / 3 um of it (GA resolution)."""
    lines = []
    res = optimize(ctx, population=20, generations=12, seed=1,
                   conditions=(Condition(250.0, 5000.0, 1.0),),
                   progress=lambda g, f, e, r: lines.append((g, f, e)))
    assert res.best.physical.tip_relief * 1e6 == pytest.approx(20.0, abs=1.5)
    assert res.best.physical.crown * 1e6 < 3.0
    assert len(lines) == 12 and lines[-1][1] == pytest.approx(res.objective)
    assert all(l2[1] <= l1[1] for l1, l2 in zip(lines, lines[1:]))   # elitist: monotone


def test_claim_check_logic():
    """check_claim on hand-made rows: holds for a paper-like table, fails when a single-
    load optimum wins far from its load or the full-range one is not lowest on average."""
    loads = [100, 150, 200, 250, 300, 350, 400]

    def rows(tab):
        return [{"name": n, "loads_Nm": loads, "rms_m_s2": v, "average_m_s2": sum(v) / 7}
                for n, v in tab.items()]
    good = {"ours_100": [1, 5, 9, 9, 9, 9, 9], "ours_300": [9, 9, 9, 4, 1, 2, 6],
            "ours_400": [9, 9, 9, 9, 8, 3, 1], "ours_full": [2, 2, 2, 2, 2, 2, 2]}
    c = schemes.check_claim(rows(good))
    assert c["holds"] and c["winner_per_load"]["100"] == "ours_100"
    bad = dict(good, ours_400=[0.5, 9, 9, 9, 8, 3, 1])
    c = schemes.check_claim(rows(bad))
    assert not c["single_load_wins_only_near_own_load"] and not c["holds"]
    worse = dict(good, ours_full=[3, 3, 3, 3, 3, 3, 3.5], ours_300=[1.5, 1.5, 1.5, 1.5, 1, 2, 6])
    assert not schemes.check_claim(rows(worse))["full_range_lowest_average"]


def test_table4_rows(ctx):
    """Table 4 analogue: one row per scheme, 7 loads, the average is Eq. 34 (1e-12)."""
    rows = schemes.table4(ctx, schemes.paper_schemes(ctx.cfg))
    assert [r["name"] for r in rows] == ["paper_scheme1", "paper_scheme2", "paper_scheme3",
                                         "paper_scheme4", "unmodified"]
    for r in rows:
        assert len(r["rms_m_s2"]) == 7
        assert r["average_m_s2"] == pytest.approx(sum(r["rms_m_s2"]) / 7, rel=1e-12)


def test_cli_dynamics_optimize_schemes(capsys):
    """The three commands run (synthetic stiffness, serial) and print the documented JSON
    keys; bad input is one line `gear-twin: error: ...` naming the option, exit 2."""
    assert main(["dynamics", "--stiffness", "synthetic", "--torque", "200", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("rms_accel_m_s2", "dynamic_factor", "loa_accel_m_s2", "elapsed_s"):
        assert k in d
    assert len(d["loa_accel_m_s2"]) == 4 * 48
    assert main(["optimize", "--stiffness", "synthetic", "--pop", "6", "--generations", "2",
                 "--workers", "1", "--loads", "100:400:150", "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("best", "objective_m_s2", "per_load_rms_m_s2", "evaluations", "elapsed_s"):
        assert k in d
    assert len(d["per_load_rms_m_s2"]) == 3 and {"a", "b", "tip_relief_um", "crown_um"} <= \
        set(d["best"])
    assert main(["schemes", "--stiffness", "synthetic", "--skip-ga", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["table4"]) == 5 and d["paper_table4"]["scheme4"][3] == 1.3355
    for argv, word in ((["optimize", "--loads", "400:100:50"], "--loads"),
                       (["dynamics", "--torque", "-3"], "--torque"),
                       (["dynamics", "--a", "0.5"], "--a"),
                       (["dynamics", "--scheme", "scheme9"], "scheme9"),
                       (["optimize", "--weights", "1,2", "--stiffness", "synthetic"], "--weights")):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("gear-twin: error:") and word in err[0]
