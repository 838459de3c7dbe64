"""Typed bus errors and the translation of ``OSError`` errno values into them.

Linux reports a failed transfer through ``errno``: ``EIO`` (generic controller error),
``ETIMEDOUT`` (bus or clock-stretch timeout; the OMAP I2C driver also uses it for a stuck
bus), ``EREMOTEIO`` / ``ENXIO`` (address or data NAK; Documentation/i2c/fault-codes.rst),
``EAGAIN`` (arbitration lost). Drivers catch :class:`hal.errors.BusError` and count it per kind.
"""

from __future__ import annotations

import errno as _errno
from enum import IntEnum

from hal.errors import BusError


class BusFault(IntEnum):
    """What went wrong on the wire."""

    IO = 1  # EIO and anything not listed below
    TIMEOUT = 2  # ETIMEDOUT
    NAK = 3  # EREMOTEIO, ENXIO: nobody acknowledged the address or a byte
    GONE = 4  # ENODEV, EBADF: the device node went away


class BusTransferError(BusError):
    """A failed bus transaction, with its kind and the errno it came from."""

    def __init__(self, fault: BusFault, where: str, err: int | None = None) -> None:
        self.fault = fault
        self.errno = err
        if err is None:
            super().__init__(where)
        else:
            super().__init__(f"{where}: {fault.name.lower()} ({_errno.errorcode.get(err, err)})")


class BusTimeout(BusTransferError):
    """ETIMEDOUT on the bus."""


class BusNak(BusTransferError):
    """The device did not acknowledge (EREMOTEIO / ENXIO)."""


_NAK = {_errno.EREMOTEIO, _errno.ENXIO}
_GONE = {_errno.ENODEV, _errno.EBADF}


def bus_error(exc: BaseException, where: str) -> BusTransferError:
    """The typed error for an ``OSError`` (or periphery ``I2CError``/``SPIError``)."""
    err = getattr(exc, "errno", None)
    if err == _errno.ETIMEDOUT:
        return BusTimeout(BusFault.TIMEOUT, where, err)
    if err in _NAK:
        return BusNak(BusFault.NAK, where, err)
    if err in _GONE:
        return BusTransferError(BusFault.GONE, where, err)
    return BusTransferError(BusFault.IO, where, err if isinstance(err, int) else None)
