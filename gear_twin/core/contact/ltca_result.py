"""The result of one LTCA (:mod:`gear_twin.core.contact.ltca`): loads, loaded TE, pressures,
load shares, edge and tip loads, KKT figures and the load along the face.

:class:`LtcaResult` holds them over one mesh cycle (SI units unless a name says otherwise);
:func:`ltca_result` builds one from a solve's loads, approaches and gaps after loading:
Hertz p0 per cell (:func:`gear_twin.core.contact.hertz.max_pressure`), the share of F_n
per tooth pair, on the face-end cells and on the cells at either end of the path of
contact (the groups of :func:`cell_groups`, cached per compliance), and the KKT residuals.
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field

import numpy as np

from gear_twin.core.contact.compliance import ToothCompliance
from gear_twin.core.contact.hertz import max_pressure
from gear_twin.core.contact.misalignment import FaceLoad, face_load_of
from gear_twin.units import MPA, to_arcsec, to_um

__all__ = ["LOAD_THRESHOLD", "LtcaResult", "cell_groups", "ltca_result"]

#: a cell "carries load" (edge / tip contact flags) above this fraction of F_n
LOAD_THRESHOLD = 1e-4
_GROUPS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclass(frozen=True, eq=False)
class LtcaResult:
    """LTCA at one torque over one mesh cycle. Arrays over positions (n,) or cells
    (n, max_cells, padded, see ``mask``). SI units unless the name says otherwise."""

    torque_Nm: float
    normal_force: float           # N
    phases: np.ndarray            # (n,) fraction of the mesh cycle
    approach: np.ndarray          # (n,) m, normal approach Z (loaded TE, normal direction)
    lte_arcsec: np.ndarray        # (n,) arcsec of the gear, Z / (r_b2 cos β_b)
    lte_um: np.ndarray            # (n,) µm along the transverse line of action
    stiffness: np.ndarray         # (n,) N/m, K = F_n / Z
    loads: np.ndarray             # (n, m) N per cell
    gaps_loaded: np.ndarray       # (n, m) m, gap after loading (>= 0)
    pressure: np.ndarray          # (n, m) Pa, Hertz p0 per cell
    mask: np.ndarray              # (n, m) real cells
    pair: np.ndarray              # (n, m) tooth-pair index of the cells
    pair_ids: np.ndarray          # (P,) tooth-pair indices present in the cycle
    load_share: np.ndarray        # (n, P) fraction of F_n per tooth pair
    edge_load: np.ndarray         # (n,) fraction of F_n on face-end cells
    tip_load: np.ndarray          # (n, 2) fraction of F_n on cells at the path ends:
    #                               [:, 0] pinion tip (end E), [:, 1] gear tip (start A)
    iterations: int
    kkt: dict = field(default_factory=dict)
    face_load: FaceLoad | None = None   # load distribution along the face, K_Hβ

    @property
    def lte(self) -> np.ndarray:
        """The loaded transmission error as the normal approach Z (m)."""
        return self.approach

    lte_ptp_arcsec = property(lambda self: float(np.ptp(self.lte_arcsec)))
    lte_mean_arcsec = property(lambda self: float(np.mean(self.lte_arcsec)))

    @property
    def max_pressure(self) -> float:
        """Maximum Hertz pressure over the cycle (Pa)."""
        return float(self.pressure.max())

    @property
    def edge_contact(self) -> bool:
        """True if a face-end cell carries more than LOAD_THRESHOLD·F_n anywhere."""
        return bool((self.edge_load > LOAD_THRESHOLD).any())

    @property
    def tip_contact(self) -> bool:
        """True if a cell at the start or end of the path of contact carries more than
        LOAD_THRESHOLD·F_n anywhere (contact at the tip of either gear)."""
        return bool((self.tip_load > LOAD_THRESHOLD).any())

    @property
    def tip_contact_pinion(self) -> bool:
        """Load at the end of the path (the pinion tip, where the tip relief acts)."""
        return bool((self.tip_load[:, 0] > LOAD_THRESHOLD).any())

    @property
    def tip_contact_gear(self) -> bool:
        """Load at the start of the path (the gear tip on the pinion root)."""
        return bool((self.tip_load[:, 1] > LOAD_THRESHOLD).any())

    def summary(self) -> dict:
        """The figures of ``gear-twin ltca`` (units in the names)."""
        return {
            "torque_Nm": self.torque_Nm,
            "normal_force_N": self.normal_force,
            "lte_ptp_arcsec": self.lte_ptp_arcsec,
            "lte_mean_arcsec": self.lte_mean_arcsec,
            "lte_ptp_um": float(np.ptp(self.lte_um)),
            "mesh_stiffness_mean_N_per_m": float(self.stiffness.mean()),
            "mesh_stiffness_ptp_N_per_m": float(np.ptp(self.stiffness)),
            "max_contact_pressure_MPa": self.max_pressure / MPA,
            "edge_contact": self.edge_contact,
            "tip_contact": self.tip_contact,
            "tip_contact_pinion": self.tip_contact_pinion,
            "tip_contact_gear": self.tip_contact_gear,
            "max_edge_load_fraction": float(self.edge_load.max()),
            "max_tip_load_fraction_pinion": float(self.tip_load[:, 0].max()),
            "max_tip_load_fraction_gear": float(self.tip_load[:, 1].max()),
            "iterations": self.iterations,
            "kkt": dict(self.kkt),
            "khb": None if self.face_load is None else self.face_load.khb,
        }


def cell_groups(comp: ToothCompliance):
    """(pair_ids, groups): 0/1 weights (P + 3, n, m) of the real cells of each tooth pair
    of ``pair_ids``, of the face-end cells, of the cells at the end E (pinion tip) and at
    the start A (gear tip) of the path of contact; cached per compliance."""
    out = _GROUPS.get(comp)
    if out is None:
        geo, mask = comp.geometry, comp.mask
        pair_ids = np.unique(comp.pair[mask])
        ppl = comp.grid.points_per_line
        edge = mask & ((comp.face_index == 0) | (comp.face_index == ppl - 1))
        s_a, s_e = geo.path_of_contact
        ds = max(comp.grid.cell_width * math.tan(geo.base_helix_angle),
                 geo.transverse_base_pitch / comp.n_positions)
        groups = [mask & (comp.pair == j) for j in pair_ids] + [
            edge, mask & (comp.roll >= s_e - ds), mask & (comp.roll <= s_a + ds)]
        out = _GROUPS[comp] = (pair_ids, np.stack(groups).astype(float))
    return out


def ltca_result(comp, T, F, p, Z, h, it, conv) -> LtcaResult:
    """The :class:`LtcaResult` of torque T (N·m), F_n (N), loads p, approaches Z, gaps
    after loading h, iterations and converged flags of one load's solve."""
    geo = comp.geometry
    mask = comp.mask
    cb = math.cos(geo.base_helix_angle)
    p = np.where(mask, p, 0.0)
    # Hertz pressure per cell
    p0 = np.where(mask, max_pressure(np.maximum(p, 0) / comp.length, comp.radius_eff,
                                     comp.contact_modulus), 0.0)
    # load share per tooth pair, edge (face-end cells) and tip (path-end cells) loads
    pair_ids, groups = cell_groups(comp)
    sums = np.einsum("gkm,km->kg", groups, p) / F
    share, edge_load, tip_load = sums[:, :-3], sums[:, -3], sums[:, -2:]
    scale_h = np.abs(Z).max() + 1e-30
    kkt = {
        "force_error_rel": float(np.abs(p.sum(axis=1) / F - 1).max()),
        "min_load_N": float(np.where(mask, p, np.inf).min()),
        "max_penetration_m": float(max(0.0, -np.where(mask, h, np.inf).min())),
        "max_complementarity_m": float(np.abs(np.where(mask, p * h, 0.0)).max() / F),
        "max_active_gap_rel": float(np.abs(np.where(p > 0, h, 0.0)).max() / scale_h),
        "converged_batched": bool(np.all(conv)),
    }
    rb2 = geo.base_radius[1]
    return LtcaResult(
        torque_Nm=float(T), normal_force=float(F), phases=comp.phases, approach=Z.copy(),
        lte_arcsec=to_arcsec(Z / (rb2 * cb)), lte_um=to_um(Z / cb),
        stiffness=F / Z, loads=p, gaps_loaded=h, pressure=p0, mask=mask, pair=comp.pair,
        pair_ids=pair_ids, load_share=share, edge_load=edge_load, tip_load=tip_load,
        iterations=int(it), kkt=kkt, face_load=face_load_of(p, comp))
