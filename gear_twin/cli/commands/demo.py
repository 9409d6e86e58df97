"""``gear-twin demo`` (``make demo``): the main job on the embedded default.

Steps (progress on stderr, a summary table on stdout at the end):

1. check that the pieces are there (science core, ROS 2 twin);
2. the optimisation: the GA (core, process-pool evaluator) for the full working range
   and for the single loads 100 / 300 / 400 N·m — the Table 3 analogue — and the
   Table 4 analogue of all schemes (:func:`gear_twin.core.optimize.schemes.run`);
3. the sweep on the twin, recorded: the paper's four schemes, the unmodified pair and
   our full-range optimum × the 7 loads at 5000 rpm (``run_scenario('sweep')``);
4. the LTE experiment on the twin, recorded (100 N·m, 14 rpm, scheme 1);
5. the synthetic example grating log (``test/data/measured_lte_example.csv``, a source
   checkout only) imported as a "measured" bag — a check of the measured-data path, not
   a measurement;
6. analysis of the bags (per segment: RMS acceleration, LTE) against the core;
7. the report (``reports/demo/index.html``).

A step whose piece is missing (a module another part of the project provides, rclpy)
is skipped with one line saying why; the rest runs. The ROS steps need DDS discovery on
this host only: ``make demo`` runs the command inside a loopback-only network namespace.
"""
from __future__ import annotations

import argparse
import importlib
import math
import multiprocessing
import os
import sys
import time
from pathlib import Path

from gear_twin.analysis.analyze import analyze_bag
from gear_twin.runtime.progress import progress as say
from gear_twin.cli.main import emit
from gear_twin.config.loader import load_config
from gear_twin.core.optimize import schemes
from gear_twin.core.optimize.evaluator import Evaluator
from gear_twin.core.optimize.ga import optimize
from gear_twin.core.optimize.objective import EvaluationContext
from gear_twin.errors import GearTwinError
from gear_twin.io.csv_import import read_csv
from gear_twin.io.measured_bag import write_bag
from gear_twin.report.builder import build_report
from gear_twin.report.html import jsonable
from gear_twin.report.sections.twin_recordings import plot_twin_sweep
from gear_twin.units import to_um

HELP = ("the main job: full-range optimisation, the twin's sweep and LTE experiment "
        "(recorded), analysis and the report")

STEPS = 7


def add_arguments(parser: argparse.ArgumentParser) -> None:  # noqa: D103
    parser.add_argument("--out", metavar="DIR", default="reports/demo",
                        help="report folder (default reports/demo)")
    parser.add_argument("--bags", metavar="DIR", default="bags",
                        help="folder for the recordings (default bags/; the demo's bags "
                             "demo-* are replaced)")
    parser.add_argument("--quick", action="store_true",
                        help="small GA, 3 loads on the twin, quick report (about a minute)")
    parser.add_argument("--no-ros", action="store_true",
                        help="skip the twin (steps 3-4): core and report only")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="evaluator processes (default: the number of cores)")


#: short labels of the steps for the summary line (by the start of the step's name)
_SHORT_STEP_NAMES = (("checking", "checks"), ("optimisation", "GA"),
                     ("the sweep", "twin sweep"), ("the LTE", "LTE experiment"),
                     ("the synthetic", "example log import"), ("analysis", "analysis"),
                     ("the report", "report"))


def _short_step_name(name: str) -> str:
    for prefix, short in _SHORT_STEP_NAMES:
        if name.startswith(prefix):
            return short
    return name.split(":")[0].split(" (")[0]


class _Steps:
    def __init__(self, say):
        self.say = say
        self.t0 = time.perf_counter()
        self.skipped: dict[str, str] = {}
        self.timings: dict[str, float] = {}
        self._t = None
        self._name = None

    def start(self, i: int, name: str) -> None:
        self._close()
        self._t, self._name = time.perf_counter(), name
        self.say(f"demo: [{i}/{STEPS}] {name} (at {time.perf_counter() - self.t0:.0f} s)")

    def _close(self) -> None:
        if self._name is not None:
            self.timings[self._name] = time.perf_counter() - self._t
        self._name = None

    def skip(self, name: str, why: str) -> None:
        self.skipped[name] = why
        self.say(f"demo: SKIPPED {name}: {why}")

    def done(self) -> float:
        self._close()
        return time.perf_counter() - self.t0


def _missing(modules) -> list[str]:
    out = []
    for m in modules:
        try:
            importlib.import_module(m)
        except Exception as exc:  # ImportError, or a module that fails on import
            out.append(f"{m} ({type(exc).__name__}: {str(exc).splitlines()[0][:80]})")
    return out


def _twin_child(conn, scenario: str, kw: dict) -> None:
    """Child process: run one twin scenario, send ("ok", result) or ("error", message)."""

    from gear_twin.nodes.rig import run_scenario

    def say(m: str) -> None:
        sys.stderr.write(f"gear-twin: demo: twin {m.strip()}\n")
        sys.stderr.flush()

    try:
        res = run_scenario(scenario, progress=say, **kw)
        conn.send(("ok", res))
    except GearTwinError as exc:
        conn.send(("error", str(exc)))
    except Exception as exc:  # noqa: BLE001 - reported as one line by the parent
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


def run_twin(scenario: str, timeout_s: float = 900.0, **kw):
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


def _example_csv() -> Path | None:
    here = Path(__file__).resolve().parents[3] / "test" / "data" / "measured_lte_example.csv"
    return here if here.is_file() else None


def _scheme_label(name: str, ours_ab) -> str:
    if name == "unmodified":
        return "Unmodified"
    if name.startswith("scheme"):
        return f"Paper scheme {name[6:]} (printed a, b)"
    if ours_ab and name.startswith("a="):
        return "Ours, full range (GA)"
    return name


def run(args: argparse.Namespace) -> int:  # noqa: D103

    if args.workers is not None and args.workers < 1:
        raise GearTwinError(f"--workers {args.workers}: must be >= 1")
    st = _Steps(say)
    cfg = load_config(args.config)
    out_dir = Path(args.out)
    bags_dir = Path(args.bags)
    quick = bool(args.quick)
    summary: dict = {"report": None, "bags": {}, "skipped": st.skipped}

    # ---------------------------------------------------------------- 1. pieces
    st.start(1, "checking the pieces")
    core = ("gear_twin.core.flank.tca", "gear_twin.core.contact.ltca", "gear_twin.core.contact.tvms", "gear_twin.core.dynamics.model",
            "gear_twin.core.optimize.objective", "gear_twin.core.optimize.evaluator", "gear_twin.core.optimize.ga",
            "gear_twin.core.optimize.schemes")
    core_missing = _missing(core)
    ros_missing = [] if args.no_ros else _missing(("rclpy", "gear_twin.nodes.rig"))
    for m in core_missing:
        say(f"demo: missing core piece {m}")
    for m in ros_missing:
        say(f"demo: missing ROS piece {m}")
    if core_missing:
        raise GearTwinError("the science core is incomplete (" + "; ".join(core_missing) +
                            "): nothing to demonstrate")

    # ---------------------------------------------------------------- 2. GA

    st.start(2, "optimisation: GA for the full working range and the single loads "
                "(Table 3 / Table 4 analogues)")
    ctx = EvaluationContext.from_config(cfg)
    workers = args.workers or (os.cpu_count() or 1)
    pop, gens = (10, 4) if quick else (cfg.optimizer.population, cfg.optimizer.generations)
    # the single-load optima (Table 3 rows 1-3) with half the population and generations:
    # they only set the context of the full-range optimum, the demo's main result
    spop, sgens = (max(4, pop // 2), max(2, gens // 2))
    ev = Evaluator(ctx, backend="pool" if workers > 1 else "serial", workers=workers)
    try:
        say(f"demo: GA full range: population {pop} x {gens} generations; single loads "
            f"100/300/400 N m: {spop} x {sgens}; seed {cfg.optimizer.seed}, {ev.backend} "
            f"evaluator with {ev.workers} worker(s)")
        res = _schemes_run(ctx, ev, (pop, gens), (spop, sgens))
        t3 = {r["name"]: r for r in res["table3"]}
        t4 = {r["name"]: r for r in res["table4"]}
        full = t3.get("ours_full")
        summary["ga"] = {"table3": res["table3"], "claim": res.get("claim")}
        if full:
            say(f"demo: full-range optimum: tip relief {full['tip_relief_um']:.1f} um, "
                f"crown {full['crown_um']:.1f} um (a = {full['a']:.4g} 1/mm, b = "
                f"{full['b']:.4g} 1/{cfg.modification.axial_length_unit}), objective "
                f"{full['objective_m_s2']:.4g} m/s^2")

        # ------------------------------------------------------------ 3./4. twin
        twin: dict = {}
        sweep_res = lte_res = None
        ros_ok = not args.no_ros and not ros_missing
        why_ros = "--no-ros given" if args.no_ros else \
            ("; ".join(ros_missing) if ros_missing else "")
        loads = [100.0, 250.0, 400.0] if quick else list(cfg.operating.loads)
        sweep_bag = bags_dir / "demo-sweep"
        lte_bag = bags_dir / "demo-lte-experiment"
        st.start(3, f"the sweep on the twin: 4 schemes + unmodified + our optimum x "
                    f"{len(loads)} loads, recorded to {sweep_bag}")
        if ros_ok:
            mods = [(full["a"], full["b"])] if full else None
            kw = dict(out=sweep_bag, overwrite=True, config=args.config, loads=loads,
                      schemes=[s.name for s in cfg.schemes] + ["unmodified"])
            try:
                try:
                    sweep_res = run_twin("sweep", modifications=mods, **kw)
                except GearTwinError as exc:
                    if not mods or "modifications" not in str(exc):
                        raise
                    st.skip("our optimum on the twin", f"the twin refused the "
                            f"modification as a parameter ({exc}); sweeping the paper's "
                            f"schemes only")
                    sweep_res = run_twin("sweep", **kw)
            except GearTwinError as exc:
                st.skip("twin sweep", str(exc))
                twin["sweep"] = {"title": "Sweep on the twin", "skipped": str(exc)}
            if sweep_res is not None:
                summary["bags"]["sweep"] = str(sweep_res.bag)
                if not sweep_res.ok:
                    say(f"demo: the sweep reported a problem: "
                        f"{sweep_res.error or 'row errors'}")
        else:
            st.skip("twin sweep", why_ros)
            twin["sweep"] = {"title": "Sweep on the twin", "skipped": why_ros}

        st.start(4, f"the LTE experiment on the twin ({cfg.lte_experiment.torque:g} N m, "
                    f"{cfg.lte_experiment.speed_rpm:g} rpm, {cfg.lte_experiment.scheme}), "
                    f"recorded to {lte_bag}")
        if ros_ok:
            try:
                lte_res = run_twin("lte-experiment", out=lte_bag, overwrite=True,
                                   config=args.config,
                                   lte_revolutions=1.0 if quick else 2.0)
                summary["bags"]["lte_experiment"] = str(lte_res.bag)
            except GearTwinError as exc:
                st.skip("twin LTE experiment", str(exc))
                twin["lte"] = {"title": "LTE experiment on the twin", "skipped": str(exc)}
        else:
            st.skip("twin LTE experiment", why_ros)
            twin["lte"] = {"title": "LTE experiment on the twin", "skipped": why_ros}

        # ------------------------------------------------------------ 5. example log
        st.start(5, "the synthetic example grating log as a 'measured' bag")
        example_bag = None
        csv = _example_csv()
        if csv is None:
            st.skip("example log", "test/data/measured_lte_example.csv is not here (not a "
                                   "source checkout)")
        else:
            example_bag = bags_dir / "demo-example-measured"
            write_bag(read_csv(csv), example_bag, overwrite=True)
            summary["bags"]["example_measured"] = str(example_bag)
            say(f"demo: {csv.name} -> {example_bag} (SYNTHETIC data: checks the "
                f"measured-data path, it is not a measurement)")

        # ------------------------------------------------------------ 6. analysis
        st.start(6, "analysis of the recordings")
        ours_ab = (full["a"], full["b"]) if full else None
        if sweep_res is not None:
            say(f"demo: analysing {sweep_res.bag}")
            ana = analyze_bag(sweep_res.bag)
            twin["sweep"] = _sweep_summary(sweep_res, ana, t4, ours_ab, out_dir, cfg)
            summary["twin_sweep"] = twin["sweep"]["stats"]
        if lte_res is not None:
            say(f"demo: analysing {lte_res.bag}")
            ana = analyze_bag(lte_res.bag)
            twin["lte"] = _lte_summary(lte_res, ana, cfg)
            summary["twin_lte"] = twin["lte"]["stats"]

        # ------------------------------------------------------------ 7. report
        st.start(7, f"the report in {out_dir}")
        rep = build_report(cfg, out_dir, quick=quick, measured=example_bag,
                           simulated=lte_res.bag if lte_res is not None else None,
                           schemes_result=res, twin=twin, evaluator=ev, progress=say,
                           measured_note=None if example_bag is None else
                           "The 'measured' bag here is the SYNTHETIC example log "
                           "test/data/measured_lte_example.csv (made by "
                           "test/data/make_example_csv.py): it exercises the measured-data "
                           "path, it is not a measurement. The paper's check compares a "
                           "real rig measurement (6.8″) with the model (6.9″).")
        summary["report"] = rep["html"]
        summary["measured_vs_simulated"] = rep["numbers"].get("measured_vs_simulated")
    finally:
        ev.close()
    total = st.done()
    summary["elapsed_s"] = total
    summary["timings_s"] = st.timings
    emit(args, _jsonable_summary(summary), _summary_table(summary, t4, cfg, total))
    return 0


def _schemes_run(ctx, ev, full_ga: tuple[int, int], single_ga: tuple[int, int]) -> dict:
    """:func:`gear_twin.core.optimize.schemes.run` with its own GA budget for the single-load runs:
    the Table 3 rows (``ours_100`` … ``ours_full``), the Table 4 analogue of them and of
    the paper's printed schemes, the claim check."""

    paper = {s.name: s for s in ctx.cfg.schemes}
    pnames = {100.0: "scheme1", 300.0: "scheme2", 400.0: "scheme3"}
    runs = [(f"ours_{int(T)}", f"Our optimum at {T:g} N m",
             schemes.single_load_conditions(ctx, T), pnames.get(float(T)), single_ga)
            for T in schemes.SINGLE_LOADS]
    runs.append(("ours_full", "Our optimum over the full working range", ctx.conditions,
                 "scheme4", full_ga))
    t3 = []
    for name, label, conds, pname, (pop, gens) in runs:
        sys.stderr.write(f"schemes: GA for {label} ({pop} x {gens})\n")
        r = optimize(ctx, evaluator=ev, population=pop, generations=gens,
                     conditions=conds, progress=True)
        b, p = r.best, paper.get(pname)
        t3.append({"name": name, "label": label,
                   "conditions": [{"torque_Nm": c.torque_Nm, "speed_rpm": c.speed_rpm,
                                   "weight": c.weight} for c in conds],
                   "a": b.a, "b": b.b, "tip_relief_um": to_um(b.physical.tip_relief),
                   "crown_um": to_um(b.physical.crown), "objective_m_s2": b.objective,
                   "evaluations": r.evaluations, "elapsed_s": r.elapsed_s,
                   "population": pop, "generations": gens,
                   "paper": None if p is None else {"name": p.name, "a": p.a, "b": p.b}})
    sch = {r["name"]: (r["label"], (r["a"], r["b"])) for r in t3}
    sch.update(schemes.paper_schemes(ctx.cfg))
    t4 = schemes.table4(ctx, sch, evaluator=ev)
    for r in t4:
        for g in t3:
            if g["name"] == r["name"]:
                r["tip_relief_um"], r["crown_um"] = g["tip_relief_um"], g["crown_um"]
    return {"table3": t3, "table4": t4, "claim": schemes.check_claim(t4),
            "paper_table3": [{"name": s.name, "label": s.label, "a": s.a, "b": s.b}
                             for s in ctx.cfg.schemes],
            "paper_table4": schemes.paper_table4(ctx.cfg),
            "axial_length_unit": ctx.cfg.modification.axial_length_unit,
            "stiffness_provider": getattr(ctx.provider, "name", "?")}


def _jsonable_summary(s: dict) -> dict:
    return jsonable(s)


def _sweep_summary(sr, ana: dict, t4: dict, ours_ab, out_dir: Path, cfg) -> dict:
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
                    <= 1e-6 * abs(r["rms_accel_m_s2"])), None)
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


def _lte_summary(lr, ana: dict, cfg) -> dict:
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


def _f(v, fmt="{:.4g}"):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)


def _summary_table(s: dict, t4: dict, cfg, total: float) -> str:
    lines = [f"gear-twin demo: done in {total:.0f} s", ""]
    lines.append(f"report   {s.get('report') or '-'}")
    for k, v in s.get("bags", {}).items():
        lines.append(f"bag      {v}   ({k.replace('_', ' ')})")
    for k, v in s.get("skipped", {}).items():
        lines.append(f"SKIPPED  {k}: {v}")
    ref = cfg.paper_reference.get("table4_rms_m_s2", {})
    avg = ref.get("average", {})
    lines += ["", f"Table 4 analogue: average RMS acceleration along the LOA over "
                  f"{min(cfg.operating.loads):g}-{max(cfg.operating.loads):g} N m at "
                  f"{cfg.operating.speeds_rpm[0]:g} rpm (m/s^2)",
              f"{'scheme':<34} {'tip/crown um':>13} {'our model':>10} {'paper':>9}"]
    order = ["ours_full", "ours_100", "ours_300", "ours_400"] + \
        [f"paper_{x.name}" for x in cfg.schemes] + ["unmodified"]
    for n in order:
        r = t4.get(n)
        if not r:
            continue
        pkey = n.replace("paper_", "") if n.startswith("paper_") or n == "unmodified" else None
        label = {"ours_full": "Ours, full range (GA)", "ours_100": "Ours, 100 N m",
                 "ours_300": "Ours, 300 N m", "ours_400": "Ours, 400 N m",
                 "unmodified": "Unmodified"}.get(n, f"Paper scheme {n[-1]} (printed a, b)")
        tc = f"{_f(r.get('tip_relief_um'), '{:.1f}')}/{_f(r.get('crown_um'), '{:.1f}')}"
        lines.append(f"{label:<34} {tc:>13} {_f(r['average_m_s2']):>10} "
                     f"{_f(avg.get(pkey)) if pkey else '':>9}")
    claim = (s.get("ga") or {}).get("claim") or {}
    if claim.get("holds") is not None:
        lines.append(f"paper's claim on our schemes (full-range optimum lowest average, "
                     f"single-load optima win only near their load): "
                     f"{'holds' if claim['holds'] else 'does NOT hold'}")
    tw = s.get("twin_sweep")
    if tw:
        lines.append(f"twin sweep: {tw['rows']} rows, graph vs core RMS within "
                     f"{100 * (tw['max_abs_rel_diff'] or 0):.3f} %, "
                     f"{tw['recorded_messages']} messages recorded, "
                     f"{'nothing lost' if not tw['lost'] else 'LOST ' + str(tw['lost'])}")
    tl = s.get("twin_lte")
    if tl:
        p = tl.get("paper", {})
        lines.append(f"LTE experiment: twin estimator {_f(tl['estimator_ptp_arcsec'])}\", "
                     f"bag analysis {_f(tl['analysis_ptp_arcsec'])}\", core LTCA "
                     f"{_f(tl['ltca_ptp_arcsec'])}\"  (paper: {p.get('simulated')}\" "
                     f"simulated, {p.get('measured')}\" measured)")
    mv = s.get("measured_vs_simulated")
    if mv:
        lines.append(f"compare (SYNTHETIC example log vs twin): ptp per mesh cycle "
                     f"{_f(mv['measured']['ptp_arcsec'])}\" vs "
                     f"{_f(mv['simulated']['ptp_arcsec'])}\" "
                     f"({100 * (mv['relative']['ptp_arcsec'] or 0):+.1f} %)")
    t = s.get("timings_s", {})
    if t:
        lines.append("time per step: " + ", ".join(
            f"{_short_step_name(k)} {v:.0f} s" for k, v in t.items()))
    return "\n".join(lines)
