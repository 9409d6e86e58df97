"""Time-varying mesh stiffness (TVMS) from the three-load fit of the paper (Eqs. 21-23).

At every mesh position k the loaded transmission error (the normal approach Z, m) of
LTCA at three loads gives the coefficients of

    Z_k(P) = c1_k + c2_k P + c3_k P^(2/3)                                        (Eq. 23)

(c1 the geometric TE, c2 P the tooth deflection, c3 P^(2/3) the contact deflection,
Eq. 22), solved exactly (three equations, three unknowns; the "method of undetermined
coefficients" of Section 2.2). **P is the normal force on the flanks F_n (N)**,
F_n = T / (r_b1 cos β_b) for the pinion torque T (the methods take T in N·m and convert),
and Z the approach along the flank normal (m), so that the stiffness is the normal mesh
stiffness k_m (N/m) of Eq. 13:

* secant (the paper, Eq. 21):  K_k(P) = P / Z_k(P)
* tangent (option):            K_k(P) = dP/dZ = 1 / (c2_k + (2/3) c3_k P^(-1/3))

Z includes the geometric TE c1 (DESIGN.md §4): for a modified pair the secant stiffness
is P over the whole approach from the unmodified (conjugate) position. The fit is
interpolation between the three loads; :func:`fit_error` measures it against a direct
LTCA at other loads. The fit of a modification at the config's loads and discretisation
is :meth:`gear_twin.core.pair.GearPair.tvms` (the one cache of compliance, gaps, LTCA
results and fits).

Fourier series for the dynamics: with the n equally spaced positions φ_k = k/n of one
mesh cycle, ``fourier(T, H)`` returns the one-sided coefficients c_0..c_H of

    K(φ) = c_0 + Σ_{h=1..H} Re(c_h e^{i 2π h φ})        (φ = mesh phase in [0, 1))

(c_0 the mean, c_h = (2/n) Σ_k K_k e^{-i 2π h k / n}, the Nyquist term halved); terms
above n/2 are zero (the trigonometric interpolant of the sampled curve).

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.pair import GearPair
>>> from gear_twin.core.flank.modification import Modification
>>> pair = GearPair(load_config())                   # the default config; it caches the fits
>>> model = pair.tvms(Modification(0.0, 0.0))
>>> k = model.stiffness(382.0)          # N/m at the 48 positions
>>> k.shape, bool(4e8 < k.mean() < 1.5e9)
((48,), True)
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gear_twin.core.contact.compliance import ToothCompliance
from gear_twin.core.contact.ltca import LtcaResult, solve_many
from gear_twin.core.dynamics.stiffness import TangentCurve
from gear_twin.errors import GearTwinError, short_repr

__all__ = ["TvmsModel", "fit", "fit_error"]

DEFINITIONS = ("secant", "tangent")


@dataclass(frozen=True, eq=False)
class TvmsModel:
    """Per-position coefficients of Eq. 23 and the stiffness they imply.

    ``coefficients`` (n, 3): c1 (m), c2 (m/N), c3 (m/N^(2/3)) with P the normal force
    in N. ``force_per_torque`` = 1/(r_b1 cos β_b) (N per N·m of pinion torque).
    ``fit_results``: what it was fitted on, one per fit load (LTCA results, or the lean
    :class:`~gear_twin.core.contact.ltca.LoadSolution`: torque, F_n, phases, approach and
    loads, the fields a fit and a warm start read).
    """

    phases: np.ndarray
    coefficients: np.ndarray
    fit_loads_Nm: tuple
    force_per_torque: float
    definition: str = "secant"
    fit_results: tuple = field(default=(), repr=False)

    # ------------------------------------------------------------------ evaluation
    def normal_force(self, torque_Nm: float) -> float:
        """F_n (N) for the pinion torque (N·m)."""
        return float(torque_Nm) * self.force_per_torque

    def deflection(self, torque_Nm: float) -> np.ndarray:
        """Z(P) of Eq. 23 at every position (m), P = F_n(torque)."""
        P = self.normal_force(torque_Nm)
        c = self.coefficients
        return c[:, 0] + c[:, 1] * P + c[:, 2] * P ** (2.0 / 3.0)

    def stiffness(self, torque_Nm: float, definition: str | None = None) -> np.ndarray:
        """Mesh stiffness (N/m, normal direction) at every position: ``secant`` P/Z
        (Eq. 21) or ``tangent`` dP/dZ. Default: the model's ``definition``."""
        d = definition or self.definition
        if d not in DEFINITIONS:
            raise GearTwinError(f"stiffness definition = {d!r}: must be 'secant' or 'tangent'")
        if torque_Nm <= 0:
            raise GearTwinError("must be > 0", key="torque", value=torque_Nm,
                                shown=f"{torque_Nm!r} N·m")
        P = self.normal_force(torque_Nm)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if d == "secant":
                k = P / self.deflection(torque_Nm)
            else:
                c = self.coefficients
                k = 1.0 / (c[:, 1] + (2.0 / 3.0) * c[:, 2] * P ** (-1.0 / 3.0))
        if not np.all(np.isfinite(k) & (k > 0)):
            self._refuse(torque_Nm, k)
        return k

    def _refuse(self, torque_Nm: float, k: np.ndarray) -> None:
        """GearTwinError: the fit gives no positive finite stiffness at this torque (it is
        extrapolated beyond the fit loads, or the torque is too small to resolve)."""
        bad = float(k[~(np.isfinite(k) & (k > 0))][0])
        lo, hi = min(self.fit_loads_Nm), max(self.fit_loads_Nm)
        fits = ", ".join(f"{t:g}" for t in sorted(self.fit_loads_Nm))
        where = ("below" if torque_Nm < lo else "above" if torque_Nm > hi else "inside")
        raise GearTwinError("the three-load TVMS fit (Eq. 23 through ltca.fit_loads_Nm = "
                            f"[{fits}] N m), evaluated {where} its range [{lo:g}, {hi:g}] N m, "
                            f"gives a mesh stiffness of {bad:.4g} N/m (must be positive and "
                            "finite); use a torque in that range or fit loads that bracket it",
                            key="torque", value=torque_Nm, shown=f"{torque_Nm:g} N m")

    def mesh_stiffness(self, torque_Nm: float, definition: str | None = None) -> np.ndarray:
        """The curve the dynamics takes (N/m): secant K = P/Z (F = K y), or tangent
        K_t = dP/dZ as a :class:`~gear_twin.core.dynamics.stiffness.TangentCurve` carrying
        e = Z − P/K_t (F = K_t (y − e), the consistent linearisation at the load)."""
        d = definition or self.definition
        k = self.stiffness(torque_Nm, d)
        if d == "secant":
            return k
        return TangentCurve(k, self.deflection(torque_Nm) - self.normal_force(torque_Nm) / k)

    def interpolate(self, torque_Nm: float, phase, definition: str | None = None):
        """Stiffness (N/m) at arbitrary mesh phases (periodic linear interpolation)."""
        k = self.stiffness(torque_Nm, definition)
        ph = np.asarray(phase, dtype=float) % 1.0
        return np.interp(ph, np.append(self.phases, 1.0), np.append(k, k[0]))

    def fourier(self, torque_Nm: float, n_harmonics: int,
                definition: str | None = None) -> np.ndarray:
        """One-sided complex Fourier coefficients c_0..c_H (N/m) of the stiffness over
        the mesh cycle: K(φ) = c_0 + Σ Re(c_h e^{i2πhφ}) (module docstring)."""
        if n_harmonics < 0:
            raise GearTwinError(f"harmonics = {n_harmonics!r}: must be >= 0")
        k = self.stiffness(torque_Nm, definition)
        return _one_sided(k, n_harmonics)

    def summary(self, torque_Nm: float, definition: str | None = None) -> dict:
        k = self.stiffness(torque_Nm, definition)
        return {"torque_Nm": float(torque_Nm),
                "definition": definition or self.definition,
                "mesh_stiffness_mean_N_per_m": float(k.mean()),
                "mesh_stiffness_ptp_N_per_m": float(np.ptp(k)),
                "mesh_stiffness_N_per_m": k.tolist()}


def _one_sided(x: np.ndarray, H: int) -> np.ndarray:
    n = x.size
    X = np.fft.rfft(x) / n
    out = np.zeros(H + 1, dtype=complex)
    m = min(H, X.size - 1)
    out[0] = X[0]
    out[1:m + 1] = 2.0 * X[1:m + 1]
    if n % 2 == 0 and m == n // 2:
        out[m] = X[m]          # the Nyquist term appears once
    return out


# --------------------------------------------------------------------------- fitting
def fit(results, definition: str = "secant") -> TvmsModel:
    """Eq. 23 through three :class:`~gear_twin.core.contact.ltca.LtcaResult` (three different loads,
    same positions): c = V⁻¹ Z with V = [1, P, P^(2/3)] in scaled units."""
    results = tuple(results)
    if len(results) != 3:
        raise GearTwinError(f"fit loads: {len(results)} LTCA results; the fit of Eq. 23 "
                            f"needs exactly three")
    P = np.array([r.normal_force for r in results])
    if len(set(np.round(P, 9))) != 3:
        raise GearTwinError(f"fit loads = {short_repr([r.torque_Nm for r in results])} N·m: "
                            f"the three loads must differ")
    Pref = P.max()
    x = P / Pref
    V = np.stack([np.ones(3), x, x ** (2.0 / 3.0)], axis=1)
    Z = np.stack([r.approach for r in results], axis=0)          # (3, n)
    c_hat = np.linalg.solve(V, Z)                                 # (3, n)
    coeffs = np.stack([c_hat[0], c_hat[1] / Pref, c_hat[2] / Pref ** (2.0 / 3.0)],
                      axis=1)
    r0 = results[0]
    return TvmsModel(phases=np.asarray(r0.phases), coefficients=coeffs,
                     fit_loads_Nm=tuple(r.torque_Nm for r in results),
                     force_per_torque=r0.normal_force / r0.torque_Nm,
                     definition=definition, fit_results=results)


def fit_error(model: TvmsModel, comp: ToothCompliance, gaps: np.ndarray, torques_Nm,
              definition: str | None = None) -> list[dict]:
    """Error of the fitted stiffness against a direct LTCA at ``torques_Nm``.

    Per torque: ``max_rel_error`` = max_k |K_fit,k − K_ltca,k| / K_ltca,k over the
    positions, ``mean_rel_error`` of the mean, ``ptp_rel_error`` of the peak-to-peak
    (relative to the direct ptp), and the direct ``ltca`` results."""
    out = []
    direct = solve_many(comp, gaps, list(torques_Nm))
    d = definition or model.definition
    for r in direct:
        k_fit = model.stiffness(r.torque_Nm, d)
        if d == "secant":
            k_dir = r.stiffness
        else:
            k_dir = _tangent_direct(comp, gaps, r)
        rel = np.abs(k_fit - k_dir) / np.abs(k_dir)
        ptp_dir = np.ptp(k_dir)
        out.append({
            "torque_Nm": r.torque_Nm,
            "max_rel_error": float(rel.max()),
            "mean_rel_error": float(abs(k_fit.mean() / k_dir.mean() - 1)),
            "ptp_rel_error": float(abs(np.ptp(k_fit) - ptp_dir) / ptp_dir)
            if ptp_dir > 0 else 0.0,
            "direct_mean_N_per_m": float(k_dir.mean()),
            "direct_ptp_N_per_m": float(ptp_dir),
            "ltca": r,
        })
    return out


def _tangent_direct(comp, gaps, r: LtcaResult, rel_step: float = 1e-3) -> np.ndarray:
    """dP/dZ of the direct LTCA by a central difference of ±rel_step in the load."""
    lo, hi = solve_many(comp, gaps, [r.torque_Nm * (1 - rel_step),
                                     r.torque_Nm * (1 + rel_step)])
    return (hi.normal_force - lo.normal_force) / (hi.approach - lo.approach)
