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
    (measured with the FE-calibrated default: largest 0.050 %, the 9th; 0.034 % before
    the calibration; with whole cells: 1.9 %). Means within 0.2 % (measured 0.088 %,
    before 0.03 %; with whole cells: 0.34 %)."""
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
    grid within 2 % of the reference (measured 474.3 vs 471.4 m/s², 0.6 %; before the
    FE calibration 690.9 vs 684.8; with whole cells it was 1495 vs 1172; 48 x 16 clipped
    cells give +30 %, docs/ltca-tvms.md)."""
    cond = make_conditions([TORQUE_NM], [5000.0])
    x = {}
    for name, comp in grids.items():
        ctx = EvaluationContext.from_config(cfg, conditions=cond, geo=geo, compliance=comp)
        x[name] = evaluate(Modification(0.0, 0.0), ctx).objective
    assert x["default"] == pytest.approx(x["reference"], rel=0.02), x
