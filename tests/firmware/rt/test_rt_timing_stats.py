"""Timing statistics: bins, percentiles, overrun runs, and no allocation per record."""

from __future__ import annotations

import sys

from firmware.rt.timing_stats import COARSE_EDGES_US, N_COARSE, Histogram, TimingStats


def test_histogram_bins_min_max_overflow() -> None:
    h = Histogram(n_bins=100)
    for v in (500, 1_500, 1_999, 250_000, -5):
        h.add(v)
    assert h.counts[0] == 2  # 500 ns and the clamped negative
    assert h.counts[1] == 2
    assert h.counts[99] == 1  # 250 us beyond the last bin lands in it
    assert h.min_ns == 0 and h.max_ns == 250_000
    assert h.n == 5 and sum(h.coarse) == 5


def test_percentiles_are_upper_bin_edges() -> None:
    h = Histogram(n_bins=1000)
    for us in range(1, 1001):
        h.add(us * 1000 - 1)  # one sample in each bin 0..999
    assert h.percentile_us(0.5) == 500.0
    assert h.percentile_us(0.99) == 990.0
    assert h.percentile_us(1.0) == 1000.0


def test_coarse_bins_follow_edges() -> None:
    h = Histogram()
    h.add(9_999)  # < 10 us
    h.add(10_000)  # [10, 20)
    h.add(4_999_999)  # [2000, 5000)
    h.add(6_000_000)  # >= 5000 (inside the 20 ms fine range)
    assert len(COARSE_EDGES_US) + 1 == N_COARSE
    assert list(h.coarse) == [1, 1, 0, 0, 0, 0, 0, 0, 1, 1]


def test_overruns_and_longest_run() -> None:
    s = TimingStats(period_ns=2_000_000, n_bins=100)
    pattern = [0, 1, 1, 0, 2, 1, 1, 0, 0]
    for skipped in pattern:
        s.record(10_000, 100_000, skipped)
    assert s.overruns == 5
    assert s.missed_deadlines == 6
    assert s.longest_run == 3
    assert s.run == 0


def test_missed_wakeups_are_later_than_one_period() -> None:
    s = TimingStats(period_ns=2_000_000, n_bins=100)
    s.record(2_000_000, 0, 0)  # exactly one period: not missed
    s.record(2_000_001, 0, 0)
    assert s.missed_wakeups == 1


def test_record_does_not_allocate() -> None:
    s = TimingStats(period_ns=2_000_000)
    for i in range(1000):  # warm the int caches of the values used below
        s.record(i * 997 % 3_000_000, i * 131 % 500_000, i % 7 == 0)
    before = sys.getallocatedblocks()
    for i in range(20_000):
        s.record(i * 997 % 3_000_000, i * 131 % 500_000, i % 7 == 0)
    assert sys.getallocatedblocks() - before < 20  # no per-call growth (20,000 calls)
