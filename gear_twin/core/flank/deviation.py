"""Normal deviation map of the generated pinion flank from the involute helicoid (fast, exact).

:class:`DeviationModel` gives the normal deviation D(s, z) of the generated pinion flank
from the involute helicoid (m, >= 0 = material removed), at the flank point of roll s
(transverse, from the base-circle tangent point; radius sqrt(r_b^2 + s^2)) and face z.
It is computed from the generated surface without approximation:

1. The rack-generated (Eqs. 24-26) flank is a screw surface with the lead of the involute
   helicoid (the rack is a cylinder along its tooth direction), so its transverse section
   z_d = 0 (d_1 = y_b tan beta_s, explicit) defines it: polar angle theta_gen(r). Its angular
   offset from the involute, eps(r) = theta_gen(r) - theta_inv(r), is the same at every z
   (tested against the full (u, d_1) generation).
2. The crown (Eq. 32-33, :func:`gear_twin.core.flank.surfaces.crown_offset`) rotates each
   point by Delta_y(z, r) / r: the modified flank is theta_inv(r, z) + delta(r, z),
   delta = eps(r) + Delta_y(z, r) / r.
3. An involute helicoid rotated by delta is its exact parallel surface at normal distance
   r_b cos(beta_b) delta (its normals lie in the plane of action). So a point Q = P + t n on
   the normal at P lies on the modified flank iff t = r_b cos(beta_b) delta(Q), where Q has
   roll s - t cos(beta_b) and axial position z_d - h sin(beta_b) t: a scalar fixed-point
   equation, solved by iteration to < 1e-15 m.

Building a model for a new (a, b) costs two explicit sections (723 + 241 points) and a
cubic spline, ~0.9 ms; the gaps of the 1514 cells of the default 48 x 24 grid ~0.7 ms
(medians on the 2-core dev machine, docs/surfaces-tca.md).
:func:`gear_twin.core.flank.surfaces.deviation_full` is the slow reference (Newton on the
full (u, d_1) generation, ~5 ms per 100 points).

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.geometry import GearGeometry
>>> from gear_twin.core.flank.modification import Modification
>>> from gear_twin.units import to_um
>>> cfg = load_config(); geo = GearGeometry.from_config(cfg)
>>> s_tip = geo.path_of_contact[1]
>>> d = deviation_map(geo, Modification(1.048e-2, 0.0), cfg.modification, s_tip, 0.0)
>>> round(float(to_um(d)), 1)   # um of tip relief of Table 3 scheme 1
65.8
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.interpolate import CubicSpline

from gear_twin.core.flank.modification import (
    LENGTH_UNITS,
    Modification,
    check_modification,
)
from gear_twin.core.flank.rack import (
    FlankFrame,
    apply_homogeneous,
    flank_frame,
    frame_d1_for_zero,
    m_de,
    m_ec,
    meshing_angle,
    rack_surface,
)
from gear_twin.core.flank.surfaces import crown_offset, face_to_zd
from gear_twin.core.geometry import GearGeometry, involute
from gear_twin.errors import GearTwinError
from gear_twin.limits import A_MAX
from gear_twin.units import to_mm


# --------------------------------------------------------------------------- fast model
def _wrap(angle: np.ndarray) -> np.ndarray:
    return np.remainder(angle + math.pi, 2 * math.pi) - math.pi


@dataclass(frozen=True, eq=False)
class DeviationModel:
    """Normal deviation of the generated pinion flank from the involute helicoid.

    Build with :meth:`build`; call ``model(roll, face)`` (m, arrays broadcast) -> D (m,
    >= 0 = material removed). See the module docstring for the method and its exactness.
    """

    geometry: GearGeometry
    modification: Modification
    unit: str
    frame: FlankFrame
    eps: CubicSpline            # eps(r): angular offset of the profile-generated section, rad
    r_range: tuple[float, float]  # radii covered by the generated section, m

    @classmethod
    def build(cls, geo: GearGeometry, mod: Modification, unit: str = "cm",
              flank: str = "drive", n_section: int = 241) -> DeviationModel:
        """Generate the transverse section (Eqs. 24-26, z_d = 0) for ``mod.a``.

        Raises GearTwinError if the parabolic rack undercuts the active profile (the
        envelope folds back above the start of the active profile): see :func:`a_limit`.
        """
        check_modification(mod)
        if unit not in LENGTH_UNITS:
            raise GearTwinError(f"modification.axial_length_unit = {unit!r}: must be one "
                                f"of {', '.join(LENGTH_UNITS)}")
        frame = flank_frame(geo, 0, flank)
        r, eps = transverse_section(geo, mod.a, n_section)
        return cls(geo, mod, unit, frame, CubicSpline(r, eps), (float(r[0]), float(r[-1])))

    def angular_offset(self, r, z_d) -> np.ndarray:
        """delta(r, z_d) = eps(r) + Delta_y(z_d, r) / r (rad, towards the tooth)."""
        out = self.eps(r)
        if self.modification.b:
            out = out + crown_offset(z_d, r, self.frame, self.modification.b, self.unit) / r
        return out

    def __call__(self, roll, face) -> np.ndarray:
        """D(roll, face) (m): roll from T1 (m), face from mid-face (contact-grid sign)."""
        s, face = np.broadcast_arrays(np.asarray(roll, float), np.asarray(face, float))
        f = self.frame
        z0 = face_to_zd(f, face)
        rb, cb = f.r_base, math.cos(f.beta_b)
        sb = f.hand * math.sin(f.beta_b) if f.beta else 0.0
        Rb = rb * cb
        t = Rb * self.angular_offset(np.sqrt(rb * rb + s * s), z0)
        t, s, z0 = t.ravel(), s.ravel(), z0.ravel()
        active = np.arange(t.size)
        for _ in range(80):  # contraction ~ the flank slope (< 0.2): converges in < 25
            sq = s[active] - t[active] * cb
            t_new = Rb * self.angular_offset(np.sqrt(rb * rb + sq * sq),
                                             z0[active] - sb * t[active])
            moving = np.abs(t_new - t[active]) >= 1e-15
            t[active] = t_new
            active = active[moving]   # a converged point is frozen: batch-independent
            if active.size == 0:
                break
        return t.reshape(np.shape(face))


def _section_raw(frame: FlankFrame, a: float, u: np.ndarray):
    """Generated transverse section z_d = 0 (drive-side frame): radius and angular
    offset eps = theta_gen - theta_inv at the rack parameters ``u``."""
    d1 = frame_d1_for_zero(frame, u, a)
    pc, nc = rack_surface(frame, u, d1, a)
    phi = meshing_angle(frame, pc, nc)
    pd = apply_homogeneous(m_de(phi), apply_homogeneous(m_ec(frame.r_ref, phi), pc))
    r = np.hypot(pd[:, 0], pd[:, 1])
    theta = np.arctan2(pd[:, 1], pd[:, 0])
    alpha = np.arccos(np.clip(frame.r_base / r, -1.0, 1.0))
    theta_inv = frame.theta_ref + (np.tan(alpha) - alpha) - involute(frame.alpha_t)
    return r, _wrap(theta - theta_inv)


#: margins of the generated section around the active profile (roll, m): wanted below
#: the form circle (as far as the envelope is regular) and above the tip, required
SECTION_MARGIN = 0.2e-3
LOW_MARGIN = 0.5e-3
REQUIRED_MARGIN = 0.05e-3


def transverse_section(geo: GearGeometry, a: float, n: int = 241,
                       report_limit: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Radii r (m, increasing) and angular offsets eps(r) (rad, towards the tooth) of the
    pinion flank generated by the rack of Eq. 24 (Eqs. 25-26 at z_d = 0).

    Covers the rolls [s_form - 0.5 mm, s_tip + 0.2 mm] where the envelope is regular, at
    least [s_A - 0.05 mm, s_E + 0.05 mm] (beyond, the spline extrapolates). Below a fold
    (undercut by the parabolic rack) the flank is not generated; GearTwinError is raised
    if the fold is inside the required range.
    """
    frame = flank_frame(geo, 0, "drive")
    rb = frame.r_base
    k = math.sin(frame.alpha_t) / math.cos(frame.alpha_n)
    s_a, s_e = geo.path_of_contact
    s_lo = max(min(geo.form_roll(0), s_a) - LOW_MARGIN, 0.02 * rb)
    s_hi = s_e + SECTION_MARGIN
    u = np.linspace((s_lo - frame.roll_ref) * k * 1.6 - 0.3e-3,
                    (s_hi - frame.roll_ref) * k * 1.6 + 0.3e-3, 3 * n)
    r, eps = _section_raw(frame, a, u)
    # regular branch: r increasing in u; start after the last fold below the vertex
    dr = np.diff(r)
    bad = np.nonzero(dr <= 0)[0]
    start = int(bad[u[bad] < 0].max()) + 1 if np.any(u[bad] < 0) else 0
    stop = int(bad[u[bad] > 0].min()) + 1 if np.any(u[bad] > 0) else r.size
    need_lo = math.hypot(rb, s_a - REQUIRED_MARGIN)
    need_hi = math.hypot(rb, s_e + REQUIRED_MARGIN)
    if r[start] > need_lo or r[stop - 1] < need_hi:
        where = r[start] if r[start] > need_lo else r[stop - 1]
        limit = f"; a must be below {a_limit(geo):.4g} for this pinion" \
            if report_limit else ""
        raise GearTwinError(f"the parabolic rack undercuts the active profile (generated "
                            f"flank singular at radius {to_mm(where):.3f} mm){limit}",
                            key="a", value=a, shown=f"{a:g} (1/mm)", unit="1/mm")
    # resample the regular branch between the wanted radii with n nodes
    want_lo = max(r[start], math.hypot(rb, s_lo))
    want_hi = min(r[stop - 1], math.hypot(rb, s_hi))
    ub = u[start:stop]
    rr = r[start:stop]
    u_lo = float(np.interp(want_lo, rr, ub))
    u_hi = float(np.interp(want_hi, rr, ub))
    return _section_raw(frame, a, np.linspace(u_lo, u_hi, n))


@lru_cache(maxsize=16)
def a_limit(geo: GearGeometry) -> float:
    """Largest profile coefficient a (1/mm, to 1e-4 relative) for which the parabolic rack
    generates the whole active profile without a fold (undercut), capped at A_MAX."""

    def ok(a):
        try:
            transverse_section(geo, a, 61, report_limit=False)
            return True
        except GearTwinError:
            return False

    if ok(A_MAX):
        return A_MAX
    lo, hi = 0.0, A_MAX
    while hi - lo > 1e-4 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def deviation_model(geo: GearGeometry, mod: Modification, unit: str = "cm",
                    flank: str = "drive") -> DeviationModel:
    """Cached :meth:`DeviationModel.build` (one per geometry, (a, b), unit, flank; the
    lead slope correction is not a deviation of the generated flank, it is added to the
    gaps: :mod:`gear_twin.core.contact.misalignment`)."""
    return _deviation_model(geo, Modification(mod.a, mod.b), unit, flank)


@lru_cache(maxsize=256)
def _deviation_model(geo: GearGeometry, mod: Modification, unit: str,
                     flank: str) -> DeviationModel:
    return DeviationModel.build(geo, mod, unit, flank)


def deviation_map(geo: GearGeometry, mod: Modification, mcfg, roll, face,
                  flank: str = "drive") -> np.ndarray:
    """Normal deviation (m, >= 0 = material removed) of the generated pinion flank from
    the involute helicoid at roll ``roll`` (m from T1) and face ``face`` (m from mid-face).

    ``mcfg`` is ``cfg.modification`` (its ``axial_length_unit`` fixes the unit of b).
    Vectorised over broadcastable arrays. Example (scheme 4 at the tip, mid-face)::

        deviation_map(geo, Modification(7.45e-3, 2.54e-3), cfg.modification,
                      geo.path_of_contact[1], 0.0)   # 4.61e-5 m
    """
    return deviation_model(geo, mod, mcfg.axial_length_unit, flank)(roll, face)
