"""Bounded retries within a time budget; FAILED after consecutive failures; nothing raises."""

import errno

import hal.drivers.base as base
from hal.drivers.base import FAIL, BusDriver
from hal.linux.bus import bus_error
from hal.types import Health
from tests.hal.hal_rig import Clock


class _Flaky:
    def __init__(self, failures):
        self.failures = failures
        self.calls = 0

    def op(self, a, b):
        self.calls += 1
        if self.calls <= self.failures:
            raise bus_error(OSError(errno.EIO, "EIO"), "dev")
        return a + b


def test_retries_bounded_by_attempts():
    d = BusDriver("x", Clock())
    f = _Flaky(2)
    assert d._io(f.op, 1, 2) == 3 and f.calls == 3
    f = _Flaky(10)
    assert d._io(f.op, 1, 2) is FAIL and f.calls == 3  # max_attempts = 3


def test_retry_budget(monkeypatch):
    now = [0]

    def fake_perf():
        now[0] += 300_000  # every look at the clock: 300 us later (a slow, stuck bus)
        return now[0]

    monkeypatch.setattr(base, "perf_counter_ns", fake_perf)
    d = BusDriver("x", Clock())
    d.h.max_attempts = 10
    f = _Flaky(100)
    assert d._io(f.op, 0, 0) is FAIL
    assert f.calls == 2  # budget of 400 us gone after the second attempt, not ten


def test_failed_after_consecutive_failures_and_recovery_timer():
    clk = Clock()
    d = BusDriver("x", clk)
    f = _Flaky(10**6)
    for _ in range(d.h.fail_after - 1):
        d._io(f.op, 0, 0)
    assert d.health() is Health.DEGRADED
    d._io(f.op, 0, 0)
    assert d.health() is Health.FAILED
    assert not d.recovery_due(clk.t)
    waits = []
    t_last = clk.t
    for _ in range(2000):  # probes back off: 10, 20, 40 ... ms, capped at 0.5 s
        clk.advance_s(0.001)
        if d.recovery_due(clk.t):
            waits.append(round((clk.t - t_last) / 1e6))
            t_last = clk.t
    assert waits[:7] == [10, 20, 40, 80, 160, 320, 500]
    d.recovered()
    assert d.health() is not Health.FAILED
