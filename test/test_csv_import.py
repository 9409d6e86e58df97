"""CSV grating logs in and out of bags (gear_twin.io.csv_import, gear-twin import-csv).

Tolerances:
* round trip ptp 0.01″ (issue 6): the CSV keeps angles to 1e-8 deg = 3.6e-5″ and the bag
  float64, so the only difference the pipeline may make is bookkeeping (the window, the
  mesh-cycle boundaries, units); a unit or sign slip would be ≥ 0.1″.
* design amplitudes 1 % (mesh order): the example has 0.05″ (1 σ) grating noise over
  8621 samples, which moves a least-squares amplitude by ~0.001″ — 1 % of 3.4″ is 0.034″.
"""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gear_twin.analysis.analyze import analyze_bag
from gear_twin.io.csv_import import read_csv
from gear_twin.io.measured_bag import export_csv, write_bag
from gear_twin.errors import DataError
from reliability_helpers import run_cli

DATA = Path(__file__).parent / "data"
EXAMPLE = DATA / "measured_lte_example.csv"
AS = 180.0 / math.pi * 3600.0


def direct_ptp_per_mesh(t, p_deg, g_deg, z1=22, z2=59, skip=0.1):
    """Eq. 36 and the mean per-mesh-cycle ptp, computed here from the raw columns
    (independent of gear_twin.analysis.analyze / gear_twin.core.lte.estimator)."""
    i0 = int(np.searchsorted(t, t[0] + skip * (t[-1] - t[0])))
    p = np.radians(p_deg[i0:])
    g = np.radians(g_deg[i0:])
    d1, d2 = p - p[0], g - g[0]
    d1, d2 = d1 * np.sign(d1[-1]), d2 * np.sign(d2[-1])
    delta = (d2 - d1 * z1 / z2) * AS
    cyc = np.floor(d1 * z1 / (2 * np.pi) + 1e-9).astype(int)
    n = int(np.floor(d1[-1] * z1 / (2 * np.pi) + 1e-9))
    return float(np.mean([np.ptp(delta[cyc == k]) for k in range(n)]))


def test_example_file_parses_with_header_units_and_teeth():
    log = read_csv(EXAMPLE)
    raw = np.loadtxt(EXAMPLE, delimiter=",", comments="#", skiprows=8)
    assert log.n == raw.shape[0] == 8621
    assert log.teeth == (22, 59)
    assert dict(log.units) == {"time": "s", "pinion": "deg", "gear": "deg",
                               "torque": "N*m", "speed": "rpm"}
    np.testing.assert_allclose(log.pinion_rad, np.radians(raw[:, 1]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(log.speed_rad_s, raw[:, 4] * 2 * np.pi / 60, rtol=1e-15)
    assert log.sample_rate_hz == pytest.approx(250.0)
    assert EXAMPLE.stat().st_size < 1_000_000


def test_example_round_trip_reproduces_ptp(tmp_path):
    """CSV → bag → analysis gives the ptp computed directly from the CSV (0.01″), and
    the recovered mesh orders match the generator's design amplitudes (1 %)."""
    raw = np.loadtxt(EXAMPLE, delimiter=",", comments="#", skiprows=8)
    direct = direct_ptp_per_mesh(raw[:, 0], raw[:, 1], raw[:, 2])
    bag = tmp_path / "measured"
    write_bag(read_csv(EXAMPLE), bag)
    res = analyze_bag(bag, settle=0.1)
    assert len(res["segments"]) == 1
    seg = res["segments"][0]
    assert seg["torque_Nm"] == pytest.approx(100.0, abs=0.5)
    assert seg["speed_rpm"] == pytest.approx(14.0, abs=0.05)
    lte = seg["lte"]
    assert abs(lte["ptp_arcsec"] - direct) < 0.01, (lte["ptp_arcsec"], direct)
    assert 6.0 < lte["ptp_arcsec"] < 8.0          # "about 7 arcsec" by design
    design = [float(x) for x in read_csv(EXAMPLE).meta[
        "design_mesh_amplitudes_arcsec"].split()]
    amps = {o["name"]: o["amplitude_arcsec"] for o in lte["orders"]}
    for k, a in enumerate(design, start=1):
        assert amps[f"mesh x{k}"] == pytest.approx(a, rel=0.01 if k == 1 else 0.03)


def _simulated_bag(path: Path, seconds=6.0, rate=2000.0):
    """A twin-like recording: gratings at 2 kHz from the core grating model (±1″ class,
    noise, quantisation) on a known LTE, plus a drive topic with a load step."""
    from gear_twin.io.bag.messages import joint_state, seconds_to_ns
    from gear_twin.io.bag.writer import BagWriter
    from gear_twin.core.rig.grating import CircularGrating, GratingSpec

    z1, z2 = 22, 59
    t = np.arange(0.0, seconds, 1.0 / rate)
    w = 30.0 * 2 * np.pi / 60
    phi1 = w * t
    lte = (3.3 * np.cos(z1 * phi1) + 0.4 * np.sin(2 * z1 * phi1)) / AS
    phi2 = phi1 * z1 / z2 + lte
    m1 = CircularGrating(GratingSpec(seed=5), stream=0).measure(phi1)
    m2 = CircularGrating(GratingSpec(seed=5), stream=1).measure(phi2)
    with BagWriter(path) as w_:
        w_.add_topic("/rig/gratings", "sensor_msgs/msg/JointState")
        w_.add_topic("/rig/drive", "sensor_msgs/msg/JointState")
        for i, ti in enumerate(t):
            ns = seconds_to_ns(ti)
            if i % 20 == 0:
                tq = 100.0 if ti < seconds / 2 else 300.0
                w_.write_message("/rig/drive", ns, joint_state(
                    ns, ("input", "output"), velocity=(w, w * z1 / z2),
                    effort=(tq, tq * z2 / z1)))
            w_.write_message("/rig/gratings", ns, joint_state(
                ns, ("pinion", "gear"), position=(m1[i], m2[i])))
    return path


def test_simulated_run_exported_to_csv_round_trip(tmp_path):
    """A twin-format bag → CSV (export_csv) → bag (import) → same ptp per segment."""
    sim = _simulated_bag(tmp_path / "sim")
    csv = tmp_path / "sim.csv"
    info = export_csv(sim, csv)
    assert info["rows"] == 12000 and "torque" in info["columns"]
    back = tmp_path / "back"
    write_bag(read_csv(csv, teeth=(22, 59)), back)
    a = analyze_bag(sim, teeth=(22, 59))
    b = analyze_bag(back)
    assert len(a["segments"]) == len(b["segments"]) == 2
    for sa, sb in zip(a["segments"], b["segments"]):
        assert sb["torque_Nm"] == pytest.approx(sa["torque_Nm"])
        assert abs(sa["lte"]["ptp_arcsec"] - sb["lte"]["ptp_arcsec"]) < 0.01
        assert abs(sa["lte"]["ptp_sync_average_arcsec"] -
                   sb["lte"]["ptp_sync_average_arcsec"]) < 0.01
        # and the known LTE comes out (grating error ±1″ class, noise: 0.3″)
        assert sa["lte"]["ptp_sync_average_arcsec"] == pytest.approx(7.0, abs=0.3)


def _write(tmp_path, text, name="log.csv"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


GOOD_HEAD = "# units: time=s pinion=deg gear=deg\ntime,pinion,gear\n"


@pytest.mark.parametrize("body, expect", [
    (GOOD_HEAD + "0,0,0\n0.1,1,x7\n", ["line 4", "'gear'", "'x7' is not a number"]),
    (GOOD_HEAD + "0,0,0\n0.1,1\n", ["line 4", "2 fields, expected 3"]),
    (GOOD_HEAD + "0,0,0\n0.1,1,0.3\n0.1,2,0.7\n", ["line 5", "'time'", "does not increase"]),
    (GOOD_HEAD + "0,0,0\n0.1,nan,0.3\n", ["line 4", "'pinion'", "not a finite number"]),
    ("# units: time=s pinion=deg\ntime,pinion,gear\n0,0,0\n1,1,1\n",
     ["no unit for column 'gear'", "--angle-unit"]),
    ("# units: time=s pinion=furlong gear=deg\ntime,pinion,gear\n0,0,0\n1,1,1\n",
     ["line 1", "unknown angle unit 'furlong'"]),
    (GOOD_HEAD.replace("time,pinion,gear", "time,pinion,gear,temp") + "0,0,0,1\n",
     ["line 2", "column 4", "unknown column name 'temp'"]),
    ("# units: time=s pinion=deg\ntime,pinion\n0,0\n1,1\n", ["required column", "gear"]),
    ("# only a comment\n", ["no column-name line"]),
    (GOOD_HEAD + "0,0,0\n", ["1 data row"]),
    ("# teeth: 22\n" + GOOD_HEAD + "0,0,0\n1,1,1\n", ["line 1", "teeth"]),
    ("0,0,0\n1,1,1\n", ["line 1", "column names"]),
])
def test_bad_lines_name_line_and_column(tmp_path, body, expect):
    with pytest.raises(DataError) as err:
        read_csv(_write(tmp_path, body))
    msg = str(err.value)
    assert "\n" not in msg
    for part in expect:
        assert part in msg, msg


def test_unreadable_files(tmp_path):
    with pytest.raises(DataError, match="does not exist"):
        read_csv(tmp_path / "missing.csv")
    with pytest.raises(DataError, match="is a directory"):
        read_csv(tmp_path)
    p = tmp_path / "bin.csv"
    p.write_bytes(GOOD_HEAD.encode() + b"0,0,0\n\xff\xfe,1,1\n")
    with pytest.raises(DataError, match="line 4: not UTF-8"):
        read_csv(p)


def test_units_options_delimiters_aliases_and_wrapping(tmp_path):
    """Options override the header; ';', tab and blanks work; aliases map; angles logged
    modulo 360 deg are unwrapped; the gear counted negative gives the same LTE."""
    t = np.arange(0, 12.0, 0.004)          # 12 s: both shafts pass 360 deg
    p = 14 * 6 * t                         # deg, 14 rpm
    lte = 3.0 * np.cos(np.radians(22 * p))  # arcsec
    g = p * 22 / 59 + lte / 3600
    rows = "\n".join(f"{a * 1e3:.3f} {b:.9f} {c:.9f}" for a, b, c in zip(t, p, g))
    f1 = _write(tmp_path, "# units: time=s pinion=rad gear=rad\nt phi1 phi2\n" + rows,
                "blank.csv")
    log1 = read_csv(f1, time_unit="ms", angle_unit="deg", teeth=(22, 59))
    assert log1.units["time"] == "ms" and log1.units["pinion"] == "deg"
    np.testing.assert_allclose(log1.time_s, t, atol=1e-9)
    rows2 = "\n".join(f"{a:.6f};{b % 360:.9f};{-(c % 360):.9f}" for a, b, c in zip(t, p, g))
    f2 = _write(tmp_path, "# units: time=s pinion=deg gear=deg\ntime;pinion_angle;"
                          "gear_angle\n" + rows2, "semi.csv")
    log2 = read_csv(f2, teeth=(22, 59))
    assert log2.meta["import_notes"] == "pinion angle unwrapped; gear angle unwrapped"
    b1, b2 = tmp_path / "b1", tmp_path / "b2"
    write_bag(log1, b1)
    write_bag(log2, b2)
    r1 = analyze_bag(b1, settle=0.0)["segments"][0]["lte"]
    r2 = analyze_bag(b2, settle=0.0)["segments"][0]["lte"]
    assert r1["ptp_arcsec"] == pytest.approx(6.0, abs=0.01)
    assert r2["ptp_arcsec"] == pytest.approx(r1["ptp_arcsec"], abs=1e-3)


def test_cli_import_and_errors(tmp_path):
    out = tmp_path / "bag"
    cmd = [sys.executable, "-m", "gear_twin.cli.main", "import-csv", str(EXAMPLE), "--out",
           str(out), "--json"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    import json
    data = json.loads(r.stdout)
    assert data["messages"]["/rig/gratings"] == 8621 and data["teeth"] == [22, 59]
    assert (out / "metadata.yaml").is_file()
    # again without --force: one-line error, exit 2, no traceback; the refusals in this
    # process (reliability_helpers.run_cli; a real process gives the same status and
    # stderr: test_reliability_cli.py::test_subprocess_and_in_process_agree)
    r = run_cli(cmd[3:])
    assert r.rc == 2
    assert r.error_lines[-1].startswith("gear-twin: error: output bag"), r.stderr
    assert "Traceback" not in r.stderr
    bad = _write(tmp_path, GOOD_HEAD + "0,0,0\n0.1,1,x7\n")
    r = run_cli(["import-csv", bad, "--out", tmp_path / "b2"])
    assert r.rc == 2 and "Traceback" not in r.stderr
    assert "line 4, column 'gear'" in r.stderr


@pytest.mark.ros
def test_twin_lte_experiment_exported_to_csv_round_trip(tmp_path):
    """A real twin run (the LTE experiment on the ROS graph, 0.5 gear revolutions,
    gratings with their ±1″ error and noise) → CSV → bag: the analysis of the re-imported
    bag gives the same ptp per mesh cycle as the analysis of the recording (0.01″), and
    that equals the lte_estimator node's own value (0.01″; same window: the optimizer's
    LTE window is in the bag)."""
    from gear_twin.nodes.rig import run_scenario

    res = run_scenario("lte-experiment", out=tmp_path / "lte", lte_revolutions=0.5,
                       timeout_s=120)
    assert res.ok, res.error
    csv = tmp_path / "twin.csv"
    export_csv(res.bag, csv)
    back = tmp_path / "back"
    write_bag(read_csv(csv, teeth=(22, 59)), back)
    a = analyze_bag(res.bag)
    seg_a = max((s for s in a["segments"] if s["lte"]), key=lambda s: s["lte"]["mesh_cycles"])
    assert seg_a["window_source"] == "/optimizer/status"
    assert abs(seg_a["lte"]["ptp_arcsec"] - res.lte["lte_ptp_per_mesh_arcsec"]) < 0.01
    b = analyze_bag(back, settle=0.0, segments=False)
    # the re-imported bag has no optimizer rows: analyse the same window explicitly
    from gear_twin.core.lte.window import analyze_lte
    from gear_twin.io.bag.contract import read_bag_data
    g = read_bag_data(back).gratings
    t0, t1 = seg_a["lte_window_s"]
    sl = (g.t >= t0) & (g.t <= t1)
    lte_b = analyze_lte(g.t[sl], g.pinion[sl], g.gear[sl], (22, 59))
    assert abs(lte_b["ptp_arcsec"] - seg_a["lte"]["ptp_arcsec"]) < 0.01
    assert b["segments"][0]["lte"]["samples"] == int(read_csv(csv).n)


def test_negative_times_shift_and_sub_ns_steps_refused(tmp_path):
    """Times relative to a trigger (negative first) are shifted to start at 0 in the bag
    (the shift is in the metadata, the LTE unchanged); steps below the bag's 1 ns
    resolution are refused naming the line."""
    import yaml

    t = np.arange(-2.0, 10.0, 0.004)
    p = 14 * 6 * (t + 2.0)
    g = p * 22 / 59 + 2.5 * np.cos(np.radians(22 * p)) / 3600
    rows = "\n".join(f"{a:.4f},{b:.9f},{c:.9f}" for a, b, c in zip(t, p, g))
    f = _write(tmp_path, GOOD_HEAD + rows)
    bag = tmp_path / "bag"
    write_bag(read_csv(f, teeth=(22, 59)), bag)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert float(meta["custom_data"]["gear_twin.time_offset_s"]) == pytest.approx(2.0)
    assert meta["starting_time"]["nanoseconds_since_epoch"] == 0
    r = analyze_bag(bag, settle=0.0)["segments"][0]
    assert r["t_start_s"] == 0.0 and r["lte"]["ptp_arcsec"] == pytest.approx(5.0, abs=0.01)
    with pytest.raises(DataError, match=r"line 4, column 'time'.*1 ns"):
        read_csv(_write(tmp_path, GOOD_HEAD + "0,0,0\n1e-12,1,1\n", "ns.csv"))
