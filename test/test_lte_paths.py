"""One LTE implementation: the ``lte_estimator`` node's core object and ``gear-twin analyze``
give IDENTICAL numbers on the same grating samples (issue 10, property 3).

The node feeds every received sample to :meth:`LteEstimator.push_sample` and publishes
:meth:`LteEstimator.summary`; ``gear-twin analyze`` reads the bag
(:func:`gear_twin.io.bag.contract.read_bag_data`) and calls
:func:`gear_twin.core.lte.window.analyze_lte`. Both go through Eq. 36
(:mod:`gear_twin.core.lte.angles`), :func:`gear_twin.core.lte.cycles.per_cycle_ptp` and
:func:`gear_twin.core.lte.orders.order_spectrum`, so the comparisons are ``==`` (no
tolerance): any second copy of the maths with a different rounding or completeness rule
fails them. No rclpy: the node's calls are made on the core object directly.
"""
from __future__ import annotations

import math

import numpy as np

from gear_twin.analysis.analyze import analyze_bag
from gear_twin.config.loader import load_config
from gear_twin.core.lte.cycles import complete_cycles, per_cycle_ptp
from gear_twin.core.lte.estimator import LteEstimator
from gear_twin.core.lte.window import analyze_lte
from gear_twin.io import topics as T
from gear_twin.io.bag.messages import joint_state
from gear_twin.io.bag.writer import BagWriter

Z1, Z2 = 22, 59
REVS = 3           # pinion revolutions in the record
PER_MESH = 40      # samples per mesh cycle


def _record(seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grating samples (int ns stamps, pinion, gear rad) of REVS pinion revolutions sampled
    half-open — the last sample one spacing before the end, as a twin window of whole
    cycles is — with a jittered angle and an LTE of mesh order, harmonics and a gear
    once-per-revolution (µrad), from a non-zero start angle."""
    rng = np.random.default_rng(seed)
    n = REVS * Z1 * PER_MESH
    h = 2 * math.pi * REVS / n
    theta = np.arange(n) * h + rng.uniform(-0.2, 0.2, n) * h
    theta[0] = 0.0
    delta = (-30e-6 + 15e-6 * np.cos(Z1 * theta - 0.3) + 3e-6 * np.cos(2 * Z1 * theta + 1.0)
             + 4e-6 * np.cos(theta * Z1 / Z2 - 1.2))
    t_ns = 2_000_000 + np.arange(n, dtype=np.int64) * 250_000
    pinion = 0.7 + theta
    gear = 1.9 + theta * Z1 / Z2 + delta
    return t_ns, pinion, gear


def _node_summary(t_ns, pinion, gear):
    """What the node computes: one push_sample per received message, then summary()."""
    est = LteEstimator.from_config(load_config())
    for ns, a, b in zip(t_ns, pinion, gear):
        est.push_sample(int(ns) * 1e-9, float(a), float(b))
    return est.summary()


def test_estimator_node_and_analyze_lte_give_identical_numbers() -> None:
    """Same samples -> the headline per-mesh-cycle ptp, its µm value, the cycle count,
    max / min, the gear-revolution ptp, the total ptp, the mean and the FFT mesh-order
    amplitudes are equal (==) between the node's estimator and analyze_lte."""
    t_ns, pinion, gear = _record()
    s = _node_summary(t_ns, pinion, gear)
    rb2 = LteEstimator.from_config(load_config()).gear_base_radius
    r = analyze_lte(t_ns * 1e-9, pinion, gear, (Z1, Z2), rb2)
    assert r["ptp_arcsec"] == s.ptp_per_mesh_arcsec
    assert r["ptp_um"] == s.ptp_per_mesh_um
    assert r["ptp_mesh_cycle_arcsec"]["n"] == s.mesh_cycles == REVS * Z1
    assert r["ptp_mesh_cycle_arcsec"]["max"] == s.ptp_per_mesh_max_arcsec
    assert r["ptp_mesh_cycle_arcsec"]["min"] == s.ptp_per_mesh_min_arcsec
    assert r["ptp_total_arcsec"] == s.ptp_arcsec
    assert r["mean_arcsec"] == s.mean_arcsec
    assert r["gear_revolutions"] == s.gear_revolutions
    assert r["mesh_order_amplitudes_fft_arcsec"] == list(s.mesh_order_amplitudes_arcsec)
    # the headline is the mesh-order content: 2 x 15 µrad within the harmonic's share
    assert 25e-6 < s.ptp_per_mesh_arcsec * math.pi / 648000 < 40e-6


def test_estimator_node_and_gear_twin_analyze_of_the_bag_agree(tmp_path) -> None:
    """The same samples written to a bag and analysed as ``gear-twin analyze`` does
    (analyze_bag: read, one segment without a drive topic, no settling) give the node's
    headline numbers exactly (the CDR doubles are the recorded angles, unchanged)."""
    t_ns, pinion, gear = _record(seed=5)
    bag = tmp_path / "g"
    with BagWriter(bag) as w:
        w.add_topic(T.GRATINGS, T.TOPIC_TYPES[T.GRATINGS])
        for ns, a, b in zip(t_ns, pinion, gear):
            w.write_message(T.GRATINGS, int(ns), joint_state(int(ns), T.GRATING_NAMES,
                                                             position=(a, b)))
    res = analyze_bag(bag, settle=0.0)
    (seg,) = res["segments"]
    s = _node_summary(t_ns, pinion, gear)
    assert seg["lte"]["samples"] == s.samples == t_ns.size
    assert seg["lte"]["ptp_arcsec"] == s.ptp_per_mesh_arcsec
    assert seg["lte"]["ptp_um"] == s.ptp_per_mesh_um
    assert seg["lte"]["ptp_mesh_cycle_arcsec"]["n"] == s.mesh_cycles
    assert seg["lte"]["ptp_total_arcsec"] == s.ptp_arcsec


def test_completeness_rule_counts_every_cycle_of_a_half_open_record() -> None:
    """The one rule (core/lte/cycles): a record of n uniformly sampled cycles whose last
    sample lies one spacing before the end has n complete cycles (the removed
    'theta_last >= end' rule counted n - 1); a record that stops 2 spacings short of the
    end of its last cycle has that cycle incomplete. Exact integer counts."""
    h = 2 * math.pi / Z1 / PER_MESH
    theta = np.arange(5 * PER_MESH) * h                 # 5 mesh cycles, half-open
    assert complete_cycles(theta, 2 * math.pi / Z1) == 5
    assert per_cycle_ptp(theta, np.sin(Z1 * theta), 2 * math.pi / Z1).size == 5
    assert complete_cycles(theta[:-2], 2 * math.pi / Z1) == 4
    # the pinion-revolution statistics follow the same rule
    t_ns, pinion, gear = _record()
    r = analyze_lte(t_ns * 1e-9, pinion, gear, (Z1, Z2))
    assert r["ptp_pinion_rev_arcsec"]["n"] == REVS
