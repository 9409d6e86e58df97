"""The twin's simulated gear pair without ROS: what the ``gear_dynamics`` node steps.

:class:`DynamicsPlant` owns the 12-DOF model (:class:`~gear_twin.core.dynamics.model.DynamicModel`),
the TVMS of the modification in effect (through a :class:`~gear_twin.core.pair.GearPair`,
whose ``tvms(mod)`` is the cache: LTCA at the three fit loads, Eqs. 21-23), the time
stepper (:class:`~gear_twin.core.dynamics.stepper.TimeStepper`, S = ``steps_per_mesh``
fixed steps per mesh period) and the two circular gratings
(:class:`~gear_twin.core.rig.grating.GratingPair`). Changes — model settings, the
modification (a named scheme or (a, b)), the grating spec, the operating point — are
requested with the ``set_*`` methods and take effect together in :meth:`DynamicsPlant.apply`,
in that order, before the next step:

* torque / speed / TVMS changes carry the state on continuously (the physical transient),
  or restart it at the new periodic state when ``transient`` is False;
* a model rebuild restarts the vibration at the new periodic state; the simulated time and
  the rigid angles continue (the new stepper's time and rigid rotation are offset by those
  reached);
* every change of the operating point in effect gets a new ``op_id`` and the reference
  numbers of that point: the harmonic-balance RMS acceleration (Eq. 35, exact and sampled
  at the S step points) and the quasi-static LTE, the peak-to-peak over a mesh cycle of

      δ_qs(θ) = Z(θ) / (R_b2 cos β),     Z = F̄ / k_m(θ),   F̄ = T1 / (R_b1 cos β)

  (the static approach Z along the line of action, Eq. 21, turned into a gear rotation).

:meth:`DynamicsPlant.advance` returns the samples to publish (:class:`PlantSamples`: true
and measured angles, LOA motion, mesh force) and the per-mesh-period RMS of ÿ
(:class:`PeriodStatus`) every ``status_every_mesh`` periods.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from gear_twin.config.schema import Config
from gear_twin.config.variation import with_section
from gear_twin.core.admissible import check
from gear_twin.core.dynamics.model import DynamicModel
from gear_twin.core.dynamics.stepper import TimeStepper
from gear_twin.core.dynamics.stiffness import require_secant
from gear_twin.core.flank.modification import Modification
from gear_twin.core.geometry import GearGeometry
from gear_twin.core.pair import GearPair
from gear_twin.core.rig.grating import GratingPair, GratingSpec
from gear_twin.errors import GearTwinError
from gear_twin.units import to_arcsec, to_um

#: smallest torque (N·m) and speed (rpm) simulated: lower set-points are raised to them
MIN_TORQUE_NM = 0.1
MIN_SPEED_RPM = 0.01
#: name of the modification given by (a, b) rather than by a scheme
CUSTOM = 'custom'
#: the config sections a GearPair is built from: a rebuild with these equal keeps the pair
_PAIR_PARTS = ('pair', 'material', 'rack', 'ltca', 'fe', 'slice_compliance', 'misalignment')
#: slack (in steps) of "the steps before a time" against round-off of t / dt
STEP_ROUND_TOL = 1e-9


@dataclass(frozen=True)
class ModelSettings:
    """What the dynamic model and the stepper are built from.

    ``config`` None: the config the plant was made with; ``mesh_damping_ratio`` (ξ of Eq. 17)
    and ``helix_projection`` ('base' / 'reference', Eq. 13) None: the config's values;
    ``substeps`` None: automatic (:class:`~gear_twin.core.dynamics.stepper.TimeStepper`);
    ``initial``: the first stepper starts at the 'periodic' state or 'static' equilibrium;
    ``ripple``: the motor torque ripple of ``drive_line:`` acts on the pinion in the stepper
    (default off: the paper's constant input torque).
    """

    config: Config | None = None
    mesh_damping_ratio: float | None = None
    helix_projection: str | None = None
    steps_per_mesh: int = 48
    substeps: int | None = None
    initial: str = 'periodic'
    ripple: bool = False


@dataclass(frozen=True)
class Applied:
    """What :meth:`DynamicsPlant.apply` did: a model rebuild, a new operating point (new
    ``op_id``), and the wall time (s) of a TVMS build (None: the TVMS came from the cache
    or did not change)."""

    model_rebuilt: bool = False
    new_operating_point: bool = False
    tvms_build_s: float | None = None


@dataclass(frozen=True)
class PeriodStatus:
    """RMS of ÿ (m/s², Eq. 35's Ÿ) over the ``periods`` mesh periods that end with sample
    ``index`` of a batch; ``samples`` steps from ``start_s`` to ``end_s`` (simulated s)."""

    index: int
    rms_accel_m_s2: float
    periods: int
    samples: int
    start_s: float
    end_s: float
    period_index: int


@dataclass(frozen=True)
class PlantSamples:
    """One batch of steps, arrays of the batch length at the end of each step (SI).

    ``pinion_angle_rad`` / ``gear_angle_rad``: true angles (rigid rotation + torsional
    vibration, each gear positive in its own direction); ``pinion_grating_rad`` /
    ``gear_grating_rad``: the grating readings of them; ``loa_*``: y = gᵀx and its
    derivatives; ``mesh_force_N`` F = k_m y + c_m ẏ; ``pinion_speed_rad_s`` /
    ``gear_speed_rad_s`` the model's speeds (imposed rigid speed + torsional vibration
    speed, per step); ``periods``: the status reports due.
    """

    time_s: np.ndarray
    pinion_angle_rad: np.ndarray
    gear_angle_rad: np.ndarray
    pinion_grating_rad: np.ndarray
    gear_grating_rad: np.ndarray
    loa_disp_m: np.ndarray
    loa_vel_m_s: np.ndarray
    loa_accel_m_s2: np.ndarray
    mesh_force_N: np.ndarray
    pinion_speed_rad_s: np.ndarray
    gear_speed_rad_s: np.ndarray
    periods: list[PeriodStatus] = field(default_factory=list)


class DynamicsPlant:
    """The simulated pair: model, TVMS, stepper, gratings, simulated time (module docstring).

    ``cfg`` is the config in effect until the first :meth:`apply` (it gives the scheme
    names and the geometry for validation). Call the ``set_*`` methods, then
    :meth:`apply` (GearTwinError naming the quantity on bad input), then :meth:`advance`.
    """

    def __init__(self, cfg: Config) -> None:
        self.cfg = self._base_cfg = cfg
        require_secant(self.cfg)
        self._geo: GearGeometry | None = None
        self.pair: GearPair | None = None
        self.model: DynamicModel | None = None
        self.stepper: TimeStepper | None = None
        self.gratings: GratingPair | None = None
        self.transient = True            # carry the state on through changes
        self.tvms_torque_step_Nm = 0.0   # new TVMS curve only beyond this torque change
        self.model_builds = 0
        self.tvms_builds = 0
        self.op_id = 0
        self.scheme_name = ''
        self.mod: Modification | None = None
        self.tvms = None
        self.curve: np.ndarray | None = None
        self._curve_torque: float | None = None
        self.rms_hb = math.nan
        self.rms_hb_sampled = math.nan
        self.lte_ptp_quasistatic_arcsec = math.nan
        self.time_s = 0.0                # simulated time of the newest step (s)
        self._t_off = 0.0                # time of the current stepper's start
        self._p_off = 0.0                # rigid pinion angle at the current stepper's start
        self._settings = ModelSettings()
        self._modification = ('', 0.0, 0.0, 0.0)
        self._grating_fields: dict = {}
        self._op = (MIN_TORQUE_NM, MIN_SPEED_RPM)
        self._in_effect = (self._settings, self._modification)
        self._pending_model = self._pending_grating = True
        self._pending_op = False
        self.reset_period()

    # ------------------------------------------------------------------ requests
    @property
    def geo(self) -> GearGeometry:
        """The geometry of the config in effect."""
        if self._geo is None:
            self._geo = check(self.cfg)
        return self._geo

    @property
    def pending(self) -> bool:
        """True when a requested change waits for :meth:`apply`."""
        return self._pending_model or self._pending_grating or self._pending_op

    def set_model(self, settings: ModelSettings) -> None:
        """Rebuild the model (and restart the stepper) with ``settings`` at the next apply."""
        self._settings = settings
        self._pending_model = True

    def set_modification(self, scheme: str, a: float = 0.0, b: float = 0.0,
                         lead_slope: float = 0.0) -> None:
        """The modification: the config's ``scheme`` by name, or (a, b) and the lead slope
        correction (m over the face) when it is ''."""
        self._modification = (scheme, float(a), float(b), float(lead_slope))
        self._pending_op = True

    def set_gratings(self, **spec) -> None:
        """New gratings with these :class:`GratingSpec` fields (the rest, e.g. the error
        harmonics, from the config in effect); their error streams start afresh."""
        self._grating_fields = dict(spec)
        self._pending_grating = True

    def set_operating_point(self, torque_Nm: float, speed_rpm: float) -> None:
        """Pinion torque (N·m) and speed (rpm), raised to MIN_TORQUE_NM / MIN_SPEED_RPM."""
        self._op = (max(float(torque_Nm), MIN_TORQUE_NM), max(float(speed_rpm), MIN_SPEED_RPM))
        self._pending_op = True

    def modification(self) -> tuple[str, Modification]:
        """(name, Modification) requested: the scheme's, or ``'custom'`` and (a, b)."""
        name, a, b, lead = self._modification
        if name:
            s = self.cfg.scheme(name)
            return name, Modification(s.a, s.b, s.lead_slope)
        return CUSTOM, Modification(a, b, lead)

    # ------------------------------------------------------------------ applying
    def apply(self) -> Applied:
        """Apply the requested changes (model, modification, gratings, operating point).

        On a GearTwinError the requested model / modification / operating-point changes
        are dropped (the settings and modification in effect stay; a later request
        applies afresh) and the error propagates."""
        try:
            applied = self._apply()
        except GearTwinError:
            self._pending_model = self._pending_op = False
            self._settings, self._modification = self._in_effect
            raise
        self._in_effect = (self._settings, self._modification)
        return applied

    def _apply(self) -> Applied:
        rebuild = self._pending_model
        if rebuild:
            self._rebuild_model()
        name, mod = self.modification()
        mod_changed = rebuild or self.mod is None or \
            (name, mod.a, mod.b) != (self.scheme_name, self.mod.a, self.mod.b)
        build_s = None
        if mod_changed:
            self.scheme_name, self.mod = name, mod
            fits, t0 = self.pair.tvms_fits, time.monotonic()
            self.tvms = self.pair.tvms(mod)
            if self.pair.tvms_fits > fits:          # not in the pair's cache: a build
                self.tvms_builds += 1
                build_s = time.monotonic() - t0
            self._curve_torque = None
        if self._pending_grating:
            self.gratings = GratingPair(GratingSpec.from_config(self.cfg,
                                                                **self._grating_fields))
        changed = self._apply_operating_point(rebuild)
        if changed or mod_changed:
            self.op_id += 1
            self._reference_numbers()
            self.reset_period()
        self._pending_model = self._pending_grating = self._pending_op = False
        return Applied(rebuild, changed or mod_changed, build_s)

    def _rebuild_model(self) -> None:
        s = self._settings
        cfg = s.config if s.config is not None else self._base_cfg
        dyn = {}
        if s.mesh_damping_ratio is not None:
            dyn['mesh_damping_ratio'] = float(s.mesh_damping_ratio)
        if s.helix_projection is not None:
            dyn['helix_projection'] = s.helix_projection
        if dyn:
            cfg = with_section(cfg, 'dynamics', **dyn)
        geo = check(cfg)
        same_geo = self.pair is not None and all(
            getattr(cfg, k) == getattr(self.cfg, k) for k in _PAIR_PARTS)
        self.cfg, self._geo = cfg, geo
        self.model = DynamicModel(cfg, geo)
        if not same_geo:
            self.pair = GearPair(cfg, geo)
        self.model_builds += 1

    def _apply_operating_point(self, rebuild: bool) -> bool:
        """New TVMS curve / stepper operating point / restart; True if the point changed."""
        torque, speed = self._op
        step = float(self.tvms_torque_step_Nm)
        curve_changed = self._curve_torque is None or abs(torque - self._curve_torque) > step \
            or (step == 0.0 and torque != self._curve_torque)
        if curve_changed:
            self._curve_torque = torque
            self.curve = self.tvms.stiffness(torque)
        st = self.stepper
        changed = st is None or curve_changed or torque != st.torque_Nm or \
            speed != st.speed_rpm
        if rebuild or st is None or (changed and not self.transient):
            if st is not None:
                self._t_off = self.time_s
                self._p_off += st.rigid_angle_rad
            s = self._settings
            dl = self.cfg.drive_line
            rip = tuple(zip(dl.ripple_orders, dl.ripple_amplitudes)) if s.ripple and dl else ()
            self.stepper = TimeStepper(self.model, self.curve, torque, speed,
                                       steps_per_mesh=s.steps_per_mesh, substeps=s.substeps,
                                       initial=s.initial if st is None else 'periodic',
                                       ripple=rip)
        elif changed:
            st.set_operating_point(torque, speed, self.curve if curve_changed else None)
        return changed

    def _reference_numbers(self) -> None:
        """Harmonic-balance RMS (exact and at the S step points) and quasi-static LTE."""
        st, model = self.stepper, self.model
        self.rms_hb = model.rms_accel(self.curve, st.torque_Nm, st.speed_rpm)
        ss = model.steady_state(self.curve, st.torque_Nm, st.speed_rpm,
                                points=st.steps_per_mesh)
        self.rms_hb_sampled = ss.rms_discrete()
        self.lte_ptp_quasistatic_arcsec = float(to_arcsec(
            np.ptp(ss.static_deflection_m) / (model.Rb[1] * math.cos(model.beta))))

    # ------------------------------------------------------------------ time
    @property
    def dt_s(self) -> float:
        """Length of one step now (s)."""
        return self.stepper.dt_s

    def continue_time(self, time_s: float) -> None:
        """Let the simulated time continue from ``time_s`` (a plant restarted into a running
        graph) — only before the first step."""
        if time_s > 0 and self.time_s == 0.0:
            self._t_off = self.time_s = float(time_s)
            self.reset_period()

    def steps_before(self, time_s: float) -> int:
        """Whole steps that end at or before ``time_s`` (≤ 0: that time is reached)."""
        return int(math.floor((time_s - self.time_s) / self.dt_s + STEP_ROUND_TOL))

    def steps_to_boundary(self, time_s: float) -> int:
        """Steps to the first mesh-period boundary at or after ``time_s`` (to the nearest
        step); 0 when the plant stands on it."""
        st = self.stepper
        S, c = st.steps_per_mesh, st.count
        m = max(0, math.ceil((time_s - self.time_s) / self.dt_s - 0.5))
        return m + (-(c + m)) % S

    def reset_period(self) -> None:
        """Start a new status window (and period count) now."""
        self._acc_sum = 0.0
        self._acc_n = 0
        self._periods = 0
        self._period_start = self.time_s
        self.period_index = 0

    # ------------------------------------------------------------------ stepping
    def advance(self, n: int, status_every_mesh: int = 1) -> PlantSamples:
        """Take ``n`` steps; a :class:`PeriodStatus` is due every ``status_every_mesh``
        mesh periods (the RMS of ÿ over them)."""
        st = self.stepper
        out = st.advance(n)
        t = out['time_s'] + self._t_off
        p1 = out['pinion_angle_rad'] + self._p_off
        p2 = out['gear_angle_rad'] + self._p_off / self.model.ratio
        m1, m2 = self.gratings.measure(p1, p2)
        acc = out['loa_accel_m_s2']
        S = st.steps_per_mesh
        count0 = st.count - n
        reports = []
        for i, a in enumerate(acc.tolist()):
            self._acc_sum += a * a
            self._acc_n += 1
            if (count0 + i + 1) % S == 0:
                self._periods += 1
                self.period_index += 1
                if self._periods >= status_every_mesh:
                    end = float(t[i])
                    reports.append(PeriodStatus(
                        i, math.sqrt(self._acc_sum / self._acc_n), self._periods,
                        self._acc_n, self._period_start, end, self.period_index))
                    self._acc_sum = 0.0
                    self._acc_n = 0
                    self._periods = 0
                    self._period_start = end
        if n:
            self.time_s = float(t[-1])
        return PlantSamples(t, p1, p2, m1, m2, out['loa_disp_m'], out['loa_vel_m_s'], acc,
                            out['mesh_force_N'], out['pinion_speed_rad_s'],
                            out['gear_speed_rad_s'], reports)

    def status_values(self, period: PeriodStatus) -> list[tuple[str, object]]:
        """The operating point and the period's numbers, as the status reports them."""
        st = self.stepper
        return [
            ('op_id', self.op_id), ('scheme', self.scheme_name),
            ('modification_a', self.mod.a), ('modification_b', self.mod.b),
            ('modification_lead_slope_um', to_um(self.mod.lead_slope)),
            ('torque_Nm', st.torque_Nm), ('speed_rpm', st.speed_rpm),
            ('steps_per_mesh', st.steps_per_mesh), ('period_index', period.period_index),
            ('periods', period.periods), ('period_start_s', period.start_s),
            ('period_end_s', period.end_s), ('samples', period.samples),
            ('rms_accel_m_s2', period.rms_accel_m_s2), ('rms_accel_hb_m_s2', self.rms_hb),
            ('rms_accel_hb_sampled_m_s2', self.rms_hb_sampled),
            ('lte_ptp_quasistatic_arcsec', self.lte_ptp_quasistatic_arcsec),
            ('sim_time_s', period.end_s)]
