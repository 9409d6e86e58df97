"""Reliability (issue 7, part 1): bad input through the real command line.

Every case runs ``gear_twin.cli.main.main(argv)`` exactly as the console script does
(:func:`reliability_helpers.run_cli`: stdout, stderr and Python warnings captured, an
escaping exception rendered as the traceback a real run would print), and must

* exit with a non-zero status (2: the CLI's user-error status),
* print nothing on stdout and no traceback,
* print exactly ONE error line ``gear-twin: error: ...`` on stderr (progress lines such as
  ``gear-twin: analyze: reading X`` aside) that names the option / dotted config key and
  the offending value (the ``expect`` substrings of the table).

test/test_config.py (the lead's) covers ~25 loader cases through ``load_config``; this
table does not repeat them: it covers the command-line options of every sub-command and
the file-level cases (directory, FIFO, binary garbage, non-YAML, nested too deep, number
out of float range), plus config errors reached through the CLI. The file-level cases
also run in a real subprocess (a FIFO would block a process forever if it were opened).

A case marked ``pytest.mark.xfail(strict=True)`` (none at present) is an open defect in
another owner's file (listed in docs/reliability.md, "Open findings"); strict, so the fix
makes it fail loudly until the mark is removed.
"""
from __future__ import annotations

import importlib
import os
from pathlib import Path

import pytest

from gear_twin.cli.main import COMMANDS, main
from reliability_helpers import assert_one_line_error, run_cli, run_cli_process

CSV = Path(__file__).parent / "data" / "measured_lte_example.csv"
#: quick settings for commands that would start a long computation if the bad input were
#: silently accepted (so that an xfail case that "passes" the parser still ends fast)
QUICK_GA = ["--pop", "2", "--generations", "1", "--stiffness", "synthetic", "--workers",
            "1", "--quiet"]


# (id, config-file text or None, argv after the command, expected substrings)
# ``{cfg}`` in argv is replaced by the path of the config file written from the text.
CONFIG_CASES = [
    ("missing-key-in-scheme", "schemes:\n  - {name: s1, label: S1, a: 0.01}\n"
                              "lte_experiment:\n  scheme: s1\n",
     ["geometry", "--config", "{cfg}"], ["schemes[0].b is missing"]),
    ("wrong-type-population", "optimizer:\n  population: forty\n",
     ["geometry", "--config", "{cfg}"], ["optimizer.population = 'forty'", "integer"]),
    ("wrong-type-hand-scalar", "gear_pair:\n  hand: right\n",
     ["geometry", "--config", "{cfg}"], ["gear_pair.hand = 'right'", "list"]),
    ("zero-density", "material:\n  density_kg_m3: 0\n",
     ["geometry", "--config", "{cfg}"], ["material.density_kg_m3 = 0.0"]),
    ("negative-support-stiffness", "supports:\n  radial_N_per_m: [-1.0, 3.98e8]\n",
     ["geometry", "--config", "{cfg}"], ["supports.radial_N_per_m[0] = -1.0"]),
    ("zero-harmonics", "dynamics:\n  harmonics: 0\n",
     ["dynamics", "--config", "{cfg}"], ["dynamics.harmonics = 0", "[4, 512]"]),
    ("pressure-angle-out-of-range", "gear_pair:\n  normal_pressure_angle_deg: 45\n",
     ["tca", "--config", "{cfg}"], ["gear_pair.normal_pressure_angle_deg = 45.0",
                                    "[10, 30] deg"]),
    ("negative-helix-angle", "gear_pair:\n  helix_angle_deg: -10\n",
     ["geometry", "--config", "{cfg}"], ["gear_pair.helix_angle_deg = -10.0"]),
    ("interference-center-distance", "gear_pair:\n  center_distance_mm: 10\n",
     ["geometry", "--config", "{cfg}"], ["gear_pair.center_distance_mm = 10"]),
    ("contact-ratio-below-1", "gear_pair:\n  helix_angle_deg: 0\n"
                              "basic_rack:\n  addendum_coefficient: 0.6\n",
     ["geometry", "--config", "{cfg}"], ["total contact ratio 0.998 < 1"]),
    ("unknown-nested-key-did-you-mean", "dynamics:\n  harmonic: 48\n",
     ["geometry", "--config", "{cfg}"], ["dynamics.harmonic: unknown key",
                                         "did you mean 'harmonics'"]),
    ("unknown-section-did-you-mean", "gear_pairs:\n  teeth: [22, 59]\n",
     ["geometry", "--config", "{cfg}"], ["gear_pairs: unknown key",
                                         "did you mean 'gear_pair'"]),
    ("unknown-bound-did-you-mean", "modification:\n  bounds:\n    tip_relief: [0, 60]\n",
     ["geometry", "--config", "{cfg}"], ["did you mean 'tip_relief_um'"]),
    ("modification-bound-too-large", "modification:\n  bounds:\n"
                                     "    tip_relief_um: [0, 5000]\n",
     ["geometry", "--config", "{cfg}"], ["modification.bounds.tip_relief_um[1] = 5000.0"]),
    ("inf-fit-load", "ltca:\n  fit_loads_Nm: [100, .inf, 400]\n",
     ["tvms", "--config", "{cfg}"], ["ltca.fit_loads_Nm[1] = inf", "finite"]),
    ("negative-grating-seed", "grating:\n  seed: -1\n",
     ["geometry", "--config", "{cfg}"], ["grating.seed = -1"]),
    ("integer-beyond-float-range", "gear_pair:\n  helix_angle_deg: " + "9" * 400 + "\n",
     ["geometry", "--config", "{cfg}"], ["gear_pair.helix_angle_deg = 999", "finite"]),
    ("nested-too-deeply", "gear_pair: " + "[" * 3000 + "]" * 3000 + "\n",
     ["geometry", "--config", "{cfg}"], ["nested too deeply"]),
    ("yaml-tab-indentation", "gear_pair:\n\tteeth: [22, 59]\n",
     ["geometry", "--config", "{cfg}"], ["not valid YAML at line 2"]),
    ("non-yaml-csv-file", CSV.read_text()[:2000],
     ["geometry", "--config", "{cfg}"], ["top level must be a mapping"]),
    ("python-tag-refused", "gear_pair: !!python/object/apply:os.system [echo hi]\n",
     ["geometry", "--config", "{cfg}"], ["not valid YAML"]),
]

OPTION_CASES = [
    # modification options (tca, ltca, tvms, dynamics)
    ("tca-negative-a", ["tca", "--a", "-1"], ["--a = -1", "[0, 0.1]"]),
    ("tca-tip-relief-1e9", ["tca", "--tip-relief-um", "1e9"], ["--tip-relief-um = 1e+09"]),
    ("tca-negative-b", ["tca", "--b", "-3"], ["--b = -3"]),
    ("tca-nan-a", ["tca", "--a", "nan"], ["--a = nan", "finite"]),
    ("tca-inf-crown", ["tca", "--crown-um", "inf"], ["--crown-um = inf", "finite"]),
    ("tca-b-beyond-eq31", ["tca", "--b", "10"], ["--b = 10"]),
    ("tca-unknown-scheme", ["tca", "--scheme", "schem1"], ["--scheme = 'schem1'"]),
    ("tca-two-ways", ["tca", "--a", "0.01", "--scheme", "scheme1"],
     ["--a/--b", "--scheme scheme1", "one way only"]),
    ("tca-zero-positions", ["tca", "--positions", "0"], ["--positions = 0"]),
    ("tca-not-a-number", ["tca", "--a", "abc"], ["--a", "'abc'"]),
    ("tca-json-still-one-line", ["tca", "--json", "--crown-um", "-2"], ["--crown-um = -2"]),
    ("ltca-zero-torque", ["ltca", "--torque", "0"], ["--torque = 0"]),
    ("ltca-nan-torque", ["ltca", "--torque", "nan"], ["--torque = nan"]),
    ("ltca-huge-torque", ["ltca", "--torque", "1e9"], ["--torque = 1e+09"]),
    ("ltca-positions-out-of-range", ["ltca", "--torque", "100", "--positions", "4"],
     ["--positions = 4", "[8, 512]"]),
    ("tvms-empty-range", ["tvms", "--loads", "400:100:50"], ["--loads", "'400:100:50'"]),
    ("tvms-fit-loads-equal", ["tvms", "--fit-loads", "100,100,400"],
     ["--fit-loads = '100,100,400'", "three different"]),
    ("tvms-negative-harmonics", ["tvms", "--harmonics", "-1"], ["--harmonics = -1"]),
    ("tvms-infinite-range", ["tvms", "--loads=100:inf:50"], ["--loads", "inf"]),
    # working conditions and GA options (optimize, schemes, dynamics)
    ("optimize-empty-load-range", ["optimize", "--loads", "400:100:50", *QUICK_GA],
     ["--loads", "'400:100:50'"]),
    ("optimize-zero-step", ["optimize", "--loads", "100:400:0", *QUICK_GA],
     ["--loads", "'100:400:0'"]),
    ("optimize-nan-load", ["optimize", "--loads=100,nan", *QUICK_GA], ["--loads", "nan"]),
    ("optimize-negative-load", ["optimize", "--loads=-100,200", *QUICK_GA],
     ["--loads", "-100"]),
    ("optimize-too-many-loads", ["optimize", "--loads=100:400:1e-9", *QUICK_GA],
     ["--loads", "'100:400:1e-9'"]),
    ("optimize-zero-speed", ["optimize", "--speeds-rpm=0", *QUICK_GA],
     ["--speeds-rpm", "0"]),
    ("optimize-weights-count", ["optimize", "--weights=1,2", *QUICK_GA],
     ["--weights", "2 values"]),
    ("optimize-weights-all-zero", ["optimize", "--weights=0,0,0,0,0,0,0", *QUICK_GA],
     ["--weights", "not all zero"]),
    ("optimize-zero-workers", ["optimize", *QUICK_GA[:-3], "--workers", "0", "--quiet"],
     ["--workers 0"]),
    ("optimize-population-1", ["optimize", "--pop", "1", "--generations", "1",
                               "--stiffness", "synthetic", "--workers", "1", "--quiet"],
     ["--pop 1"]),
    ("optimize-empty-loads-string", ["optimize", "--loads=", *QUICK_GA], ["--loads", "''"]),
    ("optimize-infinite-range", ["optimize", "--loads=100:inf:50", *QUICK_GA],
     ["--loads", "inf"]),
    ("schemes-empty-load-range", ["schemes", "--skip-ga", "--loads", "300:100:50",
                                  "--stiffness", "synthetic"], ["--loads", "'300:100:50'"]),
    ("dynamics-nan-torque", ["dynamics", "--torque", "nan", "--stiffness", "synthetic"],
     ["--torque nan"]),
    ("dynamics-negative-torque", ["dynamics", "--torque", "-5", "--stiffness",
                                  "synthetic"], ["--torque -5"]),
    ("dynamics-zero-speed", ["dynamics", "--speed-rpm", "0", "--stiffness", "synthetic"],
     ["--speed-rpm 0"]),
    ("dynamics-nan-tip-relief", ["dynamics", "--tip-relief-um", "nan", "--stiffness",
                                 "synthetic"], ["--tip-relief-um", "nan"]),
    ("dynamics-unknown-scheme", ["dynamics", "--scheme", "nope", "--stiffness",
                                 "synthetic"], ["'nope'", "not defined"]),
    ("dynamics-inf-torque", ["dynamics", "--torque", "inf"], ["--torque", "inf"]),
    ("dynamics-b-beyond-eq31-synthetic", ["dynamics", "--b", "10", "--stiffness",
                                          "synthetic"], ["--b", "10"]),
    ("dynamics-tip-relief-1e9-synthetic", ["dynamics", "--tip-relief-um", "1e9",
                                           "--stiffness", "synthetic"],
     ["--tip-relief-um", "1e+09"]),
    # data commands
    ("analyze-settle-out-of-range", ["analyze", "no-such-bag", "--settle", "1.5"],
     ["--settle 1.5"]),
    ("analyze-missing-bag", ["analyze", "no-such-bag"], ["'no-such-bag'", "does not exist"]),
    ("import-csv-zero-teeth", ["import-csv", str(CSV), "--out", "{tmp}/x", "--teeth", "0",
                               "5"], ["--teeth 0 5"]),
    ("import-csv-missing-file", ["import-csv", "{tmp}/none.csv", "--out", "{tmp}/y"],
     ["none.csv", "does not exist"]),
    ("import-csv-unknown-unit", ["import-csv", str(CSV), "--out", "{tmp}/z",
                                 "--angle-unit", "furlong"], ["--angle-unit", "'furlong'"]),
    ("bench-one-repeat", ["bench", "--repeats", "1"], ["--repeats 1"]),
    ("unknown-option", ["geometry", "--nonsense"], ["--nonsense"]),
]


def _ids(cases):
    return [c.id if hasattr(c, "id") else c[0] for c in cases]


@pytest.mark.parametrize("name,text,argv,expect", CONFIG_CASES, ids=_ids(CONFIG_CASES))
def test_bad_config_through_cli(tmp_path, name, text, argv, expect):
    """A bad config file given with --config: one error line naming key and value."""
    cfg = tmp_path / f"{name}.yaml"
    cfg.write_text(text)
    run = run_cli([a.replace("{cfg}", str(cfg)) for a in argv], timeout_s=60)
    assert_one_line_error(run, *expect)
    assert run.rc == 2


@pytest.mark.parametrize("name,argv,expect", OPTION_CASES, ids=_ids(OPTION_CASES))
def test_bad_option(tmp_path, name, argv, expect):
    """A bad command-line value: one error line naming the option and the value."""
    run = run_cli([a.replace("{tmp}", str(tmp_path)) for a in argv], timeout_s=60)
    assert_one_line_error(run, *expect)
    assert run.rc == 2


def test_table_has_at_least_30_bad_inputs():
    """Issue 7 asks for at least 30 bad inputs; count the cases that are not open defects
    (xfail) separately so the floor holds without them."""
    plain = [c for c in CONFIG_CASES + OPTION_CASES if not getattr(c, "marks", ())]
    assert len(plain) >= 30, len(plain)
    assert len(CONFIG_CASES) + len(OPTION_CASES) + len(FILE_CASES) >= 60


def _make_file(kind: str, tmp: Path) -> Path:
    p = tmp / f"{kind}.yaml"
    if kind == "directory":
        p.mkdir()
    elif kind == "fifo":
        os.mkfifo(p)            # nobody ever writes: opening it for reading would block
    elif kind == "binary-garbage":
        p.write_bytes(bytes(range(256)) * 8)
    elif kind == "utf16":
        p.write_text("gear_pair:\n  teeth: [22, 59]\n", encoding="utf-16")
    elif kind == "missing":
        pass
    elif kind == "empty-mapping-list":
        p.write_text("[]\n")
    return p


# file-level cases, run in a real subprocess (we are root: chmod 000 would not stop us,
# so "unreadable" is a directory, a FIFO and bytes that are not UTF-8 text)
FILE_CASES = [
    ("directory", ["is a directory"]),
    ("fifo", ["not a regular file"]),
    ("binary-garbage", ["not UTF-8 text"]),
    ("utf16", ["not UTF-8 text"]),
    ("missing", ["does not exist"]),
    ("empty-mapping-list", ["top level must be a mapping"]),
]


@pytest.mark.parametrize("kind,expect", FILE_CASES, ids=[c[0] for c in FILE_CASES])
def test_unreadable_config_file_subprocess(tmp_path, kind, expect):
    """Unreadable / non-YAML config files in a real process: one line naming the file,
    exit 2, within 30 s (a FIFO must be refused, not opened and waited on)."""
    p = _make_file(kind, tmp_path)
    run = run_cli_process(["geometry", "--config", p], timeout_s=30)
    assert_one_line_error(run, str(p), *expect)
    assert run.rc == 2


def test_subprocess_and_in_process_agree(tmp_path):
    """The in-process runner is faithful: the same bad option gives the same stderr and
    status in a real process."""
    argv = ["tca", "--a", "-1"]
    a, b = run_cli(argv), run_cli_process(argv)
    assert (a.rc, a.error_lines) == (b.rc, b.error_lines)


def test_help_lists_every_command_with_its_help(capsys):
    """``gear-twin --help`` offers every module of gear_twin/cli/commands (none forgotten
    in ``COMMANDS``), each with the start of the module's own ``HELP``."""
    folder = Path(__file__).resolve().parents[1] / "gear_twin" / "cli" / "commands"
    modules = {p.stem.replace("_", "-") for p in folder.glob("*.py")
               if not p.stem.startswith("_")}
    assert set(COMMANDS) == modules
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for name in COMMANDS:
        help_ = importlib.import_module("gear_twin.cli.commands." + name.replace("-", "_")).HELP
        assert f"{name} {' '.join(help_.split()[:3])}" in text, name
