"""Absolute-deadline periodic timer on ``CLOCK_MONOTONIC`` and integer rate dividers.

The loop sleeps with ``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, deadline)`` (through
ctypes; Python's ``time.sleep`` is relative and would accumulate every wake-up latency and
every tick's execution time into drift). Deadlines are ``t0 + k * period``, exact integers.

Overrun policy: when a tick ends after the next deadline, the missed deadlines are counted
and the next deadline becomes the next period boundary still in the future - no burst of
catch-up ticks, which would only make the next ticks late too (same policy as PX4's
``hrt`` work queues and Crazyflie's ``vTaskDelayUntil`` use with a check).

Nothing here allocates per tick beyond transient ints: the ``timespec`` and its ``byref``
are made once.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import time

from firmware.errors import ConfigError

CLOCK_MONOTONIC = 1  # <time.h>, Linux
TIMER_ABSTIME = 1
EINTR = 4


class _Timespec(ctypes.Structure):
    # The unversioned glibc symbol takes the native time_t, which is ``long`` on every Linux
    # ABI we run on (x86_64, AArch64, and armhf where 64-bit time uses a separate symbol).
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


_libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
_clock_nanosleep = _libc.clock_nanosleep
_clock_nanosleep.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec),
                             ctypes.c_void_p]
_clock_nanosleep.restype = ctypes.c_int


class AbsoluteSleeper:
    """``sleep_until(t_ns)``: block until CLOCK_MONOTONIC reaches ``t_ns`` (EINTR: resumes
    unless ``interrupted()`` says to stop)."""

    __slots__ = ("_ts", "_ref")

    def __init__(self) -> None:
        self._ts = _Timespec()
        self._ref = ctypes.byref(self._ts)

    def sleep_until(self, t_ns: int, interrupted: object = None) -> bool:
        """True when the deadline was reached, False if a signal interrupted and
        ``interrupted()`` returned true (the caller is stopping)."""
        ts = self._ts
        ts.tv_sec = t_ns // 1_000_000_000
        ts.tv_nsec = t_ns % 1_000_000_000
        while True:
            rc = _clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, self._ref, None)
            if rc == 0:
                return True
            if rc != EINTR:
                raise OSError(rc, "clock_nanosleep failed")
            if interrupted is not None and interrupted():  # type: ignore[operator]
                return False


class PeriodicTimer:
    """Fixed-rate schedule with absolute deadlines and the overrun policy of the module.

    Use: ``start()``, then each tick ``latency = wait()`` ... work ... ``finish(t_end)``.
    """

    __slots__ = ("period_ns", "deadline_ns", "overruns", "missed_deadlines", "ticks",
                 "_sleeper", "_stop")

    def __init__(self, rate_hz: float) -> None:
        if not 0 < rate_hz <= 10_000:
            raise ConfigError(f"loop rate {rate_hz} Hz out of range (0, 10000]")
        self.period_ns = round(1e9 / rate_hz)
        self.deadline_ns = 0
        self.overruns = 0  # ticks that ended after the next deadline
        self.missed_deadlines = 0  # period boundaries skipped because of overruns
        self.ticks = 0
        self._sleeper = AbsoluteSleeper()
        self._stop = False

    def start(self, now_ns: int | None = None) -> None:
        """First deadline one period from now."""
        t = time.monotonic_ns() if now_ns is None else now_ns
        self.deadline_ns = t + self.period_ns

    def stop(self) -> None:
        """Make a signal-interrupted :meth:`wait` return instead of resuming."""
        self._stop = True

    def _stopping(self) -> bool:
        return self._stop

    def wait(self) -> int:
        """Sleep until the current deadline; the wake-up latency (ns, actual - deadline),
        or -1 when interrupted by :meth:`stop`."""
        if not self._sleeper.sleep_until(self.deadline_ns, self._stopping):
            return -1
        return time.monotonic_ns() - self.deadline_ns

    def finish(self, end_ns: int) -> int:
        """Tick ended at ``end_ns``: set the next deadline; returns the deadlines missed."""
        self.ticks += 1
        period = self.period_ns
        nxt = self.deadline_ns + period
        if end_ns < nxt:
            self.deadline_ns = nxt
            return 0
        skipped = (end_ns - nxt) // period + 1
        self.overruns += 1
        self.missed_deadlines += skipped
        self.deadline_ns = nxt + skipped * period
        return skipped


class Divider:
    """Run slower work every ``n``-th base tick, at a fixed ``phase`` (Crazyflie
    ``RATE_DO_EXECUTE``). Phases let several dividers avoid landing on the same tick."""

    __slots__ = ("n", "phase")

    def __init__(self, base_hz: float, rate_hz: float, phase: int = 0) -> None:
        n = base_hz / rate_hz
        if rate_hz <= 0 or n < 1 or abs(n - round(n)) > 1e-9:
            raise ConfigError(
                f"rate {rate_hz} Hz is not an integer divider of the {base_hz} Hz base tick"
            )
        self.n = round(n)
        self.phase = phase % self.n

    def due(self, tick: int) -> bool:
        return tick % self.n == self.phase
