"""What the models can handle: the core's admissibility check of a config (:func:`check`).

The config reader (:func:`gear_twin.config.loader.load_config`) checks the schema (keys,
types, ranges); whether the pair it describes is physically consistent and computable is
the core's question, asked here once per pair before any model is built: every entry
point that builds a model calls :func:`check` (a :class:`~gear_twin.core.pair.GearPair`
does itself; the commands and nodes call it right after loading, so that ``geometry``
does not accept what ``ltca`` / ``dynamics`` / ``optimize`` then refuse). A config that
describes a valid gear pair a model cannot compute is refused with a one-line
:class:`~gear_twin.errors.ConfigError` naming the key and the reason:

* **Geometry** (:meth:`gear_twin.core.geometry.GearGeometry.validate`): interference,
  undercut, a pointed tooth, a contact ratio below 1.
* **Tooth compliance** (:mod:`gear_twin.core.contact.compliance`): Sainsot's foundation
  compliance u_f = (F cos²α_m / (E b)) [L* (u_f/S_f)² + M* (u_f/S_f) + P* (1 + Q* tan²α_m)]
  is a fitted polynomial in 1/θ_f and h_f (θ_f the root half angle of the tooth, h_f =
  r_f / r_int). For a small θ_f (many teeth: 350 teeth at m_n = 2 mm give θ_f = 0.0084
  rad) its quadratic form is no longer positive semi-definite (L* P* < M*²/4, P* Q* < 0 or
  P* <= 0) and the compliance matrix would not be either: the LTCA has no solution. The
  message gives the threshold θ_min where the form stops being PSD for that h_f, and the
  tooth count it corresponds to (θ_f ∝ 1/z at a fixed module: z_max ≈ z θ_f / θ_min).
* **Generated flank** (:func:`gear_twin.core.flank.deviation.transverse_section`): the
  basic rack must generate the pinion's whole active profile without a fold even
  unmodified (a = 0), or no surface / TCA / LTCA exists (a sweep of the config's ranges
  found pairs that pass the geometry check and fail here).
* **Schemes** (``schemes[i].a``, ``schemes[i].b``), checked where a scheme is used
  (:func:`check_scheme`; at load only a <= A_MAX, as the limits depend on the pair): the
  same limits as the command-line ``--a`` / ``--b`` — a below the undercut limit of the
  parabolic rack on this pinion (:func:`gear_twin.core.flank.deviation.a_limit`), b
  below Eq. 31's real-root limit (:func:`gear_twin.core.flank.physical.max_b`).
"""
from __future__ import annotations

from functools import lru_cache

from gear_twin.core.contact.compliance import (
    ComplianceOptions,
    options_of,
    foundation_hf,
    foundation_is_psd,
)
from gear_twin.core.contact.tooth_beam import sainsot_coefficients
from gear_twin.core.contact.tooth_profile import tooth_profile
from gear_twin.core.flank.deviation import transverse_section
from gear_twin.core.flank.limits import check_coefficients
from gear_twin.core.geometry import GearGeometry
from gear_twin.errors import ConfigError, GearTwinError

_GEAR = ("pinion", "gear")
#: bisection of the θ_f threshold stops at this relative width
THETA_REL_TOL = 1e-3


def theta_min(hf: float, hi: float = 0.5) -> float:
    """Smallest root half angle θ_f (rad) above which Sainsot's form is PSD for ``hf``
    (bisection between a failing θ_f and ``hi``; 0 if it never fails above 1e-4 rad)."""
    lo = 1e-4
    if foundation_is_psd(sainsot_coefficients(lo, hf)):
        return 0.0
    while hi - lo > THETA_REL_TOL * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if foundation_is_psd(sainsot_coefficients(mid, hf)) else (mid, hi)
    return hi


def check_foundation(geo: GearGeometry, opts: ComplianceOptions = ComplianceOptions()
                     ) -> None:
    """ConfigError naming ``gear_pair.teeth`` if the tooth-compliance model cannot be
    built for one of the gears."""
    teeth = list(geo.pair.teeth)
    for k in (0, 1):
        prof = tooth_profile(geo, k)
        hf = foundation_hf(geo, k, opts)
        if not foundation_is_psd(sainsot_coefficients(prof.theta_root, hf)):
            tmin = theta_min(hf)
            z_max = int(teeth[k] * prof.theta_root / tmin) if tmin > 0 else teeth[k]
            raise ConfigError(
                f"gear_pair.teeth = {teeth}: the {_GEAR[k]}'s root half angle theta_f = "
                f"{prof.theta_root:.5f} rad is below {tmin:.5f} rad, where Sainsot's "
                f"foundation formula of the tooth-compliance model (h_f = {hf:.2f}) is no "
                f"longer positive semi-definite: the LTCA cannot be computed; at this "
                f"module and rack that is about {z_max} teeth at most")


def check_generated_flank(geo: GearGeometry) -> None:
    """ConfigError naming ``gear_pair`` if the basic rack cannot generate the pinion's
    whole active profile even unmodified (a = 0): the surfaces / TCA / LTCA need it."""
    try:
        transverse_section(geo, 0.0, report_limit=False)
    except GearTwinError as exc:
        raise ConfigError(f"gear_pair (teeth {list(geo.pair.teeth)}, profile_shift "
                          f"{[round(x, 4) for x in geo.pair.profile_shift]}) with basic_rack: "
                          f"the unmodified pinion flank cannot be generated over its active "
                          f"profile: {exc.reason}") from None


def check_scheme(cfg, geo: GearGeometry, name: str) -> None:
    """ConfigError naming ``schemes[i].a`` / ``.b`` if the scheme ``name`` is beyond the
    modification limits of this geometry. Called where a scheme is used (the limits
    depend on the pair, and the default Table 3 schemes are the paper pair's: a user
    config with other teeth need not redefine them unless it uses them)."""
    for i, s in enumerate(cfg.schemes):
        if s.name != name:
            continue
        try:
            check_coefficients(geo, cfg.modification, s.a, s.b)
        except GearTwinError as exc:
            raise exc.renamed(f"schemes[{i}].{exc.key}", cls=ConfigError,
                              shown=f"{exc.value:g} (scheme {s.name})") from None


def check(cfg) -> GearGeometry:
    """The geometry of ``cfg`` once it is admissible: physical consistency (interference,
    undercut, contact ratio >= 1: :meth:`GearGeometry.from_config`), then what the models
    can compute (:func:`check_foundation`, :func:`check_generated_flank`); ConfigError
    naming the key otherwise.
    Memoised per (pair, material, rack, slice compliance), the parts the checks read."""
    return _checked(cfg.pair, cfg.material, cfg.rack, cfg.slice_compliance)


def checked(cfg):
    """``cfg`` itself after :func:`check` (``cfg = checked(load_config(path))``)."""
    check(cfg)
    return cfg


@lru_cache(maxsize=64)
def _checked(pair, material, rack, slice_compliance) -> GearGeometry:
    geo = GearGeometry(pair, material, rack)
    geo.validate()   # raises ConfigError naming the key on inconsistency
    check_foundation(geo, options_of(slice_compliance))
    check_generated_flank(geo)
    return geo
