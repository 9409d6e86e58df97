"""The front door: ``gear-twin --help`` and every ``gear-twin <command> --help`` answer
without importing scipy (the commands import the core they run inside ``run``), and the
option constants read from the core's source equal the core's values.

These are correctness properties, not timings (the CPU time is measured with ``time``
and stated in the README): which modules a process loaded is exact, and so is the
equality of two constants.
"""
from __future__ import annotations

import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from gear_twin.cli.main import COMMANDS
from gear_twin import limits

ROOT = Path(__file__).resolve().parents[1]

#: every help text, printed in one process; then what that process had imported
_PROBE = r"""
import contextlib, io, json, sys
from gear_twin.cli.main import COMMANDS, main
texts = {}
for argv in [["--help"]] + [[c, "--help"] for c in COMMANDS]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        try:
            rc = main(argv)
        except SystemExit as exc:
            rc = exc.code
    texts[" ".join(argv)] = [rc, out.getvalue()]
heavy = sorted(m for m in ("scipy", "numpy", "matplotlib", "pymoo", "numba", "rclpy", "mcap",
                           "gmsh", "skfem", "dask") if m in sys.modules)
print(json.dumps({"texts": texts, "heavy": heavy}))
"""


@pytest.fixture(scope="module")
def probe() -> dict:
    out = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True,
                         cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_help_imports_no_heavy_dependency(probe):
    """``--help`` of the dispatcher and of all commands load none of scipy, numpy, matplotlib,
    pymoo, numba, rclpy, mcap, gmsh, scikit-fem, dask."""
    assert probe["heavy"] == []


def test_every_help_is_complete(probe):
    """Each help exits 0; the dispatcher's lists every command, each command's names its
    common options (the parser was built whole, not a stub)."""
    top = probe["texts"]["--help"]
    assert top[0] == 0
    for name in COMMANDS:
        assert name in top[1], name
        rc, text = probe["texts"][f"{name} --help"]
        assert rc == 0, name
        assert text.startswith(f"usage: gear-twin {name}"), text[:80]
        assert "--config FILE" in text and "--json" in text, name


def test_a_command_still_loads_its_core_when_it_runs(tmp_path):
    """The lazy imports happen when the command runs: ``gear-twin geometry --json``
    gives the geometry (center distance of the default pair, 95.806 mm: docs) and has
    then loaded the core (scipy among it)."""
    code = ("import sys, contextlib, io; from gear_twin.cli.main import main\n"
            "buf = io.StringIO()\n"
            "with contextlib.redirect_stdout(buf): rc = main(['geometry', '--json'])\n"
            "print(rc, 'scipy' in sys.modules); print(buf.getvalue())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, timeout=300)
    first, _, rest = out.stdout.partition("\n")
    assert first == "0 True", out.stderr
    assert json.loads(rest)["center_distance_mm"] == pytest.approx(95.806, abs=5e-4)


@pytest.mark.parametrize("module, name, leaf", [
    ("gear_twin.core.rig.scenario", "SCENARIOS", "SCENARIOS"),
    ("gear_twin.core.dynamics.runup", "DEFAULT_SPEED_RANGE_RPM", "DEFAULT_SPEED_RANGE_RPM"),
    ("gear_twin.core.dynamics.runup", "DEFAULT_SPEED_COUNT", "DEFAULT_SPEED_COUNT"),
    ("gear_twin.core.optimize.uncertainty", "RECOMMENDED", "RECOMMENDED_VARIANT"),
    ("gear_twin.core.optimize.uncertainty", "PARAMETERS", "UNCERTAINTY_PARAMETERS"),
    ("gear_twin.io.measured_bag", "DEFAULT_DRIVE_RATE_HZ", "DEFAULT_DRIVE_RATE_HZ"),
    ("gear_twin.config.loader", "POPULATION_RANGE", "POPULATION_RANGE"),
    ("gear_twin.config.loader", "GENERATIONS_RANGE", "GENERATIONS_RANGE"),
    ("gear_twin.io.csv_import", "TIME_UNITS", "TIME_UNITS"),
    ("gear_twin.io.csv_import", "ANGLE_UNITS", "ANGLE_UNITS"),
    ("gear_twin.io.csv_import", "TORQUE_UNITS", "TORQUE_UNITS"),
    ("gear_twin.io.csv_import", "SPEED_UNITS", "SPEED_UNITS"),
])
def test_the_core_uses_the_leaf_values_the_options_are_built_from(module, name, leaf):
    """One definition: the owning module's constant is the leaf's object (not a copy)."""
    assert getattr(importlib.import_module(module), name) is getattr(limits, leaf)


def test_the_objective_names_are_the_search_objectives_in_order():
    """The ``--objectives`` help lists exactly the NSGA-II objectives, in their order."""
    from gear_twin.core.optimize.pareto import OBJECTIVES
    assert tuple(OBJECTIVES) == limits.OBJECTIVE_NAMES


def test_the_leaf_imports_nothing_heavy():
    """gear_twin.limits loads only gear_twin.units (and math) in a fresh interpreter, beyond
    what importing the package itself loads (the discovery default)."""
    code = ("import sys, gear_twin; before = set(sys.modules); import gear_twin.limits; "
            "print(sorted(m for m in set(sys.modules) - before if m.startswith('gear_twin')), "
            "'numpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "['gear_twin.limits', 'gear_twin.units'] False", out


#: run a module as __main__ with some top-level packages made unimportable (as in an
#: interpreter without the project's venv)
_WITHOUT = r"""
import importlib.abc, runpy, sys
BLOCKED = set(sys.argv[1].split(","))
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, Block())
sys.argv = [sys.argv[2]] + sys.argv[3:]
runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
"""


def _run_without(blocked: str, module: str, *argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", _WITHOUT, blocked, module, *argv],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)


def test_example_without_its_dependencies_says_how_to_run_it():
    """custom_sweep run where mcap is missing: exit 2, one line naming the module and
    the venv command (not a traceback)."""
    out = _run_without("mcap", "gear_twin.examples.custom_sweep", "--help")
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith("custom_sweep: error: No module named 'mcap'")
    assert ".venv/bin/python -m gear_twin.examples.custom_sweep" in lines[0]


def test_cli_without_a_dependency_is_one_line():
    """gear-twin geometry where scipy is missing: the one error line pointing at the
    venv, exit 2; its --help still works (it needs no scipy)."""
    out = _run_without("scipy", "gear_twin.cli", "geometry")
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip().splitlines() == [
        "gear-twin: error: No module named 'scipy': run gear-twin from the project's venv "
        "(`make setup`, then `.venv/bin/gear-twin`)"]
    assert _run_without("scipy", "gear_twin.cli", "geometry", "--help").returncode == 0
