"""The HTML report: one page with PNG figures and the Table 3 / Table 4 analogues.

:func:`build_report` computes everything from the science core on a config (the
embedded default unless given) and writes ``<out>/index.html``, ``<out>/report.json``
(every number shown) and ``<out>/fig_*.png`` (matplotlib, Agg backend: no display
needed). Sections (one module each under :mod:`gear_twin.report.sections`), each with
the paper's counterpart named:

1. geometry summary (Table 2 pair, derived quantities, ISO 6336-1 stiffness);
2. the schemes: the paper's Table 3 coefficients and their physical amounts under our
   reading of b, and our GA optima (Table 3 analogue);
3. TCA: geometric transmission error over a mesh cycle per scheme;
4. LTE curves, unmodified vs modified, at 100, 300, 400 N·m (Figs. 14–16);
5. TVMS curves at the same loads (Figs. 17–19);
6. acceleration along the line of action over a mesh period, per load and scheme
   (Figs. 20–26);
7. Table 4 analogue next to the paper's printed Table 4;
8. the objective (Eq. 34) over the physical (tip relief, crown) plane with the optima
   marked (a grid evaluated through :class:`gear_twin.core.optimize.evaluator.Evaluator`);
9. peak-to-peak LTE vs load per scheme;
10. measured vs simulated LTE (when a measured bag is given) — against a simulated bag
    or, without one, against the core LTCA of the LTE-experiment scheme;
11. the twin's recordings (when the demo hands over their analysis);
12. the Pareto front (NSGA-II: RMS acceleration, contact pressure, LTE ptp), knee marked;
13. the harmonic decomposition of X (share of X² and amplification per mesh harmonic);
14. the uncertainty of the recommendation under the unpublished parameters (tornado).
15. modes of the 12-DOF model (natural frequencies, mesh strain-energy shares);
16. run-ups (X against speed per load) and Campbell charts;
17. the duty cycle (WLTC class 3b): torque × speed histogram, Eq. 34 over it, a GA over
    it, and X over the torque × speed plane as heat maps.
18. misalignment: load distribution along the face, K_Hβ of the LTCA against
    ISO 6336-1 method C, the contact pattern and the robust objective of the schemes;
19. the flank-modification sheet of the recommended design (ISO 21771 terms, K-chart,
    topography CSV).

A :class:`ReportBuilder` carries what the sections share: ONE
:class:`~gear_twin.core.pair.GearPair` (geometry, compliance, gaps, LTCA per torque, TVMS
fits — every section computes through its caches) and the
:class:`~gear_twin.core.optimize.objective.EvaluationContext` on that same pair, the
schemes shown, and what the page collects (sections, figures, numbers, skips). Page HTML
lives in :mod:`gear_twin.report.html`, plotting helpers in :mod:`gear_twin.report.figures`.

A section whose input is missing says so in the page (one line, why) instead of
failing the report. ``quick=True`` uses coarse grids and a token GA (for tests and
a first look); the page says so.

Example
-------
>>> import tempfile
>>> res = build_report(out_dir=tempfile.mkdtemp(), quick=True, progress=None)  # doctest: +SKIP
>>> sorted(res["figures"])[:2]                                                 # doctest: +SKIP
['accel_ours', 'accel_paper']
"""
from __future__ import annotations

import json
import os
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any
from collections.abc import Callable, Iterator, Mapping

from gear_twin.config import Config, Scheme, load_config
from gear_twin.core import GearGeometry, GearPair
from gear_twin.core.optimize import EvaluationContext, Evaluator
from gear_twin.errors import DataError
from gear_twin.report import paper_tables
from gear_twin.report.answer import build_answer
from gear_twin.report.figures import pyplot, save_figure
from gear_twin.report.html import jsonable, numbered, render_page, skip_html
from gear_twin.report.pdf import write_pdf
from gear_twin.report.sections import (accel, decomposition, duty_cycle, flank_sheet, geometry, lte,
                                       measured_vs_simulated, misalignment, modes, objective_map,
                                       pareto, ptp_vs_load, run_up, schemes, table4, tca, tvms,
                                       twin_recordings, uncertainty)

#: process-pool size of the report's own evaluator (full mode), at most the cores
POOL_WORKERS = 2

QUICK_NOTE = ("Quick mode: coarse grids (TCA 24 positions, 6×5 objective map, 4 "
              "loads for the ptp curve) and a token GA (population 6, 2 generations) "
              "— for tests and a first look, not for conclusions.")


class ReportBuilder:
    """What the sections share: the pair and its evaluation context, the schemes shown,
    and the collected sections, figures and numbers; see :func:`build_report`.

    ``pair``: a :class:`GearPair` of ``cfg`` to compute on (default: a new one).
    """

    def __init__(self, cfg: Config, out_dir: Path, quick: bool,
                 progress: Callable[[str], None] | None, pair: GearPair | None = None) -> None:
        pyplot()                                    # the Agg backend before any figure
        self.pair = pair if pair is not None else GearPair(cfg)
        self.ctx = EvaluationContext.from_config(cfg, pair=self.pair)
        self.out = out_dir
        self.quick = quick
        self._say = progress or (lambda _m: None)
        self.sections: list[tuple[str, str, str]] = []     # (id, title, html)
        self.figures: dict[str, str] = {}
        self.numbers: dict[str, Any] = {}
        self.skipped: dict[str, str] = {}
        #: the schemes shown, by name (see :func:`gear_twin.report.sections.schemes.scheme_set`)
        self.schemes: dict[str, Scheme] = {}
        #: our GA's Table 3 rows by name (their exact physical amounts)
        self.ga_rows: dict[str, Mapping[str, Any]] = {}
        self.t0 = time.perf_counter()

    # ------------------------------------------------------------------ core objects
    @property
    def cfg(self) -> Config:
        return self.pair.cfg

    @property
    def geo(self) -> GearGeometry:
        return self.pair.geo

    @property
    def model(self):
        """The dynamic model (Eq. 35) of the evaluation context."""
        return self.ctx.model

    @contextmanager
    def evaluator(self, given: Evaluator | None) -> Iterator[Evaluator]:
        """``given``, or an own evaluator on :attr:`ctx` (serial in quick mode, else a
        process pool of at most ``POOL_WORKERS``) closed on exit."""
        if given is not None:
            yield given
            return
        ev = Evaluator(self.ctx, backend="serial" if self.quick else "pool",
                       workers=None if self.quick else min(POOL_WORKERS, os.cpu_count() or 1))
        try:
            yield ev
        finally:
            ev.close()

    # ------------------------------------------------------------------ output
    @property
    def elapsed_s(self) -> float:
        return time.perf_counter() - self.t0

    def say(self, msg: str) -> None:
        self._say(f"report: {msg} ({self.elapsed_s:.1f} s)")

    def add(self, sid: str, title: str, body: str) -> None:
        self.sections.append((sid, title, body))

    def skip(self, sid: str, title: str, why: str) -> None:
        self.skipped[sid] = why
        self.add(sid, title, skip_html(why))
        self._say(f"report: {title}: skipped ({why})")

    def save(self, fig, name: str) -> str:
        """Save ``fig`` as ``fig_<name>.png``, register it; returns the file name."""
        path = save_figure(fig, self.out / f"fig_{name}.png")
        self.figures[name] = str(path)
        return path.name


def build_report(cfg=None, out_dir: str | Path = "reports/latest", *, quick: bool = False,
                 measured: str | Path | None = None, simulated: str | Path | None = None,
                 schemes_result: Mapping | None = None, twin: Mapping | None = None,
                 evaluator=None, run_ga: bool = True, measured_note: str | None = None,
                 pdf: bool | None = None,
                 progress: Callable[[str], None] | None = print) -> dict:
    """Compute and write the report (see the module docstring).

    Parameters
    ----------
    cfg : a :class:`gear_twin.config.loader.Config` (default: the embedded default).
    out_dir : folder for ``index.html``, ``report.json`` and the PNGs (created).
    quick : coarse grids and a token GA (population 6, 2 generations).
    measured, simulated : bags for section 10 (``simulated`` optional).
    measured_note : a caveat printed above section 10 (e.g. "synthetic data").
    schemes_result : a :func:`gear_twin.core.optimize.schemes.run` result to reuse (the demo's GA).
    twin : per-recording summaries for section 11 (the demo's).
    evaluator : an open :class:`gear_twin.core.optimize.evaluator.Evaluator` to reuse (its
        context's :class:`~gear_twin.core.pair.GearPair` too, when it is of ``cfg``).
    run_ga : compute the Table 3 analogue if ``schemes_result`` is not given.
    pdf : also write ``report.pdf`` (:mod:`gear_twin.report.pdf`); None: unless ``quick``
        (a first look; the PDF is for the report one files).
    progress : callable receiving progress lines (None: silent).

    Returns ``{"html", "json", "figures", "answer", "numbers", "skipped", "schemes"}``
    (``answer``: the summary lines at the top of the page, :mod:`gear_twin.report.answer`).
    """

    cfg = cfg or load_config()
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DataError(f"cannot create the report folder {str(out)!r}: "
                        f"{exc.strerror}") from None
    for p in (measured, simulated):
        if p is not None and not Path(p).exists():
            raise DataError(f"bag {str(p)!r} does not exist")
    # the caller's evaluator already holds a pair of this config: share its caches
    shared = evaluator.ctx.pair if evaluator is not None else None
    b = ReportBuilder(cfg, out, quick, progress,
                      pair=shared if shared is not None and shared.cfg == cfg else None)
    notes = [QUICK_NOTE] if quick else []
    steps = 19
    b.say(f"[1/{steps}] geometry")
    geometry.add_section(b)

    if schemes_result is None and run_ga:
        pop, gens = paper_tables.QUICK_GA
        b.say(f"[2/{steps}] Table 3 / 4 analogues: GA "
              f"({f'population {pop}, {gens} generations' if quick else 'cfg.optimizer settings'})")
    res, ga_note = paper_tables.schemes_result(b, schemes_result, run_ga, evaluator,
                                               progress=bool(progress))
    t3 = paper_tables.table3_rows(res)
    b.ga_rows = {r["name"]: r for r in t3}
    b.schemes = schemes.scheme_set(cfg, t3)
    schemes.add_section(b, t3, ga_note)
    b.say(f"[3/{steps}] TCA")
    tca.add_section(b)
    b.say(f"[4/{steps}] LTE curves")
    lte.add_section(b)
    b.say(f"[5/{steps}] TVMS curves")
    tvms.add_section(b)
    b.say(f"[6/{steps}] LOA acceleration")
    accel.add_section(b)
    b.say(f"[7/{steps}] Table 4 analogue")
    table4.add_section(b, paper_tables.table4_rows(b, res), paper_tables.claim(res))
    b.say(f"[8/{steps}] objective map")
    objective_map.add_section(b, evaluator)
    b.say(f"[9/{steps}] ptp LTE vs load")
    ptp_vs_load.add_section(b)
    b.say(f"[10/{steps}] measured vs simulated")
    measured_vs_simulated.add_section(b, measured, simulated, measured_note)
    b.say(f"[11/{steps}] twin recordings")
    twin_recordings.add_section(b, twin)
    b.say(f"[12/{steps}] Pareto front")
    pareto.add_section(b, evaluator)
    b.say(f"[13/{steps}] harmonic decomposition")
    decomposition.add_section(b)
    b.say(f"[14/{steps}] uncertainty")
    uncertainty.add_section(b)
    b.say(f"[15/{steps}] modes")
    modes.add_section(b)
    b.say(f"[16/{steps}] run-ups")
    run_up.add_section(b)
    b.say(f"[17/{steps}] duty cycle")
    duty_cycle.add_section(b, POOL_WORKERS)
    b.say(f"[18/{steps}] misalignment, K_Hbeta, robust objective")
    misalignment.add_section(b)
    b.say(f"[19/{steps}] flank modification sheet")
    flank_sheet.add_section(b)

    ans = build_answer(b.numbers, b.pair, cfg.lte_experiment)
    b.numbers["answer"] = {"lines": list(ans.lines), **ans.data}
    page = out / "index.html"
    if pdf is None:
        pdf = not quick
    page.write_text(render_page(b.sections, notes, b.elapsed_s, ans.html(), pdf=pdf),
                    encoding="utf-8")
    if pdf:
        b.say("PDF")
        pages = write_pdf(out / "report.pdf", "gear_twin — helical-gear modification report",
                          list(ans.lines) + list(notes), numbered(b.sections), out)
        b.numbers["pdf_pages"] = pages
    js = out / "report.json"
    shown = {n: schemes.scheme_json(b, s) for n, s in b.schemes.items()}
    data = {"config": cfg.source, "quick": quick, "figures": b.figures,
            "skipped": b.skipped, "numbers": b.numbers, "schemes": shown}
    js.write_text(json.dumps(jsonable(data), indent=1), encoding="utf-8")
    b.say(f"written {page}")
    return {"html": str(page), "json": str(js), "figures": dict(b.figures),
            "answer": list(ans.lines),
            "numbers": b.numbers, "skipped": dict(b.skipped), "schemes": shown}
