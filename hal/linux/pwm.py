"""Linux sysfs PWM (``/sys/class/pwm/pwmchipN/pwmM``), written directly.

Why not periphery's ``PWM``: it hard-codes ``/sys/class/pwm`` (no test tree) and opens and
closes the attribute file on every duty-cycle write. Here the ``duty_cycle`` file stays open
and a new value is one ``write(2)``; sysfs ignores the file offset for attribute stores
(fs/sysfs/file.c ``sysfs_kf_write``), so no ``lseek`` is needed.

Kernel rules followed (Documentation/driver-api/pwm.rst, "Using PWMs with the sysfs
interface"; drivers/pwm/core.c ``pwm_apply_state``): a channel's directory exists only
after its number is written to ``export``; ``period`` must be non-zero and never below
``duty_cycle``, so on a fresh channel (period 0, duty 0) the order is ``period`` then
``duty_cycle``; ``polarity`` only while disabled; ``enable`` last. Values are decimal
nanoseconds followed by a newline.
The attribute ``open``/``write``/``close`` calls go through ``syscalls`` (``os`` by default),
so a test can check every write against those rules (``sil.emulated.sysfs_pwm``).
"""

from __future__ import annotations

import errno
import os
import time
from collections.abc import Callable
from typing import Any

from hal.linux.bus import BusFault, BusTransferError, bus_error

SYSFS_PWM_ROOT = "/sys/class/pwm"


class _Os:
    """The three syscalls used on attributes; tests hand in a checking fake instead."""

    open = staticmethod(os.open)
    write = staticmethod(os.write)
    close = staticmethod(os.close)


_OS = _Os()


class SysfsPwm:
    """One PWM channel. ``open()`` runs at start-up (it may wait for udev); ``set_duty_ns``
    is the per-tick call: one ``write(2)``, skipped when the value is unchanged."""

    __slots__ = (
        "chip",
        "channel",
        "root",
        "chip_path",
        "path",
        "period_ns",
        "duty_ns",
        "_duty_fd",
        "_sleep",
        "_export_timeout_s",
        "_os",
    )

    def __init__(
        self,
        chip: int,
        channel: int,
        root: str = SYSFS_PWM_ROOT,
        export_timeout_s: float = 2.0,
        sleep: Callable[[float], None] = time.sleep,
        syscalls: object | None = None,
    ) -> None:
        self._os: Any = syscalls or _OS
        self.chip = chip
        self.channel = channel
        self.root = root
        self.chip_path = os.path.join(root, f"pwmchip{chip}")
        self.path = os.path.join(self.chip_path, f"pwm{channel}")
        self.period_ns = 0
        self.duty_ns = -1
        self._duty_fd = -1
        self._sleep = sleep
        self._export_timeout_s = export_timeout_s

    @property
    def label(self) -> str:
        return f"pwmchip{self.chip}/pwm{self.channel}"

    def _write_attr(self, name: str, value: str) -> None:
        p = os.path.join(self.path, name)
        try:
            fd = self._os.open(p, os.O_WRONLY)
            try:
                self._os.write(fd, value.encode() + b"\n")
            finally:
                self._os.close(fd)
        except OSError as exc:
            raise bus_error(exc, f"{self.label} write {name}={value}") from None

    def open(self, period_ns: int, duty_ns: int, polarity: str = "normal") -> None:
        """Export (if needed), then period, duty_cycle, polarity, enable - in that order."""
        if not 0 <= duty_ns <= period_ns or period_ns <= 0:
            raise ValueError(f"{self.label}: need 0 <= duty ({duty_ns}) <= period ({period_ns})")
        if not os.path.isdir(self.chip_path):
            raise BusTransferError(
                BusFault.GONE,
                f"{self.chip_path} not found (PWM chip missing or not enabled in the device tree)",
            )
        fresh = not os.path.isdir(self.path)
        if fresh:
            try:
                fd = self._os.open(os.path.join(self.chip_path, "export"), os.O_WRONLY)
                try:
                    self._os.write(fd, f"{self.channel}\n".encode())
                finally:
                    self._os.close(fd)
            except OSError as exc:
                raise bus_error(exc, f"{self.label} export") from None
            self._wait_exported()
        try:
            self._write_attr("period", str(period_ns))
        except BusTransferError as exc:
            if fresh or exc.errno != errno.EINVAL:
                raise
            # an old duty above the new period: lower the duty first, then retry the period
            self._write_attr("duty_cycle", "0")
            self._write_attr("period", str(period_ns))
        self.period_ns = period_ns
        self._write_attr("duty_cycle", str(duty_ns))
        self.duty_ns = duty_ns
        if polarity != "normal":
            self._write_attr("enable", "0")
            self._write_attr("polarity", polarity)
        self._write_attr("enable", "1")
        try:
            self._duty_fd = self._os.open(os.path.join(self.path, "duty_cycle"), os.O_WRONLY)
        except OSError as exc:
            raise bus_error(exc, f"{self.label} open duty_cycle") from None

    def _wait_exported(self) -> None:
        # udev applies permissions asynchronously after export (periphery waits likewise)
        deadline = time.monotonic() + self._export_timeout_s
        period = os.path.join(self.path, "period")
        while True:
            if os.path.exists(period) and os.access(period, os.W_OK):
                return
            if time.monotonic() > deadline:
                raise BusTransferError(
                    BusFault.TIMEOUT,
                    f"{self.label}: export did not appear within {self._export_timeout_s} s",
                )
            self._sleep(0.005)

    def set_duty_ns(self, duty_ns: int) -> None:
        """New pulse width (ns); clamped to [0, period]. One ``write(2)`` if it changed."""
        if duty_ns == self.duty_ns:
            return
        if duty_ns < 0:
            duty_ns = 0
        elif duty_ns > self.period_ns:
            duty_ns = self.period_ns
        try:
            self._os.write(self._duty_fd, b"%d\n" % duty_ns)
        except OSError as exc:
            self.duty_ns = -1  # unknown: write again next time
            raise bus_error(exc, f"{self.label} duty_cycle") from None
        self.duty_ns = duty_ns

    def close(self, unexport: bool = False) -> None:
        if self._duty_fd >= 0:
            try:
                self._os.close(self._duty_fd)
            except OSError:
                pass
            self._duty_fd = -1
        if unexport:
            try:
                self._write_attr("enable", "0")
                fd = self._os.open(os.path.join(self.chip_path, "unexport"), os.O_WRONLY)
                try:
                    self._os.write(fd, f"{self.channel}\n".encode())
                finally:
                    self._os.close(fd)
            except (OSError, BusTransferError):
                pass
