"""Tests of the GA (gear_twin.core.optimize.ga), the Table 3/4 machinery (gear_twin.core.optimize.schemes) and
the command-line front ends of dynamics / optimize / schemes."""
from __future__ import annotations

import json

import pytest

from gear_twin.cli.main import build_parser, main
from gear_twin.cli.options import QUANTITY_OPTIONS, as_option_error, quantity_options
from gear_twin.config.loader import load_config
from gear_twin.core.optimize import schemes
from gear_twin.core.optimize.evaluator import Evaluator
from gear_twin.core.optimize.ga import optimize
from gear_twin.core.optimize.objective import Condition, EvaluationContext, SyntheticProvider
from gear_twin.errors import GearTwinError

#: the JSON keys of the rows, in order, as `gear-twin schemes --json` has always printed them,
#: then the verification's (each objective's error, the GA grid's value, the GA's own best)
TABLE3_KEYS = ["name", "label", "conditions", "a", "b", "tip_relief_um", "crown_um",
               "objective_m_s2", "evaluations", "elapsed_s", "paper",
               "objective_error_m_s2", "objective_uncertainty_m_s2", "objective", "ga_best",
               "verification"]
TABLE4_KEYS = ["name", "label", "a", "b", "tip_relief_um", "crown_um", "loads_Nm",
               "speeds_rpm", "rms_m_s2", "average_m_s2", "dynamic_factor",
               "rms_error_m_s2", "average_error_m_s2", "average_uncertainty_m_s2",
               "average_ga_grid_m_s2", "average_fe_m_s2"]
SCHEMES_KEYS = ["table3", "table4", "claim", "paper_table3", "paper_table4",
                "axial_length_unit", "stiffness_provider", "verification"]
GA_KEYS = ["best", "objective_m_s2", "per_load_rms_m_s2", "conditions", "evaluations",
           "generations", "population", "seed", "elapsed_s", "backend", "workers", "history",
           "robust", "objective_error_m_s2", "objective_uncertainty_m_s2",
           "per_load_rms_error_m_s2", "per_load_rms_ga_grid_m_s2", "ga_best",
           "ga_objective_m_s2", "verification"]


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
        return [schemes.Table4Row(name=n, label=n, a=0.0, b=0.0, tip_relief_um=None,
                                  crown_um=None, loads_Nm=tuple(loads),
                                  speeds_rpm=(5000.0,) * 7, rms_m_s2=tuple(v),
                                  average_m_s2=sum(v) / 7)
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
    assert [r.name for r in rows] == ["paper_scheme1", "paper_scheme2", "paper_scheme3",
                                      "paper_scheme4", "unmodified"]
    for r in rows:
        assert len(r.rms_m_s2) == 7 and len(r.dynamic_factor) == 7
        assert r.average_m_s2 == pytest.approx(sum(r.rms_m_s2) / 7, rel=1e-12)
        assert list(r.to_dict()) == TABLE4_KEYS


def test_scheme_tables_to_dict_keep_their_keys(ctx):
    """The Table 3 / Table 4 rows and the whole result give exactly the JSON keys (in
    order) the commands print; the rows of a run with a per-row GA budget (the demo's)
    also carry population and generations before ``paper``, and our Table 4 rows take
    the GA's physical amounts exactly (no round trip through (a, b))."""
    res = schemes.run(ctx, None, population=4, generations=1, seed=3, progress=False)
    d = res.to_dict()
    assert list(d) == SCHEMES_KEYS
    assert [r["name"] for r in d["table3"]] == ["ours_100", "ours_300", "ours_400",
                                                "ours_full"]
    assert all(list(r) == TABLE3_KEYS for r in d["table3"])
    assert all(list(r) == TABLE4_KEYS for r in d["table4"])
    assert d["table3"][0]["paper"] == {"name": "scheme1", "a": ctx.cfg.scheme("scheme1").a,
                                       "b": ctx.cfg.scheme("scheme1").b}
    t4 = {r.name: r for r in res.table4}
    for r in res.table3:
        assert (t4[r.name].tip_relief_um, t4[r.name].crown_um) == (r.tip_relief_um,
                                                                   r.crown_um)
    claim = d["claim"]
    assert claim is not None and claim["verdict"] in ("holds", "fails", "not resolved")
    assert claim["holds"] == {"holds": True, "fails": False}.get(claim["verdict"])
    with Evaluator(ctx, "serial") as ev:
        rows = schemes.table3(ctx, ev, loads=(100.0,), population=6, generations=2,
                              seed=3, progress=False, single_load_budget=(4, 1))
    assert [r.budget for r in rows] == [(4, 1), (6, 2)]
    keys = list(rows[0].to_dict())
    i = keys.index("population")
    assert keys[i:i + 3] == ["population", "generations", "paper"]
    assert rows[0].evaluations <= 4 and rows[1].evaluations <= 12


def test_ga_result_to_dict_and_quantity_errors(ctx):
    """The GA result's JSON keys are the documented ones; bad GA settings raise errors
    naming the quantity (the optimizer node calls the GA too), which the CLI maps to its
    options (``population = 1`` -> ``--pop 1``, ``weights = [..]`` -> ``--weights = [..]``)."""
    res = optimize(ctx, population=4, generations=1, seed=2, progress=False)
    assert list(res.to_dict()) == GA_KEYS
    for kw, text in ((dict(population=1), "population = 1: must be >= 2"),
                     (dict(generations=0), "generations = 0: must be >= 1"),
                     (dict(seed=-1), "seed = -1: must be >= 0")):
        with pytest.raises(GearTwinError) as exc:
            optimize(ctx, **{"population": 4, "generations": 1, **kw}, progress=False)
        assert str(exc.value) == text
    assert str(as_option_error(GearTwinError("must be >= 2", key="population", value=1))) == \
        "--pop 1: must be >= 2"
    assert str(as_option_error(GearTwinError("must be >= 0", key="weights", value=[0.0]))) == \
        "--weights = [0.0]: must be >= 0"
    assert str(as_option_error(GearTwinError("needs at least one value",
                                             key="speeds_rpm"))) == \
        "--speeds-rpm: needs at least one value"
    assert str(as_option_error(GearTwinError("bad", key="grating.seed", value=-1))) == \
        "grating.seed = -1: bad"


def test_dispatcher_maps_only_the_commands_own_options():
    """Each command maps the core's quantities to the options it has: optimize all the
    GA, back-end and list options, report only --workers / --scheduler, rig not
    ``population`` (its option is --population, not --pop), geometry none (a core error
    there is printed as the core wrote it)."""
    parser = build_parser()

    def names(*argv):
        return quantity_options(parser.parse_args(list(argv)))
    assert names("optimize") == QUANTITY_OPTIONS
    assert names("report") == {"workers": "--workers", "scheduler": "--scheduler"}
    assert names("rig", "--scenario", "sweep") == {         # its GA size is --population
        "generations": "--generations", "loads": "--loads", "speeds_rpm": "--speeds-rpm"}
    assert names("geometry") == {}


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
