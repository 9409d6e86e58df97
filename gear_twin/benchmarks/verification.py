"""Benchmark of the verification of the GA's answer: ``run(repeats) -> dict``.

Measured by ``gear-twin bench --only verification --json`` (or ``python -m
gear_twin.benchmarks.verification``). Figures (medians over the repeats, each on its own
set of distinct candidates so that no cache is reused between repeats):

* ``top20_verification_s`` — :func:`gear_twin.core.optimize.verification.verify` of 20
  distinct candidates already evaluated on the GA's grid (what ``optimize`` does after
  the GA): each on the fine grid (and the FE when cached), the re-ranking and the
  tie-break's robust evaluations;
* ``candidate_ga_grid_ms`` / ``candidate_fine_grid_ms`` — one plain candidate (Eq. 34,
  7 loads) on each grid; ``fine_vs_ga_grid`` their ratio, measured in the same run;
* ``fe_in_verification`` — whether the FE cache existed (the FE adds ~1.04× a slice
  candidate per candidate when it does);
* ``ga_grid`` / ``fine_grid`` — positions per mesh cycle x points per contact line.
"""
from __future__ import annotations

import statistics
import time

import numpy as np

from gear_twin.config import load_config
from gear_twin.core.flank import PhysicalModification
from gear_twin.core.optimize import EvaluationContext, Verifier, evaluate, verify
from gear_twin.units import MS, from_um

#: candidates verified per repeat (the issue's "top 20")
N_CANDIDATES = 20


def _candidates(n: int, seed: int) -> list[PhysicalModification]:
    """``n`` distinct designs near the optima of the default box (tip, crown µm)."""
    rng = np.random.default_rng(seed)
    tip = rng.uniform(5.0, 40.0, n)
    crown = rng.uniform(5.0, 60.0, n)
    return [PhysicalModification(from_um(t), from_um(c)) for t, c in zip(tip, crown)]


def run(repeats: int = 3) -> dict:
    """The figures of the module docstring (at most 5 repeats: each is ~20 candidates)."""
    reps = max(1, min(int(repeats), 5))
    cfg = load_config()
    ctx = EvaluationContext.from_config(cfg)
    ver = Verifier.of(ctx)
    ga_ms, fine_ms, total = [], [], []
    for r in range(reps):
        cands = _candidates(N_CANDIDATES, 100 + r)
        evs = []
        for i, c in enumerate(cands):
            t0 = time.perf_counter()
            evs.append(evaluate(c, ctx))
            if i < 3:
                ga_ms.append((time.perf_counter() - t0) / MS)
        for c in _candidates(3, 900 + r):
            t0 = time.perf_counter()
            evaluate(c, ver.fine)
            fine_ms.append((time.perf_counter() - t0) / MS)
        evs.sort(key=lambda e: e.objective)
        t0 = time.perf_counter()
        verify(evs, ver)
        total.append(time.perf_counter() - t0)
    (p0, n0), (p1, n1) = ver.grids
    ga, fine = statistics.median(ga_ms), statistics.median(fine_ms)
    return {"top20_verification_s": statistics.median(total),
            "candidate_ga_grid_ms": ga, "candidate_fine_grid_ms": fine,
            "fine_vs_ga_grid": fine / ga, "fe_in_verification": ver.fe is not None,
            "ga_grid": f"{p0} x {n0}", "fine_grid": f"{p1} x {n1}", "repeats": reps}


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys
    json.dump(run(int(sys.argv[1]) if len(sys.argv) > 1 else 3), sys.stdout, indent=2)
