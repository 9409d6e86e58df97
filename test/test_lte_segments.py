"""The LTE per gap-free segment: a stream with missing lines never gives a wrong LTE.

The samples are a closed form: pinion at constant speed, gear angle = φ1 / i12 + δ(φ1)
with δ = 3″ sin(z1 φ1) (mesh order, ptp 6″) + 2″ sin(φ1 / i12) (a gear eccentricity).
Drops (single lines, bursts up to seconds) are cut out, and after every gap the gear
angle is offset by a whole number of revolutions — what a counter unwrapped across a
long loss does. The tolerance is the grating accuracy (±1″ system accuracy of the RPN
886, :mod:`gear_twin.core.rig.grating`): the estimator may not move the LTE by more than
that from the gap-free value of the same stream, or it must reject the segment.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from gear_twin.core.lte.estimator import LteEstimator

Z1, Z2 = 22, 59
I12 = Z2 / Z1
ARC = math.pi / 648000
FS = 50_000.0                  # samples per second: >= 17 per mesh cycle at 8000 rpm
DURATION_S = 2.5
ACCURACY_ARCSEC = 1.0          # RPN 886 system accuracy (peak), the tolerance


def stream(rpm: float, duration_s: float = DURATION_S, fs: float = FS):
    t = np.arange(int(duration_s * fs)) / fs
    p1 = 2 * math.pi * rpm / 60.0 * t
    delta = 3.0 * ARC * np.sin(Z1 * p1) + 2.0 * ARC * np.sin(p1 / I12)
    return t, p1, p1 / I12 + delta


def estimate(t, p1, p2, seq=None, block=1000):
    est = LteEstimator((Z1, Z2))
    for a in range(0, t.size, block):
        sl = slice(a, a + block)
        est.push_block(t[sl], p1[sl], p2[sl], None if seq is None else seq[sl])
    return est, est.summary()


def drop(n: int, bursts, rng) -> tuple[np.ndarray, np.ndarray]:
    """Indices kept after the bursts [(start, length)], and per kept sample the number of
    whole revolutions a wrong unwrap added (a new random count after every gap)."""
    keep = np.ones(n, dtype=bool)
    for start, length in bursts:
        keep[start:start + length] = False
    idx = np.flatnonzero(keep)
    after_gap = np.concatenate(([False], np.diff(idx) > 1))
    jumps = np.where(after_gap, rng.integers(-3, 4, idx.size), 0)
    return idx, np.cumsum(jumps)


bursts_st = st.lists(st.tuples(st.floats(0.0, 1.0),
                               st.one_of(st.just(1), st.integers(1, 50),
                                         st.integers(1, int(2.0 * FS)))),
                     min_size=1, max_size=12)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rpm=st.floats(500.0, 8000.0), bursts=bursts_st, seed=st.integers(0, 2**31),
       use_seq=st.booleans())
@example(rpm=500.0, bursts=[(0.0, 78124), (0.625, 46876)], seed=0, use_seq=False)  # all lost
def test_random_drops_never_move_the_lte_beyond_the_grating_accuracy(rpm, bursts, seed,
                                                                     use_seq) -> None:
    """Random drop patterns at 500-8000 rpm, with a wrong unwrap after every gap, with and
    without DAQ sequence numbers (with them, the stamps are re-made gap-free, so only the
    numbers show the gap): the per-mesh-cycle ptp, the mesh-order amplitude and the
    whole-window ptp stay within the grating accuracy of the gap-free values, or no
    segment is used; every kept sample is accounted for (used + unused); a stream whose
    every line was lost has no segment."""
    t, p1, p2 = stream(rpm)
    _, ref = estimate(t, p1, p2)
    rng = np.random.default_rng(seed)
    n = t.size
    idx, revs = drop(n, [(int(s * (n - 1)), length) for s, length in bursts], rng)
    g = p2[idx] + 2 * math.pi * revs
    if use_seq:      # stamps re-made without gaps: only the sequence numbers tell
        est, got = estimate(t[:idx.size], p1[idx], g, seq=idx)
    else:
        est, got = estimate(t[idx], p1[idx], g)
    assert got.samples == idx.size == got.samples_used + got.samples_unused
    # a segment per gap-free run of kept samples (none when every line was lost)
    assert got.segments == (1 + int(np.sum(np.diff(idx) > 1)) if idx.size else 0)
    if got.segments_used == 0:
        assert math.isnan(got.ptp_per_mesh_arcsec) and got.samples_used == 0
        return
    assert abs(got.ptp_per_mesh_arcsec - ref.ptp_per_mesh_arcsec) <= ACCURACY_ARCSEC
    assert abs(got.mesh_order_amplitudes_arcsec[0] -
               ref.mesh_order_amplitudes_arcsec[0]) <= ACCURACY_ARCSEC
    assert got.ptp_arcsec <= ref.ptp_arcsec + ACCURACY_ARCSEC
    assert ref.ptp_per_mesh_arcsec == pytest.approx(6.0, abs=0.1)


def test_a_long_loss_with_a_skipped_revolution_gives_the_true_lte() -> None:
    """The reported failure: 3.1 s lost at 5000 rpm and the unwrap skipping a
    revolution (13 066.8" reported for 6" injected). Two segments, both used; ptp per
    mesh 6" (±0.1": the sine at 27 samples per mesh cycle) and whole-window ptp below
    6" + 4" (the eccentricity adds at most 4" ptp)."""
    t, p1, p2 = stream(5000.0, duration_s=6.0)
    keep = (t < 1.0) | (t >= 4.1)
    g = p2[keep] + np.where(t[keep] >= 4.1, 2 * math.pi, 0.0)
    est, s = estimate(t[keep], p1[keep], g)
    assert (s.segments, s.segments_used) == (2, 2)
    assert s.gaps == pytest.approx(3.1 * FS, abs=2)
    assert s.ptp_per_mesh_arcsec == pytest.approx(6.0, abs=0.1)
    assert s.ptp_arcsec < 10.0
    assert s.longest_segment_samples == int(round(1.9 * FS))


def test_block_and_per_sample_paths_agree_sample_for_sample() -> None:
    """The same stream with gaps and sequence numbers through push_block (blocks of 333)
    and push_sample: identical δ (bit for bit: one formula), segments, gap counts and
    summary figures."""
    t, p1, p2 = stream(3000.0, duration_s=0.5)
    keep = np.ones(t.size, dtype=bool)
    keep[[100, 5000, 5001, 9000]] = False
    keep[12000:14000] = False
    idx = np.flatnonzero(keep)
    a, sa = estimate(t[idx], p1[idx], p2[idx], seq=idx, block=333)
    b = LteEstimator((Z1, Z2))
    for k in idx:
        b.push_sample(float(t[k]), float(p1[k]), float(p2[k]), int(k))
    sb = b.summary()
    np.testing.assert_array_equal(a.delta, b.delta)
    np.testing.assert_array_equal(a.segments, b.segments)
    assert (a.gaps, a.seq_gaps, a.accepted) == (b.gaps, b.seq_gaps, b.accepted)
    assert a.seq_gaps == t.size - idx.size
    assert sa == sb
    assert sa.segments == 5


def test_a_block_with_bad_samples_follows_the_per_sample_rules() -> None:
    """A block with a NaN, a repeated stamp and one before the last accepted sample is
    judged sample by sample: each counted once by kind, the good ones kept in order."""
    est = LteEstimator((Z1, Z2))
    est.push_block([1.0, 2.0], [0.0, 0.1], [0.0, 0.1 / I12])
    t, d = est.push_block([1.5, 3.0, 3.0, 4.0, 5.0], [0.2, 0.3, 0.3, math.nan, 0.5],
                          [0.2 / I12, 0.3 / I12, 0.3 / I12, 0.4, 0.5 / I12])
    assert t.tolist() == [3.0, 5.0]
    r = est.rejected
    assert (r['out_of_order'], r['duplicate'], r['nonfinite']) == (1, 1, 1)
    assert est.accepted == 4


def test_a_sequence_that_stays_constant_is_no_sequence() -> None:
    """A driver that fills effort with zeros: the 'sequence numbers' never advance; they
    are ignored (one segment, no seq gaps) on both paths, while a restart (a number that
    goes back) ends the segment."""
    t, p1, p2 = stream(1500.0, duration_s=0.1)
    for push in ('push', 'push_block'):
        est = LteEstimator((Z1, Z2))
        getattr(est, push)(t, p1, p2, np.zeros(t.size, dtype=np.int64))
        assert (est.segment, est.seq_gaps) == (0, 0)
        est2 = LteEstimator((Z1, Z2))
        seq = np.arange(t.size)
        seq[2000:] -= 1500                        # the DAQ restarted its numbering
        getattr(est2, push)(t, p1, p2, seq)
        assert (est2.segment, est2.seq_gaps) == (1, 0)
