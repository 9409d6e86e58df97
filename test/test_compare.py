"""Measured vs. simulated comparison (gear_twin.analysis.compare, gear-twin compare).

Two synthetic runs of the paper's check: the same mesh-periodic LTE shape scaled to
6.8″ (measured) and 6.9″ (simulated) peak-to-peak, started at different mesh phases,
at different speeds and sample rates. Expected: relative ptp difference
(6.9 − 6.8)/6.8 = +1.47 % within 0.05 % (the shape is sampled at 64–80 points per
mesh cycle; the ptp of a sampled smooth curve is within ~0.1 % of the true one and the
same for both runs), the phase shift recovered within 0.1 deg of pinion rotation
(1/128 of a mesh cycle is 0.13 deg; parabolic interpolation does better), and after
the alignment the two curves differ only by the 1.5 % scale (rms difference ≈ 1.5 % of
the rms of the curve, checked to 20 %).
"""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from gear_twin.analysis.compare import compare_bags, mesh_phase_shift, plot_compare, without_curves
from gear_twin.io.csv_import import MeasuredLog
from gear_twin.io.measured_bag import write_bag
from gear_twin.errors import DataError
from reliability_helpers import run_cli

Z1, Z2 = 22, 59
AS = 180.0 / math.pi * 3600.0


def shape(theta):
    """A mesh-periodic LTE shape (arcsec), ptp normalised to 1."""
    y = np.cos(Z1 * theta) + 0.15 * np.cos(2 * Z1 * theta + 0.8) + \
        0.05 * np.cos(3 * Z1 * theta - 1.1)
    grid = np.linspace(0, 2 * math.pi / Z1, 100001)
    g = np.cos(Z1 * grid) + 0.15 * np.cos(2 * Z1 * grid + 0.8) + \
        0.05 * np.cos(3 * Z1 * grid - 1.1)
    return y / np.ptp(g)


def make_bag(path, ptp, phase0, rpm, rate, seconds, teeth=(Z1, Z2)):
    t = np.arange(0.0, seconds, 1.0 / rate)
    w = rpm * 2 * math.pi / 60
    theta = w * t
    lte = ptp * shape(theta + phase0) - 20.0
    gear = theta * Z1 / Z2 + lte / AS
    log = MeasuredLog(t, theta, gear, np.full(t.size, 100.0), None, np.full(t.size, w),
                      None, teeth)
    write_bag(log, path)
    return path


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("cmp")
    meas = make_bag(d / "meas", 6.8, 0.0, 14.0, 250.0, 20.0)
    sim = make_bag(d / "sim", 6.9, math.radians(5.3), 14.0, 300.0, 12.0)
    return meas, sim


def test_mesh_phase_shift_recovers_fractional_shift():
    n = 128
    x = np.arange(n) / n * 2 * math.pi
    a = np.cos(x) + 0.2 * np.cos(2 * x)
    b = np.cos(x - 2 * math.pi * 7.4 / n) + 0.2 * np.cos(2 * (x - 2 * math.pi * 7.4 / n))
    s, c = mesh_phase_shift(a, b)
    assert s == pytest.approx(7.4, abs=0.05) and c > 0.99


def test_paper_check_analogue(bags):
    meas, sim = bags
    r = compare_bags(meas, sim, settle=0.0)
    assert r["measured"]["ptp_sync_average_arcsec"] == pytest.approx(6.8, rel=2e-3)
    assert r["simulated"]["ptp_sync_average_arcsec"] == pytest.approx(6.9, rel=2e-3)
    assert r["relative"]["ptp_sync_average_arcsec"] == pytest.approx(0.1 / 6.8, abs=5e-4)
    assert r["relative"]["ptp_arcsec"] == pytest.approx(0.1 / 6.8, abs=5e-4)
    mesh1 = next(o for o in r["orders"] if o["name"] == "mesh x1")
    assert mesh1["relative"] == pytest.approx(0.1 / 6.8, abs=1e-4)
    # the simulated curve starts 5.3 deg (pinion) ahead: shifting it back by 5.3 deg
    shift = r["alignment"]["shift_deg_pinion"] % (360 / Z1)
    assert min(abs(shift - (360 / Z1 - 5.3)), abs(shift + 5.3)) < 0.1 or \
        abs(shift - 5.3) < 0.1, shift
    c = r["curves"]
    rms = float(np.sqrt(np.mean(c["measured"] ** 2)))
    assert r["alignment"]["rms_difference_common_grid_arcsec"] == \
        pytest.approx(rms * 0.1 / 6.8, rel=0.2)
    assert r["alignment"]["correlation"] > 0.999
    json.dumps(without_curves(r))     # JSON-able without the arrays


def test_plot_is_written(bags, tmp_path):
    meas, sim = bags
    out = plot_compare(compare_bags(meas, sim), tmp_path / "sub" / "cmp.png")
    data = open(out, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_mismatched_pairs_and_cli_errors(bags, tmp_path):
    meas, _ = bags
    other = make_bag(tmp_path / "other", 6.9, 0.0, 14.0, 250.0, 12.0, teeth=(23, 59))
    with pytest.raises(DataError, match="different pairs"):
        compare_bags(meas, other)
    # in this process (reliability_helpers.run_cli; a real process gives the same status
    # and stderr: test_reliability_cli.py::test_subprocess_and_in_process_agree)
    r = run_cli(["compare", meas, tmp_path / "missing"])
    assert r.rc == 2 and "Traceback" not in r.stderr
    assert "does not exist" in r.error_lines[-1], r.stderr


def test_cli_compare_json(bags, tmp_path):
    meas, sim = bags
    r = subprocess.run([sys.executable, "-m", "gear_twin.cli.main", "compare", str(meas),
                        str(sim), "--json", "--plot", str(tmp_path / "c.png")],
                       capture_output=True, text=True, timeout=90)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["relative"]["ptp_arcsec"] == pytest.approx(0.0147, abs=5e-4)
    assert (tmp_path / "c.png").is_file() and "curves" not in d
