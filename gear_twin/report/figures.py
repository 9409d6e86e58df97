"""Matplotlib for the report: the Agg backend, one colour and line style per scheme, the
legend placement and saving a figure.

matplotlib is the report's one heavy dependency: it is imported on first use
(:func:`pyplot`), with the Agg backend so that no display is needed. Colours follow the
scheme: the unmodified pair is black, each paper scheme shares the colour of our optimum
for the same load (``scheme1`` / ``ours_100`` … ``scheme4`` / ``ours_full``); the paper's
printed coefficients are dashed, the unmodified pair and our optima solid.

>>> line_style("paper_scheme2")
{'color': 'C1', 'lw': 1.3, 'ls': '--'}
>>> line_style("ours_full")
{'color': 'C3', 'lw': 1.6}
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

#: colour per scheme name (the paper's ``paper_`` prefix dropped)
COLORS = {"unmodified": "black", "scheme1": "C0", "scheme2": "C1", "scheme3": "C2",
          "scheme4": "C3", "ours_100": "C0", "ours_300": "C1", "ours_400": "C2",
          "ours_full": "C3"}
#: resolution of the saved PNGs (dots per inch)
DPI = 100


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (imported on first use)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def scheme_color(name: str) -> str:
    """The colour of scheme ``name`` (``C4`` for names without one)."""
    return COLORS.get(name.replace("paper_", ""), "C4")


def line_style(name: str) -> dict[str, Any]:
    """Line keyword arguments for scheme ``name``: dashed for the paper's coefficients."""
    if name == "unmodified":
        return {"color": "black", "lw": 1.6}
    if name.startswith("paper_"):
        return {"color": scheme_color(name), "lw": 1.3, "ls": "--"}
    return {"color": scheme_color(name), "lw": 1.6}


def legend_below(ax, ncol: int = 1, fontsize: float = 7.5, **kw) -> None:
    """A legend under the axes (never over the curves)."""
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=ncol,
              fontsize=fontsize, frameon=False, **kw)


def save_figure(fig, path: str | Path) -> Path:
    """Write ``fig`` as a PNG to ``path`` (folder created) and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    pyplot().close(fig)
    return path
