"""Section 2, the modification schemes (paper Table 3), and the set of schemes the
report shows.

The schemes shown (:func:`scheme_set`, named
:class:`~gear_twin.config.schema.Scheme` s): the unmodified pair, the paper's printed
Table 3 rows (``paper_scheme1`` … ``paper_scheme4``) and our GA optima (``ours_100``,
``ours_300``, ``ours_400``, ``ours_full``). Their physical amounts (:func:`physical_um`:
tip relief at the active tip, crown at the face ends, µm) are measured on our generated
pinion flank, :meth:`gear_twin.core.pair.GearPair.to_physical`, with b read per
``modification.axial_length_unit`` (DESIGN.md §4); our optima carry the GA's own amounts
(exact: no round trip through (a, b)).
"""
from __future__ import annotations

import html
from dataclasses import asdict
from typing import Any
from collections.abc import Mapping, Sequence

from gear_twin.config import Config, Scheme
from gear_twin.report.html import RawHtml, format_coefficient, html_table

#: loads of the paper's Figs. 14-19 (N·m) and the schemes optimised for each
FIG_LOADS = (100.0, 300.0, 400.0)
FIG_SCHEME = {100.0: "scheme1", 300.0: "scheme2", 400.0: "scheme3"}
OURS_FOR = {100.0: "ours_100", 300.0: "ours_300", 400.0: "ours_400"}
#: our GA optima, in the order they are shown, with their labels
OURS_LABELS = {"ours_100": "Ours, 100 N·m", "ours_300": "Ours, 300 N·m",
               "ours_400": "Ours, 400 N·m", "ours_full": "Ours, full range"}
OURS = tuple(OURS_LABELS)


def scheme_set(cfg: Config, table3: Sequence[Mapping]) -> dict[str, Scheme]:
    """unmodified, the paper's Table 3 rows (paper_scheme1..4), our GA rows (ours_*)."""
    out = {"unmodified": Scheme("unmodified", "Unmodified", 0.0, 0.0)}
    for s in cfg.schemes:
        num = s.name.replace("scheme", "")
        out[f"paper_{s.name}"] = Scheme(f"paper_{s.name}", f"Paper scheme {num} (printed a, b)",
                                        s.a, s.b)
    for r in table3:
        out[r["name"]] = Scheme(r["name"], OURS_LABELS.get(r["name"], r["label"]), r["a"],
                                r["b"])
    return out


def ours_shown(b) -> list[str]:
    """Names of our GA optima among the schemes shown."""
    return [n for n in OURS if n in b.schemes]


def physical_um(b, s: Scheme) -> tuple[float | None, float | None]:
    """(tip relief, crown) of ``s`` in µm: the GA's amounts for our optima, else measured
    on the generated flank."""
    row = b.ga_rows.get(s.name)
    if row is not None:
        return row.get("tip_relief_um"), row.get("crown_um")
    um = b.pair.to_physical(b.pair.modification(s)).as_um()
    return um["tip_relief_um"], um["crown_um"]


def scheme_json(b, s: Scheme) -> dict[str, Any]:
    """A shown scheme in ``report.json``: name, label, a, b, tip_relief_um, crown_um."""
    tip, crown = physical_um(b, s)
    return {**asdict(s), "tip_relief_um": tip, "crown_um": crown}


def schemes_at_load(b, load: float) -> list[Scheme]:
    """Unmodified, the paper's scheme for ``load`` and our optimum for it (those shown)."""
    out = [b.schemes["unmodified"]]
    for name in (f"paper_{FIG_SCHEME[load]}", OURS_FOR[load]):
        if name in b.schemes:
            out.append(b.schemes[name])
    return out


def add_section(b, table3: Sequence[Mapping], ga_note: str) -> None:
    """The paper's coefficients with their physical amounts, and our GA optima next to
    the paper's printed rows (the Table 3 analogue)."""
    unit = b.cfg.modification.axial_length_unit
    rows = []
    for s in b.schemes.values():
        if s.name.startswith("paper_") or s.name == "unmodified":
            rows.append([s.label, RawHtml(format_coefficient(s.a)),
                         RawHtml(format_coefficient(s.b)), *physical_um(b, s)])
    body = (f"<p>The paper's coefficients (Table 3) read with b per {unit} "
            f"(<code>modification.axial_length_unit</code>; DESIGN.md §4) and their physical "
            f"amounts on our generated pinion flank: profile relief at the active tip and "
            f"crown at the face ends.</p>"
            + html_table(["scheme", "a (1/mm)", f"b (1/{unit})", "tip relief (µm)",
                          "crown (µm)"], rows))
    if table3:
        rows = []
        for r in table3:
            p = (r.get("paper") or {})
            pn = p.get("name")
            ps = b.schemes.get(f"paper_{pn}") if pn else None
            p_tip, p_crown = physical_um(b, ps) if ps else (None, None)
            loads = sorted({c["torque_Nm"] for c in r["conditions"]})
            rows.append([b.schemes[r["name"]].label,
                         f"{loads[0]:g}" if len(loads) == 1 else f"{loads[0]:g}–{loads[-1]:g}",
                         RawHtml(format_coefficient(r["a"])),
                         RawHtml(format_coefficient(r["b"])), r["tip_relief_um"],
                         r["crown_um"], r["objective_m_s2"],
                         r.get("objective_error_m_s2"),
                         (r.get("ga_best") or {}).get("objective_m_s2"),
                         RawHtml(format_coefficient(p.get("a"))),
                         RawHtml(format_coefficient(p.get("b"))), p_tip, p_crown])
        body += ("<h3>Table 3 analogue: our GA optima next to the paper's printed rows</h3>"
                 f"<p>{html.escape(ga_note)} Each optimum is the best of its GA's distinct "
                 f"candidates re-evaluated on the verification grid (and the FE compliance "
                 f"when its cache exists); the error is |GA grid − fine grid|.</p>" +
                 html_table(["our scheme", "loads (N·m)", "a (1/mm)", f"b (1/{unit})",
                             "tip relief (µm)", "crown (µm)",
                             "objective Eq. 34, verified (m/s²)",
                             "± discretisation error (m/s²)",
                             "the GA's best on its grid (m/s²)",
                             "paper a", "paper b", "paper tip relief (µm)",
                             "paper crown (µm)"], rows))
        b.numbers["table3"] = table3
    else:
        body += f'<p class="skip">Table 3 analogue: {html.escape(ga_note)}</p>'
    b.add("schemes", "2. Modification schemes (paper Table 3)", body)
