"""Mutation checks: a planted bug in the science core makes its covering tests fail.

Each :class:`Mutation` names one small, plausible bug in a core formula (a sign, an index,
an exponent, a constant), the exact source snippet it replaces (it must occur exactly once
in its module, so a snippet that moved or changed fails the check loudly, naming the
mutation) and the handful of test ids that claim to cover that formula. For each
mutation the covering tests run in a forked child of one runner process whose import
system serves the mutated module: a meta-path finder placed first hands out the mutated
source (compiled under the real file name) for that one module, every other module comes
from the real tree and its compiled bytecode (the real tree is never edited, so an
interrupted run leaves nothing behind; the child checks that the module it imported is
the mutant, else exit 3). The tests run as ``pytest -x -q`` on the named test ids only,
in the child's own process (a covering test must not start a process of its own: that
one would import the real module). The check passes only if they *fail* by a test
failure (exit code 1, "failed" and no error in pytest's summary: a fixture or import
error is not a catch); a mutation that survives fails the check and names itself, its
file and its tests. The unmutated tree must pass all covering tests (one run).

Isolation: every mutant gets its own ``XDG_CACHE_HOME`` / ``GEAR_TWIN_CACHE`` (the
compliance and FE disk caches are keyed by the config, not by the source, so a shared
cache could hand a mutant the unmutated arrays; numba's by the file name, which the
mutant keeps) and, unless the mutation is in the numba kernel,
``GEAR_TWIN_NO_NUMBA_KERNEL=1`` (the numpy LTCA path, equal to the kernel to round-off,
so that no mutant pays a fresh numba compile). The unmutated run uses the user's caches
(nothing in them is stale for the unmutated source; a fresh one cost it a ~6 s compile of
the kernel). Cost per mutant: one fork of a runner that has numpy, scipy and pytest's
plugins imported, pytest's start and a few tests; no copy of the package, nothing
recompiled but the mutated module; the runner's heap is frozen out of the garbage
collector before it forks (``gc.freeze``: pytest's collections at the end of each child
walked, and copied on write, the whole preloaded heap: a trivial test's child 0.35 s ->
0.09 s); pytest's plugins are not auto-loaded in the child (hypothesis's is loaded by
name). ``pytest -q test/test_mutation.py`` in one process on the shared 2-core machine
(load average ~1.5), alternating with the module as it was (a package copy per mutant, a
fresh cache for the unmutated run): 22.6 / 23.5 s -> 13.0 / 14.4 s for the 18 mutations
(user CPU 19.9 / 19.7 s -> 11.4 / 12.6 s); with the shafts wind-up mutation back (19,
its cheap covering test) 33.3 / 34.4 s -> 22.3 / 25.4 s in a slower hour. The kernel
mutant's numba compile (~4-5 s) is the largest part left.

Run ``python test/test_mutation.py`` to print every mutation's result and time.
"""
from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PKG = REPO / "gear_twin"
TIMEOUT_S = 300

#: the forking runner, started once as ``python -c SERVER``: it imports the heavy third-party
#: modules (never gear_twin), then per job (a JSON line on stdin: env, tests, out, and
#: ``mutant`` = {module, file, source} or null) forks a child that puts a finder first on
#: ``sys.meta_path`` serving ``source`` as ``module`` (compiled under ``file``), imports that
#: module and checks it is the mutant (else exit 3), runs ``pytest -x -q`` on the tests with
#: its output in ``out``, and answers the child's exit code as a JSON line. ``preimport``
#: (the guard's own test) imports a module *before* the finder is in place. A fork costs
#: ~0.1 s where a fresh interpreter re-imports numpy, scipy, pytest and its plugins
#: (hypothesis's alone is ~1 s of CPU) for every mutation.
SERVER = """
import json, os, sys
for name in ('numpy', 'scipy', 'scipy.optimize', 'scipy.integrate', 'scipy.linalg',
             'scipy.sparse', 'scipy.sparse.linalg', 'scipy.spatial', 'scipy.interpolate',
             'scipy.signal', 'scipy.special', 'scipy.stats', 'scipy.fft', 'yaml', 'pytest',
             '_pytest.python', '_pytest.fixtures', '_pytest.assertion.rewrite',
             'hypothesis', 'hypothesis.strategies', '_hypothesis_pytestplugin', 'coverage',
             'pytest_cov.plugin', 'pytest_rerunfailures', 'pytest_repeat'):
    try:
        __import__(name)
    except ImportError:
        pass
assert not any(m == 'gear_twin' or m.startswith('gear_twin.') for m in sys.modules)
import importlib, importlib.abc, importlib.util
import gc
gc.freeze()     # the preloaded heap out of every child's collections (and copy-on-write)


class Mutant(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def __init__(self, module, file, source):
        self.module, self.file, self.source = module, file, source

    def find_spec(self, name, path=None, target=None):
        if name != self.module:
            return None
        return importlib.util.spec_from_file_location(name, self.file, loader=self)

    def create_module(self, spec):
        return None

    def exec_module(self, module):
        exec(compile(self.source, self.file, 'exec', dont_inherit=True), module.__dict__)
        module.__gear_twin_mutant__ = True


for line in sys.stdin:
    job = json.loads(line)
    pid = os.fork()
    if pid == 0:
        try:
            fd = os.open(job['out'], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            os.environ.clear()
            os.environ.update(job['env'])
            os.environ['PYTEST_DISABLE_PLUGIN_AUTOLOAD'] = '1'    # see below
            if job.get('preimport'):
                importlib.import_module(job['preimport'])
            m = job.get('mutant')
            if m:
                sys.meta_path.insert(0, Mutant(m['module'], m['file'], m['source']))
                mod = importlib.import_module(m['module'])
                if not getattr(mod, '__gear_twin_mutant__', False):
                    print('mutant not imported:', m['module'], 'from', mod.__spec__.loader,
                          flush=True)
                    os._exit(3)
            import pytest
            # plugins not auto-loaded (~0.2 s of each start): only hypothesis's is needed
            plugins = ['-p', '_hypothesis_pytestplugin'] \
                if '_hypothesis_pytestplugin' in sys.modules else []
            rc = pytest.main(['-x', '-q', '-p', 'no:cacheprovider', *plugins, *job['tests']])
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(int(rc))
        except BaseException as exc:
            print('runner error:', repr(exc), flush=True)
            os._exit(4)
    _, status = os.waitpid(pid, 0)
    print(json.dumps({'rc': os.waitstatus_to_exitcode(status)}), flush=True)
"""


class Runner:
    """The forking runner (:data:`SERVER`) in a subprocess, started once per use."""

    def __init__(self):
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1",
                   MKL_NUM_THREADS="1")
        self.proc = subprocess.Popen([sys.executable, "-c", SERVER], cwd=REPO, env=env,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     text=True)

    def run(self, out: Path, env: dict, tests, mutant: dict | None = None,
            preimport: str = "") -> subprocess.CompletedProcess:
        """pytest on ``tests`` (with ``mutant`` served, if given); stdout = its output,
        kept in the file ``out``."""
        self.proc.stdin.write(json.dumps({"env": env, "tests": list(tests), "out": str(out),
                                          "mutant": mutant, "preimport": preimport}) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError("the mutation runner died")
        text = out.read_text() if out.exists() else ""
        return subprocess.CompletedProcess(list(tests), json.loads(line)["rc"], text, "")

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=TIMEOUT_S)


@dataclass(frozen=True)
class Mutation:
    """One planted bug: in ``path`` (under gear_twin/) replace ``old`` (exactly once) by
    ``new``; ``tests`` are the test ids (relative to the repository) that must fail."""
    name: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]
    kernel: bool = False          # the bug is in the numba kernel: run it compiled


MUTATIONS = (
    # --- the eight of the audit -------------------------------------------------------
    Mutation("hertz-depth-term-nu(1-nu)", "core/contact/hertz.py",
             "- nu * (1.0 + nu) * t / (np.sqrt(1.0 + t * t) + t)",
             "- nu * (1.0 - nu) * t / (np.sqrt(1.0 + t * t) + t)",
             ("test/test_hertz.py::test_approach_against_integrated_flamant_stresses",)),
    Mutation("tvms-eq23-exponent-1/2", "core/contact/tvms.py",
             "c[:, 1] * P + c[:, 2] * P ** (2.0 / 3.0)",
             "c[:, 1] * P + c[:, 2] * P ** (1.0 / 2.0)",
             ("test/test_tvms.py::test_fit_passes_through_the_three_loads",)),
    Mutation("dynamics-gear-swing-sign", "core/dynamics/model.py",
             "-R2 * sb * sp, -R2 * sb * cp, -R2 * cb],",
             "R2 * sb * sp, R2 * sb * cp, -R2 * cb],",
             ("test/test_dynamics.py::test_projection_vector_by_hand_for_a_helical_pair",)),
    Mutation("lte-eq36-reference-index", "core/lte/angles.py",
             "return (p2 - reference[1]) - (p1 - reference[0]) / gear_ratio",
             "return (p2 - reference[0]) - (p1 - reference[0]) / gear_ratio",
             ("test/test_lte.py::test_eq36_recovers_delta_whatever_the_start_angles",)),
    Mutation("iso6336-q-C5-x1/zn2", "core/geometry.py",
             "C[4] * x1 / zn1", "C[4] * x1 / zn2",
             ("test/test_geometry.py::test_iso6336_profile_shifted_helical_example_by_hand",)),
    Mutation("iso6336-q-C7-x2/zn1", "core/geometry.py",
             "C[6] * x2 / zn2", "C[6] * x2 / zn1",
             ("test/test_geometry.py::test_iso6336_profile_shifted_helical_example_by_hand",)),
    Mutation("iso6336-cga-constant-0.5", "core/geometry.py",
             "(0.75 * self.transverse_contact_ratio + 0.25)",
             "(0.75 * self.transverse_contact_ratio + 0.5)",
             ("test/test_geometry.py::test_iso6336_worked_example_by_hand",)),
    Mutation("pdas-kernel-hertz-nu(1-nu)", "core/contact/pdas_kernel.py",
             "- nu * (1.0 + nu) * t / (r + t))", "- nu * (1.0 - nu) * t / (r + t))",
             ("test/test_pdas_kernel.py::test_kernel_equals_numpy",), kernel=True),
    Mutation("sainsot-coefficient-/10", "core/contact/tooth_beam.py",
             "4.7702e-3, 0.0271, 6.8045]", "4.7702e-3, 0.0271, 0.68045]",
             ("test/test_compliance.py::test_foundation_diagonal_is_sainsot_formula",)),
    # --- one more per core package ----------------------------------------------------
    Mutation("flank-rack-normal-slope", "core/flank/rack.py",
             "nrm = np.stack([-2 * A * u, np.ones_like(u)",
             "nrm = np.stack([-A * u, np.ones_like(u)",
             ("test/test_surfaces.py::test_profile_section_equals_brute_force_envelope",)),
    Mutation("tca-te-reference-helix", "core/flank/tca.py",
             "np.asarray(approach) / (math.cos(geo.base_helix_angle)",
             "np.asarray(approach) / (math.cos(geo.helix_angle)",
             ("test/test_tca.py::test_table3_schemes_give_localised_contact_and_te",)),
    Mutation("iso-khb-line-load-on-diameter", "core/contact/iso_khb.py",
             "Ft = T / geo.pitch_radius[0]", "Ft = T / geo.pitch_diameter[0]",
             ("test/test_misalignment.py::test_iso_method_c_by_hand",)),
    Mutation("iso6336-cgb-factor-0.8", "core/geometry.py",
             "cga, 0.85 * cga, (zn1, zn2))", "cga, 0.8 * cga, (zn1, zn2))",
             ("test/test_geometry.py::test_iso6336_profile_shifted_helical_example_by_hand",)),
    Mutation("dynamics-eq35-parseval-factor", "core/dynamics/harmonic_balance.py",
             "return math.sqrt(2.0 * float(np.sum(np.abs(accel_harmonics[1:hi]) ** 2)))",
             "return math.sqrt(float(np.sum(np.abs(accel_harmonics[1:hi]) ** 2)))",
             ("test/test_decomposition.py::"
              "test_shares_sum_to_one_and_parseval_against_the_time_domain",)),
    Mutation("dynamics-eq20-equivalent-mass", "core/dynamics/model.py",
             "self.m_e = I1 * I2 / (I1 * R2 ** 2 + I2 * R1 ** 2)",
             "self.m_e = I1 * I2 / (I1 * R1 ** 2 + I2 * R2 ** 2)",
             ("test/test_dynamics.py::test_single_dof_natural_frequency",)),
    Mutation("lte-last-cycle-dropped", "core/lte/cycles.py",
             "mask = (index >= 0) & (index < complete)",
             "mask = (index >= 0) & (index < complete - 1)",
             ("test/test_lte_paths.py::"
              "test_completeness_rule_counts_every_cycle_of_a_half_open_record",)),
    Mutation("optimize-eq34-unweighted-mean", "core/optimize/objective.py",
             "objective = float(sum(c.weight * x for c, x in zip(ctx.conditions, rms)))",
             "objective = float(sum(x for c, x in zip(ctx.conditions, rms)) / len(rms))",
             ("test/test_objective.py::test_objective_is_weighted_mean_of_eq35",)),
    Mutation("duty-drag-without-half", "core/duty/vehicle.py",
             "return roll + 0.5 * veh.air_density * veh.drag_area * v ** 2",
             "return roll + veh.air_density * veh.drag_area * v ** 2",
             ("test/test_duty_cycle.py::test_constant_speed_gives_the_road_load_torque_by_hand",)),
    Mutation("shafts-periodic-state-without-wind-up", "core/dynamics/harmonic_balance.py",
             "X[0, sup] = (f[sup] - g[sup] * F0) / k[sup]",
             "X[0, sup] = (0.0 * f[sup] - g[sup] * F0) / k[sup]",
             ("test/test_shafts_time.py::"
              "test_harmonic_balance_state_returns_to_itself_after_one_period",)),
)


# --------------------------------------------------------------------------- machinery
def _mutated_source(m: Mutation) -> str:
    """The module's source with the one replacement (fails naming the mutation if the
    snippet is not there exactly once, or the result does not parse)."""
    src = (PKG / m.path).read_text()
    count = src.count(m.old)
    assert count == 1, (f"mutation {m.name}: snippet {m.old!r} occurs {count} times in "
                        f"gear_twin/{m.path} (must be once) - update the mutation list")
    out = src.replace(m.old, m.new)
    assert out != src, f"mutation {m.name}: the replacement changes nothing"
    try:
        ast.parse(out)
    except SyntaxError as exc:  # pragma: no cover - a mutation list error
        pytest.fail(f"mutation {m.name}: the mutant does not parse ({exc})")
    return out


def mutant_job(m: Mutation) -> dict:
    """What the runner serves for ``m``: the module's dotted name, its real file, the
    mutated source."""
    return {"module": "gear_twin." + m.path[:-len(".py")].replace("/", "."),
            "file": str(PKG / m.path), "source": _mutated_source(m)}


def run_mutant(runner: Runner, m: Mutation | None, root: Path,
               tests=None) -> subprocess.CompletedProcess:
    """Run ``m``'s covering tests (or ``tests``) with ``m`` served (None: the unmutated
    tree, with the user's caches); ``root``: a fresh folder for the output and the
    mutant's caches."""
    tests = tests or m.tests
    env = dict(os.environ)
    env.pop("GEAR_TWIN_NO_NUMBA_KERNEL", None)
    if m is not None:
        cache = root / "cache"
        cache.mkdir()
        env.update(XDG_CACHE_HOME=str(cache), GEAR_TWIN_CACHE=str(cache / "fe"),
                   NUMBA_CACHE_DIR=str(cache / "numba"))
    if m is None or not m.kernel:
        env["GEAR_TWIN_NO_NUMBA_KERNEL"] = "1"
    return runner.run(root / "pytest.out", env, tests,
                      None if m is None else mutant_job(m))


@pytest.fixture(scope="module")
def runner():
    r = Runner()
    yield r
    r.close()


def test_every_snippet_occurs_once_and_every_covering_test_exists():
    """The mutation list is current: each snippet is in its module exactly once, the
    mutant parses, and each covering test id names an existing test function."""
    for m in MUTATIONS:
        _mutated_source(m)
        for tid in m.tests:
            file, _, func = tid.partition("::")
            text = (REPO / file).read_text()
            assert f"def {func.split('[')[0]}(" in text, f"mutation {m.name}: no test {tid}"


def test_the_list_covers_every_core_package():
    """At least one mutation in each science package the suite claims to check."""
    packages = {m.path.split("/")[1] for m in MUTATIONS if m.path.count("/") > 1}
    assert packages >= {"flank", "contact", "dynamics", "lte", "optimize", "duty"}
    assert "core/geometry.py" in {m.path for m in MUTATIONS}


def test_a_mutant_is_really_the_one_imported(runner, tmp_path):
    """The runner refuses to test the real module instead of the mutant: with the real
    module imported before the finder is in place, the child reports it (exit code 3,
    not a pytest result); served normally, the mutant is what the tests import."""
    m = MUTATIONS[0]
    job = mutant_job(m)
    env = dict(os.environ, GEAR_TWIN_NO_NUMBA_KERNEL="1")
    proc = runner.run(tmp_path / "real.out", env, m.tests, job, preimport=job["module"])
    assert proc.returncode == 3 and "mutant not imported" in proc.stdout, proc.stdout
    probe = tmp_path / "test_probe.py"
    probe.write_text(f"import {job['module']} as mod\n\n\ndef test_mutant():\n"
                     f"    assert mod.__gear_twin_mutant__\n"
                     f"    assert {m.new!r} in mod.__spec__.loader.source\n")
    proc = runner.run(tmp_path / "served.out", env, [str(probe)], job)
    assert proc.returncode == 0, proc.stdout


def outcome(proc: subprocess.CompletedProcess) -> str:
    """'passed', 'failed' (a test assertion failed: exit 1, "N failed" and no error in
    pytest's summary) or 'broken' (anything else: an error in a fixture or at import,
    a collection or usage error - the mutation was not *caught* by a test)."""
    lines = proc.stdout.strip().splitlines()
    summary = lines[-1] if lines else ""
    if proc.returncode == 0 and re.search(r"\d+ passed", summary) and \
            not re.search(r"failed|error", summary):
        return "passed"
    if proc.returncode == 1 and re.search(r"\d+ failed", summary) and \
            not re.search(r"\d+ errors?", summary):
        return "failed"
    return "broken"


def test_the_unmutated_tree_passes_every_covering_test(runner, tmp_path):
    """The runner itself is sound: all covering tests pass on the unmutated tree (one
    run), so a failure on a mutant is the mutation's doing."""
    tests = sorted({t for m in MUTATIONS for t in m.tests})
    proc = run_mutant(runner, None, tmp_path, tests)
    tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-20:])
    assert outcome(proc) == "passed", f"the unmutated tree fails:\n{tail}"


def test_a_surviving_mutant_is_reported(runner, tmp_path):
    """The check can fail: a mutation that changes nothing the tests can see (the same
    expression with extra parentheses) is served, its covering test passes, and the
    outcome is 'passed' - which :func:`test_planted_bug_is_caught` reports as SURVIVED."""
    m = MUTATIONS[3]
    assert m.name == "lte-eq36-reference-index"
    same = Mutation("no-op", m.path, m.old, m.old.replace(
        "(p1 - reference[0]) / gear_ratio", "((p1 - reference[0]) / gear_ratio)"), m.tests)
    assert same.new != same.old
    proc = run_mutant(runner, same, tmp_path)
    assert outcome(proc) == "passed", proc.stdout[-2000:]


@pytest.mark.parametrize("m", MUTATIONS, ids=[m.name for m in MUTATIONS])
def test_planted_bug_is_caught(runner, m, tmp_path):
    """The covering tests fail on the mutant by a test failure (not an error in a
    fixture, at import or in collection)."""
    proc = run_mutant(runner, m, tmp_path)
    tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-15:])
    result = outcome(proc)
    assert result != "passed", (f"mutation {m.name} SURVIVED: gear_twin/{m.path} "
                                f"{m.old!r} -> {m.new!r} passes {', '.join(m.tests)}")
    assert result == "failed", (f"mutation {m.name}: the covering tests did not fail "
                                f"cleanly (pytest exit {proc.returncode}):\n{tail}")


# --------------------------------------------------------------------------- no copied results
def test_robust_table_designs_come_from_a_schemes_run(cfg):
    """benchmarks/ltca.py holds no optimum: robust_designs takes our designs from the
    ``table3[]`` rows of a ``gear-twin schemes --json`` output, the paper's scheme 4 from
    the config; its source and robust_table's have no number but 0."""
    import inspect

    from gear_twin.benchmarks import ltca as bench
    rows = {"table3": [{"name": "ours_full", "label": "Our optimum over the full range",
                        "a": 1.25e-3, "b": 2.5e-3}]}
    designs = bench.robust_designs(cfg, rows)
    s4 = cfg.scheme("scheme4")
    assert designs == {"Our optimum over the full range": (1.25e-3, 2.5e-3),
                       "paper scheme 4": (s4.a, s4.b), "unmodified": (0.0, 0.0)}
    for fn in (bench.robust_designs, bench.robust_table):
        numbers = [n.value for n in ast.walk(ast.parse(inspect.getsource(fn)))
                   if isinstance(n, ast.Constant) and isinstance(n.value, float)]
        assert set(numbers) <= {0.0}, (fn.__name__, numbers)


if __name__ == "__main__":      # a report of every mutation, its wall time, the total CPU
    import resource
    import tempfile

    run = Runner()
    t_all = time.perf_counter()
    for mut in MUTATIONS:
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            res = run_mutant(run, mut, Path(tmp))
        verdict = {"passed": "SURVIVED", "failed": "caught"}.get(outcome(res), "BROKEN")
        print(f"{mut.name:36s} {verdict:9s} {time.perf_counter() - t0:6.1f} s wall")
        if outcome(res) != "failed":
            print(res.stdout[-3000:])
    run.close()
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(f"{len(MUTATIONS)} mutations: {time.perf_counter() - t_all:.1f} s wall, "
          f"{use.ru_utime + use.ru_stime:.1f} s CPU (runner and its children)")
