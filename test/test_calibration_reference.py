"""The embedded slice_compliance constants are the fit to the FE — checked in every run.

The fit (gear_twin.core.slice_calibration.calibrate) needs only the FE's output, the
unmodified pair's FE TVMS mean and |h1..h8| at the calibration loads; that output is
recorded in test/data/slice_calibration_fe_reference.json by
``scripts/record_fe_reference.py``. Here, without building the FE, one Gauss-Newton step
of the fit's own residual from the constants of the config (and of the model defaults)
must move each free parameter by less than half its standard error (the slow test of
test_slice_calibration.py refits from scratch and allows the same), and a parameter that
sits on a bound must be held there by the bound. The record itself is checked against a
fresh FE build in the slow test below. Nothing here names a number of the fit: the
constants come from the config, the reference from the FE run.
"""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from gear_twin.config.loader import load_config
from gear_twin.core import calibration_reference as cr
from gear_twin.core.contact.compliance import ComplianceOptions, options_of
from gear_twin.core.slice_calibration import CALIBRATION_BOUNDS
from gear_twin.errors import GearTwinError

RECORD = Path(__file__).resolve().parent / "data" / "slice_calibration_fe_reference.json"


@pytest.fixture(scope="module")
def cfg():
    return load_config()


@pytest.fixture(scope="module")
def reference(cfg):
    return cr.read_record(RECORD, cfg)


@pytest.fixture(scope="module")
def step(cfg, reference):
    return cr.gauss_newton_step(cfg, reference)


def test_config_constants_are_the_model_defaults(cfg):
    """The embedded config's section and the compliance model's defaults are the same
    constants (so checking the config checks both)."""
    opts, default = options_of(cfg.slice_compliance), ComplianceOptions()
    for key in cr.CHECKED:
        assert getattr(opts, key) == getattr(default, key), key


def test_one_gauss_newton_step_from_the_constants_stays_within_their_standard_error(step):
    """At the fit's optimum the Gauss-Newton step vanishes; the embedded constants are
    the fit rounded to two decimals, so the step is their rounding: below half the
    standard error of each free parameter. A parameter held at its bound is one the fit
    found on it (the step pushes outward). The step does not lower the residual by more
    than 1 % of its rms (it would, from a point that is not the optimum)."""
    lo, hi = CALIBRATION_BOUNDS
    for i, key in enumerate(cr.CHECKED):
        if key in step["held"]:
            assert step["x"][key] in (lo[i], hi[i]), key
            continue
        assert abs(step["step"][key]) < 0.5 * step["std_error"][key], (
            f"slice_compliance.{key} = {step['x'][key]}: not the fit to the recorded FE "
            f"(Gauss-Newton step {step['step'][key]:+.4f}, standard error "
            f"{step['std_error'][key]:.4f}); if the FE changed, rerun "
            f"scripts/record_fe_reference.py, then gear-twin fe-compliance --calibrate")
    assert step["rms_log_step"] > 0.99 * step["rms_log"]


def test_the_check_fails_for_constants_that_are_not_the_fit(cfg, reference, step):
    """The same step from constants moved by 3 standard errors (the face-coupling length
    λ/h, the best identified free parameter) points back by more than one standard
    error — the check above can fail."""
    free = [k for k in cr.CHECKED if k not in step["held"]]
    key = min(free, key=lambda k: step["std_error"][k] / max(abs(step["x"][k]), 1e-9))
    moved = dataclasses.replace(options_of(cfg.slice_compliance),
                                **{key: step["x"][key] + 3 * step["std_error"][key]})
    off = cr.gauss_newton_step(cfg, reference, moved)
    assert off["step"][key] < -step["std_error"][key]


def test_record_of_other_settings_is_refused(cfg, tmp_path):
    """A record made with other FE mesh settings is refused, naming the file and the
    script that regenerates it."""
    rec = json.loads(RECORD.read_text())
    rec["settings"]["fe_mesh"]["flank_size_modules"] = 99.0
    path = tmp_path / "r.json"
    cr.write_record(path, rec)
    with pytest.raises(GearTwinError, match="record_fe_reference.py"):
        cr.read_record(path, cfg)


@pytest.mark.slow
def test_record_equals_a_fresh_fe_build(cfg, reference):
    """The recorded FE TVMS equals the FE's output now (builds the default FE into the
    user's cache if missing, ~1 min); 1e-9 relative: the same deterministic computation."""
    fresh = cr.fe_reference(cfg)["tvms"]
    for load, row in reference.items():
        assert fresh[load]["mean_N_per_m"] == pytest.approx(row["mean_N_per_m"], rel=1e-9)
        assert fresh[load]["h_N_per_m"] == pytest.approx(row["h_N_per_m"], rel=1e-9)
