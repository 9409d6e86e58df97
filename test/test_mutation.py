"""Mutation checks: a planted bug in the science core makes its covering tests fail.

Each :class:`Mutation` names one small, plausible bug in a core formula (a sign, an index,
an exponent, a constant), the exact source snippet it replaces (it must occur exactly once
in its module, so a snippet that moved or changed fails the check loudly, naming the
mutation) and the handful of test ids that claim to cover that formula. For each mutation
the package is copied to a temporary folder, the one snippet is replaced there (the real
tree is never edited, so an interrupted run leaves nothing behind), and the covering tests
run in a subprocess with the copy first on ``PYTHONPATH`` (``pytest -x -q``). The check
passes only if they *fail* with test failures (pytest exit code 1); a mutation that
survives fails the check and names itself, its file and its tests.

Isolation: every subprocess gets its own ``XDG_CACHE_HOME`` / ``GEAR_TWIN_CACHE`` (the
compliance and FE disk caches are keyed by the config, not by the source, so a shared
cache could hand a mutant the unmutated arrays) and, unless the mutation is in the numba
kernel, ``GEAR_TWIN_NO_NUMBA_KERNEL=1`` (the numpy LTCA path, equal to the kernel to
round-off, so that no mutant pays a fresh numba compile). Cost: one interpreter start and
a few tests per mutation (about 25 s in all on an idle machine).

Run ``python test/test_mutation.py`` to print every mutation's result and time.
"""
from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PKG = REPO / "gear_twin"
TIMEOUT_S = 300

#: started as ``python -c RUNNER <copy> <test ids...>``: the package must come from the copy
RUNNER = (
    "import sys\n"
    "root = sys.argv[1]\n"
    "sys.path.insert(0, root)\n"
    "import gear_twin\n"
    "if not gear_twin.__file__.startswith(root):\n"
    "    print(f'mutant not imported: gear_twin from {gear_twin.__file__}', file=sys.stderr)\n"
    "    sys.exit(3)\n"
    "import pytest\n"
    "sys.exit(pytest.main(['-x', '-q', '-p', 'no:cacheprovider', '-p', 'no:randomly',\n"
    "                      *sys.argv[2:]]))\n")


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
             "-R2 * sb * sp, -R2 * sb * cp, -R2 * cb])",
             "R2 * sb * sp, R2 * sb * cp, -R2 * cb])",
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
             ("test/test_surfaces.py::test_profile_deviation_is_the_rack_parabola",)),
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


def _mutant_package(m: Mutation, root: Path) -> Path:
    """A copy of gear_twin/ under ``root`` with ``m`` applied; returns ``root``."""
    shutil.copytree(PKG, root / "gear_twin",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc"))
    (root / "gear_twin" / m.path).write_text(_mutated_source(m))
    return root


def run_mutant(m: Mutation, root: Path) -> subprocess.CompletedProcess:
    """Run ``m``'s covering tests on a mutated copy under ``root`` (a fresh folder)."""
    _mutant_package(m, root)
    cache = root / "cache"
    cache.mkdir()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(root)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]),
        XDG_CACHE_HOME=str(cache), GEAR_TWIN_CACHE=str(cache / "fe"),
        NUMBA_CACHE_DIR=str(cache / "numba"))
    env.pop("GEAR_TWIN_NO_NUMBA_KERNEL", None)
    if not m.kernel:
        env["GEAR_TWIN_NO_NUMBA_KERNEL"] = "1"
    return subprocess.run([sys.executable, "-c", RUNNER, str(root), *m.tests], cwd=REPO,
                          env=env, text=True, capture_output=True, timeout=TIMEOUT_S)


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


def test_a_mutant_is_really_the_one_imported(tmp_path):
    """The runner refuses to test the real package instead of the copy: a copy under a
    folder that is not first on the path is reported (exit code not 0 or 1)."""
    m = MUTATIONS[0]
    _mutant_package(m, tmp_path)
    proc = subprocess.run([sys.executable, "-c", RUNNER, str(tmp_path / "elsewhere"),
                           *m.tests], cwd=REPO, text=True, capture_output=True,
                          timeout=TIMEOUT_S)
    assert proc.returncode == 3 and "mutant not imported" in proc.stderr


@pytest.mark.parametrize("m", MUTATIONS, ids=[m.name for m in MUTATIONS])
def test_planted_bug_is_caught(m, tmp_path):
    """The covering tests fail (pytest exit 1: a test failed, not a collection or usage
    error) on the mutant."""
    proc = run_mutant(m, tmp_path)
    tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-15:])
    assert proc.returncode != 0, (f"mutation {m.name} SURVIVED: gear_twin/{m.path} "
                                  f"{m.old!r} -> {m.new!r} passes {', '.join(m.tests)}")
    assert proc.returncode == 1, (f"mutation {m.name}: the covering tests did not run "
                                  f"(pytest exit {proc.returncode}):\n{tail}")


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


if __name__ == "__main__":      # a report of every mutation, with its wall and CPU time
    import resource
    import tempfile

    def _cpu() -> float:
        r = resource.getrusage(resource.RUSAGE_CHILDREN)
        return r.ru_utime + r.ru_stime

    for mut in MUTATIONS:
        t0, c0 = time.perf_counter(), _cpu()
        with tempfile.TemporaryDirectory() as tmp:
            res = run_mutant(mut, Path(tmp))
        verdict = {0: "SURVIVED", 1: "caught"}.get(res.returncode, f"exit {res.returncode}")
        print(f"{mut.name:36s} {verdict:9s} {time.perf_counter() - t0:6.1f} s wall "
              f"{_cpu() - c0:6.1f} s cpu")
        if res.returncode not in (0, 1):
            print(res.stdout[-2000:], res.stderr[-2000:])
