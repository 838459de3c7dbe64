"""Common driver machinery: bounded retries within a time budget, failure and recovery.

A driver calls its bus through :meth:`BusDriver._io`, which never raises: it retries a
failed transaction while attempts and the time budget last, counts everything in the
driver's :class:`~hal.drivers.health.DeviceHealth`, and returns :data:`FAIL` when the
operation failed. The retry loop calls a bound method with plain arguments, so the success
path allocates nothing beyond what the bus itself returns.
"""

from __future__ import annotations

from collections.abc import Callable
from time import perf_counter_ns
from typing import Any

from hal.drivers.health import HF, DeviceHealth
from hal.errors import BusError
from hal.interfaces import Clock
from hal.types import Health

FAIL: Any = object()
"""Returned by :meth:`BusDriver._io` when an operation failed after its retries."""


class BusDriver:
    """Base of the chip drivers: retry/budget, FAILED marking, slow re-probing."""

    # a FAILED device is re-probed after 10 ms, then at doubling intervals up to this
    # (a short bus outage comes back fast; a dead device costs one probe per interval)
    recover_first_ns = 10_000_000
    recover_interval_ns = 500_000_000

    def __init__(self, name: str, clock: Clock, health: DeviceHealth | None = None) -> None:
        self.name = name
        self.clock = clock
        self.h = health or DeviceHealth(name)
        self.failed_at_ns = 0
        self.probe_wait_ns = self.recover_first_ns

    def _io(self, fn: Callable[[int, int], Any], a: int, b: int) -> Any:
        h = self.h
        attempt = 0
        t0 = 0
        while True:
            try:
                out = fn(a, b)
            except BusError as exc:
                h.count_error(exc)
                attempt += 1
                if attempt == 1:
                    t0 = perf_counter_ns()
                if attempt >= h.max_attempts or perf_counter_ns() - t0 > h.budget_ns:
                    if h.op_failed() and not self.failed_at_ns:
                        self.failed_at_ns = self.clock.monotonic_ns() or 1
                        self.on_failed()
                    return FAIL
                h.retries += 1
                continue
            h.op_ok(attempt > 0)
            return out

    def on_failed(self) -> None:
        """Called once when the device becomes FAILED (drivers reset their state machine)."""

    def recovery_due(self, now_ns: int) -> bool:
        """True (and re-arms the timer, doubling it) when a FAILED device should be probed."""
        if now_ns - self.failed_at_ns >= self.probe_wait_ns:
            self.failed_at_ns = now_ns or 1
            self.probe_wait_ns = min(2 * self.probe_wait_ns, self.recover_interval_ns)
            return True
        return False

    def recovered(self) -> None:
        """The device answered again: clear FAILED; the driver restarts its start-up."""
        h = self.h
        h.recoveries += 1
        h.consecutive_failures = 0
        h.set(HF.FAILED, False)
        self.failed_at_ns = 0
        self.probe_wait_ns = self.recover_first_ns

    def health(self) -> Health:
        return self.h.state()
