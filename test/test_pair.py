"""GearPair (gear_twin.core.pair): the one object that owns config, geometry, compliance
and the per-modification gap / LTCA / TVMS caches.

* its TVMS is the three-load fit of Eq. 23 on LTCA solved directly from the builder, the
  TCA gaps and ``ltca.solve_many`` — bit for bit (``array_equal``: the pair must run the
  very same computation, any change of batching, loads or gaps shows);
* repeated requests return the same object (cache hits), different keys do not, and the
  per-modification caches are bounded (``CACHE_SIZE``, least recently used go first);
* a pickled pair ships its built compliance (the copy needs no build) and none of the
  per-modification caches (the pickle has the same size before and after filling them);
* ``modification()`` accepts a Modification, a PhysicalModification, a config Scheme and
  an (a, b) pair; physical amounts round-trip to 1e-12 m (``from_physical`` solves to
  1e-14 m; the margin covers the cached vs uncached deviation model, ~1e-15 m).
"""
import pickle

import numpy as np
import pytest

from gear_twin.core.contact.compliance import build_compliance
from gear_twin.core.contact.ltca import solve_many
from gear_twin.core.contact.tvms import fit
from gear_twin.core.flank.modification import Modification, PhysicalModification
from gear_twin.core.flank.tca import gap_field
from gear_twin.core.pair import CACHE_SIZE, GearPair
from gear_twin.errors import GearTwinError
from gear_twin.units import from_um


def _scheme(cfg, name="scheme1"):
    s = cfg.scheme(name)
    return Modification(s.a, s.b)


@pytest.mark.parametrize("definition", ["secant", "tangent"])
def test_tvms_is_the_direct_three_load_fit(cfg, geo, definition):
    """pair.tvms(mod, definition) == fit(solve_many(compliance, TCA gaps, fit loads)),
    identical numbers (no tolerance), for scheme 1; a different modification differs."""
    mod = _scheme(cfg)
    pair = GearPair(cfg, geo)
    model = pair.tvms(mod, definition)

    comp = build_compliance(geo, cfg.ltca.positions_per_mesh_cycle,
                            cfg.ltca.points_per_contact_line)
    gaps = gap_field(geo, mod, cfg.modification).padded(comp.grid)
    direct = fit(solve_many(comp, gaps, cfg.ltca.fit_loads), definition)

    assert np.array_equal(model.coefficients, direct.coefficients)
    assert np.array_equal(model.phases, direct.phases)
    assert model.definition == direct.definition == definition
    assert model.fit_loads_Nm == direct.fit_loads_Nm
    for T in (100.0, 382.0):
        assert np.array_equal(model.stiffness(T), direct.stiffness(T))
    other = pair.tvms(_scheme(cfg, "scheme4"), definition)
    assert not np.allclose(other.coefficients, direct.coefficients)


def test_caches_hit(cfg, geo):
    """Same key -> the same object; the four accepted forms of one modification share one
    entry; a different definition or torque is a different entry."""
    pair = GearPair(cfg, geo)
    mod = _scheme(cfg)
    s = cfg.scheme("scheme1")
    assert pair.compliance is pair.compliance
    assert pair.gaps(mod) is pair.gaps(mod) is pair.gaps((s.a, s.b)) is pair.gaps(s)
    r1 = pair.ltca(mod, [100.0, 250.0])
    r2 = pair.ltca(s, [250.0, 100.0])
    assert r1[0] is r2[1] and r1[1] is r2[0]
    k = pair.tvms(mod)
    assert pair.tvms(mod) is k
    assert pair.tvms((s.a, s.b), cfg.ltca.stiffness_definition) is k
    assert pair.tvms_fits == 1                      # hits are not counted as fits
    other = "tangent" if cfg.ltca.stiffness_definition == "secant" else "secant"
    assert pair.tvms(mod, other) is not k
    assert pair.tvms_fits == 2
    # a pair that holds the LTCA results of the fit loads fits on them (the same model;
    # without them the fit runs lean, pair.LEAN_FIT: test_ltca_threads.py)
    held = GearPair(cfg, geo, pair.compliance)
    fit_results = held.ltca(mod, cfg.ltca.fit_loads)
    k_held = held.tvms(mod)
    assert all(a is b for a, b in zip(k_held.fit_results, fit_results))
    assert np.array_equal(k_held.coefficients, k.coefficients)


def test_caches_are_bounded(cfg, geo):
    """After CACHE_SIZE newer modifications the oldest gap field is rebuilt (a new array
    with the same values); a recently used one survives."""
    pair = GearPair(cfg, geo)
    first, keep = Modification(0.0, 0.0), Modification(0.008, 0.002)
    g_first, g_keep = pair.gaps(first), pair.gaps(keep)
    for i in range(CACHE_SIZE - 1):
        pair.gaps(Modification(0.007 + 1e-5 * i, 0.0))
        assert pair.gaps(keep) is g_keep          # touched: most recently used
    again = pair.gaps(first)
    assert again is not g_first and np.array_equal(again, g_first)
    assert pair.gaps(keep) is g_keep


def test_pickle_ships_the_compliance_not_the_caches(cfg, geo):
    """The unpickled pair has the compliance (values equal, no rebuild) and empty
    per-modification caches; filling the caches does not change the pickle."""
    pair = GearPair(cfg, geo)
    empty = pickle.dumps(pair)
    mod = _scheme(cfg)
    model = pair.tvms(mod)
    pair.ltca(mod, [150.0])
    assert len(pair._gaps) and len(pair._ltca) and len(pair._tvms)
    full = pickle.dumps(pair)
    assert len(full) == len(empty)
    copy = pickle.loads(full)
    assert copy._compliance is not None
    assert np.array_equal(copy.compliance.C, pair.compliance.C)
    assert not (copy._gaps or copy._ltca or copy._tvms)
    assert copy.cfg == pair.cfg
    assert np.array_equal(copy.tvms(mod).coefficients, model.coefficients)


def test_modification_accepts_every_form(cfg, geo):
    """Modification (returned as is), Scheme and (a, b) -> the same (a, b); a physical
    modification -> the (a, b) whose amounts are the given ones to 1e-12 m, and the
    amounts of a Modification round-trip through to_physical / modification()."""
    pair = GearPair(cfg, geo)
    s = cfg.scheme("scheme4")
    mod = Modification(s.a, s.b)
    assert pair.modification(mod) is mod
    assert pair.modification(s) == mod
    assert pair.modification((s.a, s.b)) == mod
    assert pair.modification([str(s.a), s.b]) == mod
    for bad in ("scheme4", (1.0, 2.0, 3.0), ("x", 0.0), None):
        with pytest.raises(GearTwinError, match="^modification = .*: must be a"):
            pair.modification(bad)

    wanted = PhysicalModification(tip_relief=from_um(40.0), crown=from_um(12.0))
    got = pair.modification(wanted)
    assert isinstance(got, Modification)
    back = pair.to_physical(got)
    assert back.tip_relief == pytest.approx(wanted.tip_relief, abs=1e-12)
    assert back.crown == pytest.approx(wanted.crown, abs=1e-12)

    phys = pair.to_physical(mod)
    again = pair.to_physical(pair.modification(phys))
    assert again.tip_relief == pytest.approx(phys.tip_relief, abs=1e-12)
    assert again.crown == pytest.approx(phys.crown, abs=1e-12)
    assert again.root_relief == pytest.approx(phys.root_relief, abs=1e-12)


def test_with_discretisation(cfg, geo):
    """with_discretisation(n, p) builds the compliance at n positions x p cells per line
    (None keeps the config's) and starts with empty caches."""
    pair = GearPair(cfg, geo)
    pair.gaps(Modification(0.0, 0.0))
    coarse = pair.with_discretisation(24, 12)
    assert coarse.compliance.n_positions == 24
    assert coarse.compliance.grid.points_per_line == 12
    assert not coarse._gaps
    assert coarse.gaps(Modification(0.0, 0.0)).shape == coarse.compliance.mask.shape
    same = pair.with_discretisation()
    assert same.compliance is pair.compliance      # the builder's memo: one build
