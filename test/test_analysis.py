"""Bag analysis (gear_twin.analysis.analyze, gear-twin analyze).

Tolerances:
* order amplitudes 1 % (issue 6); the synthetic signals are noise-free, so a correct
  estimator is far better (the least-squares fit is exact to rounding; the FFT of a
  cubic-spline resampling of 40 samples per mesh cycle is within ~1e-4 relative);
* RMS of a sampled sine over whole mesh periods: 1e-3 relative (discrete sampling);
* segment values: the drive values are exact plateaus, so medians are exact.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from gear_twin.io.bag.messages import diagnostic_array, joint_state, seconds_to_ns, typestore
from gear_twin.io.bag.writer import BagWriter
from gear_twin.analysis.analyze import analyze_bag
from gear_twin.analysis.rms import rms_over_mesh_periods
from gear_twin.analysis.segments import detect_segments
from gear_twin.core.lte.angles import lte_from_gratings
from gear_twin.core.lte.orders import order_amplitudes, pinion_order_spectrum
from gear_twin.core.lte.window import analyze_lte
from gear_twin.io.bag.contract import Drive, StatusMessage
from gear_twin.units import ARCSEC_PER_RAD
from gear_twin.errors import DataError
from reliability_helpers import run_cli

Z1, Z2 = 22, 59
# (order per pinion revolution, amplitude arcsec, phase rad)
KNOWN = [(22.0, 3.10, 0.3), (44.0, 0.62, 1.9), (66.0, 0.21, -2.0),
         (1.0, 0.45, 0.7), (2.0, 0.12, 0.1), (Z1 / Z2, 0.80, -1.2)]


def synthetic(revs=8.0, per_mesh=40, jitter=0.3, seed=1):
    """Non-uniformly sampled pinion angle and an LTE with the KNOWN orders."""
    rng = np.random.default_rng(seed)
    n = int(revs * Z1 * per_mesh)
    step = 2 * math.pi * revs / n
    theta = np.arange(n + 1) * step + rng.uniform(-jitter, jitter, n + 1) * step
    theta[0], theta[-1] = 0.0, 2 * math.pi * revs      # exactly `revs` revolutions
    x = sum(a * np.cos(o * theta - p) for o, a, p in KNOWN) - 12.0
    return theta, x


def test_order_amplitudes_least_squares_recover_known_orders():
    theta, x = synthetic()
    amp, ph = order_amplitudes(theta, x, [o for o, _a, _p in KNOWN])
    for (o, a, p), got, gp in zip(KNOWN, amp, ph):
        assert got == pytest.approx(a, rel=0.01), o
        assert math.remainder(gp - p, 2 * math.pi) == pytest.approx(0.0, abs=0.01)


def test_fft_order_spectrum_recovers_integer_orders():
    theta, x = synthetic()
    sp = pinion_order_spectrum(theta, x, (Z1, Z2))
    assert sp.periods == 8 and sp.period == pytest.approx(2 * math.pi)
    for o, a, _p in KNOWN:
        if float(o).is_integer():
            assert sp.at(o) == pytest.approx(a, rel=0.01), o
    # nothing else of size: the largest bin away from the known orders is tiny
    # (the gear order 0.373 is not on a bin of 8 pinion revolutions: skip its skirt)
    keep = (sp.order > 3) & ~np.isin(np.round(sp.order, 6), [22, 44, 66])
    assert sp.amplitude[keep].max() < 0.01


def test_analyze_lte_reports_named_orders_and_ptp():
    theta, x = synthetic(revs=6.0)
    pinion = 0.5 + theta                              # any start angle
    gear = 2.0 + theta * Z1 / Z2 + x / ARCSEC_PER_RAD
    t = theta / (14 * 2 * math.pi / 60)
    r = analyze_lte(t, pinion, gear, (Z1, Z2), base_radius_gear=0.0533)
    got = {o["name"]: o["amplitude_arcsec"] for o in r["orders"]}
    assert got["mesh x1"] == pytest.approx(3.10, rel=0.01)
    assert got["mesh x3"] == pytest.approx(0.21, rel=0.01)
    assert got["gear 1/rev"] == pytest.approx(0.80, rel=0.01)
    assert got["pinion 1/rev"] == pytest.approx(0.45, rel=0.01)
    assert r["mesh_order_amplitudes_fft_arcsec"][0] == pytest.approx(3.10, rel=0.01)
    # ptp of the synchronous average = ptp of the mesh-periodic part alone
    phase = np.linspace(0, 2 * math.pi / Z1, 20001)
    mesh_only = sum(a * np.cos(o * phase - p) for o, a, p in KNOWN[:3])
    assert r["ptp_sync_average_arcsec"] == pytest.approx(np.ptp(mesh_only), rel=0.01)
    assert r["ptp_um"] == pytest.approx(r["ptp_arcsec"] / ARCSEC_PER_RAD * 0.0533e6)
    assert r["ptp_mesh_cycle_arcsec"]["n"] == 6 * Z1


def test_lte_sign_convention_and_ratio_check():
    theta = np.linspace(0, 4 * math.pi, 5000)
    x = 2.0 * np.cos(Z1 * theta)
    gear = theta * Z1 / Z2 + x / ARCSEC_PER_RAD
    th1, d1 = lte_from_gratings(theta, gear, (Z1, Z2))
    th2, d2 = lte_from_gratings(-theta, -gear, (Z1, Z2))     # both counted negative
    np.testing.assert_allclose(d1, d2, atol=1e-15)
    np.testing.assert_allclose(th1, th2)
    with pytest.raises(DataError, match="contradicts z1/z2"):
        lte_from_gratings(theta, gear, (20, 59))
    with pytest.raises(DataError, match="contradicts z1/z2"):
        lte_from_gratings(theta, np.radians(gear), (Z1, Z2))   # a unit slip
    with pytest.raises(DataError, match="at least one mesh cycle"):
        lte_from_gratings(theta[:100], gear[:100], (Z1, Z2))


def test_rms_over_whole_mesh_periods():
    w = 5000 * 2 * math.pi / 60
    fm = Z1 * w / (2 * math.pi)
    t = np.arange(0, 0.0123, 1 / (64 * fm))
    a = 7.0 * np.sin(2 * math.pi * fm * t + 0.3)
    r = rms_over_mesh_periods(t, a, w, Z1)
    assert r["rms"] == pytest.approx(7.0 / math.sqrt(2), rel=1e-3)
    assert r["mesh_periods"] == math.floor(0.0123 * fm - 1e-9) or r["mesh_periods"] > 0


def _drive_program():
    """Ramps and dwells: 3 loads at 14 rpm, then a speed change, then a scheme change."""
    t, tq, w = [], [], []
    now = 0.0
    dt = 0.01
    w14 = 14 * 2 * math.pi / 60
    for (a, b, wa, wb, dwell) in [(100, 100, w14, w14, 10.0), (100, 300, w14, w14, 1.0),
                                  (300, 300, w14, w14, 10.0), (300, 400, w14, w14, 0.5),
                                  (400, 400, w14, w14, 10.0), (400, 400, w14, 2 * w14, 1.0),
                                  (400, 400, 2 * w14, 2 * w14, 20.0)]:
        n = int(round(dwell / dt))
        for k in range(n):
            f = k / n
            t.append(now)
            tq.append(a + (b - a) * f)
            w.append(wa + (wb - wa) * f)
            now += dt
    t, tq, w = map(np.asarray, (t, tq, w))
    return Drive(t, w, w * Z1 / Z2, tq, tq * Z2 / Z1)


def test_segments_from_drive_plateaus_and_scheme_changes():
    d = _drive_program()
    segs = detect_segments(d, (d.t[0], d.t[-1]), z1=Z1)
    assert [round(s.torque_Nm) for s in segs] == [100, 300, 400, 400]
    assert [round(s.speed_rpm) for s in segs] == [14, 14, 14, 28]
    assert segs[0].duration == pytest.approx(10.0, abs=0.05)
    # a scheme change (status topic) inside the last plateau splits it
    status = [StatusMessage(0.0, "/optimizer/status", (("opt", {"scheme": "scheme1"}),)),
              StatusMessage(42.5, "/optimizer/status", (("opt", {"scheme": "scheme4"}),))]
    segs = detect_segments(d, (d.t[0], d.t[-1]), status, z1=Z1)
    assert [s.scheme for s in segs] == ["scheme1"] * 4 + ["scheme4"]
    assert segs[-1].t_start == pytest.approx(42.5, abs=0.011)


def _sweep_bag(path):
    """A twin-like sweep: 3 loads at 5000 rpm with gratings, LOA acceleration and status."""
    w = 5000 * 2 * math.pi / 60
    fm = Z1 * w / (2 * math.pi)
    rate = 48 * fm
    loads = [(100.0, 5.0, 2.0), (250.0, 3.0, 4.0), (400.0, 9.0, 6.0)]   # N m, RMS, LTE amp
    dwell = 0.05
    with BagWriter(path) as wr:
        for topic, mt in (("/rig/gratings", "sensor_msgs/msg/JointState"),
                          ("/rig/drive", "sensor_msgs/msg/JointState"),
                          ("/rig/loa_accel", "geometry_msgs/msg/AccelStamped"),
                          ("/rig/dynamics/status", "diagnostic_msgs/msg/DiagnosticArray")):
            wr.add_topic(topic, mt)
        Accel = typestore().types["geometry_msgs/msg/AccelStamped"]
        T = typestore().types
        i = 0
        for k, (load, rms, amp) in enumerate(loads):
            ns0 = seconds_to_ns(k * dwell)
            wr.write_message("/rig/dynamics/status", ns0, diagnostic_array(
                ns0, [{"name": "gear_dynamics", "values": {"scheme": "scheme4",
                                                           "torque_Nm": load}}]))
            for j in range(int(dwell * rate)):
                tt = i / rate
                ns = seconds_to_ns(tt)
                th = w * tt
                if j % 8 == 0:
                    wr.write_message("/rig/drive", ns, joint_state(
                        ns, ("input", "output"), velocity=(w, w * Z1 / Z2),
                        effort=(load, load * Z2 / Z1)))
                delta = amp * np.cos(Z1 * th) / ARCSEC_PER_RAD
                wr.write_message("/rig/gratings", ns, joint_state(
                    ns, ("pinion", "gear"), position=(th, th * Z1 / Z2 + delta)))
                acc = rms * math.sqrt(2) * math.sin(Z1 * th + 0.2)
                msg = Accel(header=joint_state(ns, ()).header,
                            accel=T["geometry_msgs/msg/Accel"](
                                linear=T["geometry_msgs/msg/Vector3"](x=acc, y=0.0, z=0.0),
                                angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)))
                wr.write_message("/rig/loa_accel", ns, msg)
                i += 1
    return loads


def test_analyze_sweep_bag_per_segment(tmp_path):
    loads = _sweep_bag(tmp_path / "sweep")
    r = analyze_bag(tmp_path / "sweep", settle=0.2)
    assert r["topics"]["/rig/gratings"] > 0
    segs = r["segments"]
    assert len(segs) == 3
    for s, (load, rms, amp) in zip(segs, loads):
        assert s["torque_Nm"] == pytest.approx(load)
        assert s["speed_rpm"] == pytest.approx(5000.0)
        assert s["scheme"] == "scheme4"
        assert s["rms_accel_m_s2"] == pytest.approx(rms, rel=1e-3)
        assert s["lte"]["ptp_arcsec"] == pytest.approx(2 * amp, rel=0.01)
        assert s["status"]["/rig/dynamics/status:gear_dynamics"]["torque_Nm"] == str(load)


def test_cli_analyze_json_and_errors(tmp_path):
    _sweep_bag(tmp_path / "sweep")
    r = subprocess.run([sys.executable, "-m", "gear_twin.cli.main", "analyze",
                        str(tmp_path / "sweep"), "--json", "--spectrum", "--plot",
                        str(tmp_path / "a.png")], capture_output=True, text=True, timeout=90)
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert len(data["segments"]) == 3 and "spectrum" in data["segments"][0]["lte"]
    assert (tmp_path / "a.png").stat().st_size > 10_000
    # the refusals in this process (reliability_helpers.run_cli, as the console script
    # runs main; test_reliability_cli.py::test_subprocess_and_in_process_agree checks that
    # it gives a real process's status and stderr): no interpreter start per case
    for bad in (tmp_path / "nothing", tmp_path):
        r = run_cli(["analyze", bad])
        assert r.rc == 2 and "Traceback" not in r.stderr, r.stderr
        assert r.error_lines[-1].startswith("gear-twin: error: "), r.stderr
