"""FE tooth compliance: budget benchmark and the validation figures of docs/fe-compliance.md.

``run(repeats)`` (``gear-twin bench --only fe``): the FE influence of the default pair from
the cache (built first if missing: ``fe_build_s``, the whole build of both gears, with
its peak RSS), then medians over ``repeats`` of a one-load LTCA of a new candidate with the
slice and with the cached FE compliance, and their ratio measured in the same run
(budget: ≤ 2).

``convergence(refines)``: the FE build at element sizes divided by each refine factor —
degrees of freedom, build time, flank-diagonal mean and the TVMS mean at 250 N·m.
The TVMS tables (mean and |h1|..|h8| at 100 / 250 / 400 N·m) are
:func:`gear_twin.core.slice_calibration.tvms_table`. ``spur_check(...)``: a spur version of the pair (β = 0)
against ISO 6336-1 c'_th (single stiffness per unit face width, N/(mm·µm)).
"""
from __future__ import annotations

import dataclasses
import resource
import statistics
import time

import numpy as np

from gear_twin.config import config_with, load_config
from gear_twin.core import GearGeometry, GearPair, tvms_harmonics
from gear_twin.core.contact.fe import clear_memory, fe_compliance, gear_influence
from gear_twin.core.flank import Modification
from gear_twin.runtime.progress import progress
from gear_twin.units import MM, UM



def fe_config(cfg, **changes):
    """``cfg`` with ``ltca.compliance: fe`` (and fe_mesh changes, in modules)."""
    return dataclasses.replace(cfg, fe=dataclasses.replace(cfg.fe, compliance="fe", **changes))


def _peak_rss_mb() -> float:
    # ru_maxrss is in KiB on Linux
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run(repeats: int = 5) -> dict:
    """Build (or load) the default FE influence, then LTCA medians slice vs FE."""
    repeats = max(3, int(repeats))
    cfg = load_config()
    fcfg = fe_config(cfg)
    geo = GearGeometry.from_config(cfg)
    t = time.perf_counter()
    infl = [gear_influence(geo, k, fcfg.fe, progress=progress) for k in (0, 1)]
    build = time.perf_counter() - t
    slice_pair, fe_pair = GearPair(cfg, geo), GearPair(fcfg, geo)
    slice_pair.compliance, fe_pair.compliance          # built before timing
    rng = np.random.default_rng(11)
    times = {"slice": [], "fe": []}
    for _ in range(repeats):
        mod = Modification(float(rng.uniform(7e-3, 1.1e-2)), float(rng.uniform(1.5e-3, 5e-3)))
        for name, pair in (("slice", slice_pair), ("fe", fe_pair)):
            gaps = pair.gaps(mod)                      # same TCA for both: time the solve
            del gaps
            t = time.perf_counter()
            pair.ltca(mod, [cfg.ltca.fit_loads[1]])
            times[name].append(time.perf_counter() - t)
    ms, mf = statistics.median(times["slice"]), statistics.median(times["fe"])
    return {"fe_sources": [i.source for i in infl],
            "fe_build_s": build if all(i.source == "built" for i in infl) else None,
            "fe_build_s_per_gear": [i.info["build_s"] for i in infl],
            "fe_dofs": [i.info["n_dofs"] for i in infl],
            "peak_rss_MB": _peak_rss_mb(),
            "ltca_slice_s": ms, "ltca_fe_s": mf, "ratio_fe_over_slice": mf / ms}


def convergence(refines=(0.7, 1.0, 1.4), torque_Nm: float = 250.0, folder=None) -> list:
    """One row per refine factor: dofs, build time, diag mean and TVMS mean (module doc)."""
    cfg = fe_config(load_config())
    geo = GearGeometry.from_config(cfg)
    rows = []
    for f in refines:
        clear_memory()
        t = time.perf_counter()
        comp = fe_compliance(geo, cfg.ltca.positions_per_mesh_cycle,
                             cfg.ltca.points_per_contact_line, cfg.fe, refine=f,
                             folder=folder, progress=progress)
        build = time.perf_counter() - t
        pair = GearPair(cfg, geo, comp)
        tv = pair.tvms(cfg.scheme("unmodified"))
        rows.append({"refine": f, "dofs": [comp.components[f"gear{k}_fe"]["n_dofs"]
                                           for k in (0, 1)],
                     "build_s": build, "peak_rss_MB": _peak_rss_mb(),
                     "diag_mean_m_per_N": [comp.components[f"gear{k}_fe"]
                                           ["diag_mean_m_per_N"] for k in (0, 1)],
                     **tvms_harmonics(tv, torque_Nm)})
    return rows


def spur_check(torque_Nm: float = 250.0, fe_changes: dict | None = None) -> dict:
    """The pair with β = 0 (face width, teeth, shifts kept): ISO 6336-1 c'_th against
    the slice and FE single-pair stiffness per unit face width (N/(mm·µm)), the latter as
    the stiffness at the mesh position of the pitch point in single contact."""
    cfg = config_with(load_config(), {"gear_pair": {"helix_angle_deg": 0.0}})
    geo = GearGeometry.from_config(cfg)
    iso = geo.iso6336().single_stiffness_theoretical
    out = {"iso_c_th_N_per_mm_um": iso}
    for name, c in (("slice", cfg), ("fe", fe_config(cfg, **(fe_changes or {})))):
        pair = GearPair(c, geo)
        comp = pair.compliance
        res = pair.ltca(Modification(0.0, 0.0), [torque_Nm])[0]
        pairs_in = np.array([np.unique(comp.pair[p][comp.mask[p]]).size
                             for p in range(comp.n_positions)])
        k = np.asarray(pair.tvms(Modification(0.0, 0.0)).stiffness(torque_Nm))
        single = k[pairs_in == 1]
        b = geo.common_face_width
        out[name] = {"single_pair_N_per_mm_um": float(np.mean(single)) / b * MM * UM
                     if single.size else None,
                     "mesh_mean_N_per_mm_um": float(np.mean(k)) / b * MM * UM,
                     "ltca_ok": bool(res is not None)}
    return out


def tooth_ratios(cfg=None) -> dict:
    """Tooth part alone, FE / slice (Hertz excluded): the mean cell diagonal per gear, and
    the line compliance wᵀ C w of each tooth pair under a uniform line load (w = cell
    lengths / their sum), mean and range over all mesh positions."""
    cfg = cfg or load_config()
    geo = GearGeometry.from_config(cfg)
    cf = GearPair(fe_config(cfg), geo).compliance
    cs = GearPair(cfg, geo).compliance
    out = {f"gear{k}_diag_mean": float(cf.components[f"gear{k}_diag"][cf.mask].mean() /
                                       cs.components[f"gear{k}_diag"][cs.mask].mean())
           for k in (0, 1)}
    ratios = []
    for p in range(cf.n_positions):
        m = cf.mask[p]
        for j in np.unique(cf.pair[p][m]):
            sel = m & (cf.pair[p] == j)
            w = cf.length[p][sel] / cf.length[p][sel].sum()
            ratios.append((w @ cf.C[p][np.ix_(sel, sel)] @ w) /
                          (w @ cs.C[p][np.ix_(sel, sel)] @ w))
    out["pair_line_mean"] = float(np.mean(ratios))
    out["pair_line_range"] = [float(np.min(ratios)), float(np.max(ratios))]
    return out


def clamp_row(depth_modules: float, torque_Nm: float = 250.0) -> dict:
    """One row of the clamp-depth study (docs/fe-compliance.md): the FE with the rim cut
    ``depth_modules`` normal modules below the root circle — the spur pair's single-pair
    and mesh-mean stiffness (:func:`spur_check`, N/(mm·µm)) and the helical default pair's
    TVMS mean and |h1..h8| (N/m) at ``torque_Nm``, with the pinion / gear dofs."""
    clear_memory()
    spur = spur_check(torque_Nm, {"rim_depth": float(depth_modules)})
    cfg = fe_config(load_config(), rim_depth=float(depth_modules))
    geo = GearGeometry.from_config(cfg)
    pair = GearPair(cfg, geo)
    tv = pair.tvms(cfg.scheme("unmodified"))
    comp = pair.compliance
    return {"rim_depth_modules": float(depth_modules), "spur_fe": spur["fe"],
            "spur_slice": spur["slice"], "iso_c_th_N_per_mm_um": spur["iso_c_th_N_per_mm_um"],
            "helical_dofs": [comp.components[f"gear{k}_fe"]["n_dofs"] for k in (0, 1)],
            "helical": tvms_harmonics(tv, torque_Nm)}
