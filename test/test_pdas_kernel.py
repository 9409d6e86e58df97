"""The compiled PDAS kernel (gear_twin.core.contact.pdas_kernel) against the numpy solver.

Both run the same semismooth Newton iteration (ltca module docstring); the kernel factors
the SPD Newton matrix by Cholesky on the active cells of each tooth-pair block, the numpy
path by LU of the padded matrix. Tolerance: loads within 1e-12 F_n and Z within 1e-12
relative — the two differ by round-off only (~1e-16 measured), and any difference in the
iteration (a wrong block, a missed cell, another stop) moves loads by >= 1e-6 F_n.
These comparisons run the kernel with ``ltca.WARM_POSITIONS`` and ``ltca.SQRT_STEP`` off
(every position from the all-active start, every step in p, as the numpy path); the
default, each position started from the one before it and the cells in partial contact
stepping in √p, reaches the same solution by another Newton path and is checked at the
solver's own tolerance (test_warm_positions_reach_the_numpy_solution).
"""
import numpy as np
import pytest

pytest.importorskip("numba")

from gear_twin.config.loader import load_config
from gear_twin.core.contact import ltca, pdas_kernel
from gear_twin.core.contact.misalignment import Misalignment
from gear_twin.core.pair import GearPair

LOADS = [60.0, 250.0, 400.0]


@pytest.fixture(scope="module")
def pair():
    return GearPair(load_config())


def _solve(comp, g, kernel, monkeypatch, warm_positions=False, **kw):
    monkeypatch.setattr(ltca, "USE_KERNEL", kernel)
    monkeypatch.setattr(ltca, "WARM_POSITIONS", warm_positions)
    monkeypatch.setattr(ltca, "SQRT_STEP", warm_positions)
    monkeypatch.setattr(ltca, "ACTIVE_GAPS", warm_positions)
    return ltca.solve_many(comp, g, LOADS, **kw)


def _assert_same(a, b):
    for x, y in zip(a, b):
        assert np.abs(x.loads - y.loads).max() <= 1e-12 * x.normal_force
        np.testing.assert_allclose(y.approach, x.approach, rtol=1e-12, atol=0)
        assert x.iterations == y.iterations
        assert y.kkt["converged_batched"] == x.kkt["converged_batched"]


@pytest.mark.parametrize("mod,f_ma", [((0.0, 0.0), 0.0), ((7.45e-3, 2.54e-3), 0.0),
                                      ((9e-3, 3e-3), 12e-6), ((0.0, 0.0), -30e-6)])
def test_kernel_equals_numpy(pair, monkeypatch, mod, f_ma):
    """Cold start, modified and misaligned (edge-loaded at -30 µm) gap fields."""
    comp = pair.compliance
    g = pair.gaps(mod, misalignment=Misalignment(f_ma=f_ma))
    _assert_same(_solve(comp, g, False, monkeypatch), _solve(comp, g, True, monkeypatch))


def test_kernel_warm_start_equals_numpy(pair, monkeypatch):
    """Warm start from a neighbouring solution (the robust objective's call)."""
    comp = pair.compliance
    base = _solve(comp, pair.gaps((8e-3, 2e-3)), True, monkeypatch)
    start = np.stack([r.loads for r in base])
    g = pair.gaps((8e-3, 2e-3), misalignment=Misalignment(f_ma=5e-6))
    _assert_same(_solve(comp, g, False, monkeypatch, start=start),
                 _solve(comp, g, True, monkeypatch, start=start))


@pytest.mark.parametrize("mod,f_ma", [((0.0, 0.0), 0.0), ((7.45e-3, 2.54e-3), 0.0),
                                      ((4.67e-4, 1.30e-3), 0.0), ((9e-3, 3e-3), 12e-6),
                                      ((0.0, 0.0), -30e-6)])
def test_warm_positions_reach_the_numpy_solution(pair, monkeypatch, mod, f_ma):
    """The kernel's default start (each mesh position from the loads of the one before
    it, moved with the contact lines) against the numpy path's all-active start: the
    same contact problem, a different Newton path, the same stop (active set repeated,
    step <= 1e-6 F_n, loaded gaps within GAP_TOL; quadratic convergence leaves ~1e-12
    F_n). Loads within 1e-9 F_n and Z within 1e-9 relative or GAP_TOL (1e-13 m, the gap
    accuracy the stop demands; measured <= 3e-11 relative for new designs, 9e-16 m at the
    edge-loaded -30 µm case, whose Z is only 0.76 µm); a start that changed the solution (a lost cell, a wrong pair)
    moves loads by >= 1e-6 F_n. Every system converges in the batched iteration."""
    comp = pair.compliance
    g = pair.gaps(mod, misalignment=Misalignment(f_ma=f_ma))
    ref = _solve(comp, g, False, monkeypatch)
    fast = _solve(comp, g, True, monkeypatch, warm_positions=True)
    for x, y in zip(ref, fast):
        assert np.abs(x.loads - y.loads).max() <= 1e-9 * x.normal_force
        np.testing.assert_allclose(y.approach, x.approach, rtol=1e-9, atol=ltca.GAP_TOL)
        assert y.kkt["converged_batched"]
        assert y.kkt["max_penetration_m"] <= 1e-10


def test_warm_positions_start_from_the_previous_position():
    """The start of a position is the previous position's line load along the face,
    interpolated per tooth pair (the nearest previous cell's beyond them), times the new
    cells' lengths and scaled to F_n: on a hand-made two-position case against the
    values worked out by hand."""
    mask = np.array([[True, True, True, False], [True, True, True, True]])
    pair_ids = np.array([[0, 0, 1, 0], [0, 0, 1, 2]])
    face = np.array([[0.0, 2.0, 1.0, 0.0], [1.0, 3.0, 1.0, 0.0]])
    length = np.array([[1.0, 2.0, 1.0, 1.0], [1.0, 1.0, 2.0, 1.0]])
    p = np.array([[2.0, 4.0, 3.0, 0.0], [9.0, 9.0, 9.0, 9.0]])  # q = 2, 2, 3 at k = 0
    active = np.zeros((2, 4), dtype=bool)
    F = np.array([9.0, 10.0])
    pdas_kernel._start_from_previous_py(1, 1, 0, mask, pair_ids, face, length, p, active,
                                        F, np.empty(4))
    # pair 0: z = 1 between q(0) = 2 and q(2) = 2 -> 2 (x length 1); z = 3 beyond the
    # previous cells -> the nearest one's q(2) = 2; pair 1: z = 1 on q = 3 -> 3 x length
    # 2 = 6; pair 2 is new -> 0; total 10 -> x 10/10
    np.testing.assert_allclose(p[1], [2.0, 2.0, 6.0, 0.0], rtol=1e-15)
    assert active[1].tolist() == [True, True, True, False]
    p[0] = [0.0, 4.0, 3.0, 0.0]          # q = 0, 2 on pair 0: z = 1 halfway -> 1
    pdas_kernel._start_from_previous_py(1, 1, 0, mask, pair_ids, face, length, p, active,
                                        F, np.empty(4))
    np.testing.assert_allclose(p[1], np.array([1.0, 2.0, 6.0, 0.0]) * 10 / 9, rtol=1e-15)


def _start_by_scan(b, k, kp, mask, pair, face, length, p, F):
    """The start of a position by a scan of every previous cell (the kernel's former
    loop): the reference of the bucketed, bisected one."""
    m = mask.shape[1]
    pw = np.zeros(m)
    for i in range(m):
        if not mask[k, i]:
            continue
        zi, jlo, jhi, zlo, zhi = face[k, i], -1, -1, -np.inf, np.inf
        for j in range(m):
            if mask[kp, j] and pair[kp, j] == pair[k, i]:
                zj = face[kp, j]
                if zlo < zj <= zi:
                    zlo, jlo = zj, j
                if zi <= zj < zhi:
                    zhi, jhi = zj, j
        if jlo < 0 and jhi < 0:
            continue
        if jlo < 0 or jhi < 0:
            jlo = jhi = max(jlo, jhi)
        q = qlo = max(p[b - 1, jlo], 0.0) / length[kp, jlo]
        if jhi != jlo:
            qhi = max(p[b - 1, jhi], 0.0) / length[kp, jhi]
            q = qlo + (zi - zlo) / (zhi - zlo) * (qhi - qlo)
        pw[i] = q * length[k, i]
    tot = 0.0
    for v in pw:                                    # the kernel's order of summation
        tot += v
    return pw * (F[b] / tot) if tot > 0 else None


@pytest.mark.parametrize("seed", range(6))
def test_start_from_the_previous_position_equals_a_scan_of_every_cell(seed):
    """Random positions: pairs contiguous with increasing face (the contact grid's case:
    bisection), shuffled pairs and faces, repeated faces (the fallback scan), cells
    between, beyond and exactly on the previous ones, missing pairs, unloaded cells;
    the kernel's start equals the scan bit for bit."""
    rng = np.random.default_rng(seed)
    m = 24
    mask = rng.random((2, m)) < 0.85
    pair_ids = np.sort(rng.integers(0, 4, (2, m)), axis=1)
    face = np.sort(rng.uniform(-1, 1, (2, m)), axis=1)
    if seed >= 3:                                   # not ordered: the fallback scan
        order = rng.permutation(m)
        pair_ids[0], face[0] = pair_ids[0, order], face[0, order]
        face[0, :4] = face[0, 4]                    # repeated faces
    face[1, :3] = face[0, :3]                       # on previous cells exactly
    length = rng.uniform(0.5, 2.0, (2, m))
    p = np.where(rng.random((2, m)) < 0.7, rng.uniform(0, 50, (2, m)), 0.0)
    F = np.array([p[0].sum(), 100.0])
    ref = _start_by_scan(1, 1, 0, mask, pair_ids, face, length, p, F)
    got, active = p.copy(), np.zeros((2, m), dtype=bool)
    ok = pdas_kernel._start_from_previous_py(1, 1, 0, mask, pair_ids, face, length, got,
                                             active, F, np.empty(m))
    assert ok == (ref is not None)
    if ok:
        assert np.array_equal(got[1], ref)
        assert np.array_equal(active[1], mask[1] & (ref > 0))


def test_sqrt_step_is_the_newton_step_in_the_root_of_the_load():
    """A cell in partial contact (load po below pr, the load at which all of it touches)
    takes the Newton step po -> pn in y = √p: y' = √po + (pn − po) / (2√po), the next
    linearisation point y'²; worked by hand. Where it does not apply (full contact, or
    the step in √p leaves contact) the point is pn itself; it is capped at pr."""
    f = pdas_kernel._sqrt_point_py
    assert f(4.0, 6.0, 100.0) == pytest.approx((2.0 + 2.0 / 4.0) ** 2, rel=1e-15)   # 6.25
    assert f(4.0, 1.0, 100.0) == pytest.approx((2.0 - 3.0 / 4.0) ** 2, rel=1e-15)   # 1.5625
    assert f(4.0, -3.0, 100.0) == pytest.approx((2.0 - 7.0 / 4.0) ** 2, rel=1e-15)  # 0.0625
    assert f(4.0, -5.0, 100.0) == -5.0          # √p would be < 0: the cell leaves
    assert f(4.0, 9.0, 8.0) == 9.0              # pn in full contact
    assert f(9.0, 5.0, 8.0) == 5.0              # po in full contact
    assert f(4.0, 7.9, 8.0) == 8.0              # (2 + 3.9/4)² = 8.85 capped at pr
    # the step is exact for a cell whose gap is linear in √p: h(p) = a √p − b
    a, b, po = 3.0, 6.0, 1.0                     # root p* = 4
    pn = po - (a * np.sqrt(po) - b) / (a / (2.0 * np.sqrt(po)))
    assert f(po, pn, 100.0) == pytest.approx(4.0, rel=1e-15)


def test_default_coupling_gives_envelopes_to_the_previous_pair(pair):
    """The default compliance couples adjacent tooth pairs (rim coupling κ, Eq. 5 of the
    compliance module): every row of C is zero before its envelope start, the starts are
    non-decreasing, and where a position has three or more pairs the last pair's rows
    start at the previous pair (not at 0: the envelope Cholesky skips the first pair)."""
    comp = pair.compliance
    blk = pdas_kernel.block_starts(comp.pair, comp.mask, comp.C)
    assert np.all(np.diff(blk, axis=1) >= 0)
    cols = np.arange(comp.max_cells)
    assert np.all(comp.C[cols[None, None, :] < blk[:, :, None]] == 0.0)
    three = [k for k in range(comp.n_positions)
             if np.unique(comp.pair[k][comp.mask[k]]).size >= 3]
    assert three
    for k in three:
        pairs = comp.pair[k][comp.mask[k]]
        last = np.flatnonzero(comp.mask[k] & (comp.pair[k] == pairs.max()))
        prev = np.flatnonzero(comp.mask[k] & (comp.pair[k] == pairs.max() - 1))
        assert (blk[k, last] == prev[0]).all()


def test_blocks_cover_the_coupling():
    """Uncoupled pairs (κ = 0): C is zero between cells of different blocks, the pair has
    several blocks, and one dense block (all 0) gives the same loads as the block
    factorisation."""
    import dataclasses
    from gear_twin.core.contact.compliance import ComplianceOptions, build_compliance
    base = GearPair(load_config())
    cfg = base.cfg
    comp = build_compliance(base.geo, cfg.ltca.positions_per_mesh_cycle,
                            cfg.ltca.points_per_contact_line,
                            dataclasses.replace(ComplianceOptions(), rim_coupling=0.0))
    pair = GearPair(cfg, base.geo, comp)
    blk = pdas_kernel.block_starts(comp.pair, comp.mask)
    same = blk[:, :, None] == blk[:, None, :]
    assert np.all(comp.C[~same] == 0.0)
    assert (blk.max(axis=1) > 0).all()           # several blocks at every position
    g = pair.gaps((7e-3, 3e-3))
    n, m = comp.mask.shape
    args = dict(C=comp.C, mask=comp.mask, pos=np.arange(n), F=np.full(n, 5e3),
                g=np.where(comp.mask, g, 0.0), length=comp.length, reff=comp.radius_eff,
                d1=comp.depth[0], d2=comp.depth[1], E=comp.youngs_modulus,
                nu=comp.poisson_ratio, c_scale=1e9, floor_frac=ltca.NEWTON_FLOOR,
                tol=1e-6, max_iter=40)
    out = []
    for b in (blk, np.zeros_like(blk)):
        p = np.where(comp.mask, 5e3 / comp.mask.sum(axis=1)[:, None], 0.0)
        Z, h, conv, its = pdas_kernel.pdas_batch(block=b, p=p, active=comp.mask.copy(),
                                                 **args)
        assert conv.all()
        out.append((p, Z))
    assert np.abs(out[0][0] - out[1][0]).max() <= 1e-12 * 5e3
    np.testing.assert_allclose(out[0][1], out[1][1], rtol=1e-12)


def test_non_contiguous_pairs_fall_back_to_dense():
    pair_ids = np.array([[1, 1, 2, 1, -9]])
    mask = np.array([[True, True, True, True, False]])
    assert (pdas_kernel.block_starts(pair_ids, mask) == 0).all()
    pair_ids = np.array([[1, 1, 2, 2, -9]])
    assert pdas_kernel.block_starts(pair_ids, mask).tolist() == [[0, 0, 2, 2, 2]]


def test_environment_variable_switches_the_kernel_off():
    """GEAR_TWIN_NO_NUMBA_KERNEL=1 (inherited by the GA's spawned workers) selects numpy."""
    import os
    import subprocess
    import sys
    code = "import gear_twin.core.contact.ltca as l; print(l.USE_KERNEL)"
    out = {}
    for val in ("1", None):
        env = {k: v for k, v in os.environ.items() if k != "GEAR_TWIN_NO_NUMBA_KERNEL"}
        if val:
            env["GEAR_TWIN_NO_NUMBA_KERNEL"] = val
        out[val] = subprocess.run([sys.executable, "-c", code], env=env, text=True,
                                  capture_output=True, check=True).stdout.strip()
    assert out == {"1": "False", None: "True"}


def _uncoupled(pair):
    import dataclasses
    from gear_twin.core.contact.compliance import ComplianceOptions, build_compliance
    cfg = pair.cfg
    return build_compliance(pair.geo, cfg.ltca.positions_per_mesh_cycle,
                            cfg.ltca.points_per_contact_line,
                            dataclasses.replace(ComplianceOptions(), rim_coupling=0.0))


def _coupled(comp, asym=0.0, which=(0, 1)):
    """``comp`` with a rank-1 PSD coupling of two tooth pairs of each position (index
    ``which`` among its pairs: adjacent as the rims couple them, or further apart);
    ``asym`` adds an antisymmetric part of that relative size."""
    import dataclasses
    C = comp.C.copy()
    scale = float(np.median(np.einsum("kii->ki", C)[comp.mask]))
    for k in range(C.shape[0]):
        ids = np.unique(comp.pair[k][comp.mask[k]])
        ids = ids[[w for w in which if w < ids.size]]
        v = np.where(comp.mask[k] & np.isin(comp.pair[k], ids), np.sqrt(0.05 * scale), 0.0)
        C[k] += np.outer(v, v)
        if asym:
            C[k] += asym * scale * (np.outer(v, v[::-1]) - np.outer(v[::-1], v)) / scale
    return dataclasses.replace(comp, C=C)


@pytest.mark.parametrize("which", [(0, 1), (0, 2)])
def test_kernel_with_coupled_pairs_equals_numpy(pair, monkeypatch, which):
    """Envelopes widen where C couples tooth pairs (adjacent, or two apart: then the
    middle pair's rows reach back too, the suffix minimum), C is zero before every row's
    envelope, and the kernel's envelope Cholesky still equals numpy."""
    comp = _coupled(_uncoupled(pair), which=which)
    blk = pdas_kernel.block_starts(comp.pair, comp.mask, comp.C)
    cols = np.arange(comp.max_cells)
    assert np.all(comp.C[cols[None, None, :] < blk[:, :, None]] == 0.0)
    assert np.all(np.diff(blk, axis=1) >= 0)
    assert (blk != pdas_kernel.block_starts(comp.pair, comp.mask)).any()
    assert ltca._blocks(comp) is not None
    g = pair.gaps((7.45e-3, 2.54e-3))
    _assert_same(_solve(comp, g, False, monkeypatch), _solve(comp, g, True, monkeypatch))


def test_non_symmetric_compliance_takes_the_numpy_path(pair):
    comp = _coupled(pair.compliance, asym=1e-9)
    assert not np.array_equal(comp.C, np.swapaxes(comp.C, 1, 2))
    assert ltca._blocks(comp) is None
