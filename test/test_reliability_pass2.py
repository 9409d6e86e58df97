"""Reliability, second pass (issue 15): the classes of helper "reliab".

Each class of the issue is a table or a test here; every CLI case runs the real dispatcher
(:func:`reliability_helpers.run_cli`, or a subprocess where the process boundary matters:
a full disk on stdout, a closed stdout) and must end with exactly ONE line
``gear-twin: error: ...`` naming the option / dotted key, exit 2, no traceback, nothing
on stdout — or a clean success. Classes:

* config files: duplicate keys / sections (with line numbers), alias bombs and recursive
  anchors, file and string size caps, 5000-digit integers, ``--config ''``;
* silent wrong results: weights whose sum overflows, fit loads 1e-14 apart, schemes
  beyond the modification limits, NaN / inf results (``ltca --torque 5e-324``,
  ``dynamics --speed-rpm 1e-300``), tiny masses;
* what the models cannot compute refused by the config (Sainsot's foundation form,
  the unmodified generated flank), with a property test sweeping the config's documented
  ranges through ltca, tvms and dynamics;
* every size option bounded before work; ``--scheduler`` at a silent peer / an HTTP
  server / a non-Dask peer: bounded time, one line;
* ``--plot`` (every command that has it): an unknown extension is refused before work,
  no extension writes ``X.png`` and says so;
* stdout on a full disk or closed: one line, exit 2.

Timing bounds in these tests are hang detectors (10x the measured time or more), not
performance assertions.
"""
from __future__ import annotations

import http.server
import math
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reliability_helpers import (
    REPO_ROOT,
    assert_one_line_error,
    run_cli,
    write_grating_bag,
)

from gear_twin.errors import ConfigError, GearTwinError, short_repr

CSV = Path(__file__).parent / "data" / "measured_lte_example.csv"
QUICK_GA = ["--stiffness", "synthetic", "--generations", "1", "--quiet"]


def _bomb(levels: int = 9) -> str:
    """A YAML alias bomb: 9 levels of 9 aliases (9^9 = 387 million strings, ~370 bytes)."""
    text = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    prev = "a"
    for name in "bcdefghijk"[:levels - 1]:
        text += f"{name}: &{name} [" + ",".join([f"*{prev}"] * 9) + "]\n"
        prev = name
    return text + f"gear_pair:\n  teeth: *{prev}\n"


# (id, config text, argv after the command ({cfg} = the file), expected substrings)
CONFIG_CASES = [
    ("duplicate-section", "gear_pair:\n  teeth: [22, 59]\nmaterial:\n  poisson_ratio: 0.3\n"
                          "gear_pair:\n  helix_angle_deg: 30\n",
     ["geometry"], ["duplicate key 'gear_pair' at line 5 (first at line 1)"]),
    ("duplicate-key", "gear_pair:\n  teeth: [22, 59]\n  teeth: [23, 59]\n",
     ["geometry"], ["duplicate key 'teeth' at line 3 (first at line 2)"]),
    ("duplicate-key-flow-mapping", "schemes:\n  - {name: s, a: 0.01, a: 0.02, b: 0.001}\n",
     ["geometry"], ["duplicate key 'a' at line 2"]),
    ("alias-bomb", _bomb(), ["geometry"], ["expands to more than 100000 values"]),
    ("recursive-anchor", "gear_pair: &a\n  teeth: *a\n", ["geometry"],
     ["contains itself"]),
    ("string-too-long", "schemes:\n  - {name: s, label: \"" + "x" * 20000 + "\", a: 0.01, "
                        "b: 0.001}\n", ["geometry"], ["line 2 has 20000 characters"]),
    ("integer-5000-digits", "gear_pair:\n  helix_angle_deg: " + "9" * 5000 + "\n",
     ["geometry"], ["integer at line 2 has too many digits"]),
    ("weights-overflow", "operating:\n  weights: [1e308, 1e308, 1e308, 0, 0, 0, 0]\n",
     ["geometry"], ["operating.weights", "overflows"]),
    ("fit-loads-1e-14-apart", "ltca:\n  fit_loads_Nm: [100, 100.00000000000001, "
                              "100.00000000000003]\n",
     ["tvms"], ["ltca.fit_loads_Nm", "at least 1e-10 of the larger", "1.42e-14"]),
    ("scheme-a-1", "schemes:\n  - {name: s1, label: S1, a: 1.0, b: 0.001}\n"
                   "lte_experiment: {scheme: s1}\n",
     ["geometry"], ["schemes[0].a = 1.0", "[0, 0.1]"]),
    ("scheme-a-undercut", "schemes:\n  - {name: s1, label: S1, a: 0.05, b: 0.001}\n"
                          "lte_experiment: {scheme: s1}\n",
     ["ltca", "--torque", "100", "--scheme", "s1"], ["schemes[0].a = 0.05", "undercuts"]),
    ("scheme-b-eq31", "schemes:\n  - {name: s1, label: S1, a: 0.01, b: 0.5}\n"
                      "lte_experiment: {scheme: s1}\n",
     ["tca", "--scheme", "s1"], ["schemes[0].b = 0.5", "Eq. 31"]),
    ("scheme1-on-another-pair", "gear_pair:\n  teeth: [17, 43]\n  normal_module_mm: 3.0\n"
                                "  helix_angle_deg: 0.0\n  profile_shift: [0.3, 0.1]\n",
     ["dynamics", "--scheme", "scheme1", "--stiffness", "synthetic"],
     ["schemes[0].a = 0.01048 (scheme scheme1)", "undercuts", "0.004509"]),
    ("scheme-b-missing", "schemes:\n  - {name: s1, label: S1, a: 0.01}\n"
                         "lte_experiment: {scheme: s1}\n",
     ["geometry"], ["schemes[0].b is missing"]),
    ("teeth-60-350-sainsot", "gear_pair:\n  teeth: [60, 350]\n  profile_shift: [0, 0]\n",
     ["geometry"], ["gear_pair.teeth = [60, 350]", "Sainsot", "324 teeth"]),
    ("teeth-500-500-sainsot", "gear_pair:\n  teeth: [500, 500]\n  profile_shift: [0, 0]\n",
     ["ltca", "--torque", "100"], ["gear_pair.teeth = [500, 500]", "pinion", "Sainsot"]),
    ("flank-not-generable", "gear_pair:\n  teeth: [33, 37]\n  normal_module_mm: 4.915\n"
                            "  normal_pressure_angle_deg: 28.96\n  helix_angle_deg: 42.17\n"
                            "  face_width_mm: [57.7, 52.3]\n  profile_shift: [-0.8948, 1.6866]\n"
                            "basic_rack:\n  addendum_coefficient: 0.5808\n"
                            "  dedendum_coefficient: 1.514\n  root_radius_coefficient: 0.3117\n",
     ["geometry"], ["unmodified pinion flank cannot be generated"]),
    ("face-width-1e-300", "gear_pair:\n  face_width_mm: [1e-300, 1e-300]\n",
     ["dynamics", "--stiffness", "synthetic"], ["gear_pair.face_width_mm[0] = 1e-300"]),
    ("fit-loads-tiny", "ltca:\n  fit_loads_Nm: [1e-300, 1e-200, 1e-100]\n",
     ["tvms"], ["ltca.fit_loads_Nm[0] = 1e-300", "[0.001, 1e+06] N m"]),
    ("schemes-on-another-pair", "gear_pair:\n  teeth: [17, 43]\n  normal_module_mm: 3.0\n"
                                "  helix_angle_deg: 0.0\n  profile_shift: [0.3, 0.1]\n",
     ["schemes", "--skip-ga", "--stiffness", "synthetic"],
     ["schemes[0].a = 0.01048 (scheme scheme1)", "undercuts"]),
    ("mass-5e-324", "dynamics:\n  mass_kg: [5e-324, 1.0]\n",
     ["dynamics", "--stiffness", "synthetic"], ["dynamics.mass_kg[0] = 5e-324"]),
    ("inertia-1e-300", "dynamics:\n  polar_inertia_kg_m2: [1e-300, 1e-300]\n",
     ["dynamics", "--stiffness", "synthetic"], ["dynamics.polar_inertia_kg_m2[0] = 1e-300"]),
    ("loads-x-speeds-too-many", "operating:\n  loads_Nm: [" + ", ".join(["100"] * 2000)
                                + "]\n  speeds_rpm: [1, 2, 3, 4, 5, 6]\n",
     ["geometry"], ["operating.loads_Nm", "at most 10000"]),
]

OPTION_CASES = [
    ("config-empty-string", ["geometry", "--config", ""], ["config file ''", "empty"]),
    ("weights-overflow", ["optimize", "--weights", "1e308,1e308,1e308,0,0,0,0",
                          "--pop", "4", "--workers", "1", *QUICK_GA],
     ["--weights = [1e+308", "overflows"]),
    ("pop-1e8", ["optimize", "--pop", "100000000", *QUICK_GA], ["--pop 100000000",
                                                                 "optimizer.population"]),
    ("generations-1e9", ["optimize", "--generations", "1000000000", "--stiffness",
                         "synthetic"], ["--generations 1000000000"]),
    ("seed-negative", ["optimize", "--seed", "-1", *QUICK_GA], ["--seed -1"]),
    ("workers-1000-optimize", ["optimize", "--workers", "1000", *QUICK_GA],
     ["--workers 1000", "per CPU"]),
    ("workers-1000-schemes", ["schemes", "--workers", "1000", *QUICK_GA],
     ["--workers 1000"]),
    ("workers-1000-report", ["report", "--workers", "1000"], ["--workers 1000"]),
    ("workers-1000-demo", ["demo", "--workers", "1000"], ["--workers 1000"]),
    ("loads-x-speeds", ["optimize", "--loads", "1:10000:1", "--speeds-rpm", "1:10:1",
                        *QUICK_GA], ["--loads x --speeds-rpm", "100000"]),
    ("dynamics-points-1e8", ["dynamics", "--points", "100000000", "--stiffness",
                             "synthetic"], ["--points 100000000", "8192"]),
    ("analyze-teeth-huge", ["analyze", "no-such-bag", "--teeth", "22000000", "59000000"],
     ["--teeth 22000000 59000000", "[6, 500]"]),
    ("compare-teeth-huge", ["compare", "a", "b", "--teeth", "0", "59000000"],
     ["--teeth 0 59000000"]),
    ("import-csv-teeth-huge", ["import-csv", str(CSV), "--out", "{tmp}/x", "--teeth",
                               "22000000", "59000000"], ["--teeth 22000000 59000000"]),
    ("tvms-fit-loads-1e-14-apart", ["tvms", "--fit-loads", "100,100.00000000000001,400"],
     ["--fit-loads = '100,100.00000000000001,400'", "at least 1e-10"]),
    ("import-csv-drive-rate-1e300", ["import-csv", str(CSV), "--out", "{tmp}/x",
                                     "--drive-rate", "1e300"], ["--drive-rate 1e+300"]),
    ("bench-repeats-1e8", ["bench", "--repeats", "100000000"], ["--repeats 100000000"]),
    ("rig-population-1e8", ["rig", "--scenario", "sweep", "--population", "100000000"],
     ["--population 100000000"]),
    ("rig-steps-per-mesh", ["rig", "--scenario", "sweep", "--steps-per-mesh", "100000"],
     ["--steps-per-mesh 100000", "[8, 1024]"]),
    ("rig-revolutions-1e9", ["rig", "--scenario", "lte-experiment", "--revolutions", "1e9"],
     ["--revolutions 1000000000"]),
    ("dynamics-speed-1e9", ["dynamics", "--speed-rpm", "1e9", "--stiffness", "synthetic"],
     ["--speed-rpm 1e+09", "100000"]),
    ("dynamics-torque-1e9", ["dynamics", "--torque", "1e9", "--stiffness", "synthetic"],
     ["--torque 1e+09", "(0, 1e+06]"]),
    ("dynamics-torque-1-extrapolated", ["dynamics", "--torque", "1"],
     ["--torque 1 N m", "ltca.fit_loads_Nm = [100, 250, 400]", "below its range",
      "[100, 400]"]),
    ("ltca-torque-5e-324", ["ltca", "--torque", "5e-324"], ["--torque 4.94066e-324",
                                                            "not a finite number"]),
    ("dynamics-speed-1e-300", ["dynamics", "--speed-rpm", "1e-300"],
     ["--speed-rpm 1e-300", "not a finite number"]),
    ("analyze-plot-xyz", ["analyze", "no-such-bag", "--plot", "{tmp}/out.xyz"],
     ["--plot = ", "out.xyz", "cannot write '.xyz'", "png"]),
    ("analyze-plot-empty", ["analyze", "no-such-bag", "--plot", ""], ["--plot = ''"]),
    ("analyze-plot-folder", ["analyze", "no-such-bag", "--plot", "{tmp}"],
     ["--plot = ", "is a folder"]),
    ("compare-plot-xyz", ["compare", "a", "b", "--plot", "{tmp}/out.xyz"],
     ["--plot = ", "cannot write '.xyz'"]),
    ("modes-plot-xyz", ["modes", "--plot", "{tmp}/out.xyz"], ["--plot = ", "cannot write '.xyz'"]),
    ("uncertainty-plot-xyz", ["uncertainty", "--plot", "{tmp}/out.xyz"],
     ["--plot = ", "cannot write '.xyz'"]),
    ("run-up-plot-folder", ["run-up", "--plot", "{tmp}/"], ["--plot = ", "prefix"]),
    ("run-up-plot-no-folder", ["run-up", "--plot", "{tmp}/nope/run"],
     ["--plot = ", "does not exist"]),
    ("duty-cycle-plot-empty", ["duty-cycle", "--plot", ""], ["--plot = ''", "prefix"]),
]


def _ids(cases):
    return [c[0] for c in cases]


@pytest.mark.parametrize("name,text,argv,expect", CONFIG_CASES, ids=_ids(CONFIG_CASES))
def test_config_class(tmp_path, name, text, argv, expect):
    """A config file of a pass-2 class: one error line naming the key (and the line), in
    bounded time (the alias bomb took 34 s and 2.3 GB before; a hang detector of 30 s)."""
    cfg = tmp_path / f"{name}.yaml"
    cfg.write_text(text)
    run = run_cli([*argv, "--config", str(cfg)], timeout_s=30)
    assert_one_line_error(run, *expect)
    assert run.rc == 2


@pytest.mark.parametrize("name,argv,expect", OPTION_CASES, ids=_ids(OPTION_CASES))
def test_option_class(tmp_path, name, argv, expect):
    """A bad option of a pass-2 class: one error line naming the option and the value,
    refused before the work it would size (hang detector 60 s)."""
    run = run_cli([a.replace("{tmp}", str(tmp_path)) for a in argv], timeout_s=60)
    assert_one_line_error(run, *expect)
    assert run.rc == 2


def test_huge_config_file_is_not_read(tmp_path):
    """A 2 GB config file (sparse) is refused from its size, without reading it (the
    old reader read it whole); a file that grows past the cap after the stat is cut at
    the cap + 1 byte."""
    from gear_twin.config.yaml_safe import MAX_CONFIG_BYTES, read_config_yaml
    big = tmp_path / "big.yaml"
    with open(big, "wb") as fh:
        fh.truncate(2 << 30)
    t0 = time.perf_counter()
    run = run_cli(["geometry", "--config", str(big)], timeout_s=30)
    assert_one_line_error(run, "has 2147483648 bytes", f"at most {MAX_CONFIG_BYTES}")
    assert time.perf_counter() - t0 < 10
    ok = tmp_path / "ok.yaml"
    ok.write_text("# " + "x" * (MAX_CONFIG_BYTES - 10) + "\n")
    assert read_config_yaml(ok) == {}


def test_config_path_of_50_mb_is_refused_cheaply():
    """A 50 MB string given as the config path (a node's config_file parameter, say):
    refused from its length in one short line (was: a 4 kB+ line after the stat)."""
    from gear_twin.config.loader import load_config
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=r"has 50000000 characters \(a path has at most "
                                          r"4096\)") as exc:
        load_config("x" * 50_000_000)
    assert len(str(exc.value)) < 200 and time.perf_counter() - t0 < 5


def test_merge_keys_still_override(tmp_path):
    """Duplicate detection does not refuse YAML merge keys: ``<<: *base`` followed by an
    explicit key is the documented override, not a duplicate."""
    from gear_twin.config.yaml_safe import read_config_yaml
    f = tmp_path / "m.yaml"
    f.write_text("base: &b {x: 1, y: 2}\nuse:\n  <<: *b\n  y: 3\n")
    assert read_config_yaml(f)["use"] == {"x": 1, "y": 3}


def test_short_repr_cost_is_bounded():
    """short_repr of a value aliased to 10^10 elements returns a short text at once (the
    old ``repr`` of the 560-byte bomb ran over 5 min / 8 GB). Bound: 0.5 s, a hang
    detector (measured 3 ms)."""
    x: list = [1] * 10
    for _ in range(9):
        x = [x] * 10
    t0 = time.perf_counter()
    text = short_repr(x)
    assert time.perf_counter() - t0 < 0.5
    assert len(text) <= 60 and text.startswith("[[[")
    assert short_repr("p" * 100, 200) == repr("p" * 100)   # paths are shown whole


def test_require_finite_names_the_entry():
    """A NaN inside a nested result is refused naming its key path and the inputs."""
    from gear_twin.cli.checks import require_finite
    with pytest.raises(GearTwinError, match=r"^--torque 1: the result a\.b\[1\] = nan"):
        require_finite({"a": {"b": np.array([1.0, math.nan])}, "c": "text"}, "--torque 1")
    require_finite({"a": [1, 2.5, None, True], "b": np.arange(3)}, "x")


# --------------------------------------------------------------------------- plots
def test_plot_without_extension_writes_png_and_says_so(tmp_path):
    """``analyze --plot X``: writes X.png and says X.png (before: said X, wrote X.png);
    an upper-case known extension is kept as given."""
    bag = write_grating_bag(tmp_path / "bag", n=1500)
    run = run_cli(["analyze", str(bag), "--plot", str(tmp_path / "lte"), "--json"],
                  timeout_s=120)
    assert run.rc == 0, run.describe()
    assert (tmp_path / "lte.png").is_file() and not (tmp_path / "lte").exists()
    assert f"plot written to {tmp_path / 'lte.png'}" in run.stderr
    assert f'"plot": "{tmp_path / "lte.png"}"' in run.stdout


# --------------------------------------------------------------------------- stdout
def _cli_shell(command: str, timeout_s: float = 60) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT))
    return subprocess.run(["bash", "-c", command], capture_output=True, text=True, env=env,
                          timeout=timeout_s, cwd=str(REPO_ROOT))


@pytest.mark.parametrize("redirect,expect", [
    ("--json > /dev/full", "No space left on device"),
    ("> /dev/full", "No space left on device"),
    (">&-", "standard output is closed"),
    ("--help > /dev/full", "No space left on device"),
], ids=["json-dev-full", "table-dev-full", "stdout-closed", "help-dev-full"])
def test_geometry_stdout_full_or_closed(redirect, expect):
    """``gear-twin geometry`` (and its --help, which argparse let fail silently with exit
    0) writing to a full disk or a closed stdout: exactly one line ``gear-twin: error:
    ...``, exit 2, no traceback, no "Exception ignored" at exit."""
    p = _cli_shell(f"{sys.executable} -m gear_twin.cli geometry {redirect}")
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("gear-twin: error: "), p.stderr
    assert expect in lines[0]


def test_analyze_json_to_dev_full(tmp_path):
    """``analyze --json > /dev/full``: the progress line, then one error line, exit 2."""
    bag = write_grating_bag(tmp_path / "bag", n=1500)
    p = _cli_shell(f"{sys.executable} -m gear_twin.cli analyze {bag} --json > /dev/full")
    assert p.returncode == 2, p.stderr
    errors = [ln for ln in p.stderr.splitlines() if ln.startswith("gear-twin: error:")]
    assert errors == ["gear-twin: error: cannot write the result to standard output: "
                      "No space left on device"], p.stderr
    assert "Traceback" not in p.stderr and "Exception ignored" not in p.stderr


# --------------------------------------------------------------------------- scheduler
class _Server:
    """A loopback TCP server in a thread: ``silent`` accepts and never speaks, ``banner``
    sends an SSH-like banner, ``dask`` a well-formed distributed handshake header."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(4)
        self.port = self.sock.getsockname()[1]
        self.conns: list[socket.socket] = []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        import struct
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(c)
            if self.kind == "banner":
                c.sendall(b"SSH-2.0-OpenSSH_9.6\r\n")
            elif self.kind == "dask":
                c.sendall(struct.pack("<QQQ", 58, 1, 42) + b"\x83" * 42)

    def close(self) -> None:
        for c in self.conns:
            c.close()
        self.sock.close()


@pytest.mark.parametrize("kind,expect", [
    ("silent", "nothing within 0.5 s"), ("banner", "not a Dask scheduler"),
    ("http", "nothing within 0.5 s"), ("closed", "cannot connect")])
def test_scheduler_probe_bounded(kind, expect):
    """probe_scheduler refuses a silent peer, an HTTP server (it waits for a request),
    a non-Dask banner and a closed port within its limits (0.5 s here; a hang detector
    of 5 s), and passes a peer that sends a distributed handshake header."""
    from gear_twin.core.optimize.scheduler import probe_scheduler
    server = httpd = None
    if kind == "http":
        httpd = http.server.HTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
        threading.Thread(target=httpd.serve_forever, daemon=True).start()
        port = httpd.server_address[1]
    elif kind == "closed":
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        s.close()
    else:
        server = _Server(kind)
        port = server.port
    try:
        t0 = time.perf_counter()
        with pytest.raises(GearTwinError, match=expect):
            probe_scheduler(f"tcp://127.0.0.1:{port}", 0.5, 0.5)
        assert time.perf_counter() - t0 < 5
    finally:
        if server:
            server.close()
        if httpd:
            httpd.shutdown()
            httpd.server_close()
    good = _Server("dask")
    try:
        assert probe_scheduler(f"tcp://127.0.0.1:{good.port}", 0.5, 0.5) < 5
    finally:
        good.close()


def test_optimize_scheduler_silent_peer_one_line(monkeypatch):
    """``optimize --scheduler`` at a silent peer: one line naming --scheduler, in the
    probe's time instead of 600 s (handshake limit 1 s here; hang detector 30 s)."""
    from gear_twin.core.optimize import scheduler
    monkeypatch.setattr(scheduler, "HANDSHAKE_TIMEOUT_S", 1.0)
    server = _Server("silent")
    try:
        run = run_cli(["optimize", "--scheduler", f"tcp://127.0.0.1:{server.port}",
                       "--pop", "4", *QUICK_GA], timeout_s=30)
    finally:
        server.close()
    assert_one_line_error(run, f"--scheduler tcp://127.0.0.1:{server.port}",
                          "nothing within 1 s")


# --------------------------------------------------------------------------- model limits
def test_sainsot_limit_config_agrees_with_the_model():
    """At the threshold the config and the model agree (second method: the compliance
    build's own PSD check): teeth [60, 324] load and the LTCA runs; [60, 325] are refused (the limit at the
    calibrated solid-blank h_f = 1.4; 343 at the former 2.0)
    by the config, and the model refuses that geometry too."""
    from gear_twin.config.loader import load_config
    from gear_twin.core.admissible import checked
    from gear_twin.core.contact.compliance import ToothCompliance
    from gear_twin.core.flank.modification import Modification
    from gear_twin.core.geometry import GearGeometry
    from gear_twin.core.pair import GearPair
    ok = load_config(None, {"gear_pair": {"teeth": [60, 324], "profile_shift": [0, 0]},
                            "ltca": {"positions_per_mesh_cycle": 8,
                                     "points_per_contact_line": 4}})
    res = GearPair(ok).ltca(Modification(0.0, 0.0), [250.0])[0]
    assert np.all(np.isfinite(res.stiffness)) and np.all(res.stiffness > 0)
    over = {"gear_pair": {"teeth": [60, 325], "profile_shift": [0, 0]}}
    with pytest.raises(ConfigError, match=r"^gear_pair\.teeth = \[60, 325\].*Sainsot"):
        checked(load_config(None, over))
    import dataclasses
    pair = dataclasses.replace(ok.pair, teeth=(60, 325))
    geo = GearGeometry.from_config(dataclasses.replace(ok, pair=pair))
    with pytest.raises(GearTwinError, match="not positive semi-definite"):
        ToothCompliance.build(geo, 8, 4)


def _sweep_overrides(draw, full: bool) -> dict:
    """A config over the documented ranges (``full``) or their common middle."""
    def num(lo, hi, log=False):
        if log:
            return math.exp(draw(st.floats(math.log(lo), math.log(hi))))
        return draw(st.floats(lo, hi))
    z = [draw(st.integers(6, 500)) if full else int(num(12, 150, True)) for _ in range(2)]
    shift = (-1.5, 2.0) if full else (-0.3, 0.8)
    # the full ranges down to their bounds (open ones from 1e-300)
    tiny = 1e-300
    wlo, slo = (1e-3, tiny) if full else (0.01, 1.0)
    if full:
        fit = sorted(num(1e-3, 1e6, True) for _ in range(3))
    else:   # three distinct loads 5 % to 10x apart
        fit = [num(0.1, 1e4, True)]
        fit += [fit[0] * num(1.05, 10.0)]
        fit += [fit[1] * num(1.05, 10.0)]
    return {
        "gear_pair": {"teeth": z, "normal_module_mm": num(0.1, 50, True),
                      "normal_pressure_angle_deg": num(10, 30),
                      "helix_angle_deg": draw(st.sampled_from([0.0, num(0, 45)])),
                      "hand": ["right", "left"],
                      "face_width_mm": [num(wlo, 1000, True), num(wlo, 1000, True)],
                      "profile_shift": [num(*shift), num(*shift)],
                      "bore_diameter_mm": [draw(st.sampled_from([0.0, num(0.1, 1e3, True)])),
                                           0.0]},
        "basic_rack": {"addendum_coefficient": num(0.5, 1.5) if full else num(0.9, 1.1),
                       "dedendum_coefficient": num(0.8, 1.8) if full else num(1.25, 1.5),
                       "root_radius_coefficient": num(0.0, 0.6)},
        "material": {"youngs_modulus_GPa": num(1, 1000, True),
                     "poisson_ratio": num(tiny, 0.5, True) if full else num(0.01, 0.5),
                     "density_kg_m3": num(100, 30000, True)},
        "supports": {"radial_N_per_m": [num(slo, 1e13, True), num(slo, 1e13, True)],
                     "axial_N_per_m": [num(slo, 1e13, True), num(slo, 1e13, True)],
                     "tilt_Nm_per_rad": [num(slo, 1e12, True), num(slo, 1e12, True)],
                     "damping_ratio": num(0, 1)},
        "dynamics": {"mesh_damping_ratio": num(0, 1),
                     "helix_projection": draw(st.sampled_from(["base", "reference"])),
                     "harmonics": draw(st.sampled_from([4, 8, 48])),
                     "mass_kg": draw(st.sampled_from([None, [num(1e-9, 1e5, True),
                                                             num(1e-9, 1e5, True)]])),
                     "polar_inertia_kg_m2": draw(st.sampled_from(
                         [None, [num(1e-18, 1e4, True), num(1e-18, 1e4, True)]]))},
        "ltca": {"positions_per_mesh_cycle": 8, "points_per_contact_line": 4,
                 "fit_loads_Nm": fit,
                 "stiffness_definition": draw(st.sampled_from(["secant", "tangent"]))},
        "schemes": [], "lte_experiment": {"scheme": "unmodified"},
    }


def _accepted_config_computes(over: dict, speed_rpm: float) -> bool:
    """Either the config refuses ``over`` (one-line ConfigError), or ltca, the tvms fit and
    the dynamics at a fit load and ``speed_rpm`` all succeed with finite, positive
    stiffness and a finite RMS acceleration (no exception at all). True if accepted."""
    from gear_twin.config.loader import load_config
    from gear_twin.core.admissible import checked
    from gear_twin.core.flank.modification import Modification
    from gear_twin.core.optimize.objective import Condition, EvaluationContext
    from gear_twin.core.pair import GearPair
    try:
        cfg = checked(load_config(None, over))
    except ConfigError as exc:
        assert "\n" not in str(exc)
        return False
    pair = GearPair(cfg)
    mod = Modification(0.0, 0.0)
    torque = cfg.ltca.fit_loads[1]
    with np.errstate(all="ignore"):
        res = pair.ltca(mod, [torque])[0]
        k = pair.tvms(mod).stiffness(torque)
        ctx = EvaluationContext.from_config(cfg, conditions=(Condition(torque, speed_rpm,
                                                                       1.0),), pair=pair)
        ss = ctx.model.steady_state(k, torque, speed_rpm,
                                    receptance=ctx.receptances[speed_rpm])
    assert np.all(np.isfinite(res.stiffness)) and np.all(res.stiffness > 0), over
    assert np.all(np.isfinite(res.lte_arcsec)), over
    assert np.all(np.isfinite(k)) and np.all(k > 0), over
    assert math.isfinite(ss.rms_discrete()), over
    return True


_SWEEP = dict(deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)


@st.composite
def _sweeps(draw, full):
    return (_sweep_overrides(draw, full),
            math.exp(draw(st.floats(math.log(1e-3), math.log(1e5)))))


#: two thirds of the draws from the middle of the ranges (a third accepted), one third
#: from the full ranges (mostly refused: interference, undercut, contact ratio)
_CASES = st.one_of(_sweeps(False), _sweeps(False), _sweeps(True))


@settings(max_examples=100, **_SWEEP)
@given(case=_CASES)
def test_config_ranges_through_ltca_tvms_dynamics_small(case):
    """Property (small variant, default run): every config the loader accepts within its
    documented ranges runs through ltca, the three-load tvms fit and the harmonic-balance
    dynamics with finite results (8 positions x 4 cells per line: ~0.1 s per accepted
    pair). 100 examples, 30 accepted when measured (1.5-4 s)."""
    _accepted_config_computes(*case)


@pytest.fixture(scope="module")
def slow_selected(request):
    """Skip unless slow tests were asked for (``-m slow`` or GEAR_TWIN_SLOW=1): the
    Makefile's ``make test`` does not deselect the ``slow`` marker."""
    if "slow" not in (request.config.option.markexpr or "") and \
            os.environ.get("GEAR_TWIN_SLOW") != "1":
        pytest.skip("slow: run with -m slow or GEAR_TWIN_SLOW=1 (20-22 s)")


@pytest.mark.slow
@settings(max_examples=1500, **_SWEEP)
@given(case=_CASES)
def test_config_ranges_through_ltca_tvms_dynamics_large(slow_selected, case):
    """Property (large variant, slow): as the small one with 1500 examples (529
    accepted, 20-22 s when measured; a random sweep of this kind over the full ranges found
    the unmodified-flank and Sainsot refusals now in the config)."""
    _accepted_config_computes(*case)


@pytest.mark.parametrize("teeth,module,helix,shift", [
    ((22, 59), 2.0, 32.0, (0.4578, -0.31)), ((17, 43), 3.0, 0.0, (0.3, 0.1)),
    ((30, 31), 1.0, 20.0, (0.0, 0.0)), ((12, 100), 5.0, 15.0, (0.5, -0.2)),
    ((60, 324), 2.0, 32.0, (0.0, 0.0))])
def test_accepted_pairs_compute(teeth, module, helix, shift):
    """The accepted branch of the property is exercised whatever hypothesis draws: these
    pairs (the paper's, a spur pair, a 1:1 pair, a 12-tooth pinion, the largest gear
    Sainsot's form allows with 60 teeth) are accepted and compute."""
    over = {"gear_pair": {"teeth": list(teeth), "normal_module_mm": module,
                          "helix_angle_deg": helix, "profile_shift": list(shift)},
            "ltca": {"positions_per_mesh_cycle": 8, "points_per_contact_line": 4}}
    assert _accepted_config_computes(over, 5000.0)


# --------------------------------------------------------------------------- memory
def test_compliance_sized_before_memory(monkeypatch):
    """The tooth compliance is sized before it is allocated: with a 100 MB limit a
    96 x 100 grid (estimated 311 MB; 306 MB measured peak) is refused in one line naming
    the grid and its keys / options; the default grid (11 MB) is not."""
    monkeypatch.setenv("GEAR_TWIN_MAX_MEMORY_MB", "100")
    run = run_cli(["ltca", "--torque", "100", "--positions", "96", "--points", "100"],
                  timeout_s=60)
    assert_one_line_error(run, "contact grid 96 positions x 100 cells per line",
                          "--positions / --points", "more than the 100 MB allowed")
    from gear_twin.runtime.memory import require_memory
    require_memory(22 * 48 * 36 ** 2 * 8, "the default grid")
    monkeypatch.setenv("GEAR_TWIN_MAX_MEMORY_MB", "abc")
    with pytest.raises(GearTwinError, match="GEAR_TWIN_MAX_MEMORY_MB='abc'"):
        require_memory(1, "x")


def test_memory_error_is_one_line(monkeypatch):
    """An allocation nothing sized beforehand (numpy's MemoryError) ends as one line,
    exit 2, not a traceback."""
    from gear_twin.cli.commands import geometry

    def boom(args):
        raise MemoryError("Unable to allocate 152. GiB for an array")
    monkeypatch.setattr(geometry, "run", boom)
    run = run_cli(["geometry"])
    assert_one_line_error(run, "out of memory: Unable to allocate 152. GiB")
    assert run.rc == 2
