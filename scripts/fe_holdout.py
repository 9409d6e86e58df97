"""The FE calibration's hold-out study and clamp-depth study (docs/fe-compliance.md).

    .venv/bin/python scripts/fe_holdout.py [--rim-depth D] [--cache DIR] [--json] PAIR...
    .venv/bin/python scripts/fe_holdout.py --clamp 4 8 10

PAIR is one of ``default`` (the embedded 22/59 pair, β 32°), ``spur`` (the default pair
with β = 0, teeth, shifts and face widths kept) and ``z30_70`` (30/70 teeth, β 20°,
α_n 20°, no profile shift; m_n and face widths of the default). Each pair is a config that
differs from the embedded one only as named (``--rim-depth``: the FE clamp
``fe_mesh.rim_depth_modules``, default the embedded 8 m_n). For each pair the script runs
``gear-twin fe-compliance --calibrate --config <pair.yaml>`` twice: with the embedded
``slice_compliance`` (the rows "uncalibrated", "config" = the default pair's refit, and
"fitted" = that pair's own refit) and with the first fit's parameters (its "config" row).
Each row: the slice model's rms error of the TVMS mean, of |h1..h8| (of the FE ripple)
and the ripple ratio per calibration load, against that pair's FE.

``--clamp D...`` prints ``gear_twin.benchmarks.fe.clamp_row(D)`` per rim depth instead
(the clamp-depth table). Every FE is built once and cached (keyed by the geometry and the
FE settings, so each depth and pair has its own files); a build takes minutes per gear.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
from pathlib import Path

import yaml

#: how each pair differs from the embedded config
PAIRS: dict[str, dict] = {
    "default": {},
    "spur": {"gear_pair": {"helix_angle_deg": 0.0}},
    "z30_70": {"gear_pair": {"teeth": [30, 70], "helix_angle_deg": 20.0,
                             "normal_pressure_angle_deg": 20.0, "profile_shift": [0.0, 0.0]}},
}
#: the first calibration (FE clamped at 4 m_n, log residual), the table's "first fit"
FIRST_FIT = {"solid_blank_hf": 1.4, "coupling_length_factor": 0.79, "rim_coupling": 0.26,
             "beam_compliance_factor": 0.62}
#: the parameter sets of the table: name -> slice_compliance overrides (None: embedded)
PARAMETER_SETS: dict[str, dict | None] = {"default refit": None, "first fit": FIRST_FIT}


def pair_overrides(pair: str, rim_depth: float | None = None,
                   slice_params: dict | None = None) -> dict:
    """The config overrides (a YAML mapping) of ``pair`` at the clamp ``rim_depth``
    (m_n; None: embedded) with ``slice_params`` (None: the embedded slice_compliance)."""
    out = {section: dict(keys) for section, keys in PAIRS[pair].items()}
    if rim_depth is not None:
        out["fe_mesh"] = {"rim_depth_modules": float(rim_depth)}
    if slice_params is not None:
        out["slice_compliance"] = dict(slice_params)
    return out


def calibrate_argv(config: Path, cache: str | None) -> list[str]:
    """The ``gear-twin`` arguments of one calibration run."""
    return ["fe-compliance", "--calibrate", "--config", str(config), "--json"] + \
        (["--cache", cache] if cache else [])


def _gear_twin_json(argv: list[str]) -> dict:
    from gear_twin.cli.main import main
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(argv)
    if rc:
        raise SystemExit(rc)
    return json.loads(out.getvalue())


def rows(pairs, rim_depth=None, cache=None) -> list[dict]:
    """One row per (pair, slice parameters): the errors ``gear-twin fe-compliance
    --calibrate`` reports, and the fitted parameters of the pair's own refit."""
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for pair in pairs:
            for set_name, params in PARAMETER_SETS.items():
                path = Path(tmp) / f"{pair}-{set_name.replace(' ', '_')}.yaml"
                path.write_text(yaml.safe_dump(pair_overrides(pair, rim_depth, params)))
                cal = _gear_twin_json(calibrate_argv(path, cache))["calibration"]
                shown = {"config": set_name}
                if params is None:
                    shown.update({"uncalibrated": "uncalibrated", "fitted": "own refit"})
                for key, label in shown.items():
                    e = cal["errors"][key]
                    out.append({"pair": pair, "parameters": label,
                                "mean_rms": e["mean_rms"], "harmonics_rms": e["harmonics_rms"],
                                "ripple_ratio": e["ripple_ratio"],
                                **({"fitted": cal["fitted"], "std_error": cal["std_error"],
                                    "at_bound": cal["at_bound"]} if key == "fitted" else {})})
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("pairs", nargs="*", metavar="PAIR",
                   help=f"one or more of {', '.join(PAIRS)}")
    p.add_argument("--rim-depth", type=float, default=None, metavar="D",
                   help="FE clamp depth below the root circle (normal modules)")
    p.add_argument("--cache", default=None, metavar="DIR", help="FE cache folder")
    p.add_argument("--clamp", type=float, nargs="+", default=None, metavar="D",
                   help="the clamp-depth rows at these depths instead")
    p.add_argument("--json", action="store_true", help="print JSON")
    args = p.parse_args(argv)
    if args.clamp:
        from gear_twin.benchmarks.fe import clamp_row
        result = [clamp_row(d) for d in args.clamp]
        print(json.dumps(result, indent=1))
        return 0
    unknown = [x for x in args.pairs if x not in PAIRS]
    if unknown or not args.pairs:
        p.error(f"PAIR = {' '.join(unknown) or '(none)'}: give one or more of "
                f"{', '.join(PAIRS)}, or --clamp")
    result = rows(args.pairs, args.rim_depth, args.cache)
    if args.json:
        print(json.dumps(result, indent=1))
        return 0
    for r in result:
        print(f"{r['pair']:8s} {r['parameters']:14s} mean {r['mean_rms']:7.2%}  h1-h8 "
              f"{r['harmonics_rms']:6.2%}  ripple / FE "
              + " / ".join(f"{x:.2f}" for x in r["ripple_ratio"])
              + (f"  fitted {r['fitted']}" if "fitted" in r else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
