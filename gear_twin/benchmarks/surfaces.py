"""Benchmarks of the modified surfaces and the unloaded TCA (``gear-twin bench``).

``run(repeats)`` measures, on the embedded config at its default discretisation
(``ltca.positions_per_mesh_cycle`` x ``ltca.points_per_contact_line``), medians over
``repeats`` (every repeat a different modification, so nothing is cached) of

* ``model_build_s``: :meth:`gear_twin.core.flank.deviation.DeviationModel.build` for a new (a, b);
* ``grid_gaps_s``: the gaps of every cell of the contact grid from a built model;
* ``build_plus_gaps_s``: the two together (the optimizer's per-candidate cost);
* ``to_physical_s`` / ``from_physical_s``: the conversions (uncached model);
* ``tca_s``: :func:`gear_twin.core.flank.tca.run_tca` (continuous minimum along the lines);
* ``fast_per_point_s`` / ``full_per_point_s``: the deviation at one flank point by the
  fast model and by the full-generation reference (:func:`gear_twin.core.flank.surfaces.deviation_full`),
  and ``ratio_full_over_fast`` measured in the same run.
"""
from __future__ import annotations

import statistics
import time

import numpy as np

from gear_twin.config import load_config
from gear_twin.core import GearGeometry
from gear_twin.core.contact import ContactGrid
from gear_twin.core.flank import (DeviationModel, GapField, Modification, deviation_full,
                                  from_physical, run_tca, to_physical)
from gear_twin.units import from_um


def _median(fn, repeats: int) -> float:
    times = []
    for i in range(repeats):
        t0 = time.perf_counter()
        fn(i)
        times.append(time.perf_counter() - t0)
    return float(statistics.median(times))


def run(repeats: int = 7) -> dict:
    """Medians (s) over ``repeats``; see the module docstring for the figures."""

    cfg = load_config()
    geo = GearGeometry.from_config(cfg)
    mcfg = cfg.modification
    grid = ContactGrid.build(geo, cfg.ltca.positions_per_mesh_cycle,
                             cfg.ltca.points_per_contact_line)

    def mod(i):  # distinct candidates inside the Table 3 box
        return Modification(7e-3 + 4e-3 * ((i * 0.618034) % 1.0),
                            1.5e-3 + 3.5e-3 * ((i * 0.414214) % 1.0))

    out: dict = {"grid_cells": int(grid.padded()["mask"].sum())}
    out["model_build_s"] = _median(lambda i: DeviationModel.build(geo, mod(i)), repeats)
    models = [DeviationModel.build(geo, mod(i)) for i in range(repeats)]
    out["grid_gaps_s"] = _median(lambda i: GapField(models[i]).padded(grid), repeats)
    out["build_plus_gaps_s"] = _median(
        lambda i: GapField(DeviationModel.build(geo, mod(i + 1000))).padded(grid), repeats)
    out["to_physical_s"] = _median(
        lambda i: to_physical(mod(i + 2000), geo, mcfg), repeats)
    from_physical(2e-5, 1e-5, geo, mcfg)  # per-geometry bounds, cached once
    out["from_physical_s"] = _median(
        lambda i: from_physical(2e-5 + from_um(i), 1e-5 + 5e-7 * i, geo, mcfg), repeats)
    out["tca_s"] = _median(lambda i: run_tca(geo, mod(i + 3000), mcfg, grid=grid), repeats)
    s, z = np.meshgrid(np.linspace(*geo.path_of_contact, 10), np.linspace(-0.016, 0.016, 10))
    m = mod(0)
    model = DeviationModel.build(geo, m)
    fast = _median(lambda i: model(s, z), repeats) / s.size
    full = _median(lambda i: deviation_full(geo, m, mcfg, s, z), max(3, repeats // 3)) / s.size
    out["fast_per_point_s"] = fast
    out["full_per_point_s"] = full
    out["ratio_full_over_fast"] = full / fast
    return out
