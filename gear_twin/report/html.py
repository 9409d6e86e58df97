"""HTML of the report page: number formatting, tables, figures and the page template.

Every number the page shows goes through :func:`format_number` (``digits`` decimals, or
scientific notation outside 1e-3 <= |v| < 1e6) or, for the paper's coefficients a and b,
:func:`format_coefficient` (``n`` significant digits: 1.048e-02). The tests check the
tables cell by cell in these formats. :func:`jsonable` turns the numbers into what
``report.json`` holds (numpy scalars and arrays to Python, non-finite floats to null).

>>> format_number(3.14159, 3), format_number(2.5e-5), format_number(None)
('3.142', '2.5000e-05', '–')
>>> format_coefficient(0.01048)
'1.048e-02'
>>> html_table(["x"], [[1.5]], 1)
'<table class=""><thead><tr><th>x</th></tr></thead><tbody><tr><td>1.5</td></tr></tbody></table>'
>>> jsonable({"a": float("nan"), 1: (2, 3.0)})
{'a': None, '1': [2, 3.0]}
"""
from __future__ import annotations

import html
import math
import re
import time
from typing import Any
from collections.abc import Sequence

import numpy as np

#: |v| below this (and not 0) or at / above SCI_HIGH is printed in scientific notation
SCI_LOW = 1e-3
SCI_HIGH = 1e6


class RawHtml(str):
    """HTML that :func:`html_table` must not escape."""


def format_number(v: Any, digits: int = 4) -> str:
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
        if v != 0 and (abs(v) < SCI_LOW or abs(v) >= SCI_HIGH):
            return f"{v:.{digits}e}"
        return f"{v:.{digits}f}"
    return html.escape(str(v))


def format_coefficient(v: Any, n: int = 4) -> str:
    """A coefficient to ``n`` significant digits (a and b of the paper: 1.048e-02)."""
    if v is None or not isinstance(v, (int, float, np.floating)) or not math.isfinite(v):
        return "–"
    return "0" if v == 0 else f"{v:.{n - 1}e}"


def format_percent(v: Any) -> str:
    """A relative difference as a signed percentage (``+1.23 %``); text passes through."""
    if v is None or isinstance(v, str):
        return v or "–"
    return f"{100 * v:+.2f} %"


def html_table(headers: Sequence[str], rows: Sequence[Sequence[Any]], digits: int = 4,
               cls: str = "") -> str:
    """A table: escaped headers, cells through :func:`format_number` unless RawHtml."""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    body = "".join("<tr>" + "".join(
        f"<td>{c if isinstance(c, RawHtml) else format_number(c, digits)}</td>" for c in r)
        + "</tr>" for r in rows)
    return f'<table class="{cls}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def figure_html(file: str, caption: str) -> str:
    """An image (a file next to ``index.html``) with its caption (HTML)."""
    return (f'<figure><img src="{html.escape(file)}" alt="{html.escape(caption)}">'
            f'<figcaption>{caption}</figcaption></figure>')


def skip_html(why: str) -> str:
    """The one line a skipped section (or part) shows instead of its content."""
    return f'<p class="skip">Skipped: {html.escape(why)}</p>'


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy values as Python ones and non-finite floats as None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    return obj


#: a hand-written section number at the start of a title ("7. Table 4 …")
_LEADING_NUMBER = re.compile(r"^\d+\.\s+")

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
ul.toc{list-style:none;padding-left:0}
.answer{background:#eef6ee;border:1px solid #8c8;padding:.6em 1.2em}
"""


def numbered(sections: Sequence[tuple[str, str, str]]) -> list[tuple[str, str, str]]:
    """The sections with one consistent numbering: a hand-written leading ``N.`` of a
    title is dropped and the position in the page (1, 2, …) put in front."""
    return [(sid, f"{i}. {_LEADING_NUMBER.sub('', t)}", body)
            for i, (sid, t, body) in enumerate(sections, 1)]


def render_page(sections: Sequence[tuple[str, str, str]], notes: Sequence[str],
                elapsed_s: float, summary_html: str = "", pdf: bool = False) -> str:
    """The whole page: title, the answer (``summary_html``), notes, table of contents and
    the ``(id, title, html)`` sections in order, numbered by :func:`numbered`; ``pdf``: a
    ``report.pdf`` with the same content is written beside it (the page says so only then)."""
    sections = numbered(sections)
    toc = "".join(f'<li><a href="#{sid}">{html.escape(t)}</a></li>'
                  for sid, t, _ in sections)
    secs = "".join(f'<section id="{sid}"><h2>{html.escape(t)}</h2>{body}</section>'
                   for sid, t, body in sections)
    note = "".join(f'<p class="note">{html.escape(n)}</p>' for n in notes)
    same_pdf = "; the same content as <code>report.pdf</code>" if pdf else ""
    return (f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>gear_twin report</title><style>{_CSS}</style></head><body>"
            f"<h1>gear_twin — helical-gear modification report</h1>"
            f"<p>Reproduction of Du, Hu, Mao, Zhang, <i>Machines</i> 2021, 9(10), 226, "
            f"Section 3, by our model. Generated {time.strftime('%Y-%m-%d %H:%M:%S')} "
            f"in {elapsed_s:.0f} s; every number of this page is also in "
            f"<code>report.json</code>{same_pdf}.</p>"
            f"{summary_html}{note}<nav><ul class=\"toc\">{toc}</ul></nav>{secs}</body></html>")
