"""The LTCA kernel's chains on threads (kernel_threads.chains / threads,
ltca.solve_loads_of_fields) and the lean TVMS fit (pair.LEAN_FIT): the same loads bit for
bit whatever the thread count, each field as if solved alone, and one line for a bad
thread count."""
from __future__ import annotations

import os
import select
import subprocess
import sys
import threading

import numpy as np
import pytest

import gear_twin.core.pair as pair_mod
from gear_twin.config.loader import load_config
from gear_twin.core.admissible import checked
from gear_twin.core.contact import kernel_threads, ltca, pdas_kernel
from gear_twin.core.contact.misalignment import Misalignment
from gear_twin.core.flank.modification import PhysicalModification
from gear_twin.core.pair import GearPair
from gear_twin.errors import GearTwinError

pytestmark = pytest.mark.skipif(not pdas_kernel.ready(), reason="numba kernel not available")

LOADS = [100.0, 250.0, 400.0]


@pytest.fixture(scope="module")
def pair():
    cfg = checked(load_config(overrides={"ltca": {"positions_per_mesh_cycle": 24,
                                                  "points_per_contact_line": 24}}))
    return GearPair(cfg)


def _gaps(pair, tip_um, crown_um, f_ma_um=0.0):
    m = pair.from_physical(PhysicalModification(tip_um * 1e-6, crown_um * 1e-6))
    return pair.gaps(m, misalignment=Misalignment(f_ma=f_ma_um * 1e-6))


def test_chains_split_where_no_warm_start_links_two_systems():
    """By hand: two loads x three positions, then the same load again from position 0
    (a second field): three chains; a skipped position also starts a chain."""
    pos = np.array([0, 1, 2, 0, 1, 2, 0, 1, 2, 0, 2])
    F = np.array([1.0] * 3 + [2.0] * 3 + [1.0] * 3 + [3.0] * 2)
    assert kernel_threads.chains(pos, F) == [(0, 3), (3, 6), (6, 9), (9, 10), (10, 11)]
    assert kernel_threads.chains(np.array([], dtype=int), np.array([])) == []


@pytest.mark.parametrize("threads", ["2", "3"])
def test_threads_give_the_serial_loads_bit_for_bit(pair, monkeypatch, threads):
    comp = pair.compliance
    g = _gaps(pair, 10.0, 30.0)
    ltca.solve_loads(comp, g, LOADS)          # the first call of a process runs serially
    monkeypatch.setenv(kernel_threads.THREADS_VAR, "1")
    F1, p1, Z1 = ltca.solve_loads(comp, g, LOADS)
    monkeypatch.setenv(kernel_threads.THREADS_VAR, threads)
    assert kernel_threads.threads() == int(threads)
    F2, p2, Z2 = ltca.solve_loads(comp, g, LOADS)
    assert np.array_equal(p1, p2) and np.array_equal(Z1, Z2) and np.array_equal(F1, F2)
    assert np.abs(p1.sum(axis=2) / F1[:, None] - 1).max() < 1e-9     # a real solution


def test_fields_solved_together_equal_each_solved_alone(pair, monkeypatch):
    """Three fields (one per torque for one of them, as the shafts' tilt gives) in one call
    on two threads: each equals its own solve_loads, bit for bit."""
    comp = pair.compliance
    fields = [_gaps(pair, 3.0, 35.0), _gaps(pair, 20.0, 50.0, f_ma_um=8.0),
              np.stack([_gaps(pair, 5.0, 10.0, f_ma_um=f) for f in (2.0, 4.0, 6.0)])]
    monkeypatch.setenv(kernel_threads.THREADS_VAR, "2")
    together = ltca.solve_loads_of_fields(comp, fields, LOADS)
    monkeypatch.setenv(kernel_threads.THREADS_VAR, "1")
    assert len(together) == 3
    for field, (F, p, Z) in zip(fields, together):
        Fa, pa, Za = ltca.solve_loads(comp, field, LOADS)
        assert np.array_equal(p, pa) and np.array_equal(Z, Za) and np.array_equal(F, Fa)
    assert ltca.solve_loads_of_fields(comp, [], LOADS) == []


def test_off_the_main_thread_one_thread(monkeypatch):
    monkeypatch.setenv(kernel_threads.THREADS_VAR, "2")
    seen = []
    t = threading.Thread(target=lambda: seen.append(kernel_threads.threads()))
    t.start()
    t.join()
    assert seen == [1] and kernel_threads.threads() == 2


@pytest.mark.parametrize("raw", ["0", "-1", "two", "1.5"])
def test_a_bad_thread_count_is_one_line_naming_the_variable(monkeypatch, raw):
    monkeypatch.setenv(kernel_threads.THREADS_VAR, raw)
    with pytest.raises(GearTwinError) as exc:
        kernel_threads.threads()
    assert exc.value.key == kernel_threads.THREADS_VAR and exc.value.value == raw


def test_a_bad_thread_count_at_the_command_line(tmp_path):
    env = {"GEAR_TWIN_LTCA_THREADS": "0", "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    out = subprocess.run([sys.executable, "-m", "gear_twin.cli", "ltca", "--torque", "200",
                          "--positions", "12", "--points", "12"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 2, out.stderr
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "GEAR_TWIN_LTCA_THREADS" in lines[0], out.stderr
    assert "Traceback" not in out.stderr


def test_the_pools_workers_get_one_kernel_thread():
    from gear_twin.core.optimize import evaluator
    assert kernel_threads.THREADS_VAR in evaluator._THREAD_VARS


def test_lean_fit_equals_the_fit_through_ltca_results(pair, monkeypatch):
    """pair.LEAN_FIT: Eq. 23 on solve_fit_loads against Eq. 23 on the cached LtcaResults
    (the reference): the same coefficients bit for bit; the lean fit leaves no LTCA results
    in the cache, and a pair that holds them fits on them."""
    d = PhysicalModification(12e-6, 40e-6)
    lean = GearPair(pair.cfg, pair.geo, pair.compliance)
    m = lean.from_physical(d)
    a = lean.tvms(m)
    assert not any(lean._ltca.values())                 # no LtcaResult made
    monkeypatch.setattr(pair_mod, "LEAN_FIT", False)
    ref = GearPair(pair.cfg, pair.geo, pair.compliance)
    b = ref.tvms(m)
    assert np.array_equal(a.coefficients, b.coefficients)
    assert isinstance(b.fit_results[0], ltca.LtcaResult)
    assert isinstance(a.fit_results[0], ltca.LoadSolution)
    monkeypatch.setattr(pair_mod, "LEAN_FIT", True)
    held = GearPair(pair.cfg, pair.geo, pair.compliance)
    held.ltca(m, held.cfg.ltca.fit_loads)
    c = held.tvms(m)
    assert isinstance(c.fit_results[0], ltca.LtcaResult)
    assert np.array_equal(c.coefficients, b.coefficients)


def test_the_speed_study_times_three_paths_and_restores_the_defaults(monkeypatch):
    """benchmarks.grid_study.speed (gear-twin bench --only ltca): reference, one thread and
    fast path on a coarse grid; every figure positive; the switches and the user's thread
    count restored afterwards."""
    from gear_twin.benchmarks import grid_study
    from gear_twin.core.dynamics import harmonic_balance
    from gear_twin.core.optimize import robust
    monkeypatch.setenv(kernel_threads.THREADS_VAR, "2")
    (row,) = grid_study.speed([(12, 12)], repeats=1)
    for kind in ("plain", "robust"):
        for path in ("reference", "one_thread", "fast"):
            assert row[f"{kind}_{path}_ms"] > 0
    assert row["threads"] == 2
    table = grid_study.speed_markdown([row]).splitlines()
    assert len(table) == 3 and table[2].startswith("| 12 × 12 |") and table[2].count("ms") == 6
    assert os.environ[kernel_threads.THREADS_VAR] == "2"
    assert ltca.WARM_POSITIONS and ltca.SQRT_STEP and ltca.ACTIVE_GAPS and pair_mod.LEAN_FIT
    assert robust.LEAN_NODES and harmonic_balance.REAL_FORM


def test_a_forked_child_solves_on_its_own_threads(pair, monkeypatch):
    """A child forked after the pool's threads started (the mutation check forks) gets its
    own pool: a two-thread solve there finishes (bounded wait) with the parent's loads."""
    comp = pair.compliance
    g = _gaps(pair, 10.0, 30.0)
    monkeypatch.setenv(kernel_threads.THREADS_VAR, "2")
    ltca.solve_loads(comp, g, LOADS)
    _, p_parent, _ = ltca.solve_loads(comp, g, LOADS)     # the pool exists now
    assert kernel_threads._POOL
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:                                          # the child: solve, report, exit
        try:
            os.close(r)
            _, p_child, _ = ltca.solve_loads(comp, g, LOADS)
            os.write(w, b"same" if np.array_equal(p_child, p_parent) else b"diff")
        finally:
            os._exit(0)
    os.close(w)
    ready, _, _ = select.select([r], [], [], 120)
    out = os.read(r, 16) if ready else b"timeout"
    os.close(r)
    if not ready:
        os.kill(pid, 9)
    os.waitpid(pid, 0)
    assert out == b"same"


def test_a_ros_graphs_processes_default_to_one_kernel_thread(monkeypatch):
    """one_thread_by_default: 1 unless the user set a count; every node's main and the
    twin's rig run call it before they start (the graph's processes share the cores)."""
    import inspect

    from gear_twin.nodes import rig, spin
    monkeypatch.delenv(kernel_threads.THREADS_VAR, raising=False)
    assert kernel_threads.one_thread_by_default() == "1" and kernel_threads.threads() == 1
    monkeypatch.setenv(kernel_threads.THREADS_VAR, "2")
    assert kernel_threads.one_thread_by_default() == "2"
    for fn in (spin.spin_main, rig._run_scenario):
        assert "kernel_threads.one_thread_by_default()" in inspect.getsource(fn)


def test_the_ltca_results_after_a_lean_fit_need_no_second_solve(pair, monkeypatch):
    """After a lean fit the pair's LTCA results of the fit loads come from the loads it
    kept (ltca.results_of): no contact solve, and every field bit for bit that of a fresh
    pair's solve_many (loads, approach, gaps after loading, pressure, shares, KKT)."""
    d = PhysicalModification(7e-6, 25e-6)
    lean = GearPair(pair.cfg, pair.geo, pair.compliance)
    m = lean.from_physical(d)
    lean.tvms(m)
    calls = []
    monkeypatch.setattr(pair_mod, "solve_many", lambda *a, **k: calls.append(1))
    got = lean.ltca(m, lean.cfg.ltca.fit_loads)
    assert not calls
    monkeypatch.undo()
    fresh = GearPair(pair.cfg, pair.geo, pair.compliance)
    ref = fresh.ltca(m, fresh.cfg.ltca.fit_loads)
    for a, b in zip(got, ref):
        for name in ("loads", "approach", "gaps_loaded", "pressure", "load_share",
                     "edge_load", "tip_load", "stiffness"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert a.kkt == b.kkt and a.iterations == b.iterations
        assert a.face_load.khb == b.face_load.khb
