"""The default LTCA discretisation against a finer one (docs/ltca-tvms.md section 5).

Guards against the return of discretisation harmonics in the TVMS. Before the contact grid
clipped its cells at the zone of action (commit 197d0ea), cells entered and left the mesh
whole; at 48 positions x 24 cells per line that put a spurious 9th mesh harmonic of 1.78 %
of the mean into the TVMS (converged: 0.14 %), and the n^2 weighting of the acceleration
made the unmodified Eq. 35 RMS about 2x too high. The reference here is 96 positions x 48
cells per line (its harmonics 1..12 agree with 96 x 96 to 0.002 % of the mean).
"""
import numpy as np
import pytest

from gear_twin.core.flank.modification import Modification
from gear_twin.core.optimize.objective import EvaluationContext, evaluate, make_conditions
from gear_twin.core.pair import GearPair

REFERENCE = (96, 48)
TORQUE_NM = 250.0


@pytest.fixture(scope="module")
def grids(cfg, geo):
    """Compliance at the config's default grid and at the reference grid."""
    default = (cfg.ltca.positions_per_mesh_cycle, cfg.ltca.points_per_contact_line)
    assert default != REFERENCE
    return {name: GearPair(cfg, geo).with_discretisation(*g).compliance
            for name, g in (("default", default), ("reference", REFERENCE))}


def test_tvms_harmonics_match_the_finer_grid(cfg, geo, grids):
    """Unmodified pair, secant TVMS at 250 N·m: every harmonic 1..12 (complex, one-sided)
    at the default grid within 0.1 % of the mean stiffness of the reference grid's
    (measured at the rolling 48 x 48 default: largest 0.012 %, the 12th; at the fixed
    48 x 24 grid 0.050 %, the 9th; 0.034 % before the calibration; with whole cells:
    1.9 %). Means within 0.2 % (measured 0.0002 %; fixed 48 x 24 0.088 %; with whole
    cells: 0.34 %)."""
    unmod = Modification(0.0, 0.0)
    c = {name: GearPair(cfg, geo, comp).tvms(unmod).fourier(TORQUE_NM, 12)
         for name, comp in grids.items()}
    mean = c["reference"][0].real
    dev = np.abs(c["default"][1:] - c["reference"][1:]) / mean
    worst = int(np.argmax(dev)) + 1
    assert dev.max() <= 1e-3, (f"harmonic {worst} differs by {dev.max():.3%} of the mean "
                               f"between the default grid and {REFERENCE}")
    assert abs(c["default"][0].real - mean) <= 2e-3 * mean


def test_unmodified_objective_matches_the_finer_grid(cfg, geo, grids):
    """Eq. 35 RMS acceleration of the unmodified pair at 250 N·m and 5000 rpm: default
    grid within 2 % of the reference (measured at the rolling 48 x 48 default 475.9 vs
    472.0 m/s², 0.8 %; fixed 48 x 24 474.3 vs 471.4; before the FE calibration 690.9 vs
    684.8; with whole cells it was 1495 vs 1172; fixed 48 x 16 cells give +30 %,
    docs/ltca-tvms.md)."""
    cond = make_conditions([TORQUE_NM], [5000.0])
    x = {}
    for name, comp in grids.items():
        ctx = EvaluationContext.from_config(cfg, conditions=cond, geo=geo, compliance=comp)
        x[name] = evaluate(Modification(0.0, 0.0), ctx).objective
    assert x["default"] == pytest.approx(x["reference"], rel=0.02), x


# --------------------------------------------------------------------------- designs
#: the designs of the default-suite check: our full-range and 400 N·m optima (the small
#: crowned designs whose objective the old fixed grid got 13-26 % wrong), the robust
#: optimum (a lead slope on top), paper scheme 3 (the largest modification) and the
#: unmodified pair; the slow test runs all ten of benchmarks.grid_study
DESIGN_SUBSET = ("opt_full", "opt400", "robust", "scheme3", "unmodified")
#: the fine grid of the check: 96 x 96 itself (48 x 96 is not equivalent: its 48
#: positions leave up to 1.3 % against 96 x 96, docs/ltca-tvms.md §5)
FINE = (96, 96)


def _objectives(cfg, geo, grid, names):
    from gear_twin.benchmarks.grid_study import design
    pair = GearPair(cfg, geo).with_discretisation(*grid)
    ctx = EvaluationContext.from_config(cfg, pair=pair)
    return {n: evaluate(design(n, pair), ctx).objective for n in names}


def _check_within_2_percent(cfg, geo, fine, names):
    default = (cfg.ltca.positions_per_mesh_cycle, cfg.ltca.points_per_contact_line)
    x = _objectives(cfg, geo, default, names)
    ref = _objectives(cfg, geo, fine, names)
    off = {n: x[n] / ref[n] - 1 for n in names}
    bad = {n: f"{x[n]:.2f} vs {ref[n]:.2f} ({off[n]:+.1%})" for n in names
           if abs(off[n]) > 0.02}
    assert not bad, f"Eq. 34 objective at the default grid {default} vs {fine}: {bad}"


def test_designs_at_the_default_grid_within_2_percent_of_the_fine_grid(cfg, geo):
    """Eq. 34 objective (7 loads, 5000 rpm) of the designs of DESIGN_SUBSET at the
    config's grid within 2 % (the required bound) of 96 x 96. Measured at 48 x 48:
    largest |deviation| 1.1 % (the robust optimum, −1.1 %; docs/ltca-tvms.md §5). It fails
    at the old fixed 48 x 24 grid (full-range optimum +14 %) and, with the rolling grid,
    at 48 x 24 / 32 (+5.4 / +6.7 %, the full-range optimum; the robust +8.8 / +2.2 %)."""
    _check_within_2_percent(cfg, geo, FINE, DESIGN_SUBSET)


@pytest.mark.slow
def test_all_designs_within_2_percent_of_96_by_96(cfg, geo):
    """All ten designs of benchmarks.grid_study against 96 x 96 (~2 min)."""
    from gear_twin.benchmarks.grid_study import DESIGNS
    _check_within_2_percent(cfg, geo, (96, 96), tuple(DESIGNS))


def test_objective_with_error_reports_the_second_grid(cfg, geo):
    """The one error estimator (``verification.objective_with_error``): the value at the
    context's grid, at the fine grid (the default rule of ``discretisation.fine_grid``:
    twice the cells per line), and the error = their difference, checked against two
    separate evaluations (the second on a pair built at the fine grid by hand); FE off so
    the value is the fine grid's; a grid that is not finer is refused naming the keys."""
    from dataclasses import replace
    from gear_twin.core.optimize.discretisation import fine_grid
    from gear_twin.core.optimize.verification import Verifier, objective_with_error
    from gear_twin.errors import GearTwinError
    cond = make_conditions([250.0], [5000.0])
    ctx = EvaluationContext.from_config(cfg, conditions=cond, geo=geo)
    mod = Modification(4.67e-4, 1.30e-3)
    ver = Verifier.of(ctx, replace(cfg.verification, fe="off"))
    res = objective_with_error(mod, ver)
    n, m = cfg.ltca.positions_per_mesh_cycle, cfg.ltca.points_per_contact_line
    assert ver.grids == ((n, m), (n, 2 * m)) and ver.fe is None
    fine = EvaluationContext.from_config(
        cfg, conditions=cond, pair=GearPair(cfg, geo).with_discretisation(n, 2 * m))
    assert res.ga_grid == evaluate(mod, ctx).objective
    assert res.fine == evaluate(mod, fine).objective
    assert res.value == res.fine
    assert res.error == pytest.approx(abs(res.fine - res.ga_grid), abs=0)
    with pytest.raises(GearTwinError, match="ltca.points_per_contact_line"):
        fine_grid(cfg, (n, m))
