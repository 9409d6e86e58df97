"""The flank-modification sheet, its charts and CSV, and a measured flank evaluated back.

References, each independent of the code under test:

* ISO 1328-1:2013 tolerances of the default pinion (d = 51.884 mm, b = 33 mm, m_n = 2 mm,
  grade 6) worked by hand below; evaluation ranges from the standard's defaults;
* the chart of the designed flank against the slow full (u, d_1) generation
  :func:`~gear_twin.core.flank.surfaces.deviation_full` (Newton on Eqs. 24-33), to 0.01 µm;
* crowning / slope definitions against a parabola and a line worked in closed form;
* the measured path against the design path: the design's own topography read back must
  give the design's objective (to 1e-6: the CSV carries 1e-6 µm), and a flank measured on
  design B evaluated under design A must give B's objective (the measured gaps replace the
  design's).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from gear_twin.config.loader import load_config
from gear_twin.core.flank.iso1328 import (
    lead_evaluation_range,
    pinion_tolerances,
    profile_evaluation_range,
)
from gear_twin.core.flank.modification import Modification
from gear_twin.core.flank.sheet import (
    chord_crowning,
    flank_sheet,
    lead_chart,
    mean_line_slope,
    profile_chart,
)
from gear_twin.core.flank.surfaces import deviation_full
from gear_twin.core.flank.topography import from_charts
from gear_twin.core.geometry import GearGeometry
from gear_twin.core.optimize.measured import evaluate_as_measured
from gear_twin.core.optimize.objective import EvaluationContext, evaluate, make_conditions
from gear_twin.core.optimize.robust import iso1328_tolerances
from gear_twin.errors import DataError
from gear_twin.io.flank_csv import read_relief_csv, topography_from_table
from gear_twin.report.flank_sheet import write_sheet

from reliability_helpers import run_cli

SCHEME4 = Modification(7.45e-3, 2.54e-3)


@pytest.fixture(scope="module")
def setup():
    cfg = load_config()
    return cfg, GearGeometry.from_config(cfg)


def test_iso1328_tolerances_worked_by_hand(setup):
    """Grade 6, √2 = 1.414214: f_Hα = (0.8 + 0.051884 + 4)·√2 = 6.8616; f_fα = (1.1 + 5)·√2
    = 8.6267; f_Hβ = (0.05·7.20304 + 0.35·5.74456 + 4)·√2 = 9.0096; f_fβ = (0.07·7.20304 +
    0.45·5.74456 + 4)·√2 = 10.0257; F_α = √(6.8616² + 8.6267²) = 11.0228; F_β = 13.4792 µm
    (tolerance 1e-3 µm: the hand rounding)."""
    _, geo = setup
    tol = {k: v * 1e6 for k, v in pinion_tolerances(geo, 6).items()}
    hand = {"f_Halpha": 6.8616, "f_falpha": 8.6267, "f_Hbeta": 9.0096, "f_fbeta": 10.0257,
            "F_alpha": 11.0228, "F_beta": 13.4792}
    for k, v in hand.items():
        assert tol[k] == pytest.approx(v, abs=1e-3), k
    # grade 7 is one step of √2 coarser
    assert pinion_tolerances(geo, 7)["f_Halpha"] == pytest.approx(
        pinion_tolerances(geo, 6)["f_Halpha"] * math.sqrt(2), rel=1e-12)
    # the robust objective uses the same three (one formula set)
    for k, v in iso1328_tolerances(geo, 6).items():
        assert v == pytest.approx(pinion_tolerances(geo, 6)[k], rel=1e-12)


def test_evaluation_ranges_are_iso1328_defaults(setup):
    """L_β = 33 − 2·min(1.65, 2) = 29.7 mm; L_α = 92 % of L_AE from the SAP end."""
    _, geo = setup
    assert lead_evaluation_range(33e-3, 2e-3) == pytest.approx((-14.85e-3, 14.85e-3))
    assert lead_evaluation_range(10e-3, 2e-3) == pytest.approx((-4.5e-3, 4.5e-3))
    s0, s1 = geo.path_of_contact
    lo, hi = profile_evaluation_range(s0, s1)
    assert (lo, hi) == pytest.approx((s0, s0 + 0.92 * (s1 - s0)))


def test_crowning_and_slope_definitions_closed_form():
    x = np.linspace(-2.0, 2.0, 401)
    assert chord_crowning(x, 3.0 * x ** 2) == pytest.approx(12.0, rel=1e-12)   # c·h²
    assert chord_crowning(x, 0.5 * x + 1.0) == pytest.approx(0.0, abs=1e-12)
    assert mean_line_slope(x, 0.5 * x + 1.0) == pytest.approx(2.0, rel=1e-12)
    assert mean_line_slope(x, 3.0 * x ** 2) == pytest.approx(0.0, abs=1e-9)


def test_charts_equal_the_full_generation(setup):
    """Profile and lead chart (normal values) against the slow full generation, 0.01 µm."""
    cfg, geo = setup
    p = profile_chart(geo, SCHEME4, cfg.modification, "drive", 0.004, n=7)
    ref = deviation_full(geo, SCHEME4, cfg.modification, p.position, np.full(7, 0.004))
    assert np.max(np.abs(p.relief_n - ref)) < 0.01e-6
    ln = lead_chart(geo, SCHEME4, cfg.modification, "drive", n=7)
    ref = deviation_full(geo, SCHEME4, cfg.modification, np.full(7, ln.at), ln.position)
    assert np.max(np.abs(ln.relief_n - ref)) < 0.01e-6
    # transverse = normal / cos β_b
    assert np.allclose(p.relief_t * math.cos(geo.base_helix_angle), p.relief_n, rtol=1e-12)


def test_sheet_amounts_and_lead_slope_sign(setup):
    cfg, geo = setup
    plain = flank_sheet(geo, SCHEME4, cfg.modification, 6)
    sloped = flank_sheet(geo, Modification(SCHEME4.a, SCHEME4.b, 10e-6), cfg.modification, 6)
    d0, d1 = plain.flanks[0], sloped.flanks[0]
    # the tip relief is the generated one at the tip, mid-face (transverse)
    ref = deviation_full(geo, SCHEME4, cfg.modification, np.array([geo.path_of_contact[1]]),
                         np.array([0.0]))[0] / math.cos(geo.base_helix_angle)
    assert d0.tip_relief_um == pytest.approx(ref * 1e6, abs=0.01)
    # a lead slope of 10 µm over b adds 10·L_β/b over L_β, relief growing towards +z
    lo, hi = lead_evaluation_range(geo.face_width[0], geo.normal_module)
    assert d1.lead_slope_um - d0.lead_slope_um == pytest.approx(
        10.0 * (hi - lo) / geo.face_width[0], rel=1e-9)
    assert d1.lead_crowning_um == pytest.approx(d0.lead_crowning_um, abs=1e-6)
    assert sloped.flanks[1].lead_slope_um == pytest.approx(plain.flanks[1].lead_slope_um)
    assert plain.to_dict()["mating_gear"] == "unmodified"


def test_csv_round_trip_and_topography(setup, tmp_path):
    """The written CSV read back equals the charts (to the CSV's 1e-6 µm) and its
    topography reproduces the generated gaps on the LTCA cells to 0.01 µm."""
    cfg, geo = setup
    sheet = flank_sheet(geo, SCHEME4, cfg.modification, 6)
    write_sheet(geo, SCHEME4, cfg.modification, sheet, tmp_path, "scheme4", figures=False)
    table = read_relief_csv(tmp_path / "topography.csv")
    mid = sheet.profile_charts["drive"][1]
    prof = table.select("profile", "drive")
    m = np.abs(prof.face - mid.at) < 1e-9
    assert np.max(np.abs(prof.relief[m] - mid.relief_t)) < 2e-12
    topo = topography_from_table(table, "drive", math.cos(geo.base_helix_angle))
    s = np.linspace(*geo.path_of_contact, 23)
    z = np.linspace(-0.016, 0.016, 17)
    S, Z = np.meshgrid(s, z, indexing="ij")
    ref = deviation_full(geo, SCHEME4, cfg.modification, S.ravel()[::9], Z.ravel()[::9])
    assert np.max(np.abs(topo.normal_deviation(S.ravel()[::9], Z.ravel()[::9]) - ref)) < 0.01e-6


def _ctx(cfg):
    return EvaluationContext.from_config(cfg, conditions=make_conditions([100.0, 400.0],
                                                                         [5000.0]))


def test_measured_flank_replaces_the_design_gaps(setup, tmp_path):
    cfg, geo = setup
    ctx = _ctx(cfg)
    sheet = flank_sheet(geo, SCHEME4, cfg.modification, 6)
    write_sheet(geo, SCHEME4, cfg.modification, sheet, tmp_path, "scheme4", figures=False)
    table = read_relief_csv(tmp_path / "topography.csv")
    topo = topography_from_table(table, "drive", math.cos(geo.base_helix_angle))
    own = evaluate_as_measured(SCHEME4, ctx, topo)
    assert own.measured.objective == pytest.approx(own.design.objective, rel=1e-6)
    assert own.extrapolated == pytest.approx(0.0, abs=1e-6)   # CSV keeps 1e-6 mm
    other = evaluate_as_measured(Modification(0.0, 0.0), ctx, topo)
    assert other.measured.objective == pytest.approx(evaluate(SCHEME4, ctx).objective,
                                                     rel=1e-6)
    assert abs(other.change) > 0.05      # the unmodified design differs from scheme 4
    # one profile + one lead trace: the separable reconstruction (1), within 2.5 % (< 1 %
    # with the first slice calibration, 1.8 % with the refit to the FE clamped at 8 m_n)
    mid, ref = sheet.profile_charts["drive"][1], sheet.lead_charts["drive"][1]
    sep = from_charts(mid.position, mid.relief_t, mid.at, ref.position, ref.relief_t, ref.at,
                      math.cos(geo.base_helix_angle))
    res = evaluate_as_measured(SCHEME4, ctx, sep)
    assert res.measured.objective == pytest.approx(res.design.objective, rel=0.025)


HEADER = "trace,flank,roll_length_mm,face_mm,relief_um\n"


@pytest.mark.parametrize("body, needle", [
    ("trace,flank,roll_length_mm,face_mm,relief_mm\nprofile,drive,7,0,1\n",
     "column 'relief_mm': wrong unit, expected 'relief_um'"),
    ("trace,roll_length_mm,relief_um\nprofile,7,1\n", "column 'face_mm' missing"),
    (HEADER + "profile,drive,7,0,nan\n", "relief_um = 'nan': must be finite"),
    (HEADER + "profile,drive,7,0,5000\n", "relief_um = 5000: beyond"),
    (HEADER + "wobble,drive,7,0,1\n", "trace = 'wobble'"),
    (HEADER + "topography,drive,7,0,1\ntopography,drive,8,0,1\ntopography,drive,8,1,1\n",
     "do not form a full grid"),
    (HEADER + "profile,drive,7,0,1\nprofile,drive,8,0,2\nlead,drive,7.5,0,3\n"
     "lead,drive,7.5,1,3\n", "disagree by more than"),
])
def test_bad_measured_csv_is_one_line(setup, tmp_path, body, needle):
    _, geo = setup
    p = tmp_path / "m.csv"
    p.write_text(body)
    with pytest.raises(DataError) as exc:
        topography_from_table(read_relief_csv(p), "drive", math.cos(geo.base_helix_angle))
    assert needle in str(exc.value) and "\n" not in str(exc.value)


def test_cli_sheet_and_measured(tmp_path):
    out = tmp_path / "s"
    run = run_cli(["sheet", "--scheme", "scheme4", "--out", out, "--json"], timeout_s=300)
    assert run.rc == 0, run.stderr
    for name in ("sheet.json", "sheet.md", "topography.csv", "kchart.png", "topography.png"):
        assert (out / name).stat().st_size > 0, name
    assert "mating gear is unmodified" in (out / "sheet.md").read_text()
    bad = tmp_path / "bad.csv"
    bad.write_text("trace,roll_length_m,face_mm,relief_um\nprofile,0.007,0,1\n")
    run = run_cli(["sheet", "--scheme", "scheme4", "--out", tmp_path / "t", "--no-figures",
                   "--measured", bad])
    assert run.rc == 2 and "roll_length_m" in run.stderr
    assert "Traceback" not in run.stderr and len(run.stderr.strip().splitlines()) == 1
    # a measured range that misses L_alpha is refused, not extrapolated silently
    short = tmp_path / "short.csv"
    short.write_text(HEADER + "".join(f"topography,drive,{r},{z},1\n" for r in (8, 9)
                                      for z in (-15, 15)))
    run = run_cli(["sheet", "--scheme", "scheme4", "--out", tmp_path / "u", "--no-figures",
                   "--measured", short])
    assert run.rc == 2 and "must cover the profile evaluation range" in run.stderr
    run = run_cli(["sheet", "--out", tmp_path / "v", "--design", bad])
    assert run.rc == 2 and "--design" in run.stderr
