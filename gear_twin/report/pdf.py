"""The report as a PDF (``report.pdf`` beside ``index.html``), for people who file reports.

Built with matplotlib's PDF backend (the report's plotting library already; no browser and
no other dependency): A4 portrait pages carrying, in the page's order, each section's
heading, its paragraphs and list items as wrapped text, its tables (as matplotlib tables,
split over pages when long) and its figures (the PNGs next to ``index.html``) with their
captions. The section bodies are read from the same HTML the page shows
(:class:`_Blocks`, the standard library's ``html.parser``), so the PDF and the page say
the same thing.
"""
from __future__ import annotations

import html.parser
import textwrap
from pathlib import Path
from collections.abc import Sequence

#: A4 portrait (inches)
PAGE_W, PAGE_H = 8.27, 11.69
#: margins and line height as fractions of the page
LEFT, TOP, BOTTOM, LINE = 0.07, 0.95, 0.05, 0.016
#: characters per wrapped text line at the body font size
WRAP = 105
#: table rows per page chunk
TABLE_ROWS = 28


class _Blocks(html.parser.HTMLParser):
    """Paragraphs, list items, tables and figures of a section body, in order:
    ("text", str) | ("table", [[cell, ...], ...]) | ("figure", src, caption)."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.blocks: list[tuple] = []
        self._text: list[str] = []
        self._table: list[list[str]] | None = None
        self._cell: list[str] | None = None
        self._img: str | None = None
        self._caption: list[str] | None = None

    def _flush(self) -> None:
        t = " ".join("".join(self._text).split())
        if t:
            self.blocks.append(("text", t))
        self._text = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag in ("p", "li", "ul", "ol", "div", "br", "h3"):
            self._flush()
            if tag == "li":
                self._text.append("• ")
        elif tag == "table":
            self._flush()
            self._table = []
        elif tag == "tr" and self._table is not None:
            self._table.append([])
        elif tag in ("td", "th") and self._table is not None:
            self._cell = []
        elif tag == "img":
            self._img = a.get("src")
        elif tag == "figcaption":
            self._caption = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None and self._table:
            self._table[-1].append(" ".join("".join(self._cell).split()))
            self._cell = None
        elif tag == "table" and self._table is not None:
            rows = [r for r in self._table if r]
            if rows:
                self.blocks.append(("table", rows))
            self._table = None
        elif tag == "figcaption" and self._caption is not None:
            cap = " ".join("".join(self._caption).split())
            if self._img:
                self.blocks.append(("figure", self._img, cap))
            self._img, self._caption = None, None
        elif tag in ("p", "li", "h3"):
            self._flush()

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
        elif self._caption is not None:
            self._caption.append(data)
        elif self._table is None:
            self._text.append(data)

    def close(self):
        super().close()
        self._flush()
        return self.blocks


def section_blocks(body_html: str) -> list[tuple]:
    """The blocks of one section body (see :class:`_Blocks`)."""
    p = _Blocks()
    p.feed(body_html)
    return p.close()


class _Writer:
    """Places blocks on pages top-down, starting a new page when one is full."""

    def __init__(self, pdf, plt, folder: Path) -> None:
        self.pdf, self.plt, self.folder = pdf, plt, folder
        self.fig, self.y, self.pages = None, TOP, 0

    def _new_page(self) -> None:
        self._close_page()
        self.fig = self.plt.figure(figsize=(PAGE_W, PAGE_H))
        self.y = TOP
        self.pages += 1

    def _close_page(self) -> None:
        if self.fig is not None:
            self.fig.text(0.5, 0.02, str(self.pages), ha="center", fontsize=7, color="0.4")
            self.pdf.savefig(self.fig)
            self.plt.close(self.fig)
            self.fig = None

    def _room(self, height: float) -> None:
        if self.fig is None or self.y - height < BOTTOM:
            self._new_page()

    def text(self, text: str, size: float = 8.0, weight: str = "normal", wrap: int = WRAP):
        lines = textwrap.wrap(text, wrap) or [""]
        for ln in lines:
            self._room(LINE * size / 8.0)
            self.fig.text(LEFT, self.y, ln, fontsize=size, weight=weight, va="top",
                          family="DejaVu Sans")
            self.y -= LINE * size / 8.0
        self.y -= 0.4 * LINE

    def table(self, rows: list[list[str]]) -> None:
        ncol = max(len(r) for r in rows)
        rows = [r + [""] * (ncol - len(r)) for r in rows]
        head, body = rows[0], rows[1:] or [[""] * ncol]
        for k in range(0, len(body), TABLE_ROWS):
            chunk = [head] + body[k:k + TABLE_ROWS]
            h = LINE * 1.15 * len(chunk)
            self._room(h + LINE)
            ax = self.fig.add_axes([LEFT, self.y - h, 1 - 2 * LEFT, h])
            ax.axis("off")
            tab = ax.table(cellText=[[c[:38] for c in r] for r in chunk], loc="upper left",
                           cellLoc="left", bbox=[0, 0, 1, 1])
            tab.auto_set_font_size(False)
            tab.set_fontsize(6.0 if ncol > 6 else 6.5)
            for (r, _c), cell in tab.get_celld().items():
                cell.set_linewidth(0.3)
                if r == 0:
                    cell.set_facecolor("#eeeeee")
            self.y -= h + LINE

    def figure(self, src: str, caption: str) -> None:
        path = self.folder / src
        if not path.is_file():
            self.text(f"[figure {src} missing]")
            return
        img = self.plt.imread(str(path))
        h_px, w_px = img.shape[:2]
        width = 1 - 2 * LEFT
        height = min(0.55, width * (h_px / w_px) * PAGE_W / PAGE_H)
        self._room(height + 2 * LINE)
        ax = self.fig.add_axes([LEFT, self.y - height, width, height])
        ax.imshow(img, interpolation="antialiased")
        ax.set_axis_off()
        self.y -= height + 0.3 * LINE
        self.text(caption, size=7.0)


def write_pdf(path: Path, title: str, intro: Sequence[str],
              sections: Sequence[tuple[str, str, str]], folder: Path) -> int:
    """Write ``path``: ``title``, the ``intro`` paragraphs, then every ``(id, heading,
    body_html)`` of ``sections`` (figures read from ``folder``). Returns the page count."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_pdf import PdfPages
    path = Path(path)
    with PdfPages(path, metadata={"Title": title, "Creator": "gear_twin"}) as pdf:
        w = _Writer(pdf, plt, Path(folder))
        w.text(title, size=14, weight="bold", wrap=60)
        for p in intro:
            w.text(p)
        for _sid, heading, body in sections:
            w.y -= LINE
            w._room(0.25)          # a heading never ends a page: keep it with its start
            w.text(heading, size=11, weight="bold", wrap=75)
            for blk in section_blocks(body):
                if blk[0] == "text":
                    w.text(blk[1])
                elif blk[0] == "table":
                    w.table(blk[1])
                else:
                    w.figure(blk[1], blk[2])
        w._close_page()
        return w.pages
