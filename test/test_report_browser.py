"""The report in a real browser (marked ``browser``; skipped, saying why, where Debian's
chromium is not installed — ``.ci/run`` installs it): headless Chromium opens a quick
report's ``index.html``, every ``<img>`` of the page loads (natural width > 0), no
console or page error occurs, and a full-page screenshot is saved beside the report.

Exact checks: an image loaded or it did not, an error was logged or not. The check is
shown to fail on a planted missing figure and a planted console error.
"""
from __future__ import annotations

import os
import re
import shutil
import struct
from pathlib import Path

import pytest

from gear_twin.report.browser_check import CHROMIUM, check_report

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not os.access(CHROMIUM, os.X_OK),
                       reason=f"no Chromium at {CHROMIUM} (Debian's chromium package; "
                              f".ci/run installs it)"),
]


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory) -> Path:
    """A quick report without the GA (its cheapest complete form: every figure section
    that needs no GA optimum)."""
    os.environ.pop("DISPLAY", None)
    from gear_twin.report.builder import build_report
    out = tmp_path_factory.mktemp("browser") / "report"
    res = build_report(out_dir=out, quick=True, run_ga=False, pdf=False, progress=None)
    return Path(res["html"])


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    return struct.unpack(">II", data[16:24])


def test_every_image_loads_and_no_console_error(quick_report):
    shot = quick_report.parent / "browser-check.png"
    res = check_report(quick_report, shot)
    assert res.problems == []
    tags = re.findall(r"<img\s[^>]*src=\"([^\"]+)\"", quick_report.read_text("utf-8"))
    assert len(tags) >= 10                                  # the report's figures
    assert [i["src"] for i in res.images] == tags           # every one, in page order
    assert all(i["width"] >= 600 and i["height"] >= 300 for i in res.images)
    width, height = _png_size(shot)
    assert width == 1280 and height > 5 * 900               # the whole page, not a window


def test_a_missing_figure_and_a_console_error_are_caught(quick_report, tmp_path):
    copy = tmp_path / "report"
    shutil.copytree(quick_report.parent, copy)
    figures = sorted(copy.glob("fig_*.png"))
    figures[0].unlink()
    html = copy / "index.html"
    html.write_text(html.read_text("utf-8").replace(
        "</body>", "<script>console.error('planted error')</script></body>"), "utf-8")
    res = check_report(html)
    assert res.broken_images == [figures[0].name]
    assert "planted error" in res.console_errors
    assert len(res.problems) >= 2
