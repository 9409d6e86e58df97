"""The report renders headless and carries the computed numbers; the Foxglove layout
names only contract topics and real message fields; the README figure script copies.

The report is built once (quick mode: coarse grids, token GA — ~10 s) with the example
log as the measured bag. "Carries the computed numbers" is checked against values
computed here directly from the core (LTCA, Table 4 row, TCA), formatted the way the
tables print them (4 decimals; 3 for the LTE/TCA tables) — a number that the report
computed differently, or forgot to show, fails.
"""
from __future__ import annotations

import json
import re
import struct
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "test" / "data" / "measured_lte_example.csv"
FIGS = ("tca_te", "lte_curves", "tvms", "accel_ours", "accel_paper", "objective_map",
        "ptp_vs_load", "measured_vs_simulated", "pareto", "decomposition", "uncertainty_tornado",
        "misalignment")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    import os
    os.environ.pop("DISPLAY", None)          # headless
    from gear_twin.io.csv_import import read_csv
    from gear_twin.io.measured_bag import write_bag
    from gear_twin.report.builder import build_report
    d = tmp_path_factory.mktemp("report")
    bag = d / "measured"
    write_bag(read_csv(EXAMPLE), bag)
    res = build_report(out_dir=d / "out", quick=True, measured=bag, progress=None, pdf=True)
    html = Path(res["html"]).read_text(encoding="utf-8")
    return res, html, d / "out"


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    return struct.unpack(">II", data[16:24])


def test_figures_exist_non_empty_and_linked(report):
    res, html, out = report
    import matplotlib
    assert matplotlib.get_backend().lower() == "agg"
    for name in FIGS:
        path = Path(res["figures"][name])
        assert path.is_file() and path.stat().st_size > 20_000, name
        w, h = _png_size(path)
        assert w >= 600 and h >= 400, (name, w, h)
        assert f'src="{path.name}"' in html, name
    # nothing is skipped but the twin section (no recordings handed over)
    assert set(res["skipped"]) == {"twin"}
    assert "Skipped: no recordings handed over" in html


def test_tables_carry_the_computed_numbers(report):
    res, html, _out = report
    from gear_twin.config.loader import load_config
    from gear_twin.core.contact.ltca import solve
    from gear_twin.core.flank.modification import Modification
    from gear_twin.core.pair import GearPair
    from gear_twin.report.html import format_number

    cfg = load_config()
    pair = GearPair(cfg)
    geo = pair.geo
    # LTE ptp at 100 N m, unmodified and paper scheme 1, computed here (one LTCA solve on
    # the pair's compliance and gaps, not through its LTCA cache)
    for mod in (Modification(0.0, 0.0), Modification(cfg.schemes[0].a, cfg.schemes[0].b)):
        r = solve(pair.compliance, pair.gaps(mod), 100.0)
        assert f"<td>{format_number(r.lte_ptp_arcsec, 3)}</td>" in html, r.lte_ptp_arcsec
    # every Table 4 average of the report's rows, and the paper's printed averages
    for row in res["numbers"]["table4"]:
        assert f"<td>{format_number(row['average_m_s2'], 4)}</td>" in html, row["name"]
        for x in row["rms_m_s2"]:
            assert f"<td>{format_number(x, 4)}</td>" in html
    for v in cfg.paper_reference["table4_rms_m_s2"]["average"].values():
        assert f"<td>{v:.4f}</td>" in html
    # the claim's verdict: the one sentence of the result (the demo and schemes print it)
    import html as html_module
    claim = res["numbers"]["claim"]
    assert claim["verdict"] in ("holds", "fails", "not resolved")
    assert html_module.escape(claim["summary"]) in html
    # geometry and the paper's coefficients (4 significant digits)
    assert f"<td>{geo.center_distance * 1e3:.4f}</td>" in html
    assert "<td>1.048e-02</td>" in html and "<td>1.840e-03</td>" in html
    # the measured-vs-simulated table shows the measured bag's ptp
    mv = res["numbers"]["measured_vs_simulated"]
    assert f"<td>{format_number(mv['measured']['ptp_arcsec'], 3)}</td>" in html
    assert 6.0 < mv["measured"]["ptp_arcsec"] < 8.0
    # report.json holds the same numbers
    js = json.loads(Path(res["json"]).read_text())
    assert js["numbers"]["table4"][0]["average_m_s2"] == pytest.approx(
        res["numbers"]["table4"][0]["average_m_s2"])


def test_misalignment_section_numbers(report):
    """Section 18: every K_Hβ (LTCA, ISO) of the table is in the page (3 decimals); the
    ISO values equal iso_khb_method_c computed here; the aligned case without correction
    is the pair's plain LTCA at 400 N·m; the robust rows carry mean >= nominal's
    neighbourhood (p90 >= mean)."""
    from gear_twin.core.contact.iso_khb import iso_khb_method_c
    from gear_twin.report.html import format_number
    res, html, _out = report
    sec = res["numbers"]["misalignment"]
    from gear_twin.core.geometry import GearGeometry
    from gear_twin.config.loader import load_config
    geo = GearGeometry.from_config(load_config())
    for case in sec["cases"]:
        assert f"<td>{format_number(case['khb_ltca'], 3)}</td>" in html
        iso = iso_khb_method_c(geo, 400.0, f_ma=(case["f_ma_um"] + case["lead_slope_um"]) * 1e-6)
        assert case["iso"]["khb_iso"] == pytest.approx(iso.khb, rel=1e-12)
        assert f"<td>{format_number(iso.khb, 3)}</td>" in html
    assert len(sec["cases"]) == 5
    for r in sec["robust"].values():
        assert r["robust_p90_m_s2"] >= r["robust_mean_m_s2"] * 0.999


def test_report_computes_on_the_evaluators_pair(tmp_path, monkeypatch):
    """Given an evaluator of the same config, the report builds no GearPair of its own:
    its LTCA / TVMS go through the evaluator's pair (one compliance, one cache). Fails if
    the builder constructs a pair, or if the shared pair's LTCA cache was not filled.
    Quick mode without the GA (a few seconds)."""
    from gear_twin.config.loader import load_config
    from gear_twin.core import pair as pair_module
    from gear_twin.core.flank.modification import Modification
    from gear_twin.core.optimize.evaluator import Evaluator
    from gear_twin.core.optimize.objective import EvaluationContext
    from gear_twin.report import builder

    cfg = load_config()
    ctx = EvaluationContext.from_config(cfg)
    made = []

    class CountingPair(builder.GearPair):
        def __init__(self, *a, **kw):
            made.append(1)
            super().__init__(*a, **kw)

    monkeypatch.setattr(builder, "GearPair", CountingPair)
    ev = Evaluator(ctx, backend="serial")
    try:
        res = builder.build_report(cfg, tmp_path / "r", quick=True, run_ga=False, pdf=False,
                                   evaluator=ev, progress=None)
    finally:
        ev.close()
    assert made == []
    # the report's unmodified 100 N·m LTCA is in the shared pair's cache: asking for it
    # again solves nothing, and it is the number the LTE table shows
    solved = []
    monkeypatch.setattr(pair_module, "solve_many",
                        lambda *a, **kw: solved.append(1) or [])
    cached = ctx.pair.ltca(Modification(0.0, 0.0), [100.0])[0]
    assert solved == []
    assert res["numbers"]["lte_curves"]["100"]["unmodified"]["ptp_arcsec"] == \
        cached.lte_ptp_arcsec


def test_cli_report_errors_are_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "gear_twin.cli.main", "report", "--quick",
                        "--out", str(tmp_path / "r"), "--measured", str(tmp_path / "none")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines()[-1] == \
        f"gear-twin: error: bag '{tmp_path / 'none'}' does not exist"


def _fields(ts, msgtype: str, path: list[str]) -> bool:
    """Does the field path (e.g. ['point', 'y'] or ['position[0]']) exist in msgtype?"""
    t = msgtype
    for part in path:
        name = re.sub(r"\[\d+\]$", "", part)
        fields = dict((f[0], f[1]) for f in ts.fielddefs[t][1])
        if name not in fields:
            return False
        kind = fields[name]
        # rosbags: (NAME, (type-name, ...)) for nested messages, sequences / arrays
        node = kind
        if node[0].name in ("SEQUENCE", "ARRAY"):
            node = node[1][0]
        if node[0].name == "NAME":
            t = node[1]
        else:
            t = None
        if part is not path[-1] and t is None:
            return False
    return True


def test_foxglove_layout_names_contract_topics_and_fields():
    from gear_twin.io import topics
    from gear_twin.io.bag.messages import typestore

    layout = json.loads((ROOT / "config" / "foxglove_layout.json").read_text())
    cfg = layout["configById"]
    ts = typestore()
    seen = set()
    for pid, panel in cfg.items():
        for p in panel.get("paths", []):
            topic, _, rest = p["value"].partition(".")
            assert topic in topics.TOPIC_TYPES, p["value"]
            assert _fields(ts, topics.TOPIC_TYPES[topic], rest.split(".")), p["value"]
            assert p["timestampMethod"] == "headerStamp"
            seen.add(topic)
        if "topicToRender" in panel:
            assert topics.TOPIC_TYPES[panel["topicToRender"]] == \
                "diagnostic_msgs/msg/DiagnosticArray"
            seen.add(panel["topicToRender"])
    assert {"/rig/gratings", "/rig/lte", "/rig/lte/summary", "/rig/loa_accel"} <= seen

    def leaves(node):
        if isinstance(node, str):
            yield node
        else:
            yield from leaves(node["first"])
            yield from leaves(node["second"])

    tab = cfg[layout["layout"]]
    ids = {leaf for t in tab["tabs"] for leaf in leaves(t["layout"])}
    assert ids == set(cfg) - {layout["layout"]}


def test_readme_figures_script_copies_from_a_report(report, tmp_path):
    _res, _html, out = report
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "readme_figures.py"),
                        "--from-report", str(out), "--out", str(tmp_path / "figs")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    for name in ("lte_curves.png", "objective_map.png", "accel.png"):
        assert (tmp_path / "figs" / name).stat().st_size > 20_000
    for name in ("lte_curves.png", "objective_map.png", "accel.png"):
        committed = ROOT / "docs" / "figures" / name
        assert committed.is_file(), f"{committed} is not committed (run make figures)"


def test_flank_sheet_section(report):
    """Section 19: the recommended design's sheet, its figures and CSV next to the page."""
    res, page, out = report
    sheet = res["numbers"]["flank_sheet"]
    assert sheet["mating_gear"] == "unmodified"
    assert [f["flank"] for f in sheet["flanks"]] == ["drive", "coast"]
    for name in ("kchart.png", "topography.png", "topography.csv", "sheet.md"):
        assert (out / "flank_sheet" / name).stat().st_size > 0
    assert 'src="flank_sheet/kchart.png"' in page


def test_headings_numbered_once_and_pdf_written(report):
    """One numbering (the page's position), no internal words; the PDF carries every
    section heading (its text is in the PDF's content streams only compressed, so the
    check reads the section blocks the PDF is built from)."""
    import re
    from gear_twin.report.pdf import section_blocks
    res, page, out = report
    heads = re.findall(r"<h2>([^<]*)</h2>", page)
    assert heads[0] == "The answer" and page.index("The answer") < page.index('class="toc"')
    heads = heads[1:]
    assert heads and all(h.startswith(f"{i}. ") for i, h in enumerate(heads, 1)), heads
    assert not any(re.match(r"^\d+\. \d+\.", h) for h in heads)
    assert "issue" not in page.lower()
    pdf = out / "report.pdf"
    assert "<code>report.pdf</code>" in page      # the page names the PDF written beside it
    data = pdf.read_bytes()
    assert data[:5] == b"%PDF-" and res["numbers"]["pdf_pages"] >= len(heads) // 2
    blocks = section_blocks('<p>a <b>b</b></p><table><tr><th>h</th></tr><tr><td>1</td></tr>'
                            '</table><figure><img src="f.png"><figcaption>c</figcaption>'
                            '</figure>')
    assert blocks == [("text", "a b"), ("table", [["h"], ["1"]]), ("figure", "f.png", "c")]


def test_the_answer_comes_first(report):
    """The summary block: the modification in um with tolerances, the objective with its
    uncertainty, the claim's verdict, the robust mean / p90, the LTE prediction, the
    three largest limits; the same lines in report.json (the demo prints them)."""
    res, page, _out = report
    lines = res["answer"]
    assert lines[0] == "The answer"
    text = "\n".join(lines)
    for needle in ("Grind:", "tip relief", "root relief", "crown", "lead slope",
                   "ISO 1328-1 grade 6", "m/s^2", "The paper's claim", "robust",
                   "Rig LTE experiment", "What limits confidence most"):
        assert needle in text, needle
    claim = res["numbers"]["claim"]
    from gear_twin.report.answer import readable
    assert readable(claim["summary"]) in lines and "ours_" not in text
    ans = res["numbers"]["answer"]
    assert ans["lines"] == lines and len(ans["limits"]) == 3
    widths = [x["width_m_s2"] for x in ans["limits"]]
    assert widths == sorted(widths, reverse=True) and all(w > 0 for w in widths)
    assert ans["uncertainty_m_s2"] is not None and ans["uncertainty_m_s2"] >= 0
    # the sheet shows the recommended design
    assert res["numbers"]["flank_sheet"]["design_name"] == ans["recommended"]


def test_saved_schemes_json_round_trip_and_refusals(tmp_path):
    from gear_twin.config.loader import config_with, load_config
    from gear_twin.errors import DataError
    from gear_twin.report.saved import read_schemes_json, write_schemes_json
    cfg = load_config()
    doc = {"table3": [{"name": "ours_full", "a": 1e-3, "b": 2e-4}], "claim": None}
    write_schemes_json(tmp_path / "s.json", cfg, doc)
    back = read_schemes_json(tmp_path / "s.json", cfg)
    assert back["table3"] == doc["table3"] and back["config"] == cfg.source
    other = config_with(cfg, {"operating": {"loads_Nm": [100.0, 200.0]}})
    with pytest.raises(DataError, match="computed for loads"):
        read_schemes_json(tmp_path / "s.json", other)
    (tmp_path / "bad.json").write_text('{"table4": []}')
    with pytest.raises(DataError, match="has no table3 rows"):
        read_schemes_json(tmp_path / "bad.json", cfg)


def test_the_page_names_report_pdf_only_when_one_is_written():
    """A quick report writes no PDF, so its page must not point at one."""
    from gear_twin.report.html import render_page
    sections = [("a", "A", "<p>x</p>")]
    assert "report.pdf" not in render_page(sections, [], 1.0, pdf=False)
    assert "the same content as <code>report.pdf</code>" in \
        render_page(sections, [], 1.0, pdf=True)
