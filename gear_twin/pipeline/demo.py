"""The demo pipeline (``gear-twin demo``, ``make demo``): the main job on one config.

Steps (progress on stderr through :func:`gear_twin.runtime.progress.progress`):

1. check that the ROS 2 twin can be loaded here (rclpy, :mod:`gear_twin.nodes.rig`);
2. the optimisation: the GA (core, process-pool evaluator) for the full working range
   and, with half the population and generations, for the single loads 100 / 300 /
   400 N·m — the Table 3 analogue — each verified on the fine grid (and the FE when
   cached, :mod:`gear_twin.core.optimize.verification`), the Table 4 analogue of all
   schemes with their errors and the claim's verdict (:mod:`gear_twin.core.optimize.schemes`);
3. the sweep on the twin, recorded: the paper's four schemes, the unmodified pair and
   our full-range optimum × the working loads (``run_scenario('sweep')``);
4. the LTE experiment on the twin, recorded (``cfg.lte_experiment``);
5. the synthetic example grating log (``test/data/measured_lte_example.csv``, a source
   checkout only) imported as a "measured" bag — a check of the measured-data path, not
   a measurement;
6. analysis of the bags (per segment: RMS acceleration, LTE) against the core;
7. the report (``<out>/index.html``).

A step whose piece is missing (rclpy, the example log) is skipped with one line saying
why; the rest runs. Each twin scenario runs in a spawned child process
(:func:`gear_twin.pipeline.twin.run_twin`), so that it gets a fresh rclpy / DDS state and
a hang or a crash cannot take the demo down. :func:`run_demo` returns a :class:`DemoResult` (one
``to_dict()`` for the JSON; the step timings in ``timings_s``).
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from collections.abc import Callable

from gear_twin.analysis import analyze_bag
from gear_twin.config import Config
from gear_twin.core.optimize import EvaluationContext, Evaluator, Verifier, schemes
from gear_twin.errors import GearTwinError
from gear_twin.io import read_csv, write_bag
from gear_twin.pipeline.twin import lte_summary, missing_ros_pieces, run_twin, sweep_summary
from gear_twin.report import SCHEMES_JSON, build_report, write_schemes_json
from gear_twin.runtime.progress import progress

STEPS = 7
#: GA budget of ``--quick``: population x generations of the full-range run
QUICK_GA = (10, 4)
#: loads of the twin sweep with ``--quick`` (N m)
QUICK_LOADS = (100.0, 250.0, 400.0)
EXAMPLE_CSV = Path(__file__).resolve().parents[2] / "test" / "data" / "measured_lte_example.csv"
MEASURED_NOTE = ("The 'measured' bag here is the SYNTHETIC example log "
                 "test/data/measured_lte_example.csv (made by test/data/make_example_csv.py): "
                 "it exercises the measured-data path, it is not a measurement. The paper's "
                 "check compares a real rig measurement (6.8″) with the model (6.9″).")


@dataclass
class DemoResult:
    """What the demo made: the report, the bags, the skipped steps (name → why), the
    Table 3 / Table 4 analogues, the twin's summaries, the measured-vs-simulated
    comparison of the report and the timings (s; per step name)."""

    report: str | None = None
    bags: dict[str, str] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)
    schemes: schemes.SchemesResult | None = None
    twin_sweep: dict | None = None
    twin_lte: dict | None = None
    measured_vs_simulated: dict | None = None
    answer: list[str] = field(default_factory=list)
    elapsed_s: float = 0.0
    timings_s: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The JSON form (``gear-twin demo --json``)."""
        out: dict[str, Any] = {"answer": self.answer, "report": self.report,
                               "bags": self.bags, "skipped": self.skipped}
        if self.schemes is not None:
            out["ga"] = {"table3": [r.to_dict() for r in self.schemes.table3],
                         "table4": [r.to_dict() for r in self.schemes.table4],
                         "claim": self.schemes.claim,
                         "verification": self.schemes.verification}
        if self.twin_sweep is not None:
            out["twin_sweep"] = self.twin_sweep
        if self.twin_lte is not None:
            out["twin_lte"] = self.twin_lte
        out["measured_vs_simulated"] = self.measured_vs_simulated
        out["elapsed_s"] = self.elapsed_s
        out["timings_s"] = self.timings_s
        return out


class _Steps:
    """Numbered progress lines, skipped steps and the wall time per step."""

    def __init__(self, say: Callable[[str], None], skipped: dict[str, str],
                 timings: dict[str, float]) -> None:
        self.say = say
        self.t0 = time.perf_counter()
        self.skipped = skipped
        self.timings = timings
        self._t = 0.0
        self._name: str | None = None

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


# =========================================================================== the steps
def _optimise(cfg: Config, ctx, ev, quick: bool, say) -> schemes.SchemesResult:
    """Step 2: the Table 3 rows (single loads on half the budget) and Table 4."""
    pop, gens = QUICK_GA if quick else (cfg.optimizer.population, cfg.optimizer.generations)
    # the single-load optima (Table 3 rows 1-3) with half the population and generations:
    # they only set the context of the full-range optimum, the demo's main result
    spop, sgens = (max(4, pop // 2), max(2, gens // 2))
    say(f"demo: GA full range: population {pop} x {gens} generations; single loads "
        f"100/300/400 N m: {spop} x {sgens}; seed {cfg.optimizer.seed}, {ev.backend} "
        f"evaluator with {ev.workers} worker(s)")
    ver = Verifier.of(ctx)
    t3 = schemes.table3(ctx, ev, population=pop, generations=gens,
                        single_load_budget=(spop, sgens), verifier=ver)
    t4 = schemes.table4(ctx, schemes.table4_schemes(cfg, t3), evaluator=ev, verifier=ver)
    res = schemes.SchemesResult.of(ctx, t3, t4, verifier=ver)
    if res.claim and res.claim.get("summary"):
        say(f"demo: {res.claim['summary']}")
    return res


def _sweep(st: _Steps, result: DemoResult, cfg: Config, config: str | None, loads,
           sweep_bag: Path, full, twin: dict, ros_ok: bool, why_ros: str):
    """Step 3: the sweep on the twin (our optimum too, if the twin takes it)."""
    if not ros_ok:
        st.skip("twin sweep", why_ros)
        twin["sweep"] = {"title": "Sweep on the twin", "skipped": why_ros}
        return None
    mods = [(full.a, full.b)] if full else None
    kw = dict(out=sweep_bag, overwrite=True, config=config, loads=loads,
              schemes=[s.name for s in cfg.schemes] + ["unmodified"])
    sweep_res = None
    try:
        try:
            sweep_res = run_twin("sweep", modifications=mods, **kw)
        except GearTwinError as exc:
            if not mods or "modifications" not in str(exc):
                raise
            st.skip("our optimum on the twin", f"the twin refused the modification as a "
                    f"parameter ({exc}); sweeping the paper's schemes only")
            sweep_res = run_twin("sweep", **kw)
    except GearTwinError as exc:
        st.skip("twin sweep", str(exc))
        twin["sweep"] = {"title": "Sweep on the twin", "skipped": str(exc)}
    if sweep_res is not None:
        result.bags["sweep"] = str(sweep_res.bag)
        if not sweep_res.ok:
            st.say(f"demo: the sweep reported a problem: {sweep_res.error or 'row errors'}")
    return sweep_res


def _lte_experiment(st: _Steps, result: DemoResult, config: str | None, lte_bag: Path,
                    quick: bool, twin: dict, ros_ok: bool, why_ros: str):
    """Step 4: the LTE experiment on the twin."""
    if not ros_ok:
        st.skip("twin LTE experiment", why_ros)
        twin["lte"] = {"title": "LTE experiment on the twin", "skipped": why_ros}
        return None
    try:
        lte_res = run_twin("lte-experiment", out=lte_bag, overwrite=True, config=config,
                           lte_revolutions=1.0 if quick else 2.0)
    except GearTwinError as exc:
        st.skip("twin LTE experiment", str(exc))
        twin["lte"] = {"title": "LTE experiment on the twin", "skipped": str(exc)}
        return None
    result.bags["lte_experiment"] = str(lte_res.bag)
    return lte_res


def run_demo(cfg: Config, *, config: str | None = None, out_dir: str | Path = "reports/demo",
             bags_dir: str | Path = "bags", quick: bool = False, ros: bool = True,
             workers: int | None = None,
             say: Callable[[str], None] = progress) -> DemoResult:
    """Run the seven steps (module docstring) on ``cfg`` (read from the file ``config``,
    None: the embedded default; the twin reads it again). ``workers``: evaluator
    processes (default: the number of cores); ``ros=False`` skips the twin."""
    result = DemoResult()
    st = _Steps(say, result.skipped, result.timings_s)
    out_dir, bags_dir = Path(out_dir), Path(bags_dir)

    st.start(1, "checking the pieces")
    ros_missing = missing_ros_pieces() if ros else []
    for m in ros_missing:
        say(f"demo: missing ROS piece {m}")

    st.start(2, "optimisation: GA for the full working range and the single loads "
                "(Table 3 / Table 4 analogues)")
    ctx = EvaluationContext.from_config(cfg)
    n = workers or (os.cpu_count() or 1)
    ev = Evaluator(ctx, backend="pool" if n > 1 else "serial", workers=n)
    try:
        res = result.schemes = _optimise(cfg, ctx, ev, quick, say)
        full = next((r for r in res.table3 if r.name == "ours_full"), None)
        if full:
            say(f"demo: full-range optimum: tip relief {full.tip_relief_um:.1f} um, "
                f"crown {full.crown_um:.1f} um (a = {full.a:.4g} 1/mm, b = "
                f"{full.b:.4g} 1/{cfg.modification.axial_length_unit}), objective "
                f"{full.objective_m_s2:.4g} m/s^2 verified"
                + ("" if full.value is None else
                   f" +- {full.value.error:.2g} (GA grid {full.value.ga_grid:.4g}; the GA's "
                   f"best {full.ga_best[2]:.4g} on its grid)"))

        twin: dict = {}
        ros_ok = ros and not ros_missing
        why_ros = "--no-ros given" if not ros else "; ".join(ros_missing)
        loads = list(QUICK_LOADS) if quick else list(cfg.operating.loads)
        sweep_bag = bags_dir / "demo-sweep"
        lte_bag = bags_dir / "demo-lte-experiment"
        st.start(3, f"the sweep on the twin: 4 schemes + unmodified + our optimum x "
                    f"{len(loads)} loads, recorded to {sweep_bag}")
        sweep_res = _sweep(st, result, cfg, config, loads, sweep_bag, full, twin, ros_ok,
                           why_ros)
        lx = cfg.lte_experiment
        st.start(4, f"the LTE experiment on the twin ({lx.torque:g} N m, "
                    f"{lx.speed_rpm:g} rpm, {lx.scheme}), recorded to {lte_bag}")
        lte_res = _lte_experiment(st, result, config, lte_bag, quick, twin, ros_ok, why_ros)

        st.start(5, "the synthetic example grating log as a 'measured' bag")
        example_bag = None
        if not EXAMPLE_CSV.is_file():
            st.skip("example log", "test/data/measured_lte_example.csv is not here (not a "
                                   "source checkout)")
        else:
            example_bag = bags_dir / "demo-example-measured"
            write_bag(read_csv(EXAMPLE_CSV), example_bag, overwrite=True)
            result.bags["example_measured"] = str(example_bag)
            say(f"demo: {EXAMPLE_CSV.name} -> {example_bag} (SYNTHETIC data: checks the "
                f"measured-data path, it is not a measurement)")

        st.start(6, "analysis of the recordings")
        ours_ab = (full.a, full.b) if full else None
        if sweep_res is not None:
            say(f"demo: analysing {sweep_res.bag}")
            twin["sweep"] = sweep_summary(sweep_res, analyze_bag(sweep_res.bag), ours_ab,
                                           out_dir, cfg)
            result.twin_sweep = twin["sweep"]["stats"]
        if lte_res is not None:
            say(f"demo: analysing {lte_res.bag}")
            twin["lte"] = lte_summary(lte_res, analyze_bag(lte_res.bag), cfg)
            result.twin_lte = twin["lte"]["stats"]

        st.start(7, f"the report in {out_dir}")
        write_schemes_json(Path(out_dir) / SCHEMES_JSON, cfg, res.to_dict())
        rep = build_report(cfg, out_dir, quick=quick, measured=example_bag,
                           simulated=lte_res.bag if lte_res is not None else None,
                           schemes_result=res.to_dict(), twin=twin, evaluator=ev,
                           progress=say,
                           measured_note=None if example_bag is None else MEASURED_NOTE)
        result.report = rep["html"]
        result.answer = list(rep.get("answer") or [])
        result.measured_vs_simulated = rep["numbers"].get("measured_vs_simulated")
    finally:
        ev.close()
    result.elapsed_s = st.done()
    return result
