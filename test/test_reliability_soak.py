"""Reliability (issue 7, part 4): the long simulated-time run, short version.

``scripts/soak.py`` runs a sweep of the seven working loads at 14 rpm on the whole graph
(one process, recorded) for 30 minutes of *simulated* time and samples the RSS; it was run
once for docs/reliability.md::

    scripts/in-loopback-netns .venv/bin/python scripts/soak.py --sim-minutes 30

This default-suite version covers about 45 simulated seconds (5-10 s of wall time) and
checks the same properties: the sweep completes, nothing published is lost by the
recorder, and the memory held after the first step does not grow by more than 40 MB (the
first seconds still fill DDS history buffers and the TVMS caches of new loads; the
30-minute run is the real flatness test, with a 20 MB bound).
``GEAR_TWIN_SOAK_MINUTES=30`` runs the full soak as this test (``-m slow`` selects it).
"""
from __future__ import annotations

import importlib.util
import os

import pytest

from reliability_helpers import REPO_ROOT

pytestmark = pytest.mark.ros

MINUTES = float(os.environ.get("GEAR_TWIN_SOAK_MINUTES", "0.5"))


def _soak():
    spec = importlib.util.spec_from_file_location("gear_twin_soak",
                                                  REPO_ROOT / "scripts" / "soak.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow if MINUTES > 5 else (lambda f: f)
def test_soak_sweep_completes_without_loss_and_flat_memory(tmp_path):
    res = _soak().run(MINUTES * 60.0, out=str(tmp_path / "soak"),
                      max_growth_mb=20.0 if MINUTES >= 10 else 40.0,
                      timeout_s=max(300.0, MINUTES * 60.0))
    print({k: res[k] for k in ("sim_s", "wall_s", "real_time_factor", "rss_mb",
                               "recorded_messages_per_s", "bag_mb")})
    assert res["ok"], res["error"] or res["rows"]
    assert res["sim_s"] >= MINUTES * 60.0 * 0.95
    assert len(res["rows"]) == 7 and not [r for r in res["rows"] if r.get("error")]
    assert res["lost"] == {}, res["lost"]
    assert res["memory_flat"], res["rss_mb"]
