"""The parabolic rack cutter and its meshing with the pinion (paper Eqs. 24-26).

The normal profile of the rack cutter in its own frame S_a is the parabola of Eq. 24,

    r_a(u) = [u, a u^2, 0, 1]^T          (u, a u^2 in mm; a in 1/mm),

with its vertex O_a on the *generating pitch line* of the rack: the rack line that rolls
without slip on the pinion reference circle r_1 (for a profile-shifted pinion it lies
x m_n from the rack datum line). ``u`` is the distance from O_a along the straight
(unmodified) rack profile; u > 0 points to the rack root, i.e. generates the pinion
*above* the reference circle (tip side), u < 0 the pinion root side. ``a u^2`` is added
along the profile normal, towards the rack tooth space of the pinion, so a > 0 thickens
the rack tooth and removes material from the pinion at tip and root.

The rack surface is the profile extruded along the rack tooth direction (parameter d_1),
carried to the pinion by

    r_d(u, d_1, phi_2) = M_de M_ec M_cb M_ba r_a(u)                          (Eq. 25)

with M_ba (profile in the normal section, -d_0 from the tooth centre line; d_0 = half the
rack tooth thickness on the generating pitch line), M_cb (helix angle, shift d_1 along the
tooth), M_ec (rack translation d_2 = r_1 phi_2) and M_de (pinion rotation phi_2). The
meshing equation (Eq. 26)

    f = n_c . v_c^(c,d) = 0

is *linear* in phi_2 for a rack (the rack normal does not turn), so it is solved exactly:
phi_2 = (n_y x_c - n_x y_c) / (n_x r_1) (:func:`meshing_angle`; :func:`meshing_residual`
evaluates f for the tests).

Sign decisions (documented, tested):

* As printed, M_ec (``-d_2``) and M_de (``+phi_2``) make the rack and the pinion pitch
  circle move in opposite directions at the pitch point (no rolling). We use
  ``y_e = y_c + d_2`` with M_de as printed; with this the a = b = 0 surface is the involute
  helicoid to round-off (test).
* With beta > 0 in M_cb the generated pinion is left-handed in the right-handed S_d; a
  right-hand flank uses beta_s = -beta (the *signed* beta of M_cb, ``beta_s``).
* The coast flank is the drive flank of the opposite hand mirrored in y_d (:func:`mirror_coast`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from gear_twin.core.flank.modification import PROFILE_UNIT
from gear_twin.core.geometry import GearGeometry
from gear_twin.errors import GearTwinError

FLANKS = ("drive", "coast")
MEMBERS = {"pinion": 0, "gear": 1}


# --------------------------------------------------------------------------- frame data
@dataclass(frozen=True)
class FlankFrame:
    """Constants of one flank generation (SI). ``hand`` is the effective hand of the
    *drive-side* generation (coast = mirror of the drive flank of the opposite hand)."""

    member: int            # 0 pinion, 1 gear
    flank: str             # "drive" | "coast"
    hand: int              # +1 right, -1 left (effective, see above)
    r_ref: float           # reference (generating pitch) radius r_1, m
    r_base: float          # base radius, m
    beta: float            # reference helix angle (unsigned), rad
    beta_s: float          # signed helix angle of M_cb: -hand * beta
    alpha_n: float         # normal pressure angle, rad
    alpha_t: float         # transverse pressure angle, rad
    beta_b: float          # base helix angle, rad
    d0: float              # half rack tooth thickness on the generating pitch line, m
    theta_ref: float       # polar angle (S_d, drive frame) where the flank crosses r_ref at z=0
    half_face: float       # half face width of this member, m

    @property
    def kappa(self) -> float:
        """Screw parameter d(theta)/dz = -tan(beta_s) / r_ref (rad/m)."""
        return -math.tan(self.beta_s) / self.r_ref

    @property
    def mirror(self) -> bool:
        return self.flank == "coast"

    @property
    def roll_ref(self) -> float:
        """Roll of the reference circle, r_b tan(alpha_t) (m): the image of O_a."""
        return self.r_base * math.tan(self.alpha_t)


def member_index(member) -> int:
    if isinstance(member, str):
        if member not in MEMBERS:
            raise GearTwinError(f"member = {member!r}: must be 'pinion' or 'gear'")
        return MEMBERS[member]
    if member not in (0, 1):
        raise GearTwinError(f"member = {member!r}: must be 0 (pinion) or 1 (gear)")
    return int(member)


def check_flank(flank: str) -> str:
    if flank not in FLANKS:
        raise GearTwinError(f"flank = {flank!r}: must be 'drive' or 'coast'")
    return flank


@lru_cache(maxsize=64)
def flank_frame(geo: GearGeometry, member=0, flank: str = "drive") -> FlankFrame:
    """The generation constants of ``member`` (0/'pinion', 1/'gear') and ``flank``."""
    g = member_index(member)
    check_flank(flank)
    hand = 1 if geo.pair.hand[g] == "right" else -1
    if flank == "coast":
        hand = -hand
    mn, an, beta = geo.normal_module, geo.normal_pressure_angle, geo.helix_angle
    x = geo.pair.profile_shift[g]
    d0 = 0.5 * mn * (math.pi / 2 - 2 * x * math.tan(an))
    r1 = geo.pitch_radius[g]
    beta_s = -hand * beta
    # u = 0 touches at the pitch point when y_c + r1 phi = 0, y_c = -d0 / cos(beta)
    theta_ref = math.pi + d0 / (r1 * math.cos(beta))
    return FlankFrame(g, flank, hand, r1, geo.base_radius[g], beta, beta_s, an,
                      geo.transverse_pressure_angle, geo.base_helix_angle, d0, theta_ref,
                      geo.face_width[g] / 2)


def mirror_coast(points: np.ndarray, frame: FlankFrame) -> np.ndarray:
    """Coast flank = drive flank of the opposite hand mirrored in y_d (y -> -y)."""
    if not frame.mirror:
        return points
    out = np.array(points, dtype=float, copy=True)
    out[..., 1] *= -1.0
    return out


# --------------------------------------------------------------------------- Eq. 24-26
def rack_profile(u, a: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 24: normal profile of the parabolic rack in S_a, and its unit normal.

    u : m (array), a : 1/mm (the paper's coefficient). Returns (points, normals) of shape
    (..., 3): r_a = [u, A u^2, 0] with A = a / (1 mm) in 1/m, n_a ~ [-2 A u, 1, 0].
    """
    u = np.asarray(u, dtype=float)
    A = a / PROFILE_UNIT
    pts = np.stack([u, A * u * u, np.zeros_like(u)], axis=-1)
    nrm = np.stack([-2 * A * u, np.ones_like(u), np.zeros_like(u)], axis=-1)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    return pts, nrm


def m_ba(alpha_n: float, d0: float) -> np.ndarray:
    """M_ba (4x4): S_a -> S_b (normal section of the rack, tooth centre line at y_b = 0)."""
    c, s = math.cos(alpha_n), math.sin(alpha_n)
    return np.array([[-c, s, 0, 0], [-s, -c, 0, -d0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def m_cb(beta_s: float, d1) -> np.ndarray:
    """M_cb (..., 4, 4): S_b -> S_c (transverse rack frame), shift d_1 along the tooth."""
    d1 = np.asarray(d1, dtype=float)
    c, s = math.cos(beta_s), math.sin(beta_s)
    m = np.zeros(d1.shape + (4, 4))
    m[..., 0, 0] = 1
    m[..., 1, 1], m[..., 1, 2], m[..., 1, 3] = c, s, d1 * s
    m[..., 2, 1], m[..., 2, 2], m[..., 2, 3] = -s, c, d1 * c
    m[..., 3, 3] = 1
    return m


def m_ec(r1: float, phi) -> np.ndarray:
    """M_ec (..., 4, 4): S_c -> S_e, rack at x = -r_1 translated by d_2 = r_1 phi_2.

    Sign-corrected (module docstring): y_e = y_c + d_2 so that the rack and the pinion
    reference circle roll without slip with M_de as printed.
    """
    phi = np.asarray(phi, dtype=float)
    m = np.broadcast_to(np.eye(4), phi.shape + (4, 4)).copy()
    m[..., 0, 3] = -r1
    m[..., 1, 3] = r1 * phi
    return m


def m_de(phi) -> np.ndarray:
    """M_de (..., 4, 4): S_e -> S_d (pinion), rotation by phi_2 about z, as printed."""
    phi = np.asarray(phi, dtype=float)
    c, s = np.cos(phi), np.sin(phi)
    m = np.broadcast_to(np.eye(4), phi.shape + (4, 4)).copy()
    m[..., 0, 0], m[..., 0, 1], m[..., 1, 0], m[..., 1, 1] = c, -s, s, c
    return m


def apply_homogeneous(m: np.ndarray, p: np.ndarray, w: float = 1.0) -> np.ndarray:
    """Apply homogeneous (..., 4, 4) to (..., 3) points (w=1) or vectors (w=0)."""
    return np.einsum("...ij,...j->...i", m[..., :3, :3], p) + w * m[..., :3, 3]


def rack_surface(frame: FlankFrame, u, d1, a: float) -> tuple[np.ndarray, np.ndarray]:
    """Rack surface in S_c: M_cb M_ba r_a(u) and its unit normal, shape (..., 3)."""
    u, d1 = np.broadcast_arrays(np.asarray(u, float), np.asarray(d1, float))
    pa, na = rack_profile(u, a)
    mba = m_ba(frame.alpha_n, frame.d0)
    mcb = m_cb(frame.beta_s, d1)
    pc = apply_homogeneous(mcb, apply_homogeneous(mba, pa))
    nc = apply_homogeneous(mcb, apply_homogeneous(mba, na, 0.0), 0.0)
    return pc, nc


def meshing_angle(frame: FlankFrame, pc: np.ndarray, nc: np.ndarray) -> np.ndarray:
    """Eq. 26 solved for phi_2 (rad), exactly.

    In S_e the rack point is r_c + (-r_1, r_1 phi, 0) with velocity (0, r_1, 0) per unit
    phi; the pinion turns by -phi, its point velocity is (y_e, -x_e, 0). The relative
    velocity is v = (-y_e, r_1 + x_e, 0) and n . v = n_y x_c - n_x (y_c + r_1 phi) = 0.
    """
    return (nc[..., 1] * pc[..., 0] - nc[..., 0] * pc[..., 1]) / (nc[..., 0] * frame.r_ref)


def meshing_residual(frame: FlankFrame, pc, nc, phi) -> np.ndarray:
    """f(u, d_1, phi_2) = n_c . v_c^(c,d) of Eq. 26 (m per unit phi), for checks."""
    pe = pc + np.stack([-frame.r_ref + 0 * phi, frame.r_ref * phi, 0 * phi], axis=-1)
    v = np.stack([-pe[..., 1], frame.r_ref + pe[..., 0], np.zeros_like(pe[..., 0])], axis=-1)
    return np.sum(nc * v, axis=-1)


def frame_d1_for_zero(frame: FlankFrame, u, a: float) -> np.ndarray:
    """d_1 that puts the generated point of rack parameter u at z_d = 0 (m).

    z_d = z_c = -sin(beta_s) y_b + cos(beta_s) d_1 (M_cb; M_ec, M_de keep z), so
    d_1 = y_b tan(beta_s) with y_b from M_ba r_a(u)."""
    pa, _ = rack_profile(u, a)
    yb = apply_homogeneous(m_ba(frame.alpha_n, frame.d0), pa)[..., 1]
    return yb * math.tan(frame.beta_s)
