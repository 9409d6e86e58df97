"""scripts/fe_holdout.py (the FE calibration's hold-out study, docs/fe-compliance.md): each
named pair is the embedded config changed only as the docs name it, at the clamp depth and
with the slice parameters asked for, and it is a pair the core accepts.

Exact checks on the loaded configs (no FE is built here: a build takes minutes per gear;
the script's run is the study itself).
"""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest
import yaml

from gear_twin.config.loader import load_config
from gear_twin.core.geometry import GearGeometry

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("fe_holdout", ROOT / "scripts" / "fe_holdout.py")
holdout = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(holdout)


def _load(tmp_path, pair, rim_depth=None, params=None):
    path = tmp_path / f"{pair}.yaml"
    path.write_text(yaml.safe_dump(holdout.pair_overrides(pair, rim_depth, params)))
    cfg = load_config(path)
    return cfg, GearGeometry.from_config(cfg)


@pytest.mark.parametrize("pair", sorted(holdout.PAIRS))
def test_each_pair_differs_from_the_default_only_as_named(tmp_path, pair):
    base = load_config()
    cfg, _geo = _load(tmp_path, pair)
    assert cfg.fe.rim_depth == base.fe.rim_depth == 8.0       # the embedded clamp
    assert cfg.slice_compliance == base.slice_compliance     # the default pair's refit
    assert cfg.material == base.material and cfg.rack == base.rack
    assert cfg.pair.face_width == base.pair.face_width
    assert cfg.pair.normal_module == base.pair.normal_module
    if pair == "default":
        assert cfg.pair == base.pair
    elif pair == "spur":
        assert cfg.pair.helix_angle == 0.0
        assert (cfg.pair.teeth, cfg.pair.profile_shift) == (base.pair.teeth,
                                                            base.pair.profile_shift)
    else:
        assert cfg.pair.teeth == (30, 70) and tuple(cfg.pair.profile_shift) == (0.0, 0.0)
        assert math.isclose(cfg.pair.helix_angle, math.radians(20.0), rel_tol=1e-12)
        assert math.isclose(cfg.pair.normal_pressure_angle, math.radians(20.0),
                            rel_tol=1e-12)


def test_clamp_depth_and_first_fit_are_applied(tmp_path):
    cfg, _geo = _load(tmp_path, "spur", 4, holdout.FIRST_FIT)
    assert cfg.fe.rim_depth == 4.0
    got = {k: getattr(cfg.slice_compliance, k) for k in holdout.FIRST_FIT}
    assert got == holdout.FIRST_FIT
    assert holdout.calibrate_argv(Path("p.yaml"), None) == \
        ["fe-compliance", "--calibrate", "--config", "p.yaml", "--json"]


def test_an_unknown_pair_is_one_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        holdout.main(["bogus"])
    assert exc.value.code == 2
    assert capsys.readouterr().err.splitlines()[-1].endswith(
        "error: PAIR = bogus: give one or more of default, spur, z30_70, or --clamp")
