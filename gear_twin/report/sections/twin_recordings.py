"""Section 11, the twin's recordings: the per-recording summaries the demo hands over
(a title, the bag, a table, a figure — or why it was skipped), and the figure of the
twin's sweep (:func:`plot_twin_sweep`: the ROS graph's RMS acceleration per load and
scheme over the core's harmonic balance, the paper's printed Table 4 beside it)."""
from __future__ import annotations

import html
from pathlib import Path
from typing import Any
from collections.abc import Mapping, Sequence

from gear_twin.report.figures import COLORS, legend_below, line_style, pyplot, save_figure
from gear_twin.report.html import figure_html, html_table, jsonable, skip_html
from gear_twin.report.paper_tables import PAPER_TABLE4_COLUMNS, paper_column_label

TITLE = "11. The twin's recordings"


def add_section(b, twin: Mapping | None) -> None:
    """One part per recording (skipped when none were handed over)."""
    if not twin:
        b.skip("twin", TITLE, "no recordings handed over (gear-twin demo records them)")
        return
    body = ""
    for key, info in twin.items():
        body += f"<h3>{html.escape(info.get('title', key))}</h3>"
        if info.get("skipped"):
            body += skip_html(info["skipped"])
            continue
        body += f"<p>Bag <code>{html.escape(str(info.get('bag')))}</code>"
        if info.get("note"):
            body += f" — {html.escape(info['note'])}"
        body += "</p>"
        if info.get("rows"):
            body += html_table(info["headers"], info["rows"], info.get("digits", 4), "wide")
        if info.get("figure"):
            b.figures[f"twin_{key}"] = info["figure"]
            body += figure_html(Path(info["figure"]).name, info.get("caption", ""))
    b.numbers["twin"] = jsonable(twin)
    b.add("twin", TITLE, body)


def plot_twin_sweep(rows: Sequence[Mapping[str, Any]], out: str | Path,
                    labels: Mapping[str, str] | None = None,
                    paper: Mapping[str, Any] | None = None) -> str:
    """RMS acceleration vs load per scheme from a twin sweep: the graph's value (markers,
    from the recorded bag / the optimizer rows) over the core's harmonic balance
    (lines); the paper's printed Table 4 in a second panel for scale."""
    plt = pyplot()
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
        st = line_style(key)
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
    legend_below(ax, ncol=2)
    if paper:
        ax = axes[0][1]
        loads = paper.get("loads_Nm", [])
        for c in PAPER_TABLE4_COLUMNS:
            if c in paper:
                st = line_style("unmodified" if c == "unmodified" else f"paper_{c}")
                st.pop("ls", None)
                ax.plot(loads, paper[c], marker="s", ms=4, label=paper_column_label(c),
                        **st)
        ax.set_xlabel("pinion torque (N·m)")
        ax.set_ylabel("RMS acceleration (m/s²)")
        ax.set_title("The paper's printed Table 4 (for scale)", fontsize=10)
        ax.grid(alpha=0.3)
        legend_below(ax, ncol=3)
    fig.tight_layout()
    return str(save_figure(fig, out))
