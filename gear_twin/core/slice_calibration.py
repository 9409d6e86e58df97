"""Calibration of the slice tooth compliance's free parameters to a reference compliance
(the FE model of :mod:`gear_twin.core.contact.fe`; docs/fe-compliance.md, "Calibration of
the slice model").

The four parameters of :class:`~gear_twin.core.contact.compliance.ComplianceOptions` that
no publication gives for a pair — Sainsot's solid-blank h_f, the face-coupling length λ/h,
the rim coupling κ (Eq. 5 of the compliance module) and the beam compliance factor — are
fitted by least squares (scipy ``least_squares``, trust-region reflective within
``CALIBRATION_BOUNDS``) to the reference TVMS of the unmodified pair: per load of
``LOADS`` (N·m) the residuals

    r = [ w (k̄ / k̄_ref − 1),  (|h_1| − |h_1,ref|) / R_ref, …, (|h_8| − |h_8,ref|) / R_ref ]

(k̄ the mean and h_k the mesh harmonics of the secant stiffness, N/m; w = ``MEAN_WEIGHT``;
R_ref = (Σ_k |h_k,ref|²)^½ the reference's ripple amplitude). Each harmonic's error counts
by its amplitude against the whole ripple: a harmonic near zero cannot dominate the fit
(the earlier ln(|h_k| / |h_k,ref|) residual weighted a 10 % error of a 0.1 % harmonic like
one of h1 and fitted noise; docs/fe-compliance.md). :func:`transfer_errors` gives the
figures of a check on another pair: rms of the mean's relative error and of the h1–h8
errors over R_ref. The standard errors of the fitted parameters are rms(r) · sqrt(diag
(JᵀJ)⁻¹), J the Jacobian at the optimum: how well the TVMS identifies each.
``gear-twin fe-compliance --calibrate`` runs it for the config's pair.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.optimize import least_squares

from gear_twin.core.contact.compliance import (
    ComplianceOptions,
    build_compliance,
    options_of,
)
from gear_twin.core.pair import GearPair
from gear_twin.errors import GearTwinError
from gear_twin.limits import RIM_COUPLING_LIMIT, SAINSOT_HF_RANGE

#: the loads of the TVMS comparison (N·m) and the harmonics compared
LOADS = (100.0, 250.0, 400.0)
HARMONICS = 8


def tvms_harmonics(tv, T: float) -> dict:
    """Mean and |h1..h8| (N/m) of the TVMS curve ``tv`` at pinion torque ``T`` (N·m)."""
    c = tv.fourier(T, HARMONICS)
    return {"mean_N_per_m": float(c[0].real),
            "h_N_per_m": [float(abs(x)) for x in c[1:]]}


def tvms_table(pair: GearPair, schemes=("unmodified", "scheme4"), loads=LOADS) -> dict:
    """{scheme: {load: {mean, |h1..h8|}}} of ``pair`` (N/m)."""
    out = {}
    for name in schemes:
        tv = pair.tvms(pair.cfg.scheme(name))
        out[name] = {f"{T:g}": tvms_harmonics(tv, T) for T in loads}
    return out


#: the slice model's free parameters, their bounds in the fit, and their values before
#: the calibration (h_f at the lower edge of Sainsot's range; |κ| <= 1/2, Eq. 5)
CALIBRATED = ("solid_blank_hf", "coupling_length_factor", "rim_coupling",
              "beam_compliance_factor")
CALIBRATION_BOUNDS = ((SAINSOT_HF_RANGE[0], 0.2, -RIM_COUPLING_LIMIT, 0.3),
                      (SAINSOT_HF_RANGE[1], 5.0, RIM_COUPLING_LIMIT, 1.5))
UNCALIBRATED = ComplianceOptions(solid_blank_hf=2.0, coupling_length_factor=1.0,
                                 rim_coupling=0.0, beam_compliance_factor=1.0)
#: weight of the mean's relative error against the harmonics' (relative to the ripple)
MEAN_WEIGHT = 3.0


def _checked(ref: dict, other: dict, n_harm: int):
    """Per load: (mean, mean_ref, |h| array, |h_ref| array, R_ref); one-line errors."""
    out = []
    for T, r in ref.items():
        o = other[T]
        pairs = [(o["mean_N_per_m"], r["mean_N_per_m"], "mean")] + \
            [(a, b, f"|h{k + 1}|") for k, (a, b) in
             enumerate(zip(o["h_N_per_m"][:n_harm], r["h_N_per_m"][:n_harm]))]
        for a, b, what in pairs:
            ok = math.isfinite(a) and math.isfinite(b) and a >= 0 and b >= 0
            if not ok or (what == "mean" and not (a > 0 and b > 0)):
                raise GearTwinError(f"TVMS {what} at {T} N m = {a!r} (slice) / {b!r} "
                                    f"(reference) N/m: the calibration needs finite, "
                                    f"non-negative harmonics and a positive mean")
        h = np.array([a for a, _, _ in pairs[1:]])
        h_ref = np.array([b for _, b, _ in pairs[1:]])
        R = float(np.sqrt(np.sum(h_ref ** 2)))
        if not R > 0:
            raise GearTwinError(f"TVMS ripple at {T} N m = 0 N/m (reference |h1..h{n_harm}|"
                                f"): the calibration needs a reference with a ripple")
        out.append((pairs[0][0], pairs[0][1], h, h_ref, R))
    return out


def calibration_residuals(ref: dict, other: dict, n_harm: int = HARMONICS,
                          mean_weight: float = MEAN_WEIGHT) -> np.ndarray:
    """Per load: mean_weight · (mean / mean_ref − 1), then (|h_k| − |h_k,ref|) / R_ref,
    k = 1..n_harm, R_ref the reference's ripple amplitude (Σ |h_k,ref|²)^½ — each
    harmonic weighed by its amplitude, not by its relative error."""
    out = []
    for m, m_ref, h, h_ref, R in _checked(ref, other, n_harm):
        out.append(mean_weight * (m / m_ref - 1.0))
        out += list((h - h_ref) / R)
    return np.asarray(out)


def transfer_errors(ref: dict, other: dict, n_harm: int = HARMONICS) -> dict:
    """How well ``other`` (e.g. the slice TVMS table) matches ``ref`` (the FE's), over
    the loads of both: ``mean_rms`` the rms relative error of the mean, ``harmonics_rms``
    the rms of (|h_k| − |h_k,ref|) / R_ref over the loads and k = 1..n_harm, and
    ``ripple_ratio`` (Σ |h_k|²)^½ / R_ref per load."""
    rows = _checked(ref, other, n_harm)
    mean = np.array([m / m_ref - 1.0 for m, m_ref, *_ in rows])
    harm = np.concatenate([(h - h_ref) / R for _, _, h, h_ref, R in rows])
    return {"mean_rms": float(np.sqrt(np.mean(mean ** 2))),
            "harmonics_rms": float(np.sqrt(np.mean(harm ** 2))),
            "ripple_ratio": [float(np.sqrt(np.sum(h ** 2)) / R) for _, _, h, _, R in rows]}


def slice_pair(cfg, geo, options: ComplianceOptions) -> GearPair:
    """The pair of ``cfg`` with the slice compliance of ``options``."""
    n, m = cfg.ltca.positions_per_mesh_cycle, cfg.ltca.points_per_contact_line
    return GearPair(cfg, geo, build_compliance(geo, n, m, options))


def calibrate(fe_pair: GearPair, scheme: str = "unmodified",
              start: ComplianceOptions | None = None) -> dict:
    """Least squares (scipy ``least_squares``, trust-region reflective within
    ``CALIBRATION_BOUNDS``; start: ``start``, default ``UNCALIBRATED`` in the config's
    slice section) of the slice model's four free parameters — solid-blank
    Sainsot h_f, face-coupling length λ/h, rim coupling κ (Eq. 5) and the beam compliance
    factor — on :func:`calibration_residuals` against the FE TVMS (mean and |h1..h8| at
    100 / 250 / 400 N·m). Returns the fitted options, the residuals before and after, and
    the fitted parameters' standard errors from the Jacobian (rms residual · sqrt(diag
    (JᵀJ)⁻¹): how well the TVMS identifies each parameter)."""
    cfg, geo = fe_pair.cfg, fe_pair.geo
    if start is None:              # the uncalibrated values, in the config's slice section
        start = dataclasses.replace(UNCALIBRATED,
                                    section=options_of(cfg.slice_compliance).section)
    ref = tvms_table(fe_pair, (scheme,))[scheme]

    def opts(x):
        return dataclasses.replace(start, **dict(zip(CALIBRATED, map(float, x))))

    def resid(x):
        tab = tvms_table(slice_pair(cfg, geo, opts(x)), (scheme,))[scheme]
        return calibration_residuals(ref, tab)

    x0 = [getattr(start, k) for k in CALIBRATED]
    sol = least_squares(resid, x0, bounds=CALIBRATION_BOUNDS, diff_step=1e-3)
    J = sol.jac
    dof = max(1, J.shape[0] - J.shape[1])
    s2 = float(sol.fun @ sol.fun) / dof
    cov = np.linalg.pinv(J.T @ J) * s2
    config_x = [getattr(options_of(cfg.slice_compliance), k) for k in CALIBRATED]
    tabs = {name: tvms_table(slice_pair(cfg, geo, opts(x)), (scheme,))[scheme]
            for name, x in (("uncalibrated", x0), ("config", config_x), ("fitted", sol.x))}

    def rms(name):
        return float(np.sqrt(np.mean(calibration_residuals(ref, tabs[name]) ** 2)))
    return {"fitted": dict(zip(CALIBRATED, map(float, sol.x))),
            "std_error": dict(zip(CALIBRATED, map(float, np.sqrt(np.diag(cov))))),
            "at_bound": [k for k, v, lo, hi in zip(CALIBRATED, sol.x, *CALIBRATION_BOUNDS)
                         if min(v - lo, hi - v) < 1e-6],
            "rms_before": rms("uncalibrated"), "rms_after": rms("fitted"),
            "rms_config": rms("config"),
            "errors": {name: transfer_errors(ref, tab) for name, tab in tabs.items()},
            "residuals": sol.fun.tolist(), "evaluations": int(sol.nfev)}
