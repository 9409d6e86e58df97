"""Physical amounts of a modification, measured on the generated pinion flank.

:func:`to_physical` measures tip relief, root relief and crown (m, normal deviation from
the involute helicoid, :func:`gear_twin.core.flank.deviation.deviation_map`) of a
:class:`~gear_twin.core.flank.modification.Modification` (a, b); :func:`from_physical` is
its inverse for (tip relief, crown). Where each amount is measured is stated in
:mod:`gear_twin.core.flank.modification`.

Tip relief depends on a only; crown on b (and, below 0.01 um, on a); so
:func:`from_physical` solves a from the tip relief, then b from the crown, and is the exact
inverse of :func:`to_physical` (to 1e-14 m on the amounts).

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.geometry import GearGeometry
>>> cfg = load_config(); geo = GearGeometry.from_config(cfg)
>>> phys = to_physical(Modification(7.45e-3, 2.54e-3), geo, cfg.modification)
>>> [round(v, 1) for v in phys.as_um().values()]   # tip, root, crown, lead (um), scheme 4
[46.1, 8.6, 65.6, 0.0]
>>> m = from_physical(phys.tip_relief, phys.crown, geo, cfg.modification)
>>> round(m.a, 6), round(m.b, 6)
(0.00745, 0.00254)
"""
from __future__ import annotations

import dataclasses
import math
from functools import lru_cache

import numpy as np
from scipy.interpolate import RectBivariateSpline

from gear_twin.core.flank.deviation import DeviationModel, a_limit, deviation_model
from gear_twin.core.flank.modification import (
    LENGTH_UNITS,
    MAX_CROWN,
    SOLVE_TOL,
    Modification,
    PhysicalModification,
)
from gear_twin.core.flank.rack import flank_frame
from gear_twin.errors import GearTwinError
from gear_twin.units import to_um


@lru_cache(maxsize=32)
def _points(geo):
    """(s_tip, s_sap, s_ref, half pinion face) in m: where the amounts are measured
    (cached per geometry: ``path_of_contact`` costs ~45 µs a call)."""
    s_sap, s_tip = geo.path_of_contact
    s_ref = geo.base_radius[0] * math.tan(geo.transverse_pressure_angle)
    return s_tip, s_sap, s_ref, geo.face_width[0] / 2


def _unit(mcfg) -> str:
    unit = mcfg.axial_length_unit
    if unit not in LENGTH_UNITS:
        raise GearTwinError(f"modification.axial_length_unit = {unit!r}: must be one of "
                            f"{', '.join(LENGTH_UNITS)}")
    return unit


def _model(geo, mod: Modification, unit: str, cached: bool = True):
    if cached:
        return deviation_model(geo, mod, unit, "drive")
    return DeviationModel.build(geo, mod, unit, "drive")


def crown_ends(mod: Modification, geo, mcfg) -> tuple[float, float]:
    """Crown (m) at the two pinion face ends (face = -b_1/2, +b_1/2), reference circle."""
    model = _model(geo, mod, _unit(mcfg))
    _, _, s_ref, half = _points(geo)
    mid = float(model(s_ref, 0.0))
    return float(model(s_ref, -half)) - mid, float(model(s_ref, half)) - mid


def to_physical(mod: Modification, geo, mcfg) -> PhysicalModification:
    """Physical amounts of ``mod`` measured on the generated pinion flank (m)."""
    model = _model(geo, mod, _unit(mcfg))
    s_tip, s_sap, _, _ = _points(geo)
    lo, hi = crown_ends(mod, geo, mcfg)
    return PhysicalModification(tip_relief=float(model(s_tip, 0.0)), crown=0.5 * (lo + hi),
                                root_relief=float(model(s_sap, 0.0)),
                                lead_slope=float(getattr(mod, "lead_slope", 0.0)))


def _amounts(a: float, b: float, geo, unit: str, cached: bool = False,
             model=None) -> tuple[float, float]:
    """(tip relief, crown) in m of Modification(a, b), from a freshly built model (or the
    cached one: ``cached``; or ``model``)."""
    model = model or _model(geo, Modification(a, b), unit, cached=cached)
    s_tip, _, s_ref, half = _points(geo)
    v = model(np.array([s_tip, s_ref, s_ref, s_ref]), np.array([0.0, -half, half, 0.0]))
    return float(v[0]), float(0.5 * (v[1] + v[2]) - v[3])


#: nodes per coefficient of the table that gives :func:`from_physical` its first guess
TABLE_NODES = 9
#: use that table (False: the chord guesses and fresh models of before, the reference of
#: ``python -m gear_twin.benchmarks.grid_study --speed``)
TABLE_GUESS = True


@lru_cache(maxsize=8)
def _table(geo, unit: str):
    """Bicubic splines of (tip relief, crown) (m) over a TABLE_NODES² grid of (a, b) in
    [0, a_max] × [0, b_max], built once per geometry (one section per a: the crown only
    moves the points, :class:`~gear_twin.core.flank.deviation.DeviationModel`)."""
    amax, bmax = a_limit(geo), _max_b(geo, unit)
    ag, bg = np.linspace(0.0, amax, TABLE_NODES), np.linspace(0.0, bmax, TABLE_NODES)
    tip, crown = np.empty((2, TABLE_NODES, TABLE_NODES))
    for i, a in enumerate(ag):
        base = _model(geo, Modification(float(a), 0.0), unit, cached=False)
        for j, b in enumerate(bg):
            m = dataclasses.replace(base, modification=Modification(float(a), float(b)))
            tip[i, j], crown[i, j] = _amounts(a, b, geo, unit, model=m)
    return RectBivariateSpline(ag, bg, tip), RectBivariateSpline(ag, bg, crown), amax, bmax


def _first_guess(tip_relief: float, crown: float, geo, unit: str):
    """(a, b, dT/da, dC/db) from Newton on the splines of :func:`_table` (no exact model
    evaluated): within ~1e-9 m of the amounts for the GA's box, so the exact secant of
    :func:`from_physical` needs about two evaluations instead of four to six."""
    st, sc, amax, bmax = _table(geo, unit)
    a, b = 0.5 * amax, 0.5 * bmax
    for _ in range(12):
        r = np.array([st(a, b)[0, 0] - tip_relief, sc(a, b)[0, 0] - crown])
        J = np.array([[st(a, b, dx=1)[0, 0], st(a, b, dy=1)[0, 0]],
                      [sc(a, b, dx=1)[0, 0], sc(a, b, dy=1)[0, 0]]])
        try:
            da, db = np.linalg.solve(J, r)
        except np.linalg.LinAlgError:
            break
        a, b = min(max(a - float(da), 0.0), amax), min(max(b - float(db), 0.0), bmax)
        if abs(da) <= 1e-12 * amax and abs(db) <= 1e-12 * bmax:
            break
    return float(a), float(b), float(J[0, 0]), float(J[1, 1])


def max_b(geo, mcfg) -> float:
    """Largest admitted b (1/unit): the smaller of the limit where Eq. 31 stops having a
    real root on the pinion face (times 0.999) and the b that gives MAX_CROWN (2 mm) of
    Delta_y at the face ends."""
    return _max_b(geo, _unit(mcfg))


@lru_cache(maxsize=32)
def _max_b(geo, unit: str) -> float:
    L = LENGTH_UNITS[unit]
    frame = flank_frame(geo, 0, "drive")
    z_end = frame.half_face / L
    by_crown = MAX_CROWN / L / z_end ** 2
    r = geo.tip_radius[0] + 0.3 * geo.normal_module
    tg = r * abs(math.tan(frame.beta_s)) / frame.r_ref
    if tg == 0:
        return by_crown
    cg = 1 / math.sqrt(1 + tg * tg)
    return min(by_crown, 0.999 * cg * cg / (4 * z_end * tg * cg))


@lru_cache(maxsize=32)
def _reach(geo, unit: str) -> tuple[float, float, float, float, float, float, float, float]:
    """(a_max, b_max, tip at a_max, crown at b_max, a_ref, b_ref, tip(a_ref), crown(b_ref))
    of a geometry: the bounds and first secant slopes of :func:`from_physical`."""
    amax, bmax = a_limit(geo), _max_b(geo, unit)
    a_ref, b_ref = 0.25 * amax, 0.25 * bmax
    return (amax, bmax, _amounts(amax, 0.0, geo, unit)[0], _amounts(0.0, bmax, geo, unit)[1],
            a_ref, b_ref, _amounts(a_ref, 0.0, geo, unit)[0],
            _amounts(0.0, b_ref, geo, unit)[1])


def from_physical(tip_relief: float, crown: float, geo, mcfg) -> Modification:
    """(a, b) giving ``tip_relief`` and ``crown`` (m) on the generated flank.

    Inverse of :func:`to_physical` (the root relief then follows from a). The tip relief
    depends on a (and ~1e-6 relatively on b), the crown on b (and ~1e-4 on a): the 2 x 2
    system is solved by per-coefficient secant steps to 1e-14 m from the first guess of
    the per-geometry table (:func:`_first_guess`), typically in 2-3 exact evaluations. Raises GearTwinError naming the amount if it is negative, not
    finite or out of reach (a <= :func:`gear_twin.core.flank.deviation.a_limit`, b <= :func:`max_b`).
    """
    unit = _unit(mcfg)
    for name, v in (("tip relief", tip_relief), ("crown", crown)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or v < 0:
            raise GearTwinError("must be finite and >= 0", key=name, value=v, shown=f"{v!r} m",
                                unit="m")
    amax, bmax, top_tip, top_crown, a_ref, b_ref, t_ref, c_ref = _reach(geo, unit)
    if tip_relief > top_tip:
        raise GearTwinError(f"more than the {to_um(top_tip):.1f} um reachable with a <= "
                            f"{amax:.4g} (1/mm; a larger a undercuts the active profile)",
                            key="tip relief", value=tip_relief,
                            shown=f"{to_um(tip_relief):g} um", unit="m")
    if crown > top_crown:
        raise GearTwinError(f"more than the {to_um(top_crown):.1f} um reachable with b <= "
                            f"{bmax:.4g} (1/{unit})", key="crown", value=crown,
                            shown=f"{to_um(crown):g} um", unit="m")
    # first guesses from the table's splines (chords through the origin if they fail)
    a, b = tip_relief * a_ref / t_ref, crown * b_ref / c_ref
    ka, kb = t_ref / a_ref, c_ref / b_ref          # secant slopes dT/da, dC/db
    ga, gb, gka, gkb = _first_guess(tip_relief, crown, geo, unit) if TABLE_GUESS else \
        (math.nan,) * 4
    if all(math.isfinite(v) for v in (ga, gb, gka, gkb)) and gka > 0 and gkb > 0:
        a, b, ka, kb = ga, gb, gka, gkb
    a, b = (a if tip_relief > 0 else 0.0), (b if crown > 0 else 0.0)
    prev = None
    for _ in range(40):
        # the cached model: the last one (the answer's) is the one the gaps then use
        t, c = _amounts(a, b, geo, unit, cached=TABLE_GUESS)
        ea, eb = t - tip_relief, c - crown
        if abs(ea) <= SOLVE_TOL and abs(eb) <= SOLVE_TOL:
            break
        if prev is not None:
            (pa, pb, pt, pc) = prev
            if a != pa and t != pt:
                ka = (t - pt) / (a - pa)
            if b != pb and c != pc:
                kb = (c - pc) / (b - pb)
        prev = (a, b, t, c)
        a = min(max(a - ea / ka, 0.0), amax) if tip_relief > 0 else 0.0
        b = min(max(b - eb / kb, 0.0), bmax) if crown > 0 else 0.0
    else:
        raise GearTwinError("no (a, b) found", key="tip relief", value=tip_relief, unit="m",
                            shown=f"{to_um(tip_relief):g} um, crown = {to_um(crown):g} um")
    return Modification(a, b)
