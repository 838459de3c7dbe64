"""Fake periphery ``I2C`` and ``SPI`` objects, with fault injection at the bus boundary.

* :class:`FakeI2c` routes ``transfer(address, messages)`` to targets by address; an address
  nobody answers is a NAK (``EREMOTEIO``, as Linux i2c adapters report it).
* :class:`FakeSpi` hands each full-duplex ``transfer(data)`` to one target with the SCLK in
  force (chips check the speed limits of their datasheets).
* :class:`Faults`: EIO/ETIMEDOUT bursts, a vanished device (NAK on I2C; floating MISO on SPI,
  which reads all ones and raises nothing, as a real missing SPI chip does).
"""

from __future__ import annotations

import errno
from collections.abc import Callable
from typing import Protocol

from periphery import I2CError, SPIError


class I2cTarget(Protocol):
    def i2c_write(self, data: bytes) -> None: ...
    def i2c_read(self, n: int) -> bytes: ...


class SpiTarget(Protocol):
    def spi_transfer(self, data: bytes, speed_hz: int) -> bytes: ...


class Faults:
    """Faults of one device (or of a whole bus)."""

    __slots__ = ("burst", "burst_errno", "vanished", "transactions", "clock", "until_ns")

    def __init__(self, clock: Callable[[], int] | None = None) -> None:
        self.burst = 0
        self.burst_errno = errno.EIO
        self.vanished = False
        self.transactions = 0
        self.clock = clock
        self.until_ns = 0

    def fail_next(self, n: int, err: int = errno.EIO) -> None:
        """The next ``n`` transactions fail with ``err`` (EIO burst, ETIMEDOUT burst...)."""
        self.burst = n
        self.burst_errno = err

    def fail_for(self, seconds: float, err: int = errno.EIO) -> None:
        """Every transaction fails with ``err`` for ``seconds`` of the emulated clock
        (interference, a bus stuck low for a while)."""
        if self.clock is None:
            raise RuntimeError("fail_for needs a clock (give the fake bus one)")
        self.until_ns = self.clock() + int(seconds * 1e9)
        self.burst_errno = err

    def vanish(self) -> None:
        self.vanished = True

    def restore(self) -> None:
        self.vanished = False
        self.burst = 0
        self.until_ns = 0

    def take(self) -> int:
        """0, or the errno this transaction fails with (consumes one burst entry)."""
        self.transactions += 1
        if self.burst > 0:
            self.burst -= 1
            return self.burst_errno
        if self.until_ns and self.clock is not None and self.clock() < self.until_ns:
            return self.burst_errno
        return 0


class FakeI2c:
    """Stand-in for ``periphery.I2C`` on one adapter."""

    def __init__(self, path: str = "/dev/i2c-fake", clock: Callable[[], int] | None = None):
        self.devpath = path
        self.clock = clock
        self.targets: dict[int, I2cTarget] = {}
        self.faults: dict[int, Faults] = {}
        self.bytes_moved = 0

    def attach(self, addr: int, target: I2cTarget) -> Faults:
        self.targets[addr] = target
        f = self.faults[addr] = Faults(self.clock)
        return f

    def transfer(self, address: int, messages: list) -> None:
        f = self.faults.get(address)
        target = self.targets.get(address)
        if f is not None:
            err = f.take()
            if err:
                raise I2CError(err, "I2C transfer: " + errno.errorcode.get(err, "?"))
            if f.vanished:
                target = None
        if target is None:
            raise I2CError(errno.EREMOTEIO, "I2C transfer: Remote I/O error")
        for m in messages:
            n = len(m.data)
            self.bytes_moved += n + 1
            if m.read:
                m.data = bytearray(target.i2c_read(n))
            else:
                target.i2c_write(bytes(m.data))

    def close(self) -> None:
        pass


class FakeSpi:
    """Stand-in for ``periphery.SPI`` on one chip select."""

    def __init__(
        self,
        target: SpiTarget,
        max_speed: int = 1_000_000,
        path: str = "spi-fake",
        clock: Callable[[], int] | None = None,
    ) -> None:
        self.target = target
        self.max_speed = max_speed
        self.devpath = path
        self.faults = Faults(clock)
        self.bytes_moved = 0

    def transfer(self, data: bytes | bytearray | list) -> bytes:
        f = self.faults
        err = f.take()
        if err:
            raise SPIError(err, "SPI transfer: " + errno.errorcode.get(err, "?"))
        self.bytes_moved += len(data)
        if f.vanished:
            return b"\xff" * len(data)
        return self.target.spi_transfer(bytes(data), int(self.max_speed))

    def close(self) -> None:
        pass
