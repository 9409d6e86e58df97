"""The DAQ line stream of ``grating_bridge`` without ROS: parser, segments, fake DAQ.

* Parser: the CSV import's conventions (aliases, header order, ``# units:`` lines, counts),
  exact unwrapping of wrapping counters against the true angle, every bad-line kind counted
  and never turned into a sample, bounded conversions (1.7e308, ``pinion=rev`` then 1e308),
  and no exception for any text (hypothesis).
* The numpy path (whole buffers) and the line-by-line path give the same samples and the
  same counts for any split of the same stream (hypothesis): the second method is the
  independent reference of the first.
* Gaps: random drop patterns (single lines, bursts, up to seconds) at 500–8000 rpm, with and
  without the sequence column: every sample kept equals the gap-free truth to the grating
  resolution up to whole turns that are constant over its segment and zero in the first
  segment, every drop starts a new segment, and exactly the samples that have a kept
  neighbour are published (the rule of io.daq_segments).
* One absurd stamp costs one line; a DAQ clock restart starts a segment and costs none.
* Blocks (the node's rule) cover every sample once, in order, never across a segment.
* The fake DAQ's lines, parsed and fed to the core estimator (what the node does), give
  the injected LTE: within 0.05″ (the issue's tolerance; the 32-bit count quantization of
  the RPN 886, 2π/368 640 000 rad = 0.0035″, bounds the error at 0.007″).
"""
from __future__ import annotations

import argparse
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from gear_twin.core.lte.estimator import LteEstimator
from gear_twin.errors import ConfigError
from gear_twin.examples.fake_daq import sample_lines
from gear_twin.io.daq_segments import block_ranges
from gear_twin.io.daq_stream import DaqLineParser
from gear_twin.units import ARCSEC, DEG, REV, rpm_to_rad_s

COUNTS = 90000 * 4096


# --------------------------------------------------------------------------- parser
def test_units_header_and_aliases_follow_the_csv_conventions():
    p = DaqLineParser()
    assert p.feed('# units: t=ms phi1=deg gear=arcsec torque=N*m').n == 0
    assert p.feed('timestamp\tgear_angle\tpinion_angle').n == 0
    s = p.feed_lines(['1500\t3600\t90', '1501\t3600\t90'])
    assert s.stamp_ns.tolist() == [1_500_000_000, 1_501_000_000]
    assert s.angles[0, 0] == pytest.approx(90 * DEG, rel=1e-15)
    assert s.angles[0, 1] == pytest.approx(3600 * ARCSEC, rel=1e-15)
    assert p.stats.headers == 2 and p.stats.accepted == 2 and not p.stats.rejected


def test_sequence_column_by_header_or_parameter():
    p = DaqLineParser(columns=('seq', 'time', 'pinion', 'gear'))
    s = p.feed_lines(['7,0.1,1,2', '8,0.2,1,2'])
    assert s.seq.tolist() == [7, 8]
    p = DaqLineParser()
    p.feed('time,pinion,gear,sequence')
    s = p.feed_lines(['0.1,1,2,41', '0.2,1,2,42', '0.3,1,2,45', '0.4,1,2,46'])
    assert s.seq.tolist() == [41, 42, 45, 46] and s.segment.tolist() == [1, 1, 2, 2]
    d = p.stats.to_dict()
    assert (d['gaps_sequence_gap'], d['lost_samples'], d['segments']) == (1, 2, 2)
    with pytest.raises(ConfigError, match='columns'):
        DaqLineParser(columns=('seq', 'time', 'pinion'))


def test_wrapping_counters_are_unwrapped_exactly():
    """A counter wrapping at 4000 counts over 25 revolutions: the unwrapped angle equals the
    true angle (rounding to counts only: within half a count)."""
    p = DaqLineParser(angle_unit='counts', counts_per_rev=4000)
    true = np.linspace(0.0, 25 * REV, 5001)
    c = np.round(true / REV * 4000).astype(int)
    got = p.feed_lines([f'{k * 1e-3:.6f},{a % 4000},{(-a) % 4000}' for k, a in enumerate(c)])
    half_count = REV / 4000 / 2
    assert got.n == 5001
    assert np.max(np.abs(got.angles[:, 0] - true)) <= half_count + 1e-12
    assert np.max(np.abs(got.angles[:, 1] + true)) <= half_count + 1e-12
    assert p.stats.tracker.wraps == 50


@pytest.mark.parametrize('line,kind', [
    ('0.1,1.0', 'malformed'), ('0.1,abc,2', 'malformed'), ('time,pinion', 'malformed'),
    ('0.1,nan,2', 'nonfinite'), ('inf,1,2', 'nonfinite'), ('-0.5,1,2', 'negative_stamp'),
    ('0.001,1,2', 'backward_stamp'), ('0.002,1,2', 'backward_stamp'),
    ('# units: pinion=furlong', 'malformed'), ('x' * 5000, 'malformed'),
    ('1.7e308,0,0', 'stamp_range'), ('-1.7e308,0,0', 'negative_stamp'),
    ('3e9,0,0', 'stamp_range'), ('0.0025,1e308,0', 'out_of_range'),
    ('1e9,0,0', 'stamp_jump'), ('\x00\xff\x13binary', 'malformed'),
])
def test_every_bad_line_kind_is_counted_and_never_a_sample(line, kind):
    p = DaqLineParser(sample_period_s=0.001)
    assert p.feed_lines(['0.001,0,0', '0.002,0,0']).n == 2
    assert p.feed(line).n == 0
    assert p.feed('0.003,0,0').n == 1           # the stream goes on, nothing valid lost
    assert p.stats.rejected == {kind: 1}
    assert p.stats.tracker.segments == 1


def test_a_units_line_in_rev_then_1e308_is_bounded():
    p = DaqLineParser()
    p.feed_lines(['0.001,0,0', '0.002,0,0', '# units: pinion=rev'])
    assert p.feed('0.003,1e308,0').n == 0 and p.stats.rejected == {'out_of_range': 1}
    assert p.feed('0.004,1e300,0').n == 0
    assert p.feed('0.005,0.25,0').angles[0, 0] == pytest.approx(0.25 * REV)


def test_extra_fields_are_used_and_counted():
    p = DaqLineParser()
    s = p.feed_lines(['0.001,1,2,99', '0.002,1,2'])
    assert s.n == 2 and p.stats.extra_fields == 1 and not p.stats.rejected


def test_one_absurd_stamp_costs_one_line_and_a_clock_restart_none():
    p = DaqLineParser(sample_period_s=0.001)
    lines = [f'{k * 1e-3:.3f},0,0' for k in range(1, 11)]
    s = p.feed_lines(lines[:5] + ['1e9,0,0'] + lines[5:])
    assert s.n == 10 and p.stats.rejected == {'stamp_jump': 1}
    s = p.feed_lines(lines)                     # the DAQ restarted its clock
    assert s.n == 10 and s.segment.tolist() == [2] * 10
    assert p.stats.to_dict()['gaps_clock_restart'] == 1 and p.stats.rejected_total == 1


def test_bad_configuration_is_one_line_naming_the_key():
    with pytest.raises(ConfigError, match='counts_per_rev'):
        DaqLineParser(angle_unit='counts')
    with pytest.raises(ConfigError, match='angle_unit'):
        DaqLineParser(angle_unit='furlong')
    with pytest.raises(ConfigError, match='time_unit'):
        DaqLineParser(time_unit='fortnight')
    with pytest.raises(ConfigError, match='sample_period_s'):
        DaqLineParser(sample_period_s=-1.0)
    with pytest.raises(ConfigError, match='gap_factor'):
        DaqLineParser(gap_factor=1.0)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.text(max_size=80), max_size=20))
def test_no_text_raises(lines):
    p = DaqLineParser(angle_unit='counts', counts_per_rev=1000)
    s = p.feed_lines(lines)
    p.feed_bytes('\n'.join(lines).encode('utf-8', 'surrogatepass') + b'\n')
    assert s.n <= len(lines)


# --------------------------------------------------------------------------- two methods
_good = st.builds(lambda k, a, b: f'{k},{a},{b}', st.integers(0, 60),
                  st.integers(-5000, 5000), st.integers(-5000, 5000))
_odd = st.sampled_from(['nan,1,1', '1e9,0,0', '3e9,1,1', 'x,y', '0.5;1;2', '# c',
                        'time,pinion,gear', '1,2,3,4', '', '-1,0,0', '2 3 4',
                        '1e400,0,0', '0,1e308,0'])


@settings(max_examples=200, deadline=None)
@given(st.lists(st.one_of(_good, _good, _good, _odd), max_size=60), st.data())
def test_buffer_path_equals_line_path_for_any_split(lines, data):
    """The stamps run in ms so that gaps, restarts and stray lines all occur."""
    ref = DaqLineParser(angle_unit='counts', counts_per_rev=1000, time_unit='ms',
                        sample_period_s=0.001)
    one = [ref.feed(ln) for ln in lines]
    fast = DaqLineParser(angle_unit='counts', counts_per_rev=1000, time_unit='ms',
                         sample_period_s=0.001)
    cuts = sorted(data.draw(st.sets(st.integers(0, len(lines)), max_size=6)))
    outs, a = [], 0
    for b in cuts + [len(lines)]:
        if b > a:
            outs.append(fast.feed_bytes(''.join(ln + '\n' for ln in lines[a:b]).encode()))
        a = max(a, b)
    for name in ('stamp_ns', 'angles', 'seq', 'segment'):
        want = np.concatenate([getattr(s, name) for s in one]) if one else np.zeros(0)
        got = np.concatenate([getattr(s, name) for s in outs]) if outs else np.zeros(0)
        assert np.array_equal(want.reshape(got.shape) if want.size else want, got), name
    assert ref.stats.to_dict() | {'last_error': ''} == fast.stats.to_dict() | {'last_error': ''}


# --------------------------------------------------------------------------- gaps
def _drops(draw_rng: np.random.Generator, n: int, rate: float) -> np.ndarray:
    """A keep mask with single lines, bursts and stretches of up to 3 s dropped."""
    keep = np.ones(n, dtype=bool)
    for _ in range(int(draw_rng.integers(0, 12))):
        kind = draw_rng.integers(0, 3)
        length = [1, int(draw_rng.integers(2, 200)), int(draw_rng.integers(200, 3 * rate))][kind]
        start = int(draw_rng.integers(0, n))
        keep[start:start + length] = False
    return keep


@settings(max_examples=40, deadline=None)
@given(st.floats(500.0, 8000.0), st.integers(0, 2**32 - 1), st.booleans())
@example(500.0, 3214096, False)     # every line dropped: nothing published
def test_random_drops_never_give_a_wrong_angle(speed_rpm, seed, with_seq):
    """4 s at 2 kHz of an RPN 886 counter (wrapping each revolution), lines dropped at
    random: each published angle is the truth within half a count (the grating resolution;
    1e-9 rad more for float64 rounding of angles up to 3400 rad), up to whole turns fixed
    per segment and zero in the first segment; each drop ends a segment."""
    rng = np.random.default_rng(seed)
    rate, n = 2000.0, 8000
    t = np.arange(n) / rate
    phi = np.stack([rpm_to_rad_s(speed_rpm) * t, -rpm_to_rad_s(speed_rpm) * t * 22 / 59], 1)
    counts = np.round(phi / REV * COUNTS).astype(np.int64) % COUNTS
    keep = _drops(rng, n, rate)
    cols = ('seq', 'time', 'pinion', 'gear') if with_seq else ('time', 'pinion', 'gear')
    p = DaqLineParser(angle_unit='counts', counts_per_rev=COUNTS, columns=cols,
                      sample_period_s=0.0 if with_seq else 1 / rate)
    idx = np.flatnonzero(keep)
    text = ''.join((f'{k},' if with_seq else '') + f'{t[k]:.6f},{counts[k, 0]},{counts[k, 1]}\n'
                   for k in idx).encode()
    parts, pos = [], 0
    while pos < len(text):              # buffers of whole lines, as the receiver hands them
        end = text.find(b'\n', min(len(text) - 1, pos + int(rng.integers(1, 40000)))) + 1
        parts.append(p.feed_bytes(text[pos:end]))
        pos = end
    # exactly the kept samples with a kept neighbour are published, in order
    nb = np.zeros(n, dtype=bool)
    nb[1:] |= keep[:-1]
    nb[:-1] |= keep[1:]
    want = np.flatnonzero(keep & nb)
    if want.size == 0:                  # every line (or all but isolated ones) dropped
        assert sum(len(x.stamp_ns) for x in parts) == 0
        return
    s = type(parts[0]).concat(parts)
    got = np.round(s.stamp_ns / (1e9 / rate)).astype(int)
    assert np.array_equal(got, want)
    runs = np.flatnonzero(np.diff(want) != 1).size + 1
    assert p.stats.tracker.segments == runs
    err = s.angles - phi[want]
    turns = np.round(err / REV)
    half_count = REV / COUNTS / 2
    assert np.max(np.abs(err - turns * REV)) <= half_count + 1e-9
    for seg in np.unique(s.segment):
        on = s.segment == seg
        assert np.all(turns[on] == turns[on][0]), f'segment {seg} changes whole turns'
    assert np.all(turns[s.segment == 1] == 0)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(1, 50), st.booleans()), min_size=1, max_size=300),
       st.integers(1, 40), st.integers(1, 400))
def test_blocks_partition_the_samples_and_never_span_a_segment(steps, n_max, span):
    """The block rule of the node: the ranges cover every sample once, in order; each lies
    in one segment, holds at most n_max samples and less than span ns; and each is closed
    only for a reason (segment end, full, span reached, end of data)."""
    ns = np.cumsum([d for d, _ in steps])
    seg = np.cumsum([new for _, new in steps])
    r = block_ranges(ns, seg, n_max, span)
    assert [a for a, _ in r] == [0] + [z for _, z in r[:-1]] and r[-1][1] == len(ns)
    for a, z in r:
        assert len(set(seg[a:z].tolist())) == 1 and z - a <= n_max
        assert ns[z - 1] - ns[a] < span or z - a == 1
        if z < len(ns):
            assert seg[z] != seg[a] or z - a == n_max or ns[z] - ns[a] >= span


# --------------------------------------------------------------------------- end to end
@pytest.mark.parametrize('unit', ['rad', 'counts'])
def test_fake_daq_lines_give_the_injected_lte(unit):
    """2 s at 10 kHz, 14 rpm, 6.0″ injected: the core estimator fed by the parser (the
    node's path) gives 6.0″ per mesh cycle within 0.05″."""
    args = argparse.Namespace(teeth=(22, 59), speed_rpm=14.0, lte_ptp_arcsec=6.0,
                              rate_hz=10000.0, unit=unit, counts_per_rev=COUNTS,
                              bad_every=500, seq=True)
    p = DaqLineParser(angle_unit=unit, counts_per_rev=COUNTS,
                      columns=('seq', 'time', 'pinion', 'gear'))
    est = LteEstimator(teeth=(22, 59))
    s = p.feed_bytes(sample_lines(0, 20000, args).encode())
    for ns, (a, b) in zip(s.stamp_ns.tolist(), s.angles.tolist()):
        est.push_sample(ns * 1e-9, a, b)
    summary = est.summary()
    assert p.stats.accepted == 20000 and p.stats.rejected == {'malformed': 40}
    assert np.array_equal(s.seq, np.arange(20000))
    assert summary.ptp_per_mesh_arcsec == pytest.approx(6.0, abs=0.05)
    assert math.isfinite(summary.ptp_per_mesh_max_arcsec)
