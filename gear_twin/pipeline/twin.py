"""The twin for the demo pipeline: scenarios in a child process, summaries of recordings.

:func:`run_twin` runs :func:`gear_twin.nodes.rig.run_scenario` in a spawned child process, so
that each run gets a fresh rclpy / DDS state and a hang or a crash of the graph cannot take
the caller down (one-line GearTwinError instead). :func:`sweep_summary` and
:func:`lte_summary` turn a recorded sweep / LTE experiment and the bag analysis of it
(:func:`gear_twin.analysis.analyze.analyze_bag`) into the report's section-11 tables:
per sweep row the graph's RMS acceleration, the core's harmonic balance and the bag's
segment (matched by RMS within :data:`SEGMENT_MATCH_REL_TOL`); for the LTE experiment the
estimator node's, the bag analysis' and the core LTCA's per-mesh-cycle peak-to-peak LTE
next to the paper's 6.9″ / 6.8″.
"""
from __future__ import annotations

import importlib
import math
import multiprocessing
from pathlib import Path

from gear_twin.config import Config
from gear_twin.errors import GearTwinError
from gear_twin.report.sections import plot_twin_sweep
from gear_twin.runtime.progress import progress

#: a bag segment belongs to a sweep row when their RMS accelerations agree this closely
#: (relative; the recorder stores the graph's value, rounding aside they are equal)
SEGMENT_MATCH_REL_TOL = 1e-6
#: wall seconds before a twin scenario is abandoned
TWIN_TIMEOUT_S = 900.0
#: the Python modules the twin needs (checked in step 1 of the demo)
ROS_PIECES = ("rclpy", "gear_twin.nodes.rig")


def missing_ros_pieces() -> list[str]:
    """The :data:`ROS_PIECES` that cannot be imported here, each with the reason."""
    out = []
    for m in ROS_PIECES:
        try:
            importlib.import_module(m)
        except Exception as exc:
            out.append(f"{m} ({type(exc).__name__}: {str(exc).splitlines()[0][:80]})")
    return out


# =========================================================================== the twin
def _twin_child(conn, scenario: str, kw: dict) -> None:
    """Child process: run one twin scenario, send ("ok", result) or ("error", message)."""
    from gear_twin.nodes import run_scenario

    try:
        res = run_scenario(scenario, progress=lambda m: progress(f"demo: twin {m.strip()}"),
                           **kw)
        conn.send(("ok", res))
    except GearTwinError as exc:
        conn.send(("error", str(exc)))
    except Exception as exc:
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


def run_twin(scenario: str, timeout_s: float = TWIN_TIMEOUT_S, **kw):
    """:func:`gear_twin.nodes.rig.run_scenario` in a child process (spawned, so that each
    run gets a fresh rclpy and DDS state, and a hang or crash cannot take the demo down).
    Raises GearTwinError (one line) on an error, a crash or after ``timeout_s``."""
    mp = multiprocessing.get_context("spawn")
    parent, child = mp.Pipe(duplex=False)
    proc = mp.Process(target=_twin_child, args=(child, scenario, kw), daemon=True)
    proc.start()
    child.close()
    try:
        if not parent.poll(timeout_s):
            raise GearTwinError(f"the twin's {scenario} scenario did not finish in "
                                f"{timeout_s:g} s; stopped it")
        try:
            status, value = parent.recv()
        except EOFError:
            proc.join(5)
            raise GearTwinError(f"the twin's {scenario} process died (exit code "
                                f"{proc.exitcode})") from None
    finally:
        if proc.is_alive():
            proc.join(10)
        if proc.is_alive():
            proc.terminate()
            proc.join(5)
        parent.close()
    if status != "ok":
        raise GearTwinError(f"twin {scenario}: {value}")
    return value


def _scheme_label(name: str, ours_ab) -> str:
    if name == "unmodified":
        return "Unmodified"
    if name.startswith("scheme"):
        return f"Paper scheme {name[6:]} (printed a, b)"
    if ours_ab and name.startswith("a="):
        return "Ours, full range (GA)"
    return name


def sweep_summary(sr, ana: dict, ours_ab, out_dir: Path, cfg: Config) -> dict:
    """Rows of the twin sweep: graph RMS, core RMS, bag analysis, and a figure."""
    segs = ana["segments"]
    rows, rel = [], []
    for r in sr.rows:
        if "error" in r:
            rows.append([_scheme_label(r.get("scheme", "?"), ours_ab), f"{r.get('torque_Nm')}",
                         None, None, None, None, None])
            continue
        seg = next((s for s in segs if s.get("twin") and
                    abs(s["twin"].get("rms_accel_m_s2", math.nan) - r["rms_accel_m_s2"])
                    <= SEGMENT_MATCH_REL_TOL * abs(r["rms_accel_m_s2"])), None)
        rows.append([_scheme_label(r["scheme"], ours_ab), f"{r['torque_Nm']:g}",
                     r["rms_accel_m_s2"], r["rms_accel_hb_m_s2"], f"{100 * r['rms_rel_diff']:+.3f} %",
                     seg["rms_accel_m_s2"] if seg else None,
                     (seg.get("lte") or {}).get("ptp_arcsec") if seg else None])
        rel.append(abs(r["rms_rel_diff"]))
    labels = {r["scheme"]: _scheme_label(r["scheme"], ours_ab) for r in sr.rows
              if "scheme" in r}
    fig = plot_twin_sweep(sr.rows, Path(out_dir) / "fig_twin_sweep.png", labels,
                          dict(cfg.paper_reference.get("table4_rms_m_s2", {})))
    lost = sr.lost
    stats = {"rows": len(sr.rows), "max_abs_rel_diff": max(rel) if rel else None,
             "recorded_messages": sum(sr.recorded.values()), "lost": lost,
             "wall_s": sr.wall_s, "sim_s": sr.sim_s, "segments_found": len(segs),
             "bag": str(sr.bag)}
    return {"title": "Sweep on the twin (Table 4 on the ROS graph)", "bag": str(sr.bag),
            "note": f"{len(sr.rows)} rows, {stats['recorded_messages']} messages recorded, "
                    f"{'nothing lost' if not lost else f'LOST {lost}'}; {len(segs)} "
                    f"segments found in the bag by the analysis; largest |graph − core| "
                    f"{100 * (stats['max_abs_rel_diff'] or 0):.3f} %",
            "headers": ["scheme", "load (N·m)", "twin RMS (m/s²)", "core RMS (m/s²)",
                        "twin − core", "bag analysis RMS (m/s²)", "bag LTE ptp (arcsec)"],
            "rows": rows, "digits": 3, "figure": fig,
            "caption": "RMS acceleration along the line of action from the recorded "
                       "sweep (markers) and the core's harmonic balance (lines).",
            "stats": stats}


def lte_summary(lr, ana: dict, cfg: Config) -> dict:
    row = lr.lte or {}
    seg = max((s for s in ana["segments"] if s.get("lte")),
              key=lambda s: s["lte"]["mesh_cycles"], default=None)
    ref = cfg.paper_reference.get("lte_experiment_ptp_arcsec", {})
    lte = (seg or {}).get("lte") or {}
    rows = [["estimator node: ptp per mesh cycle (arcsec)", row.get("lte_ptp_per_mesh_arcsec")],
            ["bag analysis: ptp per mesh cycle (arcsec)", lte.get("ptp_arcsec")],
            ["bag analysis: ptp of the synchronous average (arcsec)",
             lte.get("ptp_sync_average_arcsec")],
            ["core LTCA: LTE ptp (arcsec)", row.get("ltca_ptp_arcsec")],
            ["bag analysis: mesh-order amplitude (arcsec)",
             next((o["amplitude_arcsec"] for o in lte.get("orders", [])
                   if o["name"] == "mesh x1"), None)],
            ["paper: simulated LTE amplitude (arcsec)", ref.get("simulated")],
            ["paper: measured LTE amplitude (arcsec)", ref.get("measured")]]
    stats = {"estimator_ptp_arcsec": row.get("lte_ptp_per_mesh_arcsec"),
             "analysis_ptp_arcsec": lte.get("ptp_arcsec"),
             "analysis_sync_ptp_arcsec": lte.get("ptp_sync_average_arcsec"),
             "ltca_ptp_arcsec": row.get("ltca_ptp_arcsec"),
             "paper": dict(ref), "bag": str(lr.bag), "wall_s": lr.wall_s, "sim_s": lr.sim_s,
             "real_time_factor": lr.real_time_factor, "lost": lr.lost}
    return {"title": "LTE experiment on the twin (Section 3.1)", "bag": str(lr.bag),
            "note": f"{lr.sim_s:.1f} s simulated in {lr.wall_s:.1f} s; gratings with their "
                    f"±{cfg.grating.accuracy_arcsec:g}″ systematic error and noise",
            "headers": ["quantity", "value"], "rows": rows, "digits": 3, "stats": stats}
