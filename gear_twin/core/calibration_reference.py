"""The slice calibration's FE reference, recorded, and the cheap check of the embedded constants.

The four free parameters of the slice compliance (config ``slice_compliance``) are the
least-squares fit of :func:`gear_twin.core.slice_calibration.calibrate` to the FE TVMS of
the default pair. Re-running that fit needs the FE (about a minute to build); the fit
itself only needs the FE's *output*: the mean and |h1..h8| of the unmodified pair's TVMS at
the calibration loads (27 numbers). :func:`fe_reference` computes that output (building the
FE), :func:`write_record` / :func:`read_record` keep it in a small JSON file
(``scripts/record_fe_reference.py`` regenerates it), and :func:`gauss_newton_step` checks a
parameter set against it without the FE: the residual of the fit at the parameters, the
Jacobian by forward differences (as the fit's ``least_squares``), and one Gauss-Newton step
with the parameters that sit at a bound and are pushed outward held there (the fit's
bounds are active constraints there). If the parameters are the fit, the step is zero up to
their rounding: it must stay below their standard errors.

>>> sorted(CHECKED)
['beam_compliance_factor', 'coupling_length_factor', 'rim_coupling', 'solid_blank_hf']
"""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from gear_twin.core.contact.compliance import options_of
from gear_twin.core.geometry import GearGeometry
from gear_twin.core.pair import GearPair
from gear_twin.core.slice_calibration import (
    CALIBRATED,
    CALIBRATION_BOUNDS,
    LOADS,
    calibration_residuals,
    slice_pair,
    tvms_table,
)
from gear_twin.errors import GearTwinError

#: the parameters checked (those of the fit)
CHECKED = CALIBRATED
#: relative forward-difference step of the Jacobian (the fit's ``diff_step``)
DIFF_STEP = 1e-3
SCHEME = "unmodified"


def fe_settings(cfg) -> dict:
    """The FE settings that identify the reference (the config's ``fe_mesh`` section,
    minus the compliance switch) and the LTCA discretisation."""
    fe = {k: v for k, v in dataclasses.asdict(cfg.fe).items() if k != "compliance"}
    return {"fe_mesh": fe, "positions_per_mesh_cycle": cfg.ltca.positions_per_mesh_cycle,
            "points_per_contact_line": cfg.ltca.points_per_contact_line}


def fe_reference(cfg) -> dict:
    """The FE TVMS table the fit is made against ({load: {mean, |h1..h8|}}, N/m), with
    the settings that produced it. Builds the FE compliance of ``cfg`` (or loads it from
    the FE cache)."""
    fe_cfg = dataclasses.replace(cfg, fe=dataclasses.replace(cfg.fe, compliance="fe"))
    geo = GearGeometry.from_config(fe_cfg)
    table = tvms_table(GearPair(fe_cfg, geo), (SCHEME,))[SCHEME]
    return {"settings": fe_settings(cfg), "loads_Nm": list(LOADS), "scheme": SCHEME,
            "tvms": table}


def write_record(path: str | Path, record: dict) -> None:
    """Write ``record`` (from :func:`fe_reference`) as JSON."""
    Path(path).write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")


def read_record(path: str | Path, cfg) -> dict:
    """The recorded FE TVMS table; GearTwinError if it was made with other settings."""
    rec = json.loads(Path(path).read_text())
    if rec.get("settings") != fe_settings(cfg) or rec.get("loads_Nm") != list(LOADS):
        raise GearTwinError(f"{path}: recorded for other FE settings or loads than the "
                            f"config's; regenerate it (scripts/record_fe_reference.py)")
    return rec["tvms"]


def gauss_newton_step(cfg, reference: dict, options=None) -> dict:
    """One Gauss-Newton step of the calibration residual against ``reference`` (the FE
    TVMS table) from ``options`` (default: the config's ``slice_compliance``).

    Returns the parameters ``x``, the ``step`` (0 for a parameter held at its bound),
    ``held`` (names held at a bound), the ``std_error`` (rms residual ·
    sqrt(diag (JᵀJ)⁻¹), as the fit reports it), ``rms_log`` at x and ``rms_log_step``
    after the step."""
    geo = GearGeometry.from_config(cfg)
    start = options or options_of(cfg.slice_compliance)
    x0 = np.array([getattr(start, k) for k in CHECKED], dtype=float)
    lo, hi = (np.asarray(b, dtype=float) for b in CALIBRATION_BOUNDS)

    def resid(x):
        opts = dataclasses.replace(start, **dict(zip(CHECKED, map(float, x))))
        tab = tvms_table(slice_pair(cfg, geo, opts), (SCHEME,))[SCHEME]
        return calibration_residuals(reference, tab)

    r0 = resid(x0)
    J = np.empty((r0.size, x0.size))
    for j in range(x0.size):
        h = DIFF_STEP * max(1.0, abs(x0[j]))
        if x0[j] + h > hi[j]:
            h = -h
        x = x0.copy()
        x[j] += h
        J[:, j] = (resid(x) - r0) / h
    free = np.ones(x0.size, dtype=bool)
    step = np.zeros(x0.size)
    for _ in range(x0.size):
        step[:] = 0.0
        step[free] = -np.linalg.lstsq(J[:, free], r0, rcond=None)[0]
        out = free & (((x0 <= lo + 1e-9) & (step < 0)) | ((x0 >= hi - 1e-9) & (step > 0)))
        if not out.any():
            break
        free &= ~out
    dof = max(1, J.shape[0] - J.shape[1])
    cov = np.linalg.pinv(J.T @ J) * float(r0 @ r0) / dof
    x1 = np.clip(x0 + step, lo, hi)
    return {"x": dict(zip(CHECKED, map(float, x0))),
            "step": dict(zip(CHECKED, map(float, step))),
            "held": [k for k, f in zip(CHECKED, free) if not f],
            "std_error": dict(zip(CHECKED, map(float, np.sqrt(np.diag(cov))))),
            "rms_log": float(math.sqrt(np.mean(r0 ** 2))),
            "rms_log_step": float(math.sqrt(np.mean(resid(x1) ** 2)))}
