"""The twin's run-up: the drive-line plant, the ROS run-up scenario, and
the order tracking of its recording against the core.

The reference is the core's periodic steady state of the same drive-line model at each
window's speeds and mean mesh torque (:func:`gear_twin.analysis.order_tracking.
reference_orders`, the harmonic balance per speed — what the core run-up computes).
Judged: mesh orders 1-8 of ÿ in windows of 8 pinion revolutions above 2000 rpm. Two
numbers: the orders of at least 10 % of their window's largest agree within 2 % (the
issue's bound) in >= 95 % of the cases (measured 99.0 % for the 2 s ramp: small orders
next to an anti-resonance, where the CF4 step error of 0.1-1.3 % at constant speed is
relatively larger), and every difference is a small share of the window's largest order
amplitude: <= 6 % for the 2 s ramp (measured 2.5 % on the fixed contact grid, 4.97 %
with the rolling cells and the refitted compliance, which move the mesh modes: the
largest difference sits where an order crosses a mesh mode while the ramp sweeps 800 rpm
per window — the sweep-rate effect a steady-state reference does not have, so its size
depends on where the crossing falls in a window), <= 2 % for the 10 s ramp (measured 0.58 %,
99.4 % of the large orders within 2 %; 1.0 % and 98.8 % for the 2 s ramp before the
slice model's FE calibration moved the mesh modes).
"""
from __future__ import annotations

import numpy as np
import pytest

from gear_twin.config.loader import load_config
from gear_twin.core.dynamics.stiffness import synthetic_stiffness
from gear_twin.core.rig.driveline_plant import RUNUP_CHANNELS, DriveLinePlant
from gear_twin.units import rpm_to_rad_s

ros = pytest.mark.ros


def _judge(ru: dict, min_rpm: float = 2000.0, lte: bool = False) -> tuple[float, float]:
    """(fraction of the large orders within 2 %, largest difference / window's largest)."""
    key, ref_key = ("lte_arcsec", "core_lte_arcsec") if lte else \
        ("acceleration_m_s2", "core_acceleration_m_s2")
    sp = np.array(ru[key]["speed_rpm"])
    a = np.array(ru[key]["amplitudes"])[sp >= min_rpm]
    ref = np.array(ru[ref_key])[sp >= min_rpm]
    top = ref.max(axis=1, keepdims=True)
    big = ref >= 0.1 * top
    return (float(np.mean(np.abs(a[big] / ref[big] - 1) < 0.02)),
            float(np.max(np.abs(a - ref) / top)))


def test_plant_velocities_come_from_the_model():
    """The drive-line plant's speeds are states of the model: at a constant set-point they
    settle on it (1e-4) and carry the vibration (the pinion speed differs from the motor's
    by the couplings' and the mesh's twist rate, not zero); a block has one row per step
    and one column per channel."""
    p = DriveLinePlant(load_config(), "scheme4", 250.0, curve=synthetic_stiffness(48))
    w = rpm_to_rad_s(3000.0)
    p.stepper.state = p.dlm.static_state(250.0, p.stepper.ks.mean, speed_rad_s=w)
    out = p.advance(16384, w, 250.0 * p.model.ratio)
    assert p.block(out).shape == (16384, len(RUNUP_CHANNELS))
    assert np.mean(out["motor_speed_rad_s"][-4096:]) == pytest.approx(w, rel=1e-4)
    assert np.std(out["pinion_speed_rad_s"] - out["motor_speed_rad_s"]) > 0.0
    assert np.all(np.diff(out["pinion_grating_rad"]) > 0)


def _run(tmp_path, duration_s: float):
    from gear_twin.analysis.analyze import analyze_bag
    from gear_twin.io.bag.reader import bag_counts
    from gear_twin.nodes.rig import run_scenario

    res = run_scenario("run-up", out=tmp_path / "runup", runup_duration_s=duration_s)
    assert res.ok, res.error
    assert res.lost == {}, res.lost
    assert {t: n for t, n in bag_counts(res.bag).items() if n} == res.published
    assert res.sim_s == pytest.approx(duration_s, abs=1e-4)
    row = res.rows[0]
    assert row["samples"] == round(duration_s * row["sample_rate_Hz"])
    ru = analyze_bag(res.bag)["run_up"]
    return res, ru


@ros
def test_run_up_on_the_graph_matches_the_core(tmp_path, capfd):
    """0 -> 8000 rpm in 2 s simulated at 250 N m (scheme 4): nothing lost (bag counts =
    published), every sample recorded, and the recorded order amplitudes agree with the
    core (module docstring)."""
    res, ru = _run(tmp_path, 2.0)
    within, worst = _judge(ru)
    assert within >= 0.95 and worst <= 0.06, (within, worst)
    assert ru["run"]["final_speed_rpm"] > 7500.0
    # the LTE from the gratings (Eq. 36): the same orders against the core's δ harmonics,
    # looser — the LTE weights the ramp-excited torsional modes of the drive line (100.6,
    # 741.8 Hz) more than ÿ: measured 88.6 % of the large orders within 2 %, every
    # difference <= 4.7 % of the window's largest (the same with the true angles)
    within, worst = _judge(ru, lte=True)
    assert within >= 0.8 and worst <= 0.06, (within, worst)
    # `gear-twin analyze` (the command a user runs) shows the same run-up table
    import json

    from gear_twin.cli.main import main
    capfd.readouterr()
    assert main(["analyze", str(res.bag), "--json"]) == 0
    assert json.loads(capfd.readouterr().out)["run_up"]["agreement"] == ru["agreement"]


@ros
@pytest.mark.slow
def test_ten_second_run_up_on_the_graph(tmp_path, capfd):
    """The issue's case: 0 -> 8000 rpm in 10 s simulated; nothing lost and the orders
    agree as above (measured: 99.4 % of the large orders within 2 %, every difference
    <= 0.58 % of the window's largest). Its real-time factor is printed,
    not asserted (docs/drive-line.md has the measured figures)."""
    res, ru = _run(tmp_path, 10.0)
    within, worst = _judge(ru)
    with capfd.disabled():
        print(f"\nrun-up 10 s: real-time factor {res.real_time_factor:.2f}, "
              f"{sum(res.recorded.values())} messages, large orders within 2 %: "
              f"{100 * within:.1f} %, worst {100 * worst:.2f} % of the window's largest")
    assert within >= 0.95 and worst <= 0.02, (within, worst)
    within, worst = _judge(ru, lte=True)
    assert within >= 0.8 and worst <= 0.06, (within, worst)


def test_run_up_command_refuses_bad_input_in_one_line(tmp_path, capsys):
    """`gear-twin rig --scenario run-up` with a bad duration or speed: exit 2 and one line
    naming the option, before any graph starts (no bag written)."""
    from gear_twin.cli.main import main

    assert main(["rig", "--scenario", "run-up", "--duration", "-1",
                 "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["gear-twin: error: --duration -1.0: must be > 0"]
    assert main(["rig", "--scenario", "run-up", "--speeds-rpm", "9000",
                 "--out", str(tmp_path / "b")]) == 2
    assert "error: --speeds-rpm 9000 rpm: must be in (0, 8500]" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
