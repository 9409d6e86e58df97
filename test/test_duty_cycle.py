"""Tests of the duty cycle (gear_twin.core.duty: trace, vehicle, histogram;
gear_twin.core.optimize.duty_cycle; ``gear-twin duty-cycle``): the shipped WLTC class 3b
table against the standard's published figures, the vehicle model against hand
calculations, the histogram's bookkeeping, the objective over the map against the
per-condition dynamics, and the one-line refusals of bad traces and vehicles."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from reliability_helpers import assert_one_line_error, run_cli

from gear_twin.config.loader import config_with
from gear_twin.core.duty.histogram import duty_map
from gear_twin.core.duty.trace import builtin_trace, parse_trace_csv, trace_from_arrays
from gear_twin.core.duty.vehicle import STANDARD_GRAVITY, operating_points
from gear_twin.core.flank.modification import Modification, PhysicalModification
from gear_twin.core.optimize.duty_cycle import (duty_conditions, duty_context,
                                                duty_cycle_map, duty_cycle_points,
                                                duty_objective, envelope_grid,
                                                evaluate_duty_cycle, finer_map, map_grid,
                                                optimize_duty_cycle, x_map)
from gear_twin.core.optimize.objective import (EvaluationContext, SyntheticProvider,
                                               evaluate)
from gear_twin.core.pair import GearPair
from gear_twin.errors import DataError, GearTwinError
from gear_twin.units import KM, KMH, RPM

#: UN GTR No. 15 / EU 2017/1151 Annex XXI, WLTC class 3b: distance per phase (km) and
#: maximum speed per phase (km/h) as the standard prints them
WLTC3B_PHASES = {"low": (3.095, 56.5), "medium": (4.756, 76.6), "high": (7.162, 97.4),
                 "extra_high": (8.254, 131.3)}
WLTC3B_DISTANCE_KM = 23.27


def test_wltc_class3b_has_the_standards_length_distance_and_phases():
    """1800 s at 1 Hz (1801 samples), distance 23.27 km (the standard's figure) to 0.5 %,
    each phase's distance (3.095 / 4.756 / 7.162 / 8.254 km) to 0.5 % and its top speed
    exactly (the table has one decimal). 0.5 %: the standard rounds to 10 m and the
    trapezoid at the phase boundaries differs from its rectangle sums by < 0.1 %."""
    tr = builtin_trace("wltp_class3b")
    assert tr.samples == 1801 and tr.duration_s == 1800.0
    assert np.all(np.diff(tr.time_s) == 1.0)
    assert tr.distance_m / KM == pytest.approx(WLTC3B_DISTANCE_KM, rel=5e-3)
    ph = np.array(tr.phases)
    for name, (dist, vmax) in WLTC3B_PHASES.items():
        i = np.flatnonzero(ph == name)
        t, v = tr.time_s[i], tr.speed_m_s[i]
        d = np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(t))
        assert d / KM == pytest.approx(dist, rel=5e-3), name
        assert v.max() / KMH == pytest.approx(vmax, abs=0.05), name


def test_constant_speed_gives_the_road_load_torque_by_hand(cfg):
    """At a constant 90 km/h: T = (c_rr m g + ½ ρ C_dA v²) r_w / (i η), n = i v / r_w,
    written out here from the config numbers. Tolerance 1e-12 (the same formula, no
    discretisation: a = 0 exactly on a constant trace)."""
    veh = cfg.vehicle
    v = 90.0 * KMH
    op = operating_points(veh, trace_from_arrays([0.0, 5.0, 10.0, 20.0], [v] * 4))
    F = veh.rolling_resistance * veh.mass * STANDARD_GRAVITY + \
        0.5 * veh.air_density * veh.drag_area * v ** 2
    T = F * veh.wheel_radius / (veh.overall_ratio * veh.driveline_efficiency)
    n = veh.overall_ratio * v / veh.wheel_radius / RPM
    assert op.torque_Nm == pytest.approx([T] * 4, rel=1e-12)
    assert op.speed_rpm == pytest.approx([n] * 4, rel=1e-12)
    assert op.power_W == pytest.approx([T * n * RPM] * 4, rel=1e-12)


def test_constant_acceleration_adds_the_inertia_term_and_braking_is_regenerative(cfg):
    """v = 1.5 t m/s: the torque exceeds the road load by f_rot m a r_w / (i η); on the
    way down (a = -1.5) the torque is negative and η multiplies instead of divides.
    Tolerance 1e-9 (np.gradient is exact on a linear trace)."""
    veh = cfg.vehicle
    t = np.arange(0.0, 11.0)
    up = operating_points(veh, trace_from_arrays(t, 1.5 * t + 1.0))
    v = 1.5 * t + 1.0
    F = veh.rolling_resistance * veh.mass * STANDARD_GRAVITY + \
        0.5 * veh.air_density * veh.drag_area * v ** 2 + veh.rotating_mass_factor * veh.mass * 1.5
    ratio = veh.wheel_radius / veh.overall_ratio
    assert up.torque_Nm == pytest.approx(F * ratio / veh.driveline_efficiency, rel=1e-9)
    down = operating_points(veh, trace_from_arrays(t, 16.0 - 1.5 * t))
    v = 16.0 - 1.5 * t
    F = veh.rolling_resistance * veh.mass * STANDARD_GRAVITY + \
        0.5 * veh.air_density * veh.drag_area * v ** 2 - veh.rotating_mass_factor * veh.mass * 1.5
    assert (F < 0).all()
    assert down.torque_Nm == pytest.approx(F * ratio * veh.driveline_efficiency, rel=1e-9)


def test_histogram_bookkeeping_on_wltc(cfg):
    """The histogram sums to 1 over the drive time, the kept bins' weights sum to 1, every
    condition lies inside its bin, driving + braking + standstill = 1 (1e-12: sums of the
    same time shares), and the mean torque and speed of each bin equal the time-weighted
    means of its samples computed here directly."""
    op = operating_points(cfg.vehicle, builtin_trace("wltp_class3b"))
    m = duty_map(op, 25.0, 1000.0, 0.005)
    assert m.histogram.sum() == pytest.approx(1.0, abs=1e-12)
    assert sum(m.weights()) == pytest.approx(1.0, abs=1e-12)
    assert sum(m.time_share.values()) == pytest.approx(1.0, abs=1e-12)
    assert 0.9 < m.kept_share <= 1.0
    drive = (op.torque_Nm > 0) & (op.speed_rpm > 0)
    for T, n, w in m.conditions:
        j = int(T // 25.0)
        k = int(n // 1000.0)
        inside = drive & (op.torque_Nm >= 25.0 * j) & (op.torque_Nm < 25.0 * (j + 1)) & \
            (op.speed_rpm >= 1000.0 * k) & (op.speed_rpm < 1000.0 * (k + 1))
        dt = op.dt_s[inside]
        assert pytest.approx(np.sum(dt * op.torque_Nm[inside]) / dt.sum(), rel=1e-12) == T
        assert n == pytest.approx(np.sum(dt * op.speed_rpm[inside]) / dt.sum(), rel=1e-12)
        assert w == pytest.approx(dt.sum() / m.drive_time_s / m.kept_share, rel=1e-12)
    loose = duty_map(op, 25.0, 1000.0, 0.0)
    assert loose.kept_share == pytest.approx(1.0) and len(loose.conditions) > len(m.conditions)


@pytest.fixture(scope="module")
def dctx(cfg):
    """The duty-cycle context of WLTC on the LTCA provider."""
    return duty_context(EvaluationContext.from_config(cfg), duty_cycle_map(cfg))


def test_duty_context_fits_the_tvms_over_the_maps_torque_range(cfg, dctx):
    """The duty context's three-load fit spans the map's torques (lowest, geometric mean,
    highest: no extrapolation inside the map), shares the compliance, and its stiffness
    is positive at every condition for the largest modification of the GA box; a given
    ``duty_cycle.fit_loads_Nm`` is used as given. Exact comparisons (same numbers)."""
    dm = duty_cycle_map(cfg)
    T = [c[0] for c in dm.conditions]
    lo, mid, hi = dctx.cfg.ltca.fit_loads
    assert (lo, hi) == (min(T), max(T)) and mid == pytest.approx(math.sqrt(lo * hi))
    assert dctx.pair.compliance is not None
    big = PhysicalModification(*(b[1] for b in (cfg.modification.tip_relief_bounds,
                                                cfg.modification.crown_bounds)))
    for k in dctx.provider.curves(dctx.modification(big), dctx.torques):
        assert (k > 0).all()
    fixed = config_with(cfg, {"duty_cycle": {"fit_loads_Nm": [20.0, 80.0, 10.0]}})
    d2 = duty_context(EvaluationContext.from_config(
        fixed, pair=GearPair(fixed, dctx.geo, dctx.pair.compliance)), dm)
    assert d2.cfg.ltca.fit_loads == (10.0, 20.0, 80.0)
    with pytest.raises(GearTwinError, match="duty_cycle.fit_loads_Nm"):
        config_with(cfg, {"duty_cycle": {"fit_loads_Nm": [20.0, 20.0, 10.0]}})


def test_duty_objective_is_the_weighted_sum_of_the_per_condition_dynamics(cfg, dctx):
    """Eq. 34 over the map equals Σ w_i X_i with each X_i from ``DynamicModel.rms_accel``
    at that torque and speed (the dynamics called directly, not through ``evaluate``);
    1e-12 relative. The GA over the map runs on exactly the map's conditions."""
    dm = duty_cycle_map(cfg)
    mod = Modification(7.45e-3, 2.54e-3)
    ev = evaluate_duty_cycle(dctx, mod)
    by_hand = 0.0
    for T, n, w in dm.conditions:
        k = dctx.provider.curves(mod, [T])[0]
        by_hand += w * dctx.model.rms_accel(k, T, n)
    assert ev.objective == pytest.approx(by_hand, rel=1e-12)
    res = optimize_duty_cycle(dctx, population=4, generations=1, seed=3, progress=False)
    assert res.best.conditions == duty_conditions(dm)
    assert res.objective == pytest.approx(evaluate_duty_cycle(
        dctx, Modification(res.best.a, res.best.b)).objective, rel=1e-12)


def test_duty_objective_uncertainty_parts_by_independent_paths(cfg, dctx):
    """The fit part of the uncertainty is the objective minus Σ w_i X_i with the stiffness
    of a direct LTCA at each condition torque (``GearPair.ltca`` + ``rms_accel``, called
    here, 1e-10); the binning part is the half-width map minus the default map through
    one fit spanning the finer map (1e-10); u = sqrt(δ_fit² + δ_bin²). The finer map has
    about 4× the bins and covers at least as much drive time."""
    op = duty_cycle_points(cfg)
    dm = duty_cycle_map(cfg, points=op)
    fine = finer_map(cfg, dm, op)
    assert len(fine.conditions) > 2 * len(dm.conditions)
    assert fine.kept_share >= dm.kept_share
    mod = Modification(7.45e-3, 2.54e-3)
    d = duty_objective(dctx, mod, fine)
    direct = 0.0
    for (T, n, w), r in zip(dm.conditions, dctx.pair.ltca(mod, [c[0] for c in dm.conditions])):
        direct += w * dctx.model.rms_accel(r.stiffness, T, n)
    assert d.direct_ltca == pytest.approx(direct, rel=1e-10)
    assert d.fit_error == pytest.approx(d.objective - direct, rel=1e-10)
    fctx = duty_context(dctx, fine)
    assert d.binning_error == pytest.approx(
        evaluate(mod, fctx).objective - evaluate(mod, fctx.with_conditions(dctx.conditions))
        .objective, rel=1e-10)
    assert d.uncertainty == pytest.approx(math.hypot(d.fit_error, d.binning_error))
    assert 0 < d.uncertainty < 0.2 * d.objective


def test_x_map_masks_the_points_beyond_the_motor_power(cfg):
    """X over the motor envelope: NaN exactly where T·ω > P_max, finite and > 0 elsewhere,
    and equal to the objective's single-condition value at a grid point (1e-12)."""
    ctx = EvaluationContext.from_config(cfg, provider=SyntheticProvider())
    T, n = envelope_grid(cfg.vehicle, 6, 5)
    xm = x_map(ctx, (0.0, 0.0), T, n, cfg.vehicle)
    Tm, nm = map_grid(duty_cycle_map(cfg), cfg.vehicle)
    assert nm[-1] <= cfg.vehicle.motor_max_speed_rpm and len(Tm) >= 5
    beyond = np.outer(T, n * RPM) > cfg.vehicle.motor_max_power
    assert beyond.any() and np.isnan(xm.rms[beyond]).all()
    assert (xm.rms[~beyond] > 0).all()
    k = ctx.provider.curves(Modification(0, 0), [T[1]])[0]
    assert xm.rms[1, 2] == pytest.approx(ctx.model.rms_accel(k, T[1], n[2]), rel=1e-12)


BAD_TRACES = [
    ("time_s,speed_km_h\n0,0\n1,5\n2,-3\n3,4\n", "row 3 (line 4): negative speed"),
    ("time_s,speed_km_h\n0,0\n1,nan\n2,3\n", "row 2 (line 3): speed is not a finite number"),
    ("# c\ntime_s,speed_km_h\n0,0\n1,5\n1,6\n3,4\n",
     "row 3 (line 5): time does not increase (non-monotonic time)"),
    ("time_s,speed_km_h\n0,0\n1,abc\n", "row 2 (line 3): not a number"),
    ("t,v\n0,0\n", "needs a time column"),
]


@pytest.mark.parametrize("text, message", BAD_TRACES)
def test_bad_traces_name_the_cause_and_the_first_bad_row(text, message):
    """A NaN, a negative speed, a time that does not increase, a non-number or a missing
    column: DataError naming the cause and the first bad row (data row and file line)."""
    with pytest.raises(DataError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse_trace_csv(text, source="x.csv")


def test_a_vehicle_the_motor_cannot_drive_is_refused_at_the_first_row(cfg):
    """A 40 t vehicle on WLTC: the error names the motor torque limit's config key and the
    first row whose torque, computed here by hand (road load + inertia with the central
    difference of 1 Hz data), exceeds 400 N·m; the same for the power and speed limits."""
    heavy = config_with(cfg, {"vehicle": {"mass_kg": 40000.0}})
    veh, tr = heavy.vehicle, builtin_trace("wltp_class3b")
    v = tr.speed_m_s
    a = np.gradient(v, tr.time_s, edge_order=2)
    F = veh.rolling_resistance * veh.mass * STANDARD_GRAVITY * (v > 0) + \
        0.5 * veh.air_density * veh.drag_area * v ** 2 + veh.rotating_mass_factor * veh.mass * a
    T = F * veh.wheel_radius / (veh.overall_ratio * veh.driveline_efficiency)
    first = int(np.flatnonzero(T > 400.0)[0])
    with pytest.raises(GearTwinError, match=rf"at row {first + 1} \(time {first} s.*"
                                            r"vehicle.motor_max_torque_Nm = 400"):
        operating_points(veh, tr)
    weak = config_with(cfg, {"vehicle": {"motor_max_power_kW": 20.0}})
    with pytest.raises(GearTwinError, match="vehicle.motor_max_power_kW = 20"):
        operating_points(weak.vehicle, builtin_trace("wltp_class3b"))
    slow = config_with(cfg, {"vehicle": {"motor_max_speed_rpm": 5000.0}})
    with pytest.raises(GearTwinError, match="vehicle.motor_max_speed_rpm = 5000"):
        operating_points(slow.vehicle, builtin_trace("wltp_class3b"))


def test_config_sections_are_validated(cfg):
    """A bad ``vehicle`` or ``duty_cycle`` value is a ConfigError naming the dotted key."""
    with pytest.raises(GearTwinError, match=r"vehicle.mass_kg = -1"):
        config_with(cfg, {"vehicle": {"mass_kg": -1}})
    with pytest.raises(GearTwinError, match=r"duty_cycle.torque_bin_Nm = 0"):
        config_with(cfg, {"duty_cycle": {"torque_bin_Nm": 0}})
    with pytest.raises(GearTwinError, match=r"vehicle.colour: unknown key"):
        config_with(cfg, {"vehicle": {"colour": "red"}})
    assert cfg.vehicle.wheel_radius == pytest.approx(0.34)
    assert cfg.vehicle.motor_max_power == pytest.approx(150e3)


def test_cli_duty_cycle(tmp_path):
    """``gear-twin duty-cycle`` on WLTC and on a CSV: JSON with the map, the objective per
    design, the GA optimum and the plots; bad traces and an undrivable vehicle are one
    line naming the cause and the row, exit 2."""
    r = run_cli(["duty-cycle", "--json", "--optimize", "--pop", "4", "--generations", "1",
                 "--workers", "1", "--quiet", "--no-uncertainty",
                 "--plot", str(tmp_path / "dc")])
    assert r.rc == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["operating_points"]["trace"]["distance_km"] == pytest.approx(23.27, rel=5e-3)
    assert sum(c["weight"] for c in d["map"]["conditions"]) == pytest.approx(1.0)
    assert [e["name"] for e in d["designs"]][:2] == ["unmodified", "scheme1"]
    assert d["optimum"]["conditions"] == d["map"]["conditions"]
    assert all(Path(p).stat().st_size > 0 for p in d["plots"])
    csv = tmp_path / "cruise.csv"
    csv.write_text("time_s,speed_km_h\n" + "".join(f"{t},{min(5 * t, 60)}\n"
                                                   for t in range(40)))
    r = run_cli(["duty-cycle", "--trace", str(csv), "--min-weight", "0", "--quiet"])
    assert r.rc == 0, r.stderr
    assert "working conditions" in r.stdout and "± " in r.stdout
    own = tmp_path / "own.yaml"          # a config's trace is relative to the config file
    own.write_text("duty_cycle:\n  trace: cruise.csv\n  min_weight: 0.0\n")
    r = run_cli(["duty-cycle", "--config", str(own), "--json", "--no-uncertainty"])
    assert r.rc == 0, r.stderr
    assert json.loads(r.stdout)["operating_points"]["trace"]["name"] == "cruise"
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,speed_km_h\n0,0\n1,5\n0.5,6\n")
    assert_one_line_error(run_cli(["duty-cycle", "--trace", str(bad)]),
                          "row 3 (line 4)", "non-monotonic time")
    heavy = tmp_path / "heavy.yaml"
    heavy.write_text("vehicle:\n  mass_kg: 40000.0\n")
    assert_one_line_error(run_cli(["duty-cycle", "--config", str(heavy)]),
                          "vehicle cannot follow", "motor_max_torque_Nm", "row ")
    assert_one_line_error(run_cli(["duty-cycle", "--torque-bin-nm", "-1"]),
                          "--torque-bin-nm")
    assert_one_line_error(run_cli(["duty-cycle", "--trace", "nope"]), "--trace")
    assert not math.isnan(d["designs"][0]["objective_m_s2"])


def test_report_sections_of_the_working_map(cfg, tmp_path):
    """Sections 15-17 on a quick ReportBuilder: the modes, run-up, Campbell, histogram and
    heat-map figures are written as PNGs, the page carries the duty objective of the
    unmodified pair as computed here through the core (4 significant digits, the table's
    format), and report numbers hold the run-ups."""
    from gear_twin.report.builder import ReportBuilder
    from gear_twin.report.html import format_number
    from gear_twin.report.sections import duty_cycle as sec_duty
    from gear_twin.report.sections import modes as sec_modes
    from gear_twin.report.sections import run_up as sec_run_up
    from gear_twin.report.sections.schemes import scheme_set

    b = ReportBuilder(cfg, tmp_path, True, None)
    b.schemes = scheme_set(cfg, [])
    for sec in (sec_modes, sec_run_up, sec_duty):
        sec.add_section(b)
    assert [s[0] for s in b.sections] == ["modes", "runup", "duty"]
    for name in ("modes", "runup_unmodified", "runup_paper_scheme4", "campbell_paper_scheme4",
                 "duty_histogram", "duty_xmap_paper_scheme4"):
        assert Path(b.figures[name]).read_bytes()[:4] == b"\x89PNG", name
    html = "".join(s[2] for s in b.sections)
    dctx = duty_context(b.ctx, duty_cycle_map(cfg))
    x0 = evaluate_duty_cycle(dctx, Modification(0.0, 0.0)).objective
    assert f"<td>{format_number(x0, 4)}</td>" in html
    assert len(b.numbers["run_up"]["run_ups"]["unmodified"]) == 3


def test_a_trace_without_drive_or_with_too_coarse_a_threshold_is_refused(cfg):
    """A trace that never needs drive torque (standing still) and a ``min_weight`` that
    no bin reaches are GearTwinErrors naming the trace / the quantity."""
    still = operating_points(cfg.vehicle, trace_from_arrays([0, 1, 2], [0, 0, 0], "still"))
    with pytest.raises(GearTwinError, match="speed trace still: no driving sample"):
        duty_map(still, 25.0, 1000.0)
    op = operating_points(cfg.vehicle, builtin_trace("wltp_class3b"))
    with pytest.raises(GearTwinError, match="min_weight = 0.9: no bin"):
        duty_map(op, 25.0, 1000.0, 0.9)
    with pytest.raises(GearTwinError, match="speed_bin_rpm = 0.0"):
        duty_map(op, 25.0, 0.0)
