"""The report in a real browser: headless Chromium opens ``index.html``, every image must
load and no console error may occur; a full-page screenshot is saved.

``make report-check`` (``REPORT=reports/<name>/index.html``) and the ``browser`` test
(``test/test_report_browser.py``) call :func:`check_report`. The driver is Playwright's
Python package on the system's Chromium (``executable_path``, Debian's ``chromium``; it
never downloads a browser of its own); it talks to the browser over a pipe
(``--remote-debugging-pipe``), so nothing listens on a port. The browser runs with a
fresh profile in a private temporary folder (0700, removed afterwards) and with the
flags of :data:`FLAGS`: no GPU, no QUIC, no first-run, background, component-update or
sync traffic. A missing browser or report is one line, exit status 2::

    scripts/in-loopback-netns .venv/bin/python -m gear_twin.report.browser_check \\
        reports/demo/index.html --screenshot reports/demo/screenshot.png
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

#: Debian's chromium (``apt-get install chromium``; ``.ci/run`` installs it when missing)
CHROMIUM = "/usr/bin/chromium"
#: headless, no sandbox (root in a container), and no traffic of the browser's own
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync")
#: every image of the page: its source and natural size once the page has loaded
_IMAGES_JS = """() => Array.from(document.images).map(i => ({
    src: i.getAttribute('src'), width: i.naturalWidth, height: i.naturalHeight,
    complete: i.complete}))"""


@dataclass
class BrowserCheck:
    """What the browser saw: the images (src, natural width / height, complete), the
    console errors, uncaught page errors and failed requests, the screenshot's path."""

    url: str
    images: list[dict] = field(default_factory=list)
    console_errors: list[str] = field(default_factory=list)
    page_errors: list[str] = field(default_factory=list)
    failed_requests: list[str] = field(default_factory=list)
    screenshot: Path | None = None

    @property
    def broken_images(self) -> list[str]:
        """Sources of the images that did not load (natural width 0)."""
        return [i["src"] for i in self.images if not (i["complete"] and i["width"] > 0)]

    @property
    def problems(self) -> list[str]:
        """One line per problem; empty when the page passed."""
        return ([f"image did not load: {s}" for s in self.broken_images]
                + [f"console error: {m}" for m in self.console_errors]
                + [f"page error: {m}" for m in self.page_errors]
                + [f"request failed: {m}" for m in self.failed_requests])


class BrowserCheckError(RuntimeError):
    """The check could not run (no browser, no report): one line."""


def check_report(html: str | Path, screenshot: str | Path | None = None, *,
                 executable: str = CHROMIUM, timeout_s: float = 60.0) -> BrowserCheck:
    """Open ``html`` in headless Chromium, wait for the load event, collect the images'
    natural sizes and every console error, save a full-page PNG to ``screenshot``."""
    page_file = Path(html).resolve()
    if not page_file.is_file():
        raise BrowserCheckError(f"report {str(html)!r} does not exist (make one with "
                                f"`gear-twin report --quick` or `make demo`)")
    if not os.access(executable, os.X_OK):
        raise BrowserCheckError(f"no browser at {executable} (install Debian's chromium: "
                                f"apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ModuleNotFoundError as exc:
        raise BrowserCheckError(f"No module named {exc.name!r}: run it with the project's "
                                f"venv (`make setup`)") from None
    result = BrowserCheck(url=page_file.as_uri())
    with tempfile.TemporaryDirectory(prefix="gear_twin-chromium-") as profile, \
            sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile, executable_path=executable, headless=True, args=list(FLAGS),
            viewport={"width": 1280, "height": 900}, timeout=timeout_s * 1000)
        try:
            page = context.new_page()
            page.on("console", lambda m: result.console_errors.append(m.text)
                    if m.type == "error" else None)
            page.on("pageerror", lambda e: result.page_errors.append(str(e)))
            page.on("requestfailed", lambda r: result.failed_requests.append(
                f"{r.url} ({r.failure})"))
            page.goto(result.url, wait_until="load", timeout=timeout_s * 1000)
            result.images = page.evaluate(_IMAGES_JS)
            if screenshot is not None:
                result.screenshot = Path(screenshot)
                result.screenshot.parent.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=str(result.screenshot), full_page=True)
        finally:
            context.close()
    return result


def main(argv: list[str] | None = None) -> int:
    """``make report-check``: exit 0 when every image loaded and no error occurred, 1
    with one line per problem otherwise, 2 when the check cannot run."""
    p = argparse.ArgumentParser(prog="python -m gear_twin.report.browser_check",
                                description=__doc__.splitlines()[0])
    p.add_argument("html", nargs="?", default="reports/demo/index.html",
                   help="the report's index.html (default reports/demo/index.html)")
    p.add_argument("--screenshot", default=None, metavar="PNG",
                   help="where to save the full-page screenshot (default: beside the "
                        "report, browser-check.png)")
    args = p.parse_args(argv)
    shot = args.screenshot or str(Path(args.html).parent / "browser-check.png")
    try:
        res = check_report(args.html, shot)
    except BrowserCheckError as exc:
        sys.stderr.write(f"report-check: error: {exc}\n")
        return 2
    for line in res.problems:
        sys.stderr.write(f"report-check: {line}\n")
    print(f"report-check: {res.url}: {len(res.images)} images, "
          f"{len(res.images) - len(res.broken_images)} loaded, "
          f"{len(res.console_errors) + len(res.page_errors)} errors; screenshot {shot}")
    return 1 if res.problems else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
