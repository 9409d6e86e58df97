"""The HTML report: one page with PNG figures and the Table 3 / Table 4 analogues.

:func:`build_report` computes everything from the science core on a config (the
embedded default unless given) and writes ``<out>/index.html``, ``<out>/report.json``
(every number shown) and ``<out>/fig_*.png`` (matplotlib, Agg backend: no display
needed). Sections, each with the paper's counterpart named:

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
11. the twin's recordings (when the demo hands over their analysis).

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

import html
import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from gear_twin.analysis import compare as cmp
from gear_twin.config.loader import load_config
from gear_twin.core.contact.ltca import solve_many
from gear_twin.core.contact.tvms import fit
from gear_twin.core.flank.modification import Modification, PhysicalModification
from gear_twin.core.flank.physical import to_physical
from gear_twin.core.flank.tca import run_tca
from gear_twin.core.geometry import GearGeometry
from gear_twin.core.optimize.evaluator import Evaluator
from gear_twin.core.optimize.objective import EvaluationContext
from gear_twin.core.optimize.schemes import run as run_schemes
from gear_twin.core.optimize.schemes import table4
from gear_twin.core.pair import GearPair
from gear_twin.errors import DataError
from gear_twin.units import to_um

#: loads of the paper's Figs. 14-19 (N·m) and their single-load schemes
FIG_LOADS = (100.0, 300.0, 400.0)
FIG_SCHEME = {100.0: "scheme1", 300.0: "scheme2", 400.0: "scheme3"}
OURS_FOR = {100.0: "ours_100", 300.0: "ours_300", 400.0: "ours_400"}

COLORS = {"unmodified": "black", "scheme1": "C0", "scheme2": "C1", "scheme3": "C2",
          "scheme4": "C3", "ours_100": "C0", "ours_300": "C1", "ours_400": "C2",
          "ours_full": "C3"}


def _color(name: str) -> str:
    return COLORS.get(name.replace("paper_", ""), "C4")


def _style(name: str) -> dict:
    if name == "unmodified":
        return {"color": "black", "lw": 1.6}
    if name.startswith("paper_"):
        return {"color": _color(name), "lw": 1.3, "ls": "--"}
    return {"color": _color(name), "lw": 1.6}


def _legend_below(ax, ncol: int = 1, fontsize: float = 7.5, **kw) -> None:
    """A legend under the axes (never over the curves)."""
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=ncol,
              fontsize=fontsize, frameon=False, **kw)


@dataclass
class _Scheme:
    name: str
    label: str
    a: float
    b: float
    tip_relief_um: float | None = None
    crown_um: float | None = None


def _fmt(v: Any, digits: int = 4) -> str:
    """Numbers as printed in the HTML tables (and checked by the tests)."""
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        if not math.isfinite(v):
            return "–"
        if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e6):
            return f"{v:.{digits}e}"
        return f"{v:.{digits}f}"
    return html.escape(str(v))


def _sig(v: Any, n: int = 4) -> str:
    """A coefficient to ``n`` significant digits (a and b of the paper: 1.048e-02)."""
    if v is None or not isinstance(v, (int, float, np.floating)) or not math.isfinite(v):
        return "–"
    return "0" if v == 0 else f"{v:.{n - 1}e}"


def _table(headers: Sequence[str], rows: Sequence[Sequence[Any]], digits: int = 4,
           cls: str = "") -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{c if isinstance(c, _Raw) else _fmt(c, digits)}"
                                    f"</td>" for c in r) + "</tr>" for r in rows)
    return f'<table class="{cls}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


class _Raw(str):
    """HTML that the table helper must not escape."""


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    return obj


# =========================================================================== builder
class ReportBuilder:
    """Collects sections, figures and numbers; see :func:`build_report`."""

    def __init__(self, cfg, out_dir: Path, quick: bool,
                 progress: Callable[[str], None] | None) -> None:
        import matplotlib
        matplotlib.use("Agg")
        self.cfg = cfg
        self.out = out_dir
        self.quick = quick
        self._say = progress or (lambda _m: None)
        self.sections: list[tuple[str, str, str]] = []     # (id, title, html)
        self.figures: dict[str, str] = {}
        self.numbers: dict[str, Any] = {}
        self.skipped: dict[str, str] = {}
        self._geo = self._comp = self._ctx = self._dyn = None
        self._ltca_cache: dict = {}
        self._tvms_cache: dict = {}
        self.t0 = time.perf_counter()

    # ------------------------------------------------------------------ core objects
    @property
    def geo(self):
        if self._geo is None:
            self._geo = GearGeometry.from_config(self.cfg)
        return self._geo

    @property
    def comp(self):
        if self._comp is None:
            self._comp = GearPair(self.cfg, self.geo).compliance
        return self._comp

    @property
    def ctx(self):
        if self._ctx is None:
            self._ctx = EvaluationContext.from_config(self.cfg, geo=self.geo)
        return self._ctx

    @property
    def dyn(self):
        if self._dyn is None:
            self._dyn = self.ctx.model
        return self._dyn

    def modification(self, s: _Scheme):
        return Modification(float(s.a), float(s.b))

    def ltca(self, s: _Scheme, torques: Sequence[float]):
        """LTCA results of scheme ``s`` at ``torques`` (cached per scheme and torque)."""
        key = (s.a, s.b)
        cache = self._ltca_cache.setdefault(key, {})
        todo = [float(T) for T in torques if float(T) not in cache]
        if todo:
            gaps = cache.get("_gaps")
            if gaps is None:
                gaps = cache["_gaps"] = GearPair(self.cfg, self.geo, self.comp).gaps(
                    self.modification(s))
            for T, r in zip(todo, solve_many(self.comp, gaps, todo)):
                cache[T] = r
        return [cache[float(T)] for T in torques]

    def tvms(self, s: _Scheme):
        key = (s.a, s.b)
        if key not in self._tvms_cache:
            self._tvms_cache[key] = fit(self.ltca(s, self.cfg.ltca.fit_loads),
                                        self.cfg.ltca.stiffness_definition)
        return self._tvms_cache[key]

    # ------------------------------------------------------------------ output
    def say(self, msg: str) -> None:
        self._say(f"report: {msg} ({time.perf_counter() - self.t0:.1f} s)")

    def add(self, sid: str, title: str, body: str) -> None:
        self.sections.append((sid, title, body))

    def skip(self, sid: str, title: str, why: str) -> None:
        self.skipped[sid] = why
        self.add(sid, title, f'<p class="skip">Skipped: {html.escape(why)}</p>')
        self._say(f"report: {title}: skipped ({why})")

    def save(self, fig, name: str) -> str:
        import matplotlib.pyplot as plt
        path = self.out / f"fig_{name}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        self.figures[name] = str(path)
        return path.name

    def img(self, file: str, caption: str) -> str:
        return (f'<figure><img src="{html.escape(file)}" alt="{html.escape(caption)}">'
                f'<figcaption>{caption}</figcaption></figure>')


# =========================================================================== schemes
def _scheme_set(b: ReportBuilder, table3: Sequence[Mapping] | None) -> dict[str, _Scheme]:
    """unmodified, the paper's Table 3 rows (paper_scheme1..4), our GA rows (ours_*)."""

    out: dict[str, _Scheme] = {"unmodified": _Scheme("unmodified", "Unmodified", 0.0, 0.0,
                                                     0.0, 0.0)}
    for s in b.cfg.schemes:
        ph = to_physical(Modification(s.a, s.b), b.geo, b.cfg.modification)
        num = s.name.replace("scheme", "")
        out[f"paper_{s.name}"] = _Scheme(f"paper_{s.name}", f"Paper scheme {num} (printed a, b)",
                                        s.a, s.b, to_um(ph.tip_relief), to_um(ph.crown))
    names = {"ours_100": "Ours, 100 N·m", "ours_300": "Ours, 300 N·m",
             "ours_400": "Ours, 400 N·m", "ours_full": "Ours, full range"}
    for r in table3 or ():
        out[r["name"]] = _Scheme(r["name"], names.get(r["name"], r["label"]), r["a"], r["b"],
                                 r.get("tip_relief_um"), r.get("crown_um"))
    return out


def _section_geometry(b: ReportBuilder) -> None:
    s = b.geo.summary()
    b.numbers["geometry"] = s
    iso = s["iso6336"]

    def pr(key, scale=1.0, d=4):
        v = s[key]
        return [v[0] * scale, v[1] * scale] if isinstance(v, (list, tuple)) else [v * scale, None]

    rows = [["teeth z", *b.cfg.pair.teeth],
            ["normal module m_n (mm)", b.cfg.pair.normal_module * 1e3, None],
            ["normal pressure angle (deg)", math.degrees(b.cfg.pair.normal_pressure_angle), None],
            ["helix angle β (deg)", math.degrees(b.cfg.pair.helix_angle), None],
            ["profile shift x", *b.cfg.pair.profile_shift],
            ["face width (mm)", *(w * 1e3 for w in b.cfg.pair.face_width)],
            ["pitch diameter d (mm)", *pr("pitch_diameter_mm")],
            ["base diameter d_b (mm)", *pr("base_diameter_mm")],
            ["tip diameter d_a (mm)", *pr("tip_diameter_mm")],
            ["root diameter d_f (mm)", *pr("root_diameter_mm")],
            ["blank mass (kg)", *pr("mass_kg")],
            ["center distance a (mm)", s["center_distance_mm"], None],
            ["working pressure angle (deg)", s["working_pressure_angle_deg"], None],
            ["base helix angle β_b (deg)", s["base_helix_angle_deg"], None],
            ["transverse contact ratio ε_α", s["transverse_contact_ratio"], None],
            ["overlap ratio ε_β", s["overlap_ratio"], None],
            ["gear ratio i12", s["gear_ratio"], None],
            ["ISO 6336-1 c′ (N/(mm·µm))", iso["single_stiffness"], None],
            ["ISO 6336-1 c_γα (N/(mm·µm))", iso["mesh_stiffness_alpha"], None]]
    b.add("geometry", "1. Geometry of the pair (paper Table 2)",
          "<p>The embedded default pair (config <code>" + html.escape(b.cfg.source) +
          "</code>); values the paper does not give follow DESIGN.md §5.</p>" +
          _table(["quantity", "pinion", "gear"], rows))


def _section_schemes(b: ReportBuilder, schemes: dict[str, _Scheme], res: Mapping | None,
                     ga_note: str) -> None:
    unit = b.cfg.modification.axial_length_unit
    rows = []
    for s in schemes.values():
        if s.name.startswith("paper_") or s.name == "unmodified":
            rows.append([s.label, _Raw(_sig(s.a)), _Raw(_sig(s.b)), s.tip_relief_um,
                         s.crown_um])
    body = (f"<p>The paper's coefficients (Table 3) read with b per {unit} "
            f"(<code>modification.axial_length_unit</code>; DESIGN.md §4) and their physical "
            f"amounts on our generated pinion flank: profile relief at the active tip and "
            f"crown at the face ends.</p>"
            + _table(["scheme", "a (1/mm)", f"b (1/{unit})", "tip relief (µm)", "crown (µm)"],
                     rows))
    t3 = (res or {}).get("table3") or []
    if t3:
        rows = []
        for r in t3:
            p = (r.get("paper") or {})
            pn = p.get("name")
            ps = schemes.get(f"paper_{pn}") if pn else None
            loads = sorted({c["torque_Nm"] for c in r["conditions"]})
            rows.append([schemes[r["name"]].label,
                         f"{loads[0]:g}" if len(loads) == 1 else f"{loads[0]:g}–{loads[-1]:g}",
                         _Raw(_sig(r["a"])), _Raw(_sig(r["b"])), r["tip_relief_um"],
                         r["crown_um"], r["objective_m_s2"],
                         _Raw(_sig(p.get("a"))), _Raw(_sig(p.get("b"))),
                         ps.tip_relief_um if ps else None, ps.crown_um if ps else None])
        body += ("<h3>Table 3 analogue: our GA optima next to the paper's printed rows</h3>"
                 f"<p>{html.escape(ga_note)}</p>" +
                 _table(["our scheme", "loads (N·m)", "a (1/mm)", f"b (1/{unit})",
                         "tip relief (µm)", "crown (µm)", "objective Eq. 34 (m/s²)",
                         "paper a", "paper b", "paper tip relief (µm)", "paper crown (µm)"],
                        rows))
        b.numbers["table3"] = t3
    else:
        body += f'<p class="skip">Table 3 analogue: {html.escape(ga_note)}</p>'
    b.add("schemes", "2. Modification schemes (paper Table 3)", body)


def _section_tca(b: ReportBuilder, schemes: dict[str, _Scheme]) -> None:
    import matplotlib.pyplot as plt

    n = 24 if b.quick else b.cfg.ltca.positions_per_mesh_cycle
    fig, ax = plt.subplots(figsize=(9, 5.6))
    rows = []
    out = {}
    for s in schemes.values():
        r = run_tca(b.geo, b.modification(s), b.cfg.modification, n_positions=n,
                    points_per_line=12 if b.quick else b.cfg.ltca.points_per_contact_line)
        ph = np.append(r.phases, 1.0)
        te = np.append(r.te_arcsec, r.te_arcsec[0])
        ax.plot(ph, te, label=f"{s.label}: ptp {r.te_ptp_arcsec:.2f}″", **_style(s.name))
        rows.append([s.label, r.te_ptp_arcsec, float(np.mean(r.te_arcsec))])
        out[s.name] = {"te_ptp_arcsec": r.te_ptp_arcsec,
                       "te_mean_arcsec": float(np.mean(r.te_arcsec))}
    ax.set_xlabel("mesh phase (fraction of a mesh cycle)")
    ax.set_ylabel("geometric TE (arcsec of the gear, lag > 0)")
    ax.set_title("Unloaded TCA: geometric transmission error over one mesh cycle")
    ax.set_xlim(0, 1)
    ax.grid(alpha=0.3)
    _legend_below(ax, ncol=2)
    fig.tight_layout()
    f = b.save(fig, "tca_te")
    b.numbers["tca"] = out
    b.add("tca", "3. TCA: geometric transmission error",
          b.img(f, "Geometric TE (no load) of each scheme over one mesh cycle; dashed: the "
                   "paper's printed coefficients, solid: unmodified and our GA optima.") +
          _table(["scheme", "TE ptp (arcsec)", "TE mean (arcsec)"], rows, 3))


def _pairs_for(load: float, schemes: dict[str, _Scheme]) -> list[_Scheme]:
    out = [schemes["unmodified"]]
    p = schemes.get(f"paper_{FIG_SCHEME[load]}")
    if p:
        out.append(p)
    o = schemes.get(OURS_FOR[load])
    if o:
        out.append(o)
    return out


def _section_lte(b: ReportBuilder, schemes: dict[str, _Scheme]) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 5.2), sharey=False)
    rows, out = [], {}
    for ax, T, figno in zip(axes, FIG_LOADS, (14, 15, 16)):
        for s in _pairs_for(T, schemes):
            r = b.ltca(s, [T])[0]
            ph = np.append(r.phases, 1.0)
            lte = np.append(r.lte_arcsec, r.lte_arcsec[0]) - r.lte_mean_arcsec
            ax.plot(ph, lte, label=f"{s.label}: ptp {r.lte_ptp_arcsec:.2f}″, mean "
                                   f"{r.lte_mean_arcsec:.1f}″", **_style(s.name))
            rows.append([f"{T:g}", s.label, r.lte_ptp_arcsec, r.lte_mean_arcsec,
                         float(np.ptp(r.lte_um))])
            out.setdefault(f"{T:g}", {})[s.name] = {"ptp_arcsec": r.lte_ptp_arcsec,
                                                    "mean_arcsec": r.lte_mean_arcsec}
        ax.set_title(f"Fig. {figno} analogue: {T:g} N·m", fontsize=10)
        ax.set_xlabel("mesh phase (fraction of a mesh cycle)")
        ax.set_xlim(0, 1)
        ax.grid(alpha=0.3)
        _legend_below(ax)
    axes[0].set_ylabel("loaded TE − its mean (arcsec of the gear, lag > 0)")
    fig.suptitle("LTCA: loaded transmission error over a mesh cycle, unmodified vs "
                 "modified (mean removed; the means are in the legends)", fontsize=11)
    fig.tight_layout()
    f = b.save(fig, "lte_curves")
    b.numbers["lte_curves"] = out
    b.add("lte", "4. LTE curves at 100, 300, 400 N·m (paper Figs. 14–16)",
          b.img(f, "Loaded TE over one mesh cycle, its mean (the elastic approach plus the "
                   "relief the load has to close) removed so that the fluctuations compare. "
                   "Each load: unmodified, the paper's scheme optimised for that load "
                   "(printed a, b; dashed) and our GA optimum for that load (solid).") +
          _table(["load (N·m)", "scheme", "LTE ptp (arcsec)", "LTE mean (arcsec)",
                  "LTE ptp (µm, transverse LOA)"], rows, 3))


def _section_tvms(b: ReportBuilder, schemes: dict[str, _Scheme]) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 5.2))
    rows, out = [], {}
    for ax, T, figno in zip(axes, FIG_LOADS, (17, 18, 19)):
        for s in _pairs_for(T, schemes):
            model = b.tvms(s)
            k = model.stiffness(T) / 1e6        # N/µm
            ph = np.append(model.phases, 1.0)
            ax.plot(ph, np.append(k, k[0]),
                    label=f"{s.label}: mean {k.mean():.0f}, ptp {np.ptp(k):.0f}",
                    **_style(s.name))
            rows.append([f"{T:g}", s.label, float(k.mean()), float(np.ptp(k)),
                         float(np.ptp(k) / k.mean())])
            out.setdefault(f"{T:g}", {})[s.name] = {"mean_N_per_um": float(k.mean()),
                                                    "ptp_N_per_um": float(np.ptp(k))}
        ax.set_title(f"Fig. {figno} analogue: {T:g} N·m", fontsize=10)
        ax.set_xlabel("mesh phase (fraction of a mesh cycle)")
        ax.set_xlim(0, 1)
        ax.grid(alpha=0.3)
        _legend_below(ax, title="mesh stiffness (N/µm)", title_fontsize=7.5)
    axes[0].set_ylabel("mesh stiffness k_m (N/µm, normal direction)")
    fig.suptitle(f"TVMS from the three-load fit (Eq. 23, loads "
                 f"{', '.join(f'{x:g}' for x in b.cfg.ltca.fit_loads)} N·m; "
                 f"{b.cfg.ltca.stiffness_definition} stiffness)", fontsize=11)
    fig.tight_layout()
    f = b.save(fig, "tvms")
    b.numbers["tvms"] = out
    b.add("tvms", "5. TVMS curves (paper Figs. 17–19)",
          b.img(f, "Time-varying mesh stiffness over one mesh cycle at the loads of Figs. "
                   "17–19 (the paper's claim: modification lowers the ripple and raises "
                   "the mean).") +
          _table(["load (N·m)", "scheme", "mean (N/µm)", "ptp (N/µm)", "ptp / mean"],
                 rows, 2))


def _accel_figure(b: ReportBuilder, names: Sequence[str], schemes: dict[str, _Scheme],
                  tag: str, title: str) -> tuple[str, dict]:
    import matplotlib.pyplot as plt

    loads = list(b.cfg.operating.loads)
    speed = b.cfg.operating.speeds_rpm[0]
    rec = b.dyn.receptance(speed)
    ncol = 4
    nrow = math.ceil((len(loads) + 1) / ncol)      # one cell for the legend
    fig, axes = plt.subplots(nrow, ncol, figsize=(14, 3.2 * nrow), squeeze=False)
    out: dict = {}
    handles = []
    for i, T in enumerate(loads):
        ax = axes[i // ncol][i % ncol]
        peaks = {}
        for n in names:
            s = schemes[n]
            ss = b.dyn.steady_state(b.tvms(s).stiffness(T), T, speed, receptance=rec,
                                    points=192)
            t_ms = np.append(ss.time_s, ss.time_s[-1] + ss.time_s[1]) * 1e3
            a = np.append(ss.loa_accel_m_s2, ss.loa_accel_m_s2[0])
            h, = ax.plot(t_ms, a, label=s.label, **_style(n))
            peaks[n] = float(np.max(np.abs(a)))
            if i == 0:
                handles.append(h)
            out.setdefault(f"{T:g}", {})[n] = ss.rms_accel_m_s2
        ptitle = f"Fig. {20 + i} analogue: {T:g} N·m"
        others = [v for k, v in peaks.items() if k != "unmodified"]
        if "unmodified" in peaks and others and peaks["unmodified"] > 3 * max(others):
            # the unmodified pair would flatten the modified ones: clip it, say so
            lim = 1.25 * max(others)
            ax.set_ylim(-lim, lim)
            ptitle += f"\n(unmodified clipped: peak ±{peaks['unmodified']:.0f} m/s²)"
        ax.set_title(ptitle, fontsize=9)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=8)
        if i % ncol == 0:
            ax.set_ylabel("LOA acceleration (m/s²)", fontsize=8)
        ax.set_xlabel("time in one mesh period (ms)", fontsize=8)
        ax.set_xlim(0, t_ms[-1])
    for j in range(len(loads), nrow * ncol):
        axes[j // ncol][j % ncol].axis("off")
    lax = axes[len(loads) // ncol][len(loads) % ncol]
    lax.legend(handles=handles, loc="center", fontsize=8.5, frameon=False,
               title="scheme (RMS per load: section 7)", title_fontsize=8.5)
    fig.suptitle(f"{title} — periodic steady state at {speed:g} rpm (harmonic balance)",
                 fontsize=11)
    fig.tight_layout()
    return b.save(fig, f"accel_{tag}"), out


def _section_accel(b: ReportBuilder, schemes: dict[str, _Scheme]) -> None:
    body = ""
    ours = [n for n in ("ours_100", "ours_300", "ours_400", "ours_full") if n in schemes]
    res = {}
    if ours:
        f, res["ours"] = _accel_figure(b, ours + ["unmodified"], schemes, "ours",
                                       "Our four GA schemes and the unmodified pair")
        body += b.img(f, "Acceleration along the line of action (Ÿ of Eq. 35) over one "
                         "mesh period, per working load: our four GA schemes and the "
                         "unmodified pair (clipped where it would flatten the others; "
                         "its peak is in the panel title); the RMS values (Eq. 35) are "
                         "in section 7.")
    paper = [f"paper_{s.name}" for s in b.cfg.schemes]
    f, res["paper"] = _accel_figure(b, paper + ["unmodified"], schemes, "paper",
                                    "The paper's printed Table 3 coefficients under our model")
    body += b.img(f, "The same for the paper's printed coefficients (b read per "
                     f"{b.cfg.modification.axial_length_unit}).")
    b.numbers["accel_rms"] = res
    b.add("accel", "6. Acceleration along the line of action (paper Figs. 20–26)", body)


def _section_table4(b: ReportBuilder, res: Mapping | None, schemes: dict[str, _Scheme]) -> None:
    if res and res.get("table4"):
        rows4 = list(res["table4"])
    else:
        sch = {n: (schemes[n].label, (schemes[n].a, schemes[n].b)) for n in schemes}
        rows4 = table4(b.ctx, sch)
    by = {r["name"]: r for r in rows4}
    ref = dict(b.cfg.paper_reference.get("table4_rms_m_s2", {}))
    loads = [float(x) for x in by[next(iter(by))]["loads_Nm"]]
    order = [n for n in ("ours_100", "ours_300", "ours_400", "ours_full") if n in by] + \
        [f"paper_{s.name}" for s in b.cfg.schemes if f"paper_{s.name}" in by] + \
        (["unmodified"] if "unmodified" in by else [])
    headers = ["load (N·m)"] + [schemes[n].label if n in schemes else n for n in order]
    rows = []
    for i, T in enumerate(loads):
        rows.append([f"{T:g}"] + [by[n]["rms_m_s2"][i] for n in order])
    rows.append([_Raw("<b>average (Eq. 34)</b>")] + [by[n]["average_m_s2"] for n in order])
    body = ("<p>RMS of the acceleration along the line of action (Eq. 35, m/s²) at "
            f"{b.cfg.operating.speeds_rpm[0]:g} rpm, computed by our model.</p>"
            + _table(headers, rows, 4, "wide"))
    if ref:
        cols = [c for c in ("scheme1", "scheme2", "scheme3", "scheme4", "unmodified") if c in ref]
        prow = []
        for i, T in enumerate(ref.get("loads_Nm", [])):
            prow.append([f"{float(T):g}"] + [ref[c][i] for c in cols])
        avg = ref.get("average", {})
        prow.append([_Raw("<b>average</b>")] + [avg.get(c) for c in cols])
        body += ("<h3>The paper's printed Table 4 (m/s², for comparison only)</h3>" +
                 _table(["load (N·m)"] + [c.replace("scheme", "Scheme ").replace(
                     "unmodified", "Unmodified") for c in cols], prow, 4, "wide"))
        # our model on the paper's coefficients vs the printed numbers
        rel = []
        for c in cols:
            n = "unmodified" if c == "unmodified" else f"paper_{c}"
            if n in by and c in avg:
                rel.append([schemes[n].label, by[n]["average_m_s2"], avg[c],
                            by[n]["average_m_s2"] / avg[c]])
        body += ("<p>Averages of our model on the printed coefficients against the "
                 "printed averages:</p>" +
                 _table(["scheme", "ours (m/s²)", "paper (m/s²)", "ratio"], rel, 4))
    claim = (res or {}).get("claim")
    if claim and claim.get("holds") is not None:
        body += (f"<p>The paper's claim on our four GA schemes — the full-range optimum has "
                 f"the lowest average: <b>{_fmt(claim['full_range_lowest_average'])}</b>; "
                 f"the single-load optima win only near their own load: "
                 f"<b>{_fmt(claim['single_load_wins_only_near_own_load'])}</b>. Winner per "
                 f"load: " + ", ".join(f"{float(k):g} N·m → {html.escape(schemes[v].label)}"
                                       for k, v in claim["winner_per_load"].items()) + ".</p>")
    b.numbers["table4"] = rows4
    b.numbers["claim"] = claim
    b.add("table4", "7. Table 4 analogue (RMS acceleration along the line of action)", body)


def _section_map(b: ReportBuilder, schemes: dict[str, _Scheme], evaluator) -> None:
    import matplotlib.pyplot as plt

    (t_lo, t_hi) = b.cfg.modification.tip_relief_bounds
    (c_lo, c_hi) = b.cfg.modification.crown_bounds
    nt, nc = (6, 5) if b.quick else (16, 13)
    tips = np.linspace(t_lo, t_hi, nt)
    crowns = np.linspace(c_lo, c_hi, nc)
    cands = [PhysicalModification(float(t), float(c)) for c in crowns for t in tips]
    own = evaluator is None
    ev = evaluator or Evaluator(b.ctx, backend="serial" if b.quick else "pool",
                                workers=None if b.quick else min(2, os.cpu_count() or 1))
    t0 = time.perf_counter()
    b.say(f"objective map: {len(cands)} evaluations on the {ev.backend} back end "
          f"({ev.workers} worker(s))")
    try:
        res = ev.map(cands)
    finally:
        if own:
            ev.close()
    dt = time.perf_counter() - t0
    F = np.array([r.objective for r in res]).reshape(nc, nt)
    fig, ax = plt.subplots(figsize=(9.5, 7.6))
    T, C = np.meshgrid(to_um(tips), to_um(crowns))
    pcm = ax.contourf(T, C, F, levels=20, cmap="viridis")
    ax.contour(T, C, F, levels=10, colors="white", linewidths=0.4, alpha=0.6)
    cb = fig.colorbar(pcm, ax=ax)
    cb.set_label("objective Eq. 34: mean RMS acceleration over the loads (m/s²)")
    i = int(np.argmin(F))
    ax.plot(T.ravel()[i], C.ravel()[i], "X", color="white", mec="black", ms=11,
            clip_on=False,
            label=f"grid minimum {F.ravel()[i]:.2f} m/s² at {T.ravel()[i]:.1f} / "
                  f"{C.ravel()[i]:.1f} µm")
    for n, s in schemes.items():
        if s.tip_relief_um is None or s.crown_um is None or n == "unmodified":
            continue
        marker = "o" if n.startswith("ours") else "s"
        inside = (to_um(t_lo) - 1e-9 <= s.tip_relief_um <= to_um(t_hi) + 1e-9 and
                  to_um(c_lo) - 1e-9 <= s.crown_um <= to_um(c_hi) + 1e-9)
        x = min(max(s.tip_relief_um, to_um(t_lo)), to_um(t_hi))
        y = min(max(s.crown_um, to_um(c_lo)), to_um(c_hi))
        ax.plot(x, y, marker, color=_color(n), mec="white", ms=9 if n == "ours_full" else 7,
                clip_on=False,
                label=f"{s.label}: {s.tip_relief_um:.1f} / {s.crown_um:.1f} µm" +
                ("" if inside else " (outside the box: drawn at its edge)"))
    ax.set_xlabel("tip relief of the pinion (µm)")
    ax.set_ylabel("crown at the pinion face ends (µm)")
    ax.set_title(f"Objective over the GA's search box ({nt}×{nc} grid); markers: tip "
                 f"relief / crown", fontsize=10)
    _legend_below(ax, ncol=2, fontsize=7)
    fig.tight_layout()
    f = b.save(fig, "objective_map")
    b.numbers["objective_map"] = {"tip_relief_um": (to_um(tips)).tolist(),
                                  "crown_um": (to_um(crowns)).tolist(),
                                  "objective_m_s2": F.tolist(),
                                  "grid_min": {"tip_relief_um": float(T.ravel()[i]),
                                               "crown_um": float(C.ravel()[i]),
                                               "objective_m_s2": float(F.ravel()[i])},
                                  "evaluations": len(cands), "elapsed_s": dt,
                                  "backend": ev.backend, "workers": ev.workers}
    b.add("map", "8. The objective over the (tip relief, crown) plane",
          b.img(f, f"Eq. 34 over the working range on a {nt}×{nc} grid of the GA's search "
                   f"box ({len(cands)} evaluations, {dt:.1f} s on the {ev.backend} "
                   f"evaluator). Circles: our GA optima; squares: the paper's printed "
                   f"coefficients converted to physical amounts."))


def _section_ptp_vs_load(b: ReportBuilder, schemes: dict[str, _Scheme]) -> None:
    import matplotlib.pyplot as plt

    loads = [100.0, 200.0, 300.0, 400.0] if b.quick else \
        [float(x) for x in np.arange(50.0, 451.0, 25.0)]
    names = ["unmodified"] + [f"paper_{s.name}" for s in b.cfg.schemes] + \
        [n for n in ("ours_100", "ours_300", "ours_400", "ours_full") if n in schemes]
    fig, ax = plt.subplots(figsize=(9, 6.2))
    out = {}
    for n in names:
        rs = b.ltca(schemes[n], loads)
        ptp = [r.lte_ptp_arcsec for r in rs]
        ax.plot(loads, ptp, marker="o", ms=3, label=schemes[n].label, **_style(n))
        out[n] = ptp
    lo, hi = min(b.cfg.operating.loads), max(b.cfg.operating.loads)
    ax.axvspan(lo, hi, color="0.9", zorder=0, label="working range (Section 3.2)")
    ax.set_xlabel("pinion torque (N·m)")
    ax.set_ylabel("LTE peak-to-peak over a mesh cycle (arcsec of the gear)")
    ax.set_title("Peak-to-peak LTE vs load (LTCA)")
    ax.grid(alpha=0.3)
    _legend_below(ax, ncol=2)
    fig.tight_layout()
    f = b.save(fig, "ptp_vs_load")
    b.numbers["ptp_vs_load"] = {"loads_Nm": loads, "ptp_arcsec": out}
    rows = [[schemes[n].label] + [out[n][loads.index(T)] for T in (100.0, 300.0, 400.0)
                                  if T in loads] for n in names]
    b.add("ptp", "9. Peak-to-peak LTE vs load",
          b.img(f, "LTCA peak-to-peak LTE per scheme over the loads; the shaded band is the "
                   "working range of the optimisation.") +
          _table(["scheme"] + [f"{T:g} N·m (arcsec)" for T in (100.0, 300.0, 400.0)
                               if T in loads], rows, 3))


def _section_measured(b: ReportBuilder, measured: str | Path | None,
                      simulated: str | Path | None, schemes: dict[str, _Scheme],
                      note: str | None = None) -> None:
    if measured is None:
        b.skip("measured", "10. Measured vs simulated LTE (paper Section 3.1, Figs. 12–13)",
               "no measured bag given (gear-twin report --measured BAG)")
        return

    exp = b.cfg.lte_experiment
    if simulated is not None:
        r = cmp.compare_bags(measured, simulated)
        labels = ("measured", "simulated (twin)")
        source = f"the twin recording <code>{html.escape(str(simulated))}</code>"
    else:
        s = schemes.get(f"paper_{exp.scheme}") or schemes["unmodified"]
        lt = b.ltca(s, [exp.torque])[0]
        r = cmp.compare_with_curve(measured, lt.phases, lt.lte_arcsec)
        labels = ("measured", "LTCA (core)")
        source = (f"the core LTCA of {html.escape(s.label)} at {exp.torque:g} N·m (no "
                  f"simulated bag given)")
    f = cmp.plot_compare(r, b.out / "fig_measured_vs_simulated.png", labels=labels)
    b.figures["measured_vs_simulated"] = f
    m, sm, rel = r["measured"], r["simulated"], r["relative"]
    rows = [["ptp per mesh cycle (arcsec)", m["ptp_arcsec"], sm["ptp_arcsec"],
             r["difference"]["ptp_arcsec"], _pct(rel["ptp_arcsec"])],
            ["ptp of the synchronous average (arcsec)", m["ptp_sync_average_arcsec"],
             sm["ptp_sync_average_arcsec"], r["difference"]["ptp_sync_average_arcsec"],
             _pct(rel["ptp_sync_average_arcsec"])]]
    for o in r["orders"]:
        if o["name"].startswith("mesh x") and int(o["name"][-1]) <= 3:
            rows.append([f"amplitude {o['name']} (arcsec)", o["measured_arcsec"],
                         o["simulated_arcsec"], o["difference_arcsec"], _pct(o["relative"])])
    ref = b.cfg.paper_reference.get("lte_experiment_ptp_arcsec", {})
    rows.append(["paper: LTE amplitude (arcsec)", ref.get("measured"), ref.get("simulated"),
                 None, _pct((ref["simulated"] - ref["measured"]) / ref["measured"])
                 if ref else "–"])
    b.numbers["measured_vs_simulated"] = cmp.without_curves(r)
    b.add("measured", "10. Measured vs simulated LTE (paper Section 3.1, Figs. 12–13)",
          (f'<p class="note">{html.escape(note)}</p>' if note else "") +
          f"<p>Measured bag <code>{html.escape(str(measured))}</code> against {source}, "
          f"aligned in the angle domain (the simulated curve shifted "
          f"{r['alignment']['shift_deg_pinion']:+.2f} deg of pinion rotation).</p>" +
          b.img(Path(f).name, "LTE of the two on a common pinion-angle grid, their "
                              "mesh-synchronous averages and the order amplitudes.") +
          _table(["quantity", "measured", "simulated", "difference", "relative"], rows, 3))


def _pct(v) -> str:
    if v is None or isinstance(v, str):
        return v or "–"
    return f"{100 * v:+.2f} %"


def _section_twin(b: ReportBuilder, twin: Mapping | None) -> None:
    if not twin:
        b.skip("twin", "11. The twin's recordings",
               "no recordings handed over (gear-twin demo records them)")
        return
    body = ""
    for key, info in twin.items():
        body += f"<h3>{html.escape(info.get('title', key))}</h3>"
        if info.get("skipped"):
            body += f'<p class="skip">Skipped: {html.escape(info["skipped"])}</p>'
            continue
        body += f"<p>Bag <code>{html.escape(str(info.get('bag')))}</code>"
        if info.get("note"):
            body += f" — {html.escape(info['note'])}"
        body += "</p>"
        if info.get("rows"):
            body += _table(info["headers"], info["rows"], info.get("digits", 4), "wide")
        if info.get("figure"):
            b.figures[f"twin_{key}"] = info["figure"]
            body += b.img(Path(info["figure"]).name, info.get("caption", ""))
    b.numbers["twin"] = _jsonable(twin)
    b.add("twin", "11. The twin's recordings", body)


# =========================================================================== page
_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1400px;
margin:1.5em auto;padding:0 1em;color:#222;line-height:1.45}
h1{font-size:1.6em}h2{margin-top:2em;border-bottom:1px solid #ccc;padding-bottom:.2em}
table{border-collapse:collapse;margin:.6em 0 1.2em;font-size:.88em}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:right}
th{background:#f2f2f2}td:first-child,th:first-child{text-align:left}
figure{margin:1em 0}img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:.88em;color:#555}.skip{color:#a40;font-style:italic}
.note{background:#fff8e0;border:1px solid #eed27a;padding:.5em 1em}
code{background:#f4f4f4;padding:0 .2em}
"""


def _page(b: ReportBuilder, notes: Sequence[str]) -> str:
    toc = "".join(f'<li><a href="#{sid}">{html.escape(t)}</a></li>'
                  for sid, t, _ in b.sections)
    secs = "".join(f'<section id="{sid}"><h2>{html.escape(t)}</h2>{body}</section>'
                   for sid, t, body in b.sections)
    note = "".join(f'<p class="note">{html.escape(n)}</p>' for n in notes)
    return (f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>gear_twin report</title><style>{_CSS}</style></head><body>"
            f"<h1>gear_twin — helical-gear modification report</h1>"
            f"<p>Reproduction of Du, Hu, Mao, Zhang, <i>Machines</i> 2021, 9(10), 226, "
            f"Section 3, by our model. Generated {time.strftime('%Y-%m-%d %H:%M:%S')} "
            f"in {time.perf_counter() - b.t0:.0f} s; every number of this page is also in "
            f"<code>report.json</code>.</p>{note}<ol>{toc}</ol>{secs}</body></html>")


def build_report(cfg=None, out_dir: str | Path = "reports/latest", *, quick: bool = False,
                 measured: str | Path | None = None, simulated: str | Path | None = None,
                 schemes_result: Mapping | None = None, twin: Mapping | None = None,
                 evaluator=None, run_ga: bool = True, measured_note: str | None = None,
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
    evaluator : an open :class:`gear_twin.core.optimize.evaluator.Evaluator` to reuse.
    run_ga : compute the Table 3 analogue if ``schemes_result`` is not given.
    progress : callable receiving progress lines (None: silent).

    Returns ``{"html", "json", "figures", "numbers", "skipped"}``.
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
    b = ReportBuilder(cfg, out, quick, progress)
    notes = []
    if quick:
        notes.append("Quick mode: coarse grids (TCA 24 positions, 6×5 objective map, 4 "
                     "loads for the ptp curve) and a token GA (population 6, 2 generations) "
                     "— for tests and a first look, not for conclusions.")
    steps = 11
    b.say(f"[1/{steps}] geometry")
    _section_geometry(b)

    res = schemes_result
    ga_note = ""
    if res is None and run_ga:
        pop, gens = (6, 2) if quick else (None, None)
        b.say(f"[2/{steps}] Table 3 / 4 analogues: GA "
              f"({'population 6, 2 generations' if quick else 'cfg.optimizer settings'})")
        own = evaluator is None
        ev = evaluator or Evaluator(b.ctx, backend="serial" if quick else "pool",
                                    workers=None if quick else min(2, os.cpu_count() or 1))
        try:
            res = run_schemes(b.ctx, ev, population=pop, generations=gens,
                              progress=bool(progress))
        finally:
            if own:
                ev.close()
        ga_note = (f"GA (pymoo) over the physical box, Eq. 34 on each scheme's loads; "
                   f"population × generations = {pop or cfg.optimizer.population} × "
                   f"{gens or cfg.optimizer.generations}, seed {cfg.optimizer.seed}.")
    elif res is not None:
        t3 = res.get("table3") or []
        ga_note = "GA (pymoo) over the physical box, run by the caller (gear-twin demo)" + (
            ": " + "; ".join(f"{r['label']}: {r.get('population', '?')} × "
                             f"{r.get('generations', '?')}, {r.get('evaluations', 0)} "
                             f"evaluations" for r in t3) + "." if t3 else ".")
    else:
        ga_note = "not computed (run_ga=False)."
    schemes = _scheme_set(b, (res or {}).get("table3"))
    _section_schemes(b, schemes, res, ga_note)
    b.say(f"[3/{steps}] TCA")
    _section_tca(b, schemes)
    b.say(f"[4/{steps}] LTE curves")
    _section_lte(b, schemes)
    b.say(f"[5/{steps}] TVMS curves")
    _section_tvms(b, schemes)
    b.say(f"[6/{steps}] LOA acceleration")
    _section_accel(b, schemes)
    b.say(f"[7/{steps}] Table 4 analogue")
    _section_table4(b, res, schemes)
    b.say(f"[8/{steps}] objective map")
    _section_map(b, schemes, evaluator)
    b.say(f"[9/{steps}] ptp LTE vs load")
    _section_ptp_vs_load(b, schemes)
    b.say(f"[10/{steps}] measured vs simulated")
    _section_measured(b, measured, simulated, schemes, measured_note)
    b.say(f"[11/{steps}] twin recordings")
    _section_twin(b, twin)

    page = out / "index.html"
    page.write_text(_page(b, notes), encoding="utf-8")
    js = out / "report.json"
    data = {"config": cfg.source, "quick": quick, "figures": b.figures,
            "skipped": b.skipped, "numbers": b.numbers,
            "schemes": {n: vars(s) for n, s in schemes.items()}}
    js.write_text(json.dumps(_jsonable(data), indent=1), encoding="utf-8")
    b.say(f"written {page}")
    return {"html": str(page), "json": str(js), "figures": dict(b.figures),
            "numbers": b.numbers, "skipped": dict(b.skipped),
            "schemes": {n: vars(s) for n, s in schemes.items()}}


# =========================================================================== twin plots
def plot_twin_sweep(rows: Sequence[Mapping[str, Any]], out: str | Path,
                    labels: Mapping[str, str] | None = None,
                    paper: Mapping[str, Any] | None = None) -> str:
    """RMS acceleration vs load per scheme from a twin sweep: the graph's value (markers,
    from the recorded bag / the optimizer rows) over the core's harmonic balance
    (lines); the paper's printed Table 4 in a second panel for scale."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = dict(labels or {})
    by: dict[str, list] = {}
    for r in rows:
        if "error" in r:
            continue
        by.setdefault(r["scheme"], []).append(r)
    fig, axes = plt.subplots(1, 2 if paper else 1, figsize=(13 if paper else 8, 5.6),
                             squeeze=False)
    ax = axes[0][0]
    for name, rs in by.items():
        rs = sorted(rs, key=lambda r: r["torque_Nm"])
        key = name if name in COLORS or name == "unmodified" else "ours_full"
        key = f"paper_{name}" if name.startswith("scheme") else key
        st = _style(key)
        T = [r["torque_Nm"] for r in rs]
        ax.plot(T, [r["rms_accel_hb_m_s2"] for r in rs], **st)
        ax.plot(T, [r["rms_accel_m_s2"] for r in rs], "s" if key.startswith("paper") else "o",
                color=st["color"], ms=6, mfc="none" if key.startswith("paper") else None,
                label=labels.get(name, name))
    ax.set_xlabel("pinion torque (N·m)")
    ax.set_ylabel("RMS acceleration along the LOA (m/s²)")
    ax.set_title("Twin sweep: the ROS graph (markers) vs the core's harmonic balance "
                 "(lines)", fontsize=10)
    ax.grid(alpha=0.3)
    _legend_below(ax, ncol=2)
    if paper:
        ax = axes[0][1]
        loads = paper.get("loads_Nm", [])
        for c in ("scheme1", "scheme2", "scheme3", "scheme4", "unmodified"):
            if c in paper:
                st = _style("unmodified" if c == "unmodified" else f"paper_{c}")
                st.pop("ls", None)
                ax.plot(loads, paper[c], marker="s", ms=4, label=c.replace(
                    "scheme", "Scheme ").replace("unmodified", "Unmodified"), **st)
        ax.set_xlabel("pinion torque (N·m)")
        ax.set_ylabel("RMS acceleration (m/s²)")
        ax.set_title("The paper's printed Table 4 (for scale)", fontsize=10)
        ax.grid(alpha=0.3)
        _legend_below(ax, ncol=3)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return str(out)
