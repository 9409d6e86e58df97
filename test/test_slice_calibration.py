"""The slice model's calibration to the FE (gear_twin.core.slice_calibration.calibrate,
docs/fe-compliance.md "Calibration of the slice model").

The fitter is checked on a target with known parameters (a slice pair built with other
options: it must find them again); the embedded defaults are checked against a new fit to
the default FE in the slow test (it builds the FE of the default pair, ~1 min).
"""
import dataclasses
import json

import pytest

from gear_twin.benchmarks import fe
from gear_twin.core import slice_calibration as sc
from gear_twin.cli.main import main
from gear_twin.config.loader import config_with, load_config
from gear_twin.core.contact.compliance import ComplianceOptions
from gear_twin.errors import ConfigError
from gear_twin.core.geometry import GearGeometry
from gear_twin.core.pair import GearPair


def _small(cfg):
    return dataclasses.replace(cfg, ltca=dataclasses.replace(
        cfg.ltca, positions_per_mesh_cycle=24, points_per_contact_line=16))


def test_calibration_recovers_known_parameters():
    """Target: the slice TVMS with λ/h 0.9, κ 0.2, beam factor 0.7 at h_f 2.5 (inside
    the bounds). Started from the uncalibrated options, the fit drives the residual to
    < 1e-4 rms (the mean's relative error, h1..h8 over the ripple) and recovers all four
    parameters, h_f = 2.5 included, to 1e-5 relative: the target is noise-free and built
    by the same model, so the least-squares optimum is the truth (1e-5 leaves room for
    another platform's round-off in the finite-difference Jacobian — h_f, the least
    identified, has the largest standard error)."""
    cfg = _small(load_config())
    geo = GearGeometry.from_config(cfg)
    truth = ComplianceOptions(solid_blank_hf=2.5, coupling_length_factor=0.9,
                              rim_coupling=0.2, beam_compliance_factor=0.7)
    target = sc.slice_pair(cfg, geo, truth)
    res = sc.calibrate(target)
    got = res["fitted"]
    assert res["rms_before"] > 0.05
    assert res["rms_after"] < 1e-4
    fitted = res["errors"]["fitted"]
    assert fitted["mean_rms"] < 1e-4 and fitted["harmonics_rms"] < 1e-4
    assert res["errors"]["uncalibrated"]["harmonics_rms"] > 0.05
    assert got["coupling_length_factor"] == pytest.approx(0.9, rel=1e-5)
    assert got["rim_coupling"] == pytest.approx(0.2, rel=1e-5)
    assert got["beam_compliance_factor"] == pytest.approx(0.7, rel=1e-5)
    assert got["solid_blank_hf"] == pytest.approx(2.5, rel=1e-5)


def test_residuals_weigh_harmonics_by_amplitude():
    """By hand: a 10 % error of h1 (1e6 N/m) is a residual of 1e5 / R_ref, a 10 % error
    of h3 (1e4 N/m) one of 1e3 / R_ref — 100× smaller (the log residual made them equal);
    the mean enters as MEAN_WEIGHT × its relative error; a zero harmonic is admitted, a
    zero reference ripple is one error line. transfer_errors: rms of the same ratios."""
    ref = {"100": {"mean_N_per_m": 1e8, "h_N_per_m": [1e6, 1e5, 1e4]}}
    R = (1e12 + 1e10 + 1e8) ** 0.5
    a = {"100": {"mean_N_per_m": 1.02e8, "h_N_per_m": [1.1e6, 1e5, 1e4]}}
    b = {"100": {"mean_N_per_m": 1e8, "h_N_per_m": [1e6, 1e5, 1.1e4]}}
    ra = sc.calibration_residuals(ref, a, 3)
    rb = sc.calibration_residuals(ref, b, 3)
    assert ra == pytest.approx([sc.MEAN_WEIGHT * 0.02, 1e5 / R, 0.0, 0.0], rel=1e-9, abs=1e-15)
    assert rb == pytest.approx([0.0, 0.0, 0.0, 1e3 / R], rel=1e-9, abs=1e-15)
    e = sc.transfer_errors(ref, a, 3)
    assert e["mean_rms"] == pytest.approx(0.02, rel=1e-9)
    assert e["harmonics_rms"] == pytest.approx(1e5 / R / 3 ** 0.5, rel=1e-9)
    assert e["ripple_ratio"][0] == pytest.approx((1.21e12 + 1e10 + 1e8) ** 0.5 / R)
    zero = {"100": {"mean_N_per_m": 1e8, "h_N_per_m": [1e6, 0.0, 1e4]}}
    assert sc.calibration_residuals(ref, zero, 3)[2] == pytest.approx(-1e5 / R)
    from gear_twin.errors import GearTwinError
    with pytest.raises(GearTwinError, match=r"^TVMS ripple at 100 N m = 0"):
        sc.calibration_residuals({"100": {"mean_N_per_m": 1e8, "h_N_per_m": [0.0] * 3}},
                                 a, 3)
    with pytest.raises(GearTwinError, match=r"^TVMS \|h2\| at 100 N m = nan"):
        sc.calibration_residuals(ref, {"100": {"mean_N_per_m": 1e8,
                                               "h_N_per_m": [1e6, float("nan"), 1e4]}}, 3)


@pytest.mark.slow
def test_embedded_defaults_are_the_fit_to_the_default_fe():
    """A new fit to the default FE (built into the user's cache if missing) gives the
    embedded defaults within half their standard error, and the rms residual of the TVMS
    mean and h1..h8 falls from > 0.08 (uncalibrated; measured 0.111) to < 0.02 (measured
    0.0077; docs/fe-compliance.md), the mean within 0.5 % and h1..h8 within 2 % of the FE
    ripple (measured 0.06 % / 0.8 %)."""
    cfg = load_config()
    geo = GearGeometry.from_config(cfg)
    res = sc.calibrate(GearPair(fe.fe_config(cfg), geo))
    default = ComplianceOptions()
    for key, value in res["fitted"].items():
        assert abs(value - getattr(default, key)) <= 0.5 * res["std_error"][key] + 0.01, key
    assert res["rms_before"] > 0.08
    assert res["rms_after"] < 0.02
    assert res["errors"]["fitted"]["mean_rms"] < 5e-3
    assert res["errors"]["fitted"]["harmonics_rms"] < 0.02


def test_config_section_is_the_model_default_and_reaches_the_pair():
    """The embedded ``slice_compliance`` section equals the compliance model's defaults
    (one fit, two places: this keeps them together), a changed value reaches the pair's
    compliance and the Sainsot limit check, and a bad value is one error naming the key."""
    cfg = load_config()
    sc = cfg.slice_compliance
    d = ComplianceOptions()
    for key in ("section", "solid_blank_hf", "coupling_length_factor", "rim_coupling",
                "beam_compliance_factor"):
        assert getattr(sc, key) == getattr(d, key), key
    small = {"ltca": {"positions_per_mesh_cycle": 12, "points_per_contact_line": 8}}
    other = config_with(cfg, {**small, "slice_compliance": {"rim_coupling": 0.1,
                                                            "solid_blank_hf": 3.0}})
    comp = GearPair(other).compliance
    assert comp.options.rim_coupling == 0.1 and comp.options.solid_blank_hf == 3.0
    base = GearPair(config_with(cfg, small)).compliance
    assert comp.C.max() != base.C.max()
    for bad, key in (({"rim_coupling": 0.7}, "slice_compliance.rim_coupling"),
                     ({"solid_blank_hf": 1.0}, "slice_compliance.solid_blank_hf"),
                     ({"beam_factor": 1.0}, "slice_compliance")):
        with pytest.raises(ConfigError) as err:
            config_with(cfg, {"slice_compliance": bad})
        assert str(err.value).startswith(key), str(err.value)


def test_cli_calibrate_prints_a_config_block(tmp_path, capsys):
    """`gear-twin fe-compliance --calibrate` on a coarse FE (small grids: plumbing, not
    numbers): builds the FE into the given cache, fits, and prints the four parameters as a
    `slice_compliance:` block whose values load as a config; the fit does not end worse
    than where it started."""
    cfg_file = tmp_path / "c.yaml"
    cfg_file.write_text("fe_mesh: {flank_size_modules: 1.2, body_size_modules: 4.0, "
                        "layer_size_modules: 4.0, grid_roll: 4, grid_face: 6, "
                        "segment_teeth: 3}\n"
                        "ltca: {positions_per_mesh_cycle: 16, points_per_contact_line: 8}\n")
    base = ["fe-compliance", "--config", str(cfg_file), "--cache", str(tmp_path / "c"),
            "--calibrate"]
    assert main(base + ["--json"]) == 0
    out = capsys.readouterr()
    assert "slice calibration" in out.err
    cal = json.loads(out.out)["calibration"]
    assert set(cal["fitted"]) == set(sc.CALIBRATED)
    assert cal["rms_after"] <= cal["rms_before"]
    assert main(base) == 0
    text = capsys.readouterr().out
    block = text[text.index("slice_compliance:"):]
    import yaml
    values = yaml.safe_load(block)["slice_compliance"]
    assert config_with(load_config(), {"slice_compliance": values}).slice_compliance
